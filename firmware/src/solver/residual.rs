//! The residual of the discrete equation: the one stopping test of every solver here.
//!
//! At a free cell c with n_c open (free or fixed) neighbours the residual is
//!
//! ```text
//! r_c = Σ_{open k} V_k − n_c V_c,      the test:  max_c |r_c / n_c| = max_c |mean_c − V_c|
//! ```
//!
//! over the free cells with an open neighbour. [`residual`] is the one place it is computed:
//! for the solver, whose walls hold 0, it also sums r_c over 2×2 blocks onto the first
//! coarse grid (the multigrid's restriction, in the same pass); [`max_residual`] gives the
//! same numbers on any grid, whatever its walls hold. The row helpers here (open-neighbour
//! counts, neighbour sums) are the stencil the SOR weights and the Gauss–Seidel reference
//! use too.

use crate::grid::{CellKind, LocalGrid};

/// Largest |residual| of the discrete equation, `|mean of open neighbours − V_c|`, over the
/// free cells that have an open neighbour: the one stopping test of every solver here.
/// Wall potentials never enter (they are mirrors), whatever they hold; a NaN gives infinity.
pub fn max_residual<const W: usize, const H: usize>(grid: &LocalGrid<W, H>) -> f32 {
    residual::<W, H, true>(grid.kinds(), grid.potentials(), None)
}

/// The residual: returns the largest `|r_c / n_c|` (see the module doc), a NaN anywhere
/// giving infinity, and with `restrict = Some((b, w))` also sums each 2×2 block's r_c into
/// `b`, a coarse grid `w` cells wide. With `MASK_WALLS` wall neighbours read as 0 whatever
/// they hold; without, the caller promises they hold 0 (the solver's invariant), which saves
/// the masking.
///
/// Kept out of line: inlined into the solve loop it costs the chip about 1 % more
/// instructions (`numeric_core`'s solve: 15.52 M against 15.32 M), the two loops' registers
/// fighting.
#[inline(never)]
pub(super) fn residual<const W: usize, const H: usize, const MASK_WALLS: bool>(
    kinds: &[[CellKind; W]; H],
    pots: &[[f32; W]; H],
    mut restrict: Option<(&mut [f32], usize)>,
) -> f32 {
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
        if MASK_WALLS {
            // The neighbours' values with walls read as 0, then the same sums.
            let open = |v: &[f32; W], k: &[CellKind; W]| -> [f32; W] {
                core::array::from_fn(|c| match (v.get(c), k.get(c)) {
                    (Some(v), Some(k)) if !k.is_wall() => *v,
                    _ => 0.0,
                })
            };
            row_sums(&open(mid, km), &open(up, ku), &open(down, kd), &mut res);
        } else {
            row_sums(mid, up, down, &mut res);
        }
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

/// Open-neighbour count n (free or fixed) of every cell of a row, with the rows above and
/// below (walls beyond the grid edge).
///
/// Two forms, the same counts (integers: host and chip agree whichever runs): on a 32-bit
/// core [`row_counts_by_words`], four cells a step; elsewhere [`row_counts_by_cells`], which
/// the compiler vectorises on a 64-bit host (the word form there is ~8 % slower on a whole
/// solve).
#[inline]
pub(super) fn row_counts<const W: usize>(
    km: &[CellKind; W],
    ku: &[CellKind; W],
    kd: &[CellKind; W],
    counts: &mut [u8; W],
) {
    if cfg!(target_pointer_width = "32") {
        row_counts_by_words(km, ku, kd, counts);
    } else {
        row_counts_by_cells(km, ku, kd, counts);
    }
}

/// [`row_counts`] four cells a step: CellKind's discriminant has bit 0 set exactly for the
/// open kinds (Free, Fixed), so a word of four kinds masked to its low bits holds four 0/1
/// counts, one a byte; the row's own word shifted a byte either way (with the neighbouring
/// columns shifted in) gives the west and east neighbours, and the four words add without
/// carries (at most 4 a byte). The columns past the last whole word one by one. ~3
/// instructions a cell on the Cortex-M4F, against ~15 cell by cell.
#[inline]
fn row_counts_by_words<const W: usize>(
    km: &[CellKind; W],
    ku: &[CellKind; W],
    kd: &[CellKind; W],
    counts: &mut [u8; W],
) {
    const LOW: u32 = 0x0101_0101;
    let open = |k: Option<&CellKind>| k.map_or(0, |k| *k as u8 & 1);
    let bits = |c: &[CellKind]| {
        <[CellKind; 4]>::try_from(c).map_or(0, |f| u32::from_le_bytes(f.map(|k| k as u8))) & LOW
    };
    // The open bit of the column west of the current word (the grid's edge first).
    let mut west = 0u32;
    let rows = km.chunks_exact(4).zip(ku.chunks_exact(4)).zip(kd.chunks_exact(4));
    for (i, (((m, u), d), out)) in rows.zip(counts.chunks_exact_mut(4)).enumerate() {
        let mid = bits(m);
        let east = u32::from(open(km.get(4 * i + 4)));
        let sum = bits(u) + bits(d) + (mid << 8 | west) + (mid >> 8 | east << 24);
        out.copy_from_slice(&sum.to_le_bytes());
        west = mid >> 24;
    }
    for c in W - W % 4..W {
        if let Some(n) = counts.get_mut(c) {
            let west = c.checked_sub(1).and_then(|w| km.get(w));
            *n = open(ku.get(c)) + open(kd.get(c)) + open(km.get(c + 1)) + open(west);
        }
    }
}

/// [`row_counts`] cell by cell.
#[inline]
fn row_counts_by_cells<const W: usize>(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::solver::problems::wall_problem;

    #[test]
    fn the_solvers_pass_measures_max_residual_and_restricts_block_sums() {
        let mut g = wall_problem::<16, 12>().unwrap();
        for row in 0..12 {
            for col in 0..16 {
                let c = g.cell(col, row).unwrap();
                if g.kind(c) == CellKind::Free {
                    g.set_potential(c, ((col * 7 + row * 3) % 11) as f32 / 11.0);
                }
            }
        }
        let mut b = [0.0f32; 8 * 6];
        let worst = residual::<16, 12, false>(g.kinds(), g.potentials(), Some((&mut b, 8)));
        // Walls hold 0 here, so trusting them gives what masking them does.
        assert_eq!(worst.to_bits(), max_residual(&g).to_bits());
        // Each coarse cell holds the sum of Σ_open V_k − n V over the free cells of its block.
        let open = |col: i32, row: i32| {
            let c = g.cell(usize::try_from(col).ok()?, usize::try_from(row).ok()?)?;
            (!g.kind(c).is_wall()).then(|| f64::from(g.potential(c)))
        };
        for (i, got) in b.iter().enumerate() {
            let (bx, by) = ((i % 8) as i32, (i / 8) as i32);
            let mut want = 0.0;
            for (col, row) in
                [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(x, y)| (2 * bx + x, 2 * by + y))
            {
                let cell = g.cell(col as usize, row as usize).unwrap();
                if g.kind(cell) != CellKind::Free {
                    continue;
                }
                let nbrs =
                    [(1, 0), (-1, 0), (0, 1), (0, -1)].map(|(dx, dy)| open(col + dx, row + dy));
                let n = nbrs.iter().flatten().count() as f64;
                let v = f64::from(g.potential(cell));
                want += nbrs.iter().flatten().sum::<f64>() - n * v;
            }
            assert!((f64::from(*got) - want).abs() < 1e-5, "block {bx},{by}: {got} vs {want}");
        }
    }

    proptest::proptest! {
        /// Counted four cells a word, every cell's open neighbours are what counting them one
        /// by one gives, at widths that do and do not fill the last word.
        #[test]
        fn row_counts_are_the_open_neighbours(kinds in proptest::collection::vec(0u8..4, 3 * 64)) {
            fn check<const W: usize>(kinds: &[u8]) -> Result<(), proptest::test_runner::TestCaseError> {
                let kind = |i: usize| [CellKind::Unknown, CellKind::Free, CellKind::Obstacle, CellKind::Fixed][usize::from(kinds[i])];
                let row = |r: usize| -> [CellKind; W] { core::array::from_fn(|c| kind(r * 64 + c)) };
                let (km, ku, kd) = (row(0), row(1), row(2));
                let (mut words, mut cells) = ([0u8; W], [0u8; W]);
                row_counts_by_words(&km, &ku, &kd, &mut words);
                row_counts_by_cells(&km, &ku, &kd, &mut cells);
                let open = |k: CellKind| u8::from(matches!(k, CellKind::Free | CellKind::Fixed));
                for c in 0..W {
                    let west = if c > 0 { open(km[c - 1]) } else { 0 };
                    let east = if c + 1 < W { open(km[c + 1]) } else { 0 };
                    let want = open(ku[c]) + open(kd[c]) + west + east;
                    proptest::prop_assert_eq!(words[c], want, "column {}", c);
                    proptest::prop_assert_eq!(cells[c], want, "column {}", c);
                }
                Ok(())
            }
            check::<64>(&kinds)?;
            check::<10>(&kinds)?;
            check::<3>(&kinds)?;
        }
    }
}
