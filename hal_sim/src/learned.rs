//! Learned-state files: what a run learned (the firmware's best stored path and its occupancy
//! memory, [`firmware::control::Learned`]) kept across a restart, so that learning survives
//! it (`ehpf-sim run --save-learned FILE`, `--load-learned FILE`).
//!
//! The format is small, versioned, checksummed and tied to the scenario it came from; every
//! number is little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 8 | magic `EHPFLRN` + NUL |
//! | 2 | format version ([`VERSION`]) |
//! | 8 | the scenario's fingerprint ([`fingerprint`]) |
//! | 4 | memory cell size, metres (f32) |
//! | 4 + 4 | world-lattice index of the memory's cell (0, 0) (i32, i32) |
//! | 4 | memory bytes M (u32), then M bytes of evidence as [`Occupancy::as_bytes`] gives them |
//! | 4 | path points N (u32), then N × (x, y, clearance), metres (f32 each) |
//! | 8 | FNV-1a 64 of every byte before it |
//!
//! A file that is not one, is damaged, of another version or from another scenario is
//! refused with one line saying which; nothing is half loaded.

use std::string::{String, ToString};
use std::vec::Vec;

use firmware::control::Learned;
use firmware::geometry::Vec2;
use firmware::memory::{MAX_PATH_POINTS, PathPoint};
use firmware::occupancy::Occupancy;

use crate::scenario::Scenario;

/// The file's first bytes.
pub const MAGIC: [u8; 8] = *b"EHPFLRN\0";

/// The format version this build writes and reads.
pub const VERSION: u16 = 1;

/// What a run learned, owned, as a file holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct LearnedState {
    /// The scenario it was learned on ([`fingerprint`]).
    pub fingerprint: u64,
    /// The occupancy memory's cell size, metres.
    pub memory_cell_m: f32,
    /// World-lattice index of the memory's cell (0, 0).
    pub origin: (i32, i32),
    /// The memory's evidence, as [`Occupancy::as_bytes`].
    pub memory: Vec<u8>,
    /// The best stored path, start to goal.
    pub path: Vec<PathPoint>,
}

impl LearnedState {
    /// What `learned` holds, for the scenario of `fingerprint`.
    pub fn from_learned(learned: &Learned<'_>, fingerprint: u64) -> Self {
        Self {
            fingerprint,
            memory_cell_m: learned.occupancy.cell_m(),
            origin: learned.occupancy.origin_index(),
            memory: learned.occupancy.as_bytes().to_vec(),
            path: learned.path.to_vec(),
        }
    }

    /// The file's bytes.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(48 + self.memory.len() + 12 * self.path.len());
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&self.fingerprint.to_le_bytes());
        out.extend_from_slice(&self.memory_cell_m.to_le_bytes());
        out.extend_from_slice(&self.origin.0.to_le_bytes());
        out.extend_from_slice(&self.origin.1.to_le_bytes());
        out.extend_from_slice(&len_u32(self.memory.len()).to_le_bytes());
        out.extend_from_slice(&self.memory);
        out.extend_from_slice(&len_u32(self.path.len()).to_le_bytes());
        for p in &self.path {
            for v in [p.position.x, p.position.y, p.clearance_m] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        let sum = fnv1a(&out);
        out.extend_from_slice(&sum.to_le_bytes());
        out
    }

    /// Reads a file's `bytes`, learned on the scenario of `fingerprint`.
    ///
    /// # Errors
    /// One line saying what is wrong: not a learned-state file, damaged (checksum), another
    /// version, another scenario, or fields out of bounds.
    pub fn decode(bytes: &[u8], fingerprint: u64) -> Result<Self, String> {
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err("not an ehpf learned-state file".to_string());
        }
        let Some((body, sum)) = bytes.split_last_chunk::<8>() else {
            return Err("truncated".to_string());
        };
        let mut r = Reader { bytes: body, at: MAGIC.len() };
        let version = u16::from_le_bytes(r.take()?);
        if version != VERSION {
            return Err(format!("format version {version}; this build reads version {VERSION}"));
        }
        if fnv1a(body) != u64::from_le_bytes(*sum) {
            return Err("checksum mismatch: the file is damaged".to_string());
        }
        let made_for = u64::from_le_bytes(r.take()?);
        if made_for != fingerprint {
            return Err(
                "learned on another scenario (world, robot, sonar or planner differ)".to_string()
            );
        }
        let memory_cell_m = f32::from_le_bytes(r.take()?);
        let origin = (i32::from_le_bytes(r.take()?), i32::from_le_bytes(r.take()?));
        let m = u32::from_le_bytes(r.take()?) as usize;
        if m != Occupancy::BYTES {
            return Err(format!(
                "memory of {m} bytes; this build's memory is {}",
                Occupancy::BYTES
            ));
        }
        let memory = r.slice(m)?.to_vec();
        let n = u32::from_le_bytes(r.take()?) as usize;
        if !(2..=MAX_PATH_POINTS).contains(&n) {
            return Err(format!("a path of {n} points; 2 to {MAX_PATH_POINTS} fit"));
        }
        let mut path = Vec::with_capacity(n);
        for _ in 0..n {
            let [x, y, c] = [r.f32()?, r.f32()?, r.f32()?];
            if !(x.is_finite() && y.is_finite() && c.is_finite()) {
                return Err("a path point that is not a finite number".to_string());
            }
            path.push(PathPoint { position: Vec2::new(x, y), clearance_m: c });
        }
        if r.at != body.len() {
            return Err(format!("{} bytes after the path", body.len() - r.at));
        }
        if !(memory_cell_m.is_finite() && memory_cell_m > 0.0) {
            return Err(format!("memory cell size {memory_cell_m} m"));
        }
        Ok(Self { fingerprint: made_for, memory_cell_m, origin, memory, path })
    }
}

/// The scenario's fingerprint: FNV-1a 64 over what learning depends on (the world as written,
/// the robot with its start and goal, the sonar ring, the planner), not its name, faults, seed
/// or limits. A map file changed in place under the same path is not noticed.
pub fn fingerprint(scenario: &Scenario) -> u64 {
    let text = format!(
        "{:?}|{:?}|{:?}|{:?}",
        scenario.world, scenario.robot, scenario.sonar, scenario.planner
    );
    fnv1a(text.as_bytes())
}

/// FNV-1a, 64 bits.
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3))
}

fn len_u32(n: usize) -> u32 {
    u32::try_from(n).unwrap_or(u32::MAX)
}

/// A cursor over a file's bytes.
struct Reader<'b> {
    bytes: &'b [u8],
    at: usize,
}

impl<'b> Reader<'b> {
    fn slice(&mut self, n: usize) -> Result<&'b [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len());
        let Some(end) = end else { return Err("truncated".to_string()) };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let s = self.slice(N)?;
        <[u8; N]>::try_from(s).map_err(|_| "truncated".to_string())
    }

    fn f32(&mut self) -> Result<f32, String> {
        Ok(f32::from_le_bytes(self.take()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> LearnedState {
        let p = |x: f32, y: f32| PathPoint { position: Vec2::new(x, y), clearance_m: 0.4 };
        LearnedState {
            fingerprint: 42,
            memory_cell_m: 0.3,
            origin: (-56, -3),
            memory: (0..Occupancy::BYTES).map(|i| (i * 7 % 251) as u8).collect(),
            path: vec![p(1.0, 1.0), p(2.0, 1.5), p(3.0, 3.0)],
        }
    }

    #[test]
    fn a_state_survives_the_round_trip_bit_for_bit() {
        let s = state();
        let bytes = s.encode();
        assert_eq!(LearnedState::decode(&bytes, 42).unwrap(), s);
    }

    #[test]
    fn every_damaged_or_foreign_file_is_refused_in_one_line() {
        let bytes = state().encode();
        let refused = |b: &[u8], fp: u64| LearnedState::decode(b, fp).unwrap_err();
        assert!(refused(b"hello", 42).contains("not an ehpf learned-state file"));
        assert!(refused(&bytes, 43).contains("another scenario"));
        assert!(refused(&bytes[..bytes.len() - 1], 42).contains("checksum"));
        assert!(
            refused(&bytes[..20], 42).contains("checksum")
                || refused(&bytes[..20], 42).contains("truncated")
        );
        let mut newer = bytes.clone();
        newer[8] = 2;
        assert!(refused(&newer, 42).contains("version 2"));
        // Any single flipped bit past the magic is caught.
        for i in (10..bytes.len()).step_by(97) {
            let mut b = bytes.clone();
            b[i] ^= 0x10;
            let e = refused(&b, 42);
            assert!(!e.contains('\n'), "{e}");
        }
        for n in 0..bytes.len().min(64) {
            assert!(LearnedState::decode(&bytes[..n], 42).is_err());
        }
    }
}
