//! `cargo xtask`: the project's one entry point for checks.
//!
//! - `cargo xtask ci`: everything CI runs — format check, clippy with `-D warnings`, all
//!   host tests, the `no_std` builds, `ehpf-sim bench maps --quick`, then the chip: `cross`,
//!   the QEMU run with its timing and memory budgets, and the no-panic check. Prints how long
//!   each step took.
//! - `cargo xtask cross`: `firmware` for thumbv7em-none-eabihf, thumbv6m-none-eabi and
//!   riscv32imac-unknown-none-elf (release, no std, no alloc), the `hal_sim` core for
//!   thumbv7em, and the STM32F4 board's image (`firmware/stm32f4`). Adds missing rustup
//!   targets, or falls back to Debian's Rust (see `setup`).
//! - `cargo xtask qemu`: builds and runs `firmware/qemu`'s `closed_loop` in
//!   `qemu-system-arm` (mps2-an386), prints instructions per cycle and phase, writes the path
//!   to `target/qemu-path.txt`, and fails on a non-zero exit or a timing-budget overrun.
//! - `cargo xtask size`: static RAM, stack high-water mark and flash of the board binary
//!   against the memory budgets, and the STM32F4 board's image against the same budgets.
//! - `cargo xtask no-panic`: links the firmware's code paths with `panic-never` (release);
//!   the link fails if any panic path survives.
//! - `cargo xtask fuzz`: the fuzz targets (scenario parser, map parsers, SRF08 decoding) for
//!   a bounded time each: cargo-fuzz on nightly, else the stable stand-in (`fuzz.rs`).
//!
//! Every budget is a named constant in `budget.rs`. Each step prints what it runs; the first
//! failure stops the run with a non-zero status and a message saying what failed or what to
//! install.

mod budget;
mod cross;
mod fuzz;
mod panic_sites;
mod qemu;
mod setup;
mod size;

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

const USAGE: &str = "usage: cargo xtask <ci | cross | qemu | size | no-panic | fuzz>";

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("ci") => ci(),
        Some("cross") => setup::ensure_toolchain().and_then(cross::cross),
        Some("qemu") => {
            board().and_then(|run| all([qemu::check_outcome(&run), qemu::check_timing(&run)]))
        }
        Some("size") => board().and_then(|run| {
            let route = setup::ensure_toolchain()?;
            let image = cross::build_firmware_image(route)?;
            let stm32f4 = cross::build_stm32f4(route)?;
            size::check_memory(&run, &image, &stm32f4)
        }),
        Some("no-panic") => setup::ensure_toolchain().and_then(cross::no_panic),
        Some("fuzz") => fuzz::fuzz(),
        Some("help") | Some("--help") | Some("-h") | None => {
            println!("{USAGE}");
            Ok(())
        }
        Some(other) => Err(format!("unknown xtask `{other}`; {USAGE}")),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("xtask: {message}");
            ExitCode::FAILURE
        }
    }
}

/// The workspace root (the folder above `xtask/`).
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The board crate's folder (its own workspace).
fn board_dir() -> PathBuf {
    root().join("firmware").join("qemu")
}

/// The STM32F4 board crate's folder (its own workspace).
fn stm32f4_dir() -> PathBuf {
    root().join("firmware").join("stm32f4")
}

/// The cargo that runs this xtask (rustup's, normally).
fn cargo_program() -> String {
    std::env::var("CARGO").unwrap_or_else(|_| "cargo".into())
}

/// Runs `cargo` with `args` in the workspace root; an error names the failed command.
fn cargo(args: &[&str]) -> Result<(), String> {
    run_in(&root(), &cargo_program(), args, &[])
}

/// Runs `program` with `args` in the workspace root.
fn run(program: &str, args: &[&str]) -> Result<(), String> {
    run_in(&root(), program, args, &[])
}

/// Runs `program` with `args` and extra environment `env` in the workspace root.
fn run_env(program: &str, args: &[&str], env: &[(&str, &str)]) -> Result<(), String> {
    run_in(&root(), program, args, env)
}

/// Runs `program` in `dir`; an error names the command and how it ended.
fn run_in(dir: &Path, program: &str, args: &[&str], env: &[(&str, &str)]) -> Result<(), String> {
    let shown = format!("{program} {}", args.join(" "));
    println!("==> {shown}");
    let status = Command::new(program)
        .args(args)
        .envs(env.iter().copied())
        .current_dir(dir)
        .status()
        .map_err(|e| format!("could not start `{program}`: {e}"))?;
    if status.success() { Ok(()) } else { Err(format!("`{shown}` failed ({status})")) }
}

/// Builds the board binary, makes sure QEMU is there and runs it once.
fn board() -> Result<qemu::BoardRun, String> {
    let route = setup::ensure_toolchain()?;
    let elf = cross::build_board(route)?;
    setup::ensure_qemu()?;
    qemu::run(&elf)
}

/// `Ok` when every result is, else all their messages.
fn all(results: impl IntoIterator<Item = Result<(), String>>) -> Result<(), String> {
    let errors: Vec<String> = results.into_iter().filter_map(Result::err).collect();
    if errors.is_empty() { Ok(()) } else { Err(errors.join("\nxtask: ")) }
}

/// Times each CI step and prints the table at the end.
struct Steps {
    start: Instant,
    done: Vec<(&'static str, f64, bool)>,
}

impl Steps {
    fn run<T>(
        &mut self,
        name: &'static str,
        f: impl FnOnce() -> Result<T, String>,
    ) -> Result<T, String> {
        println!("==> ci step: {name}");
        let start = Instant::now();
        let result = f();
        self.done.push((name, start.elapsed().as_secs_f64(), result.is_ok()));
        result.map_err(|e| format!("ci step `{name}`: {e}"))
    }

    fn print(&self) {
        println!("==> ci timings");
        for (name, secs, ok) in &self.done {
            println!("    {name:<22} {secs:>7.1} s  {}", if *ok { "ok" } else { "FAILED" });
        }
        println!("    {:<22} {:>7.1} s", "total", self.start.elapsed().as_secs_f64());
    }
}

fn ci() -> Result<(), String> {
    let mut steps = Steps { start: Instant::now(), done: Vec::new() };
    let result = ci_steps(&mut steps);
    steps.print();
    result?;
    println!("==> ci: all checks passed");
    Ok(())
}

fn ci_steps(s: &mut Steps) -> Result<(), String> {
    s.run("fmt", || {
        cargo(&["fmt", "--all", "--", "--check"])?;
        // The board crates are their own workspaces, so the root's `--all` does not reach them.
        for dir in [board_dir(), stm32f4_dir()] {
            run_in(&dir, &cargo_program(), &["fmt", "--", "--check"], &[])?;
        }
        Ok(())
    })?;
    s.run("clippy", || cargo(&["clippy", "--workspace", "--all-targets", "--", "-D", "warnings"]))?;
    // The firmware and the simulator core must build without std.
    s.run("no_std host builds", || {
        cargo(&["build", "-p", "firmware"])?;
        cargo(&["build", "-p", "hal_sim", "--no-default-features", "--lib"])
    })?;
    s.run("tests", || cargo(&["test", "--workspace", "--all-targets"]))?;
    s.run("doctests", || cargo(&["test", "--workspace", "--doc"]))?;
    // The real-map benchmark's CI sample, on the dev build the tests just made (no extra
    // compile; about a minute on two cores), with the maps read in place from ../shared/maps.
    s.run("bench maps --quick", || {
        cargo(&[
            "run", "-q", "-p", "hal_sim", "--bin", "ehpf-sim", "--", "bench", "maps", "--quick",
        ])
    })?;

    // The parsers and the SRF08 decoding under a fuzzer, for a bounded time.
    s.run("fuzz", fuzz::fuzz)?;

    // The chip. Every check below runs and reports, so one run shows every budget.
    let route = s.run("set-up", setup::ensure_toolchain)?;
    s.run("cross", || cross::cross(route))?;
    s.run("board clippy", || cross::clippy_board(route))?;
    let board = s.run("qemu closed loop", || {
        let elf = cross::build_board(route)?;
        setup::ensure_qemu()?;
        qemu::run(&elf)
    });
    let mut results = Vec::new();
    match &board {
        Ok(run) => {
            results.push(s.run("goal reached", || qemu::check_outcome(run)));
            results.push(s.run("timing budget", || qemu::check_timing(run)));
            results.push(s.run("memory budget", || {
                let image = cross::build_firmware_image(route)?;
                size::check_memory(run, &image, &cross::build_stm32f4(route)?)
            }));
            results.push(s.run("host/chip path", qemu::compare_with_host));
        }
        Err(e) => results.push(Err(e.clone())),
    }
    results.push(s.run("no-panic", || cross::no_panic(route)));
    all(results)
}
