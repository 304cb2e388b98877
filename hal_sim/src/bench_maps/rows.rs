//! The benchmark's rows, summaries and table: what `ehpf-sim bench maps` prints and writes
//! with `--json` (one object per map set, one per pair).
//!
//! Where it sits: under [`super`], which runs the pairs; this file only shapes their results.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::baseline::BaselineRun;
use crate::pairs::MapSet;
use crate::report::{AttemptReport, Outcome};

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
    pub(super) fn new(run: &BaselineRun, report: &AttemptReport, host_s: f64) -> Self {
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
    pub(super) fn of(name: &str, set: Option<&MapSet>, rows: &[&PairRow], host_s: f64) -> Self {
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
    /// Simulated seconds an EHPF attempt gets at least ([`MIN_ATTEMPT_S`]).
    pub attempt_min_s: f32,
    /// ... or this many per metre of the pair's optimal path ([`ATTEMPT_S_PER_OPTIMAL_M`]).
    pub attempt_s_per_optimal_m: f32,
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
