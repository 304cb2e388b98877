//! `ehpf-sim run` loses nothing: output paths are checked before the run, two outputs may not
//! share a file, files are replaced atomically, Ctrl-C writes the report so far as
//! `interrupted`; and the hostile command lines keep the flag they are about in their one line.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use hal_sim::testkit::{self, temp_dir};

const BIN: &str = env!("CARGO_BIN_EXE_ehpf-sim");

fn run(args: &[&str]) -> Output {
    Command::new(BIN).args(args).env_remove("RUST_LOG").output().unwrap()
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// One line on stderr and exit 2.
fn bad_input(out: &Output) -> String {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    err
}

/// The paper's scenario cut to one attempt of `seconds`, in `dir`.
fn short_scenario(dir: &Path, seconds: u32) -> String {
    let text = testkit::paper_text()
        .replace("attempts = 3", "attempts = 1")
        .replace("max_time = 600", &format!("max_time = {seconds}"));
    let file = dir.join("short.toml");
    std::fs::write(&file, text).unwrap();
    file.display().to_string()
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn json_and_svg_to_one_file_is_bad_input_and_nothing_runs_or_is_written() {
    let dir = temp_dir("run-same-file");
    let scenario = short_scenario(&dir, 600);
    let out_file = dir.join("out");
    let same = dir.join(".").join("out");
    let started = Instant::now();
    let out = run(&[
        "run",
        &scenario,
        "--json",
        out_file.to_str().unwrap(),
        "--svg",
        same.to_str().unwrap(),
    ]);
    let err = bad_input(&out);
    assert!(err.contains("--json and --svg both write"), "{err}");
    assert!(started.elapsed() < Duration::from_secs(5), "refused before the run");
    assert_eq!(files_in(&dir), vec!["short.toml"]);
}

#[test]
fn a_bad_output_path_fails_before_the_run_and_leaves_the_other_output_alone() {
    let dir = temp_dir("run-bad-output");
    let scenario = short_scenario(&dir, 600);
    let json = dir.join("run.json");
    std::fs::write(&json, "the previous report").unwrap();
    let out = run(&[
        "run",
        &scenario,
        "--json",
        json.to_str().unwrap(),
        "--svg",
        dir.join("no/such/folder/run.svg").to_str().unwrap(),
    ]);
    let err = bad_input(&out);
    assert!(err.contains("run.svg: cannot write: no folder"), "{err}");
    assert!(out.stdout.is_empty(), "no run: {}", String::from_utf8_lossy(&out.stdout));
    assert_eq!(std::fs::read_to_string(&json).unwrap(), "the previous report");
    // A folder, and a named pipe (which a write would block on), are refused the same way.
    let out = run(&["run", &scenario, "--json", dir.to_str().unwrap()]);
    assert!(bad_input(&out).contains("is a folder"));
    let fifo = dir.join("pipe.json");
    if Command::new("mkfifo").arg(&fifo).status().is_ok_and(|s| s.success()) {
        let out = run(&["run", &scenario, "--json", fifo.to_str().unwrap()]);
        assert!(bad_input(&out).contains("not a regular file"));
    }
}

#[test]
fn outputs_are_replaced_whole_and_no_temporary_file_is_left() {
    let dir = temp_dir("run-atomic");
    let scenario = short_scenario(&dir, 3);
    let json = dir.join("run.json");
    let svg = dir.join("run.svg");
    std::fs::write(&json, "the previous report").unwrap();
    let out =
        run(&["run", &scenario, "--json", json.to_str().unwrap(), "--svg", svg.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3), "3 s is not enough: {}", stderr(&out));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["status"], "timeout");
    assert!(v["odometry_error_m"].as_f64().is_some_and(|e| (0.0..0.01).contains(&e)));
    assert!(std::fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    assert_eq!(files_in(&dir), vec!["run.json", "run.svg", "short.toml"]);
}

#[test]
fn ctrl_c_writes_the_report_so_far_as_interrupted() {
    let dir = temp_dir("run-interrupt");
    // Many long attempts: far more than the second the test waits.
    let text = std::fs::read_to_string(testkit::scenarios_dir().join("u-trap.toml"))
        .unwrap()
        .replace("attempts = 1", "attempts = 100")
        .replace("max_time = 600", "max_time = 86400");
    let scenario = dir.join("long.toml");
    std::fs::write(&scenario, text).unwrap();
    let json = dir.join("run.json");
    let child = Command::new(BIN)
        .args(["run", scenario.to_str().unwrap(), "--json", json.to_str().unwrap()])
        .env_remove("RUST_LOG")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let sent = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(sent.success());
    let out = child.wait_with_output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("interrupted"), "{err}");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["status"], "interrupted");
    assert_eq!(v["reached"], false);
    let attempts = v["attempts"].as_array().unwrap();
    assert!(attempts.len() < 100, "stopped early: {} attempts", attempts.len());
    assert_eq!(attempts.last().unwrap()["status"], "interrupted");
    assert!(v["cycles"].as_u64().unwrap() > 0, "the run so far is in the report");
}

#[test]
fn a_missing_flag_is_named_in_the_one_line() {
    for (args, flag) in [
        (&["run", "--map", "m.yaml", "--start", "1,1"][..], "--goal"),
        (&["run", "--map", "m.yaml", "--goal", "1,1"][..], "--start"),
        (&["run", "--start", "1,1", "--goal", "2,2"][..], "--map"),
        (&["render", "x.toml"][..], "--svg"),
    ] {
        let out = run(args);
        let err = bad_input(&out);
        assert!(err.contains("not provided") && err.contains(flag), "{args:?}: {err}");
    }
}

#[test]
fn a_negative_map_resolution_is_a_bad_value_not_an_unknown_argument() {
    let out = run(&[
        "run",
        "--map",
        "m.map",
        "--start",
        "1,1",
        "--goal",
        "2,2",
        "--map-resolution",
        "-0.5",
    ]);
    let err = bad_input(&out);
    assert!(
        err.contains("--map-resolution: must be a number of metres above zero, got -0.5"),
        "{err}"
    );
}

#[test]
fn a_ring_with_every_transducer_dead_ends_as_a_fault_at_once() {
    let dir = temp_dir("run-all-dead");
    let all: Vec<String> = (0..16).map(|i| i.to_string()).collect();
    let text = format!("{}\n[faults]\ndead = [{}]\n", testkit::paper_text(), all.join(", "));
    let scenario = dir.join("dead.toml");
    std::fs::write(&scenario, text).unwrap();
    let json = dir.join("run.json");
    let out = run(&["run", scenario.to_str().unwrap(), "--json", json.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["status"], "fault");
    assert!(v["sim_time_s"].as_f64().unwrap() <= 2.0);
}
