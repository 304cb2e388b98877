//! The correction-scheme multigrid that accelerates the fine grid's SOR: the coarse levels,
//! their operator, restriction, prolongation and the V-cycle.
//!
//! **Levels.** Each level halves the one above it (rounding up) down to [`COARSEST_SIDE`]
//! cells a side, all packed into [`MAX_COARSE_CELLS`] cells of scratch; a grid whose
//! hierarchy does not fit gets none and is solved by plain SOR.
//!
//! **The coarse operator.** A coarse cell stands for a 2×2 block of the level above. A face
//! between two blocks is open if any fine face across it joins two free cells, so walls one
//! cell thick survive coarsening; a block's coupling to fixed cells is the count of fine
//! edges to them (the Galerkin term), so a single-cell source or sink stays a weak Dirichlet
//! condition instead of swelling into a fixed block. Each cell's faces and Dirichlet count
//! are packed into one code byte; the correction equation at a coarse cell I reads
//! `diag_I u_I − Σ_{open J} u_J = b_I` with `diag_I` = open faces + Dirichlet edges.
//!
//! **The V-cycle** ([`Solver::coarse_correction`]): the fine residual, already summed over
//! 2×2 blocks onto the first level by the residual pass, is passed down level by level
//! (restriction: block sums of the residual), the coarsest level is relaxed to convergence,
//! and on the way up each level adds its coarser correction to its blocks (prolongation:
//! piecewise constant) and takes [`COARSE_POST_SWEEPS`] red-black sweeps; the fine grid then
//! gets the first level's correction on every free cell of each block, and the solve loop
//! follows with [`FINE_SWEEPS`] red-black sweeps of the fine grid.

use super::{Budget, Solver};
use crate::grid::{CellKind, RowPlanes, bits_of, full_row};

/// Most coarse levels below the fine grid.
pub const MAX_COARSE_LEVELS: usize = 8;

/// Cells of coarse-level scratch: the whole 64×64 hierarchy (32² + 16² + 8² + 4²).
pub const MAX_COARSE_CELLS: usize = 1360;

/// Coarsening stops at a level with at most this many cells on its longer side.
pub const COARSEST_SIDE: usize = 4;

/// Largest ω the multigrid smooths with: above about 1.6 red-black SOR stops damping the
/// rough error the coarse grids cannot see and the cycle diverges (measured on 64×64).
pub const MULTIGRID_MAX_OMEGA: f32 = 1.5;

/// Red-black sweeps on the coarsest level per cycle, per cell of its longer side.
const COARSEST_SWEEPS_PER_SIDE: usize = 4;

/// Fine-grid smoothing sweeps after each coarse correction.
pub(super) const FINE_SWEEPS: usize = 2;

/// Smoothing sweeps on each intermediate coarse level before its correction from below:
/// none measured best (the level then passes its right-hand side straight down).
const COARSE_PRE_SWEEPS: usize = 0;
/// Smoothing sweeps on each intermediate coarse level after its correction from below.
const COARSE_POST_SWEEPS: usize = 2;

/// Largest Dirichlet-edge count a coarse code holds (6 bits).
const MAX_DIRICHLET_EDGES: u8 = 63;

/// One coarse level: its size and where its cells start in the packed scratch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct Level {
    w: usize,
    h: usize,
    offset: usize,
}

impl Level {
    fn cells(&self) -> usize {
        self.w * self.h
    }
    fn range(&self) -> core::ops::Range<usize> {
        self.offset..self.offset + self.cells()
    }
}

impl<const W: usize, const H: usize> Solver<W, H> {
    /// The coarse levels below a W×H grid that fit the scratch, and how many there are.
    pub(super) const fn hierarchy() -> ([Level; MAX_COARSE_LEVELS], usize) {
        let mut levels = [Level { w: 0, h: 0, offset: 0 }; MAX_COARSE_LEVELS];
        let mut depth = 0;
        let (mut w, mut h, mut offset) = (W, H, 0);
        // One turn per level slot (`for` and `get_mut` are not allowed in a const fn).
        let mut free: &mut [Level] = &mut levels;
        while let [slot, rest @ ..] = free {
            if w <= COARSEST_SIDE && h <= COARSEST_SIDE {
                break;
            }
            (w, h) = (w.div_ceil(2), h.div_ceil(2));
            // Saturating: a huge grid simply does not fit, and const evaluation never
            // overflows.
            if offset + w.saturating_mul(h) > MAX_COARSE_CELLS {
                // The rest does not fit: no multigrid at all rather than a deep coarsest level.
                depth = 0;
                break;
            }
            *slot = Level { w, h, offset };
            offset += w * h;
            depth += 1;
            free = rest;
        }
        (levels, depth)
    }

    /// Work of one multigrid cycle after its residual pass, in cell visits.
    pub(super) fn cycle_cost(&self) -> usize {
        let fine = W * H;
        // Prolongation and smoothing on the fine grid.
        let mut cost = fine * (1 + FINE_SWEEPS);
        for (i, level) in self.levels.iter().take(self.depth).enumerate() {
            let passes = if i + 1 == self.depth {
                COARSEST_SWEEPS_PER_SIDE * level.w.max(level.h)
            } else {
                COARSE_PRE_SWEEPS + COARSE_POST_SWEEPS + 2
            };
            cost += passes * level.cells();
        }
        cost
    }

    /// Fills the coarse codes of every level: the first from the fine kinds, each further
    /// one from the level above.
    pub(super) fn build_codes(&mut self, kinds: &[[CellKind; W]; H]) {
        self.first_level_codes(kinds);
        for i in 1..self.depth {
            if !self.coarser_codes(i) {
                break;
            }
        }
    }

    /// The codes of the first coarse level from the fine kinds.
    fn first_level_codes(&mut self, kinds: &[[CellKind; W]; H]) {
        let Some(first) = self.levels.first().copied() else { return };
        let Some(codes) = self.coarse_code.get_mut(first.range()) else { return };
        if first.w == 0 {
            // Never: a level is at least one cell wide. Seen here, `chunks_exact_mut` cannot
            // panic.
            return;
        }
        if W <= 64 {
            first_codes_by_rows(kinds, codes, first.w);
        } else {
            first_codes_by_cells(kinds, codes, first.w);
        }
    }

    /// The codes of coarse level `i` from those of level `i − 1`; false if the levels do not
    /// fit the scratch (never for a hierarchy from [`hierarchy`](Self::hierarchy)).
    fn coarser_codes(&mut self, i: usize) -> bool {
        let (Some(fine), Some(coarse)) =
            (i.checked_sub(1).and_then(|f| self.levels.get(f)), self.levels.get(i))
        else {
            return false;
        };
        let Some((head, tail)) = self.coarse_code.split_at_mut_checked(coarse.offset) else {
            return false;
        };
        let (Some(src), Some(dst)) = (head.get(fine.range()), tail.get_mut(..coarse.cells()))
        else {
            return false;
        };
        if coarse.w == 0 {
            return false;
        }
        let at = |x: usize, y: usize| {
            if x < fine.w && y < fine.h { src.get(y * fine.w + x).copied() } else { None }
        };
        for (y, code_row) in dst.chunks_exact_mut(coarse.w).enumerate() {
            for (x, code) in code_row.iter_mut().enumerate() {
                let mut dirichlet = 0u8;
                for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                    if let Some(child) = at(2 * x + dx, 2 * y + dy) {
                        dirichlet = dirichlet.saturating_add(child >> 2);
                    }
                }
                let east = (0..2).any(|dy| at(2 * x + 1, 2 * y + dy).is_some_and(|c| c & 1 != 0));
                let north = (0..2).any(|dx| at(2 * x + dx, 2 * y + 1).is_some_and(|c| c & 2 != 0));
                *code = pack(east, north, dirichlet);
            }
        }
        true
    }

    /// The coarse corrections of every level.
    fn corrections(&self) -> &[f32] {
        self.coarse.get(..MAX_COARSE_CELLS).unwrap_or(&[])
    }

    /// The coarse corrections of every level, writable.
    fn corrections_mut(&mut self) -> &mut [f32] {
        self.coarse.get_mut(..MAX_COARSE_CELLS).unwrap_or(&mut [])
    }

    /// The coarse right-hand sides of every level, writable.
    fn rhs_mut(&mut self) -> &mut [f32] {
        self.coarse.get_mut(MAX_COARSE_CELLS..).unwrap_or(&mut [])
    }

    /// The first coarse level's right-hand side and width, for the residual pass to restrict
    /// the fine residual into; `None` without coarse levels.
    pub(super) fn first_rhs_mut(&mut self) -> Option<(&mut [f32], usize)> {
        let first = self.levels.first().copied().filter(|_| self.depth > 0)?;
        Some((self.rhs_mut().get_mut(first.range())?, first.w))
    }

    /// One coarse-grid correction of the fine potentials, from the residual already
    /// restricted to the first coarse level: a V-cycle over the coarse levels, then the
    /// correction added to every free fine cell.
    pub(super) fn coarse_correction(
        &mut self,
        kinds: &[[CellKind; W]; H],
        pots: &mut [[f32; W]; H],
        omega: f32,
        budget: &mut Budget,
    ) {
        let Some(first) = self.levels.first().copied() else { return };
        let fine = W * H;
        // Down: smooth, then restrict to the next level.
        for i in 0..self.depth {
            let Some(level) = self.levels.get(i).copied() else { break };
            if let Some(u) = self.corrections_mut().get_mut(level.range()) {
                u.fill(0.0);
            }
            let last = i + 1 == self.depth;
            if !last && COARSE_PRE_SWEEPS == 0 {
                // Nothing to smooth yet: pass the right-hand side straight down.
                if let Some(next) = self.levels.get(i + 1).copied() {
                    self.restrict_coarse(level, next);
                    budget.spend(level.cells());
                }
                continue;
            }
            let sweeps = if last {
                COARSEST_SWEEPS_PER_SIDE * level.w.max(level.h)
            } else {
                COARSE_PRE_SWEEPS
            };
            self.smooth_level(level, sweeps, omega);
            budget.spend(sweeps * level.cells());
            if last {
                break;
            }
            let Some(next) = self.levels.get(i + 1).copied() else { break };
            self.restrict_coarse(level, next);
            budget.spend(level.cells());
        }
        // Up: prolong the correction, then smooth.
        for i in (0..self.depth.saturating_sub(1)).rev() {
            let (Some(level), Some(next)) =
                (self.levels.get(i).copied(), self.levels.get(i + 1).copied())
            else {
                break;
            };
            self.prolong_coarse(level, next);
            budget.spend(level.cells());
            self.smooth_level(level, COARSE_POST_SWEEPS, omega);
            budget.spend(COARSE_POST_SWEEPS * level.cells());
        }
        if let Some(u) = self.corrections().get(first.range()) {
            prolong_fine(kinds, pots, u, first.w);
        }
        budget.spend(fine);
    }

    /// `sweeps` red-black SOR sweeps of the correction equation on one coarse level.
    fn smooth_level(&mut self, level: Level, sweeps: usize, omega: f32) {
        let r = level.range();
        let Some((u_all, b_all)) = self.coarse.split_at_mut_checked(MAX_COARSE_CELLS) else {
            return;
        };
        let (Some(u), Some(b), Some(code)) =
            (u_all.get_mut(r.clone()), b_all.get(r.clone()), self.coarse_code.get(r))
        else {
            return;
        };
        for _ in 0..sweeps {
            for colour in 0..2 {
                coarse_half_sweep(u, b, code, level.w, colour, omega);
            }
        }
    }

    /// Sums the residual of `level` over 2×2 blocks into the right-hand side of `next`.
    fn restrict_coarse(&mut self, level: Level, next: Level) {
        let r = level.range();
        let Some((u_all, b_all)) = self.coarse.split_at_mut_checked(MAX_COARSE_CELLS) else {
            return;
        };
        let (Some(u), Some(code)) = (u_all.get(r.clone()), self.coarse_code.get(r.clone())) else {
            return;
        };
        let Some((head, tail)) = b_all.split_at_mut_checked(next.offset) else { return };
        let (Some(b), Some(b_next)) = (head.get(r), tail.get_mut(..next.cells())) else { return };
        if level.w == 0 {
            return;
        }
        b_next.fill(0.0);
        if COARSE_PRE_SWEEPS == 0 {
            // The level's correction is still 0, so its residual is its right-hand side.
            for (y, b_row) in b.chunks_exact(level.w).enumerate() {
                let Some(dst) = b_next.get_mut((y / 2) * next.w..(y / 2 + 1) * next.w) else {
                    break;
                };
                for (x, bx) in b_row.iter().enumerate() {
                    if let Some(slot) = dst.get_mut(x / 2) {
                        *slot += bx;
                    }
                }
            }
            return;
        }
        for (y, ((u_row, b_row), code_row)) in u
            .chunks_exact(level.w)
            .zip(b.chunks_exact(level.w))
            .zip(code.chunks_exact(level.w))
            .enumerate()
        {
            let up = u.get((y + 1) * level.w..(y + 2) * level.w);
            let down = y.checked_sub(1).and_then(|d| u.get(d * level.w..(d + 1) * level.w));
            let code_down = y.checked_sub(1).and_then(|d| code.get(d * level.w..(d + 1) * level.w));
            let Some(dst) = b_next.get_mut((y / 2) * next.w..(y / 2 + 1) * next.w) else { break };
            for x in 0..level.w {
                let res = coarse_residual(u_row, b_row, code_row, up, down, code_down, x);
                if let Some(slot) = dst.get_mut(x / 2) {
                    *slot += res;
                }
            }
        }
    }

    /// Adds each cell of `next` to the active cells of its block on `level`.
    fn prolong_coarse(&mut self, level: Level, next: Level) {
        let Some(u_all) = self.coarse.get_mut(..MAX_COARSE_CELLS) else { return };
        let Some((head, tail)) = u_all.split_at_mut_checked(next.offset) else { return };
        let (Some(u), Some(u_next), Some(code)) = (
            head.get_mut(level.range()),
            tail.get(..next.cells()),
            self.coarse_code.get(level.range()),
        ) else {
            return;
        };
        if level.w == 0 {
            return;
        }
        for (y, (u_row, code_row)) in
            u.chunks_exact_mut(level.w).zip(code.chunks_exact(level.w)).enumerate()
        {
            let Some(src) = u_next.get((y / 2) * next.w..(y / 2 + 1) * next.w) else { break };
            let code_down = y.checked_sub(1).and_then(|d| code.get(d * level.w..(d + 1) * level.w));
            for (x, v) in u_row.iter_mut().enumerate() {
                if coarse_diag(code_row, code_down, x) > 0 {
                    *v += src.get(x / 2).copied().unwrap_or(0.0);
                }
            }
        }
    }
}

/// Adds each coarse correction to the free cells of its 2×2 block.
fn prolong_fine<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    u: &[f32],
    coarse_w: usize,
) {
    for (row, (pot_row, kind_row)) in pots.iter_mut().zip(kinds.iter()).enumerate() {
        let Some(src) = u.get((row / 2) * coarse_w..(row / 2 + 1) * coarse_w) else { break };
        // Whole pairs of columns unrolled (no inner loop per block on the chip), then the odd
        // last column, if any; `chunks_exact` of a constant 2 cannot panic.
        let pairs = pot_row.chunks_exact_mut(2).zip(kind_row.chunks_exact(2)).zip(src);
        for ((pair, kinds), e) in pairs {
            if let ([v0, v1], [k0, k1]) = (pair, kinds) {
                *v0 += if *k0 == CellKind::Free { *e } else { 0.0 };
                *v1 += if *k1 == CellKind::Free { *e } else { 0.0 };
            }
        }
        if W % 2 == 1 {
            if let (Some(v), Some(k), Some(e)) =
                (pot_row.last_mut(), kind_row.last(), src.get(W / 2))
            {
                *v += if *k == CellKind::Free { *e } else { 0.0 };
            }
        }
    }
}

/// [`first_codes_by_cells`] with the kinds as row masks (W ≤ 64): a coarse row's faces and
/// Dirichlet edges from the free and fixed masks of the four fine rows around it, a few word
/// operations a coarse cell, and the Dirichlet count only where a fixed cell lies next to a
/// free one (beside q_s and q_p: most rows have none).
fn first_codes_by_rows<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    codes: &mut [u8],
    w: usize,
) {
    let full = full_row::<W>();
    let planes =
        |r: Option<usize>| r.and_then(|r| kinds.get(r)).map_or(RowPlanes::default(), RowPlanes::of);
    for (y, code_row) in codes.chunks_exact_mut(w).enumerate() {
        let (r0, r1) = (2 * y, 2 * y + 1);
        let [below, p0, p1, above] =
            [r0.checked_sub(1), Some(r0), Some(r1), Some(r1 + 1)].map(planes);
        let free = |p: RowPlanes| p.mask(CellKind::Free, full);
        let fixed = |p: RowPlanes| p.mask(CellKind::Fixed, full);
        let (f0, f1) = (free(p0), free(p1));
        let east = (f0 & f0 >> 1) | (f1 & f1 >> 1);
        let north = f1 & free(above);
        // A fine row's free cells beside a fixed one: east, west, north, south of them.
        let beside =
            |f: u64, x: u64, up: u64, down: u64| [f & x >> 1, f & x << 1, f & up, f & down];
        let edges = [
            beside(f0, fixed(p0), fixed(p1), fixed(below)),
            beside(f1, fixed(p1), fixed(above), fixed(p0)),
        ];
        // Per coarse cell, one count per such fine edge: bit b of a mask is fine column b,
        // in coarse column b / 2. Few bits are set (none in most rows).
        let mut dirichlet = [0u8; 32];
        for &m in edges.iter().flatten() {
            for b in bits_of(m) {
                if let Some(d) = dirichlet.get_mut(b / 2) {
                    *d = d.saturating_add(1);
                }
            }
        }
        for (x, code) in code_row.iter_mut().enumerate() {
            let bit = 2 * x;
            let east_open = bit + 1 < 64 && east >> (bit + 1) & 1 == 1;
            let north_open = bit < 64 && north >> bit & 0b11 != 0;
            let d = dirichlet.get(x).copied().unwrap_or(0);
            *code = pack(east_open, north_open, d);
        }
    }
}

/// The first coarse level's codes (`w` cells a row) from the fine kinds, cell by cell (for
/// grids wider than a row mask): a coarse cell's east (north) face is open if a fine pair of
/// free cells straddles it, and its Dirichlet count is the fine edges from its free cells to
/// fixed cells.
fn first_codes_by_cells<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    codes: &mut [u8],
    w: usize,
) {
    let free =
        |col: usize, row: usize| kinds.get(row).and_then(|r| r.get(col)) == Some(&CellKind::Free);
    let fixed = |col: Option<usize>, row: Option<usize>| match (col, row) {
        (Some(c), Some(r)) => kinds.get(r).and_then(|k| k.get(c)) == Some(&CellKind::Fixed),
        _ => false,
    };
    for (y, code_row) in codes.chunks_exact_mut(w).enumerate() {
        for (x, code) in code_row.iter_mut().enumerate() {
            let mut dirichlet = 0u8;
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let (c, r) = (2 * x + dx, 2 * y + dy);
                if !free(c, r) {
                    continue;
                }
                let (sc, sr) = (Some(c), Some(r));
                dirichlet += u8::from(fixed(c.checked_add(1), sr))
                    + u8::from(fixed(c.checked_sub(1), sr))
                    + u8::from(fixed(sc, r.checked_add(1)))
                    + u8::from(fixed(sc, r.checked_sub(1)));
            }
            let east = (0..2).any(|dy| free(2 * x + 1, 2 * y + dy) && free(2 * x + 2, 2 * y + dy));
            let north = (0..2).any(|dx| free(2 * x + dx, 2 * y + 1) && free(2 * x + dx, 2 * y + 2));
            *code = pack(east, north, dirichlet);
        }
    }
}

/// Packs a coarse code.
fn pack(east: bool, north: bool, dirichlet: u8) -> u8 {
    u8::from(east) | (u8::from(north) << 1) | (dirichlet.min(MAX_DIRICHLET_EDGES) << 2)
}

/// Diagonal of the coarse correction operator at `x` of a row: open faces plus Dirichlet
/// edges (west and south faces are the neighbours' east and north bits).
#[inline]
fn coarse_diag(code_row: &[u8], code_down: Option<&[u8]>, x: usize) -> u32 {
    let here = code_row.get(x).copied().unwrap_or(0);
    let west = x.checked_sub(1).and_then(|w| code_row.get(w)).is_some_and(|c| c & 1 != 0);
    let south = code_down.and_then(|d| d.get(x)).is_some_and(|c| c & 2 != 0);
    u32::from(here & 1)
        + u32::from((here >> 1) & 1)
        + u32::from(west)
        + u32::from(south)
        + u32::from(here >> 2)
}

/// The Dirichlet edges in the code of cell `x` of a row.
#[inline]
fn dirichlet_edges(code_row: &[u8], x: usize) -> u32 {
    u32::from(code_row.get(x).copied().unwrap_or(0) >> 2)
}

/// Residual `b + Σ_open u_J − diag·u` of the coarse correction equation at `x`.
#[inline]
fn coarse_residual(
    u_row: &[f32],
    b_row: &[f32],
    code_row: &[u8],
    up: Option<&[f32]>,
    down: Option<&[f32]>,
    code_down: Option<&[u8]>,
    x: usize,
) -> f32 {
    // The diagonal is the open faces the sum crossed plus the Dirichlet edges: the
    // neighbours' codes are decoded once, for both.
    let (sum, faces) = coarse_open_sum(u_row, code_row, up, down, code_down, x);
    let diag = faces + dirichlet_edges(code_row, x);
    let b = b_row.get(x).copied().unwrap_or(0.0);
    if diag == 0 {
        return b;
    }
    let u = u_row.get(x).copied().unwrap_or(0.0);
    b + sum - diag as f32 * u
}

/// Sum of the corrections across open faces at `x`, and how many faces that was.
#[inline]
fn coarse_open_sum(
    u_row: &[f32],
    code_row: &[u8],
    up: Option<&[f32]>,
    down: Option<&[f32]>,
    code_down: Option<&[u8]>,
    x: usize,
) -> (f32, u32) {
    let here = code_row.get(x).copied().unwrap_or(0);
    let mut sum = 0.0;
    let mut faces = 0;
    if here & 1 != 0 {
        sum += u_row.get(x + 1).copied().unwrap_or(0.0);
        faces += 1;
    }
    if let Some(w) = x.checked_sub(1) {
        if code_row.get(w).is_some_and(|c| c & 1 != 0) {
            sum += u_row.get(w).copied().unwrap_or(0.0);
            faces += 1;
        }
    }
    if here & 2 != 0 {
        sum += up.and_then(|u| u.get(x)).copied().unwrap_or(0.0);
        faces += 1;
    }
    if code_down.and_then(|d| d.get(x)).is_some_and(|c| c & 2 != 0) {
        sum += down.and_then(|d| d.get(x)).copied().unwrap_or(0.0);
        faces += 1;
    }
    (sum, faces)
}

/// One colour of a red-black SOR sweep of a coarse correction equation:
/// `u_I ← u_I + ω ((b_I + Σ_open u_J) / diag_I − u_I)` at every cell of that colour.
fn coarse_half_sweep(u: &mut [f32], b: &[f32], code: &[u8], w: usize, colour: usize, omega: f32) {
    if w == 0 {
        return;
    }
    let rows = u.len() / w;
    for y in 0..rows {
        let Some((lower, rest)) = u.split_at_mut_checked(y * w) else { break };
        let Some((mid, upper)) = rest.split_at_mut_checked(w) else { break };
        let down = lower.len().checked_sub(w).and_then(|s| lower.get(s..));
        let up = upper.get(..w);
        let (Some(b_row), Some(code_row)) =
            (b.get(y * w..(y + 1) * w), code.get(y * w..(y + 1) * w))
        else {
            break;
        };
        let code_down = y.checked_sub(1).and_then(|d| code.get(d * w..(d + 1) * w));
        let mut x = (colour + y) & 1;
        while x < w {
            // As in `coarse_residual`: one decode of the neighbours for the sum and diagonal.
            let (sum, faces) = coarse_open_sum(mid, code_row, up, down, code_down, x);
            let diag = faces + dirichlet_edges(code_row, x);
            if diag > 0 {
                let bx = b_row.get(x).copied().unwrap_or(0.0);
                if let Some(v) = mid.get_mut(x) {
                    *v += omega * ((bx + sum) / diag as f32 - *v);
                }
            }
            x += 2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reset_restores_the_hierarchy_of_new() {
        let mut solver = Solver::<64, 64>::new();
        let levels = solver.coarse_levels();
        assert!(levels > 0);
        solver.depth = 0;
        solver.levels = [Level { w: 0, h: 0, offset: 0 }; MAX_COARSE_LEVELS];
        solver.reset();
        assert_eq!(solver.coarse_levels(), levels);
        assert_eq!(solver.levels, Solver::<64, 64>::new().levels);
    }

    proptest::proptest! {
        /// From the row masks, the first coarse level's codes are what reading the kinds cell
        /// by cell gives, with fixed cells anywhere (odd sizes too: the last coarse column
        /// and row have half a block).
        #[test]
        fn codes_from_row_masks_are_the_cell_by_cell_codes(
            kinds in proptest::collection::vec(0u8..4, 64 * 64),
        ) {
            fn check<const W: usize, const H: usize>(kinds: &[u8]) -> Result<(), proptest::test_runner::TestCaseError> {
                // Mostly free and walls, fixed cells rare, as in a plan.
                let kind = |i: usize| match (kinds[i], i % 5) {
                    (3, 0) => CellKind::Fixed,
                    (1 | 3, _) => CellKind::Free,
                    (2, _) => CellKind::Obstacle,
                    _ => CellKind::Unknown,
                };
                let grid: [[CellKind; W]; H] = core::array::from_fn(|r| core::array::from_fn(|c| kind(r * 64 + c)));
                let w = W.div_ceil(2);
                let cells = w * H.div_ceil(2);
                let (mut by_rows, mut by_cells) = ([0u8; 1024], [0u8; 1024]);
                first_codes_by_rows(&grid, &mut by_rows[..cells], w);
                first_codes_by_cells(&grid, &mut by_cells[..cells], w);
                proptest::prop_assert_eq!(&by_rows[..cells], &by_cells[..cells]);
                Ok(())
            }
            check::<64, 64>(&kinds)?;
            check::<15, 9>(&kinds)?;
        }
    }
}
