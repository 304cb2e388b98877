//! `[world]`: a room or an occupancy map, rectangles and polygons; and building the [`World`].
//!
//! Where it sits: under [`super`]; [`RawWorld`] is the table as written and its `check` loads
//! the map (relative to the scenario's folder), checks every shape (a polygon must be simple,
//! of non-zero area) and gives a [`WorldSpec`], which [`WorldSpec::build`] turns into the
//! [`World`] the simulated devices ray-cast against.

use std::fmt;
use std::path::{Path, PathBuf};

use firmware::geometry::{Vec2, wrap_angle};
use serde::Deserialize;

use super::check::{Checker, Pair};
use super::{MAX_WORLD_SIZE_M, ScenarioError};
use crate::map::{LoadedMap, MapLoadError, load_movingai, load_ros_yaml};
use crate::world::{MAX_POLYGON_POINTS, MAX_POLYGONS, MAX_RECTS, Rect, World};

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
        for (i, rect) in self.rects.iter().enumerate() {
            world
                .add_rect(*rect)
                .map_err(|e| ScenarioError::new(file, format!("world.rect[{i}]"), e))?;
        }
        for (i, points) in self.polygons.iter().enumerate() {
            world
                .add_polygon(points)
                .map_err(|e| ScenarioError::new(file, format!("world.polygon[{i}]"), e))?;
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
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRect {
    pub(super) corner: Pair,
    pub(super) length: f64,
    pub(super) width: f64,
    #[serde(default)]
    pub(super) heading: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPolygon {
    pub(super) points: Vec<Pair>,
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
        for (i, r) in self.rect.iter().enumerate() {
            let f = |name: &str| format!("world.rect[{i}].{name}");
            rects.push(Rect {
                corner: c.point(&f("corner"), r.corner)?,
                length_m: c.positive(&f("length"), r.length)?,
                width_m: c.positive(&f("width"), r.width)?,
                heading_rad: wrap_angle(c.finite(&f("heading"), r.heading)?.to_radians()),
            });
        }

        c.at_most("world.polygon", "polygons", self.polygon.len(), MAX_POLYGONS)?;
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
