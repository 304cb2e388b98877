//! Run metrics and the JSON run report.
//!
//! Where it sits: after the closed loop ([`crate::sim`]) or a baseline planner
//! ([`crate::baseline`]) has produced a path, this module measures it against the world and
//! writes the report DESIGN.md specifies (`ehpf-sim run --json`, `ehpf-sim compare --json`).
//! It knows neither the loop nor the baselines: they call it, and [`crate::compare`] brings
//! their reports together.
//!
//! # How each number is measured
//!
//! - `path_length_m`: the sum of the polyline's segment lengths (f64).
//! - `min_clearance_m`: the smallest gap between the robot's body (a disk of radius δ) and the
//!   nearest obstacle, i.e. `world.clearance(p) − δ`, over points spaced at most
//!   [`CLEARANCE_STEP_M`] apart along the path. Zero or below means contact.
//! - Turns (`max_heading_change_deg`, `sharp_turns`): a path sampled once per control cycle
//!   has jitter at the scale of a cycle and corners that fall between samples, so turns are
//!   measured on the path resampled by arc length every [`TURN_SAMPLE_M`]. At each sample `p`
//!   the turn is the angle between the chord arriving at `p` from the point [`TURN_WINDOW_M`]
//!   of arc length before it and the chord leaving `p` to the point [`TURN_WINDOW_M`] after it
//!   (both clipped at the path's ends; samples whose clipped chords are shorter than half the
//!   window are skipped). A polyline corner of angle θ reads θ at the corner; a circular arc of
//!   radius R reads `TURN_WINDOW_M / R` radians, so with the 0.5 m window a turn is "sharp"
//!   (over 45°) when its radius is under about 0.64 m. `max_heading_change_deg` is the largest
//!   such angle; `sharp_turns` counts the runs of consecutive samples over 45° (one per turn,
//!   however many samples it spans).
//! - `collisions`: counted by the simulator (contacts it stopped, movers included); for a
//!   baseline's path, the number of times the sampled path enters contact (clearance − δ ≤ 0).
//! - In a world that changes (timed shapes, movers), clearance is measured against the world
//!   as it stood when the robot was there ([`measure_path_with`]).
//! - `odometry_error_m`: the distance between where the firmware's odometry believed the
//!   robot was and where it truly was, at the attempt's last control cycle (0 for baselines).
//! - `status` and `reached` are judged on the true position: an attempt is `reached` only when
//!   the firmware stopped there (Step 5) *and* the robot's true centre is within the firmware's
//!   `goal_tolerance_m` (0.15 m by default) of the goal; a firmware that stopped believing it
//!   had arrived while it was farther away was lost, and the attempt is a `fault`.
//! - `interrupted`: the run was stopped from outside (Ctrl-C) and reports what it had.
//!
//! # The report
//!
//! The top level describes the whole run: `status`, `reached`, `path_length_m`,
//! `max_heading_change_deg`, `sharp_turns`, `odometry_error_m` and `path` are those of the
//! final attempt (the path
//! the robot has learnt); `collisions`, `sim_time_s` and `cycles` are totals over all attempts,
//! `min_clearance_m` the smallest and `max_sor_sweeps_per_cycle` the largest over all
//! attempts (safety and cost of the whole run). `attempts` holds one object per attempt with the
//! same metric keys and that attempt's `path`. Those shared keys are one [`Metrics`], flattened
//! into both objects.

use firmware::Vec2;
use serde::Serialize;

/// Largest spacing between the points at which clearance is sampled along a path, metres.
pub const CLEARANCE_STEP_M: f64 = 0.02;
/// Arc-length spacing of the resampled path on which turns are measured, metres.
pub const TURN_SAMPLE_M: f64 = 0.05;
/// Arc length before and after a sample over which its turn is measured, metres.
pub const TURN_WINDOW_M: f64 = 0.5;
/// A turn over this many degrees is sharp (the paper's 45°, §2.3 case 1).
pub const SHARP_TURN_DEG: f64 = 45.0;

/// How a run, an attempt or a baseline ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Outcome {
    /// The goal was reached.
    Reached,
    /// The planner decided the goal cannot be reached.
    Unreachable,
    /// The attempt ran out of its time (or step) budget.
    Timeout,
    /// The firmware reported a fault (a bus error it could not ride out, a bad config).
    Fault,
    /// A baseline's descent stopped at a local minimum or on a plateau away from the goal.
    Stuck,
    /// The run was stopped from outside (Ctrl-C) before it ended.
    Interrupted,
}

impl Outcome {
    /// The lowercase name used in the JSON report and the summary.
    pub fn as_str(self) -> &'static str {
        match self {
            Outcome::Reached => "reached",
            Outcome::Unreachable => "unreachable",
            Outcome::Timeout => "timeout",
            Outcome::Fault => "fault",
            Outcome::Stuck => "stuck",
            Outcome::Interrupted => "interrupted",
        }
    }
}

impl core::fmt::Display for Outcome {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The shape of a path measured against the world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathMetrics {
    /// Polyline length, metres.
    pub path_length_m: f64,
    /// Smallest gap between the robot's disk and an obstacle along the path, metres
    /// (`+inf` for an empty path).
    pub min_clearance_m: f64,
    /// Largest turn on the resampled path, degrees (see the module doc).
    pub max_heading_change_deg: f64,
    /// Number of turns over [`SHARP_TURN_DEG`].
    pub sharp_turns: u32,
    /// Number of times the path enters contact with an obstacle.
    pub contacts: u32,
}

/// Measures `path` for a robot of radius `radius_m`; `clearance(p)` is the distance from `p` to
/// the nearest obstacle (e.g. `World::clearance`).
pub fn measure_path(path: &[Vec2], radius_m: f64, clearance: impl Fn(Vec2) -> f64) -> PathMetrics {
    measure_path_with(path, radius_m, |_, p| clearance(p))
}

/// [`measure_path`] in a world that changes: `clearance(i, p)` is the distance from `p` to the
/// nearest obstacle as the world stood at path point `i` (`p` lies on the segment from point
/// `i` to point `i + 1`).
pub fn measure_path_with(
    path: &[Vec2],
    radius_m: f64,
    clearance: impl Fn(usize, Vec2) -> f64,
) -> PathMetrics {
    let (max_turn_deg, sharp_turns) = turns(path);
    let (min_clearance_m, contacts) = clearance_along_with(path, radius_m, clearance);
    PathMetrics {
        path_length_m: path_length_m(path),
        min_clearance_m,
        max_heading_change_deg: max_turn_deg,
        sharp_turns,
        contacts,
    }
}

/// Polyline length of `path`, metres.
pub fn path_length_m(path: &[Vec2]) -> f64 {
    path.windows(2).map(|w| dist(p64(w[0]), p64(w[1]))).sum()
}

/// Smallest `clearance − radius` along `path` (sampled every [`CLEARANCE_STEP_M`] at most) and
/// the number of entries into contact.
pub fn clearance_along(
    path: &[Vec2],
    radius_m: f64,
    clearance: impl Fn(Vec2) -> f64,
) -> (f64, u32) {
    clearance_along_with(path, radius_m, |_, p| clearance(p))
}

/// [`clearance_along`] with the path point `i` whose segment `p` lies on (see
/// [`measure_path_with`]).
pub fn clearance_along_with(
    path: &[Vec2],
    radius_m: f64,
    clearance: impl Fn(usize, Vec2) -> f64,
) -> (f64, u32) {
    let mut min_gap = f64::INFINITY;
    let mut contacts = 0;
    let mut in_contact = false;
    let mut visit = |i: usize, p: Vec2| {
        let gap = clearance(i, p) - radius_m;
        min_gap = min_gap.min(gap);
        let touching = gap <= 0.0;
        if touching && !in_contact {
            contacts += 1;
        }
        in_contact = touching;
    };
    if let Some(&first) = path.first() {
        visit(0, first);
    }
    for (i, w) in path.windows(2).enumerate() {
        let (a, b) = (p64(w[0]), p64(w[1]));
        let n = (dist(a, b) / CLEARANCE_STEP_M).ceil().max(1.0) as usize;
        for k in 1..=n {
            let t = k as f64 / n as f64;
            // The end point is the next point, at its own time.
            let at = if k == n { i + 1 } else { i };
            visit(at, Vec2::new(lerp(a[0], b[0], t) as f32, lerp(a[1], b[1], t) as f32));
        }
    }
    (min_gap, contacts)
}

/// Largest turn (degrees) and number of sharp turns of `path`, measured as the module doc says.
pub fn turns(path: &[Vec2]) -> (f64, u32) {
    let samples = resample(path, TURN_SAMPLE_M);
    let w = (TURN_WINDOW_M / TURN_SAMPLE_M).round() as usize;
    let min_chord = 0.5 * TURN_WINDOW_M;
    let mut max_turn = 0.0_f64;
    let mut sharp = 0;
    let mut in_turn = false;
    for i in 0..samples.len() {
        let before = samples[i.saturating_sub(w)];
        let after = samples[(i + w).min(samples.len() - 1)];
        let here = samples[i];
        let a = [here[0] - before[0], here[1] - before[1]];
        let b = [after[0] - here[0], after[1] - here[1]];
        let (la, lb) = (a[0].hypot(a[1]), b[0].hypot(b[1]));
        if la < min_chord || lb < min_chord {
            in_turn = false;
            continue;
        }
        let cos = ((a[0] * b[0] + a[1] * b[1]) / (la * lb)).clamp(-1.0, 1.0);
        let turn = cos.acos().to_degrees();
        max_turn = max_turn.max(turn);
        let is_sharp = turn > SHARP_TURN_DEG;
        if is_sharp && !in_turn {
            sharp += 1;
        }
        in_turn = is_sharp;
    }
    (max_turn, sharp)
}

/// `path` resampled every `step_m` of arc length (first and last points kept; repeated points
/// dropped).
pub fn resample(path: &[Vec2], step_m: f64) -> Vec<[f64; 2]> {
    let mut out = Vec::new();
    let Some(&first) = path.first() else {
        return out;
    };
    let mut prev = p64(first);
    out.push(prev);
    // Arc length still to go from `prev` to the next sample.
    let mut to_next = step_m;
    for &q in &path[1..] {
        let q = p64(q);
        let mut seg = dist(prev, q);
        while seg >= to_next {
            let t = to_next / seg;
            let p = [lerp(prev[0], q[0], t), lerp(prev[1], q[1], t)];
            out.push(p);
            prev = p;
            seg -= to_next;
            to_next = step_m;
        }
        to_next -= seg;
        prev = q;
    }
    let last = p64(path[path.len() - 1]);
    if out.last().is_some_and(|&l| dist(l, last) > 1e-9) {
        out.push(last);
    }
    out
}

/// The keys an attempt (or a baseline) and the whole run both report, in their JSON order:
/// how it ended and what was measured. For the whole run, the module doc says which are the
/// final attempt's and which are totals.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// How it ended.
    pub status: Outcome,
    /// Whether the goal was reached.
    pub reached: bool,
    /// Path length, metres.
    pub path_length_m: f64,
    /// Collisions the simulator stopped (baselines: contacts along the path).
    pub collisions: u32,
    /// Smallest gap between the robot's disk and an obstacle, metres.
    pub min_clearance_m: f64,
    /// Largest turn, degrees.
    pub max_heading_change_deg: f64,
    /// Turns over 45°.
    pub sharp_turns: u32,
    /// Simulated time, seconds (baselines: time to drive the path at the robot's top speed).
    pub sim_time_s: f64,
    /// Control cycles (baselines: descent steps or expanded nodes).
    pub cycles: u64,
    /// Most SOR sweeps in one control cycle (baselines: sweeps of their one whole-map solve).
    pub max_sor_sweeps_per_cycle: u32,
    /// Distance between the believed and the true position at the end, metres (baselines: 0).
    pub odometry_error_m: f64,
}

/// One attempt (or one baseline) as the report shows it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AttemptReport {
    /// How it ended and what was measured.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// The path, `[x, y]` metres.
    #[serde(serialize_with = "ser_path")]
    pub path: Vec<Vec2>,
    /// EHPF attempts only: whether the firmware found its learned route blocked where it had
    /// seen it free (the world changed; such an attempt may end longer than the best earlier
    /// one). Not written for a baseline.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world_changed: Option<bool>,
}

impl AttemptReport {
    /// A report from a path, its metrics and the run's own numbers.
    pub fn new(
        status: Outcome,
        path: Vec<Vec2>,
        measured: PathMetrics,
        collisions: u32,
        sim_time_s: f64,
        cycles: u64,
        max_sor_sweeps_per_cycle: u32,
    ) -> Self {
        let metrics = Metrics {
            status,
            reached: status == Outcome::Reached,
            path_length_m: measured.path_length_m,
            collisions,
            min_clearance_m: measured.min_clearance_m,
            max_heading_change_deg: measured.max_heading_change_deg,
            sharp_turns: measured.sharp_turns,
            sim_time_s,
            cycles,
            max_sor_sweeps_per_cycle,
            odometry_error_m: 0.0,
        };
        Self { metrics, path, world_changed: None }
    }

    /// The same report with the odometry's error at the end, metres.
    pub fn with_odometry_error(mut self, odometry_error_m: f64) -> Self {
        self.metrics.odometry_error_m = odometry_error_m;
        self
    }
}

/// The `ehpf-sim run --json` report: the whole run plus one object per attempt.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunReport {
    /// The whole run: the final attempt's status, length, turns and odometry error;
    /// collisions, time and cycles summed, the smallest clearance and the most sweeps over all
    /// attempts.
    #[serde(flatten)]
    pub metrics: Metrics,
    /// One object per attempt, in order.
    pub attempts: Vec<AttemptReport>,
    /// Final attempt's path, `[x, y]` metres.
    #[serde(serialize_with = "ser_path")]
    pub path: Vec<Vec2>,
    /// Index (from 0) of the shortest attempt that reached the goal; `null` if none did.
    pub best_attempt: Option<usize>,
    /// The first attempt's path length, metres (0 without attempts).
    pub first_path_length_m: f64,
    /// Whether any attempt found the world changed (see [`AttemptReport::world_changed`]).
    pub world_changed: bool,
}

impl RunReport {
    /// Folds the attempts into the run's numbers (see the module doc); `None` without attempts.
    pub fn from_attempts(attempts: Vec<AttemptReport>) -> Option<Self> {
        let last = attempts.last()?.clone();
        let each = || attempts.iter().map(|a| &a.metrics);
        let metrics = Metrics {
            collisions: each().map(|m| m.collisions).sum(),
            min_clearance_m: each().map(|m| m.min_clearance_m).fold(f64::INFINITY, f64::min),
            sim_time_s: each().map(|m| m.sim_time_s).sum(),
            cycles: each().map(|m| m.cycles).sum(),
            max_sor_sweeps_per_cycle: each().map(|m| m.max_sor_sweeps_per_cycle).max().unwrap_or(0),
            ..last.metrics
        };
        let best_attempt = attempts
            .iter()
            .enumerate()
            .filter(|(_, a)| a.metrics.reached)
            .min_by(|a, b| a.1.metrics.path_length_m.total_cmp(&b.1.metrics.path_length_m))
            .map(|(i, _)| i);
        let first_path_length_m = attempts.first().map_or(0.0, |a| a.metrics.path_length_m);
        let world_changed = attempts.iter().any(|a| a.world_changed == Some(true));
        Some(Self {
            metrics,
            path: last.path,
            attempts,
            best_attempt,
            first_path_length_m,
            world_changed,
        })
    }

    /// The report of a run in which no attempt ran.
    pub fn empty(metrics: Metrics) -> Self {
        Self {
            metrics,
            attempts: Vec::new(),
            path: Vec::new(),
            best_attempt: None,
            first_path_length_m: 0.0,
            world_changed: false,
        }
    }

    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

/// The `ehpf-sim compare --json` report: the EHPF run, the optimal length and one object per
/// baseline (keyed by the baseline's name).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CompareReport {
    /// The EHPF run, flattened into the top level.
    #[serde(flatten)]
    pub run: RunReport,
    /// Length of the shortest collision-free path (any-angle search), metres.
    pub optimal_length_m: f64,
    /// One object per baseline, by name.
    #[serde(flatten)]
    pub baselines: std::collections::BTreeMap<String, AttemptReport>,
}

impl CompareReport {
    /// The report as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\":\"{e}\"}}"))
    }
}

fn ser_path<S: serde::Serializer>(path: &[Vec2], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(Some(path.len()))?;
    for p in path {
        seq.serialize_element(&[p.x, p.y])?;
    }
    seq.end()
}

fn p64(p: Vec2) -> [f64; 2] {
    [f64::from(p.x), f64::from(p.y)]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pts(p: &[(f32, f32)]) -> Vec<Vec2> {
        p.iter().map(|&(x, y)| Vec2::new(x, y)).collect()
    }

    #[test]
    fn length_of_an_l_is_the_sum_of_its_legs() {
        let p = pts(&[(0.0, 0.0), (3.0, 0.0), (3.0, 4.0)]);
        assert!((path_length_m(&p) - 7.0).abs() < 1e-9);
    }

    #[test]
    fn a_right_angle_corner_is_one_sharp_turn_of_90_degrees() {
        // Densely sampled, so that the corner and jitter-free straight legs both show.
        let mut p = Vec::new();
        for i in 0..=30 {
            p.push(Vec2::new(i as f32 * 0.1, 0.0));
        }
        for i in 1..=30 {
            p.push(Vec2::new(3.0, i as f32 * 0.1));
        }
        let (max_deg, sharp) = turns(&p);
        assert!((max_deg - 90.0).abs() < 0.5, "{max_deg}");
        assert_eq!(sharp, 1);
    }

    #[test]
    fn a_straight_line_has_no_turns() {
        let p = pts(&[(0.0, 0.0), (1.0, 1.0), (2.0, 2.0), (5.0, 5.0)]);
        let (max_deg, sharp) = turns(&p);
        assert!(max_deg < 1e-3, "{max_deg}");
        assert_eq!(sharp, 0);
    }

    #[test]
    fn a_wide_arc_is_not_sharp_but_a_tight_one_is() {
        let arc = |r: f32| -> Vec<Vec2> {
            (0..=200)
                .map(|k| {
                    let a = k as f32 / 200.0 * core::f32::consts::PI;
                    Vec2::new(r * a.cos(), r * a.sin())
                })
                .collect()
        };
        // Window 0.5 m: a radius-2 m arc turns 0.25 rad ≈ 14° per window.
        let (wide, n_wide) = turns(&arc(2.0));
        assert!((wide - 14.3).abs() < 1.0, "{wide}");
        assert_eq!(n_wide, 0);
        let (tight, n_tight) = turns(&arc(0.4));
        assert!(tight > 45.0, "{tight}");
        assert_eq!(n_tight, 1);
    }

    #[test]
    fn zigzag_counts_each_reversal() {
        let p = pts(&[(0.0, 0.0), (2.0, 0.0), (0.0, 0.1), (2.0, 0.2), (0.0, 0.3)]);
        let (max_deg, sharp) = turns(&p);
        assert!(max_deg > 150.0);
        assert_eq!(sharp, 3);
    }

    #[test]
    fn clearance_is_the_gap_between_the_disk_and_the_obstacle() {
        // A wall along y = 0; the robot of radius 0.2 drives down to y = 0.1 and back up.
        let p = pts(&[(0.0, 1.0), (1.0, 0.1), (2.0, 1.0)]);
        let (gap, contacts) = clearance_along(&p, 0.2, |q| f64::from(q.y));
        assert!((gap - -0.1).abs() < 1e-6, "{gap}");
        assert_eq!(contacts, 1);
        let (gap, contacts) = clearance_along(&p[..1], 0.2, |q| f64::from(q.y));
        assert!((gap - 0.8).abs() < 1e-6);
        assert_eq!(contacts, 0);
    }

    #[test]
    fn resample_keeps_the_ends_and_the_spacing() {
        let p = pts(&[(0.0, 0.0), (0.0, 0.0), (1.0, 0.0), (1.0, 0.33)]);
        let r = resample(&p, 0.1);
        assert_eq!(r.first(), Some(&[0.0, 0.0]));
        let last = r.last().copied().unwrap_or_default();
        assert!((last[0] - 1.0).abs() < 1e-6 && (last[1] - 0.33).abs() < 1e-6);
        for w in r.windows(2) {
            assert!(dist(w[0], w[1]) <= 0.1 + 1e-6);
        }
        assert_eq!(r.len(), 15);
    }

    #[test]
    fn the_run_report_is_the_final_attempt_with_totals_over_all() {
        // The JSON keys themselves are DESIGN.md's contract, checked end to end in
        // tests/tests/report_json.rs.
        let path = pts(&[(0.0, 0.0), (1.0, 0.0)]);
        let m = measure_path(&path, 0.2, |_| 1.0);
        let a = AttemptReport::new(Outcome::Reached, path.clone(), m, 0, 2.0, 20, 40);
        let b = AttemptReport::new(Outcome::Timeout, path, m, 1, 3.0, 30, 50);
        let r = RunReport::from_attempts(vec![a, b]).unwrap_or_else(|| unreachable!());
        let v: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap_or_default();
        assert_eq!(v["status"], "timeout");
        assert_eq!(v["reached"], false);
        assert_eq!(v["collisions"], 1);
        assert_eq!(v["cycles"], 50);
        assert_eq!(v["sim_time_s"], 5.0);
        assert_eq!(v["max_sor_sweeps_per_cycle"], 50);
        assert_eq!(v["attempts"][0]["status"], "reached");
        assert_eq!(v["path"][1][0], 1.0);
        assert!((v["min_clearance_m"].as_f64().unwrap_or_default() - 0.8).abs() < 1e-9);
    }
}
