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

/// The lengths of the attempts of the JSON report at `path`.
fn attempt_lengths(path: &std::path::Path) -> Vec<f64> {
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap();
    let attempts = v["attempts"].as_array().unwrap();
    attempts.iter().map(|a| a["path_length_m"].as_f64().unwrap()).collect()
}

#[test]
fn learning_survives_a_restart_through_a_learned_state_file() {
    let dir = temp_dir("tests-cli-learned");
    let (state, first, second) =
        (dir.join("paper.learned"), dir.join("first.json"), dir.join("second.json"));
    let paper = scenario("paper-single-obstacle");
    let s = state.to_str().unwrap();
    let out = ehpf_sim(&["run", &paper, "--json", first.to_str().unwrap(), "--save-learned", s]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let before = attempt_lengths(&first);
    let best = before.iter().copied().fold(f64::INFINITY, f64::min);
    // A new run, loading it and saving over it: its first attempt is already an improved one.
    let out = ehpf_sim(&[
        "run",
        &paper,
        "--json",
        second.to_str().unwrap(),
        "--load-learned",
        s,
        "--save-learned",
        s,
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let after = attempt_lengths(&second);
    assert!(
        after[0] < before[0] - 0.5,
        "no better than a fresh first attempt: {after:?} {before:?}"
    );
    for (i, len) in after.iter().enumerate() {
        assert!(*len <= best * 1.02, "attempt {} {len} m after a best of {best} m", i + 1);
    }
}

#[test]
fn a_damaged_foreign_or_unreadable_learned_state_file_is_refused_in_one_line() {
    let dir = temp_dir("tests-cli-learned-bad");
    let state = dir.join("paper.learned");
    let s = state.to_str().unwrap();
    let paper = scenario("paper-single-obstacle");
    let out = ehpf_sim(&["run", &paper, "--save-learned", s]);
    assert_eq!(out.status.code(), Some(0));
    let good = std::fs::read(&state).unwrap();
    let refused = |file: &str, scenario: &str, why: &str| {
        let out = ehpf_sim(&["run", scenario, "--load-learned", file]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(stderr.contains("--load-learned") && stderr.contains(why), "{stderr}");
    };
    refused(s, &scenario("cluttered-room"), "another scenario");
    let mut damaged = good.clone();
    damaged[good.len() / 2] ^= 1;
    let damaged_path = dir.join("damaged.learned");
    std::fs::write(&damaged_path, &damaged).unwrap();
    refused(damaged_path.to_str().unwrap(), &paper, "checksum");
    refused(dir.to_str().unwrap(), &paper, "not a regular file");
    refused(dir.join("missing").to_str().unwrap(), &paper, "No such file");
    let toml = dir.join("not.learned");
    std::fs::write(&toml, "name = \"x\"\n").unwrap();
    refused(toml.to_str().unwrap(), &paper, "not an ehpf learned-state file");
    // A run that reaches nothing leaves the file as it was.
    let out = ehpf_sim(&["run", &scenario("enclosed-goal"), "--save-learned", s]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("nothing learned"));
    assert_eq!(std::fs::read(&state).unwrap(), good);
}
