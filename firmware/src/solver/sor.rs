//! Red-black SOR of the fine grid (walls at 0), the smoother of the solve.
//!
//! A fine sweep goes down the rows relaxing the red cells of row r together with the black
//! cells of row r − 1 (whose neighbours are then all new), only the cells of each colour, two
//! to a pair of columns, in a loop the compiler vectorises; several sweeps share one pass,
//! each a few rows behind the last, so each row's weights are worked out once.

use super::residual::{abs_bits, row_counts};
use crate::grid::CellKind;

/// The stencil update every sweep here uses: `V ← V + w (Σ_k V_k − n V)`, so with
/// w = ω/n it is SOR toward the open-neighbour mean, and w = 0 leaves V alone.
#[inline(always)]
pub(super) fn relax(v: f32, sum: f32, n: f32, w: f32) -> f32 {
    v + w * (sum - n * v)
}

/// Fills one row's stencil weights from the kinds: each cell's open-neighbour count `n` and
/// SOR weight `w` = ω/n (0 unless free with an open neighbour), even columns first (slot j
/// is column 2j) and odd columns from slot ⌈W/2⌉ (column 2j + 1), so the cells one colour
/// updates in a row sit next to each other.
#[inline]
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

/// Most sweeps one pass of [`red_black_sweeps`] pipelines.
const MAX_PIPELINE_SWEEPS: usize = 8;

/// `sweeps` red-black SOR sweeps of the fine grid (walls at 0), as few passes over the rows
/// as `scratch` allows. In a pass of S sweeps, sweep j relaxes the red cells (col + row
/// even) of row t − 2j and then the black cells of row t − 2j − 1 at step t: every cell sees
/// exactly the neighbour values of S sweeps done one after the other, and each row's
/// weights are computed once for all of them. A pass keeps 2S rows of weights (4·S·W
/// floats) in `scratch`; with too little, one sweep at a time on the stack. Returns
/// the largest change of the last sweep when `TRACK`, else 0.
pub(super) fn red_black_sweeps<const W: usize, const H: usize, const TRACK: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
    scratch: &mut [f32],
) -> f32 {
    let fits = (scratch.len() / (4 * W)).min(MAX_PIPELINE_SWEEPS);
    if fits == 0 {
        return red_black_sweeps_on_stack::<W, H, TRACK>(kinds, pots, omega, sweeps);
    }
    let mut done = 0;
    let mut max_update = 0.0;
    // Bounded by `sweeps`: every pass does at least one.
    while done < sweeps {
        let s = fits.min(sweeps - done);
        done += s;
        max_update = if TRACK && done == sweeps {
            red_black_pass::<W, H, true>(kinds, pots, omega, s, scratch)
        } else {
            red_black_pass::<W, H, false>(kinds, pots, omega, s, scratch)
        };
    }
    max_update
}

/// [`red_black_sweeps`] one sweep per pass with its weight rows on the stack, for grids too
/// wide for the scratch; apart, so the usual path's stack frame does not carry the buffer.
#[inline(never)]
fn red_black_sweeps_on_stack<const W: usize, const H: usize, const TRACK: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    sweeps: usize,
) -> f32 {
    let mut rows = [[0.0f32; W]; 4];
    let buf = rows.as_flattened_mut();
    let mut max_update = 0.0;
    for done in 1..=sweeps {
        max_update = if TRACK && done == sweeps {
            red_black_pass::<W, H, true>(kinds, pots, omega, 1, buf)
        } else {
            red_black_pass::<W, H, false>(kinds, pots, omega, 1, buf)
        };
    }
    max_update
}

/// One pass of `s` pipelined sweeps (see [`red_black_sweeps`]); `buf` holds at least 4·s·W
/// floats.
fn red_black_pass<const W: usize, const H: usize, const TRACK: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    omega: f32,
    s: usize,
    buf: &mut [f32],
) -> f32 {
    let zero = [0.0f32; W];
    let walls = [CellKind::Unknown; W];
    let slots = 2 * s;
    let mut max_bits = 0i32;
    for step in 0..H + 2 * s {
        if let Some(km) = kinds.get(step) {
            let kd = step.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
            let ku = kinds.get(step + 1).unwrap_or(&walls);
            let k = step % slots;
            if let Some(pair) = buf.get_mut(2 * k * W..(2 * k + 2) * W) {
                if let Some((n, w)) = pair.split_at_mut_checked(W) {
                    if let (Ok(n), Ok(w)) = (n.try_into(), w.try_into()) {
                        fill_weights(n, w, km, ku, kd, omega);
                    }
                }
            }
        }
        for j in 0..s {
            let track = TRACK && j + 1 == s;
            // Red cells of row t − 2j, then black cells of the row below it, whose
            // neighbours are all red and up to date; both start at the column of parity
            // t − 2j. Inside the grid both go in one fused pass.
            let Some(red_row) = step.checked_sub(2 * j) else { continue };
            let first_odd = red_row & 1 == 1;
            let red = weight_slot::<W>(buf, red_row % slots).filter(|_| red_row < H);
            let black = red_row
                .checked_sub(1)
                .filter(|&b| b < H)
                .and_then(|b| weight_slot::<W>(buf, b % slots));
            let m = match (red, black) {
                (Some((rn, rw)), Some((bn, bw))) => match (track, first_odd) {
                    (false, false) => {
                        relax_row_pair::<W, H, 0, false>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                    (false, true) => {
                        relax_row_pair::<W, H, 1, false>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                    (true, false) => {
                        relax_row_pair::<W, H, 0, true>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                    (true, true) => {
                        relax_row_pair::<W, H, 1, true>(pots, red_row, rn, rw, bn, bw, &zero)
                    }
                },
                (Some((n, w)), None) | (None, Some((n, w))) => {
                    let row = if red.is_some() { red_row } else { red_row.saturating_sub(1) };
                    match (track, first_odd) {
                        (false, false) => relax_row::<W, H, 0, false>(pots, row, n, w, &zero),
                        (false, true) => relax_row::<W, H, 1, false>(pots, row, n, w, &zero),
                        (true, false) => relax_row::<W, H, 0, true>(pots, row, n, w, &zero),
                        (true, true) => relax_row::<W, H, 1, true>(pots, row, n, w, &zero),
                    }
                }
                (None, None) => 0,
            };
            max_bits = max_bits.max(m);
        }
    }
    f32::from_bits(max_bits as u32)
}

/// Slot `k` of a pass's weight rows: counts in `buf[2kW..(2k+1)W]`, weights after them.
#[inline(always)]
fn weight_slot<const W: usize>(buf: &[f32], k: usize) -> Option<(&[f32; W], &[f32; W])> {
    let n = buf.get(2 * k * W..(2 * k + 1) * W)?.try_into().ok()?;
    let w = buf.get((2 * k + 1) * W..(2 * k + 2) * W)?.try_into().ok()?;
    Some((n, w))
}

/// Relaxes the cells of row `row` in columns `FIRST`, `FIRST + 2`, … in place with the
/// deinterleaved weights of [`fill_weights`]; returns the largest change as [`abs_bits`]
/// when `TRACK`. In place is exact: an updated cell's horizontal neighbours are of the other
/// colour and not written here.
#[inline(always)]
fn relax_row<const W: usize, const H: usize, const FIRST: usize, const TRACK: bool>(
    pots: &mut [[f32; W]; H],
    row: usize,
    n: &[f32; W],
    w: &[f32; W],
    zero: &[f32; W],
) -> i32 {
    let Some((lower, rest)) = pots.split_at_mut_checked(row) else { return 0 };
    let Some((mid, upper)) = rest.split_first_mut() else { return 0 };
    let down = lower.last().unwrap_or(zero);
    let up = upper.first().unwrap_or(zero);
    let offset = if FIRST == 0 { 0 } else { W.div_ceil(2) };
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    let mut max_bits = 0i32;
    // Pairs (target, east neighbour) from column FIRST on; the west neighbour is the previous
    // pair's east one, carried in a register. Writing the east neighbour back unchanged makes
    // every store a whole pair. The grid edge is a wall holding 0.
    let mut west = if FIRST == 0 { 0.0 } else { at(mid, 0) };
    for j in 0..(W - FIRST) / 2 {
        let col = FIRST + 2 * j;
        let (v, east) = (at(mid, col), at(mid, col + 1));
        let sum = at(up, col) + at(down, col) + west + east;
        let new = relax(v, sum, at(n, offset + j), at(w, offset + j));
        if TRACK {
            max_bits = max_bits.max(abs_bits(new - v));
        }
        if let Some(slot) = mid.get_mut(col) {
            *slot = new;
        }
        if let Some(slot) = mid.get_mut(col + 1) {
            *slot = east;
        }
        west = east;
    }
    if (W - FIRST) % 2 == 1 {
        // The last column is a target with the edge to its east.
        let (col, j) = (W - 1, (W - 1 - FIRST) / 2);
        let v = at(mid, col);
        let sum = at(up, col) + at(down, col) + west;
        let new = relax(v, sum, at(n, offset + j), at(w, offset + j));
        if TRACK {
            max_bits = max_bits.max(abs_bits(new - v));
        }
        if let Some(slot) = mid.get_mut(col) {
            *slot = new;
        }
    }
    max_bits
}

/// The red cells of row `row` and then the black cells of row `row − 1` in one pass over
/// their common columns `FIRST`, `FIRST + 2`, …: the black cell's upper neighbour is the red
/// cell just relaxed, still in a register, and the red cell's lower neighbour is the black
/// cell's old value, loaded once for both. Sums and updates are exactly those of two
/// [`relax_row`] calls. Needs 1 ≤ `row` < H.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn relax_row_pair<const W: usize, const H: usize, const FIRST: usize, const TRACK: bool>(
    pots: &mut [[f32; W]; H],
    row: usize,
    red_n: &[f32; W],
    red_w: &[f32; W],
    black_n: &[f32; W],
    black_w: &[f32; W],
    zero: &[f32; W],
) -> i32 {
    let Some(below) = row.checked_sub(1) else { return 0 };
    let Some((lower, rest)) = pots.split_at_mut_checked(below) else { return 0 };
    let Some((black, rest)) = rest.split_first_mut() else { return 0 };
    let Some((red, upper)) = rest.split_first_mut() else { return 0 };
    let down = lower.last().unwrap_or(zero);
    let up = upper.first().unwrap_or(zero);
    let offset = if FIRST == 0 { 0 } else { W.div_ceil(2) };
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    let mut max_bits = 0i32;
    let mut relax_at = |red: &mut [f32; W], black: &mut [f32; W], j: usize, edge_west: bool| {
        let col = FIRST + 2 * j;
        let (red_v, black_v) = (at(red, col), at(black, col));
        let (red_west, black_west) =
            if edge_west { (0.0, 0.0) } else { (at(red, col - 1), at(black, col - 1)) };
        let (red_east, black_east) =
            if col + 1 < W { (at(red, col + 1), at(black, col + 1)) } else { (0.0, 0.0) };
        let red_sum = at(up, col) + black_v + red_west + red_east;
        let red_new = relax(red_v, red_sum, at(red_n, offset + j), at(red_w, offset + j));
        let black_sum = red_new + at(down, col) + black_west + black_east;
        let black_new = relax(black_v, black_sum, at(black_n, offset + j), at(black_w, offset + j));
        if TRACK {
            max_bits = max_bits.max(abs_bits(red_new - red_v)).max(abs_bits(black_new - black_v));
        }
        if let Some(slot) = red.get_mut(col) {
            *slot = red_new;
        }
        if let Some(slot) = black.get_mut(col) {
            *slot = black_new;
        }
    };
    // Columns with both horizontal neighbours in the grid, then the edge ones.
    for j in usize::from(FIRST == 0)..(W - FIRST) / 2 {
        relax_at(red, black, j, false);
    }
    if FIRST == 0 {
        relax_at(red, black, 0, true);
    }
    if (W - 1) % 2 == FIRST {
        relax_at(red, black, (W - 1 - FIRST) / 2, false);
    }
    max_bits
}
