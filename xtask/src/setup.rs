//! Setting up a fresh machine: the cross targets, the fallback toolchain and QEMU.
//!
//! Two routes to a cross build (see `shared/notes/cross-compile.md`):
//!
//! 1. **rustup**: `rustup target add` the missing targets; rustup's toolchain carries `rust-lld`.
//! 2. **Debian**: where rustup cannot download, Debian's `rustc-web` with its library source
//!    builds `core` for the target (`-Zbuild-std=core`), linking with `ld.lld`.
//!
//! QEMU comes from Debian's `qemu-system-arm` either way. Where xtask runs as root on Debian
//! or Ubuntu it installs what is missing with apt; elsewhere it stops with the exact command.
//! The decisions are pure functions of what was probed ([`Probe`]), so they are unit-tested
//! without touching the machine. `EHPF_TOOLCHAIN=rustup|debian` forces a route.

use crate::{run, run_env};
use std::path::Path;
use std::process::Command;

/// The targets the firmware is built for.
pub const TARGETS: [&str; 3] =
    ["thumbv7em-none-eabihf", "thumbv6m-none-eabi", "riscv32imac-unknown-none-elf"];

/// Debian packages of the fallback route.
pub const DEBIAN_RUST: [&str; 4] = ["rustc-web", "cargo-web", "rust-web-src", "lld"];
/// Debian package that provides `qemu-system-arm`.
pub const QEMU_PACKAGE: &str = "qemu-system-arm";

/// Debian's rustc of the fallback route.
pub const DEBIAN_RUSTC: &str = "/usr/bin/rustc";
/// Debian's cargo of the fallback route.
pub const DEBIAN_CARGO: &str = "/usr/bin/cargo";
/// Library source that `-Zbuild-std` compiles `core` from.
const DEBIAN_LIBRARY_SRC: &str = "/usr/lib/rustlib/src/rust/library";

/// How the cross builds are made.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Route {
    /// rustup's toolchain with the rustup targets installed.
    Rustup,
    /// Debian's rustc building `core` from source, linking with `ld.lld`.
    Debian,
}

/// What the machine has, as far as the set-up decisions need.
#[derive(Clone, Debug, Default)]
pub struct Probe {
    /// `rustup` runs.
    pub rustup: bool,
    /// Targets `rustup target list --installed` lists.
    pub installed_targets: Vec<String>,
    /// Debian's rustc, cargo, library source and `ld.lld` are all there.
    pub debian_toolchain: bool,
    /// Running as uid 0.
    pub root: bool,
    /// `/etc/os-release` says Debian or Ubuntu (or like them).
    pub debian_like: bool,
    /// apt has package lists (otherwise `apt-get update` comes first).
    pub apt_lists: bool,
    /// `qemu-system-arm --version` runs.
    pub qemu: bool,
}

/// The next step towards a toolchain.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ToolchainStep {
    /// Ready: build with this route.
    Use(Route),
    /// Try `rustup target add` with these; if it fails, [`after_rustup_failed`] decides.
    RustupAdd(Vec<String>),
    /// Install the Debian fallback with these commands, then use [`Route::Debian`].
    Install(Vec<Vec<String>>),
    /// Nothing can be done from here: the message says what to run.
    Stop(String),
}

/// First decision: the rustup route when it is ready or can be made so.
pub fn plan_toolchain(p: &Probe, forced: Option<Route>) -> ToolchainStep {
    match forced {
        Some(Route::Debian) => return plan_debian(p, "EHPF_TOOLCHAIN=debian"),
        Some(Route::Rustup) if !p.rustup => {
            return ToolchainStep::Stop(
                "EHPF_TOOLCHAIN=rustup but `rustup` does not run; install rustup \
                 (https://rustup.rs) or unset EHPF_TOOLCHAIN"
                    .into(),
            );
        }
        _ => {}
    }
    if !p.rustup {
        return plan_debian(p, "rustup is not installed");
    }
    let missing: Vec<String> = TARGETS
        .iter()
        .filter(|t| !p.installed_targets.iter().any(|i| i == *t))
        .map(|t| t.to_string())
        .collect();
    if missing.is_empty() {
        ToolchainStep::Use(Route::Rustup)
    } else {
        ToolchainStep::RustupAdd(missing)
    }
}

/// Second decision, when `rustup target add` failed (no download): the Debian route.
pub fn after_rustup_failed(p: &Probe, forced: Option<Route>) -> ToolchainStep {
    if forced == Some(Route::Rustup) {
        return ToolchainStep::Stop(format!(
            "`rustup target add {}` failed and EHPF_TOOLCHAIN=rustup forbids the Debian \
             route; check the network or unset EHPF_TOOLCHAIN",
            TARGETS.join(" ")
        ));
    }
    plan_debian(p, "`rustup target add` failed")
}

fn plan_debian(p: &Probe, why: &str) -> ToolchainStep {
    if p.debian_toolchain {
        return ToolchainStep::Use(Route::Debian);
    }
    if p.root && p.debian_like {
        return ToolchainStep::Install(apt_commands(&DEBIAN_RUST, p.apt_lists));
    }
    ToolchainStep::Stop(format!(
        "{why}, and the Debian fallback toolchain is not installed. Either run \
         `rustup target add {}`, or (Debian/Ubuntu) `sudo apt-get update && sudo apt-get \
         install -y --no-install-recommends {}`",
        TARGETS.join(" "),
        DEBIAN_RUST.join(" ")
    ))
}

/// The next step towards `qemu-system-arm`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum QemuStep {
    /// It is installed.
    Ready,
    /// Run these commands.
    Install(Vec<Vec<String>>),
    /// Tell the user what to run.
    Stop(String),
}

/// Decides how to get `qemu-system-arm`.
pub fn plan_qemu(p: &Probe) -> QemuStep {
    if p.qemu {
        QemuStep::Ready
    } else if p.root && p.debian_like {
        QemuStep::Install(apt_commands(&[QEMU_PACKAGE], p.apt_lists))
    } else {
        QemuStep::Stop(format!(
            "qemu-system-arm is not installed; run `sudo apt-get update && sudo apt-get \
             install -y --no-install-recommends {QEMU_PACKAGE}` (Debian/Ubuntu), or install \
             your system's QEMU ARM system emulator (it needs the mps2-an386 machine)"
        ))
    }
}

/// `apt-get update` (when there are no package lists yet) and `apt-get install`.
pub fn apt_commands(packages: &[&str], have_lists: bool) -> Vec<Vec<String>> {
    let mut commands = Vec::new();
    if !have_lists {
        commands.push(vec!["apt-get".into(), "update".into()]);
    }
    let mut install: Vec<String> =
        ["apt-get", "install", "-y", "--no-install-recommends"].map(String::from).into();
    install.extend(packages.iter().map(|p| p.to_string()));
    commands.push(install);
    commands
}

/// Looks at the machine.
pub fn probe() -> Probe {
    let rustup_list = Command::new("rustup").args(["target", "list", "--installed"]).output();
    let (rustup, installed_targets) = match rustup_list {
        Ok(out) if out.status.success() => (
            true,
            String::from_utf8_lossy(&out.stdout).lines().map(|l| l.trim().to_string()).collect(),
        ),
        _ => (false, Vec::new()),
    };
    let debian_toolchain =
        [DEBIAN_RUSTC, DEBIAN_CARGO, DEBIAN_LIBRARY_SRC].iter().all(|p| Path::new(p).exists())
            && runs("ld.lld", &["--version"]);
    let os_release = std::fs::read_to_string("/etc/os-release").unwrap_or_default();
    Probe {
        rustup,
        installed_targets,
        debian_toolchain,
        root: is_root(),
        debian_like: is_debian_like(&os_release),
        apt_lists: has_apt_lists(Path::new("/var/lib/apt/lists")),
        qemu: runs("qemu-system-arm", &["--version"]),
    }
}

/// `EHPF_TOOLCHAIN`, if set to a route name.
pub fn forced_route() -> Result<Option<Route>, String> {
    match std::env::var("EHPF_TOOLCHAIN").as_deref() {
        Err(_) | Ok("") => Ok(None),
        Ok("rustup") => Ok(Some(Route::Rustup)),
        Ok("debian") => Ok(Some(Route::Debian)),
        Ok(other) => Err(format!("EHPF_TOOLCHAIN={other}: use `rustup` or `debian`")),
    }
}

/// Makes the cross targets available and returns the route to build with.
pub fn ensure_toolchain() -> Result<Route, String> {
    let forced = forced_route()?;
    let mut p = probe();
    let mut step = plan_toolchain(&p, forced);
    loop {
        match step {
            ToolchainStep::Use(route) => {
                println!("==> cross toolchain: {route:?} route");
                return Ok(route);
            }
            ToolchainStep::RustupAdd(missing) => {
                let mut args = vec!["target", "add"];
                args.extend(missing.iter().map(String::as_str));
                step = match run("rustup", &args) {
                    Ok(()) => ToolchainStep::Use(Route::Rustup),
                    Err(e) => {
                        eprintln!("xtask: {e}; trying the Debian route");
                        after_rustup_failed(&p, forced)
                    }
                };
            }
            ToolchainStep::Install(commands) => {
                run_all(&commands)?;
                p = probe();
                if !p.debian_toolchain {
                    return Err(format!(
                        "installed {} but {DEBIAN_RUSTC}, {DEBIAN_CARGO}, {DEBIAN_LIBRARY_SRC} \
                         or ld.lld is still missing",
                        DEBIAN_RUST.join(" ")
                    ));
                }
                step = ToolchainStep::Use(Route::Debian);
            }
            ToolchainStep::Stop(message) => return Err(message),
        }
    }
}

/// Makes `qemu-system-arm` available.
pub fn ensure_qemu() -> Result<(), String> {
    match plan_qemu(&probe()) {
        QemuStep::Ready => Ok(()),
        QemuStep::Install(commands) => {
            run_all(&commands)?;
            if runs("qemu-system-arm", &["--version"]) {
                Ok(())
            } else {
                Err(format!("installed {QEMU_PACKAGE} but `qemu-system-arm` still does not run"))
            }
        }
        QemuStep::Stop(message) => Err(message),
    }
}

/// Runs apt commands; when an install fails on package lists that were not refreshed first,
/// refreshes them (`apt-get update`) and tries once more.
fn run_all(commands: &[Vec<String>]) -> Result<(), String> {
    // apt-get must not stop to ask a question on a CI machine.
    let env = [("DEBIAN_FRONTEND", "noninteractive")];
    let updated = commands.iter().any(|c| c.get(1).is_some_and(|a| a == "update"));
    for command in commands {
        let Some((program, args)) = command.split_first() else { continue };
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        if let Err(first) = run_env(program, &args, &env) {
            if updated || program != "apt-get" {
                return Err(first);
            }
            run_env("apt-get", &["update"], &env)?;
            run_env(program, &args, &env)?;
        }
    }
    Ok(())
}

fn runs(program: &str, args: &[&str]) -> bool {
    Command::new(program).args(args).output().is_ok_and(|o| o.status.success())
}

fn is_root() -> bool {
    Command::new("id").arg("-u").output().is_ok_and(|o| o.stdout.trim_ascii() == b"0")
}

/// True when `/etc/os-release` text names Debian or Ubuntu in `ID` or `ID_LIKE`.
pub fn is_debian_like(os_release: &str) -> bool {
    os_release.lines().any(|line| {
        let Some((key, value)) = line.split_once('=') else { return false };
        (key == "ID" || key == "ID_LIKE")
            && value.trim_matches('"').split_whitespace().any(|id| id == "debian" || id == "ubuntu")
    })
}

/// True when apt's list folder holds at least one `*_Packages*` index.
fn has_apt_lists(dir: &Path) -> bool {
    std::fs::read_dir(dir).is_ok_and(|entries| {
        entries.flatten().any(|e| e.file_name().to_string_lossy().contains("_Packages"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fresh_debian_root() -> Probe {
        Probe { rustup: true, root: true, debian_like: true, ..Probe::default() }
    }

    #[test]
    fn installed_targets_use_rustup() {
        let p = Probe {
            installed_targets: TARGETS.iter().map(|t| t.to_string()).collect(),
            ..fresh_debian_root()
        };
        assert_eq!(plan_toolchain(&p, None), ToolchainStep::Use(Route::Rustup));
    }

    #[test]
    fn missing_targets_are_added_with_rustup() {
        let p =
            Probe { installed_targets: vec!["thumbv6m-none-eabi".into()], ..fresh_debian_root() };
        assert_eq!(
            plan_toolchain(&p, None),
            ToolchainStep::RustupAdd(vec![
                "thumbv7em-none-eabihf".into(),
                "riscv32imac-unknown-none-elf".into()
            ])
        );
    }

    #[test]
    fn failed_rustup_falls_back_to_installing_debian_rust() {
        let step = after_rustup_failed(&fresh_debian_root(), None);
        let ToolchainStep::Install(commands) = step else { panic!("{step:?}") };
        assert_eq!(commands[0], ["apt-get", "update"]);
        assert_eq!(
            commands[1],
            [
                "apt-get",
                "install",
                "-y",
                "--no-install-recommends",
                "rustc-web",
                "cargo-web",
                "rust-web-src",
                "lld"
            ]
        );
    }

    #[test]
    fn installed_debian_rust_is_used_without_rustup() {
        let p = Probe { rustup: false, debian_toolchain: true, ..Probe::default() };
        assert_eq!(plan_toolchain(&p, None), ToolchainStep::Use(Route::Debian));
        assert_eq!(after_rustup_failed(&p, None), ToolchainStep::Use(Route::Debian));
    }

    #[test]
    fn not_root_stops_with_both_commands() {
        let p = Probe { root: false, ..fresh_debian_root() };
        let ToolchainStep::Stop(message) = after_rustup_failed(&p, None) else { panic!() };
        assert!(message.contains("rustup target add thumbv7em-none-eabihf"), "{message}");
        assert!(message.contains("apt-get install -y --no-install-recommends rustc-web"));
    }

    #[test]
    fn forced_routes_are_obeyed() {
        let p = Probe { debian_toolchain: true, ..fresh_debian_root() };
        assert_eq!(plan_toolchain(&p, Some(Route::Debian)), ToolchainStep::Use(Route::Debian));
        assert!(matches!(after_rustup_failed(&p, Some(Route::Rustup)), ToolchainStep::Stop(_)));
    }

    #[test]
    fn qemu_is_installed_by_apt_as_root_and_named_otherwise() {
        let lists = Probe { apt_lists: true, ..fresh_debian_root() };
        assert_eq!(
            plan_qemu(&lists),
            QemuStep::Install(vec![
                ["apt-get", "install", "-y", "--no-install-recommends", "qemu-system-arm"]
                    .map(String::from)
                    .into()
            ])
        );
        let no_lists = plan_qemu(&fresh_debian_root());
        assert!(matches!(&no_lists, QemuStep::Install(c) if c.len() == 2 && c[0][1] == "update"));
        let user = Probe { root: false, ..fresh_debian_root() };
        let QemuStep::Stop(message) = plan_qemu(&user) else { panic!() };
        assert!(message.contains("apt-get install -y --no-install-recommends qemu-system-arm"));
        let ready = Probe { qemu: true, ..Probe::default() };
        assert_eq!(plan_qemu(&ready), QemuStep::Ready);
    }

    #[test]
    fn os_release_detection() {
        assert!(is_debian_like("PRETTY_NAME=\"Debian GNU/Linux 12\"\nID=debian\n"));
        assert!(is_debian_like("ID=linuxmint\nID_LIKE=\"ubuntu debian\"\n"));
        assert!(is_debian_like("ID=ubuntu\n"));
        assert!(!is_debian_like("ID=fedora\nID_LIKE=\"rhel centos\"\n"));
        assert!(!is_debian_like(""));
    }
}
