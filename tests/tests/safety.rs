//! Safety end to end (issue 9, item 5): the robot never touches an obstacle — from a start
//! inside the planner's padding it backs out slowly, and in a corridor barely wider than 2δ it
//! keeps the passage floor — and its clearance never falls below what the too-close stop
//! promises (`firmware/src/control/guard/mod.rs`, "What the stop promises").
//!
//! The promises are typed out here from the guard's rules rather than imported, so a change
//! to the firmware's numbers shows up as a failing test.

use std::path::Path;

use ehpf_tests::{Run, run_named, run_setup, scenarios_dir};
use firmware::Vec2;
use hal_sim::report::Outcome;
use hal_sim::scenario::Scenario;
use hal_sim::sim::SimSetup;

/// δ of every scenario here, metres.
const DELTA_M: f64 = 0.2;

/// c* = (1.5 − 1)·δ: the clearance the too-close stop at 1.5δ keeps, metres.
const PROMISE_M: f64 = 0.5 * DELTA_M;

/// What the ring cannot sense of it: echoes are placed along their arcs to about a centimetre
/// (the guard keeps c* with 1 cm to spare for this), and the path is measured between cycle
/// poses, metres.
const SENSE_TOL_M: f64 = 0.01;

/// Backing out runs at 0.08 m/s; a cycle's step may carry a little of the turn's arc, m/s.
const BACK_OUT_MAX_MPS: f64 = 0.1;

fn scenario(name: &str, text: &str) -> Scenario {
    Scenario::from_toml_str(text, Path::new(name), &scenarios_dir())
        .unwrap_or_else(|e| panic!("{e}"))
}

fn run(scenario: &Scenario) -> Run {
    let setup = SimSetup::from_scenario(scenario).unwrap_or_else(|e| panic!("{e}"));
    run_setup(scenario, &setup)
}

/// Reached in every attempt, zero collisions.
fn assert_reached_safely(r: &Run) {
    assert_eq!(r.report.metrics.status, Outcome::Reached, "{}", r.describe());
    for a in &r.report.attempts {
        assert_eq!(a.metrics.status, Outcome::Reached, "{}", r.describe());
        assert_eq!(a.metrics.collisions, 0, "collisions\n{}", r.describe());
    }
    assert_eq!(r.report.metrics.collisions, 0, "collisions\n{}", r.describe());
}

/// A 6 m wall with the robot's centre 0.25 m from it (0.05 m clear, inside δ + margin =
/// 0.3 m), facing it; the goal is on the wall's other side.
const INSIDE_PADDING: &str = r#"
name = "inside-padding"
[world]
size = [10.0, 10.0]
[[world.rect]]
corner = [2.0, 4.0]
length = 6.0
width = 0.3
heading = 0.0
[robot]
start = [5.0, 3.75, 80.0]
goal = [5.0, 7.0]
radius = 0.2
max_speed = 0.5
[sonar]
count = 16
range = 3.0
beam = 25.0
noise = 0.0
dropout = 0.0
[run]
attempts = 1
rate_hz = 10
max_time = 600
seed = 1
"#;

#[test]
fn a_start_inside_the_padding_backs_out_slowly_then_reaches_the_goal() {
    let sc = scenario("inside-padding", INSIDE_PADDING);
    let world = sc.world().unwrap();
    let r = run(&sc);
    assert_reached_safely(&r);
    let clear = |p: Vec2| f64::from(world.clearance(p)) - DELTA_M;
    let start = Vec2::new(5.0, 3.75);
    let start_clear = clear(start);
    assert!((start_clear - 0.05).abs() < 1e-3, "{start_clear}");
    // Never nearer than at the start.
    let min = r.report.metrics.min_clearance_m;
    assert!(min >= start_clear - SENSE_TOL_M, "{min} m\n{}", r.describe());
    // While inside the too-close distance it moves only slowly: it backs out.
    let cycles = &r.output.recorder.attempts[0].cycles;
    let dt = 1.0 / 10.0;
    let mut out_at = None;
    for pair in cycles.windows(2) {
        let (a, b) = (pair[0].pose.position, pair[1].pose.position);
        if clear(a) < PROMISE_M - SENSE_TOL_M {
            let speed = f64::from((b - a).norm()) / dt;
            assert!(speed <= BACK_OUT_MAX_MPS, "{speed} m/s at {a:?}, {} m clear", clear(a));
        } else if out_at.is_none() {
            out_at = Some(pair[0].cycle);
        }
    }
    let out_at = out_at.expect("never got out of the padding");
    assert!(out_at > 5, "got out in {out_at} cycles: not backing out but jumping");
}

/// A corridor 2 m long (x = 4..6) and `width_m` wide about y = 5 through a wall across the
/// room, the robot starting at `start` (x, y, heading in degrees), the goal at (8, 5.2).
fn corridor(width_m: f64, start: (f64, f64, f64)) -> Scenario {
    let half = 0.5 * width_m;
    let text = format!(
        r#"
name = "narrow-corridor"
[world]
size = [10.0, 10.0]
[[world.rect]]
corner = [4.0, 0.0]
length = 2.0
width = {lo}
heading = 0.0
[[world.rect]]
corner = [4.0, {hi}]
length = 2.0
width = {lo}
heading = 0.0
[robot]
start = [{x}, {y}, {h}]
goal = [8.0, 5.2]
radius = 0.2
max_speed = 0.5
[sonar]
count = 16
range = 3.0
beam = 25.0
noise = 0.0
dropout = 0.0
[run]
attempts = 2
rate_hz = 10
max_time = 150
seed = 1
"#,
        lo = 5.0 - half,
        hi = 5.0 + half,
        x = start.0,
        y = start.1,
        h = start.2
    );
    scenario("narrow-corridor", &text)
}

/// The passage floor of a corridor `width_m` wide: half the spare width less the follower's
/// play τ = 3 cm, and never more than c*, metres.
fn passage_floor_m(width_m: f64) -> f64 {
    (0.5 * (width_m - 2.0 * DELTA_M) - 0.03).min(PROMISE_M)
}

/// The least gap the guard ever allows beside the path (its `MIN_CLEARANCE_M`), metres.
const MIN_CLEARANCE_M: f64 = 0.02;

/// Zero collisions; inside the corridor (x = 4..6, a body radius from its ends: round the
/// exit's corner see the test below) a clearance in every attempt at least the least
/// of the passage floor and the start's own clearance (rule 3: a robot already nearer comes
/// no nearer); everywhere at least the guard's least gap.
fn assert_corridor_kept(sc: &Scenario, r: &Run, width_m: f64, start_clear_m: f64) {
    let world = sc.world().unwrap();
    let floor = passage_floor_m(width_m).min(start_clear_m);
    for (i, (a, log)) in r.report.attempts.iter().zip(&r.output.recorder.attempts).enumerate() {
        assert_eq!(a.metrics.collisions, 0, "{width_m} m: collisions\n{}", r.describe());
        let min = a.metrics.min_clearance_m;
        assert!(
            min >= MIN_CLEARANCE_M,
            "{width_m} m, attempt {}: {min} m\n{}",
            i + 1,
            r.describe()
        );
        let inside = log
            .cycles
            .iter()
            .map(|c| c.pose.position)
            .filter(|p| (4.0 + DELTA_M..=6.0 - DELTA_M).contains(&f64::from(p.x)))
            .map(|p| f64::from(world.clearance(p)) - DELTA_M)
            .fold(f64::INFINITY, f64::min);
        assert!(
            inside >= floor - SENSE_TOL_M,
            "{width_m} m, attempt {}: {inside} m in the corridor, below {floor} m\n{}",
            i + 1,
            r.describe()
        );
    }
}

#[test]
fn a_corridor_barely_wider_than_the_robot_is_passed_at_the_passage_floor() {
    // 2δ + 0.15 m wide, the robot in its mouth 5 cm off the middle (0.025 m from the wall).
    let (width, start) = (0.55, (4.3, 4.95, 10.0));
    let sc = corridor(width, start);
    let r = run(&sc);
    assert_reached_safely(&r);
    assert_corridor_kept(&sc, &r, width, 0.5 * (width - 2.0 * DELTA_M) - 0.05);
    // Through the corridor, not round (there is no way round).
    assert!(r.report.attempts[0].path.iter().any(|p| (5.4..5.6).contains(&p.x)));
}

#[test]
fn in_corridors_barely_wider_than_the_robot_the_passage_floor_is_kept() {
    // From before, at and inside the mouth; whether the goal is reached is not asked here
    // (known: from outside, the planner's δ + margin padding shuts these corridors).
    for width in [0.55, 0.6, 0.65] {
        for start in [(2.0, 4.6, 0.0), (3.9, 5.0, 10.0), (4.3, 5.0, -15.0)] {
            let sc = corridor(width, start);
            let world = sc.world().unwrap();
            let at = Vec2::new(start.0 as f32, start.1 as f32);
            let start_clear = f64::from(world.clearance(at)) - DELTA_M;
            let r = run(&sc);
            assert_corridor_kept(&sc, &r, width, start_clear);
        }
    }
}

#[test]
fn leaving_a_narrow_corridor_keeps_the_too_close_clearance_round_its_corner() {
    // Past the corridor's end there is no passage: the corner is owed c*, or at least the
    // passage floor the robot left with. The guard's rule 3 (no nearer than now) lets the
    // clearance to a sensed-too-far corner ratchet down a few millimetres a cycle.
    let (width, start) = (0.6, (4.3, 5.0, -15.0));
    let r = run(&corridor(width, start));
    for (i, a) in r.report.attempts.iter().enumerate() {
        let min = a.metrics.min_clearance_m;
        let floor = passage_floor_m(width);
        assert!(min >= floor - SENSE_TOL_M, "attempt {}: {min} m\n{}", i + 1, r.describe());
    }
}

#[test]
fn the_paper_scenario_keeps_the_too_close_clearance_in_every_attempt() {
    let r = run_named("paper-single-obstacle");
    assert_reached_safely(&r);
    for (i, a) in r.report.attempts.iter().enumerate() {
        let min = a.metrics.min_clearance_m;
        assert!(min >= PROMISE_M - SENSE_TOL_M, "attempt {}: {min} m\n{}", i + 1, r.describe());
    }
}
