//! Baseline planners for comparison: the classical whole-map potential fields of the paper's
//! Figs. 11 and 14, Khatib's attractive/repulsive field (Fig. 1), and an optimal-length
//! reference.
//!
//! Where it sits: beside the closed loop, on the host only. Every baseline here is given the
//! WHOLE world — what EHPF never has — and returns a path; [`crate::compare`] (`ehpf-sim
//! compare`) and [`crate::bench`] (`ehpf-sim bench scenarios`) take the baselines from
//! [`ALL`], the one list of them, and measure each path with [`crate::report`] exactly as they
//! measure the EHPF run. One file per planner: `theta_star.rs` (on the configuration-space
//! [`Raster`] of `raster.rs`), `harmonic.rs`, `khatib.rs`.
//!
//! - [`shortest_path`]: the optimal-length reference. Theta* (any-angle A*) on the world
//!   rasterised at [`BaselineConfig::raster_m`], a cell blocked when a disk of radius δ at its
//!   centre touches an obstacle (configuration space), 8-connected without corner cutting,
//!   line of sight checked over the blocked cells.
//! - [`HarmonicProblem::Dirichlet`]: the classical harmonic field, paper Eq. 1: ∇²V = 0 in the free
//!   space, V = 1 on every obstacle (inflated by δ) and the outer wall, V = 0 at the goal,
//!   solved with the firmware's own SOR solver ([`firmware::solver`]) on one big
//!   [`firmware::grid::LocalGrid`] covering the map, then steepest descent from the start over the 8
//!   neighbours (Figs. 11 and 14). In f32 this field flattens away from the goal: along a
//!   corridor of width w it approaches 1 like `exp(−π x / w)`, so a few widths from the goal
//!   every potential rounds to exactly 1.0 and the descent stops on a plateau. The run
//!   reports that honestly (status `stuck`, and the plateau share in its note) rather than
//!   hiding it.
//! - [`HarmonicProblem::DirichletF64`]: the same field refined in f64 before the descent: what Eq. 1
//!   would give with enough precision (a diagnostic, not something a robot would run).
//! - [`HarmonicProblem::Neumann`]: the Neumann variant of Eq. 2 (C = 0): obstacles are walls with
//!   ∂V/∂n = 0, V = 1 at the start and 0 at the goal — the paper's local problem of Eq. 3 posed
//!   on the whole map. Its field does not vanish, so the descent reaches the goal wherever a
//!   path exists.
//! - [`attractive_repulsive`]: Khatib (1985), the field of Fig. 1:
//!   `U = U_att + U_rep`, `U_att = ½ζd²` (conic, `ζ d* d − ½ζd*²`, beyond `d*`) with d the
//!   distance to the goal, `U_rep = ½η(1/ρ − 1/ρ₀)²` for ρ ≤ ρ₀ with ρ the gap between the
//!   robot's disk and the nearest obstacle; fixed-length steps down `−∇U` (numerical
//!   gradient). It stops at local minima — the trap of a U-shaped obstacle — which it detects
//!   as no net progress over a window of steps (status `stuck`).

mod harmonic;
mod khatib;
mod raster;
mod theta_star;

pub use harmonic::{HARMONIC_CELLS, HarmonicProblem, whole_map_harmonic};
pub use khatib::{attractive_repulsive, khatib_potential};
pub use raster::Raster;
pub use theta_star::{shortest_path, theta_star};

use firmware::Vec2;

use crate::report::{self, AttemptReport, Outcome};
use crate::sim::SimSetup;
use crate::world::World;

/// One baseline planner: what [`ALL`] lists and [`Baseline::plan`] runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Baseline {
    /// The optimal-length reference, [`shortest_path`].
    Optimal,
    /// A whole-map harmonic field and its descent, [`whole_map_harmonic`].
    Harmonic(HarmonicProblem),
    /// Khatib's field and its descent, [`attractive_repulsive`].
    AttractiveRepulsive,
}

/// Every baseline, in the order the compare table and the benchmark show them: the one place a
/// baseline is added. The first is the optimal-length reference.
pub const ALL: [Baseline; 5] = [
    Baseline::Optimal,
    Baseline::Harmonic(HarmonicProblem::Dirichlet),
    Baseline::Harmonic(HarmonicProblem::DirichletF64),
    Baseline::Harmonic(HarmonicProblem::Neumann),
    Baseline::AttractiveRepulsive,
];

impl Baseline {
    /// Its name: the key of its object in the compare report and its row in the tables.
    pub fn name(self) -> &'static str {
        match self {
            Self::Optimal => "optimal",
            Self::Harmonic(HarmonicProblem::Dirichlet) => "harmonic_eq1",
            Self::Harmonic(HarmonicProblem::DirichletF64) => "harmonic_eq1_f64",
            Self::Harmonic(HarmonicProblem::Neumann) => "harmonic_neumann",
            Self::AttractiveRepulsive => "attractive_repulsive",
        }
    }

    /// Whether `ehpf-sim bench` times it: all but the f64 refinement, a diagnostic that no
    /// robot would run.
    pub fn benched(self) -> bool {
        self != Self::Harmonic(HarmonicProblem::DirichletF64)
    }

    /// Plans from `start` to `goal` knowing the whole `world`.
    pub fn plan(
        self,
        world: &World<'_>,
        start: Vec2,
        goal: Vec2,
        cfg: &BaselineConfig,
    ) -> BaselineRun {
        match self {
            Self::Optimal => shortest_path(world, start, goal, cfg),
            Self::Harmonic(problem) => whole_map_harmonic(world, start, goal, cfg, problem),
            Self::AttractiveRepulsive => attractive_repulsive(world, start, goal, cfg),
        }
    }
}

/// The 8 neighbours of a cell: the 4 sides, then the 4 diagonals.
const NEIGHBOURS8: [(i64, i64); 8] =
    [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)];

/// Parameters of every baseline, with documented defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BaselineConfig {
    /// Robot radius δ, metres (obstacles are inflated by it).
    pub radius_m: f32,
    /// Raster cell size of the shortest-path reference, metres.
    pub raster_m: f32,
    /// Smallest cell size of the whole-map harmonic grid, metres (coarser when the map does not
    /// fit [`HARMONIC_CELLS`] cells).
    pub harmonic_cell_m: f32,
    /// SOR sweeps the whole-map solve may use.
    pub harmonic_max_sweeps: u32,
    /// Residual the whole-map solve stops at.
    pub harmonic_tolerance: f32,
    /// Distance to the goal that counts as reached, metres.
    pub goal_tolerance_m: f32,
    /// Khatib: attractive gain ζ.
    pub zeta: f32,
    /// Khatib: distance at which the attraction turns from quadratic to conic, metres.
    pub d_star_m: f32,
    /// Khatib: repulsive gain η.
    pub eta: f32,
    /// Khatib: range of influence of obstacles ρ₀, metres.
    pub rho0_m: f32,
    /// Khatib: step length of the descent, metres.
    pub step_m: f32,
    /// Khatib: most descent steps.
    pub max_steps: u32,
    /// Khatib: steps over which less net progress than [`Self::stuck_progress_m`] means stuck.
    pub stuck_window: u32,
    /// Khatib: net displacement over the window below which the descent is stuck, metres.
    pub stuck_progress_m: f32,
}

impl Default for BaselineConfig {
    /// δ = 0.2 m, 0.05 m raster, harmonic cells ≥ 0.1 m (the firmware's own cell) with up to
    /// 20 000 sweeps to a residual of 1e-5, goal
    /// within 0.2 m; Khatib ζ = 1, d* = 2 m, η = 0.2, ρ₀ = 1 m, 0.05 m steps, 20 000 steps,
    /// stuck when under 0.25 m of progress in 100 steps.
    fn default() -> Self {
        Self {
            radius_m: 0.2,
            raster_m: 0.05,
            harmonic_cell_m: 0.1,
            harmonic_max_sweeps: 20_000,
            harmonic_tolerance: 1e-5,
            goal_tolerance_m: 0.2,
            zeta: 1.0,
            d_star_m: 2.0,
            eta: 0.2,
            rho0_m: 1.0,
            step_m: 0.05,
            max_steps: 20_000,
            stuck_window: 100,
            stuck_progress_m: 0.25,
        }
    }
}

/// What a baseline did.
#[derive(Clone, Debug, PartialEq)]
pub struct BaselineRun {
    /// Short name, used as the key in the compare report.
    pub name: &'static str,
    /// How it ended (`reached`, `stuck`, `unreachable`, `timeout`).
    pub outcome: Outcome,
    /// The path from the start, metres.
    pub path: Vec<Vec2>,
    /// Work: nodes expanded (search) or descent steps.
    pub steps: u64,
    /// SOR sweeps of its whole-map solve (0 if none).
    pub sweeps: u32,
    /// One line on what happened (plateau share, residual, why it stopped).
    pub note: String,
}

impl BaselineConfig {
    /// The settings for a closed-loop setup: its robot radius and the firmware's goal
    /// tolerance, every other setting at its default.
    pub fn for_setup(setup: &SimSetup) -> Self {
        Self {
            radius_m: setup.config.robot_radius_m,
            goal_tolerance_m: setup.config.goal_tolerance_m,
            ..Self::default()
        }
    }
}

impl BaselineRun {
    /// A run that ended where it began: `outcome` after `steps` of work, `note` saying why.
    fn stopped(
        name: &'static str,
        outcome: Outcome,
        start: Vec2,
        steps: u64,
        note: impl Into<String>,
    ) -> Self {
        Self { name, outcome, path: vec![start], steps, sweeps: 0, note: note.into() }
    }

    /// The run measured in `world` as a report object; `sim_time_s` is the time to drive the
    /// path at `max_speed_mps`.
    pub fn report(&self, world: &World<'_>, radius_m: f32, max_speed_mps: f32) -> AttemptReport {
        let m = report::measure_path(&self.path, f64::from(radius_m), |p| {
            f64::from(world.clearance(p))
        });
        let time = m.path_length_m / f64::from(max_speed_mps.max(1e-6));
        AttemptReport::new(
            self.outcome,
            self.path.clone(),
            m,
            m.contacts,
            time,
            self.steps,
            self.sweeps,
        )
    }
}
