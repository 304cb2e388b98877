//! Criterion benchmarks of the numerical core: the multigrid solve, one red-black sweep
//! and plain lexicographic Gauss–Seidel (the reference) on the benchmark problem — a grid
//! of free cells with a wall two cells thick across the middle three quarters of its
//! height, the source a quarter of the way in and the sink three quarters.
//!
//! `cargo bench -p firmware`. The same problems, with the speedup worked out, come as JSON
//! from `ehpf-sim bench solver --json FILE` (`hal_sim::bench`).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use firmware::grid::{CellKind, LocalGrid};
use firmware::solver::{Solver, SolverConfig, Start, gauss_seidel, max_residual};
use std::hint::black_box;

/// The benchmark problem.
fn wall_problem<const W: usize, const H: usize>() -> LocalGrid<W, H> {
    let mut g = LocalGrid::<W, H>::new(0.1).expect("cell size");
    for row in 0..H {
        for col in 0..W {
            let c = g.cell(col, row).expect("in range");
            let wall = (col == W / 2 || col == W / 2 - 1) && row >= H / 8 && row < H - H / 8;
            g.set_kind(c, if wall { CellKind::Obstacle } else { CellKind::Free });
        }
    }
    g.place_source(g.cell(W / 4, H / 2).expect("in range")).expect("free");
    g.place_sink(g.cell(3 * W / 4, H / 2).expect("in range")).expect("free");
    g
}

fn problem<const W: usize, const H: usize>(c: &mut Criterion, gauss_seidel_samples: usize) {
    let name = format!("{W}x{H}");
    let cfg = SolverConfig::default();
    let mut group = c.benchmark_group(format!("solver/{name}"));
    let mut solver = Box::new(Solver::<W, H>::new());
    let start = wall_problem::<W, H>();

    group.bench_function("multigrid solve to 1e-5", |b| {
        b.iter_batched_ref(
            || start.clone(),
            |g| black_box(solver.solve(g, &cfg, Start::Cold)),
            BatchSize::SmallInput,
        )
    });

    // One red-black sweep, timed per cell: the smoother's inner loop.
    let mut solved = start.clone();
    solver.solve(&mut solved, &cfg, Start::Cold).expect("solvable");
    const SWEEPS: u32 = 64;
    let sweeps = SolverConfig { max_sweeps: SWEEPS, ..cfg };
    group.throughput(Throughput::Elements(u64::from(SWEEPS) * (W * H) as u64));
    group.bench_function("red-black sweep per cell", |b| {
        b.iter(|| black_box(solver.smooth(&mut solved, &sweeps)))
    });
    group.throughput(Throughput::Elements((W * H) as u64));
    group.bench_function("max_residual per cell", |b| b.iter(|| black_box(max_residual(&solved))));

    group.sample_size(gauss_seidel_samples);
    group.bench_function("lexicographic Gauss-Seidel solve to 1e-5", |b| {
        b.iter_batched_ref(
            || start.clone(),
            |g| black_box(gauss_seidel(g, 1_000_000, cfg.tolerance)),
            BatchSize::SmallInput,
        )
    });
    group.finish();
}

fn benches(c: &mut Criterion) {
    problem::<32, 32>(c, 20);
    problem::<64, 64>(c, 10);
}

criterion_group!(solver, benches);
criterion_main!(solver);
