//! Scenario files (TOML): parsing and validation, with errors that name the file and the field.
//!
//! A scenario is the input of every `ehpf-sim` command: the world (a room of a given size or
//! an occupancy map, plus rectangles, polygons and movers), the robot's start, goal and size,
//! the sonar ring, the simulated faults and the run limits. This module sits at the very edge of DESIGN.md's flow: it turns a
//! file written in metres and degrees into plain typed fields in SI units and radians, checks
//! every value once, and builds the [`World`] the simulated devices ray-cast against. Nothing
//! downstream re-validates.
//!
//! # Format
//!
//! Exactly the file of DESIGN.md ("Contracts"); unknown keys are an error everywhere. One file
//! per table: `world.rs`, `robot.rs`, `sonar.rs`, `faults.rs`, `run.rs`, each with the table as written
//! (`Raw…`, degrees and f64) and its `check` into the typed spec; `check.rs` holds the field
//! checks they share and `error.rs` the one-line errors.
//!
//! | key | required | default | check |
//! | --- | --- | --- | --- |
//! | `name` | yes | | not empty |
//! | `world.size` | one of `size`/`map` | | `[w, h]`, each > 0 and ≤ [`MAX_WORLD_SIZE_M`] |
//! | `world.map` | one of `size`/`map` | | ROS `.yaml`/`.yml` or MovingAI `.map`, relative to the scenario's folder |
//! | `world.map_resolution` | for a `.map` | | > 0; only for `.map` (a ROS YAML carries its own) |
//! | `world.rect` | no | none | at most [`MAX_RECTS`](crate::world::MAX_RECTS); `corner`, `length` and `width` in (0, [`MAX_WORLD_SIZE_M`]], `heading` (deg, default 0) |
//! | `world.polygon` | no | none | at most [`MAX_POLYGONS`](crate::world::MAX_POLYGONS); `points`: 3..=[`MAX_POLYGON_POINTS`](crate::world::MAX_POLYGON_POINTS), simple, non-zero area |
//! | rect, polygon `from_attempt`, `until_attempt` | no | every attempt | 1..=[`MAX_ATTEMPTS`], from ≤ until (both included): present only in those attempts |
//! | rect, polygon `from_s`, `until_s` | no | the whole attempt | seconds of each attempt in [0, [`MAX_TIME_S`]], from < until (from included, until not) |
//! | `world.mover` | no | none | at most [`MAX_MOVERS`](crate::world::MAX_MOVERS); `radius` in (0, [`MAX_MOVER_RADIUS_M`]], `speed` in [0, [`MAX_MOVER_SPEED_M_S`]] m/s, `points`: 1..=[`MAX_MOVER_POINTS`](crate::world::MAX_MOVER_POINTS) inside the world, walked back and forth from second 0 of every attempt |
//! | `robot.start` | yes | | `[x, y]` or `[x, y, heading_deg]`, inside the world, clear of obstacles by `radius` at the start of every attempt (movers at their first point) |
//! | `robot.goal` | yes | | `[x, y]`, inside the world, clear of obstacles by `radius` at the start |
//! | `robot.radius` | no | 0.2 m | in (0, [`MAX_ROBOT_RADIUS_M`]] (δ; the firmware's grid inflates by δ + 0.1 m, at most 8 cells of 0.1 m) |
//! | `robot.max_speed` | no | 0.5 m/s | in (0, [`MAX_SPEED_M_S`]] |
//! | `sonar.count` | no | 16 | 1..=[`MAX_SONARS`](firmware::config::MAX_SONARS) |
//! | `sonar.range` | no | 3.0 m | in (`radius`, [`MAX_SONAR_RANGE_M`]] (ε; an SRF08 measures up to 11 m) |
//! | `sonar.beam` | no | 25° | full cone, in (0, 180) |
//! | `sonar.noise` | no | 0.0 m | 0 ≤ noise ≤ range |
//! | `sonar.dropout` | no | 0.0 | probability in [0, 1] |
//! | `faults.crosstalk` | no | 0.0 | probability in [0, 1] that a ranging hears a neighbour's ping |
//! | `faults.specular_deg` | no | 0 (off) | incidence in [0, 90] beyond which a surface gives no echo |
//! | `faults.ghost` | no | 0.0 | probability in [0, 1] of a false short echo |
//! | `faults.stuck` | no | [] | transducer indices on the ring, each once, repeating their first reading |
//! | `faults.dead` | no | [] | transducer indices on the ring, each once and none also stuck, that never answer |
//! | `faults.bus_timeout` | no | 0.0 | probability in [0, 1] that an I2C transfer times out |
//! | `faults.wheel_slip` | no | 0.0 | in [0, [`MAX_WHEEL_SLIP`](crate::faults::MAX_WHEEL_SLIP)]: most of a wheel's travel lost per control period |
//! | `faults.odometry_drift_deg_per_m` | no | 0.0 | in [−90, 90]: heading drift of the odometry per metre of wheel travel |
//! | `faults.motor_fault_s` | no | 0 (never) | in [0, [`MAX_TIME_S`]]: simulated second of the run from which one motor channel fails |
//! | `run.attempts` | no | 3 | 1..=[`MAX_ATTEMPTS`] |
//! | `run.rate_hz` | no | 10 | > 0 and ≤ [`MAX_RATE_HZ`] |
//! | `run.max_time` | no | 600 s | > 0 and ≤ [`MAX_TIME_S`] |
//! | `run.seed` | no | 1 | any unsigned 64-bit integer |
//! | `planner.mode` | no | `"guided"` | `"guided"` (the route field over the occupancy memory) or `"paper"` (the paper's Steps 2–4) |
//!
//! Every number must be finite (TOML allows `nan` and `inf`; a scenario does not), and every
//! coordinate within ±[`MAX_COORDINATE_M`]. A map larger than [`crate::map::MAX_MAP_CELLS`]
//! cells is rejected by the loader. The file itself must be a regular file of at most
//! [`MAX_SCENARIO_BYTES`] (a named pipe or a device is refused before it is opened, so it
//! cannot block).
//!
//! # Errors
//!
//! Parsing never panics. Every failure is one [`ScenarioError`] whose `Display` is a single
//! line `FILE: FIELD: what is wrong`, e.g.
//! `scenarios/x.toml: robot.radius: must be > 0, got -0.1`. Array-of-table entries are
//! counted from 0: `world.rect[1].length`.
//!
//! ```
//! use hal_sim::scenario::Scenario;
//! use std::path::Path;
//!
//! let text = "name = \"x\"\n[world]\nsize = [12.0, 12.0]\n\
//!             [robot]\nstart = [10.0, 11.0]\ngoal = [2.0, 2.0]\nradius = -0.1\n";
//! let err = Scenario::from_toml_str(text, Path::new("x.toml"), Path::new(".")).unwrap_err();
//! assert_eq!(err.to_string(), "x.toml: robot.radius: must be > 0, got -0.1");
//! ```

mod check;
mod error;
mod faults;
mod planner;
mod robot;
mod run;
mod sonar;
mod world;

pub use error::ScenarioError;
pub use planner::PlannerSpec;
pub use robot::RobotSpec;
pub use run::RunSpec;
pub use sonar::SonarSpec;
pub use world::{MAX_MOVER_RADIUS_M, MAX_MOVER_SPEED_M_S, MapSpec, MoverSpec, WorldSpec};

use std::path::Path;

use firmware::geometry::{Pose, Vec2};
use serde::Deserialize;

use crate::faults::Faults;
use crate::infile::{self, Refusal};
use crate::paper;
use crate::world::{When, World};
use check::Checker;
use error::toml_error;
use faults::RawFaults;
use planner::RawPlanner;
use robot::RawRobot;
use run::RawRun;
use sonar::RawSonar;
use world::RawWorld;

/// Largest scenario file read, bytes (maps are separate files).
pub const MAX_SCENARIO_BYTES: u64 = 1 << 20;
/// Most attempts (first + improved) a scenario may ask for.
pub const MAX_ATTEMPTS: u32 = 100;
/// Highest control rate a scenario may ask for, Hz.
pub const MAX_RATE_HZ: f64 = 1000.0;
/// Longest simulated time per attempt a scenario may ask for, seconds (one day).
pub const MAX_TIME_S: f64 = 86_400.0;
/// Largest side of a `world.size`, metres.
pub const MAX_WORLD_SIZE_M: f64 = 10_000.0;
/// Largest magnitude of any coordinate in a scenario, metres.
pub const MAX_COORDINATE_M: f64 = 1_000_000.0;
/// Largest robot radius δ, metres: the firmware inflates obstacles by δ + 0.1 m on its grid of
/// 0.1 m cells, by at most 8 cells.
pub const MAX_ROBOT_RADIUS_M: f64 = 0.7;
/// Fastest top speed, m/s: a fast indoor robot (at the firmware's 0.8 m/s² it stops within
/// the default 3 m sonar range).
pub const MAX_SPEED_M_S: f64 = 2.0;
/// Longest sonar range ε, metres: what an SRF08 measures.
pub const MAX_SONAR_RANGE_M: f64 = 11.0;

/// Default robot radius δ, metres.
pub const DEFAULT_RADIUS_M: f32 = 0.2;
/// Default top speed, m/s.
pub const DEFAULT_MAX_SPEED_M_S: f32 = 0.5;
/// Default number of sonar transducers.
pub const DEFAULT_SONAR_COUNT: usize = 16;
/// Default sonar range ε, metres.
pub const DEFAULT_SONAR_RANGE_M: f32 = 3.0;
/// Default full beam angle, degrees.
pub const DEFAULT_SONAR_BEAM_DEG: f32 = 25.0;
/// Default number of attempts.
pub const DEFAULT_ATTEMPTS: u32 = 3;
/// Default control rate, Hz.
pub const DEFAULT_RATE_HZ: f32 = 10.0;
/// Default simulated time limit per attempt, seconds.
pub const DEFAULT_MAX_TIME_S: f32 = 600.0;
/// Default random seed.
pub const DEFAULT_SEED: u64 = 1;

/// A validated scenario: SI units and radians, every value checked.
#[derive(Debug)]
pub struct Scenario {
    /// The scenario's `name`.
    pub name: String,
    /// Where it came from, as used in messages (a path, `<built-in>` or `<command line>`).
    pub source: String,
    /// The world: size or map, rectangles and polygons.
    pub world: WorldSpec,
    /// The robot: start, goal, radius and speed.
    pub robot: RobotSpec,
    /// The sonar ring.
    pub sonar: SonarSpec,
    /// The simulated faults (none by default).
    pub faults: Faults,
    /// Run limits and seed.
    pub run: RunSpec,
    /// How the firmware plans.
    pub planner: PlannerSpec,
}

/// The scenario files (`*.toml`) in `dir`, sorted by name: what `ehpf-sim bench scenarios`
/// runs.
///
/// # Errors
///
/// The I/O error of reading the folder.
pub fn files_in(dir: &Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut paths: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    Ok(paths)
}

impl Scenario {
    /// Reads and validates a scenario file; a `world.map` is resolved against its folder.
    ///
    /// # Errors
    ///
    /// The first problem found, naming `path` and the field.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let cannot_read =
            |e: std::io::Error| ScenarioError::new(&file, "", format_args!("cannot read: {e}"));
        // Before opening: a named pipe or a device would block or never end.
        let bytes = infile::read_bounded(path, MAX_SCENARIO_BYTES).map_err(|r| match r {
            Refusal::Io(e) => cannot_read(e),
            Refusal::NotRegular { folder } => {
                let what = if folder { "a folder" } else { "a pipe, socket or device" };
                ScenarioError::new(
                    &file,
                    "",
                    format_args!("not a regular file ({what}): give a scenario .toml file"),
                )
            }
            Refusal::TooLarge => ScenarioError::new(
                &file,
                "",
                format_args!("too large: over {MAX_SCENARIO_BYTES} bytes"),
            ),
        })?;
        let text = String::from_utf8(bytes)
            .map_err(|_| ScenarioError::new(&file, "", "not UTF-8 text"))?;
        let base_dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        Self::from_toml_str(&text, path, base_dir)
    }

    /// Parses and validates scenario text; `origin` names it in messages and `base_dir` is
    /// where a relative `world.map` is looked up.
    ///
    /// # Errors
    ///
    /// The first problem found, naming `origin` and the field.
    pub fn from_toml_str(
        text: &str,
        origin: &Path,
        base_dir: &Path,
    ) -> Result<Self, ScenarioError> {
        let file = origin.display().to_string();
        let raw: RawScenario = toml::from_str(text).map_err(|e| toml_error(&file, text, &e))?;
        raw.check(&file, base_dir)
    }

    /// A scenario on a map file alone, with every other setting at its default (the CLI's
    /// `--map FILE --start X,Y[,DEG] --goal X,Y`); `map_resolution_m` is needed for a `.map`.
    ///
    /// # Errors
    ///
    /// As for a file, with `<command line>` as the file.
    pub fn on_map(
        map: &Path,
        map_resolution_m: Option<f32>,
        start: Pose,
        goal: Vec2,
    ) -> Result<Self, ScenarioError> {
        let raw = RawScenario {
            name: map
                .file_stem()
                .map_or_else(|| "map".to_owned(), |s| s.to_string_lossy().into_owned()),
            world: RawWorld {
                size: None,
                map: Some(map.to_string_lossy().into_owned()),
                map_resolution: map_resolution_m.map(f64::from),
                rect: Vec::new(),
                polygon: Vec::new(),
                mover: Vec::new(),
            },
            robot: RawRobot {
                start: vec![
                    f64::from(start.position.x),
                    f64::from(start.position.y),
                    f64::from(start.heading_rad.to_degrees()),
                ],
                goal: vec![f64::from(goal.x), f64::from(goal.y)],
                radius: f64::from(DEFAULT_RADIUS_M),
                max_speed: f64::from(DEFAULT_MAX_SPEED_M_S),
            },
            sonar: RawSonar::default(),
            faults: RawFaults::default(),
            run: RawRun::default(),
            planner: RawPlanner::default(),
        };
        raw.check("<command line>", Path::new("."))
    }

    /// The paper's single-obstacle case (§III, Figs. 8–11), the built-in default of `ehpf-sim
    /// run`: the world, start, goal and robot of [`crate::paper`]; the sonar ring and the run
    /// at their defaults (16 sonars of 3 m range and 25° beam, no noise, no dropouts; 3
    /// attempts at 10 Hz, 600 s each, seed 1).
    pub fn paper_single_obstacle() -> Self {
        Self {
            name: "paper-single-obstacle".to_owned(),
            source: "<built-in>".to_owned(),
            world: WorldSpec {
                size_m: Some(paper::ROOM_SIZE_M),
                map: None,
                rects: vec![paper::OBSTACLE],
                polygons: Vec::new(),
                rect_presence: vec![crate::world::Presence::ALWAYS],
                polygon_presence: Vec::new(),
                movers: Vec::new(),
            },
            robot: RobotSpec {
                start: paper::START,
                goal: paper::GOAL,
                radius_m: paper::ROBOT_RADIUS_M,
                max_speed_m_s: paper::MAX_SPEED_MPS,
            },
            sonar: SonarSpec::default(),
            faults: Faults::NONE,
            run: RunSpec::default(),
            planner: PlannerSpec::default(),
        }
    }

    /// Builds the world: the room or map, then every rectangle and polygon.
    ///
    /// # Errors
    ///
    /// A world the simulator cannot hold (only possible for a hand-built `Scenario`; a
    /// validated one always builds).
    pub fn world(&self) -> Result<World<'_>, ScenarioError> {
        self.world.build(&self.source)
    }

    /// Checks that every mover's track lies inside `world`, and that start and goal lie
    /// inside it and clear of every obstacle by the robot's radius: the goal at the start of
    /// the run, the start at the start of every attempt (a door closed before attempt 2 must
    /// not close on the robot).
    fn check_endpoints(&self, world: &World<'_>) -> Result<(), ScenarioError> {
        let (lo, hi) = (world.min(), world.max());
        let outside = |p: Vec2| p.x < lo.x || p.y < lo.y || p.x > hi.x || p.y > hi.y;
        for (i, m) in self.world.movers.iter().enumerate() {
            if let Some((k, p)) = m.points.iter().enumerate().find(|(_, p)| outside(**p)) {
                return Err(ScenarioError::new(
                    &self.source,
                    format!("world.mover[{i}].points[{k}]"),
                    format_args!(
                        "({}, {}) is outside the world, which spans ({}, {})..({}, {})",
                        p.x, p.y, lo.x, lo.y, hi.x, hi.y
                    ),
                ));
            }
        }
        let radius = self.robot.radius_m;
        for (field, p) in
            [("robot.start", self.robot.start.position), ("robot.goal", self.robot.goal)]
        {
            if p.x < lo.x || p.y < lo.y || p.x > hi.x || p.y > hi.y {
                return Err(ScenarioError::new(
                    &self.source,
                    field,
                    format_args!(
                        "({}, {}) is outside the world, which spans ({}, {})..({}, {})",
                        p.x, p.y, lo.x, lo.y, hi.x, hi.y
                    ),
                ));
            }
            let attempts = if field == "robot.start" { self.run.attempts.max(1) } else { 1 };
            let blocked = (1..=attempts)
                .find(|&attempt| world.disk_collides_at(p, radius, When { attempt, time_s: 0.0 }));
            if let Some(attempt) = blocked {
                let when = if attempt == 1 {
                    String::new()
                } else {
                    format!(" at the start of attempt {attempt}")
                };
                return Err(ScenarioError::new(
                    &self.source,
                    field,
                    format_args!(
                        "({}, {}) is inside an obstacle or closer than the robot radius {} m to \
                         one{when}",
                        p.x, p.y, radius
                    ),
                ));
            }
        }
        Ok(())
    }

    /// One line describing the scenario, for `ehpf-sim check`.
    pub fn summary(&self) -> String {
        let world = match (&self.world.map, self.world.size_m) {
            (Some(map), _) => {
                let m = map.loaded.as_map();
                format!(
                    "map {} ({}×{} cells of {} m)",
                    map.path.display(),
                    m.width(),
                    m.height(),
                    m.resolution_m()
                )
            }
            (None, Some(size)) => format!("room {} m × {} m", size.x, size.y),
            (None, None) => "no world".to_owned(),
        };
        let r = &self.robot;
        let w = &self.world;
        let timed = w.rect_presence.iter().chain(&w.polygon_presence).filter(|p| !p.is_always());
        let changing = match (timed.count(), w.movers.len()) {
            (0, 0) => String::new(),
            (t, m) => format!(" ({t} timed), {m} mover(s)"),
        };
        format!(
            "{}: ok: {:?}: {}, {} rect(s), {} polygon(s){changing}; start ({}, {}, {}°), goal \
             ({}, {}), radius {} m; {} sonars, range {} m; faults: {}; {} attempt(s) at {} Hz, \
             {} s each, seed {}",
            self.source,
            self.name,
            world,
            self.world.rects.len(),
            self.world.polygons.len(),
            r.start.position.x,
            r.start.position.y,
            r.start.heading_rad.to_degrees(),
            r.goal.x,
            r.goal.y,
            r.radius_m,
            self.sonar.count,
            self.sonar.range_m,
            faults_summary(&self.faults),
            self.run.attempts,
            self.run.rate_hz,
            self.run.max_time_s,
            self.run.seed,
        )
    }
}

/// The faults that are on, as the scenario names them, or `none`.
fn faults_summary(f: &Faults) -> String {
    let set = |mask: u16| {
        let on: Vec<String> =
            (0..16).filter(|&i| Faults::has(mask, i)).map(|i| i.to_string()).collect();
        on.join(" ")
    };
    let mut on = Vec::new();
    let mut prob = |name: &str, p: f32| {
        if p > 0.0 {
            on.push(format!("{name} {p}"));
        }
    };
    prob("crosstalk", f.crosstalk);
    prob("specular_deg", f.specular_rad.to_degrees());
    prob("ghost", f.ghost);
    prob("bus_timeout", f.bus_timeout);
    prob("wheel_slip", f.wheel_slip);
    if f.stuck != 0 {
        on.push(format!("stuck [{}]", set(f.stuck)));
    }
    if f.dead != 0 {
        on.push(format!("dead [{}]", set(f.dead)));
    }
    if f.odometry_drift_rad_per_m != 0.0 {
        on.push(format!("odometry_drift_deg_per_m {}", f.odometry_drift_rad_per_m.to_degrees()));
    }
    if let Some(us) = f.motor_fault_us {
        on.push(format!("motor_fault_s {}", us as f64 * 1e-6));
    }
    if on.is_empty() { "none".to_owned() } else { on.join(", ") }
}

// The file as written: degrees, f64, optional fields; `check` turns it into a `Scenario`.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    world: RawWorld,
    robot: RawRobot,
    #[serde(default)]
    sonar: RawSonar,
    #[serde(default)]
    faults: RawFaults,
    #[serde(default)]
    run: RawRun,
    #[serde(default)]
    planner: RawPlanner,
}

impl RawScenario {
    /// The whole file, table by table (robot, sonar, faults, run, world; the first bad field
    /// is the one named), then the world built and the movers, start and goal checked in it.
    fn check(self, file: &str, base_dir: &Path) -> Result<Scenario, ScenarioError> {
        let c = Checker { file };
        if self.name.trim().is_empty() {
            return Err(c.err("name", "must not be empty"));
        }
        let robot = self.robot.check(&c)?;
        let sonar = self.sonar.check(&c, robot.radius_m)?;
        let faults = self.faults.check(&c, sonar.count)?;
        let run = self.run.check(&c)?;
        let planner = self.planner.check(&c)?;
        let world = self.world.check(&c, base_dir)?;
        let source = file.to_owned();
        let scenario =
            Scenario { name: self.name, source, world, robot, sonar, faults, run, planner };
        let world = scenario.world()?;
        scenario.check_endpoints(&world)?;
        drop(world);
        Ok(scenario)
    }
}
