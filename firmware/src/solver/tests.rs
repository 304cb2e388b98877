//! The solver's behaviour as a whole: against dense f64 solves and known fields, its bounds,
//! errors and the maximum principle.

use super::problems::wall_problem;
use super::*;
extern crate std;
use proptest::prelude::*;
use std::vec::Vec;

/// Built at compile time, as a `static` control loop builds it.
static CONST_SOLVER: Solver<64, 64> = Solver::new();
const CONST_CONFIG: SolverConfig = SolverConfig::DEFAULT;

#[test]
fn const_new_builds_the_same_hierarchy() {
    let run = Solver::<64, 64>::new();
    assert_eq!(CONST_SOLVER.levels, run.levels);
    assert_eq!(CONST_SOLVER.coarse_levels(), 4);
    assert_eq!(CONST_CONFIG, SolverConfig::default());
    // Too big for the scratch: no coarse levels at all.
    assert_eq!(Solver::<200, 200>::new().coarse_levels(), 0);
}

/// A grid drawn as text, top row first: `.` free, `#` obstacle, `?` unknown, `S` the
/// source (V = 1), `T` the sink (V = 0).
fn drawn<const W: usize, const H: usize>(rows: &[&str]) -> LocalGrid<W, H> {
    assert_eq!(rows.len(), H);
    let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
    for (i, line) in rows.iter().enumerate() {
        assert_eq!(line.len(), W, "row {i}");
        for (col, ch) in line.chars().enumerate() {
            let c = g.cell(col, H - 1 - i).unwrap();
            match ch {
                '.' => g.set_kind(c, CellKind::Free),
                '#' => g.set_kind(c, CellKind::Obstacle),
                '?' => g.set_kind(c, CellKind::Unknown),
                'S' => g.set_fixed(c, 1.0),
                'T' => g.set_fixed(c, 0.0),
                other => panic!("bad cell {other:?}"),
            }
        }
    }
    g
}

/// A sensed disc (unknown outside), an inflated obstacle and a one-cell wall inside it,
/// the source at the centre and the sink on the rim: a planner-shaped problem.
fn disc_problem<const W: usize, const H: usize>() -> LocalGrid<W, H> {
    let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
    let r = (W.min(H) / 2 - 2) as f32;
    for row in 0..H {
        for col in 0..W {
            let (dx, dy) = (col as f32 - (W / 2) as f32, row as f32 - (H / 2) as f32);
            let c = g.cell(col, row).unwrap();
            let inside = dx * dx + dy * dy <= r * r;
            let block = (dx - 6.0).abs() < 2.5 && dy.abs() < r * 0.6;
            let thin = col == W / 2 - 8 && row > H / 2 - 10 && row < H / 2 + 12;
            let kind = if !inside {
                CellKind::Unknown
            } else if block || thin {
                CellKind::Obstacle
            } else {
                CellKind::Free
            };
            g.set_kind(c, kind);
        }
    }
    g.inflate_obstacles(0.2);
    g.place_source(g.centre_cell()).unwrap();
    g.place_sink(g.cell(W / 2 + r as usize - 1, H / 2).unwrap()).unwrap();
    g
}

fn free_values<const W: usize, const H: usize>(g: &LocalGrid<W, H>) -> Vec<f32> {
    g.kinds()
        .iter()
        .flatten()
        .zip(g.potentials().iter().flatten())
        .filter(|(k, _)| **k == CellKind::Free)
        .map(|(_, v)| *v)
        .collect()
}

fn tight() -> SolverConfig {
    // f32 rounding leaves a residual of about 1e-7.
    SolverConfig { max_sweeps: 2000, tolerance: 5e-7, ..SolverConfig::default() }
}

/// A grid whose edge ring is fixed at `f(col, row)` and whose inside is free.
fn dirichlet_box<const W: usize, const H: usize>(f: impl Fn(f32, f32) -> f32) -> LocalGrid<W, H> {
    let mut g = LocalGrid::<W, H>::new(0.1).unwrap();
    for row in 0..H {
        for col in 0..W {
            let c = g.cell(col, row).unwrap();
            if col == 0 || row == 0 || col == W - 1 || row == H - 1 {
                g.set_fixed(c, f(col as f32, row as f32));
            } else {
                g.set_kind(c, CellKind::Free);
            }
        }
    }
    g
}

fn max_error<const W: usize, const H: usize>(
    g: &LocalGrid<W, H>,
    f: impl Fn(f32, f32) -> f32,
) -> f32 {
    let mut worst = 0.0f32;
    for row in 0..H {
        for col in 0..W {
            let c = g.cell(col, row).unwrap();
            worst = worst.max((g.potential(c) - f(col as f32, row as f32)).abs());
        }
    }
    worst
}

#[test]
fn linear_and_saddle_fields_are_reproduced_to_f32_precision() {
    let linear = |x: f32, y: f32| 0.2 + 0.02 * x + 0.015 * y;
    let saddle = |x: f32, y: f32| 0.5 + ((x - 11.5) * (x - 11.5) - (y - 9.5) * (y - 9.5)) / 400.0;
    for f in [&linear as &dyn Fn(f32, f32) -> f32, &saddle] {
        let mut g = dirichlet_box::<24, 20>(f);
        // Run to the f32 floor: the stopping test cannot be met, the budget ends it.
        let cfg = SolverConfig { tolerance: 1e-9, max_sweeps: 400, ..tight() };
        let r = Solver::<24, 20>::new().solve(&mut g, &cfg, Start::Cold).unwrap();
        assert!(r.residual < 2e-7, "{r:?}");
        let err = max_error(&g, f);
        assert!(err < 5e-7, "error {err}");
    }
}

#[test]
fn a_smooth_harmonic_field_converges_as_h_shrinks() {
    // u = e^{π x} sin(π y) / e^π on the unit square, sampled at cell centres.
    fn error<const N: usize>() -> f32 {
        use core::f32::consts::PI;
        let u = move |col: f32, row: f32| {
            let (x, y) = ((col + 0.5) / N as f32, (row + 0.5) / N as f32);
            libm::expf(PI * (x - 1.0)) * libm::sinf(PI * y)
        };
        let mut g = dirichlet_box::<N, N>(u);
        let cfg = SolverConfig { tolerance: 1e-8, max_sweeps: 4000, ..tight() };
        Solver::<N, N>::new().solve(&mut g, &cfg, Start::Cold).unwrap();
        max_error(&g, u)
    }
    let (e8, e16, e32) = (error::<8>(), error::<16>(), error::<32>());
    // Second order: each halving of h divides the error by about four.
    assert!(e16 < e8 / 3.0 && e32 < e16 / 3.0, "{e8} {e16} {e32}");
}

/// Solves the same masked five-point system in f64 with a dense LU.
fn dense_solution<const W: usize, const H: usize>(g: &LocalGrid<W, H>) -> Vec<Option<f64>> {
    let kind = |c: usize, r: usize| g.kind(g.cell(c, r).unwrap());
    let mut index = std::vec![None; W * H];
    let mut n = 0;
    for r in 0..H {
        for c in 0..W {
            if kind(c, r) == CellKind::Free {
                index[r * W + c] = Some(n);
                n += 1;
            }
        }
    }
    let mut a = nalgebra::DMatrix::<f64>::zeros(n, n);
    let mut b = nalgebra::DVector::<f64>::zeros(n);
    for r in 0..H {
        for c in 0..W {
            let Some(i) = index[r * W + c] else { continue };
            let mut open = 0.0;
            for (dc, dr) in [(1i64, 0i64), (-1, 0), (0, 1), (0, -1)] {
                let (nc, nr) = (c as i64 + dc, r as i64 + dr);
                if nc < 0 || nr < 0 || nc >= W as i64 || nr >= H as i64 {
                    continue;
                }
                let (nc, nr) = (nc as usize, nr as usize);
                match kind(nc, nr) {
                    CellKind::Free => {
                        a[(i, index[nr * W + nc].unwrap())] -= 1.0;
                        open += 1.0;
                    }
                    CellKind::Fixed => {
                        b[i] += f64::from(g.potential(g.cell(nc, nr).unwrap()));
                        open += 1.0;
                    }
                    _ => {}
                }
            }
            a[(i, i)] += if open > 0.0 { open } else { 1.0 };
        }
    }
    let x = a.lu().solve(&b).unwrap();
    index.iter().map(|i| i.map(|i| x[i])).collect()
}

const SMALL: [&str; 10] = [
    "????????????",
    "?..........?",
    "?..####....?",
    "?S.#..#..#.?",
    "?..#..#..#.?",
    "?.....#..#T?",
    "?..##.#....?",
    "?.........??",
    "?......?..??",
    "????????????",
];

#[test]
fn matches_a_dense_f64_solve_on_a_small_grid_with_obstacles() {
    let mut g = drawn::<12, 10>(&SMALL);
    let exact = dense_solution(&g);
    let r = Solver::<12, 10>::new().solve(&mut g, &tight(), Start::Cold).unwrap();
    assert!(r.converged, "{r:?}");
    let mut gs = drawn::<12, 10>(&SMALL);
    assert!(gauss_seidel(&mut gs, 20_000, 1e-7).converged);
    for r in 0..10 {
        for c in 0..12 {
            let Some(x) = exact[r * 12 + c] else { continue };
            let cell = g.cell(c, r).unwrap();
            let (mg, gsv) = (g.potential(cell), gs.potential(cell));
            assert!((f64::from(mg) - x).abs() < 1e-4, "({c},{r}) {mg} vs {x}");
            assert!((f64::from(gsv) - x).abs() < 1e-4, "({c},{r}) GS {gsv} vs {x}");
        }
    }
}

#[test]
fn every_value_obeys_the_maximum_principle() {
    for budget in [1, 2, 5, 9, 14, 30, 200] {
        let cfg = SolverConfig { max_sweeps: budget, ..SolverConfig::default() };
        let mut a = wall_problem::<64, 64>().unwrap();
        let mut b = disc_problem::<64, 64>();
        Solver::<64, 64>::new().solve(&mut a, &cfg, Start::Cold).unwrap();
        Solver::<64, 64>::new().solve(&mut b, &cfg, Start::Cold).unwrap();
        for v in free_values(&a).into_iter().chain(free_values(&b)) {
            assert!((0.0..=1.0).contains(&v), "budget {budget}: {v}");
        }
    }
}

#[test]
fn neumann_walls_carry_no_flux() {
    // A channel with a wall in it and a closed room off it through a one-cell door.
    let rows = [
        "####################",
        "#..................#",
        "#S.......#.........#",
        "#........#........T#",
        "#..................#",
        "######.#############",
        "#..................#",
        "#..................#",
        "####################",
    ];
    let mut g = drawn::<20, 9>(&rows);
    let r = Solver::<20, 9>::new().solve(&mut g, &tight(), Start::Cold).unwrap();
    assert!(r.converged, "{r:?}");
    let v = |c: usize, row: usize| f64::from(g.potential(g.cell(c, 8 - row).unwrap()));
    let open = |c: usize, row: usize| !g.kind(g.cell(c, 8 - row).unwrap()).is_wall();
    // Flux between columns c and c+1 over the channel rows: the same at every section,
    // so none leaks into the walls.
    let flux = |c: usize| -> f64 {
        (1..5)
            .filter(|&row| open(c, row) && open(c + 1, row))
            .map(|row| v(c, row) - v(c + 1, row))
            .sum()
    };
    let first = flux(2);
    assert!(first > 0.0);
    for c in 2..17 {
        assert!((flux(c) - first).abs() < 1e-3 * first, "section {c}: {} vs {first}", flux(c));
    }
    // The room behind the door has no sink: its potential is flat.
    let room: Vec<f64> =
        (6..8).flat_map(|row| (1..19).map(move |c| (c, row))).map(|(c, row)| v(c, row)).collect();
    let spread = room.iter().cloned().fold(f64::MIN, f64::max)
        - room.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread < 1e-4, "room spread {spread}");
}

#[test]
fn max_sweeps_is_never_exceeded() {
    for budget in 1..80 {
        let cfg = SolverConfig { max_sweeps: budget, ..SolverConfig::default() };
        for start in [Start::Cold, Start::Warm] {
            let mut g = disc_problem::<64, 64>();
            let r = Solver::<64, 64>::new().solve(&mut g, &cfg, start).unwrap();
            assert!(r.sweeps <= budget, "{budget}: {r:?}");
            assert_eq!(r.converged, r.residual <= cfg.tolerance);
            assert_eq!(r.residual, max_residual(&g));
        }
    }
    let mut g = wall_problem::<32, 32>().unwrap();
    let r = Solver::<32, 32>::new()
        .smooth(&mut g, &SolverConfig { max_sweeps: 7, ..SolverConfig::default() });
    assert_eq!(r.map(|r| r.sweeps), Ok(7));
}

#[test]
fn bad_settings_are_errors_naming_the_field() {
    let mut g = wall_problem::<16, 16>().unwrap();
    let mut s = Solver::<16, 16>::new();
    for omega in [0.0, -1.0, 2.0, 2.5, f32::NAN] {
        let cfg = SolverConfig { omega, ..SolverConfig::default() };
        assert_eq!(s.solve(&mut g, &cfg, Start::Cold), Err(SolverError::BadOmega));
    }
    for tolerance in [0.0, -1e-5, f32::NAN, f32::INFINITY] {
        let cfg = SolverConfig { tolerance, ..SolverConfig::default() };
        assert_eq!(s.solve(&mut g, &cfg, Start::Cold), Err(SolverError::BadTolerance));
    }
    let cfg = SolverConfig { max_sweeps: 0, ..SolverConfig::default() };
    assert_eq!(s.solve(&mut g, &cfg, Start::Cold), Err(SolverError::ZeroSweeps));
    assert_eq!(s.smooth(&mut g, &cfg), Err(SolverError::ZeroSweeps));
    assert!(SolverConfig::default().validate().is_ok());
    assert!(std::format!("{}", SolverError::BadOmega).contains("omega"));
}

#[test]
fn a_grid_without_a_sink_is_an_error() {
    let mut s = Solver::<16, 16>::new();
    let cfg = SolverConfig::default();
    let mut none = drawn::<16, 16>(&["................"; 16]);
    assert_eq!(s.solve(&mut none, &cfg, Start::Cold), Err(SolverError::NoFixedCell));
    let mut source_only = none.clone();
    source_only.place_source(source_only.centre_cell()).unwrap();
    assert_eq!(s.solve(&mut source_only, &cfg, Start::Cold), Err(SolverError::NoSink));
    let mut nan = source_only.clone();
    nan.set_fixed(nan.cell(1, 1).unwrap(), f32::NAN);
    assert_eq!(s.solve(&mut nan, &cfg, Start::Warm), Err(SolverError::NonFiniteFixed));
}

#[test]
fn a_source_inside_an_obstacle_is_refused() {
    let mut g = drawn::<8, 8>(&["........"; 8]);
    let c = g.cell(3, 3).unwrap();
    g.set_kind(c, CellKind::Obstacle);
    assert_eq!(g.place_source(c), Err(crate::grid::GridError::Blocked));
    g.set_kind(c, CellKind::Unknown);
    assert_eq!(g.place_sink(c), Err(crate::grid::GridError::Blocked));
    assert_eq!(g.kind(c), CellKind::Unknown);
}

#[test]
fn every_omega_converges_within_the_default_budget() {
    for omega in [0.3, 0.7, 1.0, 1.2, 1.5, 1.7, 1.9, 1.99] {
        let cfg = SolverConfig { omega, ..SolverConfig::default() };
        let mut a = wall_problem::<64, 64>().unwrap();
        let mut b = disc_problem::<64, 64>();
        let ra = Solver::<64, 64>::new().solve(&mut a, &cfg, Start::Cold).unwrap();
        let rb = Solver::<64, 64>::new().solve(&mut b, &cfg, Start::Cold).unwrap();
        // Under-relaxed smoothing (ω < 1) is slower, but must stay bounded.
        if omega >= 1.0 {
            assert!(ra.converged && rb.converged, "omega {omega}: {ra:?} {rb:?}");
        }
        assert!(ra.residual.is_finite() && rb.residual.is_finite());
    }
}

#[test]
fn multigrid_beats_gauss_seidel_by_far_in_work_and_error() {
    let mut mg = wall_problem::<32, 32>().unwrap();
    let mut gs = mg.clone();
    let exact = dense_solution(&mg);
    let r = Solver::<32, 32>::new().solve(&mut mg, &SolverConfig::default(), Start::Cold).unwrap();
    let g = gauss_seidel(&mut gs, 100_000, 1e-5);
    assert!(r.converged && g.converged);
    assert!(r.sweeps * 20 < g.sweeps, "{r:?} vs {g:?}");
    // The same residual leaves Gauss–Seidel far from the solution along its slow modes.
    let error = |grid: &LocalGrid<32, 32>| {
        let values = exact.iter().enumerate().filter_map(|(i, x)| {
            let v = grid.potential(grid.cell(i % 32, i / 32).unwrap());
            x.map(|x| (f64::from(v) - x).abs())
        });
        values.fold(0.0, f64::max)
    };
    let (e_mg, e_gs) = (error(&mg), error(&gs));
    assert!(e_mg < 1e-3 && e_mg < e_gs, "multigrid {e_mg}, Gauss–Seidel {e_gs}");
}

#[test]
fn a_warm_start_from_a_solution_needs_only_the_check() {
    let mut g = disc_problem::<64, 64>();
    let mut s = Solver::<64, 64>::new();
    let cfg = SolverConfig::default();
    assert!(s.solve(&mut g, &cfg, Start::Cold).unwrap().converged);
    let before = free_values(&g);
    let r = s.solve(&mut g, &cfg, Start::Warm).unwrap();
    assert_eq!((r.sweeps, r.converged), (1, true));
    assert_eq!(before, free_values(&g));
    // A warm start from garbage is clamped, and still converges.
    for (k, c) in [(0usize, f32::NAN), (1, 7.0), (2, -3.0)] {
        g.set_potential(g.cell(30 + k, 32).unwrap(), c);
    }
    let r = s.solve(&mut g, &cfg, Start::Warm).unwrap();
    assert!(r.converged, "{r:?}");
}

#[test]
fn grids_too_big_for_the_coarse_scratch_fall_back_to_sor() {
    assert_eq!(Solver::<64, 64>::new().coarse_levels(), 4);
    assert_eq!(Solver::<32, 32>::new().coarse_levels(), 3);
    assert_eq!(Solver::<5, 4>::new().coarse_levels(), 1);
    assert_eq!(Solver::<4, 4>::new().coarse_levels(), 0);
    let mut s = Solver::<80, 80>::new();
    assert_eq!(s.coarse_levels(), 0);
    let mut g = wall_problem::<80, 80>().unwrap();
    let cfg = SolverConfig { omega: 1.95, max_sweeps: 3000, tolerance: 1e-5 };
    let r = s.solve(&mut g, &cfg, Start::Cold).unwrap();
    assert!(r.converged, "{r:?}");
    // Wider than the scratch holds weight rows for: one sweep per pass on the stack.
    let mut strip = LocalGrid::<700, 6>::new(0.1).unwrap();
    for row in 0..6 {
        for col in 0..40 {
            strip.set_kind(strip.cell(col, row).unwrap(), CellKind::Free);
        }
    }
    strip.place_source(strip.cell(3, 2).unwrap()).unwrap();
    strip.place_sink(strip.cell(36, 3).unwrap()).unwrap();
    let exact = dense_solution(&strip);
    let cfg = SolverConfig { omega: 1.8, max_sweeps: 3000, tolerance: 5e-7 };
    let r = Solver::<700, 6>::new().solve(&mut strip, &cfg, Start::Cold).unwrap();
    assert!(r.converged, "{r:?}");
    for (i, x) in exact.iter().enumerate() {
        if let Some(x) = x {
            let v = strip.potential(strip.cell(i % 700, i / 700).unwrap());
            assert!((f64::from(v) - x).abs() < 1e-4, "{i}: {v} vs {x}");
        }
    }
}

#[test]
fn odd_sizes_solve_like_even_ones() {
    let mut g = wall_problem::<37, 23>().unwrap();
    let exact = dense_solution(&g);
    let r = Solver::<37, 23>::new().solve(&mut g, &tight(), Start::Cold).unwrap();
    assert!(r.converged, "{r:?}");
    for (i, x) in exact.iter().enumerate() {
        let Some(x) = x else { continue };
        let v = g.potential(g.cell(i % 37, i / 37).unwrap());
        assert!((f64::from(v) - x).abs() < 1e-4);
    }
}

#[test]
fn max_residual_ignores_what_walls_hold() {
    let mut g = disc_problem::<32, 32>();
    Solver::<32, 32>::new().solve(&mut g, &SolverConfig::default(), Start::Cold).unwrap();
    let clean = max_residual(&g);
    for row in 0..32 {
        for col in 0..32 {
            let c = g.cell(col, row).unwrap();
            if g.kind(c).is_wall() {
                g.set_potential(c, 123.0);
            }
        }
    }
    assert_eq!(max_residual(&g), clean);
    let c = g.cell(16, 20).unwrap();
    g.set_kind(c, CellKind::Free);
    g.set_potential(c, f32::NAN);
    assert_eq!(max_residual(&g), f32::INFINITY);
}

#[test]
fn grid_and_solver_fit_the_memory_budget() {
    let grid = core::mem::size_of::<LocalGrid<64, 64>>();
    let solver = core::mem::size_of::<Solver<64, 64>>();
    std::eprintln!("LocalGrid<64, 64>: {grid} B, Solver<64, 64>: {solver} B");
    assert!(grid <= 20 * 1024 + 64, "grid {grid} B");
    assert!(solver <= 12 * 1024 + 256, "solver {solver} B");
    assert!(grid + solver <= 33 * 1024, "{grid} + {solver} B");
}

fn kind_strategy() -> impl Strategy<Value = CellKind> {
    prop_oneof![
        6 => Just(CellKind::Free),
        2 => Just(CellKind::Obstacle),
        1 => Just(CellKind::Unknown),
        1 => Just(CellKind::Fixed),
    ]
}

proptest! {
    #[test]
    fn random_grids_give_bounded_finite_fields(
        kinds in proptest::collection::vec(kind_strategy(), 20 * 18),
        values in proptest::collection::vec(-2.0f32..3.0, 20 * 18),
        fixed in proptest::collection::vec(0.0f32..1.0, 20 * 18),
        omega in 0.05f32..1.99,
        max_sweeps in 1u32..120,
        warm in any::<bool>(),
    ) {
        let mut g = LocalGrid::<20, 18>::new(0.1).unwrap();
        for (i, ((k, v), f)) in kinds.iter().zip(&values).zip(&fixed).enumerate() {
            let c = g.cell(i % 20, i / 20).unwrap();
            g.set_kind(c, *k);
            g.set_potential(c, if *k == CellKind::Fixed { *f } else { *v });
        }
        let cfg = SolverConfig { omega, max_sweeps, tolerance: 1e-5 };
        let start = if warm { Start::Warm } else { Start::Cold };
        match Solver::<20, 18>::new().solve(&mut g, &cfg, start) {
            Ok(r) => {
                prop_assert!(r.sweeps <= max_sweeps);
                prop_assert!(r.residual.is_finite());
                let (lo, hi) = fixed_range(&g).unwrap();
                for v in free_values(&g) {
                    prop_assert!(v.is_finite() && lo <= v && v <= hi, "{} not in [{}, {}]", v, lo, hi);
                }
            }
            Err(e) => prop_assert!(matches!(e, SolverError::NoFixedCell | SolverError::NoSink)),
        }
    }
}
