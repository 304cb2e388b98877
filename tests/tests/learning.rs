//! Learning over attempts (issue 9, item 4) end to end: an improved attempt drives the route it
//! learned through the occupancy memory, or the best attempt's route again, so no attempt ends
//! longer than the best earlier one by more than 2 % unless the world changed (the report says
//! so); on the paper's scenario the final attempt is within 5 % of the optimal path and turns
//! no more than 45°.

use ehpf_tests::{Run, load, run_named};
use firmware::Vec2;
use firmware::geometry::Pose;
use hal_sim::report::Outcome;
use hal_sim::scenario::Scenario;
use hal_sim::testkit::shared_maps_dir;

/// Slack on the best earlier attempt: the follower never drives a route twice alike.
const SLACK: f64 = 0.02;

/// The paper's optimal path (Theta* on the δ-inflated raster, `ehpf-sim compare`), metres.
const PAPER_OPTIMAL_M: f64 = 12.98;

/// Every attempt reached, and every attempt after the first is no longer than the best
/// earlier one by more than [`SLACK`], unless it reports the world changed.
fn assert_never_longer_than_the_best(r: &Run) {
    let attempts = &r.report.attempts;
    assert!(attempts.len() >= 3, "{}", r.describe());
    let mut best = f64::INFINITY;
    for (i, a) in attempts.iter().enumerate() {
        assert_eq!(a.metrics.status, Outcome::Reached, "attempt {}\n{}", i + 1, r.describe());
        assert_eq!(a.metrics.collisions, 0, "attempt {}\n{}", i + 1, r.describe());
        let len = a.metrics.path_length_m;
        let excused = a.world_changed == Some(true);
        assert!(
            i == 0 || excused || len <= best * (1.0 + SLACK),
            "attempt {} ({len:.2} m) is longer than the best earlier one ({best:.2} m) by over \
             {:.0} %\n{}",
            i + 1,
            100.0 * SLACK,
            r.describe()
        );
        best = best.min(len);
    }
    // The report's top level names the best attempt and the first attempt's length.
    let shortest = attempts
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.metrics.path_length_m.total_cmp(&b.1.metrics.path_length_m))
        .map(|(i, _)| i);
    assert_eq!(r.report.best_attempt, shortest);
    assert_eq!(r.report.first_path_length_m, attempts[0].metrics.path_length_m);
}

/// Runs a start/goal pair on one of the shared maps (3 attempts, the default).
fn on_map(map: &str, resolution_m: Option<f32>, start: (f32, f32, f32), goal: (f32, f32)) -> Run {
    let file = shared_maps_dir().join(map);
    let start = Pose::new(start.0, start.1, start.2.to_radians());
    let sc = Scenario::on_map(&file, resolution_m, start, Vec2::new(goal.0, goal.1))
        .unwrap_or_else(|e| panic!("{e}"));
    ehpf_tests::run(&sc)
}

#[test]
fn paper_final_attempt_is_within_5_percent_of_optimal() {
    let r = run_named("paper-single-obstacle");
    assert_never_longer_than_the_best(&r);
    let last = &r.report.metrics;
    assert!(
        last.path_length_m <= 1.05 * PAPER_OPTIMAL_M,
        "final {:.2} m vs optimal {PAPER_OPTIMAL_M} m\n{}",
        last.path_length_m,
        r.describe()
    );
    assert!(!r.report.world_changed, "the paper's world does not change");
}

#[test]
fn paper_final_attempt_has_no_sharp_turn() {
    let r = run_named("paper-single-obstacle");
    let last = &r.report.metrics;
    assert!(
        last.max_heading_change_deg <= 45.0 && last.sharp_turns == 0,
        "final attempt turns {:.0}° ({} sharp)\n{}",
        last.max_heading_change_deg,
        last.sharp_turns,
        r.describe()
    );
}

#[test]
fn cluttered_room_and_branch_corridor_never_end_longer_than_the_best() {
    for name in ["cluttered-room", "branch-corridor"] {
        let sc = load(name);
        assert!(sc.run.attempts >= 3, "{name}: {} attempts", sc.run.attempts);
        assert_never_longer_than_the_best(&ehpf_tests::run(&sc));
    }
}

#[test]
fn map_pairs_never_end_longer_than_the_best() {
    // `ehpf-sim bench maps` pairs: the depot's open floor (a learned route 20 % shorter than
    // the first attempt), a willow office whose first attempt is within 5 % of optimal
    // already (nothing to gain, much to lose), and the TurtleBot3 arena between its pillars
    // (too narrow for a route with room through the memory: the stored path improved).
    let depot = "ros/nav2_bringup/depot.yaml";
    let r = on_map(depot, None, (20.525, 1.775, 334.0), (12.825, 9.225));
    assert_never_longer_than_the_best(&r);
    let willow = "ros/turtlebot_navigation/willow-2010-02-18-0.10.yaml";
    let r = on_map(willow, None, (36.675, 22.675, 37.0), (31.125, 26.175));
    assert_never_longer_than_the_best(&r);
    let tb3 = "ros/turtlebot3_navigation2/map.yaml";
    let r = on_map(tb3, None, (-1.775, 0.225, 13.0), (1.575, 0.875));
    assert_never_longer_than_the_best(&r);
}

#[test]
fn a_start_by_a_wall_never_ends_longer_than_the_best() {
    // `ehpf-sim bench maps --quick`, arena pair 1: the start stands by a wall, so the learned
    // route's first leg leaves it at the taper's clearance.
    let file = shared_maps_dir().join("movingai/gppc/arena.map");
    let start = Pose::new(0.75, 17.75, 96f32.to_radians());
    let sc = Scenario::on_map(&file, Some(0.5), start, Vec2::new(4.75, 11.25))
        .unwrap_or_else(|e| panic!("{e}"));
    assert_never_longer_than_the_best(&ehpf_tests::run(&sc));
}

#[test]
fn a_goal_by_a_wall_is_reached_on_every_attempt() {
    // `ehpf-sim bench maps --seed 9`, den312d pair 2 at 0.5 m per cell: the goal stands 5 cm
    // clear of the walls of a corner, inside the padding every plan keeps. Attempt 3 (it drives
    // attempt 2's route again) ends 0.2 m short with no plan that reaches the goal: it drives
    // the last stretch straight, guarded, and reaches it.
    let r = on_map("movingai/gppc/den312d.map", Some(0.5), (5.25, 31.25, 144.0), (32.25, 1.75));
    assert_never_longer_than_the_best(&r);
}

#[test]
fn a_last_leg_round_a_wall_end_is_driven_without_a_loop() {
    // `ehpf-sim bench maps --seed 9`, warehouse pair 3: the goal lies 0.85 m from the robot
    // round the end of a shelf. Attempt 3 stood 3 cm from where attempt 2 had, beside the
    // shelf's padding, and the streamline left q_s away from the goal and swung 5.6 m round
    // Ω_s back to it (10.0 m against 5.6 m); the loop is cut out of the segment before it is
    // driven. The pair's coordinates are the bench's to the last bit: a start a micrometre off
    // never stands at that spot.
    let r = on_map(
        "ros/nav2_bringup/warehouse.yaml",
        None,
        (-7.575_000_3, 20.275_002, 217.0),
        (-10.625, 22.925_001),
    );
    assert_never_longer_than_the_best(&r);
}
