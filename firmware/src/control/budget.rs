//! The per-cycle work budget and the schedule: what one control cycle may spend on planning,
//! solving and tracing, and when the next cycle is due.
//!
//! Where it sits in DESIGN.md's flow: inside `firmware::control`, between sensing and
//! driving. Each cycle may spend `max_sweeps_per_cycle` SOR sweeps of Eq. 3 in all
//! ([`Budget`]); a plan set-up (rasterising the scan, the flood fills; paper Step 1) costs
//! [`SETUP_COST_SWEEPS`], deciding (Steps 2–4) [`DECIDE_COST_SWEEPS`], the route field's
//! wave one sweep per [`ROUTE_WORK_PER_SWEEP`] units of its work and a trace
//! [`TRACE_COST_SWEEPS`]. A plan spans as many cycles as it needs, `Start::Cold` first and `Start::Warm` after, and a cycle never
//! does more than its budget. This is the one place the budget is spent.
//!
//! Time is an argument: the loop keeps its own deadline (previous deadline + period); a call
//! more than half a period late is an *overrun*: it is counted and the schedule re-anchored,
//! never made up by a burst of steps; a call more than half a period early (twice in one
//! period) is counted and does nothing; a call with time gone backwards is counted, runs with
//! no time elapsed and re-anchors the schedule ([`ControlLoop::schedule`]).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; one cycle makes at most [`MAX_TRANSITIONS`] mode
//! changes and spends at most `max_sweeps_per_cycle` sweeps.

use super::report::{Event, Phase, Profiler, StepReport};
use super::{ControlLoop, Mode};
use crate::config::Config;
use crate::geometry::{Pose, within};
use crate::route::RouteStatus;
use crate::solver::Start;

/// Work of drawing one plan's grid (rasterising the scan and the memory, the flood fills;
/// paper Step 1), counted against the cycle's budget in SOR sweep equivalents. Measured on
/// the emulated Cortex-M4F at up to ~5.9 M instructions when this was set, ~0.95 M now
/// (row masks, runs and carries instead of cell-by-cell tests), against ~0.15 M for one
/// sweep-equivalent of the 64 × 64 multigrid. The count is kept: a lower one lets a plan's
/// solve start in its set-up's cycle, which changes every path (and, tried at 8 with the
/// decision at 4, made the worst cycle longer: 8.3 M). A set-up costing the whole budget or
/// more gets a cycle of its own.
pub const SETUP_COST_SWEEPS: u32 = 32;

/// Work of deciding on a drawn grid (Steps 2–4: the candidates, q_p, the wall case), in
/// SOR sweep equivalents; with [`SETUP_COST_SWEEPS`] it makes one default cycle (measured:
/// set-up and decision together up to ~7.1 M instructions on the emulated Cortex-M4F when
/// this was set, ~1.1 M now; a decision alone up to ~0.37 M).
pub const DECIDE_COST_SWEEPS: u32 = 8;

/// Route-field work (cells settled or rows searched, [`crate::route::RouteField::step`])
/// counted as one SOR sweep of the cycle's budget: measured on the emulated Cortex-M4F at
/// ~930 instructions per unit, against ~0.17 M for one sweep. The wave now costs ~670 per
/// unit (the worst cycle of route work, 7 200 units, 4.8 M); the count is kept, so the
/// budget errs on the safe side and every path stays as it was.
pub const ROUTE_WORK_PER_SWEEP: u32 = 180;

/// Work of tracing one streamline, in SOR sweep equivalents.
pub const TRACE_COST_SWEEPS: u32 = 2;

/// Most mode changes in one step (e.g. plan set-up → solve → trace → follow).
pub const MAX_TRANSITIONS: usize = 6;

/// Longest time step the follower integrates over, in control periods (a late call does not
/// let the wheels jump).
const MAX_STEP_PERIODS: f32 = 4.0;

/// The sweeps one cycle may still spend.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Budget {
    left: u32,
}

impl Budget {
    /// A fresh cycle's budget: `max_sweeps_per_cycle`.
    pub(super) fn new(cfg: &Config) -> Self {
        Self { left: cfg.max_sweeps_per_cycle }
    }

    /// Takes `cost` sweeps if that many are left; false (nothing taken) if not.
    pub(super) fn take(&mut self, cost: u32) -> bool {
        if self.left < cost {
            return false;
        }
        self.left -= cost;
        true
    }

    /// Spends `cost` sweeps of work already done, at most what is left.
    pub(super) fn spend(&mut self, cost: u32) {
        self.left = self.left.saturating_sub(cost);
    }

    /// Sweeps left.
    pub(super) fn left(&self) -> u32 {
        self.left
    }
}

/// How a step was called, against the schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Call {
    /// Within half a period of when it was due.
    OnTime,
    /// More than half a period late (an overrun).
    Late,
    /// More than half a period early: the step does nothing.
    Early,
    /// Earlier than the previous call: the clock went backwards.
    Backward,
}

/// Whether a cycle goes on to its next mode or ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Flow {
    /// On to the mode now set.
    Next,
    /// Nothing more this cycle.
    Stop,
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// Advances the schedule and says how this call came: on time, late (an overrun:
    /// counted, re-anchored), early (more than half a period before it is due, as a second
    /// call in one period: counted, the schedule kept) or with time gone backwards (counted,
    /// re-anchored at `now_us`).
    pub(super) fn schedule(&mut self, now_us: u64) -> Call {
        let period = self.cfg.period_us();
        if self.last_now_us.is_some_and(|last| now_us < last) {
            self.stats.time_reversals = self.stats.time_reversals.saturating_add(1);
            log::warn!("step at {now_us} µs: time went backwards; schedule re-anchored");
            self.next_due_us = Some(now_us.saturating_add(period));
            return Call::Backward;
        }
        match self.next_due_us {
            None => {
                self.next_due_us = Some(now_us.saturating_add(period));
                Call::OnTime
            }
            Some(due) if now_us.saturating_add(period / 2) < due => {
                self.stats.early_calls = self.stats.early_calls.saturating_add(1);
                log::warn!("step {} µs early: skipped", due - now_us);
                Call::Early
            }
            Some(due) if now_us > due.saturating_add(period / 2) => {
                self.stats.overruns = self.stats.overruns.saturating_add(1);
                log::warn!("step {} µs late: overrun, schedule re-anchored", now_us - due);
                self.next_due_us = Some(now_us.saturating_add(period));
                Call::Late
            }
            Some(due) => {
                self.next_due_us = Some(due.saturating_add(period));
                Call::OnTime
            }
        }
    }

    /// Seconds since the previous step (one period for the first), at most
    /// [`MAX_STEP_PERIODS`] periods.
    pub(super) fn elapsed_s(&mut self, now_us: u64) -> f32 {
        let period = self.cfg.period_s();
        let dt = match self.last_now_us {
            Some(last) => now_us.saturating_sub(last) as f32 * 1e-6,
            None => period,
        };
        self.last_now_us = Some(now_us);
        within(dt, 0.0, MAX_STEP_PERIODS * period)
    }

    /// The cycle's work after sensing: plan set-up, SOR sweeps and trace within the budget,
    /// then one cycle of following (or turning in place). Returns the wheel speed targets.
    pub(super) fn work<F: Profiler>(
        &mut self,
        now_us: u64,
        pose: Pose,
        prof: &mut F,
        report: &mut StepReport,
    ) -> (f32, f32) {
        let mut budget = Budget::new(&self.cfg);
        for _ in 0..MAX_TRANSITIONS {
            let flow = match self.mode {
                Mode::Done => Flow::Stop,
                Mode::Sweep { since_us } => {
                    // Step 1: every transducer has reported since the sweep began.
                    if self.scan.is_fresh_since(since_us) {
                        self.mode = Mode::Plan;
                        Flow::Next
                    } else {
                        Flow::Stop
                    }
                }
                Mode::Plan => {
                    // A plan is made outside the padding: back out first (`guard/escape.rs`).
                    if self.prepared.is_none() && self.begin_escape(pose) {
                        Flow::Next
                    } else {
                        self.plan_within(&mut budget, pose, prof, report)
                    }
                }
                Mode::Solve { start } => self.solve_within(&mut budget, start, prof, report),
                Mode::Trace => self.trace_within(&mut budget, prof, report),
                Mode::Follow => {
                    prof.enter(Phase::Follow);
                    report.phase = Phase::Follow;
                    let (target, event) = self.follow(pose);
                    report.note(event);
                    return target;
                }
                Mode::Rotate { heading_rad, cycles } => {
                    prof.enter(Phase::Follow);
                    report.phase = Phase::Follow;
                    return self.rotate(now_us, pose, heading_rad, cycles);
                }
                Mode::Escape { cycles, best_m, stale } => {
                    prof.enter(Phase::Follow);
                    report.phase = Phase::Follow;
                    let target = self.escape(pose, cycles, best_m, stale);
                    if matches!(self.mode, Mode::Escape { .. }) {
                        return target;
                    }
                    Flow::Next
                }
            };
            if flow == Flow::Stop {
                break;
            }
        }
        (0.0, 0.0)
    }

    /// Sets up the next plan: draws its grid if the budget has the set-up's cost left (at
    /// most the whole budget: a set-up always fits in a fresh cycle), then (guided) spreads
    /// the route field it is made by within what is left, then decides.
    fn plan_within<F: Profiler>(
        &mut self,
        budget: &mut Budget,
        pose: Pose,
        prof: &mut F,
        report: &mut StepReport,
    ) -> Flow {
        if self.prepared.is_none() {
            if !budget.take(SETUP_COST_SWEEPS.min(self.cfg.max_sweeps_per_cycle)) {
                return Flow::Stop;
            }
            prof.enter(Phase::Setup);
            report.phase = Phase::Setup;
            self.prepared = Some(self.prepare_plan(pose));
        }
        if let Some(need) = self.wave_needed(pose) {
            prof.enter(Phase::Route);
            report.phase = Phase::Route;
            self.begin_wave(need, pose);
            let g = &mut self.guidance;
            let work = budget.left().saturating_mul(ROUTE_WORK_PER_SWEEP);
            let before = g.route.work();
            let status = g.route.step(&g.occupancy, work);
            budget.spend(g.route.work().saturating_sub(before).div_ceil(ROUTE_WORK_PER_SWEEP));
            if status == RouteStatus::Running {
                return Flow::Stop;
            }
            self.wave_done(pose);
            return Flow::Next;
        }
        if self.prepared.is_none() {
            return Flow::Next;
        }
        if !budget.take(DECIDE_COST_SWEEPS.min(self.cfg.max_sweeps_per_cycle)) {
            return Flow::Stop;
        }
        let Some(prepared) = self.prepared.take() else { return Flow::Next };
        prof.enter(Phase::Setup);
        report.phase = Phase::Setup;
        let event = self.decide_plan(prepared, pose);
        report.note(event);
        Flow::Next
    }

    /// SOR sweeps of Eq. 3 with what is left of the budget, at most `max_sweeps_per_plan` for
    /// the plan in all (then it is traced anyway, counted as unconverged).
    fn solve_within<F: Profiler>(
        &mut self,
        budget: &mut Budget,
        start: Start,
        prof: &mut F,
        report: &mut StepReport,
    ) -> Flow {
        prof.enter(Phase::Solve);
        report.phase = Phase::Solve;
        let done = self.view.as_ref().map_or(0, |v| v.sweeps);
        let n = budget.left().min(self.cfg.max_sweeps_per_plan.saturating_sub(done));
        if n == 0 {
            if budget.left() == 0 {
                return Flow::Stop;
            }
            self.stats.unconverged = self.stats.unconverged.saturating_add(1);
            self.mode = Mode::Trace;
            return Flow::Next;
        }
        let mut scfg = self.cfg.solver;
        scfg.max_sweeps = n;
        match self.solver.solve(&mut self.grid, &scfg, start) {
            Ok(r) => {
                let used = r.sweeps.min(n);
                budget.take(used);
                report.sweeps += used;
                if let Some(v) = self.view.as_mut() {
                    v.sweeps += used;
                    v.converged = r.converged;
                    v.residual = r.residual;
                }
                if r.converged {
                    self.mode = Mode::Trace;
                    return Flow::Next;
                }
                self.mode = Mode::Solve { start: Start::Warm };
                if budget.left() == 0 { Flow::Stop } else { Flow::Next }
            }
            Err(e) => {
                log::warn!("solver refused the plan ({e}); planning again");
                self.fail_plan();
                Flow::Next
            }
        }
    }

    /// Traces the solved field if the budget has [`TRACE_COST_SWEEPS`] left; otherwise next
    /// cycle.
    fn trace_within<F: Profiler>(
        &mut self,
        budget: &mut Budget,
        prof: &mut F,
        report: &mut StepReport,
    ) -> Flow {
        if !budget.take(TRACE_COST_SWEEPS) {
            return Flow::Stop;
        }
        prof.enter(Phase::Trace);
        report.phase = Phase::Trace;
        if self.trace() {
            report.note(Event::SegmentStarted);
        }
        Flow::Next
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Status;
    use crate::geometry::Vec2;
    use crate::testkit::{hardware, in_room, run};

    #[test]
    fn the_budget_is_never_overdrawn() {
        let mut b = Budget::new(&Config { max_sweeps_per_cycle: 7, ..Config::default() });
        assert!(b.take(5));
        assert!(!b.take(3), "only 2 left");
        assert_eq!(b.left(), 2);
        assert!(b.take(2));
        assert_eq!(b.left(), 0);
    }

    #[test]
    fn overrun_is_counted_and_schedule_reanchored() {
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (10.0, 10.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(8.0, 7.0));
        let mut hw = hardware(&world);
        let p = cfg.period_us();
        assert!(!lp.step(0, &mut hw).unwrap().overrun);
        assert!(!lp.step(p, &mut hw).unwrap().overrun);
        // Called 3 periods late: one overrun, then on time relative to the new anchor.
        assert!(lp.step(5 * p, &mut hw).unwrap().overrun);
        assert!(!lp.step(6 * p, &mut hw).unwrap().overrun);
        assert!(!lp.step(7 * p, &mut hw).unwrap().overrun);
        assert_eq!(lp.stats().overruns, 1);
    }

    #[test]
    fn a_second_call_in_one_period_is_counted_and_does_nothing() {
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (10.0, 10.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(8.0, 7.0));
        let mut hw = hardware(&world);
        let p = cfg.period_us();
        for i in 0..20 {
            lp.step(i * p, &mut hw).unwrap();
            world.borrow_mut().advance(cfg.period_s());
        }
        let wheels = world.borrow().wheels;
        let cycles = lp.stats().cycles;
        let r = lp.step(19 * p + p / 10, &mut hw).unwrap();
        assert_eq!((r.left_mps, r.right_mps), wheels, "an early call changes the wheels");
        assert_eq!(lp.stats().early_calls, 1);
        assert_eq!(lp.stats().cycles, cycles, "an early call is a cycle");
        // The schedule is kept: the next call on time is on time.
        assert!(!lp.step(20 * p, &mut hw).unwrap().overrun);
        assert_eq!(lp.stats().overruns, 0);
    }

    #[test]
    fn time_going_backwards_is_counted_and_the_loop_goes_on() {
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (8.0, 8.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(6.0, 6.0));
        let mut hw = hardware(&world);
        let p = cfg.period_us();
        for i in 0..30 {
            lp.step(1_000_000 + i * p, &mut hw).unwrap();
            world.borrow_mut().advance(cfg.period_s());
        }
        // The clock jumps back (a wrapped or reset timer): re-anchored there.
        lp.step(0, &mut hw).unwrap();
        assert_eq!(lp.stats().time_reversals, 1);
        let r = run(&mut lp, &world, p, 3000);
        assert_eq!(r.status, Status::Reached);
        assert_eq!(r.collisions, 0);
        assert_eq!(lp.stats().time_reversals, 1);
        assert_eq!(lp.stats().overruns, 0);
    }

    #[test]
    fn no_cycle_exceeds_its_sweep_budget_with_a_small_budget() {
        let cfg = Config { max_sweeps_per_cycle: 7, ..Config::default() };
        let (mut lp, world) =
            in_room(cfg, (8.0, 8.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(6.0, 6.0));
        let r = run(&mut lp, &world, 0, 3000);
        assert!(r.max_sweeps <= 7);
        assert_eq!(r.collisions, 0);
        assert_eq!(r.status, Status::Reached);
    }
}
