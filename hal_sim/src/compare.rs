//! EHPF against the baselines on one world: what `ehpf-sim compare` runs, reports and prints.
//!
//! Where it sits: on top of the closed loop ([`crate::sim`]) and the baselines
//! ([`crate::baseline`]). [`compare`] runs every attempt of EHPF on a scenario — in its own
//! planner mode, then in the other (`guided` and `paper`, reported as `ehpf_paper` or
//! `ehpf_guided`) — then every
//! baseline of [`baseline::ALL`] on the same world with the settings for the same robot
//! ([`BaselineConfig::for_setup`]), timing each; [`crate::report`] measures all of them alike
//! into the [`CompareReport`] (`--json`), and [`compare_table`] prints them. The benchmark
//! ([`crate::bench`]) runs its baselines through the same [`run_baselines`].

use std::time::Instant;

use firmware::config::{Config, PlannerMode};

use crate::baseline::{self, Baseline, BaselineConfig, BaselineRun};
use crate::report::{AttemptReport, CompareReport, Outcome, path_length_m};
use crate::scenario::Scenario;
use crate::sim::{self, SimSetup};
use crate::world::World;

/// EHPF against the baselines on one world: the compare report and the baselines' notes.
#[derive(Debug)]
pub struct Comparison {
    /// The `--json` report.
    pub report: CompareReport,
    /// EHPF run again with the other planner mode (`paper` for a guided scenario, `guided`
    /// for a paper one), as the key it is reported under and its report.
    pub other_mode: (String, crate::report::RunReport),
    /// Each baseline's run (with its note), in table order.
    pub baselines: Vec<BaselineRun>,
    /// Wall time of the EHPF run and of each baseline, seconds, in table order.
    pub wall_s: Vec<(String, f64)>,
}

/// A baseline's run and the host time its planner took.
#[derive(Clone, Debug)]
pub struct TimedRun {
    /// What the baseline did.
    pub run: BaselineRun,
    /// Host wall time of the planner, seconds.
    pub wall_s: f64,
}

/// The world of `scenario` and the closed-loop setup for it.
///
/// # Errors
/// One line naming the scenario and the setting at fault.
pub fn world_and_setup(scenario: &Scenario) -> Result<(World<'_>, SimSetup), String> {
    let world = scenario.world().map_err(|e| e.to_string())?;
    let setup =
        SimSetup::from_scenario(scenario).map_err(|e| format!("{}: {e}", scenario.source))?;
    Ok((world, setup))
}

/// Runs each baseline of [`baseline::ALL`] that `pick` keeps, in order, on `world` from the
/// start of `setup` to its goal, timing each planner.
pub fn run_baselines(
    world: &World<'_>,
    setup: &SimSetup,
    pick: impl Fn(Baseline) -> bool,
) -> Vec<TimedRun> {
    let cfg = BaselineConfig::for_setup(setup);
    let (start, goal) = (setup.start.position, setup.goal);
    baseline::ALL
        .iter()
        .filter(|b| pick(**b))
        .map(|b| {
            let t = Instant::now();
            let run = b.plan(world, start, goal, &cfg);
            TimedRun { run, wall_s: t.elapsed().as_secs_f64() }
        })
        .collect()
}

/// The length of the optimal-length reference among `runs`, if it reached the goal (NaN
/// otherwise).
pub fn optimal_length_m<'r>(runs: impl IntoIterator<Item = &'r BaselineRun>) -> f64 {
    runs.into_iter()
        .find(|r| r.name == Baseline::Optimal.name() && r.outcome == Outcome::Reached)
        .map_or(f64::NAN, |r| path_length_m(&r.path))
}

/// Runs EHPF (every attempt) and every baseline on `scenario`.
///
/// # Errors
/// One line naming the scenario and the setting at fault.
pub fn compare(scenario: &Scenario) -> Result<Comparison, String> {
    let (world, setup) = world_and_setup(scenario)?;
    let t = Instant::now();
    let run = sim::run_recorded(&world, &setup).map_err(|e| format!("{}: {e}", scenario.source))?;
    let mut wall_s = vec![("EHPF".to_string(), t.elapsed().as_secs_f64())];
    let run_report = run.report(&world);
    // The same robot with the other planner: the paper's Steps alone, or guided.
    let other = match setup.config.mode {
        PlannerMode::Guided => PlannerMode::Paper,
        PlannerMode::Paper => PlannerMode::Guided,
    };
    let other_setup = SimSetup { config: Config { mode: other, ..setup.config }, ..setup };
    let other_key = format!("ehpf_{}", mode_name(other));
    let t = Instant::now();
    let other_run =
        sim::run_recorded(&world, &other_setup).map_err(|e| format!("{}: {e}", scenario.source))?;
    wall_s.push((other_key.clone(), t.elapsed().as_secs_f64()));
    let other_report = other_run.report(&world);
    let timed = run_baselines(&world, &setup, |_| true);
    wall_s.extend(timed.iter().map(|t| (t.run.name.to_string(), t.wall_s)));
    let baselines: Vec<BaselineRun> = timed.into_iter().map(|t| t.run).collect();
    let optimal_length_m = optimal_length_m(&baselines);
    let speed = setup.config.max_speed_mps;
    let mut by_name: std::collections::BTreeMap<String, AttemptReport> = baselines
        .iter()
        .map(|b| (b.name.to_string(), b.report(&world, setup.config.robot_radius_m, speed)))
        .collect();
    if let Some(last) = other_report.attempts.last() {
        by_name.insert(other_key.clone(), last.clone());
    }
    Ok(Comparison {
        report: CompareReport { run: run_report, optimal_length_m, baselines: by_name },
        other_mode: (other_key, other_report),
        baselines,
        wall_s,
    })
}

/// The scenario name of a planner mode.
fn mode_name(mode: PlannerMode) -> &'static str {
    match mode {
        PlannerMode::Guided => "guided",
        PlannerMode::Paper => "paper",
    }
}

/// The compare table: one row for each EHPF attempt (in both planner modes) and each
/// baseline, then the notes.
pub fn compare_table(name: &str, c: &Comparison) -> String {
    use std::fmt::Write as _;
    let opt = c.report.optimal_length_m;
    let mut s = String::new();
    let _ = writeln!(s, "{name}: EHPF against whole-map baselines (optimal length {opt:.2} m)");
    let _ = writeln!(
        s,
        "  {:<24} {:<11} {:>8} {:>7} {:>6} {:>9} {:>10} {:>10} {:>9} {:>9}",
        "method",
        "status",
        "length",
        "vs opt",
        "sharp",
        "max turn",
        "clearance",
        "collisions",
        "time",
        "wall"
    );
    let wall = |key: &str| {
        c.wall_s.iter().find(|(k, _)| k == key).map_or(String::from("-"), |(_, w)| {
            if *w < 1.0 { format!("{:.1} ms", w * 1e3) } else { format!("{w:.2} s") }
        })
    };
    let mut row = |label: &str, a: &AttemptReport, wall: String| {
        let m = &a.metrics;
        let _ = writeln!(
            s,
            "  {:<24} {:<11} {:>6.2} m {:>6.2}x {:>6} {:>7.0}° {:>8.3} m {:>10} {:>7.1} s {:>9}",
            label,
            m.status.as_str(),
            m.path_length_m,
            m.path_length_m / opt,
            m.sharp_turns,
            m.max_heading_change_deg,
            m.min_clearance_m,
            m.collisions,
            m.sim_time_s,
            wall
        );
    };
    let n = c.report.run.attempts.len();
    for (i, a) in c.report.run.attempts.iter().enumerate() {
        let w = if i + 1 == n { wall("EHPF") } else { String::new() };
        row(&format!("EHPF attempt {}", i + 1), a, w);
    }
    let (key, other) = &c.other_mode;
    let m = other.attempts.len();
    for (i, a) in other.attempts.iter().enumerate() {
        let w = if i + 1 == m { wall(key) } else { String::new() };
        row(&format!("{key} attempt {}", i + 1), a, w);
    }
    for b in &c.baselines {
        if let Some(a) = c.report.baselines.get(b.name) {
            row(b.name, a, wall(b.name));
        }
    }
    let _ = writeln!(
        s,
        "  (baselines know the whole map; their time is the path driven at top speed, wall is \
         host time of the planner; EHPF wall is all attempts)"
    );
    for b in &c.baselines {
        let _ = writeln!(s, "  {}: {}", b.name, b.note);
    }
    s
}
