//! Plain lexicographic Gauss–Seidel: the reference the benchmarks compare the multigrid
//! solve against, on the same stencil and the same stopping test.

use super::SolveReport;
use super::residual::{residual, row_counts};
use super::sor::relax;
use crate::grid::{CellKind, LocalGrid};

/// Plain lexicographic Gauss–Seidel (ω = 1, row 0 first, the same `relax` stencil and
/// [`max_residual`](super::max_residual) stopping test as [`Solver::solve`](super::Solver::solve)),
/// from the grid's potentials: the benchmark reference. Walls are set to 0 first. The
/// residual, which after a lexicographic sweep never exceeds that sweep's largest change, is
/// checked after every sweep whose largest change is within 8× the tolerance, and every 64th
/// sweep.
pub fn gauss_seidel<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    max_sweeps: u32,
    tolerance: f32,
) -> SolveReport {
    let (kinds, pots) = grid.split_mut();
    for (kind, pot) in kinds.iter().flatten().zip(pots.iter_mut().flatten()) {
        if kind.is_wall() {
            *pot = 0.0;
        }
    }
    let walls = [CellKind::Unknown; W];
    let mut report = SolveReport {
        sweeps: 0,
        max_update: 0.0,
        residual: residual::<W, H, false>(kinds, pots, None),
        converged: false,
    };
    for sweep in 0..max_sweeps {
        if report.residual <= tolerance {
            break;
        }
        let mut max_update = 0.0f32;
        for row in 0..H {
            let Some(km) = kinds.get(row) else { break };
            let kd = row.checked_sub(1).and_then(|r| kinds.get(r)).unwrap_or(&walls);
            let ku = kinds.get(row + 1).unwrap_or(&walls);
            let mut counts = [0u8; W];
            row_counts(km, ku, kd, &mut counts);
            for (col, (k, c)) in km.iter().zip(&counts).enumerate() {
                if *k != CellKind::Free || *c == 0 {
                    continue;
                }
                let n = f32::from(*c);
                let sum = neighbour_sum(pots, col, row);
                if let Some(v) = pots.get_mut(row).and_then(|r| r.get_mut(col)) {
                    let new = relax(*v, sum, n, 1.0 / n);
                    max_update = max_update.max((new - *v).abs());
                    *v = new;
                }
            }
        }
        report.sweeps += 1;
        report.max_update = max_update;
        if max_update <= 8.0 * tolerance || sweep % 64 == 63 || sweep + 1 == max_sweeps {
            report.residual = residual::<W, H, false>(kinds, pots, None);
        }
    }
    report.residual = residual::<W, H, false>(kinds, pots, None);
    report.converged = report.residual <= tolerance;
    report
}

/// Sum of the four neighbours' potentials, east + west + north + south (walls hold 0 here;
/// 0 beyond the edge).
#[inline]
fn neighbour_sum<const W: usize, const H: usize>(
    pots: &[[f32; W]; H],
    col: usize,
    row: usize,
) -> f32 {
    let at = |c: Option<usize>, r: Option<usize>| match (c, r) {
        (Some(c), Some(r)) => pots.get(r).and_then(|p| p.get(c)).copied().unwrap_or(0.0),
        _ => 0.0,
    };
    at(col.checked_add(1), Some(row))
        + at(col.checked_sub(1), Some(row))
        + at(Some(col), row.checked_add(1))
        + at(Some(col), row.checked_sub(1))
}
