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

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::baseline::{self, BaselineRun};
use crate::dstar::{self, DStarConfig};
use crate::pairs::{MAP_SETS, MapSet, MapSetData, Pair, PairOrigin, PairRules};
use crate::report::{AttemptReport, Outcome};
use crate::scenario::Scenario;
use crate::sim::SimSetup;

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

/// Mean, median and worst (largest) of a ratio over the pairs where it exists.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stat {
    /// Pairs it was measured on.
    pub n: usize,
    /// Mean (`null` when n = 0).
    pub mean: Option<f64>,
    /// Median.
    pub median: Option<f64>,
    /// Largest.
    pub worst: Option<f64>,
}

impl Stat {
    /// The statistics of `values`.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        if n == 0 {
            return Self { n, mean: None, median: None, worst: None };
        }
        let median = if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) };
        Self {
            n,
            mean: Some(v.iter().sum::<f64>() / n as f64),
            median: Some(median),
            worst: v.last().copied(),
        }
    }
}

/// One attempt of EHPF as the benchmark keeps it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AttemptRow {
    /// How it ended.
    pub status: Outcome,
    /// Driven length, metres.
    pub path_length_m: f64,
    /// Simulated time, seconds.
    pub sim_time_s: f64,
    /// Collisions the simulator stopped.
    pub collisions: u32,
    /// Smallest gap between the robot's disk and an obstacle, metres.
    pub min_clearance_m: f64,
}

/// EHPF on one pair.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EhpfRow {
    /// The final attempt's status (the run's, as `ehpf-sim run` reports it).
    pub status: Outcome,
    /// Whether the final attempt reached the goal.
    pub reached: bool,
    /// The first attempt's status.
    pub first_status: Outcome,
    /// The first attempt's length, metres.
    pub first_path_length_m: f64,
    /// The final attempt's length, metres.
    pub path_length_m: f64,
    /// Index (from 0) of the shortest attempt that reached the goal.
    pub best_attempt: Option<usize>,
    /// Whether the final attempt reached and is longer (by over 1 mm) than an earlier
    /// attempt that reached.
    pub final_longer_than_earlier: bool,
    /// Collisions over all attempts.
    pub collisions: u32,
    /// Smallest clearance over all attempts, metres.
    pub min_clearance_m: f64,
    /// Simulated time over all attempts, seconds.
    pub sim_time_s: f64,
    /// Control cycles over all attempts.
    pub cycles: u64,
    /// Host wall time of the closed loop, milliseconds.
    pub host_ms: f64,
    /// Host wall time per control cycle, microseconds.
    pub host_us_per_cycle: f64,
    /// Every attempt.
    pub attempts: Vec<AttemptRow>,
}

/// A baseline on one pair.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BaselineRow {
    /// How it ended.
    pub status: Outcome,
    /// Whether it reached the goal.
    pub reached: bool,
    /// Path length, metres.
    pub path_length_m: f64,
    /// Contacts along its path (clearance ≤ 0).
    pub collisions: u32,
    /// Smallest clearance along its path, metres.
    pub min_clearance_m: f64,
    /// The path driven at the robot's top speed, seconds.
    pub sim_time_s: f64,
    /// Its work: vertex expansions (searches) or descent steps.
    pub work: u64,
    /// Host wall time, milliseconds.
    pub host_ms: f64,
    /// What happened.
    pub note: String,
}

impl BaselineRow {
    fn new(run: &BaselineRun, report: &AttemptReport, host_s: f64) -> Self {
        Self {
            status: run.outcome,
            reached: report.metrics.reached,
            path_length_m: report.metrics.path_length_m,
            collisions: report.metrics.collisions,
            min_clearance_m: report.metrics.min_clearance_m,
            sim_time_s: report.metrics.sim_time_s,
            work: run.steps,
            host_ms: host_s * 1e3,
            note: run.note.clone(),
        }
    }
}

/// Ratios of one pair (`null` where either side did not reach).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Ratios {
    /// EHPF's first attempt / optimal.
    pub first_over_optimal: Option<f64>,
    /// EHPF's final attempt / optimal.
    pub final_over_optimal: Option<f64>,
    /// D* Lite / optimal.
    pub dstar_over_optimal: Option<f64>,
    /// EHPF's first attempt / D* Lite.
    pub first_over_dstar: Option<f64>,
    /// The whole-map field / optimal.
    pub field_over_optimal: Option<f64>,
}

/// One pair: where it is, and every planner on it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairRow {
    /// The map set.
    pub set: String,
    /// Index within the set.
    pub index: usize,
    /// The run's seed.
    pub seed: u64,
    /// Start `[x, y]`, metres.
    pub start: [f32; 2],
    /// Start heading, degrees.
    pub heading_deg: u32,
    /// Goal `[x, y]`, metres.
    pub goal: [f32; 2],
    /// Straight-line distance, metres.
    pub separation_m: f64,
    /// Gap between the robot's disk at the start and the nearest obstacle, metres.
    pub start_clearance_m: f64,
    /// `"<scen file> line N"` or `"component of N cells"`.
    pub origin: String,
    /// The `.scen` file's optimal length (octile), metres (MovingAI only).
    pub scen_optimal_m: Option<f64>,
    /// Theta*'s length on the inflated raster, metres.
    pub optimal_length_m: Option<f64>,
    /// The command that runs this pair alone.
    pub command: String,
    /// EHPF.
    pub ehpf: EhpfRow,
    /// D* Lite in unknown terrain.
    pub dstar_lite: BaselineRow,
    /// Theta* with the whole map.
    pub optimal: BaselineRow,
    /// The whole-map harmonic field.
    pub field: BaselineRow,
    /// Length ratios.
    pub ratios: Ratios,
    /// The SVG written for it.
    pub svg: Option<String>,
}

/// One map set's results.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SetRow {
    /// The set's name (`"all"` for the total).
    pub name: String,
    /// Its map file (empty for the total).
    pub map: String,
    /// Metres per cell given to the loader (MovingAI).
    pub resolution_m: Option<f32>,
    /// Pairs run.
    pub pairs: usize,
    /// Pairs whose final EHPF attempt reached the goal.
    pub ehpf_reached: usize,
    /// Pairs D* Lite reached.
    pub dstar_reached: usize,
    /// Pairs the whole-map field reached.
    pub field_reached: usize,
    /// Pairs Theta* reached (all, by construction).
    pub optimal_reached: usize,
    /// `ehpf_reached / pairs`.
    pub ehpf_success: f64,
    /// `dstar_reached / pairs`.
    pub dstar_success: f64,
    /// EHPF's final statuses, counted.
    pub ehpf_status: BTreeMap<String, usize>,
    /// Collisions over every EHPF attempt.
    pub ehpf_collisions: u32,
    /// Contacts along D* Lite's paths.
    pub dstar_collisions: u32,
    /// EHPF first attempt / optimal.
    pub first_over_optimal: Stat,
    /// EHPF final attempt / optimal.
    pub final_over_optimal: Stat,
    /// D* Lite / optimal.
    pub dstar_over_optimal: Stat,
    /// EHPF first attempt / D* Lite.
    pub first_over_dstar: Stat,
    /// Whole-map field / optimal.
    pub field_over_optimal: Stat,
    /// Runs whose final attempt is longer than an earlier one.
    pub final_longer_than_earlier: usize,
    /// EHPF simulated time over all pairs and attempts, seconds.
    pub ehpf_sim_time_s: f64,
    /// D* Lite's paths at top speed, seconds.
    pub dstar_sim_time_s: f64,
    /// EHPF control cycles over all pairs and attempts.
    pub ehpf_cycles: u64,
    /// EHPF host wall time per control cycle over the set, microseconds.
    pub host_us_per_cycle: f64,
    /// Host wall time of the set (loading, sampling and every planner), seconds.
    pub host_s: f64,
}

impl SetRow {
    fn of(name: &str, set: Option<&MapSet>, rows: &[&PairRow], host_s: f64) -> Self {
        let count = |f: &dyn Fn(&PairRow) -> bool| rows.iter().filter(|r| f(r)).count();
        let n = rows.len();
        let mut ehpf_status = BTreeMap::new();
        for r in rows {
            *ehpf_status.entry(r.ehpf.status.as_str().to_string()).or_insert(0) += 1;
        }
        let stat =
            |f: &dyn Fn(&Ratios) -> Option<f64>| Stat::of(rows.iter().filter_map(|r| f(&r.ratios)));
        let cycles: u64 = rows.iter().map(|r| r.ehpf.cycles).sum();
        let host_ms: f64 = rows.iter().map(|r| r.ehpf.host_ms).sum();
        let (ehpf_reached, dstar_reached) =
            (count(&|r| r.ehpf.reached), count(&|r| r.dstar_lite.reached));
        let share = |k: usize| if n == 0 { 0.0 } else { k as f64 / n as f64 };
        Self {
            name: name.to_string(),
            map: set.map_or_else(String::new, |s| s.map_file().to_string()),
            resolution_m: set.and_then(MapSet::resolution_m),
            pairs: n,
            ehpf_reached,
            dstar_reached,
            field_reached: count(&|r| r.field.reached),
            optimal_reached: count(&|r| r.optimal.reached),
            ehpf_success: share(ehpf_reached),
            dstar_success: share(dstar_reached),
            ehpf_status,
            ehpf_collisions: rows.iter().map(|r| r.ehpf.collisions).sum(),
            dstar_collisions: rows.iter().map(|r| r.dstar_lite.collisions).sum(),
            first_over_optimal: stat(&|r| r.first_over_optimal),
            final_over_optimal: stat(&|r| r.final_over_optimal),
            dstar_over_optimal: stat(&|r| r.dstar_over_optimal),
            first_over_dstar: stat(&|r| r.first_over_dstar),
            field_over_optimal: stat(&|r| r.field_over_optimal),
            final_longer_than_earlier: count(&|r| r.ehpf.final_longer_than_earlier),
            ehpf_sim_time_s: rows.iter().map(|r| r.ehpf.sim_time_s).sum(),
            dstar_sim_time_s: rows.iter().map(|r| r.dstar_lite.sim_time_s).sum(),
            ehpf_cycles: cycles,
            host_us_per_cycle: if cycles == 0 { 0.0 } else { host_ms * 1e3 / cycles as f64 },
            host_s,
        }
    }
}

/// The rules the pairs were drawn by, as the JSON states them.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RulesRow {
    /// Robot radius δ, metres.
    pub radius_m: f32,
    /// Cell of the inflated raster, metres.
    pub raster_m: f32,
    /// Least start–goal distance, metres.
    pub min_separation_m: f32,
    /// ROS starts and goals at least δ + this from obstacles, metres.
    pub margin_m: f32,
    /// D* Lite's sensing range, metres.
    pub dstar_range_m: f32,
    /// D* Lite's rays per scan.
    pub dstar_rays: u32,
}

/// The whole benchmark: what `--json` writes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MapsBench {
    /// `"maps"`.
    pub suite: &'static str,
    /// Whether this was the `--quick` sample.
    pub quick: bool,
    /// Seed of the pair draws.
    pub seed: u64,
    /// Pairs per set.
    pub pairs_per_set: usize,
    /// How pairs were drawn and sensed.
    pub rules: RulesRow,
    /// One object per map set, in table order.
    pub sets: Vec<SetRow>,
    /// Every set together.
    pub all: SetRow,
    /// One object per pair.
    pub pairs: Vec<PairRow>,
    /// Host wall time of the whole benchmark, seconds.
    pub host_s: f64,
}

impl MapsBench {
    /// The results as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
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

/// Every planner on one pair.
fn run_pair(data: &MapSetData, pair: &Pair, cfg: &MapsBenchConfig) -> Result<PairRow, String> {
    let scenario = data.scenario(pair).map_err(|e| format!("{}: {e}", pair.name()))?;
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
    let speed = setup.config.max_speed_mps;
    let (start, goal) = (pair.start, pair.goal);

    // EHPF: the closed loop of `ehpf-sim run`.
    let t = Instant::now();
    let output = crate::sim::run_recorded(&world, &setup)
        .map_err(|e| format!("{}: {}: {e}", pair.name(), scenario.source))?;
    let ehpf_s = t.elapsed().as_secs_f64();
    let report = output.report(&world);
    let ehpf = ehpf_row(&report, ehpf_s);

    let timed = |f: &dyn Fn() -> BaselineRun| {
        let t = Instant::now();
        let run = f();
        (run, t.elapsed().as_secs_f64())
    };
    let dcfg = DStarConfig {
        radius_m: radius,
        sensor_range_m: setup.config.sonar_range_m,
        ..DStarConfig::default()
    };
    let (dstar_run, dstar_s) =
        timed(&|| dstar::dstar_lite(&world, &data.raster, start, goal, &dcfg));
    let (optimal_run, optimal_s) = timed(&|| baseline::theta_star(&data.raster, start, goal));
    let bcfg = crate::baseline::BaselineConfig::for_setup(&setup);
    let (field_run, field_s) = timed(&|| {
        baseline::Baseline::Harmonic(baseline::HarmonicProblem::Neumann)
            .plan(&world, start, goal, &bcfg)
    });
    let measure =
        |run: &BaselineRun, s: f64| BaselineRow::new(run, &run.report(&world, radius, speed), s);
    let dstar_lite = measure(&dstar_run, dstar_s);
    let optimal = measure(&optimal_run, optimal_s);
    let field = measure(&field_run, field_s);

    let opt = optimal.reached.then_some(optimal.path_length_m).filter(|l| *l > 0.0);
    let ratio = |num: Option<f64>, den: Option<f64>| match (num, den) {
        (Some(a), Some(b)) if b > 0.0 => Some(a / b),
        _ => None,
    };
    let first = (ehpf.first_status == Outcome::Reached).then_some(ehpf.first_path_length_m);
    let last = ehpf.reached.then_some(ehpf.path_length_m);
    let dstar_len = dstar_lite.reached.then_some(dstar_lite.path_length_m);
    let field_len = field.reached.then_some(field.path_length_m);
    let ratios = Ratios {
        first_over_optimal: ratio(first, opt),
        final_over_optimal: ratio(last, opt),
        dstar_over_optimal: ratio(dstar_len, opt),
        first_over_dstar: ratio(first, dstar_len),
        field_over_optimal: ratio(field_len, opt),
    };

    let svg = match &cfg.svg_dir {
        Some(dir) => {
            Some(write_svg(dir, &world, &scenario, &output, &report, &dstar_run, &optimal_run)?)
        }
        None => None,
    };
    let (origin, scen_optimal_m) = match &pair.origin {
        PairOrigin::Scen { line, optimal_m } => {
            let scen = match data.set.source {
                crate::pairs::MapSource::MovingAi { scen, .. } => scen,
                crate::pairs::MapSource::Ros { yaml } => yaml,
            };
            (format!("{scen} line {line}"), Some(*optimal_m))
        }
        PairOrigin::Component { cells } => (format!("component of {cells} cells"), None),
    };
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
        optimal_length_m: opt,
        command: data.command(pair),
        ehpf,
        dstar_lite,
        optimal,
        field,
        ratios,
        svg,
    })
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

/// The benchmark as tables: per set, success, safety and time; then the length ratios.
pub fn table(b: &MapsBench) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let rows: Vec<&SetRow> = b.sets.iter().chain(std::iter::once(&b.all)).collect();
    let _ = writeln!(
        s,
        "bench maps{}: {} pair(s) per set, seed {}, δ {} m on a {} m raster; EHPF 3 attempts of \
         600 s; D* Lite senses {} m with {} rays",
        if b.quick { " --quick" } else { "" },
        b.pairs_per_set,
        b.seed,
        b.rules.radius_m,
        b.rules.raster_m,
        b.rules.dstar_range_m,
        b.rules.dstar_rays
    );
    let _ = writeln!(
        s,
        "\n{:<13} {:>5} {:>9} {:>9} {:>9} {:>10} {:>6} {:>9} {:>9} {:>8}",
        "set",
        "pairs",
        "EHPF",
        "D* Lite",
        "field",
        "coll E/D",
        "longer",
        "EHPF s",
        "D* s",
        "us/cyc"
    );
    for r in &rows {
        let frac = |k: usize| format!("{k}/{}", r.pairs);
        let _ = writeln!(
            s,
            "{:<13} {:>5} {:>9} {:>9} {:>9} {:>10} {:>6} {:>9.0} {:>9.0} {:>8.0}",
            r.name,
            r.pairs,
            frac(r.ehpf_reached),
            frac(r.dstar_reached),
            frac(r.field_reached),
            format!("{}/{}", r.ehpf_collisions, r.dstar_collisions),
            r.final_longer_than_earlier,
            r.ehpf_sim_time_s,
            r.dstar_sim_time_s,
            r.host_us_per_cycle
        );
    }
    let _ = writeln!(s, "\nlength ratios, mean / median / worst (n = pairs where both reached):");
    let _ = writeln!(
        s,
        "{:<13} {:>21} {:>21} {:>21} {:>21}",
        "set", "EHPF first/optimal", "EHPF final/optimal", "D* Lite/optimal", "EHPF first/D* Lite"
    );
    let cell = |st: &Stat| match (st.mean, st.median, st.worst) {
        (Some(a), Some(m), Some(w)) => format!("{a:.2} {m:.2} {w:.2} ({})", st.n),
        _ => "-".to_string(),
    };
    for r in &rows {
        let _ = writeln!(
            s,
            "{:<13} {:>21} {:>21} {:>21} {:>21}",
            r.name,
            cell(&r.first_over_optimal),
            cell(&r.final_over_optimal),
            cell(&r.dstar_over_optimal),
            cell(&r.first_over_dstar)
        );
    }
    let _ = writeln!(
        s,
        "\nEHPF/D* Lite/field: pairs reached (EHPF: its final attempt); coll: EHPF collisions / \
         D* Lite contacts; longer: runs whose final attempt is longer than an earlier one; \
         EHPF s: simulated time of all attempts; D* s: its paths at top speed; us/cyc: host \
         time per EHPF control cycle (closed loop); {:.0} s of host time in all",
        b.host_s
    );
    s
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
