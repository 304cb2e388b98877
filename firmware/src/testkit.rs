//! The firmware's shared unit-test kit: worlds of wall segments, their ray-cast sonar and
//! scans, the paper's Section III world, a prepared local grid, and a kinematic stepping
//! harness for the control loop.
//!
//! Where it sits: beside DESIGN.md's flow, for the unit tests only (`#[cfg(test)]`). Each
//! module's `mod tests` stays next to its code and takes its worlds and harness from here, so
//! the world, the sonar model and the stepping loop are written once. The simulator
//! (`hal_sim`) has its own, fuller world; this one is just enough for unit tests: straight
//! walls, a sonar that takes the nearest of seven rays across each cone, and a disk robot
//! integrated in small steps.

extern crate std;

use core::cell::RefCell;
use std::vec::Vec;

use crate::config::Config;
use crate::control::{ControlLoop, Drive, Event, Hardware, PoseSource, Ranger, Status};
use crate::drivers::motor::DiffDriveErrorKind;
use crate::drivers::sonar::Reading;
use crate::error::Error;
use crate::geometry::{Pose, Vec2, distance, point_segment_distance, unit, wrap_angle};
use crate::grid::LocalGrid;
use crate::planner::{Choice, Decision, Masks, PlanCase, PlanInput, Planner};
use crate::sensing::Scan;

// ---------------------------------------------------------------------------------------------
// Worlds

/// A wall segment of a test world.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Seg(pub Vec2, pub Vec2);

/// An axis-aligned box of four segments from `lo` to `hi`.
pub(crate) fn boxed(lo: Vec2, hi: Vec2) -> Vec<Seg> {
    let (a, b, c, d) = (lo, Vec2::new(hi.x, lo.y), hi, Vec2::new(lo.x, hi.y));
    std::vec![Seg(a, b), Seg(b, c), Seg(c, d), Seg(d, a)]
}

/// The outer walls of a `w` × `h` room with its corner at the origin.
pub(crate) fn room(w: f32, h: f32) -> Vec<Seg> {
    boxed(Vec2::new(0.0, 0.0), Vec2::new(w, h))
}

/// A room large enough (40 m across, centred on the origin) to leave the sonar range open.
pub(crate) fn open_room() -> Vec<Seg> {
    boxed(Vec2::new(-20.0, -20.0), Vec2::new(20.0, 20.0))
}

/// An open room with a 0.4 m post 1.2 m ahead of the origin (+x): a detour, not a wall.
pub(crate) fn post_ahead() -> Vec<Seg> {
    let mut world = open_room();
    world.extend(boxed(Vec2::new(1.2, -0.2), Vec2::new(1.6, 0.2)));
    world
}

/// Distance from `p` to the wall `s`.
pub(crate) fn seg_distance(p: Vec2, s: &Seg) -> f32 {
    point_segment_distance(p, s.0, s.1)
}

/// The paper's Section III start: (10, 11) facing 0°.
pub(crate) const PAPER_START: Pose = Pose::new(10.0, 11.0, 0.0);

/// The paper's Section III goal: (2, 2).
pub(crate) const PAPER_GOAL: Vec2 = Vec2::new(2.0, 2.0);

/// The paper's Section III world: a 12 m × 12 m room and the 6 m × 0.5 m bar from (4, 7).
pub(crate) fn paper_world() -> Vec<Seg> {
    let mut walls = room(12.0, 12.0);
    walls.extend(boxed(Vec2::new(4.0, 7.0), Vec2::new(10.0, 7.5)));
    walls
}

// ---------------------------------------------------------------------------------------------
// Sonar

/// First hit of the ray `o + t·u` on `s`, if any.
fn hit(o: Vec2, u: Vec2, s: Seg) -> Option<f32> {
    let d = s.1 - s.0;
    let den = u.x * d.y - u.y * d.x;
    if den.abs() < 1e-9 {
        return None;
    }
    let w = s.0 - o;
    let t = (w.x * d.y - w.y * d.x) / den;
    let v = (w.x * u.y - w.y * u.x) / den;
    (t >= 0.0 && (0.0..=1.0).contains(&v)).then_some(t)
}

/// What transducer `k` of a ring at `pose` reads in `world`: the nearest hit of 7 rays
/// across its cone (as the simulator's sonar does).
pub(crate) fn sonar(cfg: &Config, pose: Pose, k: usize, world: &[Seg]) -> Reading {
    let axis = pose.heading_rad + k as f32 * core::f32::consts::TAU / cfg.sonar_count as f32;
    let o = pose.position + unit(axis) * cfg.sonar_mount_radius_m;
    let mut best = f32::INFINITY;
    for i in 0..7 {
        let a = axis - 0.5 * cfg.sonar_beam_rad + cfg.sonar_beam_rad * i as f32 / 6.0;
        for s in world {
            if let Some(t) = hit(o, unit(a), *s) {
                best = best.min(t);
            }
        }
    }
    if best <= cfg.sonar_range_m { Reading::Range(best) } else { Reading::NoEcho }
}

/// A full scan of `world` from `pose`, every reading at time 0.
pub(crate) fn scan_of(cfg: &Config, pose: Pose, world: &[Seg]) -> Scan {
    let mut scan = Scan::new(cfg);
    for k in 0..cfg.sonar_count {
        scan.update(k, sonar(cfg, pose, k, world), pose, 0);
    }
    scan
}

// ---------------------------------------------------------------------------------------------
// A prepared local grid, for the planner's tests

/// The control loop's grid size.
pub(crate) type Grid = LocalGrid<64, 64>;

/// One plan's state: the default config, a full scan, the grid drawn from it and its masks.
pub(crate) struct Prepared {
    pub cfg: Config,
    pub scan: Scan,
    pub grid: Grid,
    pub masks: Masks<64>,
}

impl Prepared {
    /// The plan input from `start` toward `aim`, arrived within the goal tolerance.
    pub fn input(&self, start: Vec2, aim: Vec2) -> PlanInput<'_> {
        PlanInput::new(&self.scan, &self.cfg, start, aim, self.cfg.goal_tolerance_m)
    }

    /// Steps 2–4 from `start` toward `aim` on this grid.
    pub fn decide(&self, planner: &mut Planner, start: Vec2, aim: Vec2) -> Decision {
        planner.decide(&self.grid, &self.masks, &self.input(start, aim))
    }
}

/// Scans `world` from `pose` and prepares the grid around it (Step 1 into Ω_s).
pub(crate) fn prepared(world: &[Seg], pose: Pose) -> Prepared {
    let cfg = Config::default();
    let scan = scan_of(&cfg, pose, world);
    let mut at = Prepared { cfg, scan, grid: Grid::new(cfg.cell_m).unwrap(), masks: Masks::new() };
    let input = PlanInput {
        scan: &at.scan,
        cfg: &at.cfg,
        start: pose.position,
        aim: pose.position,
        aim_tolerance_m: at.cfg.goal_tolerance_m,
        extra_inflation_m: 0.0,
        tight: false,
        narrow: false,
        memory: None,
        route: None,
        near: &[],
    };
    Planner::prepare(&mut at.grid, &mut at.masks, &input);
    at
}

/// Scans, prepares and decides in one go; returns the decision and the prepared grid.
pub(crate) fn decide(
    p: &mut Planner,
    world: &[Seg],
    pose: Pose,
    goal: Vec2,
) -> (Decision, Prepared) {
    let at = prepared(world, pose);
    let d = at.decide(p, pose.position, goal);
    (d, at)
}

/// The choice of a [`Decision::Plan`]; panics on anything else.
pub(crate) fn plan(d: Decision) -> Choice {
    match d {
        Decision::Plan(c) => c,
        other => panic!("expected a plan, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------------
// A kinematic stepping harness for the control loop

/// A tiny kinematic world: a disk robot, wall segments, sonar by ray casting.
pub(crate) struct World {
    pub cfg: Config,
    pub walls: Vec<Seg>,
    pub pose: Pose,
    pub wheels: (f32, f32),
    pending: Option<(usize, Pose)>,
    pub collisions: u32,
    pub min_clearance: f32,
    pub fail_drive: bool,
    /// Transducers (bits) that never answer.
    pub dead: u16,
    /// Transducers (bits) that repeat their first reading.
    pub stuck: u16,
    stuck_at: [Option<Reading>; 16],
}

/// The world's sonar ring, as the loop's [`Ranger`].
pub(crate) struct Sonar<'a>(&'a RefCell<World>);
/// The world's wheels, as the loop's [`Drive`].
pub(crate) struct Wheels<'a>(&'a RefCell<World>);
/// The world's true pose, as the loop's [`PoseSource`].
pub(crate) struct Odometry<'a>(&'a RefCell<World>);

/// The devices of a world, lent to the loop.
pub(crate) type TestHardware<'a> = Hardware<Sonar<'a>, Wheels<'a>, Odometry<'a>>;

impl Ranger for Sonar<'_> {
    fn groups(&self) -> usize {
        self.0.borrow().cfg.sonar_groups
    }
    fn fire(&mut self, group: usize) {
        let mut w = self.0.borrow_mut();
        w.pending = Some((group, w.pose));
    }
    fn collect(&mut self, group: usize, out: &mut [Reading]) {
        let mut w = self.0.borrow_mut();
        let Some((g, pose)) = w.pending else { return };
        assert_eq!(g, group);
        let n = w.cfg.sonar_count;
        for (slot, k) in out.iter_mut().zip((group..n).step_by(w.cfg.sonar_groups)) {
            let heard = sonar(&w.cfg, pose, k, &w.walls);
            *slot = if w.dead & (1 << k) != 0 {
                Reading::Invalid
            } else if w.stuck & (1 << k) != 0 {
                *w.stuck_at[k].get_or_insert(heard)
            } else {
                heard
            };
        }
    }
}

impl Drive for Wheels<'_> {
    fn set_wheel_speeds(&mut self, l: f32, r: f32) -> Result<(), Error> {
        let mut w = self.0.borrow_mut();
        if w.fail_drive {
            return Err(Error::Drive(DiffDriveErrorKind::InvalidSpeed));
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

impl World {
    /// A world of `walls` with the robot at `pose`, standing; shared for the loop's devices.
    pub fn new(cfg: Config, walls: Vec<Seg>, pose: Pose) -> RefCell<Self> {
        RefCell::new(Self {
            cfg,
            walls,
            pose,
            wheels: (0.0, 0.0),
            pending: None,
            collisions: 0,
            min_clearance: f32::INFINITY,
            fail_drive: false,
            dead: 0,
            stuck: 0,
            stuck_at: [None; 16],
        })
    }

    /// The paper's Section III world with the robot at its start.
    pub fn paper(cfg: Config) -> RefCell<Self> {
        Self::new(cfg, paper_world(), PAPER_START)
    }

    /// Integrates the wheel speeds for `dt` seconds in small steps, counting collisions.
    pub fn advance(&mut self, dt: f32) {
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

/// A loop for `cfg` toward `goal`, and a `w` × `h` room with the robot standing at `start`.
pub(crate) fn in_room(
    cfg: Config,
    (w, h): (f32, f32),
    start: Pose,
    goal: Vec2,
) -> (ControlLoop, RefCell<World>) {
    (ControlLoop::new(cfg, goal).unwrap(), World::new(cfg, room(w, h), start))
}

/// A loop for `cfg` toward the paper's goal, and the paper's world with the robot at its
/// start.
pub(crate) fn in_paper_world(cfg: Config) -> (ControlLoop, RefCell<World>) {
    (ControlLoop::new(cfg, PAPER_GOAL).unwrap(), World::paper(cfg))
}

/// The devices of `world`, for [`ControlLoop::step`].
pub(crate) fn hardware(world: &RefCell<World>) -> TestHardware<'_> {
    Hardware { ranger: Sonar(world), drive: Wheels(world), pose: Odometry(world) }
}

/// What [`run`] saw.
pub(crate) struct Run {
    pub status: Status,
    pub cycles: u32,
    pub max_sweeps: u32,
    pub collisions: u32,
    pub min_clearance: f32,
    pub path_m: f32,
    pub too_close: u32,
    pub cases: Vec<PlanCase>,
}

/// Steps the loop in `world` from time `t0_us`, one period a cycle, until the attempt ends or
/// `max_cycles` pass; no call may be an overrun.
pub(crate) fn run(
    lp: &mut ControlLoop,
    world: &RefCell<World>,
    t0_us: u64,
    max_cycles: u32,
) -> Run {
    let period = lp.config().period_us();
    let mut hw = hardware(world);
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
        let r = lp.step(t0_us + u64::from(i) * period, &mut hw).unwrap();
        out.cycles += 1;
        out.max_sweeps = out.max_sweeps.max(r.sweeps);
        assert!(!r.overrun);
        if let Event::PlanStarted(c) = r.event {
            out.cases.push(c);
        }
        if r.event == Event::TooClose {
            out.too_close += 1;
        }
        world.borrow_mut().advance(lp.config().period_s());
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
