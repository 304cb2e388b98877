//! Where a wave enters the memory from beyond its edge: the edge cells in the order of their
//! straight-line distance to a point, without searching the edge for each key.
//!
//! A goal outside the memory (or, with the goal inside, the place where the wave first left
//! it) starts every edge cell at `base` plus its distance to that point. Along one side of the
//! memory the distance to a point grows with the distance from the point's foot on that side,
//! so each side is walked by two cursors, one each way from the foot, and the next cell to seed
//! is the nearest of the eight cursors' heads: a wave visits each edge cell once.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; every cursor only moves forward, at most
//! [`MEMORY_SIDE`] cells.

use crate::geometry::{Vec2, distance};
use crate::occupancy::{MEMORY_SIDE, MemCell, Occupancy};

/// The memory's four sides, each once: (south, north, west, east). West and east leave out
/// the corner cells, which south and north hold.
const SIDES: usize = 4;

/// Cells on side `side`.
fn side_len(side: usize) -> usize {
    if side < 2 { MEMORY_SIDE } else { MEMORY_SIDE - 2 }
}

/// Cell `i` of side `side`.
fn side_cell(mem: &Occupancy, side: usize, i: usize) -> Option<MemCell> {
    let last = MEMORY_SIDE - 1;
    match side {
        0 => mem.cell(i, 0),
        1 => mem.cell(i, last),
        2 => mem.cell(0, i + 1),
        3 => mem.cell(last, i + 1),
        _ => None,
    }
}

/// The edge cells of a memory in order of their key: `base` plus the distance to `from` in
/// units of `unit_m`, rounded.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct EdgeSeeds {
    from: Vec2,
    base: u32,
    unit_m: f32,
    /// Per side, the next index walking down from the foot (`-1`: done) and walking up from
    /// above it (the side's length: done).
    down: [i16; SIDES],
    up: [i16; SIDES],
}

impl EdgeSeeds {
    /// No seeds at all.
    pub(super) const fn none() -> Self {
        Self {
            from: Vec2::new(0.0, 0.0),
            base: 0,
            unit_m: 1.0,
            down: [-1; SIDES],
            up: [MEMORY_SIDE as i16; SIDES],
        }
    }

    /// The edge of `mem` seeded from `from` at `base`; cursors stand at each side's foot.
    pub(super) fn new(mem: &Occupancy, from: Vec2, base: u32, unit_m: f32) -> Self {
        let mut s = Self { from, base, unit_m, down: [-1; SIDES], up: [0; SIDES] };
        let cell = mem.cell_m();
        let origin = mem.origin_m();
        for (side, (down, up)) in s.down.iter_mut().zip(s.up.iter_mut()).enumerate() {
            // The foot's index along the side: the cell whose centre is nearest `from`.
            let (along, offset) =
                if side < 2 { (from.x - origin.x, 0.0) } else { (from.y - origin.y, 1.0) };
            let len = side_len(side);
            let f = crate::geometry::floor(along / cell) - offset;
            let foot = if f.is_finite() { f.clamp(0.0, (len - 1) as f32) as i16 } else { 0 };
            *down = foot;
            *up = foot + 1;
        }
        s
    }

    /// The key of edge cell `c`.
    fn key_of(&self, mem: &Occupancy, c: MemCell) -> u32 {
        let units = libm::roundf(distance(mem.centre(c), self.from) / self.unit_m);
        let units = if units.is_finite() && units < 1e9 { units as u32 } else { u32::MAX / 2 };
        self.base.saturating_add(units)
    }

    /// The head of cursor `k` (sides' down cursors 0..4, up cursors 4..8).
    fn head(&self, mem: &Occupancy, k: usize) -> Option<(MemCell, u32)> {
        let side = k % SIDES;
        let i = if k < SIDES { self.down.get(side) } else { self.up.get(side) };
        let i = usize::try_from(*i?).ok().filter(|&i| i < side_len(side))?;
        let c = side_cell(mem, side, i)?;
        Some((c, self.key_of(mem, c)))
    }

    fn advance(&mut self, k: usize) {
        let side = k % SIDES;
        if k < SIDES {
            if let Some(d) = self.down.get_mut(side) {
                *d = d.saturating_sub(1).max(-1);
            }
        } else if let Some(u) = self.up.get_mut(side) {
            *u = u.saturating_add(1).min(MEMORY_SIDE as i16);
        }
    }

    /// The smallest key still to seed (`u32::MAX`: none left).
    pub(super) fn next_key(&self, mem: &Occupancy) -> u32 {
        (0..2 * SIDES)
            .filter_map(|k| self.head(mem, k))
            .map(|(_, key)| key)
            .min()
            .unwrap_or(u32::MAX)
    }

    /// Takes the next edge cell whose key is at most `key` (with its key); `None` when none
    /// is left at or below `key`.
    pub(super) fn take_at_most(&mut self, mem: &Occupancy, key: u32) -> Option<(MemCell, u32)> {
        for k in 0..2 * SIDES {
            if let Some((c, at)) = self.head(mem, k).filter(|&(_, at)| at <= key) {
                self.advance(k);
                return Some((c, at));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::vec::Vec;

    fn memory() -> Occupancy {
        let mut m = Occupancy::new();
        m.reset(0.3, Vec2::new(5.0, 5.0)).unwrap();
        m
    }

    /// Every edge cell, with its key, in the order the seeds give them.
    fn drain(mem: &Occupancy, from: Vec2) -> Vec<(MemCell, u32)> {
        let mut s = EdgeSeeds::new(mem, from, 10, 0.15);
        let mut out = Vec::new();
        loop {
            let key = s.next_key(mem);
            if key == u32::MAX {
                break;
            }
            while let Some(x) = s.take_at_most(mem, key) {
                out.push(x);
            }
        }
        out
    }

    #[test]
    fn every_edge_cell_comes_once_in_the_order_of_its_distance() {
        let mem = memory();
        let o = mem.origin_m();
        let side = MEMORY_SIDE as f32 * mem.cell_m();
        for from in [
            o + Vec2::new(-3.0, 7.0),
            o + Vec2::new(side + 1.0, side + 4.0),
            o + Vec2::new(0.5 * side, -20.0),
            o + Vec2::new(0.2 * side, 0.7 * side),
            o + Vec2::new(0.0, 0.0),
        ] {
            let seeds = drain(&mem, from);
            assert_eq!(seeds.len(), 4 * MEMORY_SIDE - 4, "from {from:?}");
            let mut cells: Vec<_> = seeds.iter().map(|&(c, _)| (c.col(), c.row())).collect();
            cells.sort_unstable();
            cells.dedup();
            assert_eq!(cells.len(), 4 * MEMORY_SIDE - 4, "each edge cell once, from {from:?}");
            assert!(seeds.windows(2).all(|w| w[0].1 <= w[1].1), "keys never fall, from {from:?}");
            for &(c, key) in &seeds {
                let want = 10 + libm::roundf(distance(mem.centre(c), from) / 0.15) as u32;
                assert_eq!(key, want);
            }
        }
    }
}
