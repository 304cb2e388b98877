//! Start/goal pairs drawn from the real maps of `../shared/maps`, seeded and reproducible.
//!
//! Where it sits: at the front of `ehpf-sim bench maps` ([`crate::bench_maps`]): it loads each
//! map set with the crate's own loaders ([`crate::map::load_movingai`],
//! [`crate::map::load_ros_yaml`]), rasterises it into the δ-inflated configuration space of
//! the baselines ([`Raster`]), draws pairs, and builds each pair's scenario exactly as
//! `ehpf-sim run --map FILE --start X,Y,DEG --goal X,Y` does ([`Scenario::on_map`]).
//!
//! The map sets ([`MAP_SETS`]): MovingAI arena and den312d at 0.5 m per cell, maze-32-32-2
//! and room-64-64-8 at 1 m per cell (every door at least 1 m wide), and the ROS maps depot,
//! warehouse, willow and TurtleBot3 at their own resolution.
//!
//! How pairs are drawn ([`PairRules`]):
//!
//! - **MovingAI**: problems of the map's `.scen` file, cells converted exactly (DESIGN.md "Map
//!   frames": cell (x, y) has its centre at ((x + 0.5)·r, (H − y − 0.5)·r)). A problem is a
//!   candidate when start and goal are at least [`PairRules::min_separation_m`] apart and in
//!   one connected component of the inflated raster; the candidates are shuffled with the
//!   seed and the first n kept. Starts are NOT moved away from walls: at 0.5 m per cell a start
//!   beside a wall is 0.25 m from it, inside the planner's padding, as the `.scen` has it.
//! - **ROS**: start and goal are centres of free cells of the largest connected component of
//!   the inflated raster (so every pair is reachable), both at least
//!   [`PairRules::radius_m`] + [`PairRules::margin_m`] from every obstacle and at least
//!   [`PairRules::min_separation_m`] apart, drawn uniformly by rejection.
//! - **Both**: the start heading is a whole number of degrees drawn uniformly, so that the
//!   `command` of a pair reproduces it bit for bit; each pair has its own seed (the
//!   scenario's `run.seed`) derived from the suite seed, the set and the pair's index.
//!
//! Connectivity is that of the baselines: 8-connected free cells, a diagonal step only when
//! both side cells are free. Drawing n + k pairs gives the same first n pairs as drawing n,
//! so `--quick` runs a prefix of the full benchmark.

use std::path::{Path, PathBuf};

use firmware::{Pose, Vec2};

use crate::baseline::Raster;
use crate::map::{LoadedMap, load_movingai, load_ros_yaml};
use crate::rng::Rng;
use crate::scenario::{Scenario, ScenarioError};
use crate::world::World;

/// Where a map set's cells come from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MapSource {
    /// A MovingAI `.map` and its `.scen`, relative to the maps folder, at a stated resolution.
    MovingAi {
        /// The `.map` file.
        map: &'static str,
        /// The `.scen` file of its problems.
        scen: &'static str,
        /// Metres per cell.
        resolution_m: f32,
    },
    /// A ROS map_server YAML (its image beside it), relative to the maps folder.
    Ros {
        /// The `.yaml` file.
        yaml: &'static str,
    },
}

/// One map set of the benchmark.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapSet {
    /// Short name, used in tables, JSON and file names.
    pub name: &'static str,
    /// Its files.
    pub source: MapSource,
}

impl MapSet {
    /// The map file this set is run on (the `.map` or the `.yaml`), relative to the folder.
    pub fn map_file(&self) -> &'static str {
        match self.source {
            MapSource::MovingAi { map, .. } => map,
            MapSource::Ros { yaml } => yaml,
        }
    }

    /// Metres per cell given to the loader (`None` for ROS: the YAML carries its own).
    pub fn resolution_m(&self) -> Option<f32> {
        match self.source {
            MapSource::MovingAi { resolution_m, .. } => Some(resolution_m),
            MapSource::Ros { .. } => None,
        }
    }
}

/// The map sets of `ehpf-sim bench maps`, in table order.
pub const MAP_SETS: [MapSet; 8] = [
    MapSet {
        name: "arena",
        source: MapSource::MovingAi {
            map: "movingai/gppc/arena.map",
            scen: "movingai/gppc/arena.map.scen",
            resolution_m: 0.5,
        },
    },
    MapSet {
        name: "den312d",
        source: MapSource::MovingAi {
            map: "movingai/gppc/den312d.map",
            scen: "movingai/gppc/den312d.map.scen",
            resolution_m: 0.5,
        },
    },
    MapSet {
        name: "maze-32-32-2",
        source: MapSource::MovingAi {
            map: "movingai/mapf/maze-32-32-2.map",
            scen: "movingai/mapf/maze-32-32-2-random-1.scen",
            resolution_m: 1.0,
        },
    },
    MapSet {
        name: "room-64-64-8",
        source: MapSource::MovingAi {
            map: "movingai/mapf/room-64-64-8.map",
            scen: "movingai/mapf/room-64-64-8-random-1.scen",
            resolution_m: 1.0,
        },
    },
    MapSet { name: "depot", source: MapSource::Ros { yaml: "ros/nav2_bringup/depot.yaml" } },
    MapSet {
        name: "warehouse",
        source: MapSource::Ros { yaml: "ros/nav2_bringup/warehouse.yaml" },
    },
    MapSet {
        name: "willow",
        source: MapSource::Ros { yaml: "ros/turtlebot_navigation/willow-2010-02-18-0.10.yaml" },
    },
    MapSet {
        name: "turtlebot3",
        source: MapSource::Ros { yaml: "ros/turtlebot3_navigation2/map.yaml" },
    },
];

/// The rules pairs are drawn by (see the module doc), with documented defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairRules {
    /// Robot radius δ: the inflation of the raster, metres.
    pub radius_m: f32,
    /// Cell of the inflated raster, metres (the baselines' `raster_m`).
    pub raster_m: f32,
    /// Least straight-line distance between start and goal, metres.
    pub min_separation_m: f32,
    /// ROS pairs: start and goal at least δ + this from every obstacle, metres.
    pub margin_m: f32,
    /// ROS pairs: most random cells tried per pair before giving up.
    pub max_tries: u32,
}

impl Default for PairRules {
    /// δ = 0.2 m on the 0.05 m raster of the baselines, pairs at least 3 m apart, ROS starts
    /// and goals at least 0.3 m (δ + 0.1 m) from obstacles, 100 000 tries per pair.
    fn default() -> Self {
        Self {
            radius_m: crate::scenario::DEFAULT_RADIUS_M,
            raster_m: crate::baseline::BaselineConfig::default().raster_m,
            min_separation_m: 3.0,
            margin_m: 0.1,
            max_tries: 100_000,
        }
    }
}

/// Why a map set could not be loaded or sampled: the file and what is wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct PairError {
    /// The file at fault.
    pub file: PathBuf,
    /// What is wrong with it.
    pub message: String,
}

impl core::fmt::Display for PairError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.file.display(), self.message)
    }
}

impl std::error::Error for PairError {}

/// Where a pair came from.
#[derive(Clone, Debug, PartialEq)]
pub enum PairOrigin {
    /// A problem of a `.scen` file.
    Scen {
        /// Its line in the file, from 1.
        line: usize,
        /// The file's optimal length (octile, no corner cutting), metres.
        optimal_m: f64,
    },
    /// Drawn among the free cells of one connected component.
    Component {
        /// Cells of the component.
        cells: usize,
    },
}

/// One start/goal pair of a map set.
#[derive(Clone, Debug, PartialEq)]
pub struct Pair {
    /// The set's name.
    pub set: &'static str,
    /// Index within the set, from 0.
    pub index: usize,
    /// Seed of the pair's run (`run.seed`).
    pub seed: u64,
    /// Start position, metres.
    pub start: Vec2,
    /// Start heading, whole degrees.
    pub heading_deg: u32,
    /// Goal, metres.
    pub goal: Vec2,
    /// Where it came from.
    pub origin: PairOrigin,
}

impl Pair {
    /// `set-index`, the pair's name in tables and file names.
    pub fn name(&self) -> String {
        format!("{}-{}", self.set, self.index)
    }

    /// Start pose (heading in radians).
    pub fn start_pose(&self) -> Pose {
        Pose::new(self.start.x, self.start.y, (self.heading_deg as f32).to_radians())
    }

    /// Straight-line distance from start to goal, metres.
    pub fn separation_m(&self) -> f32 {
        (self.goal - self.start).norm()
    }
}

/// The free cells of a raster split into connected components (8-connected, no corner
/// cutting, as the baselines move).
#[derive(Clone, Debug, PartialEq)]
pub struct Components {
    width: usize,
    /// Component of each cell, from 1; 0 for blocked cells.
    label: Vec<u32>,
    /// Cells of each component; `sizes[k - 1]` for label k.
    sizes: Vec<usize>,
}

impl Components {
    /// Labels the free cells of `raster` by flood fill.
    pub fn of_raster(raster: &Raster) -> Self {
        let (w, h) = raster.size();
        let mut label = vec![0u32; w * h];
        let mut sizes = Vec::new();
        let mut stack = Vec::new();
        let free = |c: i64, r: i64| !raster.is_blocked(c, r);
        for seed in 0..w * h {
            let (c0, r0) = ((seed % w) as i64, (seed / w) as i64);
            if label[seed] != 0 || !free(c0, r0) {
                continue;
            }
            let k = sizes.len() as u32 + 1;
            let mut size = 0usize;
            label[seed] = k;
            stack.push(seed);
            while let Some(i) = stack.pop() {
                size += 1;
                let (c, r) = ((i % w) as i64, (i / w) as i64);
                for (dx, dy) in NEIGHBOURS8 {
                    let (nc, nr) = (c + dx, r + dy);
                    if !free(nc, nr) || (dx != 0 && dy != 0 && !(free(nc, r) && free(c, nr))) {
                        continue;
                    }
                    let j = nr as usize * w + nc as usize;
                    if label[j] == 0 {
                        label[j] = k;
                        stack.push(j);
                    }
                }
            }
            sizes.push(size);
        }
        Self { width: w, label, sizes }
    }

    /// The component of cell (col, row), `None` for a blocked or outside cell.
    pub fn of_cell(&self, col: i64, row: i64) -> Option<u32> {
        if col < 0 || row < 0 || col as usize >= self.width {
            return None;
        }
        let k = *self.label.get(row as usize * self.width + col as usize)?;
        (k != 0).then_some(k)
    }

    /// The largest component (the lowest label among equals) and its size.
    pub fn largest(&self) -> Option<(u32, usize)> {
        let mut best: Option<(u32, usize)> = None;
        for (i, &n) in self.sizes.iter().enumerate() {
            if best.is_none_or(|(_, b)| n > b) {
                best = Some((i as u32 + 1, n));
            }
        }
        best
    }

    /// Indices (row · width + col) of the cells of component `k`, in raster order.
    pub fn cells(&self, k: u32) -> Vec<usize> {
        self.label.iter().enumerate().filter(|&(_, &l)| l == k).map(|(i, _)| i).collect()
    }

    /// Number of components.
    pub fn count(&self) -> usize {
        self.sizes.len()
    }
}

const NEIGHBOURS8: [(i64, i64); 8] =
    [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)];

/// A map set loaded from the maps folder: its cells, the inflated raster and its components.
#[derive(Debug)]
pub struct MapSetData {
    /// The set.
    pub set: MapSet,
    /// The map file, inside the maps folder.
    pub map_path: PathBuf,
    /// The loaded cells.
    pub map: LoadedMap,
    /// The δ-inflated raster of the whole map (the baselines' configuration space).
    pub raster: Raster,
    /// Connected components of its free cells.
    pub components: Components,
    /// The scen file (MovingAI sets).
    scen_path: Option<PathBuf>,
}

impl MapSetData {
    /// Loads `set` from `maps_dir` and rasterises it with `rules`.
    ///
    /// # Errors
    /// A [`PairError`] naming the file that is missing or corrupt.
    pub fn load(maps_dir: &Path, set: MapSet, rules: &PairRules) -> Result<Self, PairError> {
        let map_path = maps_dir.join(set.map_file());
        let loaded = match set.source {
            MapSource::MovingAi { resolution_m, .. } => load_movingai(&map_path, resolution_m),
            MapSource::Ros { .. } => load_ros_yaml(&map_path),
        }
        .map_err(|e| PairError { file: map_path.clone(), message: e.to_string() })?;
        let scen_path = match set.source {
            MapSource::MovingAi { scen, .. } => Some(maps_dir.join(scen)),
            MapSource::Ros { .. } => None,
        };
        let raster =
            Raster::of_world(&World::from_map(loaded.as_map()), rules.radius_m, rules.raster_m);
        let components = Components::of_raster(&raster);
        Ok(Self { set, map_path, map: loaded, raster, components, scen_path })
    }

    /// The world of the map (no extra obstacles), as a scenario on it builds it.
    pub fn world(&self) -> World<'_> {
        World::from_map(self.map.as_map())
    }

    /// Draws `n` pairs with `seed` (see the module doc).
    ///
    /// # Errors
    /// A [`PairError`] for an unreadable or malformed `.scen`, or a map with too few pairs
    /// Pair `index` of this set's draw with `seed`, its heading drawn from `rng`.
    fn pair(
        &self,
        index: usize,
        seed: u64,
        (start, goal): (Vec2, Vec2),
        origin: PairOrigin,
        rng: &mut Rng,
    ) -> Pair {
        Pair {
            set: self.set.name,
            index,
            seed: self.pair_seed(seed, index),
            start,
            heading_deg: (rng.next_u64() % 360) as u32,
            goal,
            origin,
        }
    }

    /// that satisfy the rules.
    pub fn sample(&self, n: usize, seed: u64, rules: &PairRules) -> Result<Vec<Pair>, PairError> {
        let mut rng = Rng::new(seed ^ name_hash(self.set.name));
        match &self.scen_path {
            Some(scen) => self.sample_scen(scen, n, seed, &mut rng, rules),
            None => self.sample_component(n, seed, &mut rng, rules),
        }
    }

    fn pair_seed(&self, seed: u64, index: usize) -> u64 {
        Rng::new(seed ^ name_hash(self.set.name) ^ ((index as u64 + 1) << 32)).next_u64()
    }

    fn component_at(&self, p: Vec2) -> Option<u32> {
        let (c, r) = self.raster.cell_of(p);
        self.components.of_cell(c, r)
    }

    fn sample_scen(
        &self,
        scen: &Path,
        n: usize,
        seed: u64,
        rng: &mut Rng,
        rules: &PairRules,
    ) -> Result<Vec<Pair>, PairError> {
        let err = |message: String| PairError { file: scen.to_path_buf(), message };
        let text = std::fs::read_to_string(scen).map_err(|e| err(format!("cannot read: {e}")))?;
        let map = self.map.as_map();
        let r = map.resolution_m();
        let height = map.height() as f32;
        let mut candidates = Vec::new();
        for (i, line) in text.lines().enumerate() {
            let line_no = i + 1;
            if line.trim().is_empty() || (i == 0 && line.starts_with("version")) {
                continue;
            }
            let f: Vec<&str> = line.split('\t').collect();
            let [_, _, mw, mh, sx, sy, gx, gy, opt] = f[..] else {
                return Err(err(format!("line {line_no}: expected 9 tab-separated columns")));
            };
            let num = |s: &str| {
                s.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| err(format!("line {line_no}: {s:?} is not a number")))
            };
            if num(mw)? as usize != map.width() || num(mh)? as usize != map.height() {
                return Err(err(format!(
                    "line {line_no}: problem for a {mw}x{mh} map, the map is {}x{}",
                    map.width(),
                    map.height()
                )));
            }
            let cell =
                |x: f64, y: f64| Vec2::new((x as f32 + 0.5) * r, (height - y as f32 - 0.5) * r);
            let (start, goal) = (cell(num(sx)?, num(sy)?), cell(num(gx)?, num(gy)?));
            if (goal - start).norm() < rules.min_separation_m {
                continue;
            }
            let same = self.component_at(start).is_some_and(|k| Some(k) == self.component_at(goal));
            if same {
                candidates.push((line_no, start, goal, num(opt)? * f64::from(r)));
            }
        }
        if candidates.len() < n {
            return Err(err(format!(
                "only {} problems at least {} m apart in one component, {n} asked for",
                candidates.len(),
                rules.min_separation_m
            )));
        }
        // Fisher–Yates, then the first n: more pairs keep the first ones.
        for i in (1..candidates.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            candidates.swap(i, j);
        }
        Ok(candidates
            .into_iter()
            .take(n)
            .enumerate()
            .map(|(index, (line, start, goal, optimal_m))| {
                let origin = PairOrigin::Scen { line, optimal_m };
                self.pair(index, seed, (start, goal), origin, rng)
            })
            .collect())
    }

    fn sample_component(
        &self,
        n: usize,
        seed: u64,
        rng: &mut Rng,
        rules: &PairRules,
    ) -> Result<Vec<Pair>, PairError> {
        let err = |message: String| PairError { file: self.map_path.clone(), message };
        let Some((k, size)) = self.components.largest() else {
            return Err(err(format!("no free cell {} m from every obstacle", rules.radius_m)));
        };
        let cells = self.components.cells(k);
        let world = self.world();
        let (w, _) = self.raster.size();
        let clear = rules.radius_m + rules.margin_m;
        let draw = |rng: &mut Rng| -> Option<Vec2> {
            for _ in 0..rules.max_tries {
                let i = *cells.get((rng.next_u64() % cells.len() as u64) as usize)?;
                let p = self.raster.centre(i % w, i / w);
                if !world.disk_collides(p, clear) {
                    return Some(p);
                }
            }
            None
        };
        let mut pairs = Vec::with_capacity(n);
        for index in 0..n {
            let too_few = || {
                err(format!(
                    "cannot draw pair {index}: no cells {clear} m from obstacles and {} m apart \
                     in {} tries",
                    rules.min_separation_m, rules.max_tries
                ))
            };
            let start = draw(rng).ok_or_else(too_few)?;
            let mut goal = None;
            for _ in 0..rules.max_tries {
                let g = draw(rng).ok_or_else(too_few)?;
                if (g - start).norm() >= rules.min_separation_m {
                    goal = Some(g);
                    break;
                }
            }
            let goal = goal.ok_or_else(too_few)?;
            let origin = PairOrigin::Component { cells: size };
            pairs.push(self.pair(index, seed, (start, goal), origin, rng));
        }
        Ok(pairs)
    }

    /// The scenario of `pair`, as `ehpf-sim run --map` builds it (every other setting at its
    /// default: 3 attempts of 600 s), named after the pair and seeded with its seed.
    ///
    /// # Errors
    /// A [`ScenarioError`] if the map or the pair does not validate.
    pub fn scenario(&self, pair: &Pair, max_time_s: f32) -> Result<Scenario, ScenarioError> {
        let mut s = Scenario::on_map(
            &self.map_path,
            self.set.resolution_m(),
            pair.start_pose(),
            pair.goal,
        )?;
        s.name = pair.name();
        s.run.seed = pair.seed;
        s.run.max_time_s = max_time_s;
        Ok(s)
    }

    /// The `ehpf-sim run` command that runs `pair` alone, `max_time_s` per attempt.
    pub fn command(&self, pair: &Pair, max_time_s: f32) -> String {
        let res =
            self.set.resolution_m().map(|r| format!(" --map-resolution {r}")).unwrap_or_default();
        format!(
            "ehpf-sim run --map {}{res} --start {},{},{} --goal {},{} --max-time {max_time_s}",
            self.map_path.display(),
            pair.start.x,
            pair.start.y,
            pair.heading_deg,
            pair.goal.x,
            pair.goal.y
        )
    }
}

/// FNV-1a of a set's name: each set draws from its own stream.
fn name_hash(name: &str) -> u64 {
    name.bytes()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::theta_star;
    use crate::report::Outcome;

    const MAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/maps");

    fn set(name: &str) -> MapSet {
        MAP_SETS.iter().copied().find(|s| s.name == name).unwrap_or_else(|| panic!("{name}"))
    }

    fn load(name: &str) -> MapSetData {
        MapSetData::load(Path::new(MAPS), set(name), &PairRules::default())
            .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn sampling_is_seeded_reproducible_and_a_prefix_of_a_larger_sample() {
        let rules = PairRules::default();
        for name in ["arena", "depot"] {
            let data = load(name);
            let a = data.sample(4, 7, &rules).unwrap_or_else(|e| panic!("{e}"));
            let b = data.sample(4, 7, &rules).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(a, b, "{name}");
            let more = data.sample(6, 7, &rules).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(a[..], more[..4], "{name}");
            let other = data.sample(4, 8, &rules).unwrap_or_else(|e| panic!("{e}"));
            assert_ne!(a, other, "{name}");
            let seeds: std::collections::BTreeSet<u64> = a.iter().map(|p| p.seed).collect();
            assert_eq!(seeds.len(), 4, "{name}: one seed per pair");
        }
    }

    #[test]
    fn every_ros_pair_is_reachable_clear_and_apart() {
        let rules = PairRules::default();
        for name in ["depot", "turtlebot3"] {
            let data = load(name);
            let world = data.world();
            for pair in data.sample(5, 3, &rules).unwrap_or_else(|e| panic!("{e}")) {
                assert!(pair.separation_m() >= rules.min_separation_m, "{pair:?}");
                for p in [pair.start, pair.goal] {
                    assert!(world.clearance(p) > rules.radius_m + rules.margin_m, "{pair:?}");
                }
                let run = theta_star(&data.raster, pair.start, pair.goal);
                assert_eq!(run.outcome, Outcome::Reached, "{}: {}", pair.name(), run.note);
                assert!(data.scenario(&pair, 600.0).is_ok(), "{pair:?}");
            }
        }
    }

    #[test]
    fn movingai_pairs_are_scen_problems_in_the_design_frame() {
        let data = load("maze-32-32-2");
        let pairs = data.sample(3, 1, &PairRules::default()).unwrap_or_else(|e| panic!("{e}"));
        let text = std::fs::read_to_string(
            Path::new(MAPS).join("movingai/mapf/maze-32-32-2-random-1.scen"),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let lines: Vec<&str> = text.lines().collect();
        for pair in &pairs {
            let PairOrigin::Scen { line, optimal_m } = pair.origin else { panic!("{pair:?}") };
            let f: Vec<f32> =
                lines[line - 1].split('\t').skip(4).map(|v| v.parse().unwrap_or(-1.0)).collect();
            // 1 m per cell, 32 rows: cell (x, y) at (x + 0.5, 32 − y − 0.5).
            assert_eq!(pair.start, Vec2::new(f[0] + 0.5, 31.5 - f[1]));
            assert_eq!(pair.goal, Vec2::new(f[2] + 0.5, 31.5 - f[3]));
            assert!((optimal_m - f64::from(f[4])).abs() < 1e-3);
            let run = theta_star(&data.raster, pair.start, pair.goal);
            assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        }
    }

    #[test]
    fn a_missing_maps_folder_names_the_file() {
        let e =
            MapSetData::load(Path::new("/nonexistent/maps"), set("depot"), &PairRules::default())
                .map(|_| ())
                .unwrap_err();
        assert!(e.to_string().starts_with("/nonexistent/maps/ros/nav2_bringup/depot.yaml"), "{e}");
    }

    #[test]
    fn components_do_not_connect_through_a_corner() {
        // Two free cells touching only at a corner, between two blocked ones, are apart.
        let mut world = World::new(Vec2::new(2.0, 2.0)).unwrap_or_else(|e| panic!("{e}"));
        for corner in [Vec2::new(1.0, 0.0), Vec2::new(0.0, 1.0)] {
            world
                .add_rect(crate::world::Rect {
                    corner,
                    length_m: 1.0,
                    width_m: 1.0,
                    heading_rad: 0.0,
                })
                .unwrap_or_else(|e| panic!("{e}"));
        }
        let raster = Raster::of_world(&world, 0.05, 0.25);
        let c = Components::of_raster(&raster);
        assert_eq!(c.count(), 2);
        assert_ne!(c.of_cell(1, 1), c.of_cell(6, 6));
        assert_eq!(c.of_cell(5, 1), None);
    }
}
