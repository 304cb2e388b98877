//! Instruction counting on the emulated chip: SysTick under `-icount shift=0`.
//!
//! QEMU reads the DWT cycle counter as 0, but with `-icount shift=0` every guest instruction
//! advances virtual time by exactly 1 ns, and SysTick on the core clock of mps2-an386 ticks at
//! 25 MHz. So one tick is [`INSTRUCTIONS_PER_TICK`] = 40 instructions, and a count is the same
//! on every run. [`calibrate`] checks that factor against a loop of known length each run.
//!
//! SysTick is a 24-bit down-counter: it is reloaded at [`RELOAD`] and the `SysTick` exception
//! counts wraps, so spans of any length are measured. This counts instructions, not cycles:
//! budgets state a cycles-per-instruction margin (see `xtask/src/budget.rs`).

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m_rt::exception;

/// SysTick reload value: the full 24-bit range.
pub const RELOAD: u32 = 0x00FF_FFFF;

/// Guest instructions per SysTick tick: 1 ns per instruction (`-icount shift=0`) at a 25 MHz
/// SysTick clock. [`calibrate`] measures it; `cargo xtask qemu` fails if it drifts.
pub const INSTRUCTIONS_PER_TICK: u64 = 40;

/// SysTick wraps since [`Meter::start`].
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.store(WRAPS.load(Ordering::Relaxed).wrapping_add(1), Ordering::Relaxed);
}

/// A running SysTick, read as a 64-bit tick count.
pub struct Meter {
    _syst: SYST,
}

impl Meter {
    /// Starts SysTick on the core clock at [`RELOAD`] with the wrap interrupt on.
    pub fn start(mut syst: SYST) -> Self {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_interrupt();
        syst.enable_counter();
        // A cleared counter reads 0 until its first tick loads RELOAD; that load is not a wrap.
        // One tick is 40 instructions, so a few loop turns suffice; the bound guards a board
        // whose SysTick does not run.
        for _ in 0..10_000 {
            if SYST::get_current() != 0 {
                break;
            }
        }
        WRAPS.store(0, Ordering::Relaxed);
        Self { _syst: syst }
    }

    /// Ticks since [`Meter::start`].
    pub fn ticks(&self) -> u64 {
        loop {
            let before = WRAPS.load(Ordering::Relaxed);
            let current = SYST::get_current();
            // A wrap between the two reads runs the handler first; read again.
            if WRAPS.load(Ordering::Relaxed) == before {
                let period = u64::from(RELOAD) + 1;
                return u64::from(before) * period + u64::from(RELOAD.saturating_sub(current));
            }
        }
    }

    /// Instructions executed since the tick count `since` (from [`Meter::ticks`]).
    pub fn instructions_since(&self, since: u64) -> u64 {
        self.ticks().saturating_sub(since) * INSTRUCTIONS_PER_TICK
    }

    /// Runs `f` and returns its result with the instructions it took.
    pub fn measure<T>(&self, f: impl FnOnce() -> T) -> (T, u64) {
        let start = self.ticks();
        let value = f();
        (value, self.instructions_since(start))
    }
}

/// A loop of known length and the ticks it took.
#[derive(Clone, Copy, Debug)]
pub struct Calibration {
    /// Instructions the loop executes: two per iteration (`subs`, `bne`).
    pub instructions: u64,
    /// SysTick ticks it took.
    pub ticks: u64,
}

/// Iterations of the calibration loop: 20 M instructions, 500 000 ticks at the nominal factor,
/// so the few instructions of reading SysTick are below 0.001 %.
const CALIBRATION_ITERATIONS: u32 = 10_000_000;

/// Times a loop of exactly `2 × CALIBRATION_ITERATIONS` instructions.
pub fn calibrate(meter: &Meter) -> Calibration {
    let start = meter.ticks();
    // SAFETY: a register-only countdown loop: no memory, no stack, no flags live afterwards.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) CALIBRATION_ITERATIONS => _,
            options(nostack),
        );
    }
    let ticks = meter.ticks().saturating_sub(start);
    Calibration { instructions: 2 * u64::from(CALIBRATION_ITERATIONS), ticks }
}
