//! The benchmark suites behind `ehpf-sim bench`, each with ratios against a baseline measured
//! in the same run.
//!
//! Where it sits: on top of everything, host only. The scenario suite (`bench scenarios`,
//! [`bench_scenario`] and [`bench_table`], in `bench/scenarios.rs`) runs each scenario closed
//! loop against the baselines; the solver suite lives here.
//!
//! [`solver_suite`] times the firmware's multigrid solve of Eq. 3 against plain
//! lexicographic Gauss–Seidel on the same problems in the same run: the 32×32 and 64×64
//! [`firmware::solver::problems::wall_problem`]. Both stop
//! on the firmware's one residual test, max |mean of open neighbours − V| ≤ 1e-5.
//!
//! Timings are the fastest of several batches (each batch's mean), so a busy machine
//! inflates them less; criterion's view of the same problems is `cargo bench -p firmware`.

use firmware::solver::problems::wall_problem;
use firmware::solver::{Solver, SolverConfig, Start, gauss_seidel};
use std::time::{Duration, Instant};

/// One problem's results; serialised as one object of the `bench solver` JSON array.
#[derive(serde::Serialize, Debug, Clone)]
pub struct SolverBench {
    /// Grid size, `"64x64"`.
    pub grid: String,
    /// Work of the multigrid solve, fine-grid sweep equivalents.
    pub sweeps: u32,
    /// One red-black sweep's time divided by the grid's cells, nanoseconds.
    pub ns_per_cell_update: f64,
    /// Time of the multigrid solve to the tolerance, microseconds.
    pub solve_us: f64,
    /// Sweeps plain lexicographic Gauss–Seidel needs for the same tolerance.
    pub gauss_seidel_sweeps: u32,
    /// Time of that Gauss–Seidel solve, microseconds.
    pub gauss_seidel_us: f64,
    /// `gauss_seidel_us / solve_us`.
    pub speedup: f64,
    /// Residual the multigrid solve ended with.
    pub residual: f64,
    /// Whether the multigrid solve reached the tolerance.
    pub converged: bool,
}

/// Batches timed per measurement; the fastest counts.
const BATCHES: usize = 7;

/// Time one batch should take, so short operations repeat enough to be stable.
const BATCH_TIME: Duration = Duration::from_millis(40);

/// Most Gauss–Seidel sweeps the reference may take.
const GAUSS_SEIDEL_MAX_SWEEPS: u32 = 1_000_000;

/// Red-black sweeps per timed smoothing call.
const TIMED_SWEEPS: u32 = 64;

/// The 32×32 and 64×64 wall problems, multigrid against Gauss–Seidel.
pub fn solver_suite() -> Vec<SolverBench> {
    vec![solver_bench::<32, 32>(), solver_bench::<64, 64>()]
}

/// Mean time of `f` over a batch sized to [`BATCH_TIME`], fastest of [`BATCHES`].
fn fastest(mut f: impl FnMut()) -> Duration {
    let once = {
        let t = Instant::now();
        f();
        t.elapsed()
    };
    let reps = (BATCH_TIME.as_nanos() / once.as_nanos().max(1)).clamp(1, 100_000) as u32;
    let mut best = Duration::MAX;
    for _ in 0..BATCHES {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        best = best.min(t.elapsed() / reps);
    }
    best
}

fn solver_bench<const W: usize, const H: usize>() -> SolverBench {
    let cfg = SolverConfig::default();
    let start = wall_problem::<W, H>().expect("the suite's sizes fit the wall");
    let mut solver = Box::new(Solver::<W, H>::new());

    let mut solved = start.clone();
    let report = solver.solve(&mut solved, &cfg, Start::Cold).expect("the problem is well posed");
    let mut scratch = start.clone();
    let solve = fastest(|| {
        scratch.clone_from(&start);
        let _ = std::hint::black_box(solver.solve(&mut scratch, &cfg, Start::Cold));
    });
    // The copy back to the starting field is not the solver's work.
    let copy = fastest(|| {
        scratch.clone_from(std::hint::black_box(&start));
    });
    let solve = solve.saturating_sub(copy);

    let sweeps = SolverConfig { max_sweeps: TIMED_SWEEPS, ..cfg };
    let smooth = fastest(|| {
        let _ = std::hint::black_box(solver.smooth(&mut solved, &sweeps));
    });
    let ns_per_cell_update =
        smooth.as_secs_f64() * 1e9 / (f64::from(TIMED_SWEEPS) * (W * H) as f64);

    let mut reference = start.clone();
    let gs_report = gauss_seidel(&mut reference, GAUSS_SEIDEL_MAX_SWEEPS, cfg.tolerance);
    let gs = fastest(|| {
        scratch.clone_from(&start);
        let _ = std::hint::black_box(gauss_seidel(
            &mut scratch,
            GAUSS_SEIDEL_MAX_SWEEPS,
            cfg.tolerance,
        ));
    })
    .saturating_sub(copy);

    let solve_us = solve.as_secs_f64() * 1e6;
    let gauss_seidel_us = gs.as_secs_f64() * 1e6;
    SolverBench {
        grid: format!("{W}x{H}"),
        sweeps: report.sweeps,
        ns_per_cell_update,
        solve_us,
        gauss_seidel_sweeps: gs_report.sweeps,
        gauss_seidel_us,
        speedup: if solve_us > 0.0 { gauss_seidel_us / solve_us } else { f64::INFINITY },
        residual: f64::from(report.residual),
        converged: report.converged && gs_report.converged,
    }
}

// The scenario suite, `bench scenarios`, in bench/scenarios.rs.
mod scenarios;

pub use scenarios::{BaselineBench, ScenarioBench, TIMING_REPEATS, bench_scenario, bench_table};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_suite_reports_both_grids_with_a_real_speedup() {
        let suite = solver_suite();
        let grids: Vec<&str> = suite.iter().map(|b| b.grid.as_str()).collect();
        assert_eq!(grids, ["32x32", "64x64"]);
        for b in &suite {
            assert!(b.converged && b.residual <= 1e-5, "{b:?}");
            assert!(b.sweeps > 0 && b.sweeps < b.gauss_seidel_sweeps, "{b:?}");
            assert!(b.solve_us > 0.0 && b.gauss_seidel_us > b.solve_us, "{b:?}");
            assert!(b.ns_per_cell_update > 0.0 && b.ns_per_cell_update.is_finite(), "{b:?}");
        }
        // The JSON keys are the CLI's contract, checked through the binary in
        // tests/cli_check.rs.
    }
}
