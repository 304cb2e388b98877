//! Criterion benchmarks of the numerical core: the multigrid solve, one red-black sweep, the
//! residual and plain lexicographic Gauss–Seidel (the reference) on the benchmark problem,
//! [`firmware::solver::problems::wall_problem`].
//!
//! `cargo bench -p firmware`. The same problems, with the speedup worked out, come as JSON
//! from `ehpf-sim bench solver --json FILE` (`hal_sim::bench`).

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use firmware::solver::problems::wall_problem;
use firmware::solver::{Solver, SolverConfig, Start, gauss_seidel, max_residual};
use std::hint::black_box;

fn problem<const W: usize, const H: usize>(c: &mut Criterion, gauss_seidel_samples: usize) {
    let name = format!("{W}x{H}");
    let cfg = SolverConfig::default();
    let mut group = c.benchmark_group(format!("solver/{name}"));
    let mut solver = Box::new(Solver::<W, H>::new());
    let start = wall_problem::<W, H>().expect("the benchmark sizes fit the wall");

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
