//! Criterion benchmarks of one plan, piece by piece, on what the robot senses at the paper
//! scenario's start (`hal_sim::paper::world`, `SimSetup::paper`, all 16 sonars, noise-free):
//!
//! - **set-up**: `Planner::prepare` — the scan rasterised into Ω_s (free cones, echo arcs and
//!   their shadows), the obstacles inflated by δ + margin, the reachability masks;
//! - **decide**: `Planner::decide`, the paper's Steps 2–4, choosing q_p;
//! - **whole plan**: set-up, decision, q_s and q_p placed, a cold multigrid solve of Eq. 3 to
//!   the configured tolerance and the streamline traced from q_s to q_p.
//!
//! `cargo bench -p hal_sim --bench plan`. The chip's counts of the same phases come from
//! `cargo xtask qemu`.

use std::hint::black_box;

use criterion::{BatchSize, Criterion, criterion_group, criterion_main};
use firmware::Vec2;
use firmware::config::Config;
use firmware::drivers::sonar::Reading;
use firmware::field::{self, Streamline};
use firmware::grid::LocalGrid;
use firmware::planner::{Decision, Masks, PlanInput, Planner};
use firmware::sensing::{Scan, lattice_centre};
use firmware::solver::{Solver, Start};
use hal_sim::sim::SimSetup;

/// Grid side, cells (DESIGN's 64 × 64 local grid).
const SIDE: usize = 64;

type Grid = LocalGrid<SIDE, SIDE>;

/// The scan the robot takes standing at the paper scenario's start.
fn first_scan(setup: &SimSetup) -> Scan {
    let world = hal_sim::paper::world().expect("the paper world builds");
    let cfg = &setup.config;
    let mut scan = Scan::new(cfg);
    for k in 0..cfg.sonar_count {
        let echo = setup.sonar.true_echo_m(&world, setup.start, k, cfg.sonar_range_m);
        let reading = echo.map_or(Reading::NoEcho, Reading::Range);
        scan.update(k, reading, setup.start, 0);
    }
    scan
}

/// A grid on the world lattice around q_s, as the control loop places it.
fn grid_at(cfg: &Config, q_s: Vec2) -> Grid {
    let mut grid = Grid::new(cfg.cell_m).expect("the paper's cell size is valid");
    grid.recentre(lattice_centre(q_s, cfg.cell_m));
    grid
}

fn plan(c: &mut Criterion) {
    let setup = SimSetup::paper();
    let cfg = setup.config;
    let scan = first_scan(&setup);
    let q_s = setup.start.position;
    let input = PlanInput::new(&scan, &cfg, q_s, setup.goal, cfg.goal_tolerance_m);
    let mut g = c.benchmark_group("plan");

    let mut grid = Box::new(grid_at(&cfg, q_s));
    let mut masks = Box::new(Masks::<SIDE>::new());
    g.bench_function("set-up (prepare)", |b| {
        b.iter(|| black_box(Planner::prepare(&mut grid, &mut masks, &input)))
    });

    Planner::prepare(&mut grid, &mut masks, &input);
    g.bench_function("decide (paper Steps 2-4)", |b| {
        b.iter_batched_ref(
            Planner::new,
            |planner| black_box(planner.decide(&grid, &masks, &input)),
            BatchSize::SmallInput,
        )
    });

    let mut solver = Box::new(Solver::<SIDE, SIDE>::new());
    g.bench_function("whole plan (set-up, decide, solve, trace)", |b| {
        b.iter(|| {
            Planner::prepare(&mut grid, &mut masks, &input);
            let Decision::Plan(choice) = Planner::new().decide(&grid, &masks, &input) else {
                panic!("the paper's first view has a q_p");
            };
            let source = grid.cell_at(q_s).expect("q_s lies in its own grid");
            grid.place_source(source).expect("q_s is free");
            grid.place_sink(choice.cell).expect("q_p is free");
            let solved = solver.solve(&mut grid, &cfg.solver, Start::Cold).expect("solvable");
            let line: Streamline<256> =
                field::trace(&grid, q_s, choice.target, &cfg.trace).expect("a streamline");
            black_box((solved, line.points.len()))
        })
    });
    g.finish();
}

criterion_group!(benches, plan);
criterion_main!(benches);
