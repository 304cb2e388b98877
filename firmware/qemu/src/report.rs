//! The lines a board binary prints for `cargo xtask qemu` (parsed in `xtask/src/qemu.rs`).
//!
//! One record per line: a kind, then `key=value` fields separated by spaces. Lines of other
//! kinds (`log ...`, free text) are ignored by the parser.
//!
//! ```text
//! calibrate instructions=20000000 ticks=500000
//! cycle index=0 sense=1200 setup=300000 route=200000 solve=900000 trace=40000 follow=800 sweeps=120
//! point index=0 x=41200000 y=41300000 h=00000000   (f32 bits, hex: bit-exact)
//! digest value=952eb134a219f963 cycles=1205
//! stack used_bytes=5120 size_bytes=4190208 run_bytes=4096
//! result reached=1 cycles=1
//! ```

use crate::meter::{Calibration, Meter};
use crate::stack::StackReport;
use cortex_m_semihosting::hprintln;
pub use firmware::control::{Phase, Profiler};

/// The phases a `cycle` record counts, in cycle order, with their field names.
/// ([`Phase::Idle`], the rest of a step, is not counted: on the board it is the simulator's.)
pub const PHASES: [(Phase, &str); 6] = [
    (Phase::Sense, "sense"),
    (Phase::Setup, "setup"),
    (Phase::Route, "route"),
    (Phase::Solve, "solve"),
    (Phase::Trace, "trace"),
    (Phase::Follow, "follow"),
];

/// The slot of `phase` in [`PHASES`], if it is counted.
fn slot(phase: Phase) -> Option<usize> {
    PHASES.iter().position(|(p, _)| *p == phase)
}

/// Instructions per phase of one control cycle, and the SOR sweeps it used.
#[derive(Clone, Copy, Debug, Default)]
pub struct CycleCounts {
    instructions: [u64; PHASES.len()],
    /// SOR sweeps the solve phase used.
    pub sweeps: u32,
}

impl CycleCounts {
    /// Adds `instructions` to `phase` (nothing for an uncounted phase).
    pub fn add(&mut self, phase: Phase, instructions: u64) {
        if let Some(count) = slot(phase).and_then(|i| self.instructions.get_mut(i)) {
            *count += instructions;
        }
    }

    /// Instructions counted for `phase`.
    pub fn get(&self, phase: Phase) -> u64 {
        slot(phase).and_then(|i| self.instructions.get(i)).copied().unwrap_or(0)
    }
}

/// Counts one control cycle's instructions per phase. It is the firmware's [`Profiler`]:
/// `ControlLoop::step_profiled` calls [`Profiler::enter`] at each phase boundary; call
/// [`PhaseMeter::finish`] after the step.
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

impl Profiler for PhaseMeter<'_> {
    /// Closes the open phase (its instructions are added to it) and opens `phase`.
    fn enter(&mut self, phase: Phase) {
        self.close();
        if slot(phase).is_some() {
            self.open = Some((phase, self.meter.ticks()));
        }
    }
}

/// `calibrate instructions=N ticks=T`.
pub fn calibration(c: &Calibration) {
    hprintln!("calibrate instructions={} ticks={}", c.instructions, c.ticks);
}

/// `cycle index=K sense=.. setup=.. route=.. solve=.. trace=.. follow=.. sweeps=..`.
pub fn cycle(index: u32, c: &CycleCounts) {
    hprintln!(
        "cycle index={} sense={} setup={} route={} solve={} trace={} follow={} sweeps={}",
        index,
        c.get(Phase::Sense),
        c.get(Phase::Setup),
        c.get(Phase::Route),
        c.get(Phase::Solve),
        c.get(Phase::Trace),
        c.get(Phase::Follow),
        c.sweeps
    );
}

/// `point index=K x=XXXXXXXX y=YYYYYYYY h=HHHHHHHH`: a path point (a cycle's pose) as the
/// bits of its f32 coordinates and heading.
pub fn point(index: u32, x: f32, y: f32, heading_rad: f32) {
    hprintln!(
        "point index={} x={:08x} y={:08x} h={:08x}",
        index,
        x.to_bits(),
        y.to_bits(),
        heading_rad.to_bits()
    );
}

/// `digest value=HHHHHHHHHHHHHHHH cycles=N`: `hal_sim::sim::PathDigest` of the run, which the
/// host computes for the same scenario and seed.
pub fn digest(value: u64, cycles: u64) {
    hprintln!("digest value={:016x} cycles={}", value, cycles);
}

/// `stack used_bytes=N size_bytes=M run_bytes=R`: the high-water mark of the whole run, the
/// stack's size, and the high-water mark after start-up (see [`crate::stack::end_of_start_up`]).
pub fn stack(s: &StackReport) {
    hprintln!(
        "stack used_bytes={} size_bytes={} run_bytes={}",
        s.used_bytes,
        s.size_bytes,
        s.run_bytes
    );
}

/// `result reached=0|1 cycles=N`: the last record of a run.
pub fn result(reached: bool, cycles: u32) {
    hprintln!("result reached={} cycles={}", u8::from(reached), cycles);
}
