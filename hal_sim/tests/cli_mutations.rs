//! Mutated valid scenario and map files through `ehpf-sim check`: each is accepted (exit 0)
//! or refused as bad input (exit 2) with exactly one line on stderr naming the file; never a
//! panic, a backtrace or another status. Few cases per run (each is a process): proptest's
//! seeds differ from run to run, so the cases add up.

use std::path::Path;
use std::process::Command;

use hal_sim::testkit::{self, temp_dir};
use proptest::prelude::*;

const BIN: &str = env!("CARGO_BIN_EXE_ehpf-sim");

/// Runs `ehpf-sim check FILE` and checks the promise; `named` is what the line must start
/// with (the scenario, or for a bad map the scenario too: it names the map in its field).
fn check_promise(file: &Path) -> Result<(), TestCaseError> {
    let out = Command::new(BIN).arg("check").arg(file).env_remove("RUST_LOG").output();
    let out = out.map_err(|e| TestCaseError::fail(format!("cannot run ehpf-sim: {e}")))?;
    let stderr = String::from_utf8_lossy(&out.stderr);
    let text = std::fs::read_to_string(file).unwrap_or_default();
    prop_assert!(
        !stderr.contains("panicked") && !stderr.contains("internal error"),
        "{stderr}\n{text}"
    );
    match out.status.code() {
        Some(0) => prop_assert!(stderr.is_empty(), "{stderr}"),
        Some(2) => {
            let lines: Vec<&str> = stderr.lines().collect();
            prop_assert_eq!(lines.len(), 1, "{}\n--- input:\n{}", stderr, text);
            let name = file.display().to_string();
            prop_assert!(lines[0].starts_with(&name), "{} does not name {}", lines[0], name);
        }
        other => prop_assert!(false, "exit {other:?}: {stderr}\n--- input:\n{text}"),
    }
    Ok(())
}

/// `text` with `n` edits at `positions`: a byte replaced by one of the `bytes`, or a span cut.
fn mutate(text: &[u8], edits: &[(usize, u8, bool)]) -> Vec<u8> {
    let mut v = text.to_vec();
    for &(at, byte, cut) in edits {
        if v.is_empty() {
            break;
        }
        let i = at % v.len();
        if cut {
            let end = (i + usize::from(byte % 12) + 1).min(v.len());
            v.drain(i..end);
        } else {
            // Mostly characters that matter to TOML and numbers.
            const PICK: &[u8] = b"-0123456789.e=[]\",#\n ax";
            v[i] = PICK[usize::from(byte) % PICK.len()];
        }
    }
    v
}

fn edits() -> impl Strategy<Value = Vec<(usize, u8, bool)>> {
    prop::collection::vec((any::<usize>(), any::<u8>(), any::<bool>()), 1..5)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    #[test]
    fn a_mutated_scenario_is_accepted_or_refused_in_one_line(seed in 0usize..16, e in edits()) {
        let mut seeds: Vec<Vec<u8>> = testkit::shipped_scenarios()
            .iter()
            .map(|p| std::fs::read(p).unwrap_or_default())
            .collect();
        seeds.push(testkit::changing_world_text().into_bytes());
        let dir = temp_dir("cli-mutated-scenario");
        let file = dir.join("mutated.toml");
        std::fs::write(&file, mutate(&seeds[seed % seeds.len()], &e)).unwrap();
        check_promise(&file)?;
    }

    #[test]
    fn a_mutated_map_is_accepted_or_refused_in_one_line(ros in any::<bool>(), e in edits()) {
        let dir = temp_dir("cli-mutated-map");
        let (map, text): (&str, Vec<u8>) = if ros {
            let yaml = b"image: m.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
                         occupied_thresh: 0.65\nfree_thresh: 0.196\n";
            let mut pgm = b"P5\n40 40\n255\n".to_vec();
            pgm.extend(std::iter::repeat_n(255u8, 1600));
            // Mutate the YAML or the image, alternately by the first edit's parity.
            if e[0].0 % 2 == 0 {
                std::fs::write(dir.join("m.pgm"), &pgm).unwrap();
                ("m.yaml", mutate(yaml, &e))
            } else {
                std::fs::write(dir.join("m.pgm"), mutate(&pgm, &e)).unwrap();
                ("m.yaml", yaml.to_vec())
            }
        } else {
            let mut grid = b"type octile\nheight 40\nwidth 40\nmap\n".to_vec();
            for _ in 0..40 {
                grid.extend_from_slice(&[b'.'; 40]);
                grid.push(b'\n');
            }
            ("m.map", mutate(&grid, &e))
        };
        std::fs::write(dir.join(map), text).unwrap();
        let resolution = if ros { String::new() } else { "map_resolution = 0.1\n".to_owned() };
        let scenario = format!(
            "name = \"m\"\n[world]\nmap = \"{map}\"\n{resolution}[robot]\nstart = [1.0, 1.0]\ngoal = [3.0, 3.0]\n"
        );
        let file = dir.join("on-map.toml");
        std::fs::write(&file, scenario).unwrap();
        check_promise(&file)?;
    }
}
