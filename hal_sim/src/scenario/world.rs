//! `[world]`: a room or an occupancy map, rectangles, polygons and movers; and building the [`World`].
//!
//! Where it sits: under [`super`]; [`RawWorld`] is the table as written and its `check` loads
//! the map (relative to the scenario's folder), checks every shape (a polygon must be simple,
//! of non-zero area; a timed shape's `from_attempt`, `until_attempt`, `from_s`, `until_s`
//! in order; a mover's radius, speed and track) and gives a [`WorldSpec`], which
//! [`WorldSpec::build`] turns into the [`World`] the simulated devices ray-cast against.

use std::fmt;
use std::path::{Path, PathBuf};

use firmware::geometry::{Vec2, wrap_angle};
use serde::Deserialize;

use super::check::{Checker, Pair};
use super::{MAX_ATTEMPTS, MAX_TIME_S, MAX_WORLD_SIZE_M, ScenarioError};
use crate::map::{LoadedMap, MapLoadError, load_movingai, load_ros_yaml};
use crate::world::{
    MAX_MOVER_POINTS, MAX_MOVERS, MAX_POLYGON_POINTS, MAX_POLYGONS, MAX_RECTS, Presence, Rect,
    World,
};

/// Largest mover radius, metres.
pub const MAX_MOVER_RADIUS_M: f64 = 5.0;
/// Fastest mover, m/s (a sprinting person).
pub const MAX_MOVER_SPEED_M_S: f64 = 10.0;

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
    /// When each rectangle is there (in the order of `rects`).
    pub rect_presence: Vec<Presence>,
    /// When each polygon is there (in the order of `polygons`).
    pub polygon_presence: Vec<Presence>,
    /// Disks walking their tracks back and forth.
    pub movers: Vec<MoverSpec>,
}

/// A `[[world.mover]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct MoverSpec {
    /// Radius of the disk, metres.
    pub radius_m: f32,
    /// Walking speed, m/s.
    pub speed_mps: f32,
    /// The track, walked from the first point to the last and back.
    pub points: Vec<Vec2>,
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

impl WorldSpec {
    /// Builds the world: the room or map, then every rectangle and polygon; `file` names the
    /// scenario in errors.
    ///
    /// # Errors
    ///
    /// A world the simulator cannot hold (only possible for a hand-built spec; a checked one
    /// always builds).
    pub fn build(&self, file: &str) -> Result<World<'_>, ScenarioError> {
        let mut world = match (&self.map, self.size_m) {
            (Some(map), _) => World::from_map(map.loaded.as_map()),
            (None, Some(size)) => {
                World::new(size).map_err(|e| ScenarioError::new(file, "world.size", e))?
            }
            (None, None) => {
                return Err(ScenarioError::new(file, "world", "needs `size` or `map`"));
            }
        };
        let always = || Presence::ALWAYS;
        for (i, rect) in self.rects.iter().enumerate() {
            let presence = self.rect_presence.get(i).copied().unwrap_or_else(always);
            world
                .add_rect_timed(*rect, presence)
                .map_err(|e| ScenarioError::new(file, format!("world.rect[{i}]"), e))?;
        }
        for (i, points) in self.polygons.iter().enumerate() {
            let presence = self.polygon_presence.get(i).copied().unwrap_or_else(always);
            world
                .add_polygon_timed(points, presence)
                .map_err(|e| ScenarioError::new(file, format!("world.polygon[{i}]"), e))?;
        }
        for (i, m) in self.movers.iter().enumerate() {
            world
                .add_mover(m.radius_m, m.speed_mps, &m.points)
                .map_err(|e| ScenarioError::new(file, format!("world.mover[{i}]"), e))?;
        }
        Ok(world)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawWorld {
    pub(super) size: Option<Pair>,
    pub(super) map: Option<String>,
    pub(super) map_resolution: Option<f64>,
    #[serde(default)]
    pub(super) rect: Vec<RawRect>,
    #[serde(default)]
    pub(super) polygon: Vec<RawPolygon>,
    #[serde(default)]
    pub(super) mover: Vec<RawMover>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRect {
    pub(super) corner: Pair,
    pub(super) length: f64,
    pub(super) width: f64,
    #[serde(default)]
    pub(super) heading: f64,
    pub(super) from_attempt: Option<u32>,
    pub(super) until_attempt: Option<u32>,
    pub(super) from_s: Option<f64>,
    pub(super) until_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPolygon {
    pub(super) points: Vec<Pair>,
    pub(super) from_attempt: Option<u32>,
    pub(super) until_attempt: Option<u32>,
    pub(super) from_s: Option<f64>,
    pub(super) until_s: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMover {
    pub(super) radius: f64,
    pub(super) speed: f64,
    pub(super) points: Vec<Pair>,
}

/// A shape's timing keys as written; all absent = always there.
struct RawTiming {
    from_attempt: Option<u32>,
    until_attempt: Option<u32>,
    from_s: Option<f64>,
    until_s: Option<f64>,
}

impl RawTiming {
    /// The [`Presence`] these keys describe: attempts in 1..=[`MAX_ATTEMPTS`] with from ≤
    /// until, seconds in [0, [`MAX_TIME_S`]] with from < until; `field` names the shape.
    fn check(&self, c: &Checker<'_>, field: &str) -> Result<Presence, ScenarioError> {
        let f = |key: &str| format!("{field}.{key}");
        let attempt = |key: &str, v: Option<u32>, default: u32| match v {
            None => Ok(default),
            Some(a) if (1..=MAX_ATTEMPTS).contains(&a) => Ok(a),
            Some(a) => Err(c.err(f(key), format_args!("must be 1..={MAX_ATTEMPTS}, got {a}"))),
        };
        let from_attempt = attempt("from_attempt", self.from_attempt, 1)?;
        let until_attempt = attempt("until_attempt", self.until_attempt, u32::MAX)?;
        if until_attempt < from_attempt {
            return Err(c.err(
                f("until_attempt"),
                format_args!("must be at least from_attempt ({from_attempt}), got {until_attempt}"),
            ));
        }
        let from_s = match self.from_s {
            Some(v) => c.within(&f("from_s"), v, 0.0, MAX_TIME_S)?,
            None => 0.0,
        };
        let until_s = match self.until_s {
            Some(v) => {
                let u = c.within(&f("until_s"), v, 0.0, MAX_TIME_S)?;
                if u <= from_s {
                    return Err(c.err(
                        f("until_s"),
                        format_args!("must be after from_s ({from_s} s), got {u} s"),
                    ));
                }
                u
            }
            None => f32::INFINITY,
        };
        Ok(Presence { from_attempt, until_attempt, from_s, until_s })
    }
}

impl RawWorld {
    /// `[world]`: a `size` or a `map` (loaded now, relative to `base_dir`), then every
    /// rectangle and polygon, each within its count and in SI units and radians.
    pub(super) fn check(
        self,
        c: &Checker<'_>,
        base_dir: &Path,
    ) -> Result<WorldSpec, ScenarioError> {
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

        c.at_most("world.rect", "rectangles", self.rect.len(), MAX_RECTS)?;
        let mut rects = Vec::with_capacity(self.rect.len());
        let mut rect_presence = Vec::with_capacity(self.rect.len());
        for (i, r) in self.rect.iter().enumerate() {
            let f = |name: &str| format!("world.rect[{i}].{name}");
            rects.push(Rect {
                corner: c.point(&f("corner"), r.corner)?,
                length_m: c.positive_at_most(&f("length"), r.length, MAX_WORLD_SIZE_M)?,
                width_m: c.positive_at_most(&f("width"), r.width, MAX_WORLD_SIZE_M)?,
                heading_rad: wrap_angle(c.finite(&f("heading"), r.heading)?.to_radians()),
            });
            let timing = RawTiming {
                from_attempt: r.from_attempt,
                until_attempt: r.until_attempt,
                from_s: r.from_s,
                until_s: r.until_s,
            };
            rect_presence.push(timing.check(c, &format!("world.rect[{i}]"))?);
        }

        c.at_most("world.polygon", "polygons", self.polygon.len(), MAX_POLYGONS)?;
        let mut polygons = Vec::with_capacity(self.polygon.len());
        let mut polygon_presence = Vec::with_capacity(self.polygon.len());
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
            let timing = RawTiming {
                from_attempt: p.from_attempt,
                until_attempt: p.until_attempt,
                from_s: p.from_s,
                until_s: p.until_s,
            };
            polygon_presence.push(timing.check(c, &format!("world.polygon[{i}]"))?);
        }

        let movers = check_movers(c, &self.mover)?;
        Ok(WorldSpec { size_m, map, rects, polygons, rect_presence, polygon_presence, movers })
    }
}

/// `[[world.mover]]`: each disk's radius, speed and track, within their bounds.
fn check_movers(c: &Checker<'_>, raw: &[RawMover]) -> Result<Vec<MoverSpec>, ScenarioError> {
    c.at_most("world.mover", "movers", raw.len(), MAX_MOVERS)?;
    let mut movers = Vec::with_capacity(raw.len());
    for (i, m) in raw.iter().enumerate() {
        let f = |name: &str| format!("world.mover[{i}].{name}");
        let radius_m = c.positive_at_most(&f("radius"), m.radius, MAX_MOVER_RADIUS_M)?;
        let speed_mps = c.within(&f("speed"), m.speed, 0.0, MAX_MOVER_SPEED_M_S)?;
        let n = m.points.len();
        if !(1..=MAX_MOVER_POINTS).contains(&n) {
            return Err(
                c.err(f("points"), format_args!("needs 1..={MAX_MOVER_POINTS} points, got {n}"))
            );
        }
        let mut points = Vec::with_capacity(n);
        for (k, q) in m.points.iter().enumerate() {
            points.push(c.point(&format!("{}[{k}]", f("points")), *q)?);
        }
        movers.push(MoverSpec { radius_m, speed_mps, points });
    }
    Ok(movers)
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
}
