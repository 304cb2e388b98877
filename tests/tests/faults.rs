//! The simulated faults end to end (issue 10): the closed loop on the paper world and the
//! cluttered room with each fault, what the simulator promises about them (seeded, bit for
//! bit, off by default; the run ends as a `fault` when the robot cannot start or a motor
//! fails; `reached` judged on the true position), and where the firmware already copes.
//!
//! The firmware answers the sensor faults itself (the ring's health, the guard's near echoes):
//! each alone and all at once are checked on both worlds.

use ehpf_tests::{Run, load, run_setup};
use hal_sim::faults::Faults;
use hal_sim::report::Outcome;
use hal_sim::scenario::Scenario;
use hal_sim::sim::{self, AttemptEnd, SimSetup};

/// `scenario` with `faults`, run to the end.
fn with_faults(scenario: &Scenario, faults: Faults) -> Run {
    let setup = SimSetup { faults, ..SimSetup::from_scenario(scenario).unwrap() };
    run_setup(scenario, &setup)
}

/// The path digest of `scenario` with `faults` and `seed`.
fn digest(scenario: &Scenario, faults: Faults, seed: u64) -> u64 {
    let world = scenario.world().unwrap();
    let setup = SimSetup { faults, seed, ..SimSetup::from_scenario(scenario).unwrap() };
    sim::run_digest(&world, &setup).unwrap().1.value()
}

fn deg(d: f32) -> f32 {
    d.to_radians()
}

/// The realistic sensor faults of the issue's targets, each alone.
fn sensor_faults() -> Vec<(&'static str, Faults)> {
    let none = Faults::NONE;
    vec![
        ("crosstalk 0.1", Faults { crosstalk: 0.1, ..none }),
        ("specular 60°", Faults { specular_rad: deg(60.0), ..none }),
        ("ghosts 0.02", Faults { ghost: 0.02, ..none }),
        ("transducer 3 stuck", Faults { stuck: 1 << 3, ..none }),
        ("transducer 9 dead", Faults { dead: 1 << 9, ..none }),
        ("bus timeouts 0.05", Faults { bus_timeout: 0.05, ..none }),
    ]
}

/// Every attempt's status agrees with where the robot truly stopped: `reached` only within
/// the firmware's goal tolerance of the goal.
fn assert_honest(r: &Run) {
    let tolerance = r.output.setup.config.goal_tolerance_m;
    for (log, a) in r.output.recorder.attempts.iter().zip(&r.report.attempts) {
        let s = log.summary.unwrap();
        if a.metrics.status == Outcome::Reached {
            assert!(
                s.goal_distance_m <= tolerance,
                "reached {} m away\n{}",
                s.goal_distance_m,
                r.describe()
            );
        }
        if s.end == Some(AttemptEnd::Reached) && s.goal_distance_m > tolerance {
            assert_eq!(
                a.metrics.status,
                Outcome::Fault,
                "a lost arrival is a fault\n{}",
                r.describe()
            );
        }
        let last = log.cycles.last().unwrap();
        let error = (last.believed.position - last.pose.position).norm();
        assert!((f64::from(error) - a.metrics.odometry_error_m).abs() < 1e-6);
    }
}

#[test]
fn a_faults_table_of_zeros_is_the_same_run_as_none() {
    let paper = load("paper-single-obstacle");
    let zeros = Faults { motor_fault_us: None, ..Faults::NONE };
    assert_eq!(digest(&paper, zeros, 1), digest(&paper, Faults::NONE, 1));
}

#[test]
fn every_fault_together_repeats_bit_for_bit_from_its_seed() {
    let paper = load("paper-single-obstacle");
    let all = Faults {
        crosstalk: 0.1,
        specular_rad: deg(60.0),
        ghost: 0.02,
        stuck: 1 << 3,
        dead: 1 << 9,
        bus_timeout: 0.05,
        wheel_slip: 0.05,
        odometry_drift_rad_per_m: deg(1.0),
        motor_fault_us: None,
    };
    let a = digest(&paper, all, 5);
    assert_eq!(a, digest(&paper, all, 5));
    assert_ne!(a, digest(&paper, all, 6), "another seed, other faults");
}

#[test]
fn the_firmware_rides_out_each_sensor_fault_alone() {
    for name in ["paper-single-obstacle", "cluttered-room"] {
        let scenario = load(name);
        for (what, faults) in sensor_faults() {
            let r = with_faults(&scenario, faults);
            assert_eq!(
                r.report.metrics.status,
                Outcome::Reached,
                "{name}, {what}\n{}",
                r.describe()
            );
            assert_eq!(r.report.metrics.collisions, 0, "{name}, {what}\n{}", r.describe());
            assert!(r.report.metrics.min_clearance_m > 0.0, "{name}, {what}\n{}", r.describe());
        }
    }
}

/// Every sensor fault of the issue's list at once.
fn all_sensor_faults() -> Faults {
    sensor_faults().iter().fold(Faults::NONE, |a, (_, f)| Faults {
        crosstalk: a.crosstalk.max(f.crosstalk),
        specular_rad: a.specular_rad.max(f.specular_rad),
        ghost: a.ghost.max(f.ghost),
        stuck: a.stuck | f.stuck,
        dead: a.dead | f.dead,
        bus_timeout: a.bus_timeout.max(f.bus_timeout),
        ..a
    })
}

#[test]
fn the_paper_world_is_crossed_with_every_sensor_fault_at_once() {
    let r = with_faults(&load("paper-single-obstacle"), all_sensor_faults());
    assert_eq!(r.report.metrics.status, Outcome::Reached, "{}", r.describe());
    assert_eq!(r.report.metrics.collisions, 0, "{}", r.describe());
}

#[test]
fn the_cluttered_room_is_crossed_with_every_sensor_fault_at_once() {
    let r = with_faults(&load("cluttered-room"), all_sensor_faults());
    assert_eq!(r.report.metrics.status, Outcome::Reached, "{}", r.describe());
    assert_eq!(r.report.metrics.collisions, 0, "{}", r.describe());
}

#[test]
fn slip_and_drift_make_the_odometry_err_and_the_report_says_so_honestly() {
    for name in ["paper-single-obstacle", "cluttered-room"] {
        let scenario = load(name);
        let clean = with_faults(&scenario, Faults::NONE);
        assert_honest(&clean);
        for a in &clean.report.attempts {
            assert!(
                a.metrics.odometry_error_m < 0.02,
                "{name} without faults\n{}",
                clean.describe()
            );
        }
        let faults =
            Faults { wheel_slip: 0.05, odometry_drift_rad_per_m: deg(1.0), ..Faults::NONE };
        let r = with_faults(&scenario, faults);
        assert_honest(&r);
        assert_eq!(r.report.metrics.collisions, 0, "{name}\n{}", r.describe());
        let worst =
            r.report.attempts.iter().map(|a| a.metrics.odometry_error_m).fold(0.0, f64::max);
        assert!(
            worst > 0.1,
            "{name}: slip and drift left the odometry {worst} m off\n{}",
            r.describe()
        );
    }
}

#[test]
fn a_ring_of_dead_transducers_is_a_fault_within_two_simulated_seconds() {
    let paper = load("paper-single-obstacle");
    let r = with_faults(&paper, Faults { dead: u16::MAX, ..Faults::NONE });
    assert_eq!(r.report.metrics.status, Outcome::Fault, "{}", r.describe());
    assert!(r.report.metrics.sim_time_s <= 2.0, "{}", r.describe());
    assert_eq!(r.output.summary.end, AttemptEnd::Fault);
}

#[test]
fn a_motor_channel_that_fails_ends_the_run_as_a_fault_when_it_fails() {
    let paper = load("paper-single-obstacle");
    let r = with_faults(&paper, Faults { motor_fault_us: Some(5_000_000), ..Faults::NONE });
    assert_eq!(r.report.metrics.status, Outcome::Fault, "{}", r.describe());
    let t = r.report.metrics.sim_time_s;
    assert!((4.9..=5.2).contains(&t), "ended at {t} s\n{}", r.describe());
    assert_eq!(r.report.metrics.collisions, 0);
}

#[test]
fn a_door_closed_before_attempt_two_is_met_and_passed_another_way() {
    let text = load_text("paper-single-obstacle").replacen(
        "\n[robot]",
        "\n[[world.rect]]\ncorner = [0.0, 7.0]\nlength = 4.0\nwidth = 0.5\nfrom_attempt = 2\n\n[robot]",
        1,
    );
    let scenario = Scenario::from_toml_str(&text, "door.toml".as_ref(), ".".as_ref()).unwrap();
    let r = ehpf_tests::run(&scenario);
    assert_eq!(r.report.metrics.status, Outcome::Reached, "{}", r.describe());
    assert_eq!(r.report.metrics.collisions, 0, "{}", r.describe());
    // Attempt 1 went left of the bar; with the door shut, attempt 2 cannot.
    let left_of_bar = |a: &hal_sim::report::AttemptReport| {
        a.path.iter().any(|p| p.x < 4.0 && (7.0..7.5).contains(&p.y))
    };
    assert!(left_of_bar(&r.report.attempts[0]), "{}", r.describe());
    for a in &r.report.attempts[1..] {
        assert!(!left_of_bar(a), "through the shut door\n{}", r.describe());
    }
}

#[test]
fn a_person_crossing_the_path_is_met_and_passed_without_collision() {
    // Someone walks across the room at y = 4.5 and back, over every attempt's way down to the
    // goal (2, 2), at a walking pace a little slower than the robot's top speed.
    let text = load_text("paper-single-obstacle").replacen(
        "\n[robot]",
        "\n[[world.mover]]\nradius = 0.25\nspeed = 0.4\npoints = [[1.0, 4.5], [11.0, 4.5]]\n\n[robot]",
        1,
    );
    let scenario = Scenario::from_toml_str(&text, "person.toml".as_ref(), ".".as_ref()).unwrap();
    let r = ehpf_tests::run(&scenario);
    assert_eq!(r.report.metrics.status, Outcome::Reached, "{}", r.describe());
    for a in &r.report.attempts {
        assert_eq!(a.metrics.status, Outcome::Reached, "{}", r.describe());
        assert_eq!(a.metrics.collisions, 0, "{}", r.describe());
    }
}

fn load_text(name: &str) -> String {
    std::fs::read_to_string(ehpf_tests::scenarios_dir().join(format!("{name}.toml"))).unwrap()
}

/// README's faults table: every row the issue names, on both worlds.
#[test]
#[ignore = "a report, not a check: prints README's faults table (--ignored --nocapture)"]
fn readme_faults_table() {
    let none = Faults::NONE;
    let mut rows = sensor_faults();
    rows.push(("all six together", all_sensor_faults()));
    rows.push(("wheel slip 0.05", Faults { wheel_slip: 0.05, ..none }));
    rows.push(("odometry drift 1°/m", Faults { odometry_drift_rad_per_m: deg(1.0), ..none }));
    let names = ["paper-single-obstacle", "cluttered-room"];
    println!("| faults | {} |\n|---|---|---|", names.join(" | "));
    for (what, faults) in rows {
        let cells: Vec<String> = names
            .iter()
            .map(|name| {
                let r = with_faults(&load(name), faults);
                let ends: Vec<&str> = r
                    .report
                    .attempts
                    .iter()
                    .map(|a| match a.metrics.status {
                        Outcome::Reached => "r",
                        Outcome::Fault => "f",
                        _ => "u",
                    })
                    .collect();
                let m = &r.report.metrics;
                let odo = r.report.attempts.iter().map(|a| a.metrics.odometry_error_m);
                let odo = odo.fold(0.0, f64::max);
                let collisions = match m.collisions {
                    0 => "0 collisions".to_string(),
                    c => format!("**{c} collision{}**", if c == 1 { "" } else { "s" }),
                };
                format!(
                    "{} ({}), {collisions}, clearance {:.3} m, odometry {odo:.2} m off",
                    m.status,
                    ends.join("/"),
                    m.min_clearance_m
                )
            })
            .collect();
        println!("| {what} | {} |", cells.join(" | "));
    }
}
