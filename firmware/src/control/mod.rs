//! The fixed-rate sense-plan-act control loop: [`ControlLoop::step`], once per period.
//!
//! Where it sits in DESIGN.md's flow: the last box before the motors, and the one that runs
//! all the others. The loop talks to the robot only through three small traits —
//! [`Ranger`] (the sonar ring), [`Drive`] (the wheels) and [`PoseSource`] (odometry or
//! localisation: [`Odometry`] over the wheel encoders, `odometry.rs`) — gathered in a
//! [`Hardware`] (`devices.rs`).
//!
//! # One cycle
//!
//! Time is an argument: the caller calls [`ControlLoop::step`] once per period with its own
//! clock. Each step, in this order:
//!
//! 1. **Schedule** (`budget.rs`): the deadline is the previous one + period; a call more than
//!    half a period late is an overrun, counted and re-anchored, never made up by a burst.
//! 2. **Sense** ([`Phase::Sense`], paper Step 1): collect the firing group fired last cycle
//!    (an SRF08 needs up to 65 ms, so one group per 100 ms cycle) into the scan — each
//!    reading with the pose it was fired from — and into the planner's memory of what was
//!    seen, fire the next group, and record the path (Eq. 4).
//! 3. **Plan, solve, trace within the budget** (`budget.rs`, `plan.rs`): at the start of a plan
//!    the scan is rasterised and q_p chosen ([`crate::planner`], Steps 1–4); then SOR sweeps
//!    of Eq. 3 ([`Phase::Solve`]); once converged (or after `max_sweeps_per_plan`) the
//!    streamline q_s → q_p ([`Phase::Trace`]). A plan spans cycles; a cycle never spends
//!    more than `max_sweeps_per_cycle` sweeps.
//! 4. **Guard** (`guard/`, Step 3's note): the command of the mode (a follow, a turn, a
//!    back-out of the padding before a plan) checked against the echoes near the body,
//!    and the too-close stop when the way is shut.
//! 5. **Drive** (`follow.rs`, [`Phase::Follow`]): pure pursuit on the streamline, or a turn in
//!    place, within the speed, turn-rate and wheel-acceleration limits.
//!
//! The robot stands (decelerating) while a plan is set up and solved, and follows the
//! segment to its end; at q_p the next plan begins (Eq. 4). The goal within
//! `goal_tolerance_m` is Step 5: the motors stop and the status is [`Status::Reached`].
//!
//! # Attempts
//!
//! The path of every attempt is stored ([`crate::memory`]). After [`Status::Reached`], the
//! caller puts the robot back at the start and calls [`ControlLoop::begin_attempt`], which
//! turns the stored path into a route of regional goals ([`crate::improve`], §2.3) and
//! starts the next attempt. Each regional goal is planned toward exactly like the goal, with
//! sensing and the too-close stop; route segments known free with room to spare are solved
//! on their extension corridor (case 4).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates. Each step does a bounded amount of work: at most
//! `max_sweeps_per_cycle` sweeps' worth of planning, [`MAX_TRANSITIONS`] mode changes, and
//! loops bounded by the ring size, the streamline capacity and the route capacity. Faults of
//! a single sonar reading arrive as `Reading::Invalid`; a motor fault is an
//! [`Error::Drive`], after which the status is [`Status::Fault`] and the loop only tries to
//! stop.
#![allow(clippy::doc_markdown)]

mod budget;
mod devices;
mod fallback;
mod follow;
mod guard;
mod guide;
mod health;
mod learned;
mod odometry;
mod plan;
mod report;

pub use budget::{
    DECIDE_COST_SWEEPS, MAX_TRANSITIONS, ROUTE_WORK_PER_SWEEP, SETUP_COST_SWEEPS, TRACE_COST_SWEEPS,
};
pub use devices::{Drive, Hardware, MotorDrive, PoseSource, Ranger};
pub use health::{
    BACK_AFTER_SANE, BLIND_FAULT_US, OUT_AFTER_FAILURES, OUT_AFTER_REPEATS, RingHealth,
    STUCK_MOVE_M,
};
pub use learned::Learned;
pub use odometry::{Odometry, OdometryConfig, OdometryError};
pub use report::{
    Event, LoopStats, Phase, PlanView, Profiler, STREAMLINE_POINTS, Status, StepReport,
};

use crate::config::{Config, MAX_SONARS};
use crate::drivers::sonar::Reading;
use crate::error::Error;
use crate::geometry::{Pose, Vec2, distance};
use crate::grid::{GridError, LocalGrid};
use crate::improve::{self, ImproveReport, Route};
use crate::memory::{PathMemory, PathPoint};
use crate::occupancy::Occupancy;
use crate::planner::{Masks, Planner};
use crate::route::RouteField;
use crate::sensing::Scan;
use crate::solver::{Solver, Start};
use budget::Call;
use follow::Follow;
use guide::Guidance;
use health::Change;

/// The loop's mode between steps.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    /// Step 1: wait until every transducer has reported at or after this time.
    Sweep { since_us: u64 },
    /// Set up the next plan.
    Plan,
    /// Solving Eq. 3.
    Solve { start: Start },
    /// Solved; trace when the budget allows.
    Trace,
    /// Following the segment.
    Follow,
    /// Turning in place to this heading.
    Rotate { heading_rad: f32, cycles: u32 },
    /// Backing out of the padding before a plan (`guard/escape.rs`): cycles into it, the best
    /// clearance so far, cycles of driving without gaining.
    Escape { cycles: u32, best_m: f32, stale: u32 },
    /// The attempt is over.
    Done,
}

/// The EHPF navigation loop for a `W`×`H` local grid (W ≤ 64), owned by the caller.
///
/// ```
/// use firmware::config::{Config, ConfigError};
/// use firmware::control::{ControlLoop, Status};
/// use firmware::error::Error;
/// use firmware::Vec2;
///
/// let lp = ControlLoop::<64, 64>::new(Config::default(), Vec2::new(2.0, 2.0))?;
/// assert_eq!(lp.status(), Status::Running);
/// // A bad configuration is refused, naming the field:
/// let bad = Config { rate_hz: 0, ..Config::default() };
/// let err = ControlLoop::<64, 64>::new(bad, Vec2::new(2.0, 2.0)).err();
/// assert_eq!(err, Some(Error::Config(ConfigError::Rate)));
/// # Ok::<(), Error>(())
/// ```
#[derive(Debug)]
pub struct ControlLoop<const W: usize = 64, const H: usize = 64> {
    /// The configuration in use (validated).
    cfg: Config,
    /// The goal q_g, world metres.
    goal: Vec2,
    /// The local grid Ω_s of the current plan.
    grid: LocalGrid<W, H>,
    /// The Eq. 3 solver and its coarse grids.
    solver: Solver<W, H>,
    /// What the planner knows of Ω_s, and the memory of earlier scans.
    masks: Masks<H>,
    /// The latest reading of every transducer.
    scan: Scan,
    /// Steps 2–4 and the progress watch.
    planner: Planner,
    /// The stored path of every attempt (Eq. 4).
    memory: PathMemory,
    /// This attempt's regional goals (§2.3).
    route: Route,
    /// The regional goal aimed at.
    route_index: usize,
    /// What the last `begin_attempt` improved.
    improve_report: ImproveReport,
    /// The current or last plan.
    view: Option<PlanView>,
    /// What the next step does.
    mode: Mode,
    /// Where the attempt stands.
    status: Status,
    /// Follower state of the current segment.
    follow: Follow,
    /// Whether the next plan follows a too-close stop.
    after_too_close: bool,
    /// Whether this attempt has driven straight at a goal the planner found no way to
    /// (`plan.rs`, [`ControlLoop::approach_goal`]): once an attempt.
    approached: bool,
    /// When the next step is due (the schedule).
    next_due_us: Option<u64>,
    /// When the last step ran.
    last_now_us: Option<u64>,
    /// The firing group to fire next.
    next_group: usize,
    /// The group fired last cycle, from where and when.
    fired: Option<(usize, Pose, u64)>,
    /// Which transducers are trusted.
    health: RingHealth,
    /// The wheel speeds last commanded, m/s.
    wheels: (f32, f32),
    /// The last position stored in the path memory.
    last_recorded: Option<Vec2>,
    /// Whether a full path memory was reported in this attempt.
    record_warned: bool,
    /// Counters over the loop's life.
    stats: LoopStats,
    /// The occupancy memory, the route field and learning through them (`guide.rs`).
    guidance: Guidance,
    /// The plan whose grid is drawn, waiting for its decision (`plan.rs`).
    prepared: Option<plan::Prepared>,
    /// The echoes near the body, the too-close stop and backing out (`guard/`).
    safety: guard::Guard,
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// The grid of [`ControlLoop::empty`]: all unknown, cells of [`Config::DEFAULT`]'s size.
    #[allow(clippy::panic, reason = "evaluated at compile time: a bad default fails the build")]
    const EMPTY_GRID: LocalGrid<W, H> = match LocalGrid::new(Config::DEFAULT.cell_m) {
        Ok(grid) => grid,
        Err(_) => panic!("fix: Config::DEFAULT.cell_m must be a valid grid cell size"),
    };

    /// A loop that has not started: [`Config::DEFAULT`], the goal at the origin, no attempt
    /// open and [`Status::Unreachable`], so a step only stops the motors. A `const fn`, for a
    /// loop built in a `static` with no stack temporaries; start it with
    /// [`ControlLoop::reset`], which validates.
    ///
    /// ```
    /// use firmware::config::Config;
    /// use firmware::control::{ControlLoop, Status};
    /// use firmware::Vec2;
    ///
    /// static LOOP: ControlLoop<16, 16> = ControlLoop::empty();
    /// assert_eq!(LOOP.status(), Status::Unreachable);
    /// let mut lp = ControlLoop::<16, 16>::empty();
    /// assert_eq!(lp.status(), Status::Unreachable);
    /// lp.reset(Config::default(), Vec2::new(2.0, 2.0))?;
    /// assert_eq!(lp.status(), Status::Running);
    /// // A bad configuration is refused and the loop stays as it was:
    /// let bad = Config { rate_hz: 0, ..Config::default() };
    /// assert!(lp.reset(bad, Vec2::new(2.0, 2.0)).is_err());
    /// assert_eq!(lp.config().rate_hz, Config::default().rate_hz);
    /// # Ok::<(), firmware::error::Error>(())
    /// ```
    pub const fn empty() -> Self {
        const { assert!(W <= 64, "fix: ControlLoop's planner masks hold at most 64 grid columns") };
        let cfg = Config::DEFAULT;
        Self {
            cfg,
            goal: Vec2::new(0.0, 0.0),
            // `Ok` for the default cell size (so at run time the constant is never copied);
            // `EMPTY_GRID` proves that at compile time.
            grid: match LocalGrid::new(Config::DEFAULT.cell_m) {
                Ok(grid) => grid,
                Err(_) => Self::EMPTY_GRID,
            },
            solver: Solver::new(),
            masks: Masks::new(),
            scan: Scan::new(&cfg),
            planner: Planner::new(),
            memory: PathMemory::new(),
            route: Route::new(),
            route_index: 0,
            improve_report: ImproveReport::new(),
            view: None,
            mode: Mode::Done,
            status: Status::Unreachable,
            follow: Follow::new(),
            after_too_close: false,
            approached: false,
            next_due_us: None,
            last_now_us: None,
            next_group: 0,
            fired: None,
            wheels: (0.0, 0.0),
            last_recorded: None,
            record_warned: false,
            stats: LoopStats::new(),
            health: RingHealth::new(0),
            guidance: Guidance::new(),
            prepared: None,
            safety: guard::Guard::new(),
        }
    }

    /// A loop for `cfg` heading for `goal`, starting its first attempt: an
    /// [`empty`](Self::empty) loop, [`reset`](Self::reset).
    ///
    /// # Errors
    /// As [`ControlLoop::reset`].
    pub fn new(cfg: Config, goal: Vec2) -> Result<Self, Error> {
        let mut lp = Self::empty();
        lp.reset(cfg, goal)?;
        Ok(lp)
    }

    /// Re-initialises in place (for a loop living in a static): new `cfg` and `goal`, all
    /// memory and counters cleared, first attempt started.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad field; [`Error::Grid`] if the goal is not finite; on
    /// error the loop is unchanged.
    pub fn reset(&mut self, cfg: Config, goal: Vec2) -> Result<(), Error> {
        cfg.validate()?;
        if !(goal.x.is_finite() && goal.y.is_finite()) {
            return Err(Error::Grid(GridError::OutOfGrid));
        }
        // In place: a new grid would be a temporary of the grid's size on the stack.
        self.grid.set_cell_m(cfg.cell_m, Vec2::zeros())?;
        self.solver.reset();
        self.cfg = cfg;
        self.goal = goal;
        self.masks.clear();
        self.scan.reset(&cfg);
        self.planner.reset();
        self.memory.clear();
        self.memory.begin_attempt()?;
        self.route.clear();
        self.improve_report = ImproveReport::new();
        self.stats = LoopStats::new();
        self.health = RingHealth::new(cfg.sonar_count);
        self.guidance.reset();
        self.restart(None);
        Ok(())
    }

    /// Puts the per-attempt state back to "just started".
    fn restart(&mut self, now_us: Option<u64>) {
        self.route_index = 0;
        self.view = None;
        self.mode = Mode::Sweep { since_us: now_us.unwrap_or(0) };
        self.status = Status::Running;
        self.follow = Follow::new();
        self.after_too_close = false;
        self.approached = false;
        self.next_due_us = None;
        self.last_now_us = None;
        self.next_group = 0;
        self.fired = None;
        self.wheels = (0.0, 0.0);
        self.last_recorded = None;
        self.record_warned = false;
        self.scan.clear();
        self.masks.forget();
        self.planner.reset();
        self.guidance.restart();
        self.health.restart();
        self.prepared = None;
        self.safety.restart();
    }

    /// After an attempt (normally [`Status::Reached`]), with the robot back at its start:
    /// builds the next attempt's route from the shortest stored attempt that reached the goal
    /// (§2.3) and starts that attempt. Without such an attempt the route is empty (the goal
    /// alone).
    ///
    /// # Errors
    /// [`Error::Busy`] while an attempt is still running; [`Error::PathFull`] if the path
    /// memory cannot open another attempt.
    pub fn begin_attempt(&mut self, now_us: u64) -> Result<(), Error> {
        if self.status == Status::Running {
            return Err(Error::Busy);
        }
        // The agent learns from its best attempt so far: the shortest that reached the goal
        // (guided: kept with the route that drives it again, and the route through the
        // memory at the attempt's first plan, `guide.rs`).
        self.improve_report = ImproveReport::default();
        self.guide_attempt_ended();
        self.route.clear();
        if let Some(i) = self.memory.best_attempt().filter(|_| !self.guided()) {
            let path = self.memory.attempt(i).unwrap_or(&[]);
            self.improve_report = improve::improve(path, self.goal, &self.cfg, &mut self.route);
        }
        self.memory.begin_attempt()?;
        self.restart(Some(now_us));
        self.guide_learn_from();
        log::info!(
            "attempt {}: route of {} regional goals, {:.2} m",
            self.memory.attempts(),
            self.route.waypoints.len(),
            self.route.length_m()
        );
        Ok(())
    }

    /// One control cycle at `now_us` (see the module docs).
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors fault (the status is then [`Status::Fault`]).
    pub fn step<R: Ranger, D: Drive, P: PoseSource>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<R, D, P>,
    ) -> Result<StepReport, Error> {
        self.step_profiled(now_us, hw, &mut ())
    }

    /// [`step`](Self::step), telling `prof` each phase it enters.
    ///
    /// # Errors
    /// As [`step`](Self::step).
    pub fn step_profiled<R: Ranger, D: Drive, P: PoseSource, F: Profiler>(
        &mut self,
        now_us: u64,
        hw: &mut Hardware<R, D, P>,
        prof: &mut F,
    ) -> Result<StepReport, Error> {
        // 1. Schedule.
        let call = self.schedule(now_us);
        if call == Call::Early {
            // Twice in one period: the sonars are still ranging; the wheels keep their speeds.
            let mut report = StepReport::new(self.stats.cycles, self.status, false);
            report.phase = Phase::Idle;
            (report.left_mps, report.right_mps) = self.wheels;
            return Ok(report);
        }
        let dt_s = self.elapsed_s(now_us);
        self.stats.cycles = self.stats.cycles.saturating_add(1);
        let mut report = StepReport::new(self.stats.cycles, self.status, call == Call::Late);
        // 2. Sense (Step 1).
        prof.enter(Phase::Sense);
        let pose = hw.pose.pose();
        self.guide_sense(pose);
        self.sense(now_us, pose, &mut hw.ranger);
        if self.status == Status::Running && self.health.is_gone(now_us) {
            log::error!("no sonar read sanely for {} ms: stopping (fault)", BLIND_FAULT_US / 1000);
            self.finish(Status::Fault);
        }
        if self.status != Status::Running {
            prof.enter(Phase::Idle);
            self.wheels = (0.0, 0.0);
            let stopped = hw.drive.stop();
            report.phase = Phase::Idle;
            return stopped.map(|()| report);
        }
        self.record(pose);
        // 3. Plan, solve and trace within the budget; follow, turn or back out.
        let (left, right) = self.work(now_us, pose, prof, &mut report);
        // On what a thinned ring still sees: slower, or at rest with none.
        let slow = self.health.speed_factor();
        // 4. Guard: every command kept clear of the echoes near the body; the too-close stop.
        let target = self.guard(pose, (left * slow, right * slow), hw, &mut report)?;
        // 5. Drive.
        self.drive(target, dt_s, &mut hw.drive, &mut report)?;
        self.tally(&mut report);
        prof.enter(Phase::Idle);
        Ok(report)
    }

    /// Status of the current attempt.
    pub fn status(&self) -> Status {
        self.status
    }

    /// The stored paths (Eq. 4) of every attempt.
    pub fn memory(&self) -> &PathMemory {
        &self.memory
    }

    /// The last local problem's grid (for pictures).
    pub fn grid(&self) -> &LocalGrid<W, H> {
        &self.grid
    }

    /// The current or last plan: q_s, q_p, its case, the streamline, sweeps, convergence.
    pub fn last_plan(&self) -> Option<&PlanView> {
        self.view.as_ref()
    }

    /// The last plan's reachability masks (reach, interior, remembered cells).
    pub fn masks(&self) -> &Masks<H> {
        &self.masks
    }

    /// The latest sonar scan.
    pub fn scan(&self) -> &Scan {
        &self.scan
    }

    /// The configuration in use.
    pub fn config(&self) -> &Config {
        &self.cfg
    }

    /// The goal.
    pub fn goal(&self) -> Vec2 {
        self.goal
    }

    /// The route of regional goals of this attempt (empty in the first).
    pub fn route(&self) -> &Route {
        &self.route
    }

    /// What the last [`begin_attempt`](Self::begin_attempt) improved.
    pub fn improve_report(&self) -> &ImproveReport {
        &self.improve_report
    }

    /// The planner's state (plans made, progress watch).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// The occupancy memory: what the sonars sensed in this run.
    pub fn occupancy(&self) -> &Occupancy {
        &self.guidance.occupancy
    }

    /// The route field of the current or last guided plan.
    pub fn route_field(&self) -> &RouteField {
        &self.guidance.route
    }

    /// Which transducers of the ring are trusted.
    pub fn ring_health(&self) -> &RingHealth {
        &self.health
    }

    /// Whether this attempt found a leg of its route blocked where the occupancy memory had
    /// seen it free: the world changed since the route was learned (an attempt may then end
    /// longer than the best one).
    pub fn world_changed(&self) -> bool {
        self.guide_world_changed()
    }

    /// Length of the best attempt before this one that reached the goal, as the loop measured
    /// its stored path (guided; `None` before one has, or in the paper's mode), metres.
    pub fn best_length_m(&self) -> Option<f32> {
        self.guidance.best_m()
    }

    /// Counters over the loop's life.
    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// Collects the group fired last cycle, from the pose it was fired at, and fires the next.
    fn sense<R: Ranger>(&mut self, now_us: u64, pose: Pose, ranger: &mut R) {
        let groups = ranger.groups().max(1);
        let n = self.scan.len();
        if let Some((g, fired_pose, fired_us)) = self.fired.take() {
            let mut buf = [Reading::Invalid; MAX_SONARS];
            let members = (g..n).step_by(groups).count().min(MAX_SONARS);
            if let Some(out) = buf.get_mut(..members) {
                ranger.collect(g, out);
            }
            for (k, heard) in (g..n).step_by(groups).zip(buf.iter()) {
                let axis = self.scan.axis_rad(k).unwrap_or(0.0);
                let (reading, change) = self.health.note(k, *heard, fired_pose, axis, fired_us);
                self.note_health(k, change);
                self.scan.update(k, reading, fired_pose, fired_us);
                self.masks.note_reading(&self.grid, &self.scan, k);
                self.guide_note(k);
                self.safety.near.note(&self.scan, k);
            }
        }
        let g = self.next_group % groups;
        ranger.fire(g);
        self.fired = Some((g, pose, now_us));
        self.next_group = (g + 1) % groups;
    }

    /// Counts and logs a transducer taken out of the ring or put back.
    fn note_health(&mut self, k: usize, change: Change) {
        match change {
            Change::None => {}
            Change::Out => {
                self.stats.sonars_out = self.stats.sonars_out.saturating_add(1);
                let left = self.health.trusted();
                log::warn!("sonar {k} failing or stuck: out of the ring ({left} trusted)");
            }
            Change::Back => {
                self.stats.sonars_back = self.stats.sonars_back.saturating_add(1);
                log::info!("sonar {k} answers sanely again: back in the ring");
            }
        }
    }

    /// Stores the position every `path_spacing_m`, with the clearance seen there.
    fn record(&mut self, pose: Pose) {
        if !self.scan.is_complete() {
            return;
        }
        let p = pose.position;
        if self.last_recorded.is_some_and(|q| distance(p, q) < self.cfg.path_spacing_m) {
            return;
        }
        let point = PathPoint { position: p, clearance_m: self.scan.clearance_m(p) };
        let pushed = self.memory.push(point).is_ok()
            || (self.memory.make_room() && self.memory.push(point).is_ok());
        self.planner.visit(p, &self.cfg);
        if pushed {
            self.last_recorded = Some(p);
        } else if !self.record_warned {
            log::warn!("path memory full: the rest of this attempt is not stored");
            self.record_warned = true;
        }
    }

    /// Ends the attempt with `status`.
    fn finish(&mut self, status: Status) {
        self.status = status;
        self.mode = Mode::Done;
        self.memory.end_attempt(status == Status::Reached);
    }

    /// Passes a drive result through, turning a fault into [`Status::Fault`].
    fn drive_result(&mut self, r: Result<(), Error>) -> Result<(), Error> {
        if let Err(e) = r {
            log::warn!("drive fault ({e}): stopping");
            self.status = Status::Fault;
            self.mode = Mode::Done;
            self.memory.end_attempt(false);
            return Err(e);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::testkit::{PAPER_START, hardware, in_paper_world, in_room, run};

    #[test]
    fn new_is_an_empty_loop_reset() {
        let cfg = Config { max_speed_mps: 0.4, ..Config::default() };
        let fresh = ControlLoop::<16, 16>::new(cfg, Vec2::new(2.0, 1.0)).unwrap();
        let mut reset = ControlLoop::<16, 16>::empty();
        reset.reset(cfg, Vec2::new(2.0, 1.0)).unwrap();
        assert_eq!((fresh.status(), fresh.mode), (reset.status(), reset.mode));
        assert_eq!((fresh.config(), fresh.goal()), (reset.config(), reset.goal()));
        assert_eq!(fresh.memory().attempts(), 1);
        assert_eq!(fresh.grid().origin(), reset.grid().origin());
        // A goal that is not a number is refused.
        assert!(ControlLoop::<16, 16>::new(cfg, Vec2::new(f32::NAN, 0.0)).is_err());
    }

    #[test]
    fn reaches_a_goal_in_open_space_within_the_sweep_budget() {
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (10.0, 10.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(8.0, 7.0));
        let r = run(&mut lp, &world, 0, 3000);
        assert_eq!(r.status, Status::Reached);
        assert!(r.max_sweeps <= cfg.max_sweeps_per_cycle);
        assert_eq!(r.collisions, 0);
        assert!(
            distance(world.borrow().pose.position, Vec2::new(8.0, 7.0))
                <= cfg.goal_tolerance_m + 0.05
        );
        assert!(lp.memory().current().len() > 30);
    }

    #[test]
    fn goes_around_the_paper_obstacle_without_collision() {
        // The paper's Section III layout: a 6 m × 0.5 m bar between start and goal.
        let cfg = Config::default();
        let (mut lp, world) = in_paper_world(cfg);
        let r = run(&mut lp, &world, 0, 6000);
        assert_eq!(r.status, Status::Reached, "cases {:?}", r.cases);
        assert_eq!(r.collisions, 0, "min clearance {}", r.min_clearance);
        assert!(r.min_clearance > 0.0);
        assert!(r.max_sweeps <= cfg.max_sweeps_per_cycle);
    }

    #[test]
    fn second_attempt_is_not_longer() {
        let cfg = Config::default();
        let (mut lp, world) = in_paper_world(cfg);
        let first = run(&mut lp, &world, 0, 6000);
        assert_eq!(first.status, Status::Reached);
        lp.begin_attempt(1).unwrap();
        {
            let mut w = world.borrow_mut();
            w.pose = PAPER_START;
            w.wheels = (0.0, 0.0);
        }
        let second = run(&mut lp, &world, 1_000_000_000, 6000);
        assert!(!lp.route().is_empty(), "learned a route at the first plan");
        assert_eq!(second.status, Status::Reached);
        assert_eq!(second.collisions, 0);
        assert!(second.path_m <= first.path_m + 0.3, "{} vs {}", second.path_m, first.path_m);
        assert_eq!(lp.memory().attempts(), 2);
        assert_eq!(lp.begin_attempt(2), Ok(()), "a finished attempt may be followed");
        assert_eq!(lp.begin_attempt(3), Err(Error::Busy), "not while one runs");
    }

    #[test]
    fn boxed_in_ends_unreachable() {
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (2.0, 2.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(6.0, 1.0));
        let r = run(&mut lp, &world, 0, 6000);
        assert_eq!(r.status, Status::Unreachable);
        assert_eq!(r.collisions, 0);
    }

    #[test]
    fn drive_fault_is_an_error_and_a_fault_status() {
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (8.0, 8.0), Pose::new(1.0, 1.0, 0.0), Vec2::new(6.0, 6.0));
        world.borrow_mut().fail_drive = true;
        let mut hw = hardware(&world);
        assert!(matches!(lp.step(0, &mut hw), Err(Error::Drive(_))));
        assert_eq!(lp.status(), Status::Fault);
        assert!(lp.begin_attempt(1).is_ok(), "a new attempt may follow a fault");
    }

    #[test]
    fn size_of_control_loop() {
        let size = core::mem::size_of::<ControlLoop<64, 64>>();
        std::println!("size_of::<ControlLoop<64, 64>>() = {size} bytes");
        std::println!(
            "grid {} solver {} masks {} scan {} planner {} memory {} route {} view {} occupancy {} route field {}",
            core::mem::size_of::<LocalGrid<64, 64>>(),
            core::mem::size_of::<Solver<64, 64>>(),
            core::mem::size_of::<Masks<64>>(),
            core::mem::size_of::<Scan>(),
            core::mem::size_of::<Planner>(),
            core::mem::size_of::<PathMemory>(),
            core::mem::size_of::<Route>(),
            core::mem::size_of::<Option<PlanView>>(),
            core::mem::size_of::<Occupancy>(),
            core::mem::size_of::<RouteField>(),
        );
        // Grid, solver, occupancy memory and route field are most of it; the rest (planner,
        // masks, paths, the best attempt's route, scan, ring health and the guard's near
        // echoes: 96 points and their marks, about 2 KiB) stays under 12.5 KiB.
        let core = core::mem::size_of::<LocalGrid<64, 64>>()
            + core::mem::size_of::<Solver<64, 64>>()
            + core::mem::size_of::<Occupancy>()
            + core::mem::size_of::<RouteField>();
        assert!(size - core < 12 * 1024 + 512, "{size} - {core}");
    }
}
