//! `ehpf-sim bench maps` through the binary: the JSON it writes has the documented shape, an
//! SVG per pair, and bad input (no maps folder, an unwritable `--json`, an unknown set) is one
//! line on stderr and exit 2 before anything runs.
//!
//! The full `--quick` sample runs every map set (CI runs it in release); to stay fast here the
//! shape test adds the hidden `--pairs 1 --sets turtlebot3,arena`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_ehpf-sim");
const SHARED_MAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/maps");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).env_remove("RUST_LOG").output().unwrap()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ehpf-bench-maps-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn keys(v: &serde_json::Value) -> Vec<String> {
    let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
    k.sort();
    k
}

fn sorted(k: &[&str]) -> Vec<String> {
    let mut k: Vec<String> = k.iter().map(|s| (*s).to_owned()).collect();
    k.sort();
    k
}

/// Bad input: exit 2, exactly one line on stderr containing `needle`, nothing on stdout.
fn assert_bad_input(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains(needle), "{err:?} lacks {needle:?}");
    assert!(out.stdout.is_empty(), "{}", String::from_utf8_lossy(&out.stdout));
}

#[test]
fn quick_json_has_the_documented_shape_and_an_svg_per_pair() {
    assert!(Path::new(SHARED_MAPS).is_dir(), "the shared maps are expected at {SHARED_MAPS}");
    let dir = temp_dir("shape");
    let json = dir.join("maps.json");
    let svgs = dir.join("svg");
    let out = run(&[
        "bench",
        "maps",
        "--quick",
        "--pairs",
        "1",
        "--sets",
        "turtlebot3,arena",
        "--maps",
        SHARED_MAPS,
        "--json",
        json.to_str().unwrap(),
        "--svg-dir",
        svgs.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    // No progress bar where stderr is not a terminal.
    assert!(out.stderr.is_empty(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("EHPF first/D* Lite") && stdout.contains("turtlebot3"), "{stdout}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(
        keys(&v),
        sorted(&[
            "suite",
            "quick",
            "seed",
            "pairs_per_set",
            "rules",
            "sets",
            "all",
            "pairs",
            "host_s"
        ])
    );
    assert_eq!(v["suite"], "maps");
    assert_eq!(v["quick"], true);
    let set_keys = sorted(&[
        "name",
        "map",
        "resolution_m",
        "pairs",
        "ehpf_reached",
        "dstar_reached",
        "field_reached",
        "optimal_reached",
        "ehpf_success",
        "dstar_success",
        "ehpf_status",
        "ehpf_collisions",
        "dstar_collisions",
        "first_over_optimal",
        "final_over_optimal",
        "dstar_over_optimal",
        "first_over_dstar",
        "field_over_optimal",
        "final_longer_than_earlier",
        "ehpf_sim_time_s",
        "dstar_sim_time_s",
        "ehpf_cycles",
        "host_us_per_cycle",
        "host_s",
    ]);
    let sets = v["sets"].as_array().unwrap();
    let names: Vec<&str> = sets.iter().map(|s| s["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["arena", "turtlebot3"], "table order");
    for s in sets.iter().chain([&v["all"]]) {
        assert_eq!(keys(s), set_keys);
        assert_eq!(keys(&s["first_over_optimal"]), sorted(&["n", "mean", "median", "worst"]));
    }
    assert_eq!(v["all"]["pairs"], 2);
    assert_eq!(sets[0]["resolution_m"], 0.5);
    let pairs = v["pairs"].as_array().unwrap();
    assert_eq!(pairs.len(), 2);
    let baseline_keys = sorted(&[
        "status",
        "reached",
        "path_length_m",
        "collisions",
        "min_clearance_m",
        "sim_time_s",
        "work",
        "host_ms",
        "note",
    ]);
    for p in pairs {
        assert_eq!(
            keys(p),
            sorted(&[
                "set",
                "index",
                "seed",
                "start",
                "heading_deg",
                "goal",
                "separation_m",
                "start_clearance_m",
                "origin",
                "scen_optimal_m",
                "optimal_length_m",
                "command",
                "ehpf",
                "dstar_lite",
                "optimal",
                "field",
                "ratios",
                "svg",
            ])
        );
        for b in ["dstar_lite", "optimal", "field"] {
            assert_eq!(keys(&p[b]), baseline_keys, "{b}");
        }
        assert_eq!(p["optimal"]["reached"], true, "every pair is reachable: {p}");
        assert!(p["separation_m"].as_f64().unwrap() >= 3.0);
        let ehpf = &p["ehpf"];
        for k in ["status", "first_path_length_m", "best_attempt", "host_us_per_cycle", "attempts"]
        {
            assert!(ehpf.get(k).is_some(), "ehpf lacks {k}");
        }
        assert!(p["command"].as_str().unwrap().starts_with("ehpf-sim run --map "));
        let svg = std::fs::read_to_string(p["svg"].as_str().unwrap()).unwrap();
        assert!(hal_sim::svg::tag_names(&svg).is_ok(), "well-formed SVG");
        assert!(svg.contains("D* Lite"));
    }
    assert_eq!(std::fs::read_dir(&svgs).unwrap().count(), 2);
}

#[test]
fn a_missing_maps_folder_is_bad_input_naming_it() {
    let out = run(&["bench", "maps", "--quick", "--maps", "/nonexistent/shared/maps"]);
    assert_bad_input(&out, "/nonexistent/shared/maps: maps folder not found");
}

#[test]
fn an_unwritable_json_path_is_refused_before_the_run() {
    let t = std::time::Instant::now();
    let out = run(&["bench", "maps", "--maps", SHARED_MAPS, "--json", "/nonexistent/dir/m.json"]);
    assert_bad_input(&out, "/nonexistent/dir/m.json: cannot write");
    assert!(t.elapsed().as_secs() < 10, "checked before running");
    let dir = temp_dir("folder");
    let out = run(&["bench", "maps", "--maps", SHARED_MAPS, "--json", dir.to_str().unwrap()]);
    assert_bad_input(&out, "is a folder");
}

#[test]
fn an_unknown_map_set_is_bad_input_listing_the_sets() {
    let out = run(&["bench", "maps", "--maps", SHARED_MAPS, "--sets", "atlantis"]);
    assert_bad_input(&out, "no map set \"atlantis\"; the sets are arena, den312d");
}
