//! `ehpf-sim bench maps`: EHPF against the baselines on start/goal pairs from the real maps.
//!
//! Where it sits: at the top, beside `ehpf-sim bench scenarios`. For every map set of
//! [`crate::pairs::MAP_SETS`] it draws seeded pairs ([`crate::pairs`]) and runs, on the same
//! world:
//!
//! - **EHPF**: the firmware in the closed loop, through the very path `ehpf-sim run --map` takes
//!   ([`Scenario::on_map`] → [`SimSetup::from_scenario`] → [`crate::sim::run_recorded`] →
//!   [`crate::sim::RunOutput::report`]), 3 attempts of 600 s.
//! - **D* Lite** ([`crate::dstar`]): the sensor-based baseline in unknown terrain, with the
//!   sonar's 3 m range. It is held to its move budget only, not to the 600 s of an EHPF
//!   attempt; its `sim_time_s` is its path driven at the robot's top speed.
//! - **optimal**: Theta* ([`crate::baseline::theta_star`]) on the same δ-inflated raster the
//!   pairs were drawn on — exactly what [`crate::baseline::shortest_path`] computes, without
//!   rasterising the map again for every pair.
//! - **field**: the classical whole-map harmonic field ([`crate::baseline::harmonic_neumann`],
//!   Eq. 2 with C = 0 on a 256² grid; the Eq. 1 field flattens in f32 on maps this size).
//!
//! Every path is measured by [`crate::report`] the same way (length, clearance, collisions).
//! Per set it reports success, collisions, first/optimal and final/optimal (mean, median,
//! worst), D* Lite/optimal, EHPF first / D* Lite, the runs whose final attempt is longer than
//! an earlier one, simulated time and host time per control cycle (the closed loop's wall time
//! over its cycles: firmware step, simulated devices and recording); a table for stdout
//! ([`table`]) and a JSON object ([`MapsBench::to_json`]).
//!
//! # The JSON (`--json FILE`)
//!
//! One object: `suite` (`"maps"`), `quick`, `seed`, `pairs_per_set`, `rules` (δ, raster cell,
//! separation, margin, D* Lite's range and rays), `host_s`, then
//!
//! - `sets`: one object per map set ([`SetRow`]): `name`, `map`, `resolution_m`, `pairs`,
//!   `ehpf_reached`, `dstar_reached`, `field_reached`, `optimal_reached`, `ehpf_success`,
//!   `dstar_success`, `ehpf_status` (final statuses counted), `ehpf_collisions`,
//!   `dstar_collisions`, the ratios `first_over_optimal`, `final_over_optimal`,
//!   `dstar_over_optimal`, `first_over_dstar`, `field_over_optimal` (each `{n, mean, median,
//!   worst}`, `null` where no pair has it), `final_longer_than_earlier`, `ehpf_sim_time_s`,
//!   `dstar_sim_time_s`, `ehpf_cycles`, `host_us_per_cycle`, `host_s`;
//! - `all`: the same over every set;
//! - `pairs`: one object per pair ([`PairRow`]): where it is (`set`, `index`, `seed`, `start`,
//!   `heading_deg`, `goal`, `separation_m`, `start_clearance_m`, `origin`, `scen_optimal_m`,
//!   `command` to run it alone), `optimal_length_m`, then `ehpf` ([`EhpfRow`]: final and first
//!   status and length, `best_attempt`, collisions, clearance, times, every attempt),
//!   `dstar_lite`, `optimal` and `field` ([`BaselineRow`]), `ratios` and `svg`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::baseline::{self, BaselineRun};
use crate::dstar::{self, DStarConfig};
use crate::pairs::{MAP_SETS, MapSet, MapSetData, Pair, PairOrigin, PairRules};
use crate::report::Outcome;
use crate::scenario::Scenario;
use crate::sim::SimSetup;

mod rows;
pub use rows::{
    AttemptRow, BaselineRow, EhpfRow, MapsBench, PairRow, Ratios, RulesRow, SetRow, Stat, table,
};

/// Pairs per map set of the full benchmark.
pub const FULL_PAIRS_PER_SET: usize = 5;
/// Pairs per map set of `--quick` (the first pairs of the full benchmark).
pub const QUICK_PAIRS_PER_SET: usize = 2;
/// Seed of the pair draws.
pub const DEFAULT_SEED: u64 = 9;
/// The maps folder, relative to the repository root (`<repo>/../shared/maps`).
pub const DEFAULT_MAPS_DIR: &str = "../shared/maps";

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct MapsBenchConfig {
    /// The maps folder.
    pub maps_dir: PathBuf,
    /// Pairs per set.
    pub pairs_per_set: usize,
    /// Seed of the pair draws.
    pub seed: u64,
    /// Only these sets (by name), all when `None`.
    pub sets: Option<Vec<String>>,
    /// Write one SVG per pair here.
    pub svg_dir: Option<PathBuf>,
    /// Whether this is the `--quick` sample (recorded in the JSON).
    pub quick: bool,
    /// How pairs are drawn.
    pub rules: PairRules,
}

impl MapsBenchConfig {
    /// The full benchmark (`quick = false`) or the `--quick` sample on `maps_dir`.
    pub fn new(maps_dir: PathBuf, quick: bool) -> Self {
        Self {
            maps_dir,
            pairs_per_set: if quick { QUICK_PAIRS_PER_SET } else { FULL_PAIRS_PER_SET },
            seed: DEFAULT_SEED,
            sets: None,
            svg_dir: None,
            quick,
            rules: PairRules::default(),
        }
    }

    /// The map sets selected, in table order.
    ///
    /// # Errors
    /// The name of a set that does not exist, with the ones that do.
    pub fn selected_sets(&self) -> Result<Vec<MapSet>, String> {
        let Some(names) = &self.sets else { return Ok(MAP_SETS.to_vec()) };
        for n in names {
            if !MAP_SETS.iter().any(|s| s.name == n) {
                let all: Vec<&str> = MAP_SETS.iter().map(|s| s.name).collect();
                return Err(format!("no map set {n:?}; the sets are {}", all.join(", ")));
            }
        }
        Ok(MAP_SETS.iter().copied().filter(|s| names.iter().any(|n| n == s.name)).collect())
    }
}

/// Runs the benchmark, with a progress bar on stderr when it is a terminal.
///
/// # Errors
/// One line naming the file or setting at fault: a missing maps folder or map, a bad `.scen`,
/// an SVG that cannot be written.
pub fn run(cfg: &MapsBenchConfig) -> Result<MapsBench, String> {
    if !cfg.maps_dir.is_dir() {
        return Err(format!(
            "{}: maps folder not found (expected the shared maps, e.g. <repo>/../shared/maps; \
             give another with --maps DIR)",
            cfg.maps_dir.display()
        ));
    }
    let sets = cfg.selected_sets()?;
    if let Some(dir) = &cfg.svg_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create folder: {e}", dir.display()))?;
    }
    let t_all = Instant::now();
    let bar = progress_bar((sets.len() * cfg.pairs_per_set) as u64);
    let mut pairs = Vec::new();
    let mut set_rows = Vec::new();
    for set in &sets {
        let t_set = Instant::now();
        bar.set_message(format!("{}: loading", set.name));
        let data = MapSetData::load(&cfg.maps_dir, *set, &cfg.rules).map_err(|e| e.to_string())?;
        let drawn =
            data.sample(cfg.pairs_per_set, cfg.seed, &cfg.rules).map_err(|e| e.to_string())?;
        let first = pairs.len();
        for pair in &drawn {
            bar.set_message(pair.name());
            pairs.push(run_pair(&data, pair, cfg)?);
            bar.inc(1);
        }
        let rows: Vec<&PairRow> = pairs[first..].iter().collect();
        set_rows.push(SetRow::of(set.name, Some(set), &rows, t_set.elapsed().as_secs_f64()));
    }
    bar.finish_and_clear();
    let host_s = t_all.elapsed().as_secs_f64();
    let all = SetRow::of("all", None, &pairs.iter().collect::<Vec<_>>(), host_s);
    let dstar = DStarConfig::default();
    Ok(MapsBench {
        suite: "maps",
        quick: cfg.quick,
        seed: cfg.seed,
        pairs_per_set: cfg.pairs_per_set,
        rules: RulesRow {
            radius_m: cfg.rules.radius_m,
            raster_m: cfg.rules.raster_m,
            min_separation_m: cfg.rules.min_separation_m,
            margin_m: cfg.rules.margin_m,
            dstar_range_m: dstar.sensor_range_m,
            dstar_rays: dstar.rays,
            attempt_min_s: MIN_ATTEMPT_S,
            attempt_s_per_optimal_m: ATTEMPT_S_PER_OPTIMAL_M,
        },
        sets: set_rows,
        all,
        pairs,
        host_s,
    })
}

/// A bar on stderr; indicatif hides it when stderr is not a terminal (CI, pipes, tests).
fn progress_bar(len: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "bench maps {bar:30} {pos}/{len} pairs, {elapsed} (eta {eta}) {msg}",
    ) {
        bar.set_style(style);
    }
    bar
}

/// Simulated seconds an EHPF attempt may take on a pair whose optimal path is `optimal_m`
/// long: [`MIN_ATTEMPT_S`], or [`ATTEMPT_S_PER_OPTIMAL_M`] per metre of it (time to explore an
/// unknown maze, where even D* Lite drives 2–3 × the optimum), whichever is more.
pub fn attempt_time_s(optimal_m: Option<f64>) -> f32 {
    let by_length = optimal_m.unwrap_or(0.0) * f64::from(ATTEMPT_S_PER_OPTIMAL_M);
    (by_length as f32).max(MIN_ATTEMPT_S).min(crate::scenario::MAX_TIME_S as f32)
}

/// Fewest simulated seconds an attempt gets (the scenario default).
pub const MIN_ATTEMPT_S: f32 = crate::scenario::DEFAULT_MAX_TIME_S;

/// Simulated seconds an attempt gets per metre of the pair's optimal path (8 × the optimum at
/// 0.5 m/s).
pub const ATTEMPT_S_PER_OPTIMAL_M: f32 = 16.0;

/// The baselines' runs on one pair, each with its host time.
struct BaselineRuns {
    dstar: (BaselineRun, f64),
    optimal: (BaselineRun, f64),
    field: (BaselineRun, f64),
}

/// Runs `f` and times it.
fn timed(f: &dyn Fn() -> BaselineRun) -> (BaselineRun, f64) {
    let t = Instant::now();
    let run = f();
    (run, t.elapsed().as_secs_f64())
}

/// Every planner on one pair: the optimum first (it sets EHPF's time per attempt), then EHPF
/// exactly as `ehpf-sim run` does it, D* Lite and the whole-map field.
fn run_pair(data: &MapSetData, pair: &Pair, cfg: &MapsBenchConfig) -> Result<PairRow, String> {
    let (start, goal) = (pair.start, pair.goal);
    let optimal_run = timed(&|| baseline::theta_star(&data.raster, start, goal));
    let opt_len = (optimal_run.0.outcome == Outcome::Reached)
        .then(|| crate::report::path_length_m(&optimal_run.0.path));
    let max_time_s = attempt_time_s(opt_len);
    let scenario = data.scenario(pair, max_time_s).map_err(|e| format!("{}: {e}", pair.name()))?;
    let world = scenario.world().map_err(|e| e.to_string())?;
    let setup = SimSetup::from_scenario(&scenario)
        .map_err(|e| format!("{}: {}: {e}", pair.name(), scenario.source))?;
    let radius = setup.config.robot_radius_m;
    if (radius - cfg.rules.radius_m).abs() > 1e-6 {
        return Err(format!(
            "{}: robot radius {radius} m, but the raster is inflated by {} m",
            pair.name(),
            cfg.rules.radius_m
        ));
    }
    // EHPF: the closed loop of `ehpf-sim run`.
    let t = Instant::now();
    let output = crate::sim::run_recorded(&world, &setup)
        .map_err(|e| format!("{}: {}: {e}", pair.name(), scenario.source))?;
    let ehpf_s = t.elapsed().as_secs_f64();
    let report = output.report(&world);
    let ehpf = ehpf_row(&report, ehpf_s);
    let runs = BaselineRuns {
        dstar: timed(&|| {
            let dcfg = DStarConfig {
                radius_m: radius,
                sensor_range_m: setup.config.sonar_range_m,
                ..DStarConfig::default()
            };
            dstar::dstar_lite(&world, &data.raster, start, goal, &dcfg)
        }),
        optimal: optimal_run,
        field: timed(&|| {
            let bcfg = crate::baseline::BaselineConfig::for_setup(&setup);
            baseline::Baseline::Harmonic(baseline::HarmonicProblem::Neumann)
                .plan(&world, start, goal, &bcfg)
        }),
    };
    let measure = |(run, s): &(BaselineRun, f64)| {
        BaselineRow::new(run, &run.report(&world, radius, setup.config.max_speed_mps), *s)
    };
    let (dstar_lite, optimal, field) =
        (measure(&runs.dstar), measure(&runs.optimal), measure(&runs.field));
    let ratios = Ratios::of(&ehpf, &dstar_lite, &optimal, &field);
    let svg = match &cfg.svg_dir {
        Some(dir) => Some(write_svg(
            dir,
            &world,
            &scenario,
            &output,
            &report,
            &runs.dstar.0,
            &runs.optimal.0,
        )?),
        None => None,
    };
    let (origin, scen_optimal_m) = origin_of(data, pair);
    Ok(PairRow {
        set: pair.set.to_string(),
        index: pair.index,
        seed: pair.seed,
        start: [start.x, start.y],
        heading_deg: pair.heading_deg,
        goal: [goal.x, goal.y],
        separation_m: f64::from(pair.separation_m()),
        start_clearance_m: f64::from(world.clearance(start) - radius),
        origin,
        scen_optimal_m,
        optimal_length_m: optimal.reached.then_some(optimal.path_length_m).filter(|l| *l > 0.0),
        command: data.command(pair, max_time_s),
        ehpf,
        dstar_lite,
        optimal,
        field,
        ratios,
        svg,
    })
}

/// Where a pair came from: its `.scen` line (and the `.scen`'s optimum) or its component.
fn origin_of(data: &MapSetData, pair: &Pair) -> (String, Option<f64>) {
    match &pair.origin {
        PairOrigin::Scen { line, optimal_m } => {
            let scen = match data.set.source {
                crate::pairs::MapSource::MovingAi { scen, .. } => scen,
                crate::pairs::MapSource::Ros { yaml } => yaml,
            };
            (format!("{scen} line {line}"), Some(*optimal_m))
        }
        PairOrigin::Component { cells } => (format!("component of {cells} cells"), None),
    }
}

impl Ratios {
    /// The length ratios of one pair (each `None` where a side did not reach).
    fn of(ehpf: &EhpfRow, dstar: &BaselineRow, optimal: &BaselineRow, field: &BaselineRow) -> Self {
        let ratio = |num: Option<f64>, den: Option<f64>| match (num, den) {
            (Some(a), Some(b)) if b > 0.0 => Some(a / b),
            _ => None,
        };
        let opt = optimal.reached.then_some(optimal.path_length_m).filter(|l| *l > 0.0);
        let first = (ehpf.first_status == Outcome::Reached).then_some(ehpf.first_path_length_m);
        let last = ehpf.reached.then_some(ehpf.path_length_m);
        let dstar_len = dstar.reached.then_some(dstar.path_length_m);
        let field_len = field.reached.then_some(field.path_length_m);
        Ratios {
            first_over_optimal: ratio(first, opt),
            final_over_optimal: ratio(last, opt),
            dstar_over_optimal: ratio(dstar_len, opt),
            first_over_dstar: ratio(first, dstar_len),
            field_over_optimal: ratio(field_len, opt),
        }
    }
}

/// EHPF's row from its run report.
fn ehpf_row(report: &crate::report::RunReport, host_s: f64) -> EhpfRow {
    let attempts: Vec<AttemptRow> = report
        .attempts
        .iter()
        .map(|a| AttemptRow {
            status: a.metrics.status,
            path_length_m: a.metrics.path_length_m,
            sim_time_s: a.metrics.sim_time_s,
            collisions: a.metrics.collisions,
            min_clearance_m: a.metrics.min_clearance_m,
        })
        .collect();
    let first = attempts.first();
    let reached_lengths =
        || attempts.iter().enumerate().filter(|(_, a)| a.status == Outcome::Reached);
    let best_attempt = reached_lengths()
        .min_by(|a, b| a.1.path_length_m.total_cmp(&b.1.path_length_m))
        .map(|(i, _)| i);
    let final_longer_than_earlier = report.metrics.reached
        && reached_lengths()
            .take(attempts.len().saturating_sub(1))
            .any(|(_, a)| report.metrics.path_length_m > a.path_length_m + 1e-3);
    EhpfRow {
        status: report.metrics.status,
        reached: report.metrics.reached,
        first_status: first.map_or(Outcome::Fault, |a| a.status),
        first_path_length_m: first.map_or(0.0, |a| a.path_length_m),
        path_length_m: report.metrics.path_length_m,
        best_attempt,
        final_longer_than_earlier,
        collisions: report.metrics.collisions,
        min_clearance_m: report.metrics.min_clearance_m,
        sim_time_s: report.metrics.sim_time_s,
        cycles: report.metrics.cycles,
        host_ms: host_s * 1e3,
        host_us_per_cycle: if report.metrics.cycles == 0 {
            0.0
        } else {
            host_s * 1e6 / report.metrics.cycles as f64
        },
        attempts,
    }
}

/// The pair's picture, as `ehpf-sim run --svg` draws the run, with D* Lite's path and the
/// optimal path added; returns the file written.
fn write_svg(
    dir: &Path,
    world: &crate::world::World<'_>,
    scenario: &Scenario,
    output: &crate::sim::RunOutput,
    report: &crate::report::RunReport,
    dstar_run: &BaselineRun,
    optimal_run: &BaselineRun,
) -> Result<String, String> {
    let len = |r: &BaselineRun| crate::report::path_length_m(&r.path);
    let svg = output
        .picture(world, scenario, report)
        .path(&format!("D* Lite: {}, {:.1} m", dstar_run.outcome, len(dstar_run)), &dstar_run.path)
        .path(&format!("optimal (Theta*): {:.1} m", len(optimal_run)), &optimal_run.path)
        .render();
    let path = dir.join(format!("{}.svg", scenario.name));
    std::fs::write(&path, svg).map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    Ok(path.display().to_string())
}

/// Checks, before a long run, that `path` can be written: not a folder, in a folder that
/// exists, writable. Nothing is left behind.
///
/// # Errors
/// One line naming the path and what is wrong.
pub fn check_output_path(path: &Path) -> Result<(), String> {
    let bad = |why: &dyn core::fmt::Display| format!("{}: cannot write: {why}", path.display());
    if path.is_dir() {
        return Err(bad(&"is a folder"));
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !parent.is_dir() {
        return Err(bad(&format_args!("no folder {}", parent.display())));
    }
    if path.exists() {
        std::fs::OpenOptions::new().append(true).open(path).map(drop).map_err(|e| bad(&e))
    } else {
        std::fs::OpenOptions::new().write(true).create_new(true).open(path).map_err(|e| bad(&e))?;
        std::fs::remove_file(path).map_err(|e| bad(&e))
    }
}
