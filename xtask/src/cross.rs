//! Cross builds: the firmware for the three targets, the board binaries (QEMU, STM32F4) and
//! the no-panic link.

use crate::setup::{DEBIAN_CARGO, DEBIAN_RUSTC, Route, TARGETS};
use crate::{board_dir, cargo_program, root, run_in, stm32f4_dir};
use std::path::{Path, PathBuf};

/// The board's target (QEMU mps2-an386, Cortex-M4F).
pub const BOARD_TARGET: &str = "thumbv7em-none-eabihf";
/// The board binary `cargo xtask qemu` runs.
pub const BOARD_BIN: &str = "closed_loop";

/// The cargo target folder for `route` in the workspace at `dir`. The Debian route keeps its
/// own, so the two toolchains never invalidate each other's builds.
pub fn target_dir(route: Route, dir: &Path) -> PathBuf {
    match route {
        Route::Rustup => dir.join("target"),
        Route::Debian => dir.join("target").join("debian-build-std"),
    }
}

/// Runs `cargo build --release --target <target> <extra>` in `dir` on `route`.
fn build(route: Route, dir: &Path, target: &str, extra: &[&str]) -> Result<(), String> {
    let target_dir = target_dir(route, dir);
    let target_dir = target_dir.to_string_lossy();
    let mut args = vec!["build", "--release", "--target", target, "--target-dir", &target_dir];
    args.extend_from_slice(extra);
    match route {
        Route::Rustup => run_in(dir, &cargo_program(), &args, &[]),
        Route::Debian => {
            args.push("-Zbuild-std=core");
            let linker_var =
                format!("CARGO_TARGET_{}_LINKER", target.to_uppercase().replace('-', "_"));
            let env = [
                ("RUSTC", DEBIAN_RUSTC),
                ("RUSTC_BOOTSTRAP", "1"),
                (linker_var.as_str(), "ld.lld"),
            ];
            run_in(dir, DEBIAN_CARGO, &args, &env)
        }
    }
}

/// `cargo xtask cross`: firmware for every target, the hal_sim core for the board target, and
/// the STM32F4 board's image.
pub fn cross(route: Route) -> Result<(), String> {
    let root = root();
    for target in TARGETS {
        build(route, &root, target, &["-p", "firmware"])
            .map_err(|e| format!("firmware does not build for {target}: {e}"))?;
    }
    build(route, &root, BOARD_TARGET, &["-p", "hal_sim", "--no-default-features", "--lib"])
        .map_err(|e| format!("the hal_sim core does not build for {BOARD_TARGET}: {e}"))?;
    build_stm32f4(route).map(|_| ())
}

/// The STM32F4 board's binary (`firmware/stm32f4`): the control loop on the real peripherals.
pub const STM32F4_BIN: &str = "ehpf-stm32f4";

/// Builds `firmware/stm32f4`'s image (release, default features: warnings and errors logged)
/// and returns the ELF's path: what `cargo xtask size` measures for the real board.
pub fn build_stm32f4(route: Route) -> Result<PathBuf, String> {
    let dir = stm32f4_dir();
    build(route, &dir, BOARD_TARGET, &["--bin", STM32F4_BIN])
        .map_err(|e| format!("the STM32F4 board does not build: {e}"))?;
    let elf = target_dir(route, &dir).join(BOARD_TARGET).join("release").join(STM32F4_BIN);
    if elf.is_file() { Ok(elf) } else { Err(format!("the build left no ELF at {}", elf.display())) }
}

/// The firmware image: `no_panic` with its default features (every control path, the real
/// drivers, warnings formatted to a byte sink as a board's UART logger would), no simulator.
pub const FIRMWARE_BIN: &str = "no_panic";

/// Builds the firmware image ([`FIRMWARE_BIN`], release) and returns the ELF's path: what
/// `cargo xtask size` budgets flash on.
pub fn build_firmware_image(route: Route) -> Result<PathBuf, String> {
    let dir = board_dir();
    build(route, &dir, BOARD_TARGET, &["--bin", FIRMWARE_BIN])?;
    let elf = target_dir(route, &dir).join(BOARD_TARGET).join("release").join(FIRMWARE_BIN);
    if elf.is_file() { Ok(elf) } else { Err(format!("the build left no ELF at {}", elf.display())) }
}

/// Builds `firmware/qemu`'s closed-loop binary (release) and returns the ELF's path.
pub fn build_board(route: Route) -> Result<PathBuf, String> {
    let dir = board_dir();
    build(route, &dir, BOARD_TARGET, &["--bin", BOARD_BIN])?;
    let elf = target_dir(route, &dir).join(BOARD_TARGET).join("release").join(BOARD_BIN);
    if elf.is_file() {
        Ok(elf)
    } else {
        Err(format!("the build succeeded but {} is missing", elf.display()))
    }
}

/// Clippy on the board crates (`-D warnings`). The Debian route has no clippy: skipped there.
pub fn clippy_board(route: Route) -> Result<(), String> {
    if route == Route::Debian {
        println!("==> board clippy: skipped (the Debian route has no clippy)");
        return Ok(());
    }
    // Default features (closed_loop), then all (no_panic and its panic-never handler).
    for features in [None, Some("--all-features")] {
        let mut args = vec!["clippy", "--release", "--bins", "--lib"];
        args.extend(features);
        args.extend(["--", "-D", "warnings"]);
        run_in(&board_dir(), &cargo_program(), &args, &[])?;
    }
    let args = ["clippy", "--release", "--bins", "--", "-D", "warnings"];
    run_in(&stm32f4_dir(), &cargo_program(), &args, &[])
}

/// `cargo xtask no-panic`: links `src/bin/no_panic.rs` with `panic-never` in release. The
/// panic handler of `panic-never` calls an undefined symbol, so the link fails when any panic
/// path in the linked firmware code survives optimisation; then the panic sites are listed.
pub fn no_panic(route: Route) -> Result<(), String> {
    let dir = board_dir();
    let check = ["--bin", "no_panic", "--features", "panic-never"];
    if build(route, &dir, BOARD_TARGET, &check).is_ok() {
        println!("==> no-panic: the firmware's code paths link without any panic path");
        return Ok(());
    }
    println!("==> no-panic: the link failed; building it with a plain panic handler to find why");
    let sites =
        match build(route, &dir, BOARD_TARGET, &["--bin", "no_panic", "--features", "no-log"]) {
            Ok(()) => {
                let elf =
                    target_dir(route, &dir).join(BOARD_TARGET).join("release").join("no_panic");
                crate::panic_sites::describe(&elf)
            }
            Err(e) => format!("(the diagnostic build failed too: {e})"),
        };
    Err(format!(
        "a panic path survives in the firmware code that firmware/qemu/src/bin/no_panic.rs \
         links. Panic sites (innermost firmware frame):\n{sites}\nReplace each by a \
         non-panicking form: `get`/iterators instead of `x[i]` and slicing, \
         `split_at_mut_checked`, `chunks_exact` only with a size the compiler sees is non-zero, \
         `max`/`min` instead of `clamp` on values that may be NaN or inverted."
    ))
}
