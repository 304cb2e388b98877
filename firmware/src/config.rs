//! Configuration of the whole firmware: one plain struct with documented defaults and `validate()`.
//!
//! Where it sits: every stage of DESIGN.md's flow reads its parameters from one [`Config`],
//! checked once at the edge ([`Config::validate`], STYLE habit 8); inner code relies on that
//! check. Units are in the field names (metres, seconds, radians); the paper's symbols are
//! given in each field's doc: δ is [`Config::robot_radius_m`], ε is [`Config::sonar_range_m`],
//! λ is [`Config::loop_lambda_m`].

use core::f32::consts::PI;

use crate::field::{TraceConfig, TraceError};
use crate::grid::MAX_INFLATE_CELLS;
use crate::solver::{SolverConfig, SolverError};
use crate::validate::{non_negative, positive, require};

/// Most sonar transducers the firmware supports on one ring: the 16 addresses an SRF08-class
/// ranger can take on one I2C bus (0x70..=0x7F, 7-bit).
pub const MAX_SONARS: usize = 16;

/// Default size of an occupancy-memory cell, metres (three local-grid cells of 0.1 m): here,
/// with the other defaults, so the configuration needs nothing of the memory.
pub const DEFAULT_MEMORY_CELL_M: f32 = 0.3;

/// Every parameter of the planner and the control loop, with the defaults of
/// [`Config::default`] (the paper's Section III robot: δ = 0.2 m, 16 sonars of ε = 3 m).
///
/// ```
/// use firmware::config::{Config, ConfigError};
///
/// let cfg = Config::default();
/// assert_eq!(cfg.validate(), Ok(()));
/// // A bad field is named, never silently clamped:
/// let bad = Config { robot_radius_m: -0.2, ..Config::default() };
/// assert_eq!(bad.validate(), Err(ConfigError::RobotRadius));
/// assert_eq!(ConfigError::RobotRadius.field(), "robot_radius_m");
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Config {
    /// δ, radius of the round robot body, metres (0.2).
    pub robot_radius_m: f32,
    /// Transducers on the ring, evenly spaced: transducer k points at heading + k·2π/n (16).
    pub sonar_count: usize,
    /// Distance of each transducer from the robot centre, metres (0.2, the body edge).
    pub sonar_mount_radius_m: f32,
    /// Full cone angle of one transducer, radians (25°).
    pub sonar_beam_rad: f32,
    /// ε, maximum sonar range, metres (3.0): an echo within ε sets S_k = 1.
    pub sonar_range_m: f32,
    /// Firing groups of the ring, one fired per control cycle (4).
    pub sonar_groups: usize,
    /// Local grid cell size, metres (0.1).
    pub cell_m: f32,
    /// Control rate, Hz (10): one `step` per period.
    pub rate_hz: u32,
    /// Largest forward speed, m/s (0.5).
    pub max_speed_mps: f32,
    /// Largest turn rate, rad/s (1.5).
    pub max_turn_rate_rps: f32,
    /// Largest change of a wheel's speed, m/s² (0.8).
    pub max_accel_mps2: f32,
    /// Distance between the wheels, metres (0.3).
    pub wheel_base_m: f32,
    /// Wheel speed at full drive (fraction 1.0), m/s (0.5).
    pub max_wheel_speed_mps: f32,
    /// Distance to the goal that counts as reached (Step 5), metres (0.15).
    pub goal_tolerance_m: f32,
    /// Distance to a regional goal q_r (an improved attempt's waypoint) that counts as
    /// passed, metres (0.3).
    pub waypoint_tolerance_m: f32,
    /// The too-close stop fires when an obstacle ahead is nearer than this × δ from the
    /// robot centre (1.5, Step 3's note).
    pub too_close_factor: f32,
    /// Step 4 places q_p this × δ beyond the end of the wall (2.0).
    pub wall_offset_factor: f32,
    /// Step 3 along the line of sight up to an obstacle when it runs at least this far
    /// through reachable space first, metres (1.5, half of ε).
    pub los_to_obstacle_m: f32,
    /// Step 4 along a wall: the target beyond the sensed end is pushed along the wall until
    /// it lies at least this far from q_s, metres (1.5).
    pub wall_step_m: f32,
    /// Step 2a: the wall case needs S_k = 1 for every transducer whose axis lies within this
    /// of the line of sight, radians (50°: for 16 transducers, those at 0, ±22.5° and ±45°).
    pub wall_half_angle_rad: f32,
    /// A change of direction above this is a sharp turn (§2.3 case 1), radians (45°).
    pub sharp_turn_rad: f32,
    /// λ of Eq. 5: a later path point this close to an earlier one closes a loop, metres (0.5).
    pub loop_lambda_m: f32,
    /// Extra clearance on top of δ: obstacles are inflated by δ + this, and stored free disks
    /// shrink by δ + this, metres (0.1).
    pub clearance_margin_m: f32,
    /// SOR settings of the Eq. 3 solve; its `max_sweeps` is replaced per call by the
    /// cycle's budget.
    pub solver: SolverConfig,
    /// Work budget of one control cycle, in SOR sweeps (40; `cargo xtask qemu` checks the
    /// worst cycle of the paper run at this budget against the chip's instruction budget,
    /// and the multigrid needs at least 7). A plan spans cycles; its set-up costs
    /// [`SETUP_COST_SWEEPS`](crate::control::SETUP_COST_SWEEPS) of them, at most the whole
    /// budget (a cycle of its own). Spent in one place, `control::budget`.
    pub max_sweeps_per_cycle: u32,
    /// Most sweeps one plan may take before its field is traced anyway (800).
    pub max_sweeps_per_plan: u32,
    /// Streamline tracer settings.
    pub trace: TraceConfig,
    /// Pure-pursuit lookahead along the streamline, metres (0.4).
    pub lookahead_m: f32,
    /// Heading error above which the robot turns in place, radians (50°).
    pub turn_in_place_rad: f32,
    /// Body-edge clearance below which the follower slows down, metres (0.4).
    pub slow_clearance_m: f32,
    /// Shortest segment worth driving; nearer targets count as no exit, metres (0.3).
    pub min_segment_m: f32,
    /// Spacing of the points stored in the path memory, metres (0.15).
    pub path_spacing_m: f32,
    /// Half width of a §2.3 case 4 extension corridor, metres (0.15).
    pub corridor_half_width_m: f32,
    /// Plans without getting `progress_m` nearer the goal before the planner counts as stuck
    /// and switches side (8).
    pub no_progress_plans: u32,
    /// Plans without progress after which the goal is unreachable (30).
    pub give_up_plans: u32,
    /// Most plans in one attempt before the goal is unreachable (150).
    pub max_plans: u32,
    /// Getting this much nearer the goal than ever before counts as progress, metres (0.5).
    pub progress_m: f32,
    /// Size of the coarse cells of the visited set, metres (0.8).
    pub visit_cell_m: f32,
    /// Extra cost of a candidate q_p per earlier visit of its coarse cell, metres (1.5).
    pub visit_penalty_m: f32,
    /// Targets this near a dead end (where Step 4 met a wall) count as explored, metres (0.6).
    pub dead_end_radius_m: f32,
    /// Most control cycles spent following one segment before replanning (300).
    pub max_follow_cycles: u32,
    /// How Step 3 places q_p ([`PlannerMode::Guided`]).
    pub mode: PlannerMode,
    /// Size of a cell of the occupancy memory and its route field, metres (0.3: three grid
    /// cells; 112 of them span 33.6 m).
    pub memory_cell_m: f32,
}

/// How Step 3 places q_p.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlannerMode {
    /// Where the route field over the occupancy memory is shortest on the reachable part of
    /// ∂Ω_s; improved attempts route through cells seen free (`planner/guided`).
    Guided,
    /// The paper's Steps 2–4 as written: the line of sight, the wall case, and §2.3 on the
    /// stored path — the memory of earlier scans reaches only as far as the local grid.
    Paper,
}

impl Config {
    /// The documented defaults, as a constant (a [`ControlLoop`](crate::control::ControlLoop)
    /// built in a `static` starts from it).
    pub const DEFAULT: Self = Self {
        robot_radius_m: 0.2,
        sonar_count: MAX_SONARS,
        sonar_mount_radius_m: 0.2,
        sonar_beam_rad: 25.0 * PI / 180.0,
        sonar_range_m: 3.0,
        sonar_groups: 4,
        cell_m: crate::grid::DEFAULT_CELL_M,
        rate_hz: 10,
        max_speed_mps: 0.5,
        max_turn_rate_rps: 1.5,
        max_accel_mps2: 0.8,
        wheel_base_m: 0.3,
        max_wheel_speed_mps: 0.5,
        goal_tolerance_m: 0.15,
        waypoint_tolerance_m: 0.3,
        too_close_factor: 1.5,
        wall_offset_factor: 2.0,
        los_to_obstacle_m: 1.5,
        wall_step_m: 1.5,
        wall_half_angle_rad: 50.0 * PI / 180.0,
        sharp_turn_rad: 45.0 * PI / 180.0,
        loop_lambda_m: 0.5,
        clearance_margin_m: 0.1,
        solver: SolverConfig::DEFAULT,
        max_sweeps_per_cycle: 40,
        max_sweeps_per_plan: 800,
        trace: TraceConfig::DEFAULT,
        lookahead_m: 0.4,
        turn_in_place_rad: 50.0 * PI / 180.0,
        slow_clearance_m: 0.4,
        min_segment_m: 0.3,
        path_spacing_m: 0.15,
        corridor_half_width_m: 0.15,
        no_progress_plans: 8,
        give_up_plans: 30,
        max_plans: 150,
        progress_m: 0.5,
        visit_cell_m: 0.8,
        visit_penalty_m: 1.5,
        dead_end_radius_m: 0.6,
        max_follow_cycles: 300,
        mode: PlannerMode::Guided,
        memory_cell_m: DEFAULT_MEMORY_CELL_M,
    };
}

impl Default for Config {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The field of a [`Config`] that is out of range (see [`ConfigError::field`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConfigError {
    /// `robot_radius_m` is not finite and above zero.
    RobotRadius,
    /// `sonar_count` is not in 1..=[`MAX_SONARS`].
    SonarCount,
    /// `sonar_mount_radius_m` is not finite and ≥ 0.
    SonarMountRadius,
    /// `sonar_beam_rad` is not in (0, π).
    SonarBeam,
    /// `sonar_range_m` is not finite and above δ.
    SonarRange,
    /// `sonar_groups` is not in 1..=`sonar_count`.
    SonarGroups,
    /// `cell_m` is not finite and above zero, or δ + margin spans more than
    /// [`MAX_INFLATE_CELLS`] cells.
    CellSize,
    /// `rate_hz` is not in 1..=1000.
    Rate,
    /// `max_speed_mps` is not finite and above zero.
    MaxSpeed,
    /// `max_turn_rate_rps` is not finite and above zero.
    MaxTurnRate,
    /// `max_accel_mps2` is not finite and above zero.
    MaxAccel,
    /// `wheel_base_m` is not finite and above zero.
    WheelBase,
    /// `max_wheel_speed_mps` is not finite and above zero.
    MaxWheelSpeed,
    /// `goal_tolerance_m` is not finite and above zero.
    GoalTolerance,
    /// `waypoint_tolerance_m` is not finite and above zero.
    WaypointTolerance,
    /// `too_close_factor` is not finite and above zero.
    TooCloseFactor,
    /// `wall_offset_factor` is not finite and ≥ 0.
    WallOffsetFactor,
    /// `los_to_obstacle_m` is not finite and ≥ 0.
    LosToObstacle,
    /// `wall_step_m` is not finite and ≥ 0.
    WallStep,
    /// `wall_half_angle_rad` is not in (0, π].
    WallHalfAngle,
    /// `sharp_turn_rad` is not in (0, π).
    SharpTurn,
    /// `loop_lambda_m` is not finite and above zero.
    LoopLambda,
    /// `clearance_margin_m` is not finite and ≥ 0.
    ClearanceMargin,
    /// `solver` is invalid (the solver's own check).
    Solver(SolverError),
    /// `max_sweeps_per_cycle` is 0.
    MaxSweepsPerCycle,
    /// `max_sweeps_per_plan` is below `max_sweeps_per_cycle`.
    MaxSweepsPerPlan,
    /// `trace` is invalid (the tracer's own check).
    Trace(TraceError),
    /// `lookahead_m` is not finite and above zero.
    Lookahead,
    /// `turn_in_place_rad` is not in (0, π].
    TurnInPlace,
    /// `slow_clearance_m` is not finite and above zero.
    SlowClearance,
    /// `min_segment_m` is not finite and above zero.
    MinSegment,
    /// `path_spacing_m` is not finite and above zero.
    PathSpacing,
    /// `corridor_half_width_m` is not finite and above zero.
    CorridorHalfWidth,
    /// `no_progress_plans` is 0.
    NoProgressPlans,
    /// `give_up_plans` is below `no_progress_plans`.
    GiveUpPlans,
    /// `max_plans` is 0.
    MaxPlans,
    /// `progress_m` is not finite and above zero.
    Progress,
    /// `visit_cell_m` is not finite and above zero.
    VisitCell,
    /// `visit_penalty_m` is not finite and ≥ 0.
    VisitPenalty,
    /// `dead_end_radius_m` is not finite and ≥ 0.
    DeadEndRadius,
    /// `max_follow_cycles` is 0.
    MaxFollowCycles,
    /// `memory_cell_m` is not finite and at least `cell_m`.
    MemoryCell,
}

impl ConfigError {
    /// Name of the bad field, as spelled in [`Config`].
    pub fn field(&self) -> &'static str {
        match self {
            Self::RobotRadius => "robot_radius_m",
            Self::SonarCount => "sonar_count",
            Self::SonarMountRadius => "sonar_mount_radius_m",
            Self::SonarBeam => "sonar_beam_rad",
            Self::SonarRange => "sonar_range_m",
            Self::SonarGroups => "sonar_groups",
            Self::CellSize => "cell_m",
            Self::Rate => "rate_hz",
            Self::MaxSpeed => "max_speed_mps",
            Self::MaxTurnRate => "max_turn_rate_rps",
            Self::MaxAccel => "max_accel_mps2",
            Self::WheelBase => "wheel_base_m",
            Self::MaxWheelSpeed => "max_wheel_speed_mps",
            Self::GoalTolerance => "goal_tolerance_m",
            Self::WaypointTolerance => "waypoint_tolerance_m",
            Self::TooCloseFactor => "too_close_factor",
            Self::WallOffsetFactor => "wall_offset_factor",
            Self::LosToObstacle => "los_to_obstacle_m",
            Self::WallStep => "wall_step_m",
            Self::WallHalfAngle => "wall_half_angle_rad",
            Self::SharpTurn => "sharp_turn_rad",
            Self::LoopLambda => "loop_lambda_m",
            Self::ClearanceMargin => "clearance_margin_m",
            Self::Solver(_) => "solver",
            Self::MaxSweepsPerCycle => "max_sweeps_per_cycle",
            Self::MaxSweepsPerPlan => "max_sweeps_per_plan",
            Self::Trace(_) => "trace",
            Self::Lookahead => "lookahead_m",
            Self::TurnInPlace => "turn_in_place_rad",
            Self::SlowClearance => "slow_clearance_m",
            Self::MinSegment => "min_segment_m",
            Self::PathSpacing => "path_spacing_m",
            Self::CorridorHalfWidth => "corridor_half_width_m",
            Self::NoProgressPlans => "no_progress_plans",
            Self::GiveUpPlans => "give_up_plans",
            Self::MaxPlans => "max_plans",
            Self::Progress => "progress_m",
            Self::VisitCell => "visit_cell_m",
            Self::VisitPenalty => "visit_penalty_m",
            Self::DeadEndRadius => "dead_end_radius_m",
            Self::MaxFollowCycles => "max_follow_cycles",
            Self::MemoryCell => "memory_cell_m",
        }
    }
}

impl core::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Solver(e) => write!(f, "config field `solver` is invalid: {e}"),
            Self::Trace(e) => write!(f, "config field `trace` is invalid: {e}"),
            other => write!(f, "config field `{}` is out of range", other.field()),
        }
    }
}

impl core::error::Error for ConfigError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Solver(e) => Some(e),
            Self::Trace(e) => Some(e),
            _ => None,
        }
    }
}

impl Config {
    /// Checks every field, in declaration order; the error names the first bad one.
    ///
    /// # Errors
    /// The [`ConfigError`] of the first field out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use ConfigError as E;
        require(positive(self.robot_radius_m), E::RobotRadius)?;
        require((1..=MAX_SONARS).contains(&self.sonar_count), E::SonarCount)?;
        require(non_negative(self.sonar_mount_radius_m), E::SonarMountRadius)?;
        require(positive(self.sonar_beam_rad) && self.sonar_beam_rad < PI, E::SonarBeam)?;
        require(
            positive(self.sonar_range_m) && self.sonar_range_m > self.robot_radius_m,
            E::SonarRange,
        )?;
        require((1..=self.sonar_count).contains(&self.sonar_groups), E::SonarGroups)?;
        require(
            positive(self.cell_m)
                && (self.robot_radius_m + self.clearance_margin_m.max(0.0)) / self.cell_m
                    <= MAX_INFLATE_CELLS as f32,
            E::CellSize,
        )?;
        require((1..=1000).contains(&self.rate_hz), E::Rate)?;
        require(positive(self.max_speed_mps), E::MaxSpeed)?;
        require(positive(self.max_turn_rate_rps), E::MaxTurnRate)?;
        require(positive(self.max_accel_mps2), E::MaxAccel)?;
        require(positive(self.wheel_base_m), E::WheelBase)?;
        require(positive(self.max_wheel_speed_mps), E::MaxWheelSpeed)?;
        require(positive(self.goal_tolerance_m), E::GoalTolerance)?;
        require(positive(self.waypoint_tolerance_m), E::WaypointTolerance)?;
        require(positive(self.too_close_factor), E::TooCloseFactor)?;
        require(non_negative(self.wall_offset_factor), E::WallOffsetFactor)?;
        require(non_negative(self.los_to_obstacle_m), E::LosToObstacle)?;
        require(non_negative(self.wall_step_m), E::WallStep)?;
        require(
            positive(self.wall_half_angle_rad) && self.wall_half_angle_rad <= PI,
            E::WallHalfAngle,
        )?;
        require(positive(self.sharp_turn_rad) && self.sharp_turn_rad < PI, E::SharpTurn)?;
        require(positive(self.loop_lambda_m), E::LoopLambda)?;
        require(non_negative(self.clearance_margin_m), E::ClearanceMargin)?;
        self.solver.validate().map_err(E::Solver)?;
        require(self.max_sweeps_per_cycle >= 1, E::MaxSweepsPerCycle)?;
        require(self.max_sweeps_per_plan >= self.max_sweeps_per_cycle, E::MaxSweepsPerPlan)?;
        self.trace.validate().map_err(E::Trace)?;
        require(positive(self.lookahead_m), E::Lookahead)?;
        require(positive(self.turn_in_place_rad) && self.turn_in_place_rad <= PI, E::TurnInPlace)?;
        require(positive(self.slow_clearance_m), E::SlowClearance)?;
        require(positive(self.min_segment_m), E::MinSegment)?;
        require(positive(self.path_spacing_m), E::PathSpacing)?;
        require(positive(self.corridor_half_width_m), E::CorridorHalfWidth)?;
        require(self.no_progress_plans >= 1, E::NoProgressPlans)?;
        require(self.give_up_plans >= self.no_progress_plans, E::GiveUpPlans)?;
        require(self.max_plans >= 1, E::MaxPlans)?;
        require(positive(self.progress_m), E::Progress)?;
        require(positive(self.visit_cell_m), E::VisitCell)?;
        require(non_negative(self.visit_penalty_m), E::VisitPenalty)?;
        require(non_negative(self.dead_end_radius_m), E::DeadEndRadius)?;
        require(self.max_follow_cycles >= 1, E::MaxFollowCycles)?;
        require(positive(self.memory_cell_m) && self.memory_cell_m >= self.cell_m, E::MemoryCell)?;
        Ok(())
    }

    /// Control period, microseconds.
    pub fn period_us(&self) -> u64 {
        1_000_000 / u64::from(self.rate_hz.max(1))
    }

    /// Control period, seconds.
    pub fn period_s(&self) -> f32 {
        1.0 / self.rate_hz.max(1) as f32
    }

    /// Radius obstacles are inflated by: δ + margin, metres.
    pub fn inflation_m(&self) -> f32 {
        self.robot_radius_m + self.clearance_margin_m
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;

    #[test]
    fn defaults_are_valid() {
        assert_eq!(Config::default().validate(), Ok(()));
    }

    #[test]
    fn validate_names_each_bad_field() {
        type Edit = fn(&mut Config);
        let cases: &[(Edit, ConfigError)] = &[
            (|c| c.robot_radius_m = 0.0, ConfigError::RobotRadius),
            (|c| c.robot_radius_m = f32::NAN, ConfigError::RobotRadius),
            (|c| c.sonar_count = 0, ConfigError::SonarCount),
            (|c| c.sonar_count = MAX_SONARS + 1, ConfigError::SonarCount),
            (|c| c.sonar_mount_radius_m = -1.0, ConfigError::SonarMountRadius),
            (|c| c.sonar_beam_rad = 0.0, ConfigError::SonarBeam),
            (|c| c.sonar_beam_rad = 4.0, ConfigError::SonarBeam),
            (|c| c.sonar_range_m = 0.1, ConfigError::SonarRange),
            (|c| c.sonar_groups = 0, ConfigError::SonarGroups),
            (|c| c.sonar_groups = 17, ConfigError::SonarGroups),
            (|c| c.cell_m = 0.0, ConfigError::CellSize),
            (|c| c.cell_m = 0.01, ConfigError::CellSize),
            (|c| c.rate_hz = 0, ConfigError::Rate),
            (|c| c.max_speed_mps = -0.5, ConfigError::MaxSpeed),
            (|c| c.max_turn_rate_rps = f32::INFINITY, ConfigError::MaxTurnRate),
            (|c| c.max_accel_mps2 = 0.0, ConfigError::MaxAccel),
            (|c| c.wheel_base_m = 0.0, ConfigError::WheelBase),
            (|c| c.max_wheel_speed_mps = 0.0, ConfigError::MaxWheelSpeed),
            (|c| c.goal_tolerance_m = 0.0, ConfigError::GoalTolerance),
            (|c| c.waypoint_tolerance_m = 0.0, ConfigError::WaypointTolerance),
            (|c| c.too_close_factor = 0.0, ConfigError::TooCloseFactor),
            (|c| c.wall_offset_factor = -1.0, ConfigError::WallOffsetFactor),
            (|c| c.los_to_obstacle_m = -1.0, ConfigError::LosToObstacle),
            (|c| c.wall_step_m = -1.0, ConfigError::WallStep),
            (|c| c.wall_half_angle_rad = 0.0, ConfigError::WallHalfAngle),
            (|c| c.sharp_turn_rad = 0.0, ConfigError::SharpTurn),
            (|c| c.loop_lambda_m = 0.0, ConfigError::LoopLambda),
            (|c| c.clearance_margin_m = -0.1, ConfigError::ClearanceMargin),
            (|c| c.solver.omega = 2.5, ConfigError::Solver(SolverError::BadOmega)),
            (|c| c.max_sweeps_per_cycle = 0, ConfigError::MaxSweepsPerCycle),
            (|c| c.max_sweeps_per_plan = 1, ConfigError::MaxSweepsPerPlan),
            (|c| c.trace.step_m = 0.0, ConfigError::Trace(TraceError::BadStep)),
            (|c| c.lookahead_m = 0.0, ConfigError::Lookahead),
            (|c| c.turn_in_place_rad = 0.0, ConfigError::TurnInPlace),
            (|c| c.slow_clearance_m = 0.0, ConfigError::SlowClearance),
            (|c| c.min_segment_m = 0.0, ConfigError::MinSegment),
            (|c| c.path_spacing_m = 0.0, ConfigError::PathSpacing),
            (|c| c.corridor_half_width_m = 0.0, ConfigError::CorridorHalfWidth),
            (|c| c.no_progress_plans = 0, ConfigError::NoProgressPlans),
            (|c| c.give_up_plans = 1, ConfigError::GiveUpPlans),
            (|c| c.max_plans = 0, ConfigError::MaxPlans),
            (|c| c.progress_m = 0.0, ConfigError::Progress),
            (|c| c.visit_cell_m = 0.0, ConfigError::VisitCell),
            (|c| c.visit_penalty_m = -1.0, ConfigError::VisitPenalty),
            (|c| c.dead_end_radius_m = f32::NAN, ConfigError::DeadEndRadius),
            (|c| c.max_follow_cycles = 0, ConfigError::MaxFollowCycles),
            (|c| c.memory_cell_m = 0.05, ConfigError::MemoryCell),
        ];
        for (edit, want) in cases {
            let mut cfg = Config::default();
            edit(&mut cfg);
            assert_eq!(cfg.validate(), Err(*want), "{}", want.field());
        }
    }

    #[test]
    fn error_message_names_the_field() {
        assert_eq!(
            ConfigError::SonarRange.to_string(),
            "config field `sonar_range_m` is out of range"
        );
        assert!(
            ConfigError::Solver(SolverError::BadOmega)
                .to_string()
                .starts_with("config field `solver`")
        );
    }

    #[test]
    fn period_follows_rate() {
        let cfg = Config { rate_hz: 20, ..Config::default() };
        assert_eq!(cfg.period_us(), 50_000);
        assert!((cfg.period_s() - 0.05).abs() < 1e-6);
    }
}
