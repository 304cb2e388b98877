//! Every shipped scenario end to end through the closed loop (firmware → drivers → simulated
//! devices → world): its status, zero collisions and a minimum clearance above zero, plus
//! what the scenario is there to show (issue 4, item 6; paper §III and §2.3).

use ehpf_tests::{Run, load, run_named};
use hal_sim::baseline::{self, BaselineConfig};
use hal_sim::report::Outcome;
use hal_sim::scenario::Scenario;
use hal_sim::sim::SimSetup;

/// Zero collisions and a gap between the robot's disk and every obstacle, in every attempt.
fn assert_safe(r: &Run) {
    assert_eq!(r.report.metrics.collisions, 0, "collisions\n{}", r.describe());
    for a in &r.report.attempts {
        assert_eq!(a.metrics.collisions, 0, "collisions in an attempt\n{}", r.describe());
    }
    assert!(r.report.metrics.min_clearance_m > 0.0, "touched an obstacle\n{}", r.describe());
}

/// Runs `scenario`, which must reach its goal in every attempt without touching anything.
fn reached_safely(scenario: &Scenario) -> Run {
    let r = ehpf_tests::run(scenario);
    assert_status(&r, Outcome::Reached);
    assert_safe(&r);
    r
}

fn assert_status(r: &Run, status: Outcome) {
    assert_eq!(r.report.metrics.status, status, "{}", r.describe());
    for a in &r.report.attempts[..r.report.attempts.len() - 1] {
        assert_eq!(a.metrics.status, Outcome::Reached, "an earlier attempt\n{}", r.describe());
    }
}

/// Every attempt after the first has a length `ok(length, first length)`, which `what` says.
fn assert_later_attempts(r: &Run, what: &str, ok: impl Fn(f64, f64) -> bool) {
    let first = r.report.attempts[0].metrics.path_length_m;
    for (i, a) in r.report.attempts.iter().enumerate().skip(1) {
        let len = a.metrics.path_length_m;
        assert!(
            ok(len, first),
            "attempt {} ({len:.2} m) is not {what} attempt 1 ({first:.2} m)\n{}",
            i + 1,
            r.describe()
        );
    }
}

#[test]
fn paper_single_obstacle_reaches_the_goal_without_collision() {
    let r = reached_safely(&load("paper-single-obstacle"));
    assert_eq!(r.report.attempts.len(), 3);
    let end = *r.report.path.last().unwrap();
    assert!((end - firmware::Vec2::new(2.0, 2.0)).norm() < 0.2, "ends at {end:?}");
}

#[test]
fn paper_later_attempts_are_no_longer_than_the_first() {
    // §2.3: the stored path is improved, so no later attempt should be longer. 2 cm of slack
    // for the follower's own jitter.
    let r = run_named("paper-single-obstacle");
    assert_later_attempts(&r, "no longer than", |len, first| len <= first + 0.02);
}

#[test]
fn cluttered_room_reaches_the_goal() {
    reached_safely(&load("cluttered-room"));
}

/// Runs `scenario` with the paper's Steps (no route field), which must reach its goal in
/// every attempt without touching anything: what a test of Step 4 or §2.3 itself needs.
fn reached_safely_as_the_paper(scenario: &Scenario) -> Run {
    let mut setup = SimSetup::from_scenario(scenario).unwrap();
    setup.config.mode = firmware::config::PlannerMode::Paper;
    let r = ehpf_tests::run_setup(scenario, &setup);
    assert_status(&r, Outcome::Reached);
    assert_safe(&r);
    r
}

#[test]
fn long_wall_is_followed_round_its_end() {
    // The wall spans x = 2..13 at y = 5..5.3; from the start both ends are out of range.
    let r = reached_safely_as_the_paper(&load("long-wall"));
    let log = &r.output.recorder.attempts[0];
    assert!(
        log.plans.iter().any(|p| p.case == firmware::planner::PlanCase::Wall),
        "Step 4 (the wall case) never planned\n{}",
        r.describe()
    );
    let path = &r.report.attempts[0].path;
    assert!(
        path.iter().any(|p| p.x > 13.0 || p.x < 2.0),
        "the path never got past an end of the wall\n{}",
        r.describe()
    );
}

#[test]
fn u_trap_stops_the_classical_field_but_not_ehpf() {
    let sc = load("u-trap");
    let world = sc.world().unwrap();
    let setup = SimSetup::from_scenario(&sc).unwrap();
    let cfg = BaselineConfig::for_setup(&setup);
    let khatib = baseline::attractive_repulsive(&world, setup.start.position, setup.goal, &cfg);
    assert_eq!(khatib.outcome, Outcome::Stuck, "{}", khatib.note);
    // It stops inside the pocket (x = 5..9, y = 3.5..6.5), short of the goal.
    let end = *khatib.path.last().unwrap();
    assert!(end.x > 5.0 && end.x < 9.0 && end.y > 3.5 && end.y < 6.5, "stuck at {end:?}");
    reached_safely(&sc);
}

#[test]
fn branch_corridor_loop_is_removed_on_a_later_attempt() {
    // §2.3 case 2 (Fig. 5): the first attempt goes north up the corridor toward the goal (the
    // wrong turn: it is a dead end at y = 9) and comes back down past its start to the branch
    // at the corridor's foot: a loop. A later attempt must leave the loop out, so be shorter,
    // and the improvement must say it cut a loop.
    let r = reached_safely_as_the_paper(&load("branch-corridor"));
    // Up the corridor (x = 6.2..7.8), well beyond the start (y = 2.6), below the dead end.
    let up_the_dead_end = |path: &[firmware::Vec2]| {
        path.iter().any(|p| p.x > 6.2 && p.x < 7.8 && p.y > 4.0 && p.y < 9.0)
    };
    let attempts = &r.report.attempts;
    assert!(up_the_dead_end(&attempts[0].path), "no wrong turn to remove\n{}", r.describe());
    let logs = &r.output.recorder.attempts;
    let cut = logs.iter().skip(1).filter_map(|l| l.improve).map(|i| i.loops_removed).max();
    assert!(cut.unwrap_or(0) >= 1, "no loop cut (case 2): {cut:?}\n{}", r.describe());
    for (i, a) in attempts.iter().enumerate().skip(1) {
        assert!(!up_the_dead_end(&a.path), "attempt {} repeats the loop\n{}", i + 1, r.describe());
    }
    assert_later_attempts(&r, "5 m shorter than", |len, first| len < first - 5.0);
}

#[test]
fn narrow_passage_is_passed_through_the_door() {
    // The door is x = 4.6..5.4 in the wall at y = 5.0..5.3.
    let r = reached_safely(&load("narrow-passage"));
    let path = &r.report.path;
    let crossing = path.windows(2).find(|w| w[0].y < 5.15 && w[1].y >= 5.15);
    let c = crossing.map(|w| w[1]);
    assert!(c.is_some_and(|c| c.x > 4.6 && c.x < 5.4), "crossed the wall at {c:?}");
}

#[test]
fn enclosed_goal_is_unreachable_in_bounded_time() {
    let sc = load("enclosed-goal");
    let r = ehpf_tests::run(&sc);
    assert_status(&r, Outcome::Unreachable);
    assert_safe(&r);
    let limit = f64::from(sc.run.max_time_s);
    assert!(
        r.report.metrics.sim_time_s < limit,
        "gave up only at the time limit\n{}",
        r.describe()
    );
}

#[test]
fn noisy_lossy_sonar_still_reaches_without_collision() {
    let sc = load("paper-noisy");
    assert!(sc.sonar.noise_m > 0.0 && sc.sonar.dropout > 0.0);
    reached_safely(&sc);
}

#[test]
fn the_built_in_paper_case_is_the_shipped_file() {
    let built_in = SimSetup::from_scenario(&hal_sim::scenario::Scenario::paper_single_obstacle());
    let file = SimSetup::from_scenario(&load("paper-single-obstacle"));
    assert_eq!(built_in, file);
    // And the chip's constant setup is the same run.
    assert_eq!(built_in, Ok(SimSetup::paper()));
    let _ = BaselineConfig::default();
}
