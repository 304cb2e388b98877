//! Scenario files (TOML): parsing and validation, with errors that name the file and the field.
//!
//! A scenario is the input of every `ehpf-sim` command: the world (a room of a given size or
//! an occupancy map, plus rectangles and polygons), the robot's start, goal and size, the sonar
//! ring and the run limits. This module sits at the very edge of DESIGN.md's flow: it turns a
//! file written in metres and degrees into plain typed fields in SI units and radians, checks
//! every value once, and builds the [`World`] the simulated devices ray-cast against. Nothing
//! downstream re-validates.
//!
//! # Format
//!
//! Exactly the file of DESIGN.md ("Contracts"); unknown keys are an error everywhere.
//!
//! | key | required | default | check |
//! | --- | --- | --- | --- |
//! | `name` | yes | | not empty |
//! | `world.size` | one of `size`/`map` | | `[w, h]`, each > 0 and ≤ [`MAX_WORLD_SIZE_M`] |
//! | `world.map` | one of `size`/`map` | | ROS `.yaml`/`.yml` or MovingAI `.map`, relative to the scenario's folder |
//! | `world.map_resolution` | for a `.map` | | > 0; only for `.map` (a ROS YAML carries its own) |
//! | `world.rect` | no | none | at most [`MAX_RECTS`]; `corner`, `length` > 0, `width` > 0, `heading` (deg, default 0) |
//! | `world.polygon` | no | none | at most [`MAX_POLYGONS`]; `points`: 3..=[`MAX_POLYGON_POINTS`], simple, non-zero area |
//! | `robot.start` | yes | | `[x, y]` or `[x, y, heading_deg]`, inside the world, clear of obstacles by `radius` |
//! | `robot.goal` | yes | | `[x, y]`, same checks as `start` |
//! | `robot.radius` | no | 0.2 m | > 0 (δ) |
//! | `robot.max_speed` | no | 0.5 m/s | > 0 |
//! | `sonar.count` | no | 16 | 1..=[`MAX_SONARS`] |
//! | `sonar.range` | no | 3.0 m | > 0 (ε) |
//! | `sonar.beam` | no | 25° | full cone, in (0, 180] |
//! | `sonar.noise` | no | 0.0 m | 0 ≤ noise ≤ range |
//! | `sonar.dropout` | no | 0.0 | probability in [0, 1] |
//! | `run.attempts` | no | 3 | 1..=[`MAX_ATTEMPTS`] |
//! | `run.rate_hz` | no | 10 | > 0 and ≤ [`MAX_RATE_HZ`] |
//! | `run.max_time` | no | 600 s | > 0 and ≤ [`MAX_TIME_S`] |
//! | `run.seed` | no | 1 | any unsigned 64-bit integer |
//!
//! Every number must be finite (TOML allows `nan` and `inf`; a scenario does not). A map
//! larger than [`crate::map::MAX_MAP_CELLS`] cells is rejected by the loader.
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

use std::fmt;
use std::io::Read as _;
use std::path::{Path, PathBuf};

use firmware::config::MAX_SONARS;
use firmware::geometry::{Pose, Vec2, wrap_angle};
use serde::Deserialize;
use toml::de::{DeTable, DeValue};

use crate::map::{LoadedMap, MapLoadError, load_movingai, load_ros_yaml};
use crate::paper;
use crate::world::{MAX_POLYGON_POINTS, MAX_POLYGONS, MAX_RECTS, Rect, World};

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

/// A bad scenario: which file, which field, and what is wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioError {
    /// The scenario file (or `<built-in>`, `<command line>`), as given.
    pub file: String,
    /// Dotted path of the field, e.g. `robot.radius` or `world.rect[1].length`; empty when the
    /// whole file is at fault (unreadable), or `line L, column C` for a TOML syntax error.
    pub field: String,
    /// What is wrong, one line.
    pub message: String,
}

impl ScenarioError {
    fn new(file: &str, field: impl Into<String>, message: impl fmt::Display) -> Self {
        // One line, always: fold whatever a lower layer said.
        let message = message.to_string().split_whitespace().collect::<Vec<_>>().join(" ");
        Self { file: file.to_owned(), field: field.into(), message }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}: {}", self.file, self.message)
        } else {
            write!(f, "{}: {}: {}", self.file, self.field, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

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
    /// Run limits and seed.
    pub run: RunSpec,
}

/// The world of a scenario, before it is built into a [`World`].
#[derive(Debug)]
pub struct WorldSpec {
    /// Width and height of a room with its origin at (0, 0), metres; `None` with a map.
    pub size_m: Option<Vec2>,
    /// The occupancy map, loaded; `None` for a plain room.
    pub map: Option<MapSpec>,
    /// Rectangular obstacles.
    pub rects: Vec<Rect>,
    /// Simple polygonal obstacles, each 3..=`MAX_POLYGON_POINTS` points.
    pub polygons: Vec<Vec<Vec2>>,
}

/// An occupancy map named by a scenario.
pub struct MapSpec {
    /// The map file, resolved against the scenario's folder.
    pub path: PathBuf,
    /// Metres per cell given in the scenario (MovingAI `.map` only).
    pub resolution_m: Option<f32>,
    /// The loaded cells.
    pub loaded: LoadedMap,
}

impl fmt::Debug for MapSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let map = self.loaded.as_map();
        f.debug_struct("MapSpec")
            .field("path", &self.path)
            .field("resolution_m", &self.resolution_m)
            .field("cells", &(map.width(), map.height()))
            .finish()
    }
}

/// The robot of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotSpec {
    /// Start pose (position in metres, heading in radians).
    pub start: Pose,
    /// Goal position, metres.
    pub goal: Vec2,
    /// Radius δ of the robot's disk, metres.
    pub radius_m: f32,
    /// Top speed, m/s.
    pub max_speed_m_s: f32,
}

/// The sonar ring of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarSpec {
    /// Number of transducers, evenly spaced, 1..=`MAX_SONARS`.
    pub count: usize,
    /// Maximum range ε, metres.
    pub range_m: f32,
    /// Full cone angle of one transducer, radians.
    pub beam_rad: f32,
    /// Standard deviation of the range noise, metres.
    pub noise_m: f32,
    /// Probability that a reading is lost, 0..=1.
    pub dropout: f32,
}

/// The run limits of a scenario.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RunSpec {
    /// First attempt plus improved attempts.
    pub attempts: u32,
    /// Control rate, Hz.
    pub rate_hz: f32,
    /// Simulated time limit per attempt, seconds.
    pub max_time_s: f32,
    /// Seed of every random generator in the run.
    pub seed: u64,
}

impl Default for SonarSpec {
    fn default() -> Self {
        Self {
            count: DEFAULT_SONAR_COUNT,
            range_m: DEFAULT_SONAR_RANGE_M,
            beam_rad: DEFAULT_SONAR_BEAM_DEG.to_radians(),
            noise_m: 0.0,
            dropout: 0.0,
        }
    }
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            attempts: DEFAULT_ATTEMPTS,
            rate_hz: DEFAULT_RATE_HZ,
            max_time_s: DEFAULT_MAX_TIME_S,
            seed: DEFAULT_SEED,
        }
    }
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
        let mut bytes = Vec::new();
        std::fs::File::open(path)
            .and_then(|f| f.take(MAX_SCENARIO_BYTES + 1).read_to_end(&mut bytes))
            .map_err(cannot_read)?;
        if bytes.len() as u64 > MAX_SCENARIO_BYTES {
            return Err(ScenarioError::new(
                &file,
                "",
                format_args!("too large: over {MAX_SCENARIO_BYTES} bytes"),
            ));
        }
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
        raw.validate(&file, base_dir)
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
            run: RawRun::default(),
        };
        raw.validate("<command line>", Path::new("."))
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
            },
            robot: RobotSpec {
                start: paper::START,
                goal: paper::GOAL,
                radius_m: paper::ROBOT_RADIUS_M,
                max_speed_m_s: paper::MAX_SPEED_MPS,
            },
            sonar: SonarSpec::default(),
            run: RunSpec::default(),
        }
    }

    /// Builds the world: the room or map, then every rectangle and polygon.
    ///
    /// # Errors
    ///
    /// A world the simulator cannot hold (only possible for a hand-built `Scenario`; a
    /// validated one always builds).
    pub fn world(&self) -> Result<World<'_>, ScenarioError> {
        let file = self.source.as_str();
        let mut world = match (&self.world.map, self.world.size_m) {
            (Some(map), _) => World::from_map(map.loaded.as_map()),
            (None, Some(size)) => {
                World::new(size).map_err(|e| ScenarioError::new(file, "world.size", e))?
            }
            (None, None) => {
                return Err(ScenarioError::new(file, "world", "needs `size` or `map`"));
            }
        };
        for (i, rect) in self.world.rects.iter().enumerate() {
            world
                .add_rect(*rect)
                .map_err(|e| ScenarioError::new(file, format!("world.rect[{i}]"), e))?;
        }
        for (i, points) in self.world.polygons.iter().enumerate() {
            world
                .add_polygon(points)
                .map_err(|e| ScenarioError::new(file, format!("world.polygon[{i}]"), e))?;
        }
        Ok(world)
    }

    /// Checks that start and goal lie inside `world` and clear of every obstacle by the
    /// robot's radius.
    fn check_endpoints(&self, world: &World<'_>) -> Result<(), ScenarioError> {
        let radius = self.robot.radius_m;
        for (field, p) in
            [("robot.start", self.robot.start.position), ("robot.goal", self.robot.goal)]
        {
            let (lo, hi) = (world.min(), world.max());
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
            if world.disk_collides(p, radius) {
                return Err(ScenarioError::new(
                    &self.source,
                    field,
                    format_args!(
                        "({}, {}) is inside an obstacle or closer than the robot radius {} m to one",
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
        format!(
            "{}: ok: {:?}: {}, {} rect(s), {} polygon(s); start ({}, {}, {}°), goal ({}, {}), \
             radius {} m; {} sonars, range {} m; {} attempt(s) at {} Hz, {} s each, seed {}",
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
            self.run.attempts,
            self.run.rate_hz,
            self.run.max_time_s,
            self.run.seed,
        )
    }
}

// ---------------------------------------------------------------------------------------------
// The file as written: degrees, f64, optional fields. Private; `validate` turns it into a
// `Scenario`.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: String,
    world: RawWorld,
    robot: RawRobot,
    #[serde(default)]
    sonar: RawSonar,
    #[serde(default)]
    run: RawRun,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    size: Option<Pair>,
    map: Option<String>,
    map_resolution: Option<f64>,
    #[serde(default)]
    rect: Vec<RawRect>,
    #[serde(default)]
    polygon: Vec<RawPolygon>,
}

/// Exactly two numbers, `[x, y]`; serde's `[f64; 2]` would let a third slip through.
#[derive(Clone, Copy, Debug)]
struct Pair([f64; 2]);

impl<'de> Deserialize<'de> for Pair {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct PairVisitor;
        impl<'de> serde::de::Visitor<'de> for PairVisitor {
            type Value = Pair;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("[x, y], two numbers")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Pair, A::Error> {
                use serde::de::{Error, IgnoredAny};
                let x: f64 = seq.next_element()?.ok_or_else(|| Error::invalid_length(0, &self))?;
                let y: f64 = seq.next_element()?.ok_or_else(|| Error::invalid_length(1, &self))?;
                let mut n = 2;
                while seq.next_element::<IgnoredAny>()?.is_some() {
                    n += 1;
                }
                if n > 2 {
                    return Err(Error::invalid_length(n, &self));
                }
                Ok(Pair([x, y]))
            }
        }
        deserializer.deserialize_seq(PairVisitor)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRect {
    corner: Pair,
    length: f64,
    width: f64,
    #[serde(default)]
    heading: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPolygon {
    points: Vec<Pair>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    start: Vec<f64>,
    goal: Vec<f64>,
    #[serde(default = "default_radius")]
    radius: f64,
    #[serde(default = "default_max_speed")]
    max_speed: f64,
}

fn default_radius() -> f64 {
    f64::from(DEFAULT_RADIUS_M)
}

fn default_max_speed() -> f64 {
    f64::from(DEFAULT_MAX_SPEED_M_S)
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct RawSonar {
    count: u32,
    range: f64,
    beam: f64,
    noise: f64,
    dropout: f64,
}

impl Default for RawSonar {
    fn default() -> Self {
        Self {
            count: DEFAULT_SONAR_COUNT as u32,
            range: f64::from(DEFAULT_SONAR_RANGE_M),
            beam: f64::from(DEFAULT_SONAR_BEAM_DEG),
            noise: 0.0,
            dropout: 0.0,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
struct RawRun {
    attempts: u32,
    rate_hz: f64,
    max_time: f64,
    seed: u64,
}

impl Default for RawRun {
    fn default() -> Self {
        Self {
            attempts: DEFAULT_ATTEMPTS,
            rate_hz: f64::from(DEFAULT_RATE_HZ),
            max_time: f64::from(DEFAULT_MAX_TIME_S),
            seed: DEFAULT_SEED,
        }
    }
}

/// Field checks that name the file and the field.
struct Checker<'a> {
    file: &'a str,
}

impl Checker<'_> {
    fn err(&self, field: impl Into<String>, message: impl fmt::Display) -> ScenarioError {
        ScenarioError::new(self.file, field, message)
    }

    /// A finite number that fits an `f32`.
    fn finite(&self, field: &str, v: f64) -> Result<f32, ScenarioError> {
        if !v.is_finite() {
            return Err(self.err(field, format_args!("must be a finite number, got {}", num(v))));
        }
        #[allow(clippy::cast_possible_truncation)]
        let f = v as f32;
        if !f.is_finite() {
            return Err(self.err(field, format_args!("out of range, got {}", num(v))));
        }
        Ok(f)
    }

    /// A finite number > 0.
    fn positive(&self, field: &str, v: f64) -> Result<f32, ScenarioError> {
        let f = self.finite(field, v)?;
        if v <= 0.0 {
            return Err(self.err(field, format_args!("must be > 0, got {}", num(v))));
        }
        Ok(f)
    }

    /// A finite number in `lo..=hi`.
    fn within(&self, field: &str, v: f64, lo: f64, hi: f64) -> Result<f32, ScenarioError> {
        let f = self.finite(field, v)?;
        if v < lo || v > hi {
            return Err(self.err(field, format_args!("must be in [{lo}, {hi}], got {}", num(v))));
        }
        Ok(f)
    }

    /// A finite number > 0 and ≤ `hi`.
    fn positive_at_most(&self, field: &str, v: f64, hi: f64) -> Result<f32, ScenarioError> {
        let f = self.positive(field, v)?;
        if v > hi {
            return Err(self.err(field, format_args!("must be ≤ {hi}, got {}", num(v))));
        }
        Ok(f)
    }

    fn point(&self, field: &str, Pair(p): Pair) -> Result<Vec2, ScenarioError> {
        Ok(Vec2::new(
            self.finite(&format!("{field}[0]"), p[0])?,
            self.finite(&format!("{field}[1]"), p[1])?,
        ))
    }
}

impl RawScenario {
    fn validate(self, file: &str, base_dir: &Path) -> Result<Scenario, ScenarioError> {
        let c = Checker { file };
        if self.name.trim().is_empty() {
            return Err(c.err("name", "must not be empty"));
        }

        // [robot] first: the radius is needed for the endpoint checks.
        let radius_m = c.positive("robot.radius", self.robot.radius)?;
        let max_speed_m_s = c.positive("robot.max_speed", self.robot.max_speed)?;
        let start = match self.robot.start.as_slice() {
            [x, y] | [x, y, _] => {
                let heading_deg = self.robot.start.get(2).copied().unwrap_or(0.0);
                Pose::new(
                    c.finite("robot.start[0]", *x)?,
                    c.finite("robot.start[1]", *y)?,
                    wrap_angle(c.finite("robot.start[2]", heading_deg)?.to_radians()),
                )
            }
            other => {
                return Err(c.err(
                    "robot.start",
                    format_args!(
                        "expected [x, y] or [x, y, heading_deg], got {} number(s)",
                        other.len()
                    ),
                ));
            }
        };
        let goal = match self.robot.goal.as_slice() {
            [x, y] => Vec2::new(c.finite("robot.goal[0]", *x)?, c.finite("robot.goal[1]", *y)?),
            other => {
                return Err(c.err(
                    "robot.goal",
                    format_args!("expected [x, y], got {} number(s)", other.len()),
                ));
            }
        };

        let s = &self.sonar;
        let count = usize::try_from(s.count).unwrap_or(usize::MAX);
        if count == 0 || count > MAX_SONARS {
            return Err(c.err(
                "sonar.count",
                format_args!(
                    "must be 1..={MAX_SONARS} (the firmware's largest ring), got {}",
                    s.count
                ),
            ));
        }
        let range_m = c.positive("sonar.range", s.range)?;
        let beam_deg = c.positive_at_most("sonar.beam", s.beam, 180.0)?;
        let noise_m = c.within("sonar.noise", s.noise, 0.0, s.range)?;
        let dropout = c.within("sonar.dropout", s.dropout, 0.0, 1.0)?;

        let r = &self.run;
        if r.attempts == 0 || r.attempts > MAX_ATTEMPTS {
            return Err(c.err(
                "run.attempts",
                format_args!("must be 1..={MAX_ATTEMPTS}, got {}", r.attempts),
            ));
        }
        let rate_hz = c.positive_at_most("run.rate_hz", r.rate_hz, MAX_RATE_HZ)?;
        let max_time_s = c.positive_at_most("run.max_time", r.max_time, MAX_TIME_S)?;

        let world = self.world.validate(&c, base_dir)?;

        let scenario = Scenario {
            name: self.name,
            source: file.to_owned(),
            world,
            robot: RobotSpec { start, goal, radius_m, max_speed_m_s },
            sonar: SonarSpec { count, range_m, beam_rad: beam_deg.to_radians(), noise_m, dropout },
            run: RunSpec { attempts: r.attempts, rate_hz, max_time_s, seed: r.seed },
        };
        let world = scenario.world()?;
        scenario.check_endpoints(&world)?;
        drop(world);
        Ok(scenario)
    }
}

impl RawWorld {
    fn validate(self, c: &Checker<'_>, base_dir: &Path) -> Result<WorldSpec, ScenarioError> {
        let (size_m, map) = match (self.size, self.map) {
            (Some(_), Some(_)) => {
                return Err(c.err("world", "give either `size` or `map`, not both"));
            }
            (None, None) => return Err(c.err("world.size", "missing (or give `world.map`)")),
            (Some(size), None) => {
                if self.map_resolution.is_some() {
                    return Err(c.err("world.map_resolution", "only meaningful with a `.map` file"));
                }
                let Pair([w, h]) = size;
                let w = c.positive_at_most("world.size[0]", w, MAX_WORLD_SIZE_M)?;
                let h = c.positive_at_most("world.size[1]", h, MAX_WORLD_SIZE_M)?;
                (Some(Vec2::new(w, h)), None)
            }
            (None, Some(map)) => (None, Some(load_map(c, base_dir, &map, self.map_resolution)?)),
        };

        if self.rect.len() > MAX_RECTS {
            return Err(c.err(
                "world.rect",
                format_args!("too many rectangles: {}, at most {MAX_RECTS}", self.rect.len()),
            ));
        }
        let mut rects = Vec::with_capacity(self.rect.len());
        for (i, r) in self.rect.iter().enumerate() {
            let f = |name: &str| format!("world.rect[{i}].{name}");
            rects.push(Rect {
                corner: c.point(&f("corner"), r.corner)?,
                length_m: c.positive(&f("length"), r.length)?,
                width_m: c.positive(&f("width"), r.width)?,
                heading_rad: wrap_angle(c.finite(&f("heading"), r.heading)?.to_radians()),
            });
        }

        if self.polygon.len() > MAX_POLYGONS {
            return Err(c.err(
                "world.polygon",
                format_args!("too many polygons: {}, at most {MAX_POLYGONS}", self.polygon.len()),
            ));
        }
        let mut polygons = Vec::with_capacity(self.polygon.len());
        for (i, p) in self.polygon.iter().enumerate() {
            let field = format!("world.polygon[{i}].points");
            let n = p.points.len();
            if !(3..=MAX_POLYGON_POINTS).contains(&n) {
                return Err(
                    c.err(field, format_args!("needs 3..={MAX_POLYGON_POINTS} points, got {n}"))
                );
            }
            let mut points = Vec::with_capacity(n);
            for (k, q) in p.points.iter().enumerate() {
                points.push(c.point(&format!("{field}[{k}]"), *q)?);
            }
            let raw: Vec<[f64; 2]> = p.points.iter().map(|q| q.0).collect();
            if let Some(problem) = polygon_problem(&raw) {
                return Err(c.err(field, problem));
            }
            polygons.push(points);
        }

        Ok(WorldSpec { size_m, map, rects, polygons })
    }
}

/// Loads `world.map`, relative to `base_dir` unless absolute.
fn load_map(
    c: &Checker<'_>,
    base_dir: &Path,
    map: &str,
    resolution: Option<f64>,
) -> Result<MapSpec, ScenarioError> {
    if map.trim().is_empty() {
        return Err(c.err("world.map", "must not be empty"));
    }
    let path = base_dir.join(map);
    let ext =
        path.extension().map(|e| e.to_string_lossy().to_ascii_lowercase()).unwrap_or_default();
    if !matches!(ext.as_str(), "yaml" | "yml" | "map") {
        return Err(c.err(
            "world.map",
            format_args!(
                "unknown map format {:?}: expected a ROS `.yaml` or a MovingAI `.map`",
                path.display().to_string()
            ),
        ));
    }
    match std::fs::metadata(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(c.err("world.map", format_args!("file not found: {}", path.display())));
        }
        Err(e) => {
            return Err(c.err("world.map", format_args!("cannot read {}: {e}", path.display())));
        }
        Ok(meta) if !meta.is_file() => {
            return Err(c.err("world.map", format_args!("not a file: {}", path.display())));
        }
        Ok(_) => {}
    }
    let (loaded, resolution_m) = match ext.as_str() {
        "yaml" | "yml" => {
            if resolution.is_some() {
                return Err(c.err(
                    "world.map_resolution",
                    "only for a MovingAI `.map` file (a ROS YAML carries its own)",
                ));
            }
            let loaded = load_ros_yaml(&path).map_err(|e| map_error(c, &path, &e))?;
            (loaded, None)
        }
        "map" => {
            let Some(r) = resolution else {
                return Err(c.err(
                    "world.map_resolution",
                    "missing: a MovingAI `.map` file needs metres per cell",
                ));
            };
            let r = c.positive_at_most("world.map_resolution", r, 100.0)?;
            let loaded = load_movingai(&path, r).map_err(|e| map_error(c, &path, &e))?;
            (loaded, Some(r))
        }
        _ => {
            return Err(c.err("world.map", "unknown map format"));
        }
    };
    Ok(MapSpec { path, resolution_m, loaded })
}

/// `world.map: …`, naming the map file once (some loader errors name it themselves).
fn map_error(c: &Checker<'_>, path: &Path, e: &MapLoadError) -> ScenarioError {
    match e {
        MapLoadError::NotFound(_) | MapLoadError::Unreadable(..) => c.err("world.map", e),
        _ => c.err("world.map", format_args!("{}: {e}", path.display())),
    }
}

/// Why `points` is not a simple polygon of non-zero area, if it is not.
fn polygon_problem(points: &[[f64; 2]]) -> Option<String> {
    let n = points.len();
    let at = |i: usize| points.get(i % n).copied().unwrap_or([0.0, 0.0]);
    for i in 0..n {
        if at(i) == at(i + 1) {
            return Some(format!("points {i} and {} are the same", (i + 1) % n));
        }
    }
    // Edge i runs from point i to point i + 1; edges that share no point must not touch.
    for i in 0..n {
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            if segments_intersect(at(i), at(i + 1), at(j), at(j + 1)) {
                return Some(format!("is not simple: edges {i} and {j} cross"));
            }
        }
    }
    // Twice the signed area (shoelace).
    let area2: f64 = (0..n)
        .map(|i| {
            let (a, b) = (at(i), at(i + 1));
            a[0] * b[1] - b[0] * a[1]
        })
        .sum();
    let scale = points.iter().flat_map(|p| p.iter()).fold(1.0_f64, |m, v| m.max(v.abs()));
    if area2.abs() <= 1e-9 * scale * scale {
        return Some("has zero area".to_owned());
    }
    // Neighbouring edges share a point; they are bad only if they fold back onto each other.
    for k in 0..n {
        if overlap_collinear(at(k), at(k + n - 1), at(k + 1)) {
            return Some(format!("is not simple: it folds back on itself at point {k}"));
        }
    }
    None
}

fn orient(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn on_segment(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Whether closed segments ab and pq share a point.
fn segments_intersect(a: [f64; 2], b: [f64; 2], p: [f64; 2], q: [f64; 2]) -> bool {
    let (d1, d2) = (orient(p, q, a), orient(p, q, b));
    let (d3, d4) = (orient(a, b, p), orient(a, b, q));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(p, q, a))
        || (d2 == 0.0 && on_segment(p, q, b))
        || (d3 == 0.0 && on_segment(a, b, p))
        || (d4 == 0.0 && on_segment(a, b, q))
}

/// Whether edges `shared→u` and `shared→v` lie on one line in the same direction (a spike).
fn overlap_collinear(shared: [f64; 2], u: [f64; 2], v: [f64; 2]) -> bool {
    let du = [u[0] - shared[0], u[1] - shared[1]];
    let dv = [v[0] - shared[0], v[1] - shared[1]];
    orient(shared, u, v) == 0.0 && du[0] * dv[0] + du[1] * dv[1] > 0.0
}

/// Turns a TOML or serde error into one line naming the field it is about.
fn toml_error(file: &str, text: &str, e: &toml::de::Error) -> ScenarioError {
    let message = plain_types(e.message().trim());
    let Some(span) = e.span() else {
        return ScenarioError::new(file, "", message);
    };
    // Does the text still parse as TOML? Then the error is about the scenario's shape, and the
    // span points into a key or value we can name.
    match DeTable::parse(text) {
        Ok(doc) => {
            // An empty span (a field missing from the top level) points at no key.
            let path = if span.is_empty() {
                String::new()
            } else {
                path_at(doc.get_ref(), &span, String::new())
            };
            // Messages name missing/unknown fields themselves; put them in the path.
            if let Some(name) = between_backticks(&message, "missing field `") {
                let field = join(&path, name);
                return ScenarioError::new(file, field, "missing (required)");
            }
            if let Some(name) = between_backticks(&message, "unknown field `") {
                let parent = path.rsplit_once('.').map_or("", |(p, _)| p);
                let field = if path.is_empty() { name.to_owned() } else { path.clone() };
                let expected = message.split_once(", ").map_or("", |(_, rest)| rest);
                let place = if parent.is_empty() {
                    "the top level".to_owned()
                } else {
                    format!("[{parent}]")
                };
                return ScenarioError::new(
                    file,
                    field,
                    format_args!("unknown key in {place} ({expected})"),
                );
            }
            let field = if path.is_empty() { line_col(text, span.start) } else { path };
            ScenarioError::new(file, field, message)
        }
        Err(_) => ScenarioError::new(file, line_col(text, span.start), message),
    }
}

/// serde's type names in plain words (`f64` → a number, `struct RawSonar` → a table).
fn plain_types(message: &str) -> String {
    let mut out = message
        .replace("expected f64", "expected a number")
        .replace("expected u32", "expected a whole number ≥ 0")
        .replace("expected u64", "expected a whole number ≥ 0")
        .replace("expected a sequence", "expected an array");
    while let Some(at) = out.find("struct Raw") {
        let ident = at + "struct ".len();
        let len =
            out[ident..].find(|c: char| !c.is_ascii_alphanumeric()).unwrap_or(out.len() - ident);
        out.replace_range(at..ident + len, "a table");
    }
    out
}

/// `v` for a message: plain for ordinary magnitudes, scientific for extreme ones.
fn num(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-4..1e7).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn between_backticks<'m>(message: &'m str, prefix: &str) -> Option<&'m str> {
    let rest = message.strip_prefix(prefix)?;
    rest.split('`').next()
}

fn join(path: &str, name: &str) -> String {
    if path.is_empty() { name.to_owned() } else { format!("{path}.{name}") }
}

fn line_col(text: &str, offset: usize) -> String {
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    format!("line {line}, column {col}")
}

/// Dotted path of the deepest key or value of `table` whose span holds `span`.
fn path_at(table: &DeTable<'_>, span: &std::ops::Range<usize>, prefix: String) -> String {
    let holds = |s: std::ops::Range<usize>| s.start <= span.start && span.end <= s.end;
    for (key, value) in table.iter() {
        let here = join(&prefix, key.get_ref());
        if holds(key.span()) {
            return here;
        }
        if let Some(deeper) = path_in_value(value.get_ref(), span, &here) {
            return deeper;
        }
        if holds(value.span()) {
            return here;
        }
    }
    prefix
}

fn path_in_value(value: &DeValue<'_>, span: &std::ops::Range<usize>, here: &str) -> Option<String> {
    let holds = |s: std::ops::Range<usize>| s.start <= span.start && span.end <= s.end;
    match value {
        DeValue::Table(t) => {
            let deeper = path_at(t, span, here.to_owned());
            (deeper != here).then_some(deeper)
        }
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let at = format!("{here}[{i}]");
                if let Some(deeper) = path_in_value(item.get_ref(), span, &at) {
                    return Some(deeper);
                }
                if holds(item.span()) {
                    return Some(at);
                }
            }
            None
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_is_simple_and_bow_tie_is_not() {
        assert_eq!(polygon_problem(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]), None);
        let bow = polygon_problem(&[[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]]);
        assert!(bow.is_some_and(|m| m.contains("not simple")));
        let flat = polygon_problem(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]);
        assert_eq!(flat.as_deref(), Some("has zero area"));
        let spike = polygon_problem(&[[0.0, 0.0], [2.0, 0.0], [1.0, 0.0], [1.0, 1.0]]);
        assert!(spike.is_some(), "a fold-back spike is not simple");
    }

    #[test]
    fn line_col_counts_from_one() {
        assert_eq!(line_col("a\nbc", 3), "line 2, column 2");
        assert_eq!(line_col("", 0), "line 1, column 1");
    }
}
