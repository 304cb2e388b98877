//! Link-time proof that the firmware's code paths contain no reachable panic.
//!
//! Built as `cargo build --release --bin no_panic --features panic-never` (run by
//! `cargo xtask no-panic`). `panic-never`'s panic handler calls a symbol that does not exist,
//! so the link fails if any panic path is still reachable after optimisation. With only
//! `--features no-log` it links with a plain panic handler instead, so the panic call sites
//! that survive can be found in the ELF. Every input comes
//! from a volatile read and every result goes to a volatile write, so the optimiser can neither
//! fold the calls into constants nor drop them. Logging is compiled out (`log/max_level_off`)
//! so that `core::fmt`'s own internals are not what is tested.
//!
//! What it links: the numeric core (grid rasterisation and inflation, the solver, the
//! streamline tracer) and geometry. When `firmware::control::ControlLoop` lands, its `step`
//! replaces the body of [`cycle`], with the drivers over buses whose answers are volatile
//! reads, and so covers everything a control cycle runs.
//!
//! Debug builds keep every overflow and bounds check, so this is meaningful in release only.
#![no_std]
#![no_main]

use core::ptr::{read_volatile, write_volatile};
use cortex_m_rt::entry;
use firmware::Vec2;
use firmware::field::{self, TraceConfig};
use firmware::grid::{CellKind, LocalGrid};
use firmware::solver::{Solver, SolverConfig, Start};
#[cfg(feature = "panic-never")]
use panic_never as _;

/// The diagnostic build's handler: it only has to exist, so the panic call sites survive.
#[cfg(not(feature = "panic-never"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    cortex_m::asm::udf()
}

/// Grid side, cells: the size the board runs.
const SIDE: usize = 64;
/// Inputs the optimiser cannot know.
const INPUTS: usize = 12;

static mut INPUT: [u32; INPUTS] = [0; INPUTS];
static mut OUTPUT: [u32; 4] = [0; 4];

/// The `i`-th input (taken modulo [`INPUTS`]).
fn input_u32(i: usize) -> u32 {
    // SAFETY: a volatile read of a static only this single-threaded program touches; the index
    // is reduced into range first.
    unsafe { read_volatile((&raw const INPUT).cast::<u32>().wrapping_add(i % INPUTS)) }
}

/// The `i`-th input as an f32 (any bits: NaN and infinities included).
fn input(i: usize) -> f32 {
    f32::from_bits(input_u32(i))
}

fn output(i: usize, value: u32) {
    // SAFETY: as in `input_u32`.
    unsafe { write_volatile((&raw mut OUTPUT).cast::<u32>().wrapping_add(i % 4), value) }
}

fn point(i: usize) -> Vec2 {
    Vec2::new(input(i), input(i + 1))
}

/// One planning cycle of the numeric core on arbitrary inputs.
fn cycle(grid: &mut LocalGrid<SIDE, SIDE>, solver: &mut Solver<SIDE, SIDE>) {
    grid.recentre(point(0));
    grid.mark_sector(point(0), input(2), input(3), input(4), CellKind::Free, None);
    grid.mark_arc(point(0), input(5), input(3), input(4), CellKind::Obstacle);
    grid.mark_segment(point(6), point(8), CellKind::Obstacle);
    grid.inflate_obstacles(input(10));
    if let Some(c) = grid.cell_at(point(0)) {
        let _ = grid.place_source(c);
    }
    if let Some(c) = grid.cell_at(point(8)) {
        let _ = grid.place_sink(c);
    }
    let cfg = SolverConfig { omega: input(11), max_sweeps: input_u32(1), tolerance: input(2) };
    let start = if input_u32(3) & 1 == 0 { Start::Cold } else { Start::Warm };
    if let Ok(report) = solver.solve(grid, &cfg, start) {
        output(0, report.sweeps);
        output(1, report.residual.to_bits());
    }
    let tcfg = TraceConfig {
        step_m: input(4),
        max_steps: input_u32(5) as u16,
        min_gradient: input(6),
        arrive_m: input(7),
    };
    if let Ok(line) = field::trace::<SIDE, SIDE, 512>(grid, point(0), point(8), &tcfg) {
        let last = line.points.last().copied().unwrap_or(Vec2::zeros());
        output(2, last.x.to_bits() ^ last.y.to_bits());
        output(3, line.outcome as u32);
    }
    output(2, firmware::geometry::wrap_angle(input(9)).to_bits());
    output(3, firmware::geometry::distance(point(0), point(6)).to_bits());
}

#[entry]
fn main() -> ! {
    let mut grid = match LocalGrid::<SIDE, SIDE>::new(input(0)) {
        Ok(grid) => grid,
        Err(_) => loop {
            cortex_m::asm::wfi();
        },
    };
    let mut solver = Solver::<SIDE, SIDE>::new();
    loop {
        cycle(&mut grid, &mut solver);
    }
}
