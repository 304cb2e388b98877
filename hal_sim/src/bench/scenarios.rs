//! `ehpf-sim bench scenarios`: every scenario closed loop, timed per firmware step, against
//! the baselines measured in the same run.
//!
//! Where it sits: under [`crate::bench`], on top of the closed loop ([`crate::sim`]) and the
//! baselines, which it takes from [`crate::compare::run_baselines`] (those of
//! [`crate::baseline::ALL`] that are [`Baseline::benched`]). Per-step times are the fastest of
//! [`TIMING_REPEATS`] identical runs: the run is deterministic, so each step does the same
//! work every time, and the fastest keeps the host's scheduling noise out.

use std::time::Instant;

use serde::Serialize;

use crate::baseline::Baseline;
use crate::compare::{optimal_length_m, run_baselines, world_and_setup};
use crate::report::{Outcome, path_length_m};
use crate::scenario::Scenario;
use crate::sim::{self, SimError};

/// Timed repetitions of each benchmark run; a cycle's time is its fastest repetition.
pub const TIMING_REPEATS: usize = 5;

/// One scenario of `ehpf-sim bench scenarios`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioBench {
    /// Scenario name.
    pub name: String,
    /// How the run ended.
    pub status: Outcome,
    /// Attempts run.
    pub attempts: u32,
    /// Simulated time over all attempts, seconds.
    pub sim_time_s: f64,
    /// Control cycles over all attempts.
    pub cycles: u64,
    /// Most SOR sweeps in one cycle.
    pub sweeps_max: u32,
    /// Mean SOR sweeps per cycle.
    pub sweeps_mean: f64,
    /// Mean host wall time of one firmware control step, microseconds (each step timed as
    /// the fastest of [`TIMING_REPEATS`] identical runs).
    pub cycle_wall_mean_us: f64,
    /// Worst host wall time of one firmware control step, microseconds.
    pub cycle_wall_worst_us: f64,
    /// Host wall time of the whole closed-loop run (all attempts, simulator included), ms.
    pub run_wall_ms: f64,
    /// Final path length, metres.
    pub path_length_m: f64,
    /// Optimal length (Theta*), metres.
    pub optimal_length_m: f64,
    /// Baselines measured in the same run.
    pub baselines: Vec<BaselineBench>,
}

/// One baseline's cost in the benchmark, and EHPF's against it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BaselineBench {
    /// Baseline name.
    pub name: String,
    /// How it ended.
    pub status: Outcome,
    /// Host wall time of the baseline planner, ms.
    pub wall_ms: f64,
    /// Its path length, metres.
    pub path_length_m: f64,
    /// EHPF's worst control step divided by this planner's wall time.
    pub worst_cycle_ratio: f64,
    /// EHPF's whole run (all attempts) divided by this planner's wall time.
    pub run_ratio: f64,
}

/// Benchmarks one scenario: a timed closed-loop run (per-step wall times), an untimed one
/// (whole-run wall time), and every benched baseline on the same world.
///
/// # Errors
/// One line naming the scenario and the setting at fault.
pub fn bench_scenario(scenario: &Scenario) -> Result<ScenarioBench, String> {
    let (world, setup) = world_and_setup(scenario)?;
    let fail = |e: SimError| format!("{}: {e}", scenario.source);
    // Warm the caches once, then measure the whole run.
    let _ = sim::run_digest(&world, &setup).map_err(fail)?;
    let t = Instant::now();
    let (summary, _) = sim::run_digest(&world, &setup).map_err(fail)?;
    let run_wall_s = t.elapsed().as_secs_f64();
    let steps = fastest_steps_ns(|| sim::run_timed(&world, &setup).map(|(_, t)| t.steps_ns))
        .map_err(fail)?;
    let mean_us = steps.iter().sum::<u64>() as f64 / steps.len().max(1) as f64 * 1e-3;
    let worst_us = steps.iter().copied().max().unwrap_or(0) as f64 * 1e-3;
    let run = sim::run_recorded(&world, &setup).map_err(fail)?;
    let report = run.report(&world).metrics;
    let total_sweeps: u64 =
        run.recorder.attempts.iter().filter_map(|a| a.summary).map(|s| s.total_sweeps).sum();
    let timed = run_baselines(&world, &setup, Baseline::benched);
    let optimal = optimal_length_m(timed.iter().map(|t| &t.run));
    let baselines = timed
        .iter()
        .map(|t| BaselineBench {
            name: t.run.name.to_string(),
            status: t.run.outcome,
            wall_ms: t.wall_s * 1e3,
            path_length_m: path_length_m(&t.run.path),
            worst_cycle_ratio: worst_us * 1e-6 / t.wall_s,
            run_ratio: run_wall_s / t.wall_s,
        })
        .collect();
    Ok(ScenarioBench {
        name: scenario.name.clone(),
        status: report.status,
        attempts: summary.attempts,
        sim_time_s: report.sim_time_s,
        cycles: report.cycles,
        sweeps_max: report.max_sor_sweeps_per_cycle,
        sweeps_mean: total_sweeps as f64 / report.cycles.max(1) as f64,
        cycle_wall_mean_us: mean_us,
        cycle_wall_worst_us: worst_us,
        run_wall_ms: run_wall_s * 1e3,
        path_length_m: report.path_length_m,
        optimal_length_m: optimal,
        baselines,
    })
}

/// Each step's time as the fastest over [`TIMING_REPEATS`] runs of `timed_run` (which returns
/// every step's nanoseconds, in order).
fn fastest_steps_ns<E>(mut timed_run: impl FnMut() -> Result<Vec<u64>, E>) -> Result<Vec<u64>, E> {
    let mut steps: Vec<u64> = Vec::new();
    for _ in 0..TIMING_REPEATS {
        let run = timed_run()?;
        if steps.is_empty() {
            steps = run;
        } else {
            for (best, t) in steps.iter_mut().zip(run) {
                *best = (*best).min(t);
            }
        }
    }
    Ok(steps)
}

/// The scenario benchmark as a table, with the targets checked.
pub fn bench_table(rows: &[ScenarioBench]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<22} {:<11} {:>8} {:>6} {:>10} {:>16} {:>9} {:>13}",
        "scenario", "status", "sim s", "cycles", "sweeps", "step wall us", "run ms", "len/opt"
    );
    let _ = writeln!(
        s,
        "{:<22} {:<11} {:>8} {:>6} {:>10} {:>16} {:>9} {:>13}",
        "", "", "", "", "max/mean", "mean/worst", "", ""
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<22} {:<11} {:>8.1} {:>6} {:>4}/{:<5.2} {:>7.1}/{:<8.1} {:>9.1} {:>6.2}/{:<6.2}",
            r.name,
            r.status.as_str(),
            r.sim_time_s,
            r.cycles,
            r.sweeps_max,
            r.sweeps_mean,
            r.cycle_wall_mean_us,
            r.cycle_wall_worst_us,
            r.run_wall_ms,
            r.path_length_m,
            r.optimal_length_m
        );
    }
    let _ =
        writeln!(s, "\nbaselines in the same run (wall ms; EHPF worst step / it; EHPF run / it):");
    for r in rows {
        let line: Vec<String> = r
            .baselines
            .iter()
            .map(|b| {
                format!(
                    "{} {} {:.1} ms ({:.3}x, {:.2}x)",
                    b.name,
                    b.status.as_str(),
                    b.wall_ms,
                    b.worst_cycle_ratio,
                    b.run_ratio
                )
            })
            .collect();
        let _ = writeln!(s, "  {:<22} {}", r.name, line.join("; "));
    }
    let worst = rows.iter().map(|r| r.cycle_wall_worst_us).fold(0.0, f64::max);
    let _ = writeln!(
        s,
        "\ntarget: worst control step on the 64x64 grid under 1 ms: {:.1} us, {}",
        worst,
        if worst < 1000.0 { "met" } else { "NOT met" }
    );
    if let Some(p) = rows.iter().find(|r| r.name == "paper-single-obstacle") {
        let _ = writeln!(
            s,
            "target: the whole paper scenario under 1 s of wall time: {:.1} ms, {}",
            p.run_wall_ms,
            if p.run_wall_ms < 1000.0 { "met" } else { "NOT met" }
        );
    }
    s
}
