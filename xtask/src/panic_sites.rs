//! Where the panics are, when the no-panic link fails.
//!
//! Builds `no_panic` again with an ordinary panic handler (`--features no-log`), disassembles
//! it (`llvm-objdump`) for calls to panicking functions and the branches that lead to them,
//! and symbolises those addresses with their inlined frames (`llvm-symbolizer`), so the report
//! names the firmware's file and line. Both tools come from Debian's `llvm` package; without
//! them the report says so and the check still fails on its own.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

/// Call sites in a disassembly: every `bl`/`b` to a function whose name says it panics, and
/// every branch to such a call (a shared "landing" call that several checks jump to).
pub fn panic_sites(disassembly: &str) -> Vec<u64> {
    let insns: Vec<(u64, &str, Option<u64>, &str)> =
        disassembly.lines().filter_map(parse_instruction).collect();
    let calls: BTreeSet<u64> = insns
        .iter()
        .filter(|(_, mnemonic, _, callee)| mnemonic.starts_with('b') && is_panicking(callee))
        .map(|(addr, ..)| *addr)
        .collect();
    let mut sites: BTreeSet<u64> = calls.clone();
    for (addr, mnemonic, target, _) in &insns {
        if (mnemonic.starts_with('b') || mnemonic.starts_with("cb"))
            && target.is_some_and(|t| calls.contains(&t))
        {
            sites.insert(*addr);
        }
    }
    sites.into_iter().collect()
}

/// A panicking function of `core` (the entry of one: no `+offset`), by its name, demangled
/// (`core::panicking::panic_fmt`) or not (`_RNvNtCs..._4core9panicking9panic_fmt`).
fn is_panicking(symbol: &str) -> bool {
    let in_core = symbol.starts_with("core::") || symbol.contains("4core");
    in_core && !symbol.contains('+') && (symbol.contains("panic") || symbol.contains("_fail"))
}

/// `    15fe:      bhi.w   0x7372 <sym+0x2ce>   @ imm = #23920` → (0x15fe, "bhi.w",
/// Some(0x7372), "sym+0x2ce").
fn parse_instruction(line: &str) -> Option<(u64, &str, Option<u64>, &str)> {
    let (addr, rest) = line.trim_start().split_once(':')?;
    let addr = u64::from_str_radix(addr.trim(), 16).ok()?;
    let mut words = rest.split_whitespace();
    let mnemonic = words.next()?;
    let target = words
        .next()
        .and_then(|w| w.strip_prefix("0x"))
        .and_then(|h| u64::from_str_radix(h, 16).ok());
    let symbol = rest.split_once('<').and_then(|(_, s)| s.split_once('>')).map_or("", |(s, _)| s);
    Some((addr, mnemonic, target, symbol))
}

/// `llvm-symbolizer -i` output (function and `file:line:col` lines, a blank line after each
/// address) → for each address with a frame in the firmware's own source (`firmware/src/`),
/// that innermost firmware frame and the function it calls into; addresses outside the
/// firmware (the board binary's own code) are left out.
pub fn innermost_firmware_frames(symbolized: &str) -> Vec<String> {
    let mut out = BTreeSet::new();
    for block in symbolized.split("\n\n") {
        let lines: Vec<&str> = block.lines().collect();
        let frames: Vec<(&str, &str)> =
            lines.chunks(2).filter_map(|c| Some((*c.first()?, *c.get(1)?))).collect();
        let Some((function, location)) =
            frames.iter().find(|(_, loc)| loc.contains("/firmware/src/")).copied()
        else {
            continue;
        };
        let function = tidy(function);
        let via = frames.first().map(|(f, _)| tidy(f)).unwrap_or_default();
        if via == function {
            out.insert(format!("{location} in {function}"));
        } else {
            out.insert(format!("{location} in {function} (via {via})"));
        }
    }
    out.into_iter().collect()
}

/// A readable function name: no hash suffix, legacy-mangling escapes undone.
fn tidy(function: &str) -> String {
    let function = match function.rsplit_once("::h") {
        Some((head, hash)) if hash.len() == 16 && hash.chars().all(|c| c.is_ascii_hexdigit()) => {
            head
        }
        _ => function,
    };
    [
        ("$LT$", "<"),
        ("$GT$", ">"),
        ("$C$", ","),
        ("$u20$", " "),
        ("$u5b$", "["),
        ("$u5d$", "]"),
        ("$RF$", "&"),
        ("..", "::"),
    ]
    .iter()
    .fold(function.to_string(), |s, (from, to)| s.replace(from, to))
}

/// The panic sites of `elf`, one `file:line:col in function` per line, or why they could not
/// be listed.
pub fn describe(elf: &Path) -> String {
    let disassembly = match Command::new("llvm-objdump")
        .args(["-d", "--no-show-raw-insn", "-C"])
        .arg(elf)
        .output()
    {
        Ok(out) if out.status.success() => String::from_utf8_lossy(&out.stdout).into_owned(),
        _ => {
            return "(to list the panic sites, install llvm-objdump and llvm-symbolizer: \
                     `apt-get install -y --no-install-recommends llvm`)"
                .into();
        }
    };
    let sites = panic_sites(&disassembly);
    if sites.is_empty() {
        return "(no call to a panicking function found in the diagnostic build)".into();
    }
    let mut symbolizer = Command::new("llvm-symbolizer");
    symbolizer.args(["-i", "-C", "-e"]).arg(elf);
    symbolizer.args(sites.iter().map(|a| format!("{a:#x}")));
    match symbolizer.output() {
        Ok(out) if out.status.success() => {
            let frames = innermost_firmware_frames(&String::from_utf8_lossy(&out.stdout));
            if frames.is_empty() {
                "(no panic site inside firmware/src: look at firmware/qemu/src/bin/no_panic.rs)"
                    .into()
            } else {
                frames.join("\n")
            }
        }
        _ => format!(
            "panic call sites at {} (install llvm-symbolizer for file and line)",
            sites.iter().map(|a| format!("{a:#x}")).collect::<Vec<_>>().join(", ")
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DISASSEMBLY: &str = "\
00001360 <main>:
    1374:      \tbvc.w\t0x7372 <$t+0x2ce>       @ imm = #24570
    1380:      \tbl\t0x2000 <firmware::grid::helper>
    13fe:      \tbeq.w\t0x7372 <$t+0x2ce>       @ imm = #24432
    1400:      \tb\t0x1380 <main+0x20>
    1404:      \tbne\t0x1360 <no_panic::main+0x20>
    1408:      \tbl\t0x1360 <no_panic::cycle>
    7372:      \tbl\t0xbc1e <core::panicking::panic_fmt> @ imm = #18600
    bef0:      \tbl\t0xbc20 <core::slice::index::slice_end_index_len_fail>
";

    #[test]
    fn finds_panic_calls_and_the_branches_to_them() {
        assert_eq!(panic_sites(DISASSEMBLY), [0x1374, 0x13fe, 0x7372, 0xbef0]);
    }

    #[test]
    fn picks_the_innermost_firmware_frame() {
        let symbolized = "\
core::slice::<impl [T]>::split_at_mut::h52a30c2c08890eb9
/rustc/abc/library/core/src/slice/mod.rs:1989:21
firmware::solver::coarse_half_sweep::h1335c9acde1a00f4
/work/main/firmware/src/solver.rs:619:31
no_panic::cycle::h22c72e52e02811f6
/work/main/firmware/qemu/src/bin/no_panic.rs:72:32

firmware::solver::prepare::h2e623371c9c75610
/work/main/firmware/src/solver.rs:530:36

cortex_m::asm::wfi::h2e623371c9c75611
/root/.cargo/registry/src/x/cortex-m-0.7.10/src/asm.rs:90:14
no_panic::main::h2e623371c9c75612
/work/main/firmware/qemu/src/bin/no_panic.rs:100:1

";
        assert_eq!(
            innermost_firmware_frames(symbolized),
            [
                "/work/main/firmware/src/solver.rs:530:36 in firmware::solver::prepare",
                "/work/main/firmware/src/solver.rs:619:31 in firmware::solver::coarse_half_sweep \
                 (via core::slice::<impl [T]>::split_at_mut)",
            ]
        );
    }
}
