//! What a [`super::Simulation`] tells the world about a run: each cycle, each attempt's end,
//! the run's totals, and the observers that listen.
//!
//! Where it sits: the simulation's output, `no_std`. The chip keeps little (a [`PathDigest`],
//! the fingerprint that shows host and chip drove the same path bit for bit); the host keeps
//! everything (`Recorder`, in `record.rs`). Observers combine as pairs `(A, B)`.

use firmware::control::{ControlLoop, StepReport};
use firmware::geometry::Pose;

use crate::world::When;

/// How one attempt ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AttemptEnd {
    /// The firmware reached the goal (Step 5).
    Reached,
    /// The firmware decided the goal cannot be reached.
    Unreachable,
    /// The attempt used up its simulated time.
    Timeout,
    /// The firmware faulted (a motor error).
    Fault,
    /// The run was stopped from outside (Ctrl-C) before it ended.
    Interrupted,
}

impl AttemptEnd {
    /// The DESIGN.md status name: `reached`, `unreachable`, `timeout`, `fault` or
    /// `interrupted`.
    pub fn as_str(self) -> &'static str {
        match self {
            AttemptEnd::Reached => "reached",
            AttemptEnd::Unreachable => "unreachable",
            AttemptEnd::Timeout => "timeout",
            AttemptEnd::Fault => "fault",
            AttemptEnd::Interrupted => "interrupted",
        }
    }
}

/// One control cycle as the simulation saw it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CycleRecord {
    /// Attempt, from 1.
    pub attempt: u32,
    /// Cycle within the attempt, from 1.
    pub cycle: u32,
    /// Simulated time of the step since the run began, µs.
    pub time_us: u64,
    /// The moment of the run as the world saw it (attempt and its seconds).
    pub when: When,
    /// The robot's true pose when the step began.
    pub pose: Pose,
    /// The pose the firmware's odometry gave it for this step.
    pub believed: Pose,
    /// What the firmware reported (phase, sweeps, status, event, wheel commands).
    pub report: StepReport,
    /// Collisions in this attempt so far.
    pub collisions: u32,
}

/// One attempt's totals.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttemptSummary {
    /// Attempt, from 1.
    pub attempt: u32,
    /// How it ended (`None` while it runs).
    pub end: Option<AttemptEnd>,
    /// Simulated time it began, µs since the run began.
    pub start_us: u64,
    /// Simulated time of its last step, µs since the run began.
    pub end_us: u64,
    /// Control cycles.
    pub cycles: u32,
    /// Collisions the simulator stopped.
    pub collisions: u32,
    /// Most SOR sweeps in one cycle.
    pub max_sweeps: u32,
    /// SOR sweeps in all.
    pub total_sweeps: u64,
    /// Steps the firmware counted as late.
    pub overruns: u32,
    /// Too-close stops (Step 3's note).
    pub too_close_stops: u32,
    /// Plans set up.
    pub plans: u32,
    /// Distance between the believed and the true position at its last step, metres.
    pub odometry_error_m: f32,
    /// Distance from the true position to the goal at its last step, metres (what its
    /// `Reached`, a claim of the firmware's, is judged by).
    pub goal_distance_m: f32,
    /// Whether the firmware found its learned route blocked where it had seen it free (the
    /// world changed), [`ControlLoop::world_changed`].
    pub world_changed: bool,
}

impl AttemptSummary {
    /// Attempt `attempt` beginning at `start_us`, nothing counted yet.
    pub(crate) const fn new(attempt: u32, start_us: u64) -> Self {
        Self {
            attempt,
            end: None,
            start_us,
            end_us: start_us,
            cycles: 0,
            collisions: 0,
            max_sweeps: 0,
            total_sweeps: 0,
            overruns: 0,
            too_close_stops: 0,
            plans: 0,
            odometry_error_m: 0.0,
            goal_distance_m: f32::INFINITY,
            world_changed: false,
        }
    }

    /// Simulated duration, seconds.
    pub fn sim_time_s(&self) -> f64 {
        self.end_us.saturating_sub(self.start_us) as f64 * 1e-6
    }
}

/// How the whole run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSummary {
    /// How the last attempt ended.
    pub end: AttemptEnd,
    /// Attempts run.
    pub attempts: u32,
    /// Control cycles over all attempts.
    pub cycles: u64,
    /// Simulated time at the end, µs.
    pub time_us: u64,
    /// Collisions over all attempts.
    pub collisions: u32,
    /// Most SOR sweeps in one cycle over all attempts.
    pub max_sweeps: u32,
}

/// Told everything a [`Simulation`](super::Simulation) does; the chip keeps little, the host everything.
pub trait Observer<const W: usize, const H: usize> {
    /// After each control cycle; `control` shows the firmware's grid, scan and last plan.
    fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<W, H>) {
        let _ = (record, control);
    }

    /// When an attempt ends (before the next one starts).
    fn on_attempt_end(&mut self, summary: &AttemptSummary, control: &ControlLoop<W, H>) {
        let _ = (summary, control);
    }
}

impl<const W: usize, const H: usize> Observer<W, H> for () {}

/// A fingerprint of the driven path: FNV-1a over the f32 bits of every cycle's pose and the
/// end of every attempt. Equal digests on host and chip mean the same path bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PathDigest {
    hash: u64,
    cycles: u64,
}

impl Default for PathDigest {
    fn default() -> Self {
        Self::new()
    }
}

impl PathDigest {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;

    /// An empty digest.
    pub const fn new() -> Self {
        Self { hash: Self::OFFSET, cycles: 0 }
    }

    fn eat(&mut self, word: u32) {
        for b in word.to_le_bytes() {
            self.hash ^= u64::from(b);
            self.hash = self.hash.wrapping_mul(Self::PRIME);
        }
    }

    /// Adds one pose.
    pub fn add_pose(&mut self, pose: Pose) {
        self.eat(pose.position.x.to_bits());
        self.eat(pose.position.y.to_bits());
        self.eat(pose.heading_rad.to_bits());
        self.cycles += 1;
    }

    /// The hash so far.
    pub fn value(&self) -> u64 {
        self.hash
    }

    /// Poses added.
    pub fn cycles(&self) -> u64 {
        self.cycles
    }
}

impl<const W: usize, const H: usize> Observer<W, H> for PathDigest {
    fn on_cycle(&mut self, record: &CycleRecord, _: &ControlLoop<W, H>) {
        self.add_pose(record.pose);
    }

    fn on_attempt_end(&mut self, summary: &AttemptSummary, _: &ControlLoop<W, H>) {
        self.eat(summary.attempt);
        self.eat(summary.end.map_or(0, |e| e as u32 + 1));
    }
}

/// Forwards to two observers in turn.
impl<const W: usize, const H: usize, A: Observer<W, H>, B: Observer<W, H>> Observer<W, H>
    for (A, B)
{
    fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<W, H>) {
        self.0.on_cycle(record, control);
        self.1.on_cycle(record, control);
    }

    fn on_attempt_end(&mut self, summary: &AttemptSummary, control: &ControlLoop<W, H>) {
        self.0.on_attempt_end(summary, control);
        self.1.on_attempt_end(summary, control);
    }
}
