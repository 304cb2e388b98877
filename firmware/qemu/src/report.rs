//! The lines a board binary prints for `cargo xtask qemu` (parsed in `xtask/src/qemu.rs`).
//!
//! One record per line: a kind, then `key=value` fields separated by spaces. Lines of other
//! kinds (`log ...`, free text) are ignored by the parser.
//!
//! ```text
//! calibrate instructions=20000000 ticks=500000
//! cycle index=0 sense=1200 solve=900000 trace=40000 follow=800 sweeps=120
//! point index=0 x=41200000 y=41300000          (f32 bits, hex: bit-exact)
//! stack used_bytes=5120 size_bytes=4190208
//! result reached=1 cycles=1
//! ```

use crate::meter::{Calibration, Meter};
use crate::stack::StackUsage;
use cortex_m_semihosting::hprintln;

/// The phases of one control cycle, in the order the firmware runs them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Sonar sweep to `Scan` and rasterisation into the local grid (paper Step 1).
    Sense,
    /// Projected point and SOR solve of Eq. 3 (Steps 2–4).
    Solve,
    /// Streamline from q_s to q_p.
    Trace,
    /// Path memory, follower and wheel speeds.
    Follow,
}

/// Number of [`Phase`]s.
pub const PHASES: usize = 4;

impl Phase {
    /// Every phase, in cycle order.
    pub const ALL: [Phase; PHASES] = [Phase::Sense, Phase::Solve, Phase::Trace, Phase::Follow];

    /// The field name in a `cycle` record.
    pub const fn name(self) -> &'static str {
        match self {
            Phase::Sense => "sense",
            Phase::Solve => "solve",
            Phase::Trace => "trace",
            Phase::Follow => "follow",
        }
    }

    const fn slot(self) -> usize {
        self as usize
    }
}

/// Instructions per phase of one control cycle, and the SOR sweeps it used.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleCounts {
    instructions: [u64; PHASES],
    /// SOR sweeps the solve phase used.
    pub sweeps: u32,
}

impl CycleCounts {
    /// Adds `instructions` to `phase`.
    pub fn add(&mut self, phase: Phase, instructions: u64) {
        if let Some(slot) = self.instructions.get_mut(phase.slot()) {
            *slot += instructions;
        }
    }

    /// Instructions counted for `phase`.
    pub fn get(&self, phase: Phase) -> u64 {
        self.instructions.get(phase.slot()).copied().unwrap_or(0)
    }
}

/// Counts one control cycle's instructions per phase: [`PhaseMeter::enter`] at each phase
/// boundary (the firmware's phase hook calls it), [`PhaseMeter::finish`] at the end.
pub struct PhaseMeter<'m> {
    meter: &'m Meter,
    open: Option<(Phase, u64)>,
    counts: CycleCounts,
}

impl<'m> PhaseMeter<'m> {
    /// A meter with no phase open.
    pub fn new(meter: &'m Meter) -> Self {
        Self { meter, open: None, counts: CycleCounts::default() }
    }

    /// Closes the open phase (its instructions are added to it) and opens `phase`.
    pub fn enter(&mut self, phase: Phase) {
        self.close();
        self.open = Some((phase, self.meter.ticks()));
    }

    /// Closes the open phase and returns the cycle's counts, ready for the next cycle.
    pub fn finish(&mut self) -> CycleCounts {
        self.close();
        core::mem::take(&mut self.counts)
    }

    /// Records the SOR sweeps the cycle's solve used.
    pub fn set_sweeps(&mut self, sweeps: u32) {
        self.counts.sweeps = sweeps;
    }

    fn close(&mut self) {
        if let Some((phase, since)) = self.open.take() {
            self.counts.add(phase, self.meter.instructions_since(since));
        }
    }
}

/// `calibrate instructions=N ticks=T`.
pub fn calibration(c: &Calibration) {
    hprintln!("calibrate instructions={} ticks={}", c.instructions, c.ticks);
}

/// `cycle index=K sense=.. solve=.. trace=.. follow=.. sweeps=..`.
pub fn cycle(index: u32, c: &CycleCounts) {
    hprintln!(
        "cycle index={} sense={} solve={} trace={} follow={} sweeps={}",
        index,
        c.get(Phase::Sense),
        c.get(Phase::Solve),
        c.get(Phase::Trace),
        c.get(Phase::Follow),
        c.sweeps
    );
}

/// `point index=K x=XXXXXXXX y=YYYYYYYY`: a path point as the bits of its f32 coordinates.
pub fn point(index: u32, x: f32, y: f32) {
    hprintln!("point index={} x={:08x} y={:08x}", index, x.to_bits(), y.to_bits());
}

/// `stack used_bytes=N size_bytes=M`.
pub fn stack(s: &StackUsage) {
    hprintln!("stack used_bytes={} size_bytes={}", s.used_bytes, s.size_bytes);
}

/// `result reached=0|1 cycles=N`: the last record of a run.
pub fn result(reached: bool, cycles: u32) {
    hprintln!("result reached={} cycles={}", u8::from(reached), cycles);
}
