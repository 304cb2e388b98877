//! The numeric core alone on QEMU's mps2-an386: one cold plan on a fixed 64 × 64 grid.
//!
//! A benchmark for the solver and tracer, apart from the control loop: the same records as
//! `closed_loop` (one `cycle`, the streamline's points), exit 0 when the streamline arrives.
//! Not part of `cargo xtask ci`; run it from this folder with
//! `cargo run --release --bin numeric_core`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use ehpf_qemu::meter::Meter;
use ehpf_qemu::report::{self, Phase};

#[entry]
fn main() -> ! {
    ehpf_qemu::run_and_exit("numeric_core", run)
}

/// The measured run: `true` when the streamline arrives.
fn run(meter: &Meter) -> bool {
    workload::run(meter)
}

/// One planning cycle of the numeric core on a 64 × 64 grid, measured phase by phase.
///
/// The robot (q_s) sits at the grid centre; the sensed region is the disc of the sonar range
/// ε = 3 m around it; a 3 m wall 1.2 m ahead, from 1 m left to 2 m right (inflated by δ =
/// 0.2 m), stands between it and the sink q_p 2.5 m ahead, so the streamline goes round its
/// left end. "sense" is the rasterisation, "solve" the SOR/multigrid solve of
/// Eq. 3 from cold, "trace" the streamline from q_s to q_p.
mod workload {
    use super::*;
    use ehpf_qemu::report::{PhaseMeter, Profiler};
    use ehpf_qemu::static_cell::StaticCell;
    use firmware::Vec2;
    use firmware::field::{self, TraceConfig, TraceOutcome};
    use firmware::grid::{CellKind, DEFAULT_CELL_M, GridError, LocalGrid};
    use firmware::solver::{Solver, SolverConfig, Start};

    /// Grid side, cells (DESIGN's 64 × 64 local grid).
    const SIDE: usize = 64;
    /// Most points of one traced segment.
    const MAX_POINTS: usize = 512;
    /// Sonar range ε, metres.
    const RANGE_M: f32 = 3.0;
    /// Robot radius δ, metres.
    const DELTA_M: f32 = 0.2;

    type Grid = LocalGrid<SIDE, SIDE>;

    /// The firmware's large state, in `.bss` (counted as static RAM, not stack).
    static GRID: StaticCell<Result<Grid, GridError>> = StaticCell::new();
    static SOLVER: StaticCell<Solver<SIDE, SIDE>> = StaticCell::new();

    pub fn run(meter: &Meter) -> bool {
        let (Some(Ok(grid)), Some(solver)) =
            (GRID.init_with(|| Grid::new(DEFAULT_CELL_M)), SOLVER.init_with(Solver::new))
        else {
            hprintln!("closed_loop: the grid or solver could not be made");
            return false;
        };
        let source = Vec2::new(0.0, 0.0);
        let sink = Vec2::new(0.0, 2.5);
        let mut phases = PhaseMeter::new(meter);

        phases.enter(Phase::Sense);
        grid.mark_sector(source, RANGE_M, 0.0, core::f32::consts::TAU, CellKind::Free, None);
        grid.mark_segment(Vec2::new(-1.0, 1.2), Vec2::new(2.0, 1.2), CellKind::Obstacle);
        grid.inflate_obstacles(DELTA_M);
        let q_s = grid.cell_at(source).map(|c| grid.place_source(c));
        let q_p = grid.cell_at(sink).map(|c| grid.place_sink(c));

        phases.enter(Phase::Solve);
        let solved = solver.solve(grid, &SolverConfig::default(), Start::Cold);

        phases.enter(Phase::Trace);
        let line =
            field::trace::<SIDE, SIDE, MAX_POINTS>(grid, source, sink, &TraceConfig::default());
        let mut counts = phases.finish();

        if !matches!((q_s, q_p), (Some(Ok(())), Some(Ok(())))) {
            hprintln!("closed_loop: could not place q_s or q_p");
            return false;
        }
        let solved = match solved {
            Ok(report) => report,
            Err(e) => {
                hprintln!("closed_loop: solve failed: {}", e);
                return false;
            }
        };
        counts.sweeps = solved.sweeps;
        report::cycle(0, &counts);
        // f32 bits, not `{:e}`: float formatting would add ~15 KiB of flash to the board.
        log::info!(
            "solve: {} sweeps, residual bits {:08x}, converged {}",
            solved.sweeps,
            solved.residual.to_bits(),
            solved.converged
        );
        let line = match line {
            Ok(line) => line,
            Err(e) => {
                hprintln!("closed_loop: trace failed: {}", e);
                return false;
            }
        };
        log::info!("trace: {} points, {:?}", line.points.len(), line.outcome);
        for (i, p) in (0u32..).zip(line.points.iter()) {
            report::point(i, p.x, p.y, 0.0);
        }
        let reached = line.outcome == TraceOutcome::Arrived;
        report::result(reached, 1);
        reached
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    ehpf_qemu::exit(false)
}
