//! Pictures of worlds and runs, like the paper's figures.
//!
//! The last stop of DESIGN.md's flow on the host: after (or before) a run, [`Picture`] draws
//! the world (outer wall, rectangles, polygons, occupancy-map cells), start and goal, and
//! whatever the caller adds: the path of each attempt in its own colour with a legend (Figs. 9,
//! 10, 12, 13), sonar rays from a pose, the sensed region Ω_s as local-grid cells, the local
//! potential field of one planning step as a heat map with its streamline (Fig. 8), and points
//! such as q_s and q_p. Plain string building; grids of cells (maps, heat maps) go in as one
//! embedded PNG each, so a 1.6-million-cell map stays a few hundred kilobytes.
//!
//! One file per concern: `frame.rs` (world to canvas, axes), `raster.rs` (grids as PNG),
//! `draw.rs` (the layers), `legend.rs`, and this file (the builder and the drawing order).
//!
//! World coordinates are metres with y up; the SVG flips them. Drawing never fails: points
//! that are not finite are skipped, and a grid whose value slice is shorter than
//! `width × height` is drawn as far as it goes.
//!
//! ```
//! use firmware::geometry::{Pose, Vec2};
//! use hal_sim::svg::Picture;
//! use hal_sim::world::World;
//!
//! let world = World::new(Vec2::new(12.0, 12.0)).unwrap();
//! let svg = Picture::new(&world)
//!     .title("empty room")
//!     .start_goal(Pose::new(10.0, 11.0, 0.0), Vec2::new(2.0, 2.0))
//!     .path("attempt 1", &[Vec2::new(10.0, 11.0), Vec2::new(2.0, 2.0)])
//!     .render();
//! assert!(svg.starts_with("<svg") && svg.contains("<polyline"));
//! ```

mod draw;
mod frame;
mod legend;
mod raster;

use std::fmt::Write as _;
use std::path::Path;

use firmware::geometry::{Pose, Vec2};

use crate::scenario::Scenario;
use crate::world::World;
use draw::{escape, render_item, render_scale_bar, render_start_goal};
use frame::Frame;
use raster::{Raster, raster_rgba, render_raster, viridis};

/// Longest side of the drawn world, pixels, unless [`Picture::size_px`] says otherwise.
pub const DEFAULT_SIZE_PX: f32 = 720.0;

/// Colours of successive paths (attempt 1, 2, ...), cycled.
pub const PATH_COLOURS: [&str; 8] =
    ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

const MARGIN_PX: f32 = 48.0;
const TITLE_PX: f32 = 34.0;
const BOTTOM_PX: f32 = 56.0;
const OBSTACLE_FILL: &str = "#555555";
/// Fill of a shape that is there only at times.
const TIMED_FILL: &str = "#9e9ac8";
const TIMED_OPACITY: f32 = 0.45;
/// Colour of a mover and its track.
const MOVER_COLOUR: &str = "#6a51a3";

/// What one cell of a local grid is, for [`Picture::grid_kinds`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CellKind {
    /// Not sensed: outside Ω_s (drawn transparent).
    Unknown,
    /// Sensed free space.
    Free,
    /// Sensed obstacle, inflated by δ.
    Obstacle,
    /// The source q_s (V = 1).
    Source,
    /// The sink q_p (V = 0).
    Sink,
}

#[derive(Clone, Debug)]
enum Item {
    Path { colour: &'static str, points: Vec<Vec2> },
    Rays { pose: Pose, rays: Vec<(f32, Option<f32>)>, max_range_m: f32 },
    Robot { pose: Pose, radius_m: f32 },
    Streamline { points: Vec<Vec2> },
    Marker { position: Vec2, label: String },
}

#[derive(Clone, Debug)]
enum Swatch {
    Line { colour: &'static str, dashed: bool },
    Fill { colour: &'static str, opacity: f32 },
    Ramp,
}

/// An SVG picture of a world, built up call by call and turned into text by [`Picture::render`].
#[derive(Debug)]
pub struct Picture<'a> {
    world: &'a World<'a>,
    title: Option<String>,
    size_px: f32,
    start_goal: Option<(Pose, Vec2)>,
    rasters: Vec<Raster>,
    items: Vec<Item>,
    legend: Vec<(String, Swatch)>,
    paths: usize,
}
impl<'a> Picture<'a> {
    /// A picture of `world` alone. Shapes that are there only at times are drawn light and
    /// dashed with their times written in them, movers as their dashed track with the disk at
    /// its first point; the legend says so.
    pub fn new(world: &'a World<'a>) -> Self {
        let mut pic = Self {
            world,
            title: None,
            size_px: DEFAULT_SIZE_PX,
            start_goal: None,
            rasters: Vec::new(),
            items: Vec::new(),
            legend: Vec::new(),
            paths: 0,
        };
        let timed = world.rect_presence().iter().chain(world.polygon_presence());
        if timed.into_iter().any(|p| !p.is_always()) {
            let swatch = Swatch::Fill { colour: TIMED_FILL, opacity: TIMED_OPACITY };
            pic.add_legend_once("obstacle at times only", swatch);
        }
        if !world.movers().is_empty() {
            pic.add_legend_once(
                "mover's track",
                Swatch::Line { colour: MOVER_COLOUR, dashed: true },
            );
        }
        pic
    }

    /// A picture of a scenario's world with its name as title, its start, goal and the
    /// robot's disk at the start.
    pub fn for_scenario(world: &'a World<'a>, scenario: &Scenario) -> Self {
        Self::new(world)
            .title(&scenario.name)
            .start_goal(scenario.robot.start, scenario.robot.goal)
            .robot(scenario.robot.start, scenario.robot.radius_m)
    }

    /// Sets the title drawn above the world.
    pub fn title(mut self, text: &str) -> Self {
        self.title = Some(text.to_owned());
        self
    }

    /// Sets the longest side of the drawn world in pixels (clamped to 100..=8000).
    pub fn size_px(mut self, px: f32) -> Self {
        self.size_px = if px.is_finite() { px.clamp(100.0, 8000.0) } else { DEFAULT_SIZE_PX };
        self
    }

    /// Marks the start pose (with its heading) and the goal.
    pub fn start_goal(mut self, start: Pose, goal: Vec2) -> Self {
        self.start_goal = Some((start, goal));
        self
    }

    /// Adds a path (one attempt) in the next colour, with `label` in the legend.
    pub fn path(mut self, label: &str, points: &[Vec2]) -> Self {
        let colour = PATH_COLOURS.get(self.paths % PATH_COLOURS.len()).copied().unwrap_or("#000");
        self.paths += 1;
        self.items.push(Item::Path { colour, points: points.to_vec() });
        self.legend.push((label.to_owned(), Swatch::Line { colour, dashed: false }));
        self
    }

    /// Adds the robot's disk of `radius_m` at `pose`, with a tick showing its heading.
    pub fn robot(mut self, pose: Pose, radius_m: f32) -> Self {
        self.items.push(Item::Robot { pose, radius_m });
        self
    }

    /// Adds sonar rays from `pose`: each `(angle_rad, range)` has its angle relative to the
    /// robot's heading and the measured range in metres, or `None` for no echo (drawn faint
    /// and dashed out to `max_range_m`).
    pub fn sonar_rays(mut self, pose: Pose, rays: &[(f32, Option<f32>)], max_range_m: f32) -> Self {
        self.items.push(Item::Rays { pose, rays: rays.to_vec(), max_range_m });
        self.add_legend_once("sonar echo", Swatch::Line { colour: "#e6550d", dashed: false });
        self.add_legend_once("no echo", Swatch::Line { colour: "#e6550d", dashed: true });
        self
    }

    /// Adds a local grid's cells (the sensed region Ω_s): `kinds` is row-major, row 0 at the
    /// bottom, cell (0, 0)'s lower-left corner at `origin`, cells `cell_m` on a side.
    pub fn grid_kinds(
        mut self,
        origin: Vec2,
        cell_m: f32,
        width: usize,
        height: usize,
        kinds: &[CellKind],
    ) -> Self {
        let rgba = raster_rgba(width, height, |col, row| {
            let kind = kinds.get(row * width + col).copied().unwrap_or(CellKind::Unknown);
            match kind {
                CellKind::Unknown => [0, 0, 0, 0],
                CellKind::Free => [116, 196, 118, 255],
                CellKind::Obstacle => [252, 141, 89, 255],
                CellKind::Source => [255, 255, 255, 255],
                CellKind::Sink => [0, 0, 0, 255],
            }
        });
        if let Some(rgba) = rgba {
            self.rasters.push(Raster { origin, cell_m, width, height, rgba, opacity: 0.45 });
            self.add_legend_once("sensed free", Swatch::Fill { colour: "#74c476", opacity: 0.45 });
            self.add_legend_once(
                "sensed obstacle (+δ)",
                Swatch::Fill { colour: "#fc8d59", opacity: 0.45 },
            );
        }
        self
    }

    /// Adds the occupancy memory at the end of a run (what the robot knew): `beliefs` row-major,
    /// row 0 at the bottom, cell (0, 0)'s lower-left corner at `origin`; 0 unknown (left
    /// clear), 1 seen free, 2 seen occupied.
    pub fn memory(
        mut self,
        origin: Vec2,
        cell_m: f32,
        width: usize,
        height: usize,
        beliefs: &[u8],
    ) -> Self {
        let rgba = raster_rgba(width, height, |col, row| match beliefs.get(row * width + col) {
            Some(1) => [158, 202, 225, 255],
            Some(2) => [49, 130, 189, 255],
            _ => [0, 0, 0, 0],
        });
        if let Some(rgba) = rgba {
            self.rasters.push(Raster { origin, cell_m, width, height, rgba, opacity: 0.35 });
            self.add_legend_once(
                "memory: seen free",
                Swatch::Fill { colour: "#9ecae1", opacity: 0.35 },
            );
            self.add_legend_once(
                "memory: seen occupied",
                Swatch::Fill { colour: "#3182bd", opacity: 0.35 },
            );
        }
        self
    }

    /// Adds a local potential field as a heat map: `values` row-major, row 0 at the bottom,
    /// cell (0, 0)'s lower-left corner at `origin`; non-finite values (obstacles, unknown) are
    /// left transparent. The colour scale spans the finite values' range.
    pub fn heat_map(
        mut self,
        origin: Vec2,
        cell_m: f32,
        width: usize,
        height: usize,
        values: &[f32],
    ) -> Self {
        let (lo, hi) = values
            .iter()
            .filter(|v| v.is_finite())
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        let span = if hi > lo { hi - lo } else { 1.0 };
        let rgba = raster_rgba(width, height, |col, row| match values.get(row * width + col) {
            Some(v) if v.is_finite() => {
                let [r, g, b] = viridis((v - lo) / span);
                [r, g, b, 255]
            }
            _ => [0, 0, 0, 0],
        });
        if let Some(rgba) = rgba {
            self.rasters.push(Raster { origin, cell_m, width, height, rgba, opacity: 0.85 });
            self.add_legend_once("potential V (low → high)", Swatch::Ramp);
        }
        self
    }

    /// Adds a streamline of the potential field (e.g. q_s → q_p of one planning step).
    pub fn streamline(mut self, points: &[Vec2]) -> Self {
        self.items.push(Item::Streamline { points: points.to_vec() });
        self.add_legend_once("streamline", Swatch::Line { colour: "#ffffff", dashed: true });
        self
    }

    /// Adds a labelled point, e.g. `.marker(q_s, "q_s")`.
    pub fn marker(mut self, position: Vec2, label: &str) -> Self {
        self.items.push(Item::Marker { position, label: label.to_owned() });
        self
    }

    fn add_legend_once(&mut self, label: &str, swatch: Swatch) {
        if !self.legend.iter().any(|(l, _)| l == label) {
            self.legend.push((label.to_owned(), swatch));
        }
    }

    /// The box of what the picture is about: its paths, streamlines, robots and markers, and
    /// the start and goal (`None` with none of them).
    fn focus(&self) -> Option<(Vec2, Vec2)> {
        let mut points: Vec<Vec2> = Vec::new();
        for item in &self.items {
            match item {
                Item::Path { points: p, .. } | Item::Streamline { points: p } => {
                    points.extend_from_slice(p);
                }
                Item::Robot { pose, .. } | Item::Rays { pose, .. } => points.push(pose.position),
                Item::Marker { position, .. } => points.push(*position),
            }
        }
        if let Some((start, goal)) = self.start_goal {
            points.extend([start.position, goal]);
        }
        let finite = points.into_iter().filter(|p| p.x.is_finite() && p.y.is_finite());
        finite.fold(None, |b, p| match b {
            None => Some((p, p)),
            Some((lo, hi)) => Some((p.inf(&lo), p.sup(&hi))),
        })
    }

    /// Writes the SVG to `path`.
    ///
    /// # Errors
    ///
    /// The I/O error of creating or writing the file.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        std::fs::write(path, self.render())
    }

    /// The SVG document.
    pub fn render(&self) -> String {
        let frame = Frame::new(self.world, self.size_px, self.legend_column_px(), self.focus());
        let mut s = String::with_capacity(16 * 1024);
        let _ = write!(
            s,
            r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0}" height="{h:.0}" viewBox="0 0 {w:.0} {h:.0}" font-family="sans-serif" font-size="13">"#,
            w = frame.canvas_w,
            h = frame.canvas_h
        );
        s.push('\n');
        s.push_str("<rect x=\"0\" y=\"0\" width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n");
        if let Some(title) = &self.title {
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="middle" font-size="17" font-weight="bold">{}</text>"#,
                frame.left + frame.world_w / 2.0,
                TITLE_PX - 8.0,
                escape(title)
            );
        }
        self.render_axes(&mut s, &frame);
        // Everything drawn in the world stays inside it.
        let (x0, y0) = frame.px(Vec2::new(frame.min.x, frame.max.y));
        let _ = writeln!(
            s,
            r#"<clipPath id="world"><rect x="{x0:.1}" y="{y0:.1}" width="{:.1}" height="{:.1}"/></clipPath><g clip-path="url(#world)">"#,
            frame.world_w, frame.world_h
        );
        self.render_world(&mut s, &frame);
        for r in &self.rasters {
            render_raster(&mut s, &frame, r);
        }
        self.render_obstacles(&mut s, &frame);
        for item in &self.items {
            render_item(&mut s, &frame, item);
        }
        s.push_str("</g>\n");
        self.render_wall(&mut s, &frame);
        if let Some((start, goal)) = self.start_goal {
            render_start_goal(&mut s, &frame, start, goal);
        }
        render_scale_bar(&mut s, &frame);
        self.render_legend(&mut s, &frame);
        s.push_str("</svg>\n");
        s
    }
}

/// The names of the tags `svg` opens, in order, if every tag is closed in the order it was
/// opened: a cheap well-formedness check of a picture (not an XML parser: no comments, CDATA
/// or `>` inside attribute values, none of which this module writes).
///
/// # Errors
/// A message naming the first `<` left open, mismatched closing tag or unclosed tag.
pub fn tag_names(svg: &str) -> Result<Vec<String>, String> {
    let mut stack: Vec<&str> = Vec::new();
    let mut seen = Vec::new();
    let mut rest = svg;
    while let Some(open) = rest.find('<') {
        let tail = rest.get(open..).unwrap_or("");
        let close = tail.find('>').ok_or_else(|| "a `<` is never closed".to_owned())?;
        let tag = tail.get(1..close).unwrap_or("");
        if let Some(name) = tag.strip_prefix('/') {
            let name = name.trim();
            match stack.pop() {
                Some(top) if top == name => {}
                top => return Err(format!("`</{name}>` closes {top:?}")),
            }
        } else {
            let name = tag.split_whitespace().next().unwrap_or("").trim_end_matches('/');
            seen.push(name.to_owned());
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        rest = tail.get(close + 1..).unwrap_or("");
    }
    if stack.is_empty() { Ok(seen) } else { Err(format!("unclosed tags: {stack:?}")) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every tag closed in order; the names of the tags opened.
    fn balanced_tags(svg: &str) -> Vec<String> {
        tag_names(svg).unwrap()
    }

    #[test]
    fn tag_names_rejects_mismatched_and_unclosed_tags() {
        assert_eq!(tag_names("<svg><g/><text>a</text></svg>").unwrap(), ["svg", "g", "text"]);
        assert!(tag_names("<svg><g></svg>").unwrap_err().contains("</svg>"));
        assert!(tag_names("<svg><g>").unwrap_err().contains("unclosed"));
        assert!(tag_names("<svg").is_err());
    }

    #[test]
    fn picture_with_every_layer_is_well_formed() {
        // The paper's world with a triangle added.
        let mut world = crate::paper::world().unwrap();
        world
            .add_polygon(&[Vec2::new(1.0, 9.0), Vec2::new(2.5, 9.0), Vec2::new(1.5, 10.5)])
            .unwrap();
        let pose = Pose::new(10.0, 11.0, 0.3);
        let rays: Vec<(f32, Option<f32>)> = (0..16)
            .map(|k| {
                let a = k as f32 * core::f32::consts::TAU / 16.0;
                (a, if k % 3 == 0 { None } else { Some(1.0 + 0.1 * k as f32) })
            })
            .collect();
        let (w, h) = (30, 30);
        let cell = 0.2;
        let origin = Vec2::new(7.0, 8.0);
        let kinds: Vec<CellKind> = (0..w * h)
            .map(|i| match i % 7 {
                0 => CellKind::Unknown,
                1 => CellKind::Obstacle,
                _ => CellKind::Free,
            })
            .collect();
        let values: Vec<f32> = (0..w * h)
            .map(|i| if i % 11 == 0 { f32::NAN } else { (i % w) as f32 / w as f32 })
            .collect();
        let svg = Picture::new(&world)
            .title("every layer <&>")
            .start_goal(pose, Vec2::new(2.0, 2.0))
            .grid_kinds(origin, cell, w, h, &kinds)
            .heat_map(origin, cell, w, h, &values)
            .path("attempt 1", &[Vec2::new(10.0, 11.0), Vec2::new(3.0, 8.0), Vec2::new(2.0, 2.0)])
            .path(
                "attempt 2",
                &[Vec2::new(10.0, 11.0), Vec2::new(f32::NAN, 1.0), Vec2::new(2.0, 2.0)],
            )
            .sonar_rays(pose, &rays, 3.0)
            .robot(pose, 0.2)
            .streamline(&[Vec2::new(10.0, 11.0), Vec2::new(8.5, 10.0)])
            .marker(Vec2::new(10.0, 11.0), "q_s")
            .marker(Vec2::new(8.5, 10.0), "q_p")
            .render();
        let tags = balanced_tags(&svg);
        let count = |name: &str| tags.iter().filter(|t| *t == name).count();
        assert_eq!(count("svg"), 1);
        assert_eq!(count("image"), 2, "grid kinds and heat map");
        assert_eq!(count("polyline"), 4, "two paths and a streamline drawn twice");
        assert_eq!(count("polygon"), 2, "one rectangle and one polygon");
        assert!(svg.contains("attempt 1") && svg.contains("attempt 2"));
        assert!(svg.contains(PATH_COLOURS[0]) && svg.contains(PATH_COLOURS[1]));
        assert!(svg.contains("every layer &lt;&amp;&gt;"));
        assert!(svg.contains(">q_s<") && svg.contains(">q_p<"));
        let text: String = svg
            .split("href=\"data:")
            .enumerate()
            .map(|(i, part)| match part.split_once('"') {
                Some((_, after)) if i > 0 => after,
                _ => part,
            })
            .collect();
        assert!(!text.contains("NaN") && !text.contains("inf"), "non-finite coordinates");
        if let Some(dir) = std::env::var_os("EHPF_SVG_OUT") {
            std::fs::write(Path::new(&dir).join("every-layer.svg"), &svg).unwrap();
        }
    }

    #[test]
    fn short_or_empty_grids_do_not_panic() {
        let world = World::new(Vec2::new(4.0, 4.0)).unwrap();
        let svg = Picture::new(&world)
            .heat_map(Vec2::zeros(), 0.1, 10, 10, &[0.5; 3])
            .heat_map(Vec2::zeros(), 0.1, 0, 10, &[])
            .grid_kinds(Vec2::zeros(), f32::NAN, 4, 4, &[CellKind::Free])
            .path("empty", &[])
            .sonar_rays(Pose::new(1.0, 1.0, 0.0), &[(0.0, Some(f32::INFINITY))], f32::NAN)
            .render();
        balanced_tags(&svg);
    }
}
