//! The JSON reports carry exactly the keys DESIGN.md's contract names.

use ehpf_tests::{load, run_setup};
use hal_sim::sim::SimSetup;

const RUN_KEYS: [&str; 16] = [
    "status",
    "reached",
    "path_length_m",
    "collisions",
    "min_clearance_m",
    "max_heading_change_deg",
    "sharp_turns",
    "sim_time_s",
    "odometry_error_m",
    "cycles",
    "max_sor_sweeps_per_cycle",
    "attempts",
    "path",
    "best_attempt",
    "first_path_length_m",
    "world_changed",
];

/// Keys of the whole run only, not of each attempt.
const RUN_ONLY_KEYS: [&str; 3] = ["attempts", "best_attempt", "first_path_length_m"];

fn keys(v: &serde_json::Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

fn sorted(k: &[&str]) -> Vec<String> {
    let mut v: Vec<String> = k.iter().map(|s| s.to_string()).collect();
    v.sort();
    v
}

#[test]
fn run_report_has_every_design_key_and_one_object_per_attempt() {
    let sc = load("paper-single-obstacle");
    let setup = SimSetup { attempts: 2, ..SimSetup::from_scenario(&sc).unwrap() };
    let r = run_setup(&sc, &setup);
    let v: serde_json::Value = serde_json::from_str(&r.report.to_json()).unwrap();
    assert_eq!(keys(&v), sorted(&RUN_KEYS));
    assert_eq!(v["status"], "reached");
    assert_eq!(v["reached"], true);
    let attempts = v["attempts"].as_array().unwrap();
    assert_eq!(attempts.len(), 2);
    let mut attempt_keys = RUN_KEYS.to_vec();
    attempt_keys.retain(|k| !RUN_ONLY_KEYS.contains(k));
    for a in attempts {
        assert_eq!(keys(a), sorted(&attempt_keys));
    }
    // The shortest attempt that reached, and the first attempt's length.
    let lengths: Vec<f64> = attempts.iter().map(|a| a["path_length_m"].as_f64().unwrap()).collect();
    let best = v["best_attempt"].as_u64().unwrap() as usize;
    assert!(lengths.iter().all(|&l| lengths[best] <= l), "{best} of {lengths:?}");
    assert_eq!(v["first_path_length_m"].as_f64().unwrap(), lengths[0]);
    assert_eq!(v["world_changed"], false, "the paper's world stays as it is");
    let path = v["path"].as_array().unwrap();
    assert!(path.len() > 100);
    assert_eq!(path[0], serde_json::json!([10.0, 11.0]));
    assert_eq!(
        v["cycles"].as_u64().unwrap(),
        r.report.attempts.iter().map(|a| a.metrics.cycles).sum::<u64>()
    );
}

#[test]
fn compare_report_adds_the_optimal_length_and_one_object_per_baseline() {
    let sc = load("u-trap");
    let c = hal_sim::compare::compare(&sc).unwrap();
    let v: serde_json::Value = serde_json::from_str(&c.report.to_json()).unwrap();
    let k = keys(&v);
    for key in RUN_KEYS.iter().chain(&["optimal_length_m"]) {
        assert!(k.contains(&key.to_string()), "missing {key}: {k:?}");
    }
    let opt = v["optimal_length_m"].as_f64().unwrap();
    // The straight line start → goal is 10 m; round the U it is longer.
    assert!(opt > 10.0 && opt < 14.0, "{opt}");
    for name in
        ["optimal", "harmonic_eq1", "harmonic_eq1_f64", "harmonic_neumann", "attractive_repulsive"]
    {
        let b = &v[name];
        assert!(b.is_object(), "no {name} object");
        assert!(b["status"].is_string() && b["path_length_m"].is_number(), "{name}: {b}");
    }
    assert_eq!(v["attractive_repulsive"]["status"], "stuck");
    assert_eq!(v["optimal"]["reached"], true);
}
