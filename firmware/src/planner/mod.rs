//! The local planner: the paper's Steps 2–4, choosing the projected point q_p of each local
//! problem.
//!
//! Where it sits in DESIGN.md's flow: after sensing has rasterised the scan into the local
//! grid Ω_s (Step 1), the planner picks q_p on ∂Ω_s; [`crate::control`] then places the source
//! q_s (V = 1) and the sink q_p (V = 0), solves Eq. 3 ([`crate::solver`]) over as many cycles
//! as it takes, traces the segment q_s → q_p ([`crate::field`]) and drives it; at q_p the
//! robot senses again (Eq. 4: the path is the sum of these segments).
//!
//! # One plan, top to bottom
//!
//! [`Planner::prepare`] draws the scan into the grid and builds the [`Masks`] of what the
//! robot can reach (`reach.rs`); [`Planner::decide`] then reads, from one [`PlanInput`], which
//! case applies and where q_p goes. The cases, tried in this order ([`PlanCase`]), each in its
//! own file:
//!
//! - **Goal (Step 3, last segment)**: the goal (or the current regional goal q_r) lies in a
//!   reachable cell: q_p = the goal. After that segment comes Step 5. (Here.)
//! - **Line of sight (Step 3)**: q_p on the line of sight where it leaves the reachable region
//!   into unknown space (Γ''), or before a far obstacle (`sight.rs`).
//! - **Squeeze (Step 3, a passage too tight to trust)**: q_p the reachable cell nearest the
//!   passage, or a turn in place to look again (`squeeze.rs`).
//! - **Wall (Step 4)**: the line of sight hits a sensed obstacle and every goal-side
//!   transducer has S_k = 1: the α/β rule, q_p 2δ beyond an end of the wall, wall following
//!   (`wall.rs`).
//! - **Detour (Step 3, blocked line of sight)**: q_p = the band cell nearest the point ε
//!   along the line of sight (the projection of §2.1 onto the reachable Γ''). (Here.)
//! - **Corridor (§2.3 case 4)**: in an improved attempt, on a known-free corridor from the
//!   stored path, Ω_s is that corridor and q_p its far end (`corridor.rs`).
//!
//! With a route field in the input (`mode = Guided`, the default), Step 3 places q_p where
//! the route over the occupancy memory is shortest on the reachable part of ∂Ω_s instead of on
//! the line of sight, and the give-up rules become the route's proof (`guided.rs`); the
//! corridor legs of an improved attempt are the same.
//!
//! Every candidate q_p pays the visit and dead-end penalties, and each plan is counted
//! against the give-up bounds, so an attempt always ends (`progress.rs`).
//!
//! # No-panic contract
//!
//! No function here panics or allocates. Loops are bounded by W, H,
//! [`MAX_FILL_PASSES`], [`MAX_RAY_STEPS`], the ring size, [`MAX_VISITED`] and
//! [`MAX_DEAD_ENDS`]. The row masks hold one `u64` per grid row, so the planner needs W ≤ 64
//! (checked at compile time).
#![allow(clippy::doc_markdown)]

mod corridor;
mod guided;
mod progress;
mod reach;
mod sight;
mod squeeze;
mod wall;

pub use corridor::{Leg, apply_corridor, corridor_target};
pub use guided::{GUIDED_PLANS_FACTOR, PROGRESS_UNITS, TIE_UNITS};
pub use progress::{MAX_DEAD_ENDS, MAX_ENCLOSED_PLANS, MAX_VISITED, Visited};
pub use reach::{MAX_FILL_PASSES, Masks, TIGHT_EXTRA_M};
pub use wall::{Side, WallEnds, is_wall, wall_ends};

use crate::config::{Config, MAX_SONARS};
use crate::geometry::{Vec2, angle_of, distance, unit};
use crate::grid::{Cell, LocalGrid};
use crate::sensing::Scan;
use reach::Set;
use sight::{Exit, line_of_sight};
use squeeze::look_turn_rad;

/// Most samples along a line the planner walks (half-cell steps): the line of sight, a
/// corridor, a sector's echo arc.
pub const MAX_RAY_STEPS: usize = 512;

/// Which of the paper's cases placed q_p.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanCase {
    /// Step 3, last segment: the goal (or regional goal) itself is reachable.
    Goal,
    /// Step 3: q_p on the line of sight where it leaves the reachable region.
    LineOfSight,
    /// Step 3 with the line of sight blocked: q_p on the reachable free edge nearest it.
    Detour,
    /// Step 4: q_p 2δ beyond an end of the wall.
    Wall,
    /// Step 3 toward a passage too tight to trust from here (closed only by the inflation):
    /// q_p where the robot can see it from close by.
    Squeeze,
    /// §2.3 case 4: q_p at the end of a known-free extension corridor.
    Corridor,
    /// Step 3 guided: q_p where the route field over the occupancy memory is shortest
    /// (`guided.rs`).
    Route,
}

/// A chosen projected point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Choice {
    /// q_p, world metres.
    pub target: Vec2,
    /// The grid cell of q_p.
    pub cell: Cell,
    /// Which case chose it.
    pub case: PlanCase,
    /// The wall end taken (Step 4 only).
    pub side: Option<Side>,
}

/// What the planner decided for this plan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Decision {
    /// The aim is within tolerance already (Step 5 for the goal).
    Arrived,
    /// Solve Eq. 3 toward this q_p.
    Plan(Choice),
    /// No reachable exit in this view: turn in place by this much and sense again.
    Rotate(f32),
    /// The goal cannot be reached (enclosed, every exit explored, or too many plans).
    Unreachable,
    /// Guided: the route crosses the memory cell at this point, which the robot cannot pass
    /// (it cannot reach it from q_s): close it to the route, compute the route again, plan
    /// again.
    Close(Vec2),
    /// Guided: the goal lies in the clearance margin next to an obstacle: draw the grid again
    /// with δ alone ([`PlanInput::tight`]) and decide again.
    Tighten,
    /// Guided: nothing the robot believes leads on: compute the route again letting it try
    /// walls seen only from afar ([`crate::route::Passage::Optimistic`]), and decide again.
    Relax,
}

/// What one plan is prepared and decided from, besides the grid and its masks: the scan, the
/// configuration, where the robot stands and what it aims at. One struct, so a new input (a
/// memory of the world, a route toward the goal) is one more field, not one more argument of
/// every function.
#[derive(Clone, Copy, Debug)]
pub struct PlanInput<'a, const N: usize = MAX_SONARS> {
    /// The latest sonar scan (Step 1).
    pub scan: &'a Scan<N>,
    /// The configuration in use.
    pub cfg: &'a Config,
    /// q_s, where the plan starts: the robot's position, world metres.
    pub start: Vec2,
    /// What the plan works toward: the goal or a regional goal q_r, world metres.
    pub aim: Vec2,
    /// How near the aim counts as arrived, metres.
    pub aim_tolerance_m: f32,
    /// Inflation on top of δ + margin, metres (after a too-close stop; 0 otherwise).
    pub extra_inflation_m: f32,
    /// Inflate by δ and [`TIGHT_EXTRA_M`] only (the last metres to a goal in the margin).
    pub tight: bool,
    /// Inflate by δ and half the margin first, without the extra after a too-close stop (a
    /// gap the robot has driven through before, shut by the full margin).
    pub narrow: bool,
    /// The occupancy memory, seeding what the scan leaves unknown (`None`: only the masks'
    /// memory of the window).
    pub memory: Option<&'a crate::occupancy::Occupancy>,
    /// The route field toward the aim: Step 3 guided (`None`: the paper's line of sight).
    pub route: Option<&'a crate::route::RouteField>,
    /// Echoes heard near the body from two views and not seen through since, world metres:
    /// obstacles in Ω_s whatever the free sectors drew over them (the too-close stop's,
    /// `control/guard/`).
    pub near: &'a [Vec2],
}

impl<'a, const N: usize> PlanInput<'a, N> {
    /// A plan from `start` toward `aim` (arrived within `aim_tolerance_m`), no extra
    /// inflation, no memory, no route: the paper's planner.
    pub fn new(
        scan: &'a Scan<N>,
        cfg: &'a Config,
        start: Vec2,
        aim: Vec2,
        aim_tolerance_m: f32,
    ) -> Self {
        Self {
            scan,
            cfg,
            start,
            aim,
            aim_tolerance_m,
            extra_inflation_m: 0.0,
            tight: false,
            narrow: false,
            memory: None,
            route: None,
            near: &[],
        }
    }
}

/// One decision's view: the prepared grid, its masks and the inputs, with the paper's names.
struct Ctx<'a, const W: usize, const H: usize, const N: usize> {
    grid: &'a LocalGrid<W, H>,
    masks: &'a Masks<H>,
    scan: &'a Scan<N>,
    cfg: &'a Config,
    q_s: Vec2,
    aim: Vec2,
}

/// What [`Planner::choose`] picked.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Pick {
    /// Plan toward this q_p.
    Go(Choice),
    /// Turn in place and sense again (a passage to look at more closely).
    Look,
}

/// The planner's state across plans of one attempt (Steps 2–4 and the progress watch).
#[derive(Clone, Debug)]
pub struct Planner {
    /// The wall end kept (the Step 4 note, `wall.rs`).
    wall_side: Option<Side>,
    /// Coarse cells driven through (`progress.rs`).
    visited: Visited,
    /// Plans made in this attempt.
    plans: u32,
    /// Nearest distance to the aim at the start of a plan since the progress watch began.
    best_m: f32,
    /// Plans since `best_m` last improved by `progress_m`.
    since_progress: u32,
    /// Plans since the wall side was last switched.
    since_flip: u32,
    /// Plans in a row toward explored places without progress.
    exhausted: u32,
    /// Plans in a row with no reachable exit.
    enclosed: u32,
    /// Where Step 4 met a wall across the way, oldest first.
    dead_ends: heapless::Deque<Vec2, MAX_DEAD_ENDS>,
    /// Where the robot last turned in place to look again (`squeeze.rs`).
    looked_at: Option<Vec2>,
    /// Looks taken at `looked_at`.
    looks: u8,
    /// Whether this plan counts as stuck (the penalties weigh more).
    stuck_now: bool,
    /// Whether the caller saw this plan's q_s on an earlier pass of the stored path.
    returned: bool,
}

impl Default for Planner {
    fn default() -> Self {
        Self::new()
    }
}

impl Planner {
    /// A planner with no history.
    pub const fn new() -> Self {
        Self {
            wall_side: None,
            visited: Visited::new(),
            plans: 0,
            best_m: f32::INFINITY,
            since_progress: 0,
            since_flip: 0,
            exhausted: 0,
            enclosed: 0,
            dead_ends: heapless::Deque::new(),
            looked_at: None,
            looks: 0,
            stuck_now: false,
            returned: false,
        }
    }

    /// Forgets everything (a new attempt).
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Steps 2–4: decides the next local problem on a grid already
    /// [`prepare`](Self::prepare)d, from q_s (`input.start`) toward `input.aim`.
    pub fn decide<const W: usize, const H: usize, const N: usize>(
        &mut self,
        grid: &LocalGrid<W, H>,
        masks: &Masks<H>,
        input: &PlanInput<'_, N>,
    ) -> Decision {
        if let Some(route) = input.route {
            return self.decide_guided(grid, masks, input, route);
        }
        let at =
            Ctx { grid, masks, scan: input.scan, cfg: input.cfg, q_s: input.start, aim: input.aim };
        let d_aim = distance(at.q_s, at.aim);
        if d_aim <= input.aim_tolerance_m {
            return Decision::Arrived;
        }
        let stuck = match self.account(at.cfg, d_aim, at.q_s) {
            Ok(stuck) => stuck,
            Err(verdict) => return verdict,
        };
        let choice = match self.choose(&at, stuck) {
            Some(Pick::Look) => {
                log::info!("planner: a passage too tight to trust from here; looking again");
                return Decision::Rotate(look_turn_rad(at.scan));
            }
            Some(Pick::Go(c)) => Some(c),
            None => None,
        };
        self.visited.visit(at.q_s, at.cfg.visit_cell_m);
        self.conclude(choice, at.q_s, at.cfg, look_turn_rad(at.scan))
    }

    /// The case analysis of Steps 2–4, in the order of the module docs.
    fn choose<const W: usize, const H: usize, const N: usize>(
        &mut self,
        at: &Ctx<'_, W, H, N>,
        stuck: bool,
    ) -> Option<Pick> {
        let (grid, cfg, q_s, aim) = (at.grid, at.cfg, at.q_s, at.aim);
        // Step 3, last segment: the aim is reachable.
        if let Some(c) = grid.cell_at(aim) {
            if at.masks.is_reachable(c) {
                let case = PlanCase::Goal;
                return Some(Pick::Go(Choice { target: aim, cell: c, case, side: None }));
            }
        }
        // Step 3: along the line of sight to Γ'' (or up to a squeeze).
        let squeeze_m = 2.0 * cfg.inflation_m() + 2.0 * cfg.cell_m;
        let ray = line_of_sight(grid, at.masks, q_s, aim, squeeze_m);
        if let Some(pick) = self.along_sight(at, ray, stuck) {
            return Some(pick);
        }
        let u = unit(angle_of(aim - q_s));
        let projected = q_s + u * distance(q_s, aim).min(at.scan.range_m());
        // A free edge beyond a passage too tight to trust, and where to look at it from.
        let probe = self.probe(at, projected);
        // Step 2a → Step 4: a wall across the way.
        if ray.exit == Exit::Obstacle && is_wall(at.scan, q_s, aim, cfg) {
            let side_before = self.wall_side;
            if let Some(c) = self.wall_choice(at) {
                if let Some(pick) = self.squeeze_pick(at, projected, probe, Some(c.target), stuck) {
                    self.wall_side = side_before;
                    return Some(pick);
                }
                return Some(Pick::Go(c));
            }
        }
        // Step 3 with the line of sight blocked: the reachable free edge nearest it.
        let side = self.wall_side.map(|s| (s, u));
        let normal = self.best_cell(at, projected, Set::Band, side);
        let alternative = normal.map(|c| grid.centre(c));
        if let Some(pick) = self.squeeze_pick(at, projected, probe, alternative, stuck) {
            return Some(pick);
        }
        normal.map(|c| {
            Pick::Go(Choice { target: grid.centre(c), cell: c, case: PlanCase::Detour, side: None })
        })
    }

    /// The cell of `set` at least `min_segment_m` from q_s that minimises distance to
    /// `toward` plus the penalties (`progress.rs`); with `side = Some((s, u))` cells off side
    /// `s` of direction `u` from q_s pay one visit penalty more.
    fn best_cell<const W: usize, const H: usize, const N: usize>(
        &self,
        at: &Ctx<'_, W, H, N>,
        toward: Vec2,
        set: Set,
        side: Option<(Side, Vec2)>,
    ) -> Option<Cell> {
        let (grid, cfg, q_s) = (at.grid, at.cfg, at.q_s);
        let mut best: Option<(f32, Cell)> = None;
        for c in at.masks.cells(set, grid) {
            let p = grid.centre(c);
            if distance(p, q_s) < cfg.min_segment_m {
                continue;
            }
            // The wall side kept is a preference, not a fence: the other side costs extra.
            let off_side = side.is_some_and(|(s, u)| {
                let d = p - q_s;
                (s == Side::Left) != (u.x * d.y - u.y * d.x > 0.0)
            });
            let base = distance(p, toward);
            if best.is_some_and(|(b, _)| base >= b) {
                continue;
            }
            let cost =
                self.cost(p, toward, q_s, cfg) + if off_side { cfg.visit_penalty_m } else { 0.0 };
            if best.is_none_or(|(b, _)| cost < b) {
                best = Some((cost, c));
            }
        }
        best.map(|(_, c)| c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Pose;
    use crate::testkit::{decide, open_room, plan, post_ahead};

    #[test]
    fn goal_in_the_sensed_free_region_is_the_target() {
        let mut p = Planner::new();
        let goal = Vec2::new(1.5, 1.0);
        let c = plan(decide(&mut p, &open_room(), Pose::new(0.0, 0.0, 0.0), goal).0);
        assert_eq!(c.case, PlanCase::Goal);
        assert_eq!(c.target, goal);
        // Within tolerance: arrived (Step 5).
        let (d, _) = decide(&mut p, &open_room(), Pose::new(1.45, 1.0, 0.0), goal);
        assert_eq!(d, Decision::Arrived);
    }

    #[test]
    fn a_post_in_the_way_is_a_detour_not_a_wall() {
        let world = post_ahead();
        let goal = Vec2::new(8.0, 0.0);
        let mut p = Planner::new();
        let (d, at) = decide(&mut p, &world, Pose::new(0.0, 0.0, 0.0), goal);
        assert!(!is_wall(&at.scan, Vec2::zeros(), goal, &at.cfg));
        let c = plan(d);
        assert_eq!(c.case, PlanCase::Detour);
        assert!(c.target.y.abs() > 0.3, "q_p {:?} must pass the post", c.target);
        assert!(c.target.x > 1.6);
    }
}
