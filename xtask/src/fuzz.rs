//! `cargo xtask fuzz` (and the CI step): each fuzz target for a bounded time.
//!
//! The targets' bodies are `hal_sim::fuzzing`'s: the scenario parser, both map parsers and
//! the SRF08 driver's byte decoding. With a nightly toolchain and cargo-fuzz
//! (`rustup run nightly cargo fuzz`), each cargo-fuzz target in `fuzz/` runs under libFuzzer
//! for [`SECONDS_PER_TARGET`], from a seed corpus of valid inputs written into
//! `fuzz/corpus/` (not committed); a nightly without cargo-fuzz gets it installed with
//! `cargo install cargo-fuzz --locked`. Without a nightly (rustup cannot fetch one on every
//! machine) the stable stand-in runs instead: `hal_sim/tests/fuzz_inputs.rs`, random and
//! mutated inputs through the same bodies, [`STAND_IN_CASES`] cases per property. Either way a
//! crash fails the step, naming the input to add to that file's `regressions`.
//! `EHPF_FUZZ=stable` forces the stand-in; `EHPF_FUZZ_SECONDS` overrides the time per target.

use std::path::Path;
use std::process::Command;

use crate::{cargo, root, run_env};

/// Seconds each cargo-fuzz target runs in CI.
pub const SECONDS_PER_TARGET: u64 = 30;
/// Cases per property of the stable stand-in.
pub const STAND_IN_CASES: u32 = 1500;
/// The cargo-fuzz targets (`fuzz/fuzz_targets/*.rs`).
pub const TARGETS: [&str; 4] = ["scenario", "movingai", "ros_map", "srf08"];

/// How the fuzzing runs on this machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fuzzer {
    /// cargo-fuzz on the nightly toolchain.
    CargoFuzz,
    /// The proptest-driven stand-in on the stable toolchain.
    Stable,
}

/// What the machine has, for the choice.
#[derive(Clone, Copy, Debug, Default)]
pub struct Probe {
    /// `rustup run nightly cargo --version` works.
    pub nightly: bool,
    /// `rustup run nightly cargo fuzz --version` works.
    pub cargo_fuzz: bool,
    /// `EHPF_FUZZ=stable`.
    pub forced_stable: bool,
}

/// The next step: use a fuzzer, or install cargo-fuzz first.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Step {
    /// Fuzz with this.
    Use(Fuzzer),
    /// `cargo install cargo-fuzz`, then cargo-fuzz (the stand-in if that fails).
    InstallCargoFuzz,
}

/// The choice, from what was probed.
pub fn plan(p: Probe) -> Step {
    match (p.forced_stable, p.nightly, p.cargo_fuzz) {
        (true, _, _) | (false, false, _) => Step::Use(Fuzzer::Stable),
        (false, true, true) => Step::Use(Fuzzer::CargoFuzz),
        (false, true, false) => Step::InstallCargoFuzz,
    }
}

fn runs(program: &str, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .env_remove("CARGO")
        .env_remove("RUSTUP_TOOLCHAIN")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn probe() -> Probe {
    Probe {
        nightly: runs("rustup", &["run", "nightly", "cargo", "--version"]),
        cargo_fuzz: runs("rustup", &["run", "nightly", "cargo", "fuzz", "--version"]),
        forced_stable: std::env::var("EHPF_FUZZ").is_ok_and(|v| v == "stable"),
    }
}

/// Runs every target for its bounded time with the fuzzer this machine has.
pub fn fuzz() -> Result<(), String> {
    let fuzzer = match plan(probe()) {
        Step::Use(f) => f,
        Step::InstallCargoFuzz => {
            println!("==> fuzz: a nightly toolchain but no cargo-fuzz: installing it");
            match cargo(&["install", "cargo-fuzz", "--locked"]) {
                Ok(()) => Fuzzer::CargoFuzz,
                Err(e) => {
                    println!("==> fuzz: {e}; using the stable stand-in");
                    Fuzzer::Stable
                }
            }
        }
    };
    match fuzzer {
        Fuzzer::CargoFuzz => cargo_fuzz(),
        Fuzzer::Stable => stand_in(),
    }
}

fn seconds() -> u64 {
    std::env::var("EHPF_FUZZ_SECONDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(SECONDS_PER_TARGET)
}

/// libFuzzer on each target, from a seed corpus of valid inputs.
fn cargo_fuzz() -> Result<(), String> {
    let dir = root().join("fuzz");
    seed_corpus(&dir)?;
    let time = format!("-max_total_time={}", seconds());
    for target in TARGETS {
        let corpus = format!("corpus/{target}");
        let args = [
            "run",
            "nightly",
            "cargo",
            "fuzz",
            "run",
            target,
            &corpus,
            "--",
            &time,
            "-rss_limit_mb=3072",
            "-max_len=65536",
        ];
        println!("==> (in fuzz/) rustup {}", args.join(" "));
        // The outer cargo's own variables would point cargo-fuzz at the stable toolchain.
        let status = Command::new("rustup")
            .args(args)
            .current_dir(&dir)
            .env_remove("CARGO")
            .env_remove("RUSTC")
            .env_remove("RUSTDOC")
            .env_remove("RUSTUP_TOOLCHAIN")
            .status()
            .map_err(|e| format!("could not start rustup: {e}"))?;
        if !status.success() {
            return Err(format!(
                "fuzz target {target} failed ({status}): the crash input is in \
                 fuzz/artifacts/{target}/; add it to the regressions of \
                 hal_sim/tests/fuzz_inputs.rs"
            ));
        }
    }
    Ok(())
}

/// The stable stand-in: the proptest-driven fuzz file with many cases.
fn stand_in() -> Result<(), String> {
    let cases = STAND_IN_CASES.to_string();
    run_env(
        &crate::cargo_program(),
        &["test", "-q", "-p", "hal_sim", "--test", "fuzz_inputs"],
        &[("EHPF_FUZZ_CASES", &cases)],
    )
}

/// Writes valid inputs for each target into `fuzz/corpus/TARGET/` (kept between runs, not
/// committed): the shipped scenarios, a small map of each kind, an SRF08 conversation.
fn seed_corpus(dir: &Path) -> Result<(), String> {
    let write = |target: &str, name: &str, bytes: &[u8]| -> Result<(), String> {
        let d = dir.join("corpus").join(target);
        std::fs::create_dir_all(&d).map_err(|e| format!("{}: {e}", d.display()))?;
        std::fs::write(d.join(name), bytes).map_err(|e| format!("{}: {e}", d.display()))
    };
    let scenarios = root().join("scenarios");
    let entries =
        std::fs::read_dir(&scenarios).map_err(|e| format!("{}: {e}", scenarios.display()))?;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().is_some_and(|x| x == "toml") {
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            write("scenario", &name, &bytes)?;
        }
    }
    write(
        "movingai",
        "small.map",
        b"type octile\nheight 4\nwidth 5\nmap\n.....\n.@@..\n..T..\n.....\n",
    )?;
    let mut ros = b"image: m.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n\
                    occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        .to_vec();
    ros.push(0);
    ros.extend_from_slice(b"P5\n3 2\n255\n");
    ros.extend_from_slice(&[255, 0, 255, 254, 254, 0]);
    write("ros_map", "small.bin", &ros)?;
    let mut srf = vec![2u8];
    for _ in 0..16 {
        srf.extend_from_slice(&[4, 4, 4, 0x06, 4, 0x00, 0x7B]);
    }
    write("srf08", "ranging.bin", &srf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cargo_fuzz_where_it_is_the_stand_in_elsewhere() {
        let p = |nightly, cargo_fuzz, forced_stable| Probe { nightly, cargo_fuzz, forced_stable };
        assert_eq!(plan(p(true, true, false)), Step::Use(Fuzzer::CargoFuzz));
        assert_eq!(plan(p(true, false, false)), Step::InstallCargoFuzz);
        assert_eq!(plan(p(false, false, false)), Step::Use(Fuzzer::Stable));
        assert_eq!(plan(p(true, true, true)), Step::Use(Fuzzer::Stable), "forced");
    }
}
