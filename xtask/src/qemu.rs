//! Runs the board binary in `qemu-system-arm` and reads its report.
//!
//! The binary prints one record per line (`firmware/qemu/src/report.rs` owns the format):
//! `calibrate`, `cycle`, `point`, `digest`, `stack`, `result`; anything else (`log ...`) is
//! passed through. For the host/chip comparison the path goes to `target/qemu-path.txt`, one
//! point (a cycle's pose) per line as the hex bits of its f32 x, y and heading
//! (`xxxxxxxx yyyyyyyy hhhhhhhh`), and the `hal_sim::sim::PathDigest` to
//! `target/qemu-digest.txt` (`value cycles`, the value in hex).

use crate::budget::{
    CYCLE_INSTRUCTIONS_HARD, CYCLE_INSTRUCTIONS_TARGET, INSTRUCTIONS_PER_TICK,
    INSTRUCTIONS_PER_TICK_TOLERANCE, QEMU_TIMEOUT_S, SENSE_MEAN_INSTRUCTIONS_TARGET,
    SETUP_INSTRUCTIONS_TARGET, verdict,
};
use crate::root;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The phases of a control cycle, as the board names them.
pub const PHASES: [&str; 6] = ["sense", "setup", "route", "solve", "trace", "follow"];

/// One control cycle's instruction counts.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cycle {
    /// Instructions per phase, in [`PHASES`] order.
    pub phases: [u64; 6],
    /// SOR sweeps of the solve phase.
    pub sweeps: u64,
}

impl Cycle {
    /// Instructions of the whole cycle.
    pub fn total(&self) -> u64 {
        self.phases.iter().sum()
    }
}

/// What one run of the board binary reported.
#[derive(Clone, Debug, Default)]
pub struct BoardRun {
    /// The ELF that ran.
    pub elf: PathBuf,
    /// Calibration loop: (instructions, ticks).
    pub calibration: Option<(u64, u64)>,
    /// Every control cycle, in order.
    pub cycles: Vec<Cycle>,
    /// Path points as f32 bits (x, y, heading; heading 0 when not printed).
    pub points: Vec<(u32, u32, u32)>,
    /// The path digest: (value, cycles).
    pub digest: Option<(u64, u64)>,
    /// Stack high-water mark of the whole run, bytes.
    pub stack_used_bytes: Option<u64>,
    /// Stack high-water mark after start-up (the control cycles), bytes.
    pub stack_run_bytes: Option<u64>,
    /// The `result` record: goal reached.
    pub reached: Option<bool>,
    /// QEMU's exit status (the binary's semihosting exit code).
    pub exit_code: Option<i32>,
}

/// Runs `elf` in QEMU under `timeout` and parses its records; an error only when QEMU could
/// not run to an end (see [`check_outcome`] for how the run ended).
pub fn run(elf: &Path) -> Result<BoardRun, String> {
    let args = qemu_args(elf);
    println!("==> timeout {QEMU_TIMEOUT_S} qemu-system-arm {}", args.join(" "));
    let output = Command::new("timeout")
        .args(["--kill-after=5", &QEMU_TIMEOUT_S.to_string(), "qemu-system-arm"])
        .args(&args)
        .output()
        .map_err(|e| {
            format!("could not start `timeout qemu-system-arm`: {e} (needs coreutils and QEMU)")
        })?;
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    // Per-cycle records go to the files below; everything else is shown.
    for line in stdout.lines().filter(|l| !l.starts_with("point ") && !l.starts_with("cycle ")) {
        println!("    | {line}");
    }
    write(&output_file(), &stdout)?;
    if !stderr.trim().is_empty() {
        eprintln!("{stderr}");
    }
    let mut run = parse(&stdout)?;
    run.elf = elf.to_path_buf();
    run.exit_code = output.status.code();
    if matches!(run.exit_code, Some(124) | Some(137)) {
        return Err(format!("QEMU did not finish in {QEMU_TIMEOUT_S} s (hung or too slow)"));
    }
    write_path(&run)?;
    println!("==> path: {} points written to {}", run.points.len(), path_file().display());
    Ok(run)
}

/// Fails unless the board binary exited 0 after reporting that the goal was reached.
pub fn check_outcome(run: &BoardRun) -> Result<(), String> {
    match (run.exit_code, run.reached) {
        (Some(0), Some(true)) => Ok(()),
        (Some(0), _) => Err("QEMU exited 0 but no `result reached=1` record was printed".into()),
        (Some(code), Some(false)) => {
            Err(format!("the board binary exited with status {code}: goal not reached"))
        }
        (Some(code), _) => Err(format!(
            "the board binary exited with status {code} before its result (panic or fault; \
             see its output above)"
        )),
        (None, _) => Err("QEMU was killed by a signal".into()),
    }
}

/// The QEMU command line for `elf` (mps2-an386, semihosting to stdout, exact instruction
/// counting).
pub fn qemu_args(elf: &Path) -> Vec<String> {
    let fixed = [
        "-cpu",
        "cortex-m4",
        "-machine",
        "mps2-an386",
        "-nographic",
        "-semihosting-config",
        "enable=on,target=native",
        "-icount",
        "shift=0,align=off,sleep=off",
        "-kernel",
    ];
    let mut args: Vec<String> = fixed.iter().map(|s| s.to_string()).collect();
    args.push(elf.to_string_lossy().into_owned());
    args
}

/// Parses the records of a board run; other lines are ignored.
pub fn parse(text: &str) -> Result<BoardRun, String> {
    let mut run = BoardRun::default();
    for (number, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        let Some(kind) = words.next() else { continue };
        let fields: Vec<(&str, &str)> = words.filter_map(|w| w.split_once('=')).collect();
        let get = |key: &str| -> Result<&str, String> {
            fields.iter().find(|(k, _)| *k == key).map(|(_, v)| *v).ok_or_else(|| {
                format!("line {}: `{kind}` record without `{key}=`: {line}", number + 1)
            })
        };
        let num = |key: &str| -> Result<u64, String> {
            let v = get(key)?;
            v.parse().map_err(|_| format!("line {}: `{key}={v}` is not a number", number + 1))
        };
        let hex = |key: &str| -> Result<u64, String> {
            let v = get(key)?;
            u64::from_str_radix(v, 16)
                .map_err(|_| format!("line {}: `{key}={v}` is not hex", number + 1))
        };
        let bits = |key: &str| -> Result<u32, String> {
            let v = hex(key)?;
            u32::try_from(v).map_err(|_| format!("line {}: `{key}=` is wider than f32", number + 1))
        };
        match kind {
            "calibrate" => run.calibration = Some((num("instructions")?, num("ticks")?)),
            "cycle" => {
                let mut cycle = Cycle { sweeps: num("sweeps")?, ..Cycle::default() };
                for (slot, phase) in cycle.phases.iter_mut().zip(PHASES) {
                    *slot = num(phase)?;
                }
                run.cycles.push(cycle);
            }
            "point" => {
                let heading = if get("h").is_ok() { bits("h")? } else { 0 };
                run.points.push((bits("x")?, bits("y")?, heading));
            }
            "digest" => run.digest = Some((hex("value")?, num("cycles")?)),
            "stack" => {
                run.stack_used_bytes = Some(num("used_bytes")?);
                run.stack_run_bytes = num("run_bytes").ok();
            }
            "result" => run.reached = Some(num("reached")? == 1),
            _ => {}
        }
    }
    Ok(run)
}

/// Instructions per SysTick tick from the calibration record; an error if it is missing or
/// strays from the factor every count relies on.
pub fn check_calibration(run: &BoardRun) -> Result<f64, String> {
    let (instructions, ticks) = run.calibration.ok_or("the board printed no `calibrate` record")?;
    if ticks == 0 {
        return Err("calibration loop took 0 SysTick ticks: SysTick is not counting".into());
    }
    let factor = instructions as f64 / ticks as f64;
    let off = (factor / INSTRUCTIONS_PER_TICK - 1.0).abs();
    if off > INSTRUCTIONS_PER_TICK_TOLERANCE {
        return Err(format!(
            "measured {factor:.3} instructions per SysTick tick, expected {INSTRUCTIONS_PER_TICK} \
             (is QEMU run with `-icount shift=0`?)"
        ));
    }
    Ok(factor)
}

/// Worst and mean instructions per phase and per cycle, against the timing budget.
pub fn check_timing(run: &BoardRun) -> Result<(), String> {
    let factor = check_calibration(run)?;
    println!("==> timing ({} cycles; {factor:.3} instructions per SysTick tick)", run.cycles.len());
    if run.cycles.is_empty() {
        return Err("the board printed no `cycle` record".into());
    }
    let n = run.cycles.len() as f64;
    for (i, phase) in PHASES.iter().enumerate() {
        let worst = run.cycles.iter().map(|c| c.phases[i]).max().unwrap_or(0);
        let mean = run.cycles.iter().map(|c| c.phases[i] as f64).sum::<f64>() / n;
        // Issue 11's targets for two phases (reported; only the whole cycle has a hard limit).
        let target = match *phase {
            "setup" => format!(
                "; worst vs target {SETUP_INSTRUCTIONS_TARGET}: {}",
                verdict(worst, SETUP_INSTRUCTIONS_TARGET, u64::MAX)
            ),
            "sense" => {
                let m = mean.round() as u64;
                format!(
                    "; mean vs target {SENSE_MEAN_INSTRUCTIONS_TARGET}: {}",
                    verdict(m, SENSE_MEAN_INSTRUCTIONS_TARGET, u64::MAX)
                )
            }
            _ => String::new(),
        };
        println!("    {phase:<7} worst {worst:>11}  mean {mean:>13.0} instructions{target}");
    }
    let (worst_index, worst) =
        run.cycles.iter().map(Cycle::total).enumerate().max_by_key(|(_, t)| *t).unwrap_or((0, 0));
    let over = run.cycles.iter().filter(|c| c.total() > CYCLE_INSTRUCTIONS_HARD).count();
    let over_target = run.cycles.iter().filter(|c| c.total() > CYCLE_INSTRUCTIONS_TARGET).count();
    let mean = run.cycles.iter().map(|c| c.total() as f64).sum::<f64>() / n;
    let sweeps = run.cycles.iter().map(|c| c.sweeps).max().unwrap_or(0);
    println!(
        "    cycle   worst {worst:>11}  mean {mean:>13.0} instructions; max {sweeps} SOR sweeps"
    );
    println!(
        "    worst cycle (index {worst_index}) {worst} vs target {CYCLE_INSTRUCTIONS_TARGET} and \
         budget {CYCLE_INSTRUCTIONS_HARD}: {}; {over_target} cycles over the target, {over} \
         over the budget (all cycles in {})",
        verdict(worst, CYCLE_INSTRUCTIONS_TARGET, CYCLE_INSTRUCTIONS_HARD),
        output_file().display()
    );
    if worst > CYCLE_INSTRUCTIONS_HARD {
        return Err(format!(
            "{over} control cycles exceed the budget of {CYCLE_INSTRUCTIONS_HARD} instructions \
             (10 Hz at 168 MHz with a CPI margin of 1.5); the worst, cycle {worst_index}, takes \
             {worst}"
        ));
    }
    Ok(())
}

/// Where the chip's path is written.
pub fn path_file() -> PathBuf {
    root().join("target").join("qemu-path.txt")
}

/// Where the board's whole output is kept (every `cycle` and `point` record).
pub fn output_file() -> PathBuf {
    root().join("target").join("qemu-output.txt")
}

/// Where the chip's path digest is written.
pub fn digest_file() -> PathBuf {
    root().join("target").join("qemu-digest.txt")
}

fn write_path(run: &BoardRun) -> Result<(), String> {
    let text: String =
        run.points.iter().map(|(x, y, h)| format!("{x:08x} {y:08x} {h:08x}\n")).collect();
    write(&path_file(), &text)?;
    match run.digest {
        Some((value, cycles)) => write(&digest_file(), &format!("{value:016x} {cycles}\n")),
        None => Ok(()),
    }
}

fn write(file: &Path, text: &str) -> Result<(), String> {
    if let Some(dir) = file.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    std::fs::write(file, text).map_err(|e| format!("cannot write {}: {e}", file.display()))
}

/// The host test that compares the host simulation's path with [`path_file`], bit for bit.
const HOST_COMPARISON_TEST: &str = "qemu_path";

/// Runs the host/chip comparison test once it exists; until then says so and passes.
///
/// The test (`tests/tests/qemu_path.rs`, `#[ignore]` so a plain `cargo test` skips it) runs
/// the host simulation of the paper scenario (`hal_sim::sim::run_recorded(&paper_world()?,
/// &SimSetup::paper())`) and compares its per-cycle poses, bit for bit, with the file named by
/// `EHPF_QEMU_PATH` (the format of [`path_file`]) and its `PathDigest` with the one in
/// `EHPF_QEMU_DIGEST` ([`digest_file`]).
pub fn compare_with_host() -> Result<(), String> {
    let test = root().join("tests").join("tests").join(format!("{HOST_COMPARISON_TEST}.rs"));
    if !test.is_file() {
        println!("==> host/chip path: skipped, {} does not exist yet", test.display());
        return Ok(());
    }
    let (path, digest) = (path_file(), digest_file());
    crate::run_env(
        &crate::cargo_program(),
        &["test", "-p", "ehpf-tests", "--test", HOST_COMPARISON_TEST, "--", "--include-ignored"],
        &[
            ("EHPF_QEMU_PATH", &path.to_string_lossy()),
            ("EHPF_QEMU_DIGEST", &digest.to_string_lossy()),
        ],
    )
    .map_err(|e| format!("the chip's path differs from the host's: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SAMPLE: &str = "\
calibrate instructions=20000000 ticks=500000
log INFO firmware::control: segment 1
cycle index=0 sense=100 setup=700 route=300 solve=9000 trace=400 follow=50 sweeps=12
cycle index=1 sense=120 setup=0 route=0 solve=7000 trace=300 follow=40 sweeps=9
point index=0 x=41200000 y=41300000
point index=1 x=3f800000 y=bf800000 h=40490fdb
digest value=952eb134a219f963 cycles=2
stack used_bytes=5120 size_bytes=4190208 run_bytes=4000
result reached=1 cycles=2
";

    #[test]
    fn parses_every_record_kind_and_skips_logs() {
        let run = parse(SAMPLE).unwrap();
        assert_eq!(run.calibration, Some((20_000_000, 500_000)));
        assert_eq!(run.cycles.len(), 2);
        assert_eq!(run.cycles[0], Cycle { phases: [100, 700, 300, 9000, 400, 50], sweeps: 12 });
        assert_eq!(run.cycles[1].total(), 7460);
        assert_eq!(
            run.points,
            [(0x4120_0000, 0x4130_0000, 0), (0x3f80_0000, 0xbf80_0000, 0x4049_0fdb)]
        );
        assert_eq!(f32::from_bits(run.points[1].1), -1.0);
        assert_eq!(run.digest, Some((0x952e_b134_a219_f963, 2)));
        assert_eq!(run.stack_used_bytes, Some(5120));
        assert_eq!(run.stack_run_bytes, Some(4000));
        assert_eq!(run.reached, Some(true));
        assert!(check_timing(&run).is_ok());
        assert!(check_outcome(&BoardRun { exit_code: Some(0), ..run.clone() }).is_ok());
        let failed = BoardRun { exit_code: Some(1), reached: Some(false), ..run.clone() };
        assert!(check_outcome(&failed).unwrap_err().contains("goal not reached"));
        let crashed = BoardRun { exit_code: Some(1), reached: None, ..run };
        assert!(check_outcome(&crashed).unwrap_err().contains("panic or fault"));
    }

    #[test]
    fn malformed_records_name_the_line_and_field() {
        let e = parse("cycle index=0 sense=1 setup=0 route=0 solve=x trace=0 follow=0 sweeps=0")
            .unwrap_err();
        assert!(e.contains("line 1") && e.contains("solve=x"), "{e}");
        let e = parse("point index=0 x=zz y=0").unwrap_err();
        assert!(e.contains("x=zz"), "{e}");
        let e = parse("stack size_bytes=4").unwrap_err();
        assert!(e.contains("used_bytes"), "{e}");
    }

    #[test]
    fn an_overrun_cycle_fails_the_timing_check() {
        let mut run = parse(SAMPLE).unwrap();
        run.cycles[1].phases[3] = CYCLE_INSTRUCTIONS_HARD;
        let e = check_timing(&run).unwrap_err();
        assert!(e.contains("1 control cycles exceed the budget") && e.contains("cycle 1,"), "{e}");
    }

    #[test]
    fn a_drifting_instruction_counter_fails() {
        let mut run = parse(SAMPLE).unwrap();
        run.calibration = Some((20_000_000, 400_000));
        assert!(check_calibration(&run).unwrap_err().contains("50.000"));
        run.calibration = Some((20_000_000, 0));
        assert!(check_calibration(&run).is_err());
        run.calibration = None;
        assert!(check_timing(&run).is_err());
    }
}
