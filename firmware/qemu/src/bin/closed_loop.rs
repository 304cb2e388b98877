//! The ehpf closed loop on QEMU's mps2-an386, measured.
//!
//! Runs the firmware's `ControlLoop` with its real drivers against `hal_sim`'s no_std world on
//! the paper's scenario (`hal_sim::sim::paper_world`, `SimSetup::paper`: 12 × 12 m room, wall
//! from (4, 7) 6 m long and 0.5 m wide, start (10, 11, 0°), goal (2, 2), δ = 0.2 m, 16 sonars
//! of ε = 3 m, 3 attempts, seed 1) — the same setup the host runs. Prints the records of `ehpf_qemu::report` — the calibration of the instruction counter,
//! per-cycle instruction counts per phase, the path points as f32 bits, the stack high-water
//! mark — and exits 0 when the goal is reached, 1 otherwise (or on a panic).
//!
//! Run it with `cargo xtask qemu` (which also checks the budgets), or from this folder with
//! `cargo run --release --bin closed_loop`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::hprintln;
use ehpf_qemu::meter::Meter;
use ehpf_qemu::report;
use ehpf_qemu::stack;

#[entry]
fn main() -> ! {
    ehpf_qemu::run_and_exit("closed_loop", closed::run)
}

/// The paper's scenario, closed over `hal_sim`'s world: the firmware's `ControlLoop` with its
/// real drivers over simulated devices, its pose from its own odometry over the simulated
/// wheel encoders (read every 10 ms between steps, as a timer interrupt would), one
/// `Simulation::step` per control cycle.
///
/// Where things live: the firmware's `ControlLoop` in a zero-initialised static (no stack
/// temporary, no flash image; reset in place for the setup), the simulation (the drivers
/// and a borrow of the loop) in `.bss`, both counted as the firmware's RAM; the world and the
/// simulated devices' core in `.sim`, apart.
mod closed {
    use super::*;
    use core::cell::RefCell;
    use ehpf_qemu::report::PhaseMeter;
    use ehpf_qemu::static_cell::{ConstCell, StaticCell};
    use firmware::control::ControlLoop;
    use hal_sim::devices::SimCore;
    use hal_sim::sim::{
        AttemptEnd, AttemptSummary, CycleRecord, Observer, PathDigest, SimError, SimSetup,
        Simulation, paper_world,
    };
    use hal_sim::world::{World, WorldError};

    /// Grid side, cells (DESIGN's 64 × 64 local grid).
    const SIDE: usize = 64;

    type Sim = Simulation<'static, 'static, 'static, SIDE, SIDE>;

    #[unsafe(link_section = ".sim")]
    static WORLD: StaticCell<Result<World<'static>, WorldError>> = StaticCell::new();
    #[unsafe(link_section = ".sim")]
    static CORE: StaticCell<RefCell<SimCore<'static, 'static>>> = StaticCell::new();
    /// The firmware's loop, all zero bytes: in `.bss`, so neither an image in flash (a
    /// `ControlLoop::empty()` here would put ~43 KB in `.data`) nor a temporary on the stack.
    /// `Simulation::new` resets it in place, every field, before the first step.
    // SAFETY: const evaluation checks a static's value, so this builds only if all-zero bytes
    // are a valid `ControlLoop` (no references, every enum with a zero discriminant).
    static CONTROL: ConstCell<ControlLoop<SIDE, SIDE>> =
        ConstCell::new(unsafe { core::mem::zeroed() });
    static SIM: StaticCell<Result<Sim, SimError>> = StaticCell::new();

    /// Builds the world, the simulated devices and the simulation in their statics.
    ///
    /// Not inlined: the values are built on the stack before they move into the statics, and
    /// that space must be given back before the control cycles run, or their stack would start
    /// below it.
    #[inline(never)]
    fn start() -> Option<&'static mut Sim> {
        let setup = SimSetup::paper();
        let Some(Ok(world)) = WORLD.init_with(paper_world) else {
            hprintln!("closed_loop: the paper world could not be built");
            return None;
        };
        let world: &'static World<'static> = world;
        let core: &'static RefCell<SimCore<'static, 'static>> =
            CORE.init_with(|| RefCell::new(setup.core(world)))?;
        let control = CONTROL.take()?;
        match SIM.init_with(|| Simulation::new(core, control, &setup))? {
            Ok(sim) => Some(sim),
            Err(e) => {
                hprintln!("closed_loop: the simulation could not start: {}", e);
                None
            }
        }
    }

    /// Prints each cycle's pose (the path, bit for bit) and keeps the path digest.
    struct Chip {
        digest: PathDigest,
        points: u32,
        /// SOR sweeps of the last step.
        sweeps: u32,
    }

    impl Observer<SIDE, SIDE> for Chip {
        fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<SIDE, SIDE>) {
            Observer::<SIDE, SIDE>::on_cycle(&mut self.digest, record, control);
            self.sweeps = record.report.sweeps;
            let p = record.pose.position;
            report::point(self.points, p.x, p.y, record.pose.heading_rad);
            self.points += 1;
        }

        fn on_attempt_end(&mut self, summary: &AttemptSummary, control: &ControlLoop<SIDE, SIDE>) {
            Observer::<SIDE, SIDE>::on_attempt_end(&mut self.digest, summary, control);
            log::info!(
                "attempt {} ended {} after {} cycles",
                summary.attempt,
                summary.end.map_or("running", AttemptEnd::as_str),
                summary.cycles
            );
        }
    }

    /// Steps the simulation to its end, reporting each cycle's counts; returns the cycles run.
    ///
    /// Not inlined: a cycle's frames would otherwise sit in `run`'s frame, under `start`'s
    /// during start-up too, and the start-up's stack would be theirs added to its own.
    #[inline(never)]
    fn cycles(sim: &mut Sim, chip: &mut Chip, meter: &Meter) -> u32 {
        let mut phases = PhaseMeter::new(meter);
        let mut index = 0u32;
        // `step` is bounded by the run's own limits; `max_cycles` bounds this loop too.
        for _ in 0..sim.max_cycles() {
            let going = sim.step(chip, &mut phases);
            let mut counts = phases.finish();
            counts.sweeps = core::mem::take(&mut chip.sweeps);
            report::cycle(index, &counts);
            index += 1;
            if !going {
                break;
            }
        }
        index
    }

    /// Runs every attempt; `true` when the last one reached the goal.
    pub fn run(meter: &Meter) -> bool {
        let Some(sim) = start() else { return false };
        log::info!(
            "sizes: ControlLoop {} B, Simulation {} B, World {} B, SimCore {} B",
            core::mem::size_of::<ControlLoop<SIDE, SIDE>>(),
            core::mem::size_of::<Sim>(),
            core::mem::size_of::<World<'static>>(),
            core::mem::size_of::<SimCore<'static, 'static>>()
        );
        stack::end_of_start_up();
        let mut chip = Chip { digest: PathDigest::new(), points: 0, sweeps: 0 };
        let index = cycles(sim, &mut chip, meter);
        let summary = sim.summary();
        report::digest(chip.digest.value(), chip.digest.cycles());
        log::info!("run: {} attempts, ended {}", summary.attempts, summary.end.as_str());
        let reached = summary.end == AttemptEnd::Reached;
        report::result(reached, index);
        reached
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    ehpf_qemu::exit(false)
}
