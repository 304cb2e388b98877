//! The fuzz targets' bodies: the scenario parser, both map parsers and the SRF08 driver's byte decoding, each with the promise it checks.
//!
//! Where it sits: beside the parsers, `std` only, used by the cargo-fuzz targets in `fuzz/`
//! (libFuzzer, on a nightly toolchain) and by their stable stand-in, the proptest-driven
//! `hal_sim/tests/fuzz_inputs.rs` (random and mutated inputs; what `cargo xtask ci` runs for a
//! bounded time where cargo-fuzz cannot). Each function takes any bytes, must not panic, and
//! panics (the fuzzer's signal) only when the promise is broken:
//!
//! - [`scenario`]: any text gives a [`Scenario`] whose world builds and whose setup is either
//!   valid or refused, or one [`ScenarioError`](crate::scenario::ScenarioError) that is one
//!   line naming the file.
//! - [`movingai`] and [`ros`]: any bytes give a map whose cells match its size, or one
//!   [`MapLoadError`](crate::map::MapLoadError) of one line.
//! - [`srf08`]: whatever bytes and faults the bus answers with, the firmware's
//!   [`SonarRing`] reads a range within the SRF08's 11 m, no echo, or `Invalid`, never
//!   panics, and keeps its fault count.
//!
//! A crash input found by the fuzzer becomes a case of `hal_sim/tests/fuzz_inputs.rs`.

use std::path::Path;

use embedded_hal::i2c::{self, ErrorKind, I2c, NoAcknowledgeSource, Operation, SevenBitAddress};
use firmware::drivers::sonar::{MAX_CONFIGURABLE_RANGE_M, Reading, SonarConfig, SonarRing};

use crate::map::{parse_movingai, parse_ros_yaml, ros_map_from_image_bytes};
use crate::scenario::Scenario;
use crate::sim::SimSetup;

/// Panics unless `message` is one non-empty line of printable characters that starts with
/// `prefix`.
fn one_line(message: &str, prefix: &str) {
    assert!(!message.trim().is_empty(), "an empty message");
    assert!(!message.chars().any(char::is_control), "not one printable line: {message:?}");
    assert!(message.starts_with(prefix), "{message:?} does not start with {prefix:?}");
}

/// The scenario parser on `data` as the text of `fuzz.toml` in a folder that does not exist
/// (so a `world.map` finds no file unless it is absolute).
pub fn scenario(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let base = Path::new("/nonexistent-ehpf-fuzz");
    match Scenario::from_toml_str(&text, Path::new("fuzz.toml"), base) {
        Err(e) => one_line(&e.to_string(), "fuzz.toml"),
        Ok(s) => {
            let world = s.world().unwrap_or_else(|e| panic!("a checked scenario must build: {e}"));
            assert!(world.max().x > world.min().x && world.max().y > world.min().y);
            if let Err(e) = SimSetup::from_scenario(&s) {
                let line = format!("{}: {e}", s.source);
                one_line(&line, "fuzz.toml");
            }
            one_line(&s.summary(), "fuzz.toml");
        }
    }
}

/// The MovingAI `.map` parser on `data`, at 0.5 m per cell.
pub fn movingai(data: &[u8]) {
    match parse_movingai(data, 0.5) {
        Ok(m) => {
            let map = m.as_map();
            assert_eq!(map.cells().len(), map.width() * map.height());
        }
        Err(e) => one_line(&e.to_string(), ""),
    }
}

/// The ROS map parsers on `data`: the YAML parser on all of it, then the image decoder on
/// what follows the first NUL (or all of it), as the image of a valid YAML.
pub fn ros(data: &[u8]) {
    if let Err(e) = parse_ros_yaml(data) {
        one_line(&e.to_string(), "");
    }
    let image =
        data.iter().position(|&b| b == 0).map_or(data, |i| data.get(i + 1..).unwrap_or(&[]));
    let yaml = b"image: map.pgm\nresolution: 0.05\norigin: [-1.0, -2.0, 0.0]\nnegate: 0\n\
                 occupied_thresh: 0.65\nfree_thresh: 0.196\n";
    let meta = parse_ros_yaml(yaml).unwrap_or_else(|e| panic!("the fixed YAML must parse: {e}"));
    match ros_map_from_image_bytes(&meta, image) {
        Ok(m) => {
            let map = m.as_map();
            assert_eq!(map.cells().len(), map.width() * map.height());
        }
        Err(e) => one_line(&e.to_string(), ""),
    }
}

/// An I2C bus that answers from fuzz bytes: each transaction takes one byte deciding whether
/// it fails (and how), and each read fills its buffer from the bytes that follow; once the
/// bytes run out every read is zeros.
#[derive(Debug)]
struct FuzzBus<'d> {
    data: &'d [u8],
}

impl FuzzBus<'_> {
    fn next(&mut self) -> u8 {
        let (first, rest) = self.data.split_first().map_or((0, &[][..]), |(f, r)| (*f, r));
        self.data = rest;
        first
    }
}

impl i2c::ErrorType for FuzzBus<'_> {
    type Error = ErrorKind;
}

impl I2c<SevenBitAddress> for FuzzBus<'_> {
    fn transaction(
        &mut self,
        _address: SevenBitAddress,
        operations: &mut [Operation<'_>],
    ) -> Result<(), Self::Error> {
        match self.next() % 16 {
            0 => return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Address)),
            1 => return Err(ErrorKind::NoAcknowledge(NoAcknowledgeSource::Data)),
            2 => return Err(ErrorKind::Bus),
            3 => return Err(ErrorKind::Other),
            _ => {}
        }
        for op in operations {
            if let Operation::Read(buf) = op {
                for b in buf.iter_mut() {
                    *b = self.next();
                }
            }
        }
        Ok(())
    }
}

/// The SRF08 driver over a bus answering with `data`: the ring started, then every group
/// fired and collected for as many rounds as the bytes last (at most 64).
pub fn srf08(data: &[u8]) {
    let (&groups_byte, rest) = data.split_first().unwrap_or((&4, &[]));
    let groups = [1usize, 2, 4, 8][usize::from(groups_byte % 4)];
    let cfg = SonarConfig { groups, ..SonarConfig::default() };
    let Ok(mut ring) = SonarRing::<_, 16>::new(FuzzBus { data: rest }, cfg) else { return };
    let most = f32::from(1101u16) / 100.0;
    assert!(most >= MAX_CONFIGURABLE_RANGE_M - 0.01);
    for _ in 0..64 {
        for g in 0..groups {
            assert!(ring.start_group(g).is_ok(), "group {g} of {groups} exists");
            let Ok(readings) = ring.collect_group(g) else { continue };
            for (i, r) in readings.iter() {
                assert!(i < 16 && i % groups == g, "transducer {i} is not in group {g}");
                if let Some(Reading::Range(m)) = r {
                    assert!((0.0..=most).contains(&m), "transducer {i}: impossible range {m}");
                }
            }
        }
        if ring.fault_count() == u32::MAX {
            break;
        }
    }
    let bus = ring.release();
    let _ = bus.data.len();
}
