//! Whole runs on the host: the runners, what a recorded run gives back, and its JSON report,
//! summary and picture.
//!
//! Where it sits: on top of the loop ([`super::Simulation`]), `std` only. [`run_observed`] is
//! the one place a run is built (the simulation core, the boxed 64×64 control loop, the
//! simulation); [`run_digest`], [`run_timed`] and [`run_recorded`] choose what to keep. A
//! [`RunOutput`] is measured into the report by [`crate::report`], summarised for `ehpf-sim
//! run` and drawn by [`crate::svg`].

use core::cell::RefCell;
use std::fmt::Write as _;

use firmware::control::{ControlLoop, Phase, Profiler};

use super::{
    AttemptEnd, AttemptSummary, Observer, PathDigest, Recorder, RunSummary, SimError, SimSetup,
    Simulation,
};
use crate::learned::LearnedState;
use crate::report::{self, AttemptReport, Outcome, RunReport};
use crate::scenario::Scenario;
use crate::svg;
use crate::world::{When, World};

/// A finished run: its summary and everything recorded.
#[derive(Debug)]
pub struct RunOutput {
    /// The run's totals.
    pub summary: RunSummary,
    /// Every attempt's log.
    pub recorder: Recorder,
    /// The setup it ran.
    pub setup: SimSetup,
    /// The path digest (bit-for-bit identity of the driven path).
    pub digest: PathDigest,
    /// The firmware's per-plan sweep bound.
    pub max_sweeps_per_plan: u32,
}

impl RunOutput {
    /// The JSON run report (DESIGN.md's keys), measured in `world` as it stood at each
    /// cycle, `reached` judged on the true position ([`RunOutput::outcome`]).
    pub fn report(&self, world: &World<'_>) -> RunReport {
        let radius = f64::from(self.setup.config.robot_radius_m);
        let attempts: Vec<AttemptReport> = self
            .recorder
            .attempts
            .iter()
            .map(|log| {
                let path = log.path();
                let whens: Vec<When> = log.cycles.iter().map(|c| c.when).collect();
                let at = |i: usize| whens.get(i).copied().unwrap_or(When::START);
                let m = report::measure_path_with(&path, radius, |i, p| {
                    f64::from(world.clearance_at(p, at(i)))
                });
                let s = log.summary.unwrap_or(AttemptSummary::new(0, 0));
                AttemptReport {
                    world_changed: Some(s.world_changed),
                    ..AttemptReport::new(
                        self.outcome(&s),
                        path,
                        m,
                        s.collisions,
                        s.sim_time_s(),
                        u64::from(s.cycles),
                        s.max_sweeps,
                    )
                    .with_odometry_error(f64::from(s.odometry_error_m))
                }
            })
            .collect();
        RunReport::from_attempts(attempts).unwrap_or_else(|| {
            // No attempt ran: a fault with nothing driven.
            let empty = report::measure_path(&[], radius, |_| 0.0);
            let nothing = AttemptReport::new(Outcome::Fault, Vec::new(), empty, 0, 0.0, 0, 0);
            RunReport::empty(nothing.metrics)
        })
    }

    /// How an attempt ended, judged on the true position: the firmware's `Reached` counts only
    /// with the robot's true centre within the firmware's `goal_tolerance_m` of the goal;
    /// farther away the firmware was lost and the attempt is a `Fault`.
    pub fn outcome(&self, s: &AttemptSummary) -> Outcome {
        match s.end {
            Some(AttemptEnd::Reached) if self.at_goal(s) => Outcome::Reached,
            Some(AttemptEnd::Reached | AttemptEnd::Fault) => Outcome::Fault,
            Some(AttemptEnd::Unreachable) => Outcome::Unreachable,
            Some(AttemptEnd::Interrupted) => Outcome::Interrupted,
            Some(AttemptEnd::Timeout) | None => Outcome::Timeout,
        }
    }

    /// Whether the attempt's last true position is within the goal tolerance.
    fn at_goal(&self, s: &AttemptSummary) -> bool {
        s.goal_distance_m <= self.setup.config.goal_tolerance_m
    }

    /// The picture of the run, like the paper's Figs. 8–10: the world with start and goal; the
    /// local potential field of the first recorded planning step as a heat map with its
    /// streamline and q_s, q_p (Fig. 8); the sensed region Ω_s and the sonar rays at the other
    /// recorded planning steps; and every attempt's driven path in its own colour with a legend
    /// (Figs. 9–10).
    pub fn picture<'a>(
        &self,
        world: &'a World<'a>,
        scenario: &Scenario,
        report: &RunReport,
    ) -> svg::Picture<'a> {
        let run = self;
        let attempts = run.recorder.attempts.len();
        let mut pic = svg::Picture::for_scenario(world, scenario).title(&format!(
            "{}: EHPF, {} attempt{}, {}",
            scenario.name,
            attempts,
            if attempts == 1 { "" } else { "s" },
            report.metrics.status
        ));
        // What the robot knew when its last attempt ended, under everything else.
        if let Some(m) = run.recorder.attempts.iter().rev().find_map(|a| a.memory.as_ref()) {
            pic = pic.memory(m.origin, m.cell_m, m.side, m.side, &m.beliefs);
        }
        let snapshots: Vec<_> =
            run.recorder.attempts.iter().flat_map(|a| a.snapshots.iter()).collect();
        let range = run.setup.config.sonar_range_m + run.setup.config.sonar_mount_radius_m;
        for (i, snap) in snapshots.iter().enumerate() {
            if i == 0 {
                pic = pic
                    .heat_map(snap.origin, snap.cell_m, snap.width, snap.height, &snap.potentials)
                    .streamline(&snap.streamline);
            } else {
                pic =
                    pic.grid_kinds(snap.origin, snap.cell_m, snap.width, snap.height, &snap.kinds);
            }
            pic = pic.sonar_rays(snap.pose, &snap.rays, range).marker(
                snap.plan.target,
                &format!("q_p{} ({:?})", snap.plan.index, snap.plan.case).to_lowercase(),
            );
            if i == 0 {
                pic = pic.marker(snap.plan.start, &format!("q_s{}", snap.plan.index));
            }
        }
        for (i, a) in report.attempts.iter().enumerate() {
            let m = &a.metrics;
            pic = pic.path(
                &format!("attempt {}: {}, {:.1} m", i + 1, m.status, m.path_length_m),
                &a.path,
            );
        }
        pic
    }

    /// The human summary of the run for `ehpf-sim run`: the totals, then one line per attempt.
    pub fn summary(&self, name: &str, report: &RunReport) -> String {
        let run = self;
        let mut s = String::new();
        let r = &report.metrics;
        let _ = writeln!(
            s,
            "{name}: {} after {} attempt(s); final path {:.2} m, {} collision(s), min clearance \
             {:.3} m, {} sharp turn(s), max turn {:.0} deg; {:.1} s simulated, {} cycles, at most \
             {} SOR sweeps in a cycle; odometry off by {:.3} m at the end",
            r.status,
            report.attempts.len(),
            r.path_length_m,
            r.collisions,
            r.min_clearance_m,
            r.sharp_turns,
            r.max_heading_change_deg,
            r.sim_time_s,
            r.cycles,
            r.max_sor_sweeps_per_cycle,
            r.odometry_error_m
        );
        for (i, (a, log)) in report.attempts.iter().zip(&run.recorder.attempts).enumerate() {
            let (m, summary) = (&a.metrics, log.summary);
            let mean = summary.map_or(0.0, |s| s.total_sweeps as f64 / f64::from(s.cycles.max(1)));
            let plans = summary.map_or(0, |s| s.plans);
            let stops = summary.map_or(0, |s| s.too_close_stops);
            // A claimed arrival away from the goal: say how far the robot truly was.
            let lost = summary
                .filter(|s| s.end == Some(AttemptEnd::Reached) && !run.at_goal(s))
                .map(|s| {
                    format!(
                        "  (stopped believing it had arrived, {:.2} m from the goal)",
                        s.goal_distance_m
                    )
                })
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "  attempt {}: {:<11} {:6.2} m {:7.1} s {:5} cycles  sweeps max {:3} mean {:5.2}  \
                 collisions {}  clearance {:.3} m  sharp turns {}  plans {}  too-close stops {}  \
                 odometry error {:.3} m{lost}",
                i + 1,
                m.status.as_str(),
                m.path_length_m,
                m.sim_time_s,
                m.cycles,
                m.max_sor_sweeps_per_cycle,
                mean,
                m.collisions,
                m.min_clearance_m,
                m.sharp_turns,
                plans,
                stops,
                m.odometry_error_m
            );
            if a.world_changed == Some(true) {
                let _ = writeln!(
                    s,
                    "    the world changed: a leg of the learned route was found blocked where it \
                     had been seen free"
                );
            }
        }
        s
    }
}

/// Wall time of every firmware step (from entering `Sense` to `Idle`), for the benchmark.
#[derive(Debug, Default)]
pub struct StepTimer {
    started: Option<std::time::Instant>,
    /// Nanoseconds of each step, in order.
    pub steps_ns: Vec<u64>,
}

impl Profiler for StepTimer {
    fn enter(&mut self, phase: Phase) {
        match phase {
            Phase::Sense => self.started = Some(std::time::Instant::now()),
            Phase::Idle => {
                if let Some(t) = self.started.take() {
                    let ns = u64::try_from(t.elapsed().as_nanos()).unwrap_or(u64::MAX);
                    self.steps_ns.push(ns);
                }
            }
            Phase::Setup | Phase::Route | Phase::Solve | Phase::Trace | Phase::Follow => {}
        }
    }
}

/// Runs `setup` in `world` on the firmware's default 64×64 grid, telling `observer` every
/// cycle and attempt's end and `profiler` each phase of every firmware step.
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built.
pub fn run_observed<O: Observer<64, 64>, F: Profiler>(
    world: &World<'_>,
    setup: &SimSetup,
    observer: &mut O,
    profiler: &mut F,
) -> Result<RunSummary, SimError> {
    run_observed_until(world, setup, observer, profiler, || false)
}

/// [`run_observed`], asking `stop` before every cycle ([`Simulation::run_until`]: once it
/// says `true` the run ends `Interrupted` with what it has).
///
/// A robot whose devices cannot start (no transducer answers, a motor refuses its safe
/// state: only possible with faults, as a validated scenario is within the hardware's
/// bounds) is a run that ends as a `Fault` at once, with one attempt of no cycles.
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built for any other reason.
pub fn run_observed_until<O: Observer<64, 64>, F: Profiler>(
    world: &World<'_>,
    setup: &SimSetup,
    observer: &mut O,
    profiler: &mut F,
    stop: impl FnMut() -> bool,
) -> Result<RunSummary, SimError> {
    run_learning(world, setup, observer, profiler, stop, None, None).map(|(summary, _)| summary)
}

/// The whole run of [`run_observed_until`], the first attempt started from `load` (what an
/// earlier run learned) when given; with `keep` (the fingerprint to tag it with) returns also
/// what this run learned (`None` when no attempt reached the goal). Without it nothing is
/// copied out.
fn run_learning<O: Observer<64, 64>, F: Profiler>(
    world: &World<'_>,
    setup: &SimSetup,
    observer: &mut O,
    profiler: &mut F,
    stop: impl FnMut() -> bool,
    load: Option<&LearnedState>,
    keep: Option<u64>,
) -> Result<(RunSummary, Option<LearnedState>), SimError> {
    let core = RefCell::new(setup.core(world));
    // The loop and its grids are ~58 KB: keep them off a small test-thread stack.
    let mut control = Box::new(ControlLoop::<64, 64>::empty());
    let mut sim = match Simulation::new(&core, &mut control, setup) {
        Ok(sim) => sim,
        Err(e @ (SimError::Sonar | SimError::Motor)) => {
            log::warn!("the robot cannot start ({e}): the run ends as a fault");
            let summary =
                AttemptSummary { end: Some(AttemptEnd::Fault), ..AttemptSummary::new(1, 0) };
            observer.on_attempt_end(&summary, &control);
            let summary = RunSummary {
                end: AttemptEnd::Fault,
                attempts: 1,
                cycles: 0,
                time_us: 0,
                collisions: 0,
                max_sweeps: 0,
            };
            return Ok((summary, None));
        }
        Err(e) => return Err(e),
    };
    if let Some(l) = load {
        sim.adopt_learned(&l.path, l.memory_cell_m, l.origin, &l.memory)?;
    }
    let summary = sim.run_until(observer, profiler, stop);
    let learned = keep.and_then(|fingerprint| {
        sim.control().learned().map(|l| LearnedState::from_learned(&l, fingerprint))
    });
    Ok((summary, learned))
}

/// Runs `setup` in `world` keeping only the path digest: the cheapest whole run (what
/// the wall-time benchmark measures) and the bit-for-bit fingerprint.
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built.
pub fn run_digest(
    world: &World<'_>,
    setup: &SimSetup,
) -> Result<(RunSummary, PathDigest), SimError> {
    let mut digest = PathDigest::new();
    let summary = run_observed(world, setup, &mut digest, &mut ())?;
    Ok((summary, digest))
}

/// Runs `setup` in `world` timing every firmware step.
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built.
pub fn run_timed(world: &World<'_>, setup: &SimSetup) -> Result<(RunSummary, StepTimer), SimError> {
    let mut timer = StepTimer::default();
    let summary = run_observed(world, setup, &mut (), &mut timer)?;
    Ok((summary, timer))
}

/// Runs `setup` in `world` on the firmware's default 64×64 grid, recording everything.
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built.
pub fn run_recorded(world: &World<'_>, setup: &SimSetup) -> Result<RunOutput, SimError> {
    run_recorded_with(world, setup, Recorder::new())
}

/// [`run_recorded`] with a recorder of the caller's (e.g. other snapshot choices).
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built.
pub fn run_recorded_with(
    world: &World<'_>,
    setup: &SimSetup,
    recorder: Recorder,
) -> Result<RunOutput, SimError> {
    run_recorded_until(world, setup, recorder, || false)
}

/// [`run_recorded_with`], asking `stop` before every cycle: once it says `true` the run ends
/// `Interrupted` and the output holds everything recorded until then (`ehpf-sim run` on
/// Ctrl-C).
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built.
pub fn run_recorded_until(
    world: &World<'_>,
    setup: &SimSetup,
    recorder: Recorder,
    stop: impl FnMut() -> bool,
) -> Result<RunOutput, SimError> {
    recorded(world, setup, recorder, stop, None, None).map(|(output, _)| output)
}

/// [`run_recorded_until`], the first attempt started from `load` (what an earlier run
/// learned, `ehpf-sim run --load-learned`) when given; returns also what this run learned,
/// tagged with the scenario's `fingerprint` ([`crate::learned::fingerprint`]), `None` when
/// no attempt reached the goal.
///
/// # Errors
/// A [`SimError`] if the simulation cannot be built or the loop refuses `load`.
pub fn run_recorded_learning(
    world: &World<'_>,
    setup: &SimSetup,
    recorder: Recorder,
    stop: impl FnMut() -> bool,
    load: Option<&LearnedState>,
    fingerprint: u64,
) -> Result<(RunOutput, Option<LearnedState>), SimError> {
    recorded(world, setup, recorder, stop, load, Some(fingerprint))
}

/// The recorded run of [`run_recorded_learning`], what was learned kept only with `keep`.
fn recorded(
    world: &World<'_>,
    setup: &SimSetup,
    recorder: Recorder,
    stop: impl FnMut() -> bool,
    load: Option<&LearnedState>,
    keep: Option<u64>,
) -> Result<(RunOutput, Option<LearnedState>), SimError> {
    let mut observers = (recorder, PathDigest::new());
    let (summary, learned) = run_learning(world, setup, &mut observers, &mut (), stop, load, keep)?;
    let (recorder, digest) = observers;
    let output = RunOutput {
        summary,
        recorder,
        setup: *setup,
        digest,
        max_sweeps_per_plan: setup.config.max_sweeps_per_plan,
    };
    Ok((output, learned))
}
