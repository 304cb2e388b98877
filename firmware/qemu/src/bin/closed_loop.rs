//! The ehpf closed loop on QEMU's mps2-an386, measured.
//!
//! Prints the records of `ehpf_qemu::report` — the calibration of the instruction counter,
//! per-cycle instruction counts per phase, the path points as f32 bits, the stack high-water
//! mark — and exits 0 when the goal is reached, 1 otherwise (or on a panic).
//!
//! Run it with `cargo xtask qemu` (which also checks the budgets), or from this folder with
//! `cargo run --release --bin closed_loop`.
#![no_std]
#![no_main]

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};
use ehpf_qemu::meter::{self, Meter};
use ehpf_qemu::report::{self, CycleCounts, Phase};
use ehpf_qemu::{logger, stack};

#[entry]
fn main() -> ! {
    logger::init(log::LevelFilter::Info);
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        hprintln!("closed_loop: core peripherals already taken");
        exit(false)
    };
    let meter = Meter::start(peripherals.SYST);
    report::calibration(&meter::calibrate(&meter));
    let reached = run(&meter);
    report::stack(&stack::high_water());
    exit(reached)
}

/// The measured run: `true` when the goal is reached.
fn run(meter: &Meter) -> bool {
    stand_in::run(meter)
}

/// TEMPORARY stand-in while `firmware::solver` does not exist yet: a fixed five-point sweep
/// over a 64 × 64 grid with a wall between a source and a sink, so the counter, the stack
/// paint and the report format are exercised end to end. Delete it once the solver lands.
mod stand_in {
    use super::*;

    const N: usize = 64;
    const SWEEPS: u32 = 100;

    pub fn run(meter: &Meter) -> bool {
        let mut v = [[0.5f32; N]; N];
        let mut counts = CycleCounts::default();
        let ((), solve) = meter.measure(|| {
            for _ in 0..SWEEPS {
                sweep(&mut v);
            }
        });
        counts.add(Phase::Solve, solve);
        counts.sweeps = SWEEPS;
        report::cycle(0, &counts);
        let centre = v.get(N / 2).and_then(|row| row.get(N / 4)).copied().unwrap_or(0.0);
        report::point(0, centre, centre);
        report::result(true, 1);
        true
    }

    fn sweep(v: &mut [[f32; N]; N]) {
        for y in 1..N - 1 {
            for x in 1..N - 1 {
                let wall = x == N / 2 && y > N / 4;
                let value = if x == 4 && y == 4 {
                    1.0
                } else if x == N - 5 && y == 4 {
                    0.0
                } else if wall {
                    continue;
                } else {
                    0.25 * (v[y - 1][x] + v[y + 1][x] + v[y][x - 1] + v[y][x + 1])
                };
                v[y][x] = value;
            }
        }
    }
}

/// Ends QEMU with exit status 0 (`reached`) or 1.
fn exit(reached: bool) -> ! {
    debug::exit(if reached { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    loop {
        cortex_m::asm::wfi();
    }
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    exit(false)
}
