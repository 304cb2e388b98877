//! The fixed-rate sense-plan-act control loop: [`ControlLoop::step`], once per period.
//!
//! Where it sits in DESIGN.md's flow: the last box before the motors, and the one that runs
//! all the others. The loop talks to the robot only through three small traits —
//! [`Ranger`] (the sonar ring), [`Drive`] (the wheels) and [`PoseSource`] (odometry or
//! localisation; the simulator gives the true pose) — gathered in a [`Hardware`]. Adapters
//! over the embedded-hal drivers are here too: [`Ranger`] for
//! [`SonarRing`] and [`MotorDrive`] over
//! [`DiffDriveMotors`].
//!
//! # One cycle
//!
//! Time is an argument: the caller calls [`ControlLoop::step`] once per period with its own
//! clock. The loop keeps its own deadline (previous deadline + period); a call more than half
//! a period late is an *overrun*: it is counted and the schedule re-anchored, never made up
//! by a burst of steps. Each step:
//!
//! 1. **Sense** ([`Phase::Sense`]): collect the firing group fired last cycle (an SRF08
//!    needs up to 65 ms, so one group per 100 ms cycle) into the scan — each reading with the
//!    pose it was fired from — and into the planner's memory of what was seen, fire the next
//!    group, record the path, and check the too-close stop (Step 3's note): while driving
//!    forward, an echo nearer than 1.5δ to the centre that is straight ahead or that the
//!    segment about to be driven passes closer than the body stops the motors at once
//!    (brake, no ramp); the current position becomes q_p, that segment's q_p is penalised,
//!    and the next plan (from Step 1) keeps the 1.5δ distance in its inflation.
//! 2. **Solve** ([`Phase::Solve`]): at the start of a plan, the scan is rasterised and q_p
//!    chosen ([`crate::planner`], costed as [`SETUP_COST_SWEEPS`] sweeps, at most the whole
//!    budget: a cycle of its own when it costs that much); then SOR sweeps
//!    of Eq. 3, at most `max_sweeps_per_cycle` per cycle in all: a plan spans cycles,
//!    `Start::Cold` first and `Start::Warm` after.
//! 3. **Trace** ([`Phase::Trace`]): once converged (or after `max_sweeps_per_plan`), the
//!    streamline q_s → q_p, if the cycle's budget still has [`TRACE_COST_SWEEPS`] left;
//!    otherwise next cycle. A cycle never does more than its budget.
//! 4. **Follow** ([`Phase::Follow`]): pure pursuit on the streamline with a lookahead,
//!    turning in place when the heading error exceeds `turn_in_place_rad`, within the speed
//!    and turn-rate limits, slowing near obstacles (nearest echo) and near q_p, and limiting
//!    each wheel's acceleration. (v, ω) become wheel speeds v ∓ ω·b/2.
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

use crate::config::{Config, MAX_SONARS};
use crate::drivers::motor::{DiffDriveMotors, MotorChannel, MotorErrorKind};
use crate::drivers::sonar::{Reading, SonarRing};
use crate::error::Error;
use crate::field::{self, TraceOutcome};
use crate::geometry::{Pose, Vec2, angle_of, distance, within, wrap_angle};
use crate::grid::LocalGrid;
use crate::improve::{self, ImproveReport, Route};
use crate::memory::{PathMemory, PathPoint};
use crate::planner::{Decision, Masks, PlanCase, PlanView, Planner, STREAMLINE_POINTS};
use crate::sensing::Scan;
use crate::solver::{Solver, Start};

/// Work of setting up one plan (rasterising the scan, the flood fill, choosing q_p), counted
/// against the cycle's budget in SOR sweep equivalents: measured on the emulated Cortex-M4F
/// at up to ~6 M instructions, against ~0.23 M for one sweep of the 64 × 64 multigrid. A
/// set-up costing the whole budget or more gets a cycle of its own.
pub const SETUP_COST_SWEEPS: u32 = 24;

/// Work of tracing one streamline, in SOR sweep equivalents.
pub const TRACE_COST_SWEEPS: u32 = 2;

/// Most mode changes in one step (e.g. plan set-up → solve → trace → follow).
pub const MAX_TRANSITIONS: usize = 6;

/// Streamline points searched ahead of the last closest one each cycle.
const FOLLOW_WINDOW: usize = 40;

/// Cycles without getting 1 cm nearer the end of the segment before it is given up.
const STALE_CYCLES: u32 = 30;

/// Most cycles a turn in place (to look again) may take.
const ROTATE_MAX_CYCLES: u32 = 60;

/// Commanded forward speed above which the robot counts as moving, m/s.
const MOVING_MPS: f32 = 0.02;

/// Slowest forward speed the follower commands while not turning in place, m/s.
const CREEP_MPS: f32 = 0.05;

/// Travel behind the robot that does not count as an earlier pass, metres.
const RECENT_PATH_M: f32 = 2.0;

/// Gain of the turn-rate command on the heading error, 1/s.
const TURN_GAIN: f32 = 2.5;

/// The sonar ring, as the control loop sees it.
///
/// Group `g` of `groups()` holds the transducers `k` with `k % groups() == g`, in increasing
/// `k` (the driver's schedule: never two ring neighbours together).
pub trait Ranger {
    /// Number of firing groups.
    fn groups(&self) -> usize;
    /// Starts ranging on every transducer of `group`; returns at once.
    fn fire(&mut self, group: usize);
    /// Collects `group`'s readings, member `j` into `out[j]` (at most `out.len()`). A
    /// transducer that faulted or is not ready reads `Reading::Invalid`; this never fails.
    fn collect(&mut self, group: usize, out: &mut [Reading]);
}

/// The wheels, as the control loop sees them.
pub trait Drive {
    /// Drives the wheels at these ground speeds, m/s (positive forward).
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors refuse or fault.
    fn set_wheel_speeds(&mut self, left_mps: f32, right_mps: f32) -> Result<(), Error>;
    /// Stops both wheels at once (brake).
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors fault.
    fn stop(&mut self) -> Result<(), Error>;
}

/// Where the robot is: odometry or localisation (the simulator gives the true pose).
pub trait PoseSource {
    /// The robot's pose now.
    fn pose(&mut self) -> Pose;
}

/// The robot's devices, owned by the caller and lent to each step.
#[derive(Debug)]
pub struct Hardware<R, D, P> {
    /// The sonar ring.
    pub ranger: R,
    /// The wheels.
    pub drive: D,
    /// The pose source.
    pub pose: P,
}

/// The part of a control cycle being run, for profiling and reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Sonar collect/fire, path recording, too-close check.
    Sense,
    /// Plan set-up and SOR sweeps of Eq. 3.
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
    /// A motor fault; the loop only tries to stop.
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
    /// Keeps the most telling event of the cycle: the end of the attempt, then a too-close
    /// stop, then a plan or segment started, then anything else; the first of equals.
    fn note(&mut self, e: Event) {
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
            plans: 0,
            segments: 0,
            too_close_stops: 0,
            max_cycle_sweeps: 0,
            total_sweeps: 0,
            unconverged: 0,
        }
    }
}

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
    /// The attempt is over.
    Done,
}

/// Follower state for the current segment.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Follow {
    index: usize,
    cycles: u32,
    best_remaining_m: f32,
    stale: u32,
}

impl Follow {
    const fn new() -> Self {
        Self { index: 0, cycles: 0, best_remaining_m: f32::INFINITY, stale: 0 }
    }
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
    cfg: Config,
    goal: Vec2,
    grid: LocalGrid<W, H>,
    solver: Solver<W, H>,
    masks: Masks<H>,
    scan: Scan,
    planner: Planner,
    memory: PathMemory,
    route: Route,
    route_index: usize,
    improve_report: ImproveReport,
    view: Option<PlanView>,
    mode: Mode,
    status: Status,
    follow: Follow,
    after_too_close: bool,
    next_due_us: Option<u64>,
    last_now_us: Option<u64>,
    next_group: usize,
    fired: Option<(usize, Pose, u64)>,
    wheels: (f32, f32),
    last_recorded: Option<Vec2>,
    record_warned: bool,
    stats: LoopStats,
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
            next_due_us: None,
            last_now_us: None,
            next_group: 0,
            fired: None,
            wheels: (0.0, 0.0),
            last_recorded: None,
            record_warned: false,
            stats: LoopStats::new(),
        }
    }

    /// A loop for `cfg` heading for `goal`, starting its first attempt.
    ///
    /// # Errors
    /// [`Error::Config`] naming the bad field; [`Error::Grid`] if the goal is not finite.
    pub fn new(cfg: Config, goal: Vec2) -> Result<Self, Error> {
        const { assert!(W <= 64, "fix: ControlLoop's planner masks hold at most 64 grid columns") };
        cfg.validate()?;
        if !(goal.x.is_finite() && goal.y.is_finite()) {
            return Err(Error::Grid(crate::grid::GridError::OutOfGrid));
        }
        let mut memory = PathMemory::new();
        memory.begin_attempt()?;
        Ok(Self {
            cfg,
            goal,
            grid: LocalGrid::new(cfg.cell_m)?,
            solver: Solver::new(),
            masks: Masks::new(),
            scan: Scan::new(&cfg),
            planner: Planner::new(),
            memory,
            route: Route::new(),
            route_index: 0,
            improve_report: ImproveReport::default(),
            view: None,
            mode: Mode::Sweep { since_us: 0 },
            status: Status::Running,
            follow: Follow::new(),
            after_too_close: false,
            next_due_us: None,
            last_now_us: None,
            next_group: 0,
            fired: None,
            wheels: (0.0, 0.0),
            last_recorded: None,
            record_warned: false,
            stats: LoopStats::default(),
        })
    }

    /// Re-initialises in place (for a loop living in a static): new `cfg` and `goal`, all
    /// memory and counters cleared, first attempt started.
    ///
    /// # Errors
    /// As [`ControlLoop::new`]; on error the loop is unchanged.
    pub fn reset(&mut self, cfg: Config, goal: Vec2) -> Result<(), Error> {
        cfg.validate()?;
        if !(goal.x.is_finite() && goal.y.is_finite()) {
            return Err(Error::Grid(crate::grid::GridError::OutOfGrid));
        }
        // In place: a new grid would be a temporary of the grid's size on the stack.
        self.grid.set_cell_m(cfg.cell_m, Vec2::zeros())?;
        self.solver.reset();
        self.cfg = cfg;
        self.goal = goal;
        self.masks = Masks::new();
        self.scan = Scan::new(&cfg);
        self.planner.reset();
        self.memory.clear();
        self.memory.begin_attempt()?;
        self.route.clear();
        self.improve_report = ImproveReport::new();
        self.stats = LoopStats::new();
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
    }

    /// After an attempt (normally [`Status::Reached`]), with the robot back at its start:
    /// builds the next attempt's route from the shortest stored attempt that reached the goal
    /// (§2.3)
    /// and starts that attempt. Without such an attempt the route is empty (the goal alone).
    ///
    /// # Errors
    /// [`Error::Busy`] while an attempt is still running; [`Error::PathFull`] if the path
    /// memory cannot open another attempt.
    pub fn begin_attempt(&mut self, now_us: u64) -> Result<(), Error> {
        if self.status == Status::Running {
            return Err(Error::Busy);
        }
        self.route.clear();
        self.improve_report = ImproveReport::default();
        // The agent learns from its best attempt so far: the shortest that reached the goal.
        let best = (0..self.memory.attempts())
            .filter(|&i| self.memory.reached(i))
            .min_by(|&a, &b| self.memory.path_length_m(a).total_cmp(&self.memory.path_length_m(b)));
        if let Some(i) = best {
            let path = self.memory.attempt(i).unwrap_or(&[]);
            self.improve_report = improve::improve(path, self.goal, &self.cfg, &mut self.route);
        }
        self.memory.begin_attempt()?;
        self.restart(Some(now_us));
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
        let overrun = self.schedule(now_us);
        let dt_s = self.elapsed_s(now_us);
        self.stats.cycles = self.stats.cycles.saturating_add(1);
        let mut report = StepReport {
            phase: Phase::Sense,
            sweeps: 0,
            status: self.status,
            overrun,
            event: Event::None,
            cycle: self.stats.cycles,
            left_mps: 0.0,
            right_mps: 0.0,
        };

        prof.enter(Phase::Sense);
        let pose = hw.pose.pose();
        self.sense(now_us, pose, &mut hw.ranger);
        if self.status != Status::Running {
            prof.enter(Phase::Idle);
            self.wheels = (0.0, 0.0);
            let stopped = hw.drive.stop();
            report.phase = Phase::Idle;
            return stopped.map(|()| report);
        }
        self.record(pose);

        // Step 3's note: the too-close stop, while driving forward.
        if self.mode == Mode::Follow && self.moving_forward() {
            let since =
                now_us.saturating_sub(2 * self.cfg.period_us() * self.scan_groups(hw) as u64);
            let radius = self.cfg.too_close_factor * self.cfg.robot_radius_m;
            let body = self.cfg.robot_radius_m + 0.5 * self.cfg.clearance_margin_m;
            let ahead =
                self.view.as_ref().and_then(|v| v.points.get(self.follow.index..)).unwrap_or(&[]);
            if self.scan.threat(pose, ahead, radius, body, since) {
                log::warn!(
                    "too close at ({:.2}, {:.2}): stop, q_p = here, sense again",
                    pose.position.x,
                    pose.position.y
                );
                self.wheels = (0.0, 0.0);
                self.drive_result(hw.drive.stop())?;
                self.stats.too_close_stops = self.stats.too_close_stops.saturating_add(1);
                // That segment led into something: its q_p is not to be tried again soon.
                if let Some(v) = self.view.as_ref() {
                    self.planner.penalise(v.target, &self.cfg);
                }
                self.after_too_close = true;
                self.mode = Mode::Plan;
                report.event = Event::TooClose;
            }
        }

        let mut budget = self.cfg.max_sweeps_per_cycle;
        let mut target = (0.0f32, 0.0f32);
        for _ in 0..MAX_TRANSITIONS {
            match self.mode {
                Mode::Done => break,
                Mode::Sweep { since_us } => {
                    if self.scan.is_fresh_since(since_us) {
                        self.mode = Mode::Plan;
                    } else {
                        break;
                    }
                }
                Mode::Plan => {
                    // At most the whole budget: a set-up always fits in a fresh cycle.
                    let cost = SETUP_COST_SWEEPS.min(self.cfg.max_sweeps_per_cycle);
                    if budget < cost {
                        break;
                    }
                    prof.enter(Phase::Solve);
                    report.phase = Phase::Solve;
                    budget -= cost;
                    let event = self.setup_plan(pose);
                    report.note(event);
                }
                Mode::Solve { start } => {
                    prof.enter(Phase::Solve);
                    report.phase = Phase::Solve;
                    let done = self.view.as_ref().map_or(0, |v| v.sweeps);
                    let n = budget.min(self.cfg.max_sweeps_per_plan.saturating_sub(done));
                    if n == 0 {
                        if budget == 0 {
                            break;
                        }
                        self.stats.unconverged = self.stats.unconverged.saturating_add(1);
                        self.mode = Mode::Trace;
                        continue;
                    }
                    let mut scfg = self.cfg.solver;
                    scfg.max_sweeps = n;
                    match self.solver.solve(&mut self.grid, &scfg, start) {
                        Ok(r) => {
                            let used = r.sweeps.min(n);
                            budget -= used;
                            report.sweeps += used;
                            if let Some(v) = self.view.as_mut() {
                                v.sweeps += used;
                                v.converged = r.converged;
                                v.residual = r.residual;
                            }
                            if r.converged {
                                self.mode = Mode::Trace;
                            } else {
                                self.mode = Mode::Solve { start: Start::Warm };
                                if budget == 0 {
                                    break;
                                }
                            }
                        }
                        Err(e) => {
                            log::warn!("solver refused the plan ({e}); planning again");
                            self.fail_plan();
                        }
                    }
                }
                Mode::Trace => {
                    if budget < TRACE_COST_SWEEPS {
                        break;
                    }
                    prof.enter(Phase::Trace);
                    report.phase = Phase::Trace;
                    budget -= TRACE_COST_SWEEPS;
                    if self.trace() {
                        report.note(Event::SegmentStarted);
                    }
                }
                Mode::Follow => {
                    prof.enter(Phase::Follow);
                    report.phase = Phase::Follow;
                    let (cmd, event) = self.follow(pose);
                    target = cmd;
                    report.note(event);
                    break;
                }
                Mode::Rotate { heading_rad, cycles } => {
                    prof.enter(Phase::Follow);
                    report.phase = Phase::Follow;
                    let e = wrap_angle(heading_rad - pose.heading_rad);
                    if e.abs() < 0.05 || cycles >= ROTATE_MAX_CYCLES {
                        self.mode = Mode::Sweep { since_us: now_us };
                        break;
                    }
                    let max_w = self.cfg.max_turn_rate_rps;
                    let w = within(TURN_GAIN * e, -max_w, max_w);
                    target = self.wheel_speeds(0.0, w);
                    self.mode = Mode::Rotate { heading_rad, cycles: cycles + 1 };
                    break;
                }
            }
        }
        if matches!(report.event, Event::Reached | Event::Unreachable) {
            self.wheels = (0.0, 0.0);
            self.drive_result(hw.drive.stop())?;
        } else {
            let limited = self.limit(target, dt_s);
            self.wheels = limited;
            self.drive_result(hw.drive.set_wheel_speeds(limited.0, limited.1))?;
        }
        report.left_mps = self.wheels.0;
        report.right_mps = self.wheels.1;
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

    /// The last plan's reachability masks (reach, interior, band, probe, remembered cells).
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

    /// The planner's state (progress watch, visited set, wall side).
    pub fn planner(&self) -> &Planner {
        &self.planner
    }

    /// Counters over the loop's life.
    pub fn stats(&self) -> &LoopStats {
        &self.stats
    }

    /// Advances the schedule: true if this call is an overrun (re-anchored).
    fn schedule(&mut self, now_us: u64) -> bool {
        let period = self.cfg.period_us();
        match self.next_due_us {
            None => {
                self.next_due_us = Some(now_us.saturating_add(period));
                false
            }
            Some(due) if now_us > due.saturating_add(period / 2) => {
                self.stats.overruns = self.stats.overruns.saturating_add(1);
                log::warn!("step {} µs late: overrun, schedule re-anchored", now_us - due);
                self.next_due_us = Some(now_us.saturating_add(period));
                true
            }
            Some(due) => {
                self.next_due_us = Some(due.saturating_add(period));
                false
            }
        }
    }

    /// Seconds since the previous step (one period for the first), at most four periods.
    fn elapsed_s(&mut self, now_us: u64) -> f32 {
        let period = self.cfg.period_s();
        let dt = match self.last_now_us {
            Some(last) => now_us.saturating_sub(last) as f32 * 1e-6,
            None => period,
        };
        self.last_now_us = Some(now_us);
        within(dt, 0.0, 4.0 * period)
    }

    fn scan_groups<R: Ranger, D, P>(&self, hw: &Hardware<R, D, P>) -> usize {
        hw.ranger.groups().max(1)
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
            for (k, reading) in (g..n).step_by(groups).zip(buf.iter()) {
                self.scan.update(k, *reading, fired_pose, fired_us);
                self.masks.note_reading(&self.grid, &self.scan, k);
            }
        }
        let g = self.next_group % groups;
        ranger.fire(g);
        self.fired = Some((g, pose, now_us));
        self.next_group = (g + 1) % groups;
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

    fn moving_forward(&self) -> bool {
        0.5 * (self.wheels.0 + self.wheels.1) > MOVING_MPS
    }

    /// The aim of the next plan: the current regional goal, or the goal.
    fn aim(&self) -> (Vec2, f32, bool) {
        match self.route.waypoints.get(self.route_index) {
            Some(w) if self.route_index + 1 < self.route.waypoints.len() => {
                (w.position, self.cfg.waypoint_tolerance_m, false)
            }
            _ => (self.goal, self.cfg.goal_tolerance_m, true),
        }
    }

    /// Sets up the next local problem from `pose` (Steps 1–4); returns what happened.
    fn setup_plan(&mut self, pose: Pose) -> Event {
        let q_s = pose.position;
        let mut event = Event::None;
        self.stats.plans = self.stats.plans.saturating_add(1);
        // Regional goals already passed (bounded by the route's length).
        for _ in 0..self.route.waypoints.len() {
            let (aim, tol, last) = self.aim();
            if last || distance(q_s, aim) > tol {
                break;
            }
            self.pass_waypoint();
            event = Event::WaypointPassed;
        }
        // After a too-close stop the next segment keeps the too-close distance.
        let extra = if self.after_too_close {
            (self.cfg.too_close_factor * self.cfg.robot_radius_m - self.cfg.inflation_m()).max(0.0)
                + 0.5 * self.cfg.cell_m
        } else {
            0.0
        };
        let raster = Planner::prepare_with(
            &mut self.grid,
            &mut self.masks,
            &self.scan,
            &self.cfg,
            q_s,
            extra,
        );
        // A later regional goal already reachable in this view: aim there instead.
        for _ in 0..self.route.waypoints.len() {
            if self.route_index + 1 >= self.route.waypoints.len() {
                break;
            }
            let next = self.route.waypoints.get(self.route_index + 1).map(|w| w.position);
            match next.and_then(|p| self.grid.cell_at(p)) {
                Some(c) if self.masks.is_reachable(c) => {
                    self.pass_waypoint();
                    event = Event::WaypointPassed;
                }
                _ => break,
            }
        }
        let (aim, tol, last) = self.aim();
        if self.returned_to(q_s) {
            self.planner.note_return();
        }
        let mut decision = None;
        if let Some(w) = self.route.waypoints.get(self.route_index).filter(|w| w.corridor) {
            let from = self
                .route_index
                .checked_sub(1)
                .and_then(|i| self.route.waypoints.get(i))
                .map_or(self.route.start, |p| p.position);
            let to = w.position;
            decision = self.planner.decide_corridor(
                &mut self.grid,
                &mut self.masks,
                &self.cfg,
                q_s,
                from,
                to,
                tol,
            );
            if decision.is_none() {
                Planner::prepare_with(
                    &mut self.grid,
                    &mut self.masks,
                    &self.scan,
                    &self.cfg,
                    q_s,
                    extra,
                );
            }
        }
        let decision = match decision {
            Some(d) => d,
            None => {
                self.planner.decide(&self.grid, &self.masks, &self.scan, &self.cfg, q_s, aim, tol)
            }
        };
        match decision {
            Decision::Arrived if last => {
                log::info!("goal reached at ({:.2}, {:.2}) (Step 5)", q_s.x, q_s.y);
                self.finish(Status::Reached);
                Event::Reached
            }
            Decision::Arrived => {
                self.pass_waypoint();
                Event::WaypointPassed
            }
            Decision::Unreachable => {
                log::info!("goal ({:.2}, {:.2}) unreachable", self.goal.x, self.goal.y);
                self.finish(Status::Unreachable);
                Event::Unreachable
            }
            Decision::Rotate(a) => {
                log::info!("no exit in view: turning {:.2} rad to look again", a);
                self.mode =
                    Mode::Rotate { heading_rad: wrap_angle(pose.heading_rad + a), cycles: 0 };
                Event::Rotating
            }
            Decision::Plan(c) => {
                let placed =
                    self.grid.cell_at(q_s).ok_or(crate::grid::GridError::OutOfGrid).and_then(|s| {
                        if s == c.cell {
                            return Err(crate::grid::GridError::Blocked);
                        }
                        self.grid.place_source(s)?;
                        self.grid.place_sink(c.cell)
                    });
                if let Err(e) = placed {
                    log::warn!("cannot place q_s/q_p ({e}); planning again");
                    self.planner.penalise(c.target, &self.cfg);
                    self.mode = Mode::Plan;
                    return event;
                }
                log::info!(
                    "plan {}: {:?} from ({:.2}, {:.2}) to q_p ({:.2}, {:.2}), side {:?}",
                    self.planner.plans(),
                    c.case,
                    q_s.x,
                    q_s.y,
                    c.target.x,
                    c.target.y,
                    c.side
                );
                self.view = Some(PlanView {
                    index: self.planner.plans(),
                    start: q_s,
                    target: c.target,
                    aim,
                    case: c.case,
                    side: c.side,
                    after_too_close: self.after_too_close,
                    points: heapless::Vec::new(),
                    outcome: None,
                    sweeps: 0,
                    converged: false,
                    residual: f32::INFINITY,
                    raster,
                });
                self.after_too_close = false;
                self.mode = Mode::Solve { start: Start::Cold };
                Event::PlanStarted(c.case)
            }
        }
    }

    /// Whether `p` lies within `visit_cell_m` of a point stored earlier in this attempt than
    /// the last `RECENT_PATH_M` of travel: the robot came back here.
    fn returned_to(&self, p: Vec2) -> bool {
        let path = self.memory.current();
        let recent = libm::ceilf(RECENT_PATH_M / self.cfg.path_spacing_m);
        let recent = if recent.is_finite() { recent as usize } else { path.len() };
        let older = path.len().saturating_sub(recent);
        path.iter().take(older).any(|q| distance(q.position, p) < self.cfg.visit_cell_m)
    }

    /// Moves on to the next regional goal.
    fn pass_waypoint(&mut self) {
        if self.route_index < self.route.waypoints.len() {
            self.route_index += 1;
            self.planner.reset_progress();
            log::info!("regional goal {} passed", self.route_index);
        }
        self.mode = Mode::Plan;
    }

    /// Ends the attempt with `status`.
    fn finish(&mut self, status: Status) {
        self.status = status;
        self.mode = Mode::Done;
        self.memory.end_attempt(status == Status::Reached);
    }

    /// A plan that cannot be driven: penalise its q_p and plan again.
    fn fail_plan(&mut self) {
        if let Some(v) = self.view.as_ref() {
            self.planner.penalise(v.target, &self.cfg);
        }
        self.mode = Mode::Plan;
    }

    /// Traces the solved field; true if a segment is ready to follow.
    fn trace(&mut self) -> bool {
        let Some(view) = self.view.as_mut() else {
            self.mode = Mode::Plan;
            return false;
        };
        // Start on the direct streamline (see `streamline_exit`), unless the sink is nearer.
        let exit = crate::planner::streamline_exit(&self.grid, view.start)
            .filter(|p| distance(*p, view.target) < distance(view.start, view.target));
        let from = exit.unwrap_or(view.start);
        match field::trace::<W, H, STREAMLINE_POINTS>(
            &self.grid,
            from,
            view.target,
            &self.cfg.trace,
        ) {
            Ok(line) => {
                view.points.clear();
                if exit.is_some() {
                    let _ = view.points.push(view.start);
                }
                for p in &line.points {
                    if view.points.push(*p).is_err() {
                        break;
                    }
                }
                view.outcome = Some(line.outcome);
                let length: f32 = view
                    .points
                    .windows(2)
                    .map(|w| match w {
                        [a, b] => distance(*a, *b),
                        _ => 0.0,
                    })
                    .sum();
                let wanted = 0.5 * self.cfg.min_segment_m.min(distance(view.start, view.target));
                if view.points.len() < 2 || length < wanted {
                    log::warn!(
                        "plan {}: streamline {:?} after {:.2} m; planning again",
                        view.index,
                        line.outcome,
                        length
                    );
                    self.fail_plan();
                    return false;
                }
                if line.outcome != TraceOutcome::Arrived {
                    log::info!(
                        "plan {}: streamline {:?}, following its {:.2} m",
                        view.index,
                        line.outcome,
                        length
                    );
                }
                self.stats.segments = self.stats.segments.saturating_add(1);
                self.follow = Follow::new();
                self.mode = Mode::Follow;
                true
            }
            Err(e) => {
                log::warn!("trace refused ({e}); planning again");
                self.fail_plan();
                false
            }
        }
    }

    /// One cycle of pure pursuit on the segment: wheel speed targets and any event.
    fn follow(&mut self, pose: Pose) -> ((f32, f32), Event) {
        let p = pose.position;
        // Step 5 as soon as the goal is within tolerance.
        if distance(p, self.goal) <= self.cfg.goal_tolerance_m && self.aim().2 {
            log::info!("goal reached at ({:.2}, {:.2}) (Step 5)", p.x, p.y);
            self.finish(Status::Reached);
            return ((0.0, 0.0), Event::Reached);
        }
        let Some(view) = self.view.as_ref() else {
            self.mode = Mode::Plan;
            return ((0.0, 0.0), Event::SegmentDone);
        };
        let pts = view.points.as_slice();
        let last = pts.len().saturating_sub(1);
        // Closest point, searching a window ahead.
        let from = self.follow.index.min(last);
        let mut best = (from, f32::INFINITY);
        for (i, q) in pts.iter().enumerate().skip(from).take(FOLLOW_WINDOW) {
            let d = distance(*q, p);
            if d < best.1 {
                best = (i, d);
            }
        }
        self.follow.index = best.0;
        self.follow.cycles += 1;
        let end = pts.get(last).copied().unwrap_or(view.target);
        let remaining: f32 = distance(p, pts.get(best.0).copied().unwrap_or(end))
            + pts
                .get(best.0..)
                .unwrap_or(&[])
                .windows(2)
                .map(|w| match w {
                    [a, b] => distance(*a, *b),
                    _ => 0.0,
                })
                .sum::<f32>();
        let arrive = self.cfg.trace.arrive_m.max(0.5 * self.cfg.cell_m);
        if distance(p, end) <= arrive {
            log::info!("segment {} done at ({:.2}, {:.2})", view.index, p.x, p.y);
            self.mode = Mode::Plan;
            return ((0.0, 0.0), Event::SegmentDone);
        }
        if remaining < self.follow.best_remaining_m - 0.01 {
            self.follow.best_remaining_m = remaining;
            self.follow.stale = 0;
        } else {
            self.follow.stale += 1;
        }
        if self.follow.stale >= STALE_CYCLES || self.follow.cycles >= self.cfg.max_follow_cycles {
            log::warn!("segment {} given up ({:.2} m short)", view.index, remaining);
            let target = view.target;
            self.planner.penalise(target, &self.cfg);
            self.mode = Mode::Plan;
            return ((0.0, 0.0), Event::SegmentDone);
        }
        // Lookahead point along the streamline, nearer when obstacles are near (so the
        // pursuit cuts no corner into them).
        let clearance = self.scan.nearest_echo_m(p) - self.cfg.robot_radius_m;
        let lookahead =
            self.cfg.lookahead_m * within(clearance / self.cfg.slow_clearance_m, 0.4, 1.0);
        let look =
            pts.iter().skip(best.0).find(|q| distance(**q, p) >= lookahead).copied().unwrap_or(end);
        let to_look = look - p;
        let e = wrap_angle(angle_of(to_look) - pose.heading_rad);
        let max_w = self.cfg.max_turn_rate_rps;
        if e.abs() > self.cfg.turn_in_place_rad {
            let w = within(TURN_GAIN * e, -max_w, max_w);
            return (self.wheel_speeds(0.0, w), Event::None);
        }
        let ld = crate::geometry::norm(to_look).max(0.05);
        let curvature = 2.0 * libm::sinf(e) / ld;
        // Slow down to stop at q_p, near obstacles, and with a heading error.
        let v_end = libm::sqrtf(2.0 * 0.5 * self.cfg.max_accel_mps2 * remaining);
        let v_obstacle =
            self.cfg.max_speed_mps * within(clearance / self.cfg.slow_clearance_m, 0.3, 1.0);
        let v_heading = self.cfg.max_speed_mps * libm::cosf(e).max(0.0);
        let mut v = self.cfg.max_speed_mps.min(v_end).min(v_obstacle).min(v_heading).max(CREEP_MPS);
        let mut w = v * curvature;
        if w.abs() > max_w {
            w = within(w, -max_w, max_w);
            v = (w / curvature).abs().min(v);
        }
        (self.wheel_speeds(v, w), Event::None)
    }

    /// Wheel speeds for (v, ω), scaled down together to the wheel limit.
    fn wheel_speeds(&self, v_mps: f32, w_rps: f32) -> (f32, f32) {
        let half = 0.5 * w_rps * self.cfg.wheel_base_m;
        let (l, r) = (v_mps - half, v_mps + half);
        let top = l.abs().max(r.abs());
        let max = self.cfg.max_wheel_speed_mps;
        if top > max && top > 0.0 { (l * max / top, r * max / top) } else { (l, r) }
    }

    /// Limits each wheel's change to `max_accel_mps2 · dt`.
    fn limit(&self, target: (f32, f32), dt_s: f32) -> (f32, f32) {
        let step = self.cfg.max_accel_mps2 * dt_s;
        let approach = |from: f32, to: f32| {
            let to = if to.is_finite() { to } else { 0.0 };
            from + within(to - from, -step, step)
        };
        (approach(self.wheels.0, target.0), approach(self.wheels.1, target.1))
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

/// The SRF08 ring as a [`Ranger`]: bus faults and unready transducers read `Invalid`.
impl<I2C: embedded_hal::i2c::I2c, const N: usize> Ranger for SonarRing<I2C, N> {
    fn groups(&self) -> usize {
        SonarRing::groups(self)
    }

    fn fire(&mut self, group: usize) {
        if self.start_group(group).is_err() {
            log::warn!("sonar: cannot fire group {group}");
        }
    }

    fn collect(&mut self, group: usize, out: &mut [Reading]) {
        out.fill(Reading::Invalid);
        let Ok(readings) = self.collect_group(group) else { return };
        for (slot, k) in out.iter_mut().zip(self.group_members(group)) {
            *slot = readings.get(k).flatten().unwrap_or(Reading::Invalid);
        }
    }
}

/// Differential-drive motors as a [`Drive`]: wheel speeds in m/s become fractions of
/// `max_wheel_speed_mps`, clamped to [-1, 1].
#[derive(Debug)]
pub struct MotorDrive<L, R> {
    motors: DiffDriveMotors<L, R>,
    max_wheel_speed_mps: f32,
}

impl<L: MotorChannel, R: MotorChannel> MotorDrive<L, R> {
    /// Wraps `motors` whose full drive moves a wheel at `max_wheel_speed_mps`.
    pub fn new(motors: DiffDriveMotors<L, R>, max_wheel_speed_mps: f32) -> Self {
        Self { motors, max_wheel_speed_mps }
    }

    /// Gives the motors back.
    pub fn release(self) -> DiffDriveMotors<L, R> {
        self.motors
    }

    fn fraction(&self, mps: f32) -> f32 {
        let f = mps / self.max_wheel_speed_mps;
        if f.is_finite() { within(f, -1.0, 1.0) } else { 0.0 }
    }
}

/// A motor fault keeps which wheel and part failed, with the HAL's error kind.
impl<L: MotorChannel, R: MotorChannel> Drive for MotorDrive<L, R>
where
    MotorErrorKind: From<L::Error> + From<R::Error>,
{
    fn set_wheel_speeds(&mut self, left_mps: f32, right_mps: f32) -> Result<(), Error> {
        let (l, r) = (self.fraction(left_mps), self.fraction(right_mps));
        Ok(self.motors.set_wheels(l, r)?)
    }

    fn stop(&mut self) -> Result<(), Error> {
        Ok(self.motors.stop()?)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::geometry::Pose;
    use crate::sensing::tests::{Seg, boxed, sonar};
    use std::vec::Vec;

    /// A tiny kinematic world: a disk robot, wall segments, sonar by ray casting.
    struct World {
        cfg: Config,
        walls: Vec<Seg>,
        pose: Pose,
        wheels: (f32, f32),
        pending: Option<(usize, Pose)>,
        collisions: u32,
        min_clearance: f32,
        fail_drive: bool,
    }

    struct Sonar<'a>(&'a core::cell::RefCell<World>);
    struct Wheels<'a>(&'a core::cell::RefCell<World>);
    struct Odometry<'a>(&'a core::cell::RefCell<World>);

    impl Ranger for Sonar<'_> {
        fn groups(&self) -> usize {
            self.0.borrow().cfg.sonar_groups
        }
        fn fire(&mut self, group: usize) {
            let mut w = self.0.borrow_mut();
            w.pending = Some((group, w.pose));
        }
        fn collect(&mut self, group: usize, out: &mut [Reading]) {
            let w = self.0.borrow();
            let Some((g, pose)) = w.pending else { return };
            assert_eq!(g, group);
            let n = w.cfg.sonar_count;
            for (slot, k) in out.iter_mut().zip((group..n).step_by(w.cfg.sonar_groups)) {
                *slot = sonar(&w.cfg, pose, k, &w.walls);
            }
        }
    }

    impl Drive for Wheels<'_> {
        fn set_wheel_speeds(&mut self, l: f32, r: f32) -> Result<(), Error> {
            let mut w = self.0.borrow_mut();
            if w.fail_drive {
                return Err(Error::Drive(crate::drivers::motor::DiffDriveErrorKind::InvalidSpeed));
            }
            let max = w.cfg.max_wheel_speed_mps + 1e-4;
            assert!(l.abs() <= max && r.abs() <= max, "wheel speed {l} {r}");
            w.wheels = (l, r);
            Ok(())
        }
        fn stop(&mut self) -> Result<(), Error> {
            self.0.borrow_mut().wheels = (0.0, 0.0);
            Ok(())
        }
    }

    impl PoseSource for Odometry<'_> {
        fn pose(&mut self) -> Pose {
            self.0.borrow().pose
        }
    }

    fn seg_distance(p: Vec2, s: &Seg) -> f32 {
        crate::geometry::point_segment_distance(p, s.0, s.1)
    }

    impl World {
        fn new(cfg: Config, walls: Vec<Seg>, pose: Pose) -> Self {
            Self {
                cfg,
                walls,
                pose,
                wheels: (0.0, 0.0),
                pending: None,
                collisions: 0,
                min_clearance: f32::INFINITY,
                fail_drive: false,
            }
        }

        /// Integrates the wheel speeds for `dt` seconds in small steps.
        fn advance(&mut self, dt: f32) {
            let sub = 10;
            let h = dt / sub as f32;
            for _ in 0..sub {
                let v = 0.5 * (self.wheels.0 + self.wheels.1);
                let w = (self.wheels.1 - self.wheels.0) / self.cfg.wheel_base_m;
                let th = self.pose.heading_rad + 0.5 * w * h;
                self.pose.position += Vec2::new(libm::cosf(th), libm::sinf(th)) * v * h;
                self.pose.heading_rad = wrap_angle(self.pose.heading_rad + w * h);
                let c = self
                    .walls
                    .iter()
                    .map(|s| seg_distance(self.pose.position, s))
                    .fold(f32::INFINITY, f32::min)
                    - self.cfg.robot_radius_m;
                self.min_clearance = self.min_clearance.min(c);
                if c < 0.0 {
                    self.collisions += 1;
                }
            }
        }
    }

    struct Run {
        status: Status,
        cycles: u32,
        max_sweeps: u32,
        collisions: u32,
        min_clearance: f32,
        path_m: f32,
        too_close: u32,
        cases: Vec<PlanCase>,
    }

    /// Runs the loop in `world` until the attempt ends or `max_cycles` pass.
    fn run(
        lp: &mut ControlLoop,
        world: &core::cell::RefCell<World>,
        t0: u64,
        max_cycles: u32,
    ) -> Run {
        let period = lp.config().period_us();
        let mut hw = Hardware { ranger: Sonar(world), drive: Wheels(world), pose: Odometry(world) };
        let mut out = Run {
            status: Status::Running,
            cycles: 0,
            max_sweeps: 0,
            collisions: 0,
            min_clearance: 0.0,
            path_m: 0.0,
            too_close: 0,
            cases: Vec::new(),
        };
        let mut last = world.borrow().pose.position;
        for i in 0..max_cycles {
            let r = lp.step(t0 + u64::from(i) * period, &mut hw).unwrap();
            out.cycles += 1;
            out.max_sweeps = out.max_sweeps.max(r.sweeps);
            assert!(!r.overrun);
            if let Event::PlanStarted(c) = r.event {
                out.cases.push(c);
            }
            if let (Event::SegmentStarted, Ok(n)) = (r.event, std::env::var("EHPF_DUMP")) {
                if lp
                    .last_plan()
                    .is_some_and(|v| n.split(',').any(|x| x == std::format!("{}", v.index)))
                {
                    dump(lp);
                }
            }
            if std::env::var("EHPF_TRACE").is_ok() && r.event != Event::None {
                let v = lp.last_plan();
                let len: f32 =
                    v.map_or(0.0, |v| v.points.windows(2).map(|w| distance(w[0], w[1])).sum());
                std::println!(
                    "{i} {:?} np={} len {len:.2} pose {:?} plan {:?}",
                    r.event,
                    lp.planner.plans_without_progress(),
                    world.borrow().pose,
                    v.map(|v| (
                        v.index,
                        v.case,
                        v.start,
                        v.target,
                        v.sweeps,
                        v.converged,
                        v.residual,
                        v.outcome,
                        v.points.len()
                    ))
                );
            }
            if r.event == Event::TooClose {
                out.too_close += 1;
            }
            let before = world.borrow().collisions;
            world.borrow_mut().advance(lp.config().period_s());
            if before == 0 && world.borrow().collisions > 0 && std::env::var("EHPF_TRACE").is_ok() {
                std::println!(
                    "FIRST COLLISION at cycle {i}, pose {:?}, wheels {:?}",
                    world.borrow().pose,
                    world.borrow().wheels
                );
                dump(lp);
            }
            let p = world.borrow().pose.position;
            out.path_m += distance(p, last);
            last = p;
            if r.status != Status::Running {
                out.status = r.status;
                break;
            }
        }
        let w = world.borrow();
        out.collisions = w.collisions;
        out.min_clearance = w.min_clearance;
        out
    }

    /// Prints the last plan's grid: S q_s, Q q_p, B band, i interior, r reachable, . free,
    /// + inflated, # obstacle, blank unknown.
    fn dump(lp: &ControlLoop) {
        use crate::grid::CellKind;
        let (g, m) = (&lp.grid, &lp.masks);
        let v = lp.last_plan().unwrap();
        std::println!("plan {} {:?} {:?} -> {:?}", v.index, v.case, v.start, v.target);
        for row in (0..64).rev() {
            let mut line = std::string::String::new();
            for col in 0..64 {
                let c = g.cell(col, row).unwrap();
                line.push(if Some(c) == g.cell_at(v.start) {
                    'S'
                } else if v.points.iter().any(|p| g.cell_at(*p) == Some(c)) {
                    '*'
                } else if Some(c) == g.cell_at(v.start) {
                    'S'
                } else if Some(c) == g.cell_at(v.target) {
                    'Q'
                } else if m.is_band(c) {
                    'B'
                } else if m.is_probe(c) {
                    'P'
                } else if m.is_interior(c) {
                    'i'
                } else if m.is_reachable(c) {
                    'r'
                } else {
                    match g.kind(c) {
                        CellKind::Free => '.',
                        CellKind::Obstacle if m.is_sensed(c) => '+',
                        CellKind::Obstacle => '#',
                        CellKind::Unknown => ' ',
                        CellKind::Fixed => 'F',
                    }
                });
            }
            std::println!("{line}");
        }
    }

    fn room(w: f32, h: f32) -> Vec<Seg> {
        boxed(Vec2::new(0.0, 0.0), Vec2::new(w, h))
    }

    /// The four sides of a rectangle from `corner`, `length` along `heading_deg`, `width` to
    /// its left (the scenario files' convention).
    fn rect(corner: (f32, f32), length: f32, width: f32, heading_deg: f32) -> Vec<Seg> {
        let h = heading_deg.to_radians();
        let u = Vec2::new(libm::cosf(h), libm::sinf(h));
        let n = Vec2::new(-u.y, u.x);
        let a = Vec2::new(corner.0, corner.1);
        let (b, c, d) = (a + u * length, a + u * length + n * width, a + n * width);
        std::vec![Seg(a, b), Seg(b, c), Seg(c, d), Seg(d, a)]
    }

    /// The issue's scenarios, as in `scenarios/*.toml`: (name, size, rects, start, goal).
    #[allow(clippy::type_complexity)]
    fn scenario(name: &str) -> (Vec<Seg>, Pose, Vec2) {
        let mut walls;
        let (start, goal);
        match name {
            "paper" => {
                walls = room(12.0, 12.0);
                walls.extend(rect((4.0, 7.0), 6.0, 0.5, 0.0));
                start = Pose::new(10.0, 11.0, 0.0);
                goal = Vec2::new(2.0, 2.0);
            }
            "long-wall" => {
                walls = room(16.0, 10.0);
                walls.extend(rect((2.0, 5.0), 11.0, 0.3, 0.0));
                start = Pose::new(8.0, 2.0, core::f32::consts::FRAC_PI_2);
                goal = Vec2::new(8.0, 8.5);
            }
            "u-trap" => {
                walls = room(14.0, 10.0);
                walls.extend(rect((5.0, 6.5), 4.0, 0.3, 0.0));
                walls.extend(rect((5.0, 3.2), 4.0, 0.3, 0.0));
                walls.extend(rect((9.3, 3.2), 3.6, 0.3, 90.0));
                start = Pose::new(2.0, 5.0, 0.0);
                goal = Vec2::new(12.0, 5.0);
            }
            "narrow-passage" => {
                walls = room(10.0, 10.0);
                walls.extend(rect((0.0, 5.0), 4.6, 0.3, 0.0));
                walls.extend(rect((5.4, 5.0), 4.6, 0.3, 0.0));
                start = Pose::new(3.0, 2.0, core::f32::consts::FRAC_PI_2);
                goal = Vec2::new(6.5, 8.5);
            }
            "enclosed-goal" => {
                walls = room(10.0, 10.0);
                walls.extend(rect((6.0, 6.0), 3.0, 0.2, 0.0));
                walls.extend(rect((9.0, 6.0), 3.0, 0.2, 90.0));
                walls.extend(rect((9.0, 9.0), 3.0, 0.2, 180.0));
                walls.extend(rect((6.0, 9.0), 3.0, 0.2, -90.0));
                start = Pose::new(2.0, 2.0, 0.0);
                goal = Vec2::new(7.5, 7.5);
            }
            "branch-corridor" => {
                walls = room(14.0, 12.0);
                walls.extend(rect((5.9, 0.0), 0.3, 9.3, 0.0));
                walls.extend(rect((7.8, 0.0), 0.3, 4.0, 0.0));
                walls.extend(rect((7.8, 5.6), 0.3, 3.7, 0.0));
                walls.extend(rect((5.9, 9.0), 2.2, 0.3, 0.0));
                start = Pose::new(7.0, 1.0, core::f32::consts::FRAC_PI_2);
                goal = Vec2::new(7.0, 11.0);
            }
            "cluttered-room" => {
                walls = room(12.0, 12.0);
                walls.extend(rect((2.5, 2.0), 2.0, 0.6, 0.0));
                walls.extend(rect((6.0, 1.0), 2.5, 0.5, 90.0));
                walls.extend(rect((1.5, 5.0), 3.0, 0.5, 30.0));
                walls.extend(rect((4.8, 4.8), 1.5, 1.5, 0.0));
                walls.extend(rect((9.5, 7.0), 2.0, 0.5, 90.0));
                walls.extend(rect((1.5, 9.0), 2.5, 0.4, -20.0));
                walls.extend(rect((7.8, 10.0), 1.8, 0.4, 0.0));
                let tri = [(7.5, 4.2), (9.5, 3.8), (8.6, 5.8)];
                let col = [(6.0, 8.0), (7.0, 7.8), (7.5, 8.6), (6.8, 9.4), (6.0, 9.1)];
                for poly in [&tri[..], &col[..]] {
                    for (i, a) in poly.iter().enumerate() {
                        let b = poly[(i + 1) % poly.len()];
                        walls.push(Seg(Vec2::new(a.0, a.1), Vec2::new(b.0, b.1)));
                    }
                }
                start = Pose::new(1.0, 1.0, core::f32::consts::FRAC_PI_4);
                goal = Vec2::new(11.0, 11.0);
            }
            other => panic!("no scenario {other}"),
        }
        (walls, start, goal)
    }

    /// Config::default() with EHPF_CFG="field=value,..." overrides (f32 and u32 fields).
    fn env_config() -> Config {
        let mut c = Config::default();
        for kv in std::env::var("EHPF_CFG").unwrap_or_default().split(',').filter(|s| !s.is_empty())
        {
            let (k, v) = kv.split_once('=').unwrap();
            let f: f32 = v.parse().unwrap();
            match k {
                "visit_cell_m" => c.visit_cell_m = f,
                "visit_penalty_m" => c.visit_penalty_m = f,
                "no_progress_plans" => c.no_progress_plans = f as u32,
                "give_up_plans" => c.give_up_plans = f as u32,
                "clearance_margin_m" => c.clearance_margin_m = f,
                "wall_half_angle_deg" => c.wall_half_angle_rad = f.to_radians(),
                "lookahead_m" => c.lookahead_m = f,
                "min_segment_m" => c.min_segment_m = f,
                "progress_m" => c.progress_m = f,
                "wall_step_m" => c.wall_step_m = f,
                "los_to_obstacle_m" => c.los_to_obstacle_m = f,
                "dead_end_radius_m" => c.dead_end_radius_m = f,
                other => panic!("unknown EHPF_CFG field {other}"),
            }
        }
        c
    }

    /// EHPF_SWEEP=name,...: each scenario from EHPF_VARIANTS (default 6) perturbed starts,
    /// summarised: how many ended as expected, mean path and time.
    #[test]
    #[ignore = "tuning tool: EHPF_SWEEP=paper,u-trap cargo test -- --ignored --nocapture"]
    fn scenario_sweep_from_env() {
        let Ok(names) = std::env::var("EHPF_SWEEP") else { return };
        let n: u32 = std::env::var("EHPF_VARIANTS").ok().and_then(|a| a.parse().ok()).unwrap_or(6);
        let mut total_ok = 0;
        for name in names.split(',') {
            let cfg = env_config();
            let (mut ok, mut path, mut time, mut coll) = (0, 0.0, 0.0, 0);
            let mut statuses = Vec::new();
            for v in 0..n {
                let (walls, mut start, goal) = scenario(name);
                start.position += Vec2::new(0.07 * v as f32 - 0.2, 0.05 * (v % 3) as f32 - 0.05);
                start.heading_rad = wrap_angle(start.heading_rad + 0.7 * v as f32);
                let world = core::cell::RefCell::new(World::new(cfg, walls, start));
                let mut lp = ControlLoop::<64, 64>::new(cfg, goal).unwrap();
                let r = run(&mut lp, &world, 0, 6000);
                let want =
                    if name == "enclosed-goal" { Status::Unreachable } else { Status::Reached };
                if r.status == want {
                    ok += 1;
                }
                statuses.push((r.status, r.collisions));
                if r.collisions > 0 {
                    std::println!(
                        "COLLISION {name} variant {v}: {} (min clearance {:.3})",
                        r.collisions,
                        r.min_clearance
                    );
                }
                path += r.path_m;
                time += r.cycles as f32 * cfg.period_s();
                coll += r.collisions;
            }
            total_ok += ok;
            std::println!(
                "SWEEP {name:16} ok {ok}/{n}  mean path {:6.1} m  mean time {:6.1} s  collisions {coll}  {statuses:?}",
                path / n as f32,
                time / n as f32
            );
        }
        std::println!("SWEEP total ok {total_ok}");
    }

    /// Runs every scenario named in EHPF_SCENARIOS (comma-separated) and prints its outcome.
    #[test]
    #[ignore = "tuning tool: EHPF_SCENARIOS=paper,u-trap cargo test -- --ignored --nocapture"]
    fn scenarios_from_env() {
        let Ok(names) = std::env::var("EHPF_SCENARIOS") else { return };
        for name in names.split(',') {
            let cfg = env_config();
            let (walls, mut start, goal) = scenario(name);
            if let Some(v) = std::env::var("EHPF_VARIANT").ok().and_then(|v| v.parse::<u32>().ok())
            {
                start.position += Vec2::new(0.07 * v as f32 - 0.2, 0.05 * (v % 3) as f32 - 0.05);
                start.heading_rad = wrap_angle(start.heading_rad + 0.7 * v as f32);
            }
            let world = core::cell::RefCell::new(World::new(cfg, walls, start));
            let mut lp = ControlLoop::<64, 64>::new(cfg, goal).unwrap();
            let attempts: u32 =
                std::env::var("EHPF_ATTEMPTS").ok().and_then(|a| a.parse().ok()).unwrap_or(1);
            for a in 0..attempts {
                if a > 0 {
                    lp.begin_attempt(0).unwrap();
                    let mut w = world.borrow_mut();
                    w.pose = start;
                    w.wheels = (0.0, 0.0);
                    w.collisions = 0;
                    w.min_clearance = f32::INFINITY;
                }
                let r = run(&mut lp, &world, u64::from(a) * 1_000_000_000, 6000);
                std::println!(
                    "{name} attempt {a}: {:?} in {} cycles ({:.1} s), path {:.2} m, collisions {}, min clearance {:.3}, too-close {}, plans {}, unconverged {}, route {} ({:?})",
                    r.status,
                    r.cycles,
                    r.cycles as f32 * cfg.period_s(),
                    r.path_m,
                    r.collisions,
                    r.min_clearance,
                    r.too_close,
                    r.cases.len(),
                    lp.stats().unconverged,
                    lp.route().waypoints.len(),
                    lp.improve_report(),
                );
            }
        }
    }

    #[test]
    fn reaches_a_goal_in_open_space_within_the_sweep_budget() {
        let cfg = Config::default();
        let world =
            core::cell::RefCell::new(World::new(cfg, room(10.0, 10.0), Pose::new(1.0, 1.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 7.0)).unwrap();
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
    fn goes_around_a_wall_without_collision() {
        // The paper's Section III layout: a 6 m × 0.5 m bar between start and goal.
        let cfg = Config::default();
        let mut walls = room(12.0, 12.0);
        walls.extend(boxed(Vec2::new(4.0, 7.0), Vec2::new(10.0, 7.5)));
        let world = core::cell::RefCell::new(World::new(cfg, walls, Pose::new(10.0, 11.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(2.0, 2.0)).unwrap();
        let r = run(&mut lp, &world, 0, 6000);
        assert_eq!(r.status, Status::Reached, "cases {:?}", r.cases);
        assert_eq!(r.collisions, 0, "min clearance {}", r.min_clearance);
        assert!(r.min_clearance > 0.0);
        assert!(r.max_sweeps <= cfg.max_sweeps_per_cycle);
    }

    #[test]
    fn second_attempt_is_not_longer() {
        let cfg = Config::default();
        let mut walls = room(12.0, 12.0);
        walls.extend(boxed(Vec2::new(4.0, 7.0), Vec2::new(10.0, 7.5)));
        let start = Pose::new(10.0, 11.0, 0.0);
        let world = core::cell::RefCell::new(World::new(cfg, walls, start));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(2.0, 2.0)).unwrap();
        let first = run(&mut lp, &world, 0, 6000);
        assert_eq!(first.status, Status::Reached);
        lp.begin_attempt(1).unwrap();
        {
            let mut w = world.borrow_mut();
            w.pose = start;
            w.wheels = (0.0, 0.0);
        }
        assert!(!lp.route().is_empty());
        let second = run(&mut lp, &world, 1_000_000_000, 6000);
        assert_eq!(second.status, Status::Reached);
        assert_eq!(second.collisions, 0);
        assert!(second.path_m <= first.path_m + 0.3, "{} vs {}", second.path_m, first.path_m);
        assert_eq!(lp.memory().attempts(), 2);
    }

    #[test]
    fn boxed_in_ends_unreachable() {
        let cfg = Config::default();
        let world =
            core::cell::RefCell::new(World::new(cfg, room(2.0, 2.0), Pose::new(1.0, 1.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(6.0, 1.0)).unwrap();
        let r = run(&mut lp, &world, 0, 6000);
        assert_eq!(r.status, Status::Unreachable);
        assert_eq!(r.collisions, 0);
    }

    #[test]
    fn too_close_stop_fires_below_1_5_delta() {
        // Drive straight at a wall the plan does not know about: appear it after planning.
        let cfg = Config::default();
        let world =
            core::cell::RefCell::new(World::new(cfg, room(10.0, 10.0), Pose::new(1.0, 5.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 5.0)).unwrap();
        let period = cfg.period_us();
        let mut hw =
            Hardware { ranger: Sonar(&world), drive: Wheels(&world), pose: Odometry(&world) };
        let mut fired = false;
        for i in 0..600u64 {
            if lp.mode == Mode::Follow && world.borrow().walls.len() == 4 {
                // A wall just ahead of the robot, now that it is moving.
                let p = world.borrow().pose.position;
                world
                    .borrow_mut()
                    .walls
                    .push(Seg(p + Vec2::new(0.6, -1.0), p + Vec2::new(0.6, 1.0)));
            }
            let r = lp.step(i * period, &mut hw).unwrap();
            if r.event == Event::TooClose {
                fired = true;
                let w = world.borrow();
                let wall = w.walls.last().unwrap();
                let d = seg_distance(w.pose.position, wall);
                assert!(d < 1.5 * cfg.robot_radius_m + 0.05, "fired at {d} m");
                assert_eq!(w.wheels, (0.0, 0.0), "motors stopped at once");
                break;
            }
            world.borrow_mut().advance(cfg.period_s());
        }
        assert!(fired);
        assert_eq!(world.borrow().collisions, 0);
    }

    #[test]
    fn a_return_to_an_earlier_place_is_recognised_from_the_stored_path() {
        let cfg = Config::default();
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 0.0)).unwrap();
        for i in 0..40 {
            let p = PathPoint { position: Vec2::new(0.15 * i as f32, 0.0), clearance_m: 1.0 };
            lp.memory.push(p).unwrap();
        }
        // Near the start, 6 m of path ago: a return. Near the last point: just the trail.
        assert!(lp.returned_to(Vec2::new(0.3, 0.2)));
        assert!(!lp.returned_to(Vec2::new(5.8, 0.2)));
        assert!(!lp.returned_to(Vec2::new(3.0, 3.0)));
    }

    #[test]
    fn overrun_is_counted_and_schedule_reanchored() {
        let cfg = Config::default();
        let world =
            core::cell::RefCell::new(World::new(cfg, room(10.0, 10.0), Pose::new(1.0, 1.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 7.0)).unwrap();
        let mut hw =
            Hardware { ranger: Sonar(&world), drive: Wheels(&world), pose: Odometry(&world) };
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
    fn no_cycle_exceeds_its_sweep_budget_with_a_small_budget() {
        let cfg = Config { max_sweeps_per_cycle: 7, ..Config::default() };
        let world =
            core::cell::RefCell::new(World::new(cfg, room(8.0, 8.0), Pose::new(1.0, 1.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(6.0, 6.0)).unwrap();
        let r = run(&mut lp, &world, 0, 3000);
        assert!(r.max_sweeps <= 7);
        assert_eq!(r.collisions, 0);
        assert_eq!(r.status, Status::Reached);
    }

    #[test]
    fn drive_fault_is_an_error_and_a_fault_status() {
        let cfg = Config::default();
        let world =
            core::cell::RefCell::new(World::new(cfg, room(8.0, 8.0), Pose::new(1.0, 1.0, 0.0)));
        world.borrow_mut().fail_drive = true;
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(6.0, 6.0)).unwrap();
        let mut hw =
            Hardware { ranger: Sonar(&world), drive: Wheels(&world), pose: Odometry(&world) };
        assert!(matches!(lp.step(0, &mut hw), Err(Error::Drive(_))));
        assert_eq!(lp.status(), Status::Fault);
        assert!(lp.begin_attempt(1).is_ok(), "a new attempt may follow a fault");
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
        let world =
            core::cell::RefCell::new(World::new(cfg, room(8.0, 8.0), Pose::new(1.0, 1.0, 0.0)));
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(6.0, 6.0)).unwrap();
        let mut hw =
            Hardware { ranger: Sonar(&world), drive: Wheels(&world), pose: Odometry(&world) };
        let mut log = Log(Vec::new());
        for i in 0..200u64 {
            lp.step_profiled(i * cfg.period_us(), &mut hw, &mut log).unwrap();
            world.borrow_mut().advance(cfg.period_s());
        }
        for p in [Phase::Sense, Phase::Solve, Phase::Trace, Phase::Follow, Phase::Idle] {
            assert!(log.0.contains(&p), "{p:?} never entered");
        }
        assert_eq!(log.0.first(), Some(&Phase::Sense));
        assert_eq!(log.0.last(), Some(&Phase::Idle));
    }

    #[test]
    fn size_of_control_loop() {
        let size = core::mem::size_of::<ControlLoop<64, 64>>();
        std::println!("size_of::<ControlLoop<64, 64>>() = {size} bytes");
        std::println!(
            "grid {} solver {} masks {} scan {} planner {} memory {} route {} view {}",
            core::mem::size_of::<LocalGrid<64, 64>>(),
            core::mem::size_of::<Solver<64, 64>>(),
            core::mem::size_of::<Masks<64>>(),
            core::mem::size_of::<Scan>(),
            core::mem::size_of::<Planner>(),
            core::mem::size_of::<PathMemory>(),
            core::mem::size_of::<Route>(),
            core::mem::size_of::<Option<PlanView>>(),
        );
        // Grid and solver are most of it; the planner's own share stays under 10 KiB.
        let core =
            core::mem::size_of::<LocalGrid<64, 64>>() + core::mem::size_of::<Solver<64, 64>>();
        assert!(size - core < 10 * 1024, "{size} - {core}");
    }
}
