//! The residual of the discrete equation: the one stopping test of every solver here, and
//! the helpers for one row of the stencil (open-neighbour counts, neighbour sums) that the
//! SOR weights and the Gauss–Seidel reference use too.

use super::clamp_into;
use crate::grid::{CellKind, LocalGrid};

/// Largest |residual| of the discrete equation, `|mean of open neighbours − V_c|`, over the
/// free cells that have an open neighbour: the one stopping test of every solver here.
/// Wall potentials never enter (they are mirrors), whatever they hold; a NaN gives infinity.
pub fn max_residual<const W: usize, const H: usize>(grid: &LocalGrid<W, H>) -> f32 {
    let (kinds, pots) = (grid.kinds(), grid.potentials());
    let zero = [0.0f32; W];
    let walls = [CellKind::Unknown; W];
    let mut worst_bits = 0i32;
    for row in 0..H {
        let (Some(mid), Some(km)) = (pots.get(row), kinds.get(row)) else { break };
        let down = row.checked_sub(1).and_then(|r| pots.get(r)).unwrap_or(&zero);
        let up = pots.get(row + 1).unwrap_or(&zero);
        let kd = row.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
        let ku = kinds.get(row + 1).unwrap_or(&walls);
        // The neighbours' values with walls read as 0, then the solvers' own formula.
        let open = |v: &[f32; W], k: &[CellKind; W]| -> [f32; W] {
            core::array::from_fn(|c| match (v.get(c), k.get(c)) {
                (Some(v), Some(k)) if !k.is_wall() => *v,
                _ => 0.0,
            })
        };
        let (mid_open, up_open, down_open) = (open(mid, km), open(up, ku), open(down, kd));
        let mut counts = [0u8; W];
        let mut res = [0.0f32; W];
        row_counts(km, ku, kd, &mut counts);
        row_sums(&mid_open, &up_open, &down_open, &mut res);
        worst_bits = worst_bits.max(row_residuals(&mut res, mid, km, &counts));
    }
    let worst = f32::from_bits(worst_bits as u32);
    if worst.is_nan() { f32::INFINITY } else { worst }
}

/// The one residual computation of the solvers (walls at 0): returns the largest
/// |residual| `|(Σ_k V_k − n_c V_c) / n_c|` over the free cells with an open neighbour
/// (the mean of the open neighbours minus V_c), and with `restrict = Some((b, w))` also sums
/// each 2×2 block's `Σ_k V_k − n_c V_c` into `b`, a coarse grid `w` cells wide. With
/// `clamp = Some((lo, hi))` free potentials are first clamped into [lo, hi] (the maximum
/// principle; a no-op on the exact solution). A NaN anywhere gives infinity.
/// [`max_residual`] computes the same numbers on any grid.
pub(super) fn residual_pass<const W: usize, const H: usize>(
    kinds: &[[CellKind; W]; H],
    pots: &mut [[f32; W]; H],
    clamp: Option<(f32, f32)>,
    mut restrict: Option<(&mut [f32], usize)>,
) -> f32 {
    if let Some((lo, hi)) = clamp {
        // Row by row: zipped `flatten`s cost a row-end test per cell on the chip.
        for (kind_row, pot_row) in kinds.iter().zip(pots.iter_mut()) {
            for (kind, pot) in kind_row.iter().zip(pot_row.iter_mut()) {
                if *kind as u8 == CellKind::Free as u8 {
                    *pot = clamp_into(*pot, lo, hi);
                }
            }
        }
    }
    let pots = &*pots;
    if let Some((b, _)) = restrict.as_mut() {
        b.fill(0.0);
    }
    let zero = [0.0f32; W];
    let walls = [CellKind::Unknown; W];
    let mut worst_bits = 0i32;
    for row in 0..H {
        let (Some(mid), Some(km)) = (pots.get(row), kinds.get(row)) else { break };
        let down = row.checked_sub(1).and_then(|r| pots.get(r)).unwrap_or(&zero);
        let up = pots.get(row + 1).unwrap_or(&zero);
        let kd = row.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
        let ku = kinds.get(row + 1).unwrap_or(&walls);
        let mut counts = [0u8; W];
        let mut res = [0.0f32; W];
        row_counts(km, ku, kd, &mut counts);
        row_sums(mid, up, down, &mut res);
        worst_bits = worst_bits.max(row_residuals(&mut res, mid, km, &counts));
        if let Some((b, coarse_w)) = restrict.as_mut() {
            let Some(dst) = b.get_mut((row / 2) * *coarse_w..(row / 2 + 1) * *coarse_w) else {
                break;
            };
            for (j, slot) in dst.iter_mut().enumerate().take(W.div_ceil(2)) {
                let pair = res.get(2 * j).copied().unwrap_or(0.0)
                    + res.get(2 * j + 1).copied().unwrap_or(0.0);
                *slot += pair;
            }
        }
    }
    let worst = f32::from_bits(worst_bits as u32);
    if worst.is_nan() { f32::INFINITY } else { worst }
}

/// Turns a row's neighbour sums into residuals `Σ_k V_k − n V` (0 unless free with an open
/// neighbour) in place; returns the row's largest |residual / n| as [`abs_bits`].
#[inline]
fn row_residuals<const W: usize>(
    res: &mut [f32; W],
    mid: &[f32; W],
    km: &[CellKind; W],
    counts: &[u8; W],
) -> i32 {
    let mut worst = 0i32;
    for ((r, v), (c, k)) in res.iter_mut().zip(mid).zip(counts.iter().zip(km)) {
        let live = (*k as u8 == CellKind::Free as u8) & (*c > 0);
        let n = f32::from(*c);
        let x = *r - n * v;
        *r = if live { x } else { 0.0 };
        worst = worst.max(if live { abs_bits(x / n) } else { 0 });
    }
    worst
}

/// Open-neighbour count (free or fixed) of every cell of a row, with the rows above and
/// below (walls beyond the grid edge).
#[inline]
pub(super) fn row_counts<const W: usize>(
    km: &[CellKind; W],
    ku: &[CellKind; W],
    kd: &[CellKind; W],
    counts: &mut [u8; W],
) {
    // CellKind's discriminant has bit 0 set exactly for the open kinds (Free, Fixed).
    let open = |k: Option<&CellKind>| k.map_or(0, |k| *k as u8 & 1);
    // One pass, the interior columns first (both horizontal neighbours in the row), so
    // each count is stored once rather than read and written back by three loops.
    for c in 1..W - 1 {
        if let Some(n) = counts.get_mut(c) {
            *n = open(ku.get(c)) + open(kd.get(c)) + open(km.get(c + 1)) + open(km.get(c - 1));
        }
    }
    if let Some(n) = counts.first_mut() {
        *n = open(ku.first()) + open(kd.first()) + open(km.get(1));
    }
    if let Some(n) = counts.last_mut() {
        *n = open(ku.last()) + open(kd.last()) + open(km.get(W - 2));
    }
}

/// Sum of the four neighbours' potentials of every cell of a row (walls hold 0; 0 beyond
/// the edge).
#[inline]
fn row_sums<const W: usize>(mid: &[f32; W], up: &[f32; W], down: &[f32; W], sums: &mut [f32; W]) {
    let at = |x: &[f32; W], i: usize| x.get(i).copied().unwrap_or(0.0);
    // Summed as ((up + down) + east) + west in every column; the edge holds 0.
    for c in 1..W - 1 {
        if let Some(s) = sums.get_mut(c) {
            *s = at(up, c) + at(down, c) + at(mid, c + 1) + at(mid, c - 1);
        }
    }
    if let Some(s) = sums.first_mut() {
        *s = at(up, 0) + at(down, 0) + at(mid, 1) + 0.0;
    }
    if let Some(s) = sums.last_mut() {
        *s = at(up, W - 1) + at(down, W - 1) + 0.0 + at(mid, W - 2);
    }
}

/// |x| as ordered integer bits: for non-negative floats the bit patterns sort like the
/// values (NaN above infinity), and an integer max reduction vectorises where a float one,
/// without reassociation, does not.
#[inline(always)]
pub(super) fn abs_bits(x: f32) -> i32 {
    (x.to_bits() & 0x7fff_ffff) as i32
}
