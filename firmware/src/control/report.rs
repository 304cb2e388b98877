//! What the control loop reports: the status of the attempt, the events and phase of each
//! step, the plan view and the counters over the loop's life.
//!
//! Where it sits in DESIGN.md's flow: the output side of `firmware::control`, read by the
//! caller after every [`ControlLoop::step`] (the simulator's run report, the chip's
//! instruction counts per [`Phase`] through a [`Profiler`]). Nothing here acts on the robot.

use super::ControlLoop;
use crate::geometry::Vec2;
use crate::planner::{PlanCase, Side};
use crate::sensing::RasterReport;

/// Points one traced segment can hold.
pub const STREAMLINE_POINTS: usize = 112;

/// The part of a control cycle being run, for profiling and reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Sonar collect/fire, path recording, too-close check.
    Sense,
    /// A plan's set-up and decision (paper Steps 1–4 but the solve): rasterising the scan and
    /// the memory, the reachability fills, choosing q_p.
    Setup,
    /// The route field's wave over the occupancy memory (guided mode).
    Route,
    /// SOR sweeps of Eq. 3.
    Solve,
    /// Streamline tracing.
    Trace,
    /// Following the segment (or turning in place).
    Follow,
    /// Nothing left to do this cycle.
    Idle,
}

/// Told the phase each time the loop enters one (the chip counts instructions per phase).
pub trait Profiler {
    /// The loop enters `phase` now.
    fn enter(&mut self, phase: Phase);
}

impl Profiler for () {
    fn enter(&mut self, _phase: Phase) {}
}

/// Where the current attempt stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// On its way.
    Running,
    /// The goal is reached (Step 5); the motors are stopped.
    Reached,
    /// The goal cannot be reached; the motors are stopped.
    Unreachable,
    /// A fault it cannot go on with (a motor that fails, no sonar left); the loop only
    /// tries to stop.
    Fault,
}

/// Something that happened in a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Event {
    /// Nothing worth a log line.
    None,
    /// A plan was set up: q_p chosen by this case, solving starts.
    PlanStarted(PlanCase),
    /// A segment was traced and is being followed.
    SegmentStarted,
    /// The robot reached the end of its segment (or gave it up); it plans again.
    SegmentDone,
    /// The too-close stop fired.
    TooClose,
    /// A regional goal q_r was passed.
    WaypointPassed,
    /// No exit in view: turning in place to look again.
    Rotating,
    /// The goal is reached.
    Reached,
    /// The goal is unreachable.
    Unreachable,
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepReport {
    /// The last phase that did work this cycle.
    pub phase: Phase,
    /// SOR sweeps done this cycle.
    pub sweeps: u32,
    /// Status after the step.
    pub status: Status,
    /// Whether this call came late (counted; the schedule was re-anchored).
    pub overrun: bool,
    /// What happened.
    pub event: Event,
    /// Cycle number, from 1.
    pub cycle: u32,
    /// Left wheel speed commanded, m/s.
    pub left_mps: f32,
    /// Right wheel speed commanded, m/s.
    pub right_mps: f32,
}

impl StepReport {
    /// A report of cycle `cycle` that has done nothing yet.
    pub(super) const fn new(cycle: u32, status: Status, overrun: bool) -> Self {
        Self {
            phase: Phase::Sense,
            sweeps: 0,
            status,
            overrun,
            event: Event::None,
            cycle,
            left_mps: 0.0,
            right_mps: 0.0,
        }
    }

    /// Keeps the most telling event of the cycle: the end of the attempt, then a too-close
    /// stop, then a plan or segment started, then anything else; the first of equals.
    pub(super) fn note(&mut self, e: Event) {
        let rank = |e: Event| match e {
            Event::None => 0,
            Event::Reached | Event::Unreachable => 4,
            Event::TooClose => 3,
            Event::PlanStarted(_) | Event::SegmentStarted => 2,
            _ => 1,
        };
        if rank(e) > rank(self.event) {
            self.event = e;
        }
    }
}

/// Counters over the loop's life (reset by [`ControlLoop::reset`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoopStats {
    /// Steps run.
    pub cycles: u32,
    /// Late calls.
    pub overruns: u32,
    /// Calls more than half a period early (skipped).
    pub early_calls: u32,
    /// Calls with time earlier than the call before.
    pub time_reversals: u32,
    /// Transducers taken out of the ring (failing or stuck).
    pub sonars_out: u32,
    /// Transducers put back after answering sanely.
    pub sonars_back: u32,
    /// Plans set up (all attempts).
    pub plans: u32,
    /// Segments traced and followed.
    pub segments: u32,
    /// Too-close stops.
    pub too_close_stops: u32,
    /// Most sweeps in one cycle.
    pub max_cycle_sweeps: u32,
    /// Sweeps in all.
    pub total_sweeps: u64,
    /// Plans whose solve did not converge within `max_sweeps_per_plan`.
    pub unconverged: u32,
}

impl LoopStats {
    /// All counters zero.
    pub const fn new() -> Self {
        Self {
            cycles: 0,
            overruns: 0,
            early_calls: 0,
            time_reversals: 0,
            sonars_out: 0,
            sonars_back: 0,
            plans: 0,
            segments: 0,
            too_close_stops: 0,
            max_cycle_sweeps: 0,
            total_sweeps: 0,
            unconverged: 0,
        }
    }
}

/// One local problem as planned, for pictures and reports.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanView {
    /// Plan number within the attempt, from 1.
    pub index: u32,
    /// q_s, world metres.
    pub start: Vec2,
    /// q_p, world metres.
    pub target: Vec2,
    /// The goal this plan works toward (the goal or a regional goal q_r).
    pub aim: Vec2,
    /// Which case placed q_p.
    pub case: PlanCase,
    /// The wall end taken (Step 4 only).
    pub side: Option<Side>,
    /// Whether this plan followed a too-close stop (Step 3's note).
    pub after_too_close: bool,
    /// The traced segment q_s → q_p (empty until traced).
    pub points: heapless::Vec<Vec2, STREAMLINE_POINTS>,
    /// How the trace ended (`None` until traced).
    pub outcome: Option<crate::field::TraceOutcome>,
    /// SOR sweeps spent on this plan.
    pub sweeps: u32,
    /// Whether the solve reached its tolerance.
    pub converged: bool,
    /// Residual at the end of the solve.
    pub residual: f32,
    /// Cells drawn from the scan.
    pub raster: RasterReport,
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// Closes the cycle's report: the status after the step, and the sweep counters.
    pub(super) fn tally(&mut self, report: &mut StepReport) {
        report.status = self.status;
        self.stats.max_cycle_sweeps = self.stats.max_cycle_sweeps.max(report.sweeps);
        self.stats.total_sweeps += u64::from(report.sweeps);
        log::debug!(
            "cycle {}: {:?} {} sweeps, wheels ({:.2}, {:.2}), {:?}",
            report.cycle,
            report.phase,
            report.sweeps,
            report.left_mps,
            report.right_mps,
            report.event
        );
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::config::Config;
    use crate::geometry::Pose;
    use crate::testkit::{hardware, in_room};
    use std::vec::Vec;

    #[test]
    fn a_cycle_reports_its_most_telling_event() {
        let mut r = StepReport::new(1, Status::Running, false);
        r.note(Event::SegmentDone);
        r.note(Event::PlanStarted(PlanCase::Goal));
        r.note(Event::WaypointPassed);
        assert_eq!(r.event, Event::PlanStarted(PlanCase::Goal));
        r.note(Event::Reached);
        r.note(Event::TooClose);
        assert_eq!(r.event, Event::Reached);
    }

    #[test]
    fn profiler_sees_every_phase_in_order() {
        struct Log(Vec<Phase>);
        impl Profiler for Log {
            fn enter(&mut self, p: Phase) {
                self.0.push(p);
            }
        }
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (8.0, 8.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(6.0, 6.0));
        let mut hw = hardware(&world);
        let mut log = Log(Vec::new());
        for i in 0..200u64 {
            lp.step_profiled(i * cfg.period_us(), &mut hw, &mut log).unwrap();
            world.borrow_mut().advance(cfg.period_s());
        }
        for p in [
            Phase::Sense,
            Phase::Setup,
            Phase::Route,
            Phase::Solve,
            Phase::Trace,
            Phase::Follow,
            Phase::Idle,
        ] {
            assert!(log.0.contains(&p), "{p:?} never entered");
        }
        assert_eq!(log.0.first(), Some(&Phase::Sense));
        assert_eq!(log.0.last(), Some(&Phase::Idle));
        assert_eq!(lp.stats().cycles, 200);
        assert!(lp.stats().max_cycle_sweeps <= cfg.max_sweeps_per_cycle);
    }
}
