//! The host's [`Observer`]: every cycle, every plan, and full snapshots of chosen planning
//! steps, for the report, the tests and the pictures.
//!
//! Where it sits: beside [`super::observe`]'s chip-side observers, `std` only. Plans are read
//! from the firmware's plan view at the end of each cycle; a [`Snapshot`] copies the grid, the
//! solved field, the sonar rays and the streamline when a chosen plan's segment is traced.

use firmware::control::ControlLoop;
use firmware::drivers::sonar::Reading;
use firmware::geometry::{Pose, Vec2};
use firmware::grid::CellKind;
use firmware::planner::PlanCase;

use super::{AttemptSummary, CycleRecord, Observer};
use crate::svg;

/// A plan as the recorder keeps it (for pictures and the loop tests), as the firmware's
/// plan view shows it at the end of a cycle.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanRecord {
    /// Cycle of the attempt in which it was set up.
    pub cycle: u32,
    /// Plan number within the attempt, from 1.
    pub index: u32,
    /// q_s.
    pub start: Vec2,
    /// q_p.
    pub target: Vec2,
    /// The goal or regional goal it aimed at.
    pub aim: Vec2,
    /// Which case placed q_p.
    pub case: PlanCase,
    /// Whether it followed a too-close stop.
    pub after_too_close: bool,
    /// SOR sweeps it has taken so far.
    pub sweeps: u32,
    /// Cycle of the attempt in which its segment was traced (`None` until then).
    pub traced_cycle: Option<u32>,
}

/// What the firmware saw and solved at one planning step, for a picture.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    /// Attempt, from 1.
    pub attempt: u32,
    /// The plan.
    pub plan: PlanRecord,
    /// Pose when the segment was traced.
    pub pose: Pose,
    /// Sonar rays, angle relative to `pose`'s heading and range from the centre
    /// (`None` = no echo), as [`svg::Picture::sonar_rays`] takes them.
    pub rays: Vec<(f32, Option<f32>)>,
    /// Lower-left corner of grid cell (0, 0).
    pub origin: Vec2,
    /// Cell size, metres.
    pub cell_m: f32,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Cell kinds, row 0 at the bottom.
    pub kinds: Vec<svg::CellKind>,
    /// Potentials of the solved field; NaN on walls.
    pub potentials: Vec<f32>,
    /// The streamline q_s → q_p.
    pub streamline: Vec<Vec2>,
}

/// Everything recorded of one attempt.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AttemptLog {
    /// Totals, once the attempt has ended.
    pub summary: Option<AttemptSummary>,
    /// Every cycle.
    pub cycles: Vec<CycleRecord>,
    /// Every plan.
    pub plans: Vec<PlanRecord>,
    /// Snapshots of the chosen planning steps.
    pub snapshots: Vec<Snapshot>,
    /// What §2.3 changed in the stored path to make this attempt's route (attempts after
    /// the first).
    pub improve: Option<firmware::improve::ImproveReport>,
    /// The occupancy memory when the attempt ended.
    pub memory: Option<MemorySnapshot>,
}

/// The firmware's occupancy memory at one moment, for pictures.
#[derive(Clone, Debug, PartialEq)]
pub struct MemorySnapshot {
    /// Lower-left corner of cell (0, 0), world metres.
    pub origin: Vec2,
    /// Cell size, metres.
    pub cell_m: f32,
    /// Cells per side.
    pub side: usize,
    /// Row-major, row 0 at the bottom: 0 unknown, 1 free, 2 occupied.
    pub beliefs: Vec<u8>,
}

impl MemorySnapshot {
    /// The memory of `control` as it is now.
    pub fn of<const W: usize, const H: usize>(control: &ControlLoop<W, H>) -> Self {
        use firmware::occupancy::{Belief, MEMORY_SIDE};
        let mem = control.occupancy();
        let mut beliefs = Vec::with_capacity(MEMORY_SIDE * MEMORY_SIDE);
        for row in 0..MEMORY_SIDE {
            for col in 0..MEMORY_SIDE {
                beliefs.push(match mem.cell(col, row).map(|c| mem.belief(c)) {
                    Some(Belief::Free) => 1,
                    Some(Belief::Occupied) => 2,
                    _ => 0,
                });
            }
        }
        Self { origin: mem.origin_m(), cell_m: mem.cell_m(), side: MEMORY_SIDE, beliefs }
    }
}

impl AttemptLog {
    /// The driven path: the pose's position at every cycle.
    pub fn path(&self) -> Vec<Vec2> {
        self.cycles.iter().map(|c| c.pose.position).collect()
    }
}

/// An [`Observer`] that keeps every cycle, every plan, and full snapshots (grid, field,
/// rays, streamline) of the chosen planning steps.
#[derive(Clone, Debug, Default)]
pub struct Recorder {
    /// One log per attempt, in order.
    pub attempts: Vec<AttemptLog>,
    /// Plan numbers (within an attempt) to snapshot, in attempt 1 only.
    pub snapshot_plans: Vec<u32>,
    /// Also snapshot the first wall-case (Step 4) plan of attempt 1.
    pub snapshot_first_wall: bool,
}

impl Recorder {
    /// A recorder that snapshots plans 1 and 3 and the first wall-case plan of attempt 1.
    pub fn new() -> Self {
        Self { attempts: Vec::new(), snapshot_plans: vec![1, 3], snapshot_first_wall: true }
    }

    /// Index of `attempt`'s log, creating logs up to it.
    fn ensure(&mut self, attempt: u32) -> usize {
        let i = attempt.saturating_sub(1) as usize;
        if self.attempts.len() <= i {
            self.attempts.resize_with(i + 1, AttemptLog::default);
        }
        i
    }
}

fn snapshot<const W: usize, const H: usize>(
    attempt: u32,
    plan: PlanRecord,
    pose: Pose,
    control: &ControlLoop<W, H>,
) -> Snapshot {
    let grid = control.grid();
    let mut kinds = Vec::with_capacity(W * H);
    let mut potentials = Vec::with_capacity(W * H);
    for (krow, prow) in grid.kinds().iter().zip(grid.potentials().iter()) {
        for (k, v) in krow.iter().zip(prow.iter()) {
            kinds.push(match k {
                CellKind::Unknown => svg::CellKind::Unknown,
                CellKind::Free => svg::CellKind::Free,
                CellKind::Obstacle => svg::CellKind::Obstacle,
                CellKind::Fixed if *v >= 0.5 => svg::CellKind::Source,
                CellKind::Fixed => svg::CellKind::Sink,
            });
            potentials.push(if k.is_wall() { f32::NAN } else { *v });
        }
    }
    let scan = control.scan();
    let rays = (0..scan.len())
        .filter_map(|k| {
            let s = scan.sample(k)?;
            let rel = firmware::geometry::wrap_angle(scan.axis_rad(k)? - pose.heading_rad);
            match s.reading {
                Reading::Range(r) => Some((rel, Some(r + scan.mount_radius_m()))),
                Reading::NoEcho => Some((rel, None)),
                Reading::Invalid => None,
            }
        })
        .collect();
    let streamline = control.last_plan().map(|v| v.points.to_vec()).unwrap_or_default();
    Snapshot {
        attempt,
        plan,
        pose,
        rays,
        origin: grid.origin(),
        cell_m: grid.cell_m(),
        width: W,
        height: H,
        kinds,
        potentials,
        streamline,
    }
}

impl<const W: usize, const H: usize> Observer<W, H> for Recorder {
    fn on_cycle(&mut self, record: &CycleRecord, control: &ControlLoop<W, H>) {
        let attempt = record.attempt;
        let i = self.ensure(attempt);
        let (snapshot_plans, first_wall) = (&self.snapshot_plans, self.snapshot_first_wall);
        let Some(log) = self.attempts.get_mut(i) else { return };
        if record.cycle == 1 && attempt > 1 {
            log.improve = Some(*control.improve_report());
        }
        log.cycles.push(*record);
        // Plans are read from the firmware's plan view at the end of each cycle (a step
        // can set a plan up and trace it at once, and reports one event of the two).
        let Some(view) = control.last_plan() else { return };
        if log.plans.last().is_none_or(|p| p.index != view.index) {
            log.plans.push(PlanRecord {
                cycle: record.cycle,
                index: view.index,
                start: view.start,
                target: view.target,
                aim: view.aim,
                case: view.case,
                after_too_close: view.after_too_close,
                sweeps: 0,
                traced_cycle: None,
            });
        }
        let had_wall = log.snapshots.iter().any(|s| s.plan.case == PlanCase::Wall);
        let Some(plan) = log.plans.last_mut() else { return };
        plan.sweeps = view.sweeps;
        if view.points.is_empty() || plan.traced_cycle.is_some() {
            return;
        }
        plan.traced_cycle = Some(record.cycle);
        let wanted = attempt == 1
            && (snapshot_plans.contains(&plan.index)
                || (first_wall && plan.case == PlanCase::Wall && !had_wall));
        if wanted {
            let snap = snapshot(attempt, plan.clone(), record.pose, control);
            log.snapshots.push(snap);
        }
    }

    fn on_attempt_end(&mut self, summary: &AttemptSummary, control: &ControlLoop<W, H>) {
        let i = self.ensure(summary.attempt);
        if let Some(log) = self.attempts.get_mut(i) {
            log.summary = Some(*summary);
            if control.config().mode == firmware::config::PlannerMode::Guided {
                log.memory = Some(MemorySnapshot::of(control));
            }
        }
    }
}
