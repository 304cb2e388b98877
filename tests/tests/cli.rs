//! `ehpf-sim run` and `compare` through the binary: the DESIGN.md contract (exit 0 reached,
//! 3 not reached, 2 bad input with one line on stderr; the JSON and SVG written).
//!
//! The binary is `hal_sim`'s, which cargo does not build for another package's tests, so the
//! first test builds it into this test's own target folder and profile.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

use hal_sim::testkit::temp_dir;

/// `target/<profile>/ehpf-sim`, built (or brought up to date) once per test run with the
/// cargo that runs the tests, in the same target folder and profile.
fn bin() -> &'static PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let exe = std::env::current_exe().unwrap();
        // target/<profile>/deps/cli-<hash> → target/<profile>
        let dir = exe.parent().and_then(|d| d.parent()).unwrap().to_path_buf();
        let profile = dir.file_name().unwrap().to_string_lossy().into_owned();
        let target = dir.parent().unwrap();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut build = Command::new(cargo);
        build.args(["build", "--quiet", "-p", "hal_sim", "--bin", "ehpf-sim"]);
        build.env("CARGO_TARGET_DIR", target);
        match profile.as_str() {
            "debug" => {}
            "release" => {
                build.arg("--release");
            }
            other => {
                build.args(["--profile", other]);
            }
        }
        let status = build.status().unwrap();
        assert!(status.success(), "building ehpf-sim failed: {status}");
        dir.join(format!("ehpf-sim{}", std::env::consts::EXE_SUFFIX))
    })
}

fn scenario(name: &str) -> String {
    ehpf_tests::scenarios_dir().join(format!("{name}.toml")).display().to_string()
}

fn ehpf_sim(args: &[&str]) -> Output {
    Command::new(bin()).args(args).env_remove("RUST_LOG").output().unwrap()
}

#[test]
fn run_without_a_scenario_reaches_the_paper_goal_and_writes_json_and_svg() {
    let dir = temp_dir("tests-cli-run");
    let (json, svg) = (dir.join("paper.json"), dir.join("paper.svg"));
    let out = ehpf_sim(&["run", "--json", json.to_str().unwrap(), "--svg", svg.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.starts_with("paper-single-obstacle: reached"), "{stdout}");
    assert!(stdout.contains("attempt 3:"), "{stdout}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert_eq!(v["status"], "reached");
    assert_eq!(v["collisions"], 0);
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.starts_with("<svg") && picture.contains("attempt 3"));
}

#[test]
fn run_of_an_enclosed_goal_exits_3() {
    let out = ehpf_sim(&["run", &scenario("enclosed-goal")]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stdout).contains("unreachable"));
}

#[test]
fn bad_input_exits_2_with_one_line_naming_the_problem() {
    let missing = ehpf_sim(&["run", "no-such-file.toml"]);
    assert_eq!(missing.status.code(), Some(2));
    let err = String::from_utf8_lossy(&missing.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("no-such-file.toml"), "{err}");

    let bad_start = ehpf_sim(&["run", "--map", "x.map", "--start", "1,a", "--goal", "2,2"]);
    assert_eq!(bad_start.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad_start.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("--start"), "{err}");

    // A rate the sonar cannot keep up with is refused by name, not run.
    let text = std::fs::read_to_string(scenario("paper-single-obstacle")).unwrap();
    let fast = temp_dir("tests-cli-bad-input").join("fast.toml");
    std::fs::write(&fast, text.replace("rate_hz = 10", "rate_hz = 50")).unwrap();
    let out = ehpf_sim(&["run", fast.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("fast.toml") && err.contains("run.rate_hz"), "{err}");
}

#[test]
fn compare_prints_a_table_and_writes_the_baselines() {
    let json = temp_dir("tests-cli-compare").join("compare.json");
    let out = ehpf_sim(&["compare", &scenario("u-trap"), "--json", json.to_str().unwrap()]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}");
    for row in ["EHPF attempt 1", "optimal", "harmonic_eq1", "attractive_repulsive"] {
        assert!(stdout.contains(row), "no {row} row:\n{stdout}");
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    assert!(v["optimal_length_m"].as_f64().unwrap() > 10.0);
    assert_eq!(v["attractive_repulsive"]["status"], "stuck");
}
