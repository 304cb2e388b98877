//! Red-black SOR of the fine grid: the update of Eq. 3, its one row kernel and the sweep
//! schedule.
//!
//! **The update.** At a free cell c with n_c open (free or fixed) neighbours N, S, W, E —
//! walls and the grid's edge hold 0 inside the solver, so the sum needs no mask —
//!
//! ```text
//! V_c ← V_c + w_c (V_N + V_S + V_W + V_E − n_c V_c),      w_c = ω / n_c,
//! ```
//!
//! which is `V_c ← (1 − ω) V_c + ω · mean_c`, summed in that order (north, south, west,
//! east) at every cell. Every other cell (wall, fixed, free without an open neighbour) has
//! w_c = 0 and keeps its value, so the kinds act as multipliers and the loops do not branch
//! on them. [`fill_weights`] works out n_c and w_c, [`relax`] is the update.
//!
//! **The kernel.** Red cells have col + row even, black ones odd. [`relax_pair`], the one row
//! kernel, relaxes the red cells of a row r and then the black cells of row r − 1, in their
//! common columns (those of parity r): the black cell's upper neighbour is the red cell just
//! relaxed, still in a register, and the red cell's lower neighbour is the black cell's old
//! value, loaded once for both. At the grid's bottom and top one of the two rows lies beyond
//! the edge; [`Edge`] stands in for it (it reads 0 and relaxes nothing), so the same kernel
//! does those steps with the same sums.
//!
//! **The schedule.** A pass of S sweeps goes down the rows once: at step t, sweep j relaxes
//! red row t − 2j with black row t − 2j − 1. Every cell sees exactly the neighbour values of
//! S sweeps done one after the other, and each row's weights are worked out once for all of
//! them, when the row enters the pipeline, into one of 2S slots of the caller's scratch (up
//! to [`MAX_PIPELINE_SWEEPS`] sweeps a pass).
//!
//! **Layout.** Potentials are the grid's rows with the colours interleaved; the weights are
//! stored by colour (a row's even columns, then its odd ones), so the cells one kernel call
//! updates have theirs side by side. Only [`relax_rows`] and [`Row`] know where a
//! cell's potential lives.

use super::residual::{abs_bits, row_counts};
use crate::grid::CellKind;

/// Most sweeps one pass pipelines.
const MAX_PIPELINE_SWEEPS: usize = 8;

/// `sweeps` red-black SOR sweeps of the fine grid (walls at 0) in as few passes over the
/// rows as `scratch` allows: a pass of S sweeps keeps 4·S·W floats of weights there, and with
/// room for none each sweep is a pass with its weights on the stack. Returns the largest
/// change of the last sweep.
pub(super) fn red_black_sweeps<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
    scratch: &mut [f32],
) -> f32 {
    let per_pass = (scratch.len() / (4 * W)).min(MAX_PIPELINE_SWEEPS);
    if per_pass == 0 {
        return sweeps_on_stack(kinds, pots, omega, sweeps);
    }
    passes(kinds, pots, omega, sweeps, per_pass, scratch)
}

/// [`red_black_sweeps`] for grids too wide for the scratch, one sweep a pass with its weight
/// rows on the stack; apart, so the usual path's stack frame does not carry the buffer.
#[inline(never)]
fn sweeps_on_stack<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
) -> f32 {
    let mut rows = [[0.0f32; W]; 4];
    passes(kinds, pots, omega, sweeps, 1, rows.as_flattened_mut())
}

/// `sweeps` sweeps in passes of up to `per_pass` (at least 1); the last pass tracks the
/// largest change of its last sweep, which is returned.
fn passes<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
    per_pass: usize,
    buf: &mut [f32],
) -> f32 {
    let per_pass = per_pass.max(1);
    let mut done = 0;
    let mut max_update = 0.0;
    // Bounded by `sweeps`: every pass does at least one.
    while done < sweeps {
        let s = per_pass.min(sweeps - done);
        done += s;
        // Exactly the weight rows of s sweeps, which is how the pass knows it does s.
        let Some(rows) = buf.get_mut(..4 * s * W) else { break };
        max_update = pass(kinds, pots, omega, rows, done == sweeps);
    }
    max_update
}

/// One pass of s pipelined sweeps (see the module doc), s = ⌊len / 4W⌋ of `buf`, at most
/// [`MAX_PIPELINE_SWEEPS`]. Slot k of `buf` holds the counts n of row t, t mod 2s = k, at
/// `buf[2kW..(2k+1)W]` and its weights w after them. Returns the largest change of the last
/// sweep with `track`, else 0.
fn pass<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    buf: &mut [f32],
    track: bool,
) -> f32 {
    let walls = [CellKind::Unknown; W];
    let zero = [0.0f32; W];
    let s = (buf.len() / (4 * W)).min(MAX_PIPELINE_SWEEPS);
    if s == 0 {
        return 0.0;
    }
    let mut max_bits = 0i32;
    for step in 0..H + 2 * s {
        // Row `step` enters the pipeline: its weights, once for all s sweeps.
        if let Some(km) = kinds.get(step) {
            let kd = step.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
            let ku = kinds.get(step + 1).unwrap_or(&walls);
            let k = step % (2 * s);
            if let Some(pair) = buf.get_mut(2 * k * W..(2 * k + 2) * W) {
                if let Some((n, w)) = pair.split_at_mut_checked(W) {
                    if let (Ok(n), Ok(w)) = (n.try_into(), w.try_into()) {
                        fill_weights(n, w, km, ku, kd, omega);
                    }
                }
            }
        }
        // Sweep j relaxes rows step − 2j, all of the parity of step, which the kernel takes
        // as a constant so that its column and slot arithmetic folds.
        let m = if step & 1 == 1 {
            relax_step::<W, H, 1>(pots, buf, &zero, step, s, track)
        } else {
            relax_step::<W, H, 0>(pots, buf, &zero, step, s, track)
        };
        max_bits = max_bits.max(m);
    }
    f32::from_bits(max_bits as u32)
}

/// Step `step` of a pass of `s` sweeps: sweep j relaxes red row step − 2j with black row
/// step − 2j − 1 (sweeps that have not started yet do nothing), columns of parity `FIRST`;
/// with `track` the last sweep tracks its largest change.
#[inline(always)]
fn relax_step<const W: usize, const H: usize, const FIRST: usize>(
    pots: &mut [[f32; W]; H],
    buf: &[f32],
    zero: &[f32; W],
    step: usize,
    s: usize,
    track: bool,
) -> i32 {
    let (slots, untracked) = (2 * s, if track { s.saturating_sub(1) } else { s });
    let mut max_bits = 0i32;
    for j in 0..untracked {
        let Some(r) = step.checked_sub(2 * j) else { break };
        max_bits = max_bits.max(relax_rows::<W, H, FIRST, false>(pots, buf, slots, r, zero));
    }
    if let Some(r) = step.checked_sub(2 * untracked).filter(|_| track) {
        max_bits = max_bits.max(relax_rows::<W, H, FIRST, true>(pots, buf, slots, r, zero));
    }
    max_bits
}

/// One sweep's rows at a step: red row r and black row r − 1 (columns of parity `FIRST`, the
/// parity of r) with their weights from slots r and r − 1 mod `slots` of `buf`, an [`Edge`]
/// standing in for a row beyond the grid's bottom or top (past the top there is nothing left
/// to do). Returns [`relax_pair`]'s largest change.
#[inline(always)]
fn relax_rows<const W: usize, const H: usize, const FIRST: usize, const TRACK: bool>(
    pots: &mut [[f32; W]; H],
    buf: &[f32],
    slots: usize,
    r: usize,
    zero: &[f32; W],
) -> i32 {
    // Row 0 is even, and row H − 1 is black in the columns of parity H: the two edge steps
    // exist for one parity each, which the constants say so that the other's code goes.
    if FIRST == 0 && r == 0 {
        // Row 0: nothing below it.
        let Some((row, above)) = pots.split_first_mut() else { return 0 };
        let Some(mut red) = Row::new(row, buf, 0) else { return 0 };
        let up = above.first().unwrap_or(zero);
        relax_pair::<W, FIRST, TRACK>(&mut red, &mut Edge, up, zero)
    } else if r < H {
        let Some((lower, rest)) = pots.split_at_mut_checked(r - 1) else { return 0 };
        let Some((black, rest)) = rest.split_first_mut() else { return 0 };
        let Some((red, upper)) = rest.split_first_mut() else { return 0 };
        let (Some(mut red), Some(mut black)) =
            (Row::new(red, buf, r % slots), Row::new(black, buf, (r - 1) % slots))
        else {
            return 0;
        };
        let (up, down) = (upper.first().unwrap_or(zero), lower.last().unwrap_or(zero));
        relax_pair::<W, FIRST, TRACK>(&mut red, &mut black, up, down)
    } else if r == H && H % 2 == FIRST {
        // Row H − 1: nothing above it.
        let Some((row, below)) = pots.split_last_mut() else { return 0 };
        let Some(mut black) = Row::new(row, buf, (r - 1) % slots) else { return 0 };
        let down = below.last().unwrap_or(zero);
        relax_pair::<W, FIRST, TRACK>(&mut Edge, &mut black, zero, down)
    } else {
        0
    }
}

/// The one row kernel: relaxes the red cells of a row by the update of the module doc, then
/// the black cells of the row below it, in their common columns `FIRST`, `FIRST + 2`, ….
/// `up` is the row above the red one, `down` the row below the black one; beyond the grid's
/// sides a neighbour is 0. Returns the largest change as [`abs_bits`] when `TRACK`, else 0.
#[inline(always)]
fn relax_pair<const W: usize, const FIRST: usize, const TRACK: bool>(
    red: &mut impl Cells,
    black: &mut impl Cells,
    up: &[f32; W],
    down: &[f32; W],
) -> i32 {
    let mut max_bits = 0i32;
    // Columns with both horizontal neighbours in the grid, then the edge ones.
    for j in usize::from(FIRST == 0)..(W - FIRST) / 2 {
        let m = relax_column::<W, FIRST, TRACK>(red, black, (up, down), j, false);
        max_bits = max_bits.max(m);
    }
    if FIRST == 0 {
        let m = relax_column::<W, FIRST, TRACK>(red, black, (up, down), 0, true);
        max_bits = max_bits.max(m);
    }
    if (W - 1) % 2 == FIRST {
        let m = relax_column::<W, FIRST, TRACK>(red, black, (up, down), (W - 1 - FIRST) / 2, false);
        max_bits = max_bits.max(m);
    }
    max_bits
}

/// The stencil of [`relax_pair`] at its target `j`, column `FIRST + 2j`: the red cell, then
/// the black cell below it, whose upper neighbour is the red cell's new value. West of the
/// column is the grid's edge when `edge_west`; east of the last column too.
#[inline(always)]
fn relax_column<const W: usize, const FIRST: usize, const TRACK: bool>(
    red: &mut impl Cells,
    black: &mut impl Cells,
    (up, down): (&[f32; W], &[f32; W]),
    j: usize,
    edge_west: bool,
) -> i32 {
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    let col = FIRST + 2 * j;
    // Weights of the colour's targets from slot ⌈W/2⌉ on for odd columns (see fill_weights).
    let slot = if FIRST == 0 { j } else { W.div_ceil(2) + j };
    let (red_v, black_v) = (red.at(col), black.at(col));
    let (red_west, black_west) =
        if edge_west { (0.0, 0.0) } else { (red.at(col - 1), black.at(col - 1)) };
    let (red_east, black_east) =
        if col + 1 < W { (red.at(col + 1), black.at(col + 1)) } else { (0.0, 0.0) };
    let red_new = red.relax(slot, red_v, at(up, col) + black_v + red_west + red_east);
    let black_sum = red_new + at(down, col) + black_west + black_east;
    let black_new = black.relax(slot, black_v, black_sum);
    // The stores after every load of the column: no store-to-load round trip.
    red.set(col, red_new);
    black.set(col, black_new);
    if TRACK { abs_bits(red_new - red_v).max(abs_bits(black_new - black_v)) } else { 0 }
}

/// The update of the module doc, `V ← V + w (Σ_k V_k − n V)`: with w = ω/n it is SOR toward
/// the open-neighbour mean, and w = 0 leaves V alone.
#[inline(always)]
pub(super) fn relax(v: f32, sum: f32, n: f32, w: f32) -> f32 {
    v + w * (sum - n * v)
}

/// One colour's cells of one row in a kernel call, as [`relax_pair`] reads and relaxes them.
trait Cells {
    /// The potential in column `col` (0 beyond the row's ends).
    fn at(&self, col: usize) -> f32;
    /// [`relax`] of potential `v` toward neighbour sum `sum` with the n and w in `slot` of
    /// the row's weights: the cell's new potential.
    fn relax(&self, slot: usize, v: f32, sum: f32) -> f32;
    /// Stores the potential of column `col`.
    fn set(&mut self, col: usize, v: f32);
}

/// A row of the grid with its weights (see [`fill_weights`]).
struct Row<'a, const W: usize> {
    pots: &'a mut [f32; W],
    n: &'a [f32; W],
    w: &'a [f32; W],
}

impl<'a, const W: usize> Row<'a, W> {
    /// Row `pots` with its weights from slot `k` of `buf`.
    #[inline(always)]
    fn new(pots: &'a mut [f32; W], buf: &'a [f32], k: usize) -> Option<Self> {
        let n = buf.get(2 * k * W..(2 * k + 1) * W)?.try_into().ok()?;
        let w = buf.get((2 * k + 1) * W..(2 * k + 2) * W)?.try_into().ok()?;
        Some(Self { pots, n, w })
    }
}

impl<const W: usize> Cells for Row<'_, W> {
    #[inline(always)]
    fn at(&self, col: usize) -> f32 {
        self.pots.get(col).copied().unwrap_or(0.0)
    }

    #[inline(always)]
    fn relax(&self, slot: usize, v: f32, sum: f32) -> f32 {
        let weight = |x: &[f32; W]| x.get(slot).copied().unwrap_or(0.0);
        relax(v, sum, weight(self.n), weight(self.w))
    }

    #[inline(always)]
    fn set(&mut self, col: usize, v: f32) {
        if let Some(cell) = self.pots.get_mut(col) {
            *cell = v;
        }
    }
}

/// The row beyond the grid's bottom or top edge in a step there: reads 0, relaxes nothing.
struct Edge;

impl Cells for Edge {
    #[inline(always)]
    fn at(&self, _col: usize) -> f32 {
        0.0
    }

    #[inline(always)]
    fn relax(&self, _slot: usize, _v: f32, _sum: f32) -> f32 {
        0.0
    }

    #[inline(always)]
    fn set(&mut self, _col: usize, _v: f32) {}
}

/// Fills one row's stencil weights from the kinds: each cell's open-neighbour count `n` and
/// SOR weight `w` = ω/n (0 unless free with an open neighbour), even columns first (slot j
/// is column 2j) and odd columns from slot ⌈W/2⌉ (column 2j + 1), so the cells one colour
/// updates in a row sit next to each other.
///
/// Out of line: inlined into the pass it costs the chip about 1 % more instructions
/// (`numeric_core`'s solve: 15.29 M against 15.13 M).
#[inline(never)]
fn fill_weights<const W: usize>(
    n_out: &mut [f32; W],
    w_out: &mut [f32; W],
    km: &[CellKind; W],
    ku: &[CellKind; W],
    kd: &[CellKind; W],
    omega: f32,
) {
    let mut counts = [0u8; W];
    row_counts(km, ku, kd, &mut counts);
    // n and ω/n by table (counts are 0..=4): the same bits as converting and dividing per
    // cell, without a conversion and a division per cell on the chip.
    let n_of = [0.0f32, 1.0, 2.0, 3.0, 4.0];
    let w_of = n_of.map(|n| if n > 0.0 { omega / n } else { 0.0 });
    let weights = |col: usize| -> (f32, f32) {
        let c = counts.get(col).copied().unwrap_or(0);
        let live = km.get(col).is_some_and(|k| *k as u8 == CellKind::Free as u8);
        let n = n_of.get(usize::from(c)).copied().unwrap_or(0.0);
        let w = if live { w_of.get(usize::from(c)).copied().unwrap_or(0.0) } else { 0.0 };
        (n, w)
    };
    // Even columns to slots 0.., odd ones to slots ⌈W/2⌉.., in one pass.
    let odd = W.div_ceil(2);
    for j in 0..W / 2 {
        let ((even_n, even_w), (odd_n, odd_w)) = (weights(2 * j), weights(2 * j + 1));
        if let (Some(n), Some(w)) = (n_out.get_mut(j), w_out.get_mut(j)) {
            (*n, *w) = (even_n, even_w);
        }
        if let (Some(n), Some(w)) = (n_out.get_mut(odd + j), w_out.get_mut(odd + j)) {
            (*n, *w) = (odd_n, odd_w);
        }
    }
    if W % 2 == 1 {
        let (last_n, last_w) = weights(W - 1);
        if let (Some(n), Some(w)) = (n_out.get_mut(W / 2), w_out.get_mut(W / 2)) {
            (*n, *w) = (last_n, last_w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;

    /// Red-black SOR written out plainly: every red cell of the grid, then every black one,
    /// with the sums in the kernel's order; returns the largest change of the last sweep.
    fn plain_sweeps<const W: usize, const H: usize>(
        kinds: &[[CellKind; W]; H],
        pots: &mut [[f32; W]; H],
        omega: f32,
        sweeps: usize,
    ) -> f32 {
        let walls = [CellKind::Unknown; W];
        let mut max_update = 0.0f32;
        for _ in 0..sweeps {
            max_update = 0.0;
            for colour in 0..2 {
                for row in 0..H {
                    let kd = if row > 0 { &kinds[row - 1] } else { &walls };
                    let ku = if row + 1 < H { &kinds[row + 1] } else { &walls };
                    let mut counts = [0u8; W];
                    row_counts(&kinds[row], ku, kd, &mut counts);
                    for col in (0..W).filter(|c| (c + row) % 2 == colour) {
                        let at = |c: usize, r: usize| pots.get(r).and_then(|p| p.get(c)).copied();
                        let up = at(col, row + 1).unwrap_or(0.0);
                        let down = row.checked_sub(1).and_then(|r| at(col, r)).unwrap_or(0.0);
                        let west = col.checked_sub(1).and_then(|c| at(c, row)).unwrap_or(0.0);
                        let east = at(col + 1, row).unwrap_or(0.0);
                        let n = f32::from(counts[col]);
                        let live = kinds[row][col] == CellKind::Free && counts[col] > 0;
                        let w = if live { omega / n } else { 0.0 };
                        let v = pots[row][col];
                        let new = relax(v, up + down + west + east, n, w);
                        max_update = max_update.max((new - v).abs());
                        pots[row][col] = new;
                    }
                }
            }
        }
        max_update
    }

    /// A grid with every kind, walls holding 0 as the solver keeps them.
    fn mixed<const W: usize, const H: usize>() -> ([[CellKind; W]; H], [[f32; W]; H]) {
        let mut seed = 0x2545_f491_u32;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed
        };
        let mut kinds = [[CellKind::Free; W]; H];
        let mut pots = [[0.0f32; W]; H];
        for (kind, pot) in kinds.iter_mut().flatten().zip(pots.iter_mut().flatten()) {
            let r = next();
            *kind = match r % 10 {
                0 | 1 => CellKind::Obstacle,
                2 => CellKind::Unknown,
                3 => CellKind::Fixed,
                _ => CellKind::Free,
            };
            *pot = if kind.is_wall() { 0.0 } else { (r >> 8) as f32 / (1u32 << 24) as f32 };
        }
        (kinds, pots)
    }

    fn same_as_plain<const W: usize, const H: usize>() {
        let (kinds, start) = mixed::<W, H>();
        for sweeps in [1, 2, 3, 8, 9, 17] {
            let mut plain = start;
            let expected = plain_sweeps(&kinds, &mut plain, 1.3, sweeps);
            // Room for 8 sweeps a pass, for 3, and for none (weights on the stack).
            for floats in [8 * 4 * W, 3 * 4 * W, 4 * W - 1] {
                let mut scratch = std::vec![0.0f32; floats];
                let mut pots = start;
                let got = red_black_sweeps(&kinds, &mut pots, 1.3, sweeps, &mut scratch);
                let bits = |p: &[[f32; W]; H]| {
                    p.as_flattened().iter().map(|v| v.to_bits()).collect::<std::vec::Vec<_>>()
                };
                assert_eq!(bits(&pots), bits(&plain), "{W}x{H}, {sweeps} sweeps, {floats} floats");
                assert_eq!(got.to_bits(), expected.to_bits(), "{W}x{H}, {sweeps} sweeps");
            }
        }
    }

    #[test]
    fn pipelined_sweeps_give_the_bits_of_plain_red_black_sweeps() {
        same_as_plain::<16, 12>();
        same_as_plain::<13, 9>();
        same_as_plain::<4, 5>();
        same_as_plain::<64, 64>();
    }
}
