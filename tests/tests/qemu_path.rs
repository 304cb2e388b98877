//! The emulated chip drives the host's path bit for bit.
//!
//! `cargo xtask qemu` runs the firmware on QEMU's Cortex-M4F (`firmware/qemu`, binary
//! `closed_loop`: `hal_sim::sim::paper_world` and `SimSetup::paper` on a 64 × 64 grid) and
//! writes every cycle's pose to `target/qemu-path.txt` (one line per cycle, all attempts in
//! order: `xxxxxxxx yyyyyyyy hhhhhhhh`, the hex f32 bits of x, y and heading) and its
//! `PathDigest` to `target/qemu-digest.txt` (`value cycles`, the value in hex). `cargo xtask
//! ci` then runs this file with `-- --include-ignored` and `EHPF_QEMU_PATH` /
//! `EHPF_QEMU_DIGEST` naming them. The comparison is ignored in a plain `cargo test`, which
//! has no chip output; the checks of the comparison itself always run.

use std::sync::OnceLock;

use hal_sim::sim::{self, PathDigest, SimSetup};
use hal_sim::testkit::{PoseBits, pose_bits};

/// Parses the chip's path file, naming the line of anything malformed.
fn parse_path(text: &str) -> Result<Vec<PoseBits>, String> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, line)| {
            let words: Vec<&str> = line.split_whitespace().collect();
            let field = |k: usize, name: &str| -> Result<u32, String> {
                let w = words.get(k).ok_or_else(|| format!("line {}: no {name}", i + 1))?;
                u32::from_str_radix(w, 16)
                    .map_err(|e| format!("line {}: {name} `{w}` is not 32-bit hex: {e}", i + 1))
            };
            if words.len() != 3 {
                return Err(format!(
                    "line {}: {} fields, expected 3: `{line}`",
                    i + 1,
                    words.len()
                ));
            }
            Ok((field(0, "x")?, field(1, "y")?, field(2, "heading")?))
        })
        .collect()
}

/// Parses the chip's digest file: `value cycles`, the value in hex.
fn parse_digest(text: &str) -> Result<(u64, u64), String> {
    let words: Vec<&str> = text.split_whitespace().collect();
    let [value, cycles] = words.as_slice() else {
        return Err(format!("digest: expected `value cycles`, found `{}`", text.trim()));
    };
    let value = u64::from_str_radix(value, 16)
        .map_err(|e| format!("digest: value `{value}` is not 64-bit hex: {e}"))?;
    let cycles = cycles.parse().map_err(|e| format!("digest: cycles `{cycles}`: {e}"))?;
    Ok((value, cycles))
}

/// Shows a pose's bits and value.
fn show((x, y, h): PoseBits) -> String {
    format!(
        "{x:08x} {y:08x} {h:08x} ({}, {}, {} rad)",
        f32::from_bits(x),
        f32::from_bits(y),
        f32::from_bits(h)
    )
}

/// Compares the chip's path and digest with the host's, naming the first differing cycle.
fn compare(
    host: &[PoseBits],
    host_digest: &PathDigest,
    chip: &[PoseBits],
    chip_digest: (u64, u64),
) -> Result<(), String> {
    if let Some((i, (h, c))) = host.iter().zip(chip).enumerate().find(|(_, (h, c))| h != c) {
        return Err(format!(
            "cycle {i} (line {}) differs: host {}, chip {}",
            i + 1,
            show(*h),
            show(*c)
        ));
    }
    if host.len() != chip.len() {
        return Err(format!(
            "the paths agree for {} cycles, then the host has {} cycles and the chip {}",
            host.len().min(chip.len()),
            host.len(),
            chip.len()
        ));
    }
    let host_digest = (host_digest.value(), host_digest.cycles());
    if host_digest != chip_digest {
        return Err(format!(
            "every pose agrees but the digests differ (attempt ends?): host {:016x} over {} \
             cycles, chip {:016x} over {}",
            host_digest.0, host_digest.1, chip_digest.0, chip_digest.1
        ));
    }
    Ok(())
}

/// The host's run of the chip's setup: every cycle's pose bits, all attempts in order, and
/// its digest (run once per test binary).
fn host_run() -> (Vec<PoseBits>, PathDigest) {
    static RUN: OnceLock<(Vec<PoseBits>, PathDigest)> = OnceLock::new();
    RUN.get_or_init(run_host).clone()
}

fn run_host() -> (Vec<PoseBits>, PathDigest) {
    let world = sim::paper_world().unwrap_or_else(|e| panic!("paper world: {e}"));
    let out = sim::run_recorded(&world, &SimSetup::paper())
        .unwrap_or_else(|e| panic!("host simulation: {e}"));
    let poses = pose_bits(&out).concat();
    (poses, out.digest)
}

/// Reads the file named by environment variable `var`.
fn read_named(var: &str) -> String {
    let path = std::env::var(var).unwrap_or_else(|_| {
        panic!("{var} is not set: run `cargo xtask qemu` then `cargo xtask ci` (which sets it)")
    });
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{var}={path}: {e}"))
}

/// Writes poses in the chip's path-file format.
fn format_path(poses: &[PoseBits]) -> String {
    poses.iter().map(|(x, y, h)| format!("{x:08x} {y:08x} {h:08x}\n")).collect()
}

#[test]
#[ignore = "needs the QEMU run's output: `cargo xtask ci` runs it with --include-ignored"]
fn the_chip_path_is_the_host_path_bit_for_bit() {
    let chip = parse_path(&read_named("EHPF_QEMU_PATH")).unwrap_or_else(|e| panic!("{e}"));
    let chip_digest =
        parse_digest(&read_named("EHPF_QEMU_DIGEST")).unwrap_or_else(|e| panic!("{e}"));
    assert!(!chip.is_empty(), "the chip's path file has no cycles");
    let (host, host_digest) = host_run();
    if let Err(e) = compare(&host, &host_digest, &chip, chip_digest) {
        panic!("the chip's path differs from the host's: {e}");
    }
}

#[test]
fn one_flipped_bit_on_one_line_is_found_at_its_cycle() {
    let (host, digest) = host_run();
    let d = (digest.value(), digest.cycles());
    assert_eq!(d.1, host.len() as u64, "one digest pose per cycle");
    let text = format_path(&host);
    let same = parse_path(&text).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(compare(&host, &digest, &same, d), Ok(()));

    // Tamper with the last bit of one line's heading, in the text as the chip writes it.
    let k = host.len() / 2;
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let (x, y, h) = host[k];
    lines[k] = format!("{x:08x} {y:08x} {:08x}", h ^ 1);
    let tampered = parse_path(&lines.join("\n")).unwrap_or_else(|e| panic!("{e}"));
    let err = compare(&host, &digest, &tampered, d).unwrap_err();
    assert!(err.starts_with(&format!("cycle {k} ")), "{err}");

    // A lower bit of x, then y, on the first line.
    for flip in [(1, 0), (0, 1)] {
        let mut t = host.clone();
        t[0].0 ^= flip.0;
        t[0].1 ^= flip.1;
        let err = compare(&host, &digest, &t, d).unwrap_err();
        assert!(err.starts_with("cycle 0 "), "{err}");
    }
}

#[test]
fn a_short_path_or_another_digest_fails() {
    let (host, digest) = host_run();
    let d = (digest.value(), digest.cycles());
    let short = &host[..host.len() - 1];
    let err = compare(&host, &digest, short, d).unwrap_err();
    assert!(err.contains("then the host has"), "{err}");
    assert!(compare(&host, &digest, &host, (d.0 ^ 1, d.1)).is_err());
    assert!(compare(&host, &digest, &host, (d.0, d.1 + 1)).is_err());
}

#[test]
fn the_files_parse_as_xtask_writes_them() {
    let path = "41200000 41300000 00000000\n3f800000 bf800000 40490fdb\n";
    assert_eq!(
        parse_path(path),
        Ok(vec![(0x4120_0000, 0x4130_0000, 0), (0x3f80_0000, 0xbf80_0000, 0x4049_0fdb)])
    );
    assert!(parse_path("41200000 41300000\n").unwrap_err().starts_with("line 1:"));
    assert!(parse_path("41200000 41300000 0000000g\n").unwrap_err().contains("heading"));
    assert_eq!(parse_digest("cab922f8b7b44768 1116\n"), Ok((0xcab9_22f8_b7b4_4768, 1116)));
    assert!(parse_digest("cab922f8b7b44768\n").is_err());
}
