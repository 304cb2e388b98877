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

use std::fmt::Write as _;
use std::path::Path;

use firmware::geometry::{Pose, Vec2};

use crate::scenario::Scenario;
use crate::world::World;

/// Longest side of the drawn world, pixels, unless [`Picture::size_px`] says otherwise.
pub const DEFAULT_SIZE_PX: f32 = 720.0;

/// Colours of successive paths (attempt 1, 2, ...), cycled.
pub const PATH_COLOURS: [&str; 8] =
    ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];

const MARGIN_PX: f32 = 48.0;
const TITLE_PX: f32 = 34.0;
const BOTTOM_PX: f32 = 56.0;
/// Narrowest legend column (box and margins), pixels; wider for long labels.
const LEGEND_PX: f32 = 210.0;
/// Font size of the picture's text (legend labels included), pixels.
const FONT_PX: f32 = 13.0;
/// Legend box: left padding, swatch and gap before a label's text, pixels.
const LEGEND_TEXT_X_PX: f32 = 44.0;
/// Legend box: padding after the longest label, pixels.
const LEGEND_PAD_PX: f32 = 12.0;
/// Canvas beside the legend box: the gap before it and the margin after it, pixels.
const LEGEND_GAPS_PX: f32 = 30.0;
const OBSTACLE_FILL: &str = "#555555";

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

/// A grid of cells placed in the world: lower-left corner of cell (0, 0), square cells,
/// row-major with row 0 at the bottom.
#[derive(Clone, Debug)]
struct Raster {
    origin: Vec2,
    cell_m: f32,
    width: usize,
    height: usize,
    /// RGBA, row 0 at the top (image order).
    rgba: Vec<u8>,
    opacity: f32,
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
    /// A picture of `world` alone.
    pub fn new(world: &'a World<'a>) -> Self {
        Self {
            world,
            title: None,
            size_px: DEFAULT_SIZE_PX,
            start_goal: None,
            rasters: Vec::new(),
            items: Vec::new(),
            legend: Vec::new(),
            paths: 0,
        }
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
        let frame = Frame::new(self.world, self.size_px, self.legend_column_px());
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

    fn render_axes(&self, s: &mut String, f: &Frame) {
        let (lo, hi) = (f.min, f.max);
        let step = nice_step((hi - lo).max() / 8.0);
        s.push_str("<g stroke=\"#e4e4e4\" stroke-width=\"1\">\n");
        let mut labels = String::new();
        for x in ticks(lo.x, hi.x, step) {
            let (px, _) = f.px(Vec2::new(x, lo.y));
            let _ = writeln!(
                s,
                r#"<line x1="{px:.1}" y1="{:.1}" x2="{px:.1}" y2="{:.1}"/>"#,
                f.top,
                f.top + f.world_h
            );
            let _ = writeln!(
                labels,
                r#"<text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                f.top + f.world_h + 16.0,
                tick_label(x, step)
            );
        }
        for y in ticks(lo.y, hi.y, step) {
            let (_, py) = f.px(Vec2::new(lo.x, y));
            let _ = writeln!(
                s,
                r#"<line x1="{:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}"/>"#,
                f.left,
                f.left + f.world_w
            );
            let _ = writeln!(
                labels,
                r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"#,
                f.left - 6.0,
                py + 4.0,
                tick_label(y, step)
            );
        }
        s.push_str("</g>\n<g fill=\"#666666\" font-size=\"11\">\n");
        s.push_str(&labels);
        s.push_str("</g>\n");
    }

    fn render_world(&self, s: &mut String, f: &Frame) {
        if let Some(map) = self.world.map() {
            let (w, h) = (map.width(), map.height());
            let rgba = raster_rgba(w, h, |col, row| {
                if map.is_occupied_cell(col, row) { [85, 85, 85, 255] } else { [0, 0, 0, 0] }
            });
            if let Some(rgba) = rgba {
                let raster = Raster {
                    origin: map.origin(),
                    cell_m: map.resolution_m(),
                    width: w,
                    height: h,
                    rgba,
                    opacity: 1.0,
                };
                render_raster(s, f, &raster);
            }
        }
    }

    fn render_obstacles(&self, s: &mut String, f: &Frame) {
        let _ = writeln!(s, r##"<g fill="{OBSTACLE_FILL}" stroke="#222222" stroke-width="1">"##);
        for rect in self.world.rects() {
            let _ = writeln!(s, r#"<polygon points="{}"/>"#, f.points(&rect.corners()));
        }
        for polygon in self.world.polygons() {
            let _ = writeln!(s, r#"<polygon points="{}"/>"#, f.points(polygon.points()));
        }
        s.push_str("</g>\n");
    }

    /// The outer wall: the world's edge.
    fn render_wall(&self, s: &mut String, f: &Frame) {
        let (x0, y0) = f.px(Vec2::new(f.min.x, f.max.y));
        let _ = writeln!(
            s,
            "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" \
             stroke=\"#222222\" stroke-width=\"4\"/>",
            f.world_w, f.world_h
        );
    }

    /// Width of the legend's box: room for the swatch and the longest label.
    fn legend_box_px(&self) -> f32 {
        let longest =
            self.legend.iter().map(|(l, _)| text_width_px(l, FONT_PX)).fold(0.0, f32::max);
        (LEGEND_TEXT_X_PX + longest + LEGEND_PAD_PX).max(LEGEND_PX - LEGEND_GAPS_PX)
    }

    /// Width of the canvas column the legend takes (0 without one).
    fn legend_column_px(&self) -> f32 {
        if self.legend.is_empty() { 0.0 } else { self.legend_box_px() + LEGEND_GAPS_PX }
    }

    fn render_legend(&self, s: &mut String, f: &Frame) {
        if self.legend.is_empty() {
            return;
        }
        let x = f.left + f.world_w + 24.0;
        let mut y = f.top + 8.0;
        let height = 22.0 * self.legend.len() as f32 + 12.0;
        let _ = writeln!(
            s,
            "<g><rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{height:.1}\" fill=\"#ffffff\" \
             stroke=\"#999999\"/>",
            x - 8.0,
            y - 8.0,
            self.legend_box_px()
        );
        s.push_str(
            "<defs><linearGradient id=\"ramp\">\
             <stop offset=\"0\" stop-color=\"#440154\"/><stop offset=\"0.25\" stop-color=\"#3b528b\"/>\
             <stop offset=\"0.5\" stop-color=\"#21918c\"/><stop offset=\"0.75\" stop-color=\"#5ec962\"/>\
             <stop offset=\"1\" stop-color=\"#fde725\"/></linearGradient></defs>\n",
        );
        for (label, swatch) in &self.legend {
            let cy = y + 7.0;
            match swatch {
                Swatch::Line { colour, dashed } => {
                    let dash = if *dashed { r#" stroke-dasharray="5 3""# } else { "" };
                    // A white line needs a dark edge to be seen on white.
                    if *colour == "#ffffff" {
                        let _ = writeln!(
                            s,
                            r##"<line x1="{x:.1}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="#000000" stroke-width="4"/>"##,
                            x + 28.0
                        );
                    }
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x:.1}" y1="{cy:.1}" x2="{:.1}" y2="{cy:.1}" stroke="{colour}" stroke-width="2.5"{dash}/>"#,
                        x + 28.0
                    );
                }
                Swatch::Fill { colour, opacity } => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x:.1}" y="{:.1}" width="28" height="12" fill="{colour}" fill-opacity="{opacity}"/>"#,
                        cy - 6.0
                    );
                }
                Swatch::Ramp => {
                    let _ = writeln!(
                        s,
                        r#"<rect x="{x:.1}" y="{:.1}" width="28" height="12" fill="url(#ramp)"/>"#,
                        cy - 6.0
                    );
                }
            }
            let _ = writeln!(
                s,
                r#"<text x="{:.1}" y="{:.1}">{}</text>"#,
                x + 36.0,
                cy + 4.5,
                escape(label)
            );
            y += 22.0;
        }
        s.push_str("</g>\n");
    }
}

/// Where the world sits on the canvas.
struct Frame {
    min: Vec2,
    max: Vec2,
    scale: f32,
    left: f32,
    top: f32,
    world_w: f32,
    world_h: f32,
    canvas_w: f32,
    canvas_h: f32,
}

impl Frame {
    /// The frame of `world` drawn `size_px` on its longest side, with a legend column of
    /// `legend_w` pixels on the right (0 = none).
    fn new(world: &World<'_>, size_px: f32, legend_w: f32) -> Self {
        let (mut min, mut max) = (world.min(), world.max());
        if !(min.x.is_finite() && min.y.is_finite() && max.x.is_finite() && max.y.is_finite()) {
            (min, max) = (Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0));
        }
        let span = (max - min).map(|v| v.max(1e-3));
        let scale = size_px / span.x.max(span.y);
        let (world_w, world_h) = (span.x * scale, span.y * scale);
        let left = MARGIN_PX;
        let top = TITLE_PX + 8.0;
        Self {
            min,
            max,
            scale,
            left,
            top,
            world_w,
            world_h,
            canvas_w: left + world_w + MARGIN_PX / 2.0 + legend_w,
            canvas_h: top + world_h + BOTTOM_PX,
        }
    }

    /// Canvas pixel of world point `p` (y flipped).
    fn px(&self, p: Vec2) -> (f32, f32) {
        (self.left + (p.x - self.min.x) * self.scale, self.top + (self.max.y - p.y) * self.scale)
    }

    /// An SVG `points` list of the finite points.
    fn points(&self, points: &[Vec2]) -> String {
        let mut out = String::with_capacity(points.len() * 12);
        for p in points.iter().filter(|p| p.x.is_finite() && p.y.is_finite()) {
            let (x, y) = self.px(*p);
            if !out.is_empty() {
                out.push(' ');
            }
            let _ = write!(out, "{x:.1},{y:.1}");
        }
        out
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

fn render_item(s: &mut String, f: &Frame, item: &Item) {
    match item {
        Item::Path { colour, points } => {
            let _ = writeln!(
                s,
                r#"<polyline class="path" points="{}" fill="none" stroke="{colour}" stroke-width="2.5" stroke-linejoin="round" stroke-linecap="round"/>"#,
                f.points(points)
            );
        }
        Item::Streamline { points } => {
            let pts = f.points(points);
            let _ = writeln!(
                s,
                "<polyline class=\"streamline\" points=\"{pts}\" fill=\"none\" stroke=\"#000000\" \
                 stroke-width=\"4\"/>\n<polyline points=\"{pts}\" fill=\"none\" stroke=\"#ffffff\" \
                 stroke-width=\"2\" stroke-dasharray=\"5 3\"/>"
            );
        }
        Item::Rays { pose, rays, max_range_m } => {
            let origin = pose.position;
            s.push_str("<g class=\"sonar\" stroke=\"#e6550d\" fill=\"#e6550d\">\n");
            for &(angle, range) in rays {
                let a = pose.heading_rad + angle;
                let dir = Vec2::new(libm::cosf(a), libm::sinf(a));
                let (r, echo) = match range {
                    Some(r) if r.is_finite() => (r, true),
                    _ => (*max_range_m, false),
                };
                let end = origin + dir * r;
                if !(end.x.is_finite() && end.y.is_finite()) {
                    continue;
                }
                let ((x1, y1), (x2, y2)) = (f.px(origin), f.px(end));
                if echo {
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke-width="1.2"/><circle cx="{x2:.1}" cy="{y2:.1}" r="2.5"/>"#
                    );
                } else {
                    let _ = writeln!(
                        s,
                        r#"<line x1="{x1:.1}" y1="{y1:.1}" x2="{x2:.1}" y2="{y2:.1}" stroke-width="1" stroke-opacity="0.45" stroke-dasharray="4 3"/>"#
                    );
                }
            }
            s.push_str("</g>\n");
        }
        Item::Robot { pose, radius_m } => {
            let (cx, cy) = f.px(pose.position);
            let r = (radius_m * f.scale).max(2.0);
            let tip = pose.position
                + Vec2::new(libm::cosf(pose.heading_rad), libm::sinf(pose.heading_rad)) * *radius_m;
            let (tx, ty) = f.px(tip);
            if cx.is_finite() && cy.is_finite() && r.is_finite() {
                let _ = writeln!(
                    s,
                    "<circle class=\"robot\" cx=\"{cx:.1}\" cy=\"{cy:.1}\" r=\"{r:.1}\" fill=\"#9ecae1\" \
                     fill-opacity=\"0.6\" stroke=\"#08519c\" stroke-width=\"1.2\"/><line x1=\"{cx:.1}\" \
                     y1=\"{cy:.1}\" x2=\"{tx:.1}\" y2=\"{ty:.1}\" stroke=\"#08519c\" stroke-width=\"1.5\"/>"
                );
            }
        }
        Item::Marker { position, label } => {
            let (x, y) = f.px(*position);
            if x.is_finite() && y.is_finite() {
                let _ = writeln!(
                    s,
                    "<g class=\"marker\"><circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"5\" fill=\"#ffffff\" \
                     stroke=\"#000000\" stroke-width=\"1.5\"/><circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"1.8\" \
                     fill=\"#000000\"/><text x=\"{:.1}\" y=\"{:.1}\" font-style=\"italic\" stroke=\"#ffffff\" \
                     stroke-width=\"3\" paint-order=\"stroke\">{}</text></g>",
                    x + 7.0,
                    y - 7.0,
                    escape(label)
                );
            }
        }
    }
}

/// Approximate width of `text` in a sans-serif font of `font_px`, from rough per-character
/// advances (DejaVu Sans-like, on the generous side so that labels fit).
fn text_width_px(text: &str, font_px: f32) -> f32 {
    let em: f32 = text
        .chars()
        .map(|c| match c {
            'i' | 'j' | 'l' | '.' | ',' | ':' | ';' | '\'' | '|' | '!' => 0.32,
            ' ' | 'f' | 't' | 'r' | '(' | ')' | '[' | ']' | '-' | 'I' => 0.42,
            'm' | 'w' | 'M' | 'W' | '@' | '%' => 0.95,
            'A'..='Z' | '→' | '+' | '=' | '<' | '>' | '~' => 0.75,
            _ => 0.64,
        })
        .sum();
    em * font_px
}

fn render_start_goal(s: &mut String, f: &Frame, start: Pose, goal: Vec2) {
    let (sx, sy) = f.px(start.position);
    let (gx, gy) = f.px(goal);
    if [sx, sy, gx, gy].iter().any(|v| !v.is_finite()) {
        return;
    }
    // Start: a green disk with an arrow along the heading; goal: a red ring with a cross.
    let (c, si) = (libm::cosf(start.heading_rad), libm::sinf(start.heading_rad));
    let (ax, ay) = (sx + 16.0 * c, sy - 16.0 * si);
    let _ = writeln!(
        s,
        "<g class=\"start\"><line x1=\"{sx:.1}\" y1=\"{sy:.1}\" x2=\"{ax:.1}\" y2=\"{ay:.1}\" \
         stroke=\"#006d2c\" stroke-width=\"2\"/><circle cx=\"{sx:.1}\" cy=\"{sy:.1}\" r=\"6\" \
         fill=\"#31a354\" stroke=\"#006d2c\" stroke-width=\"1.5\"/><text x=\"{:.1}\" y=\"{:.1}\" \
         font-weight=\"bold\" fill=\"#006d2c\" stroke=\"#ffffff\" stroke-width=\"3\" \
         paint-order=\"stroke\">start</text></g>",
        sx + 9.0,
        sy + 18.0
    );
    let _ = writeln!(
        s,
        "<g class=\"goal\" stroke=\"#a50f15\" stroke-width=\"2\"><circle cx=\"{gx:.1}\" cy=\"{gy:.1}\" \
         r=\"8\" fill=\"#ffffff\"/><line x1=\"{:.1}\" y1=\"{gy:.1}\" x2=\"{:.1}\" y2=\"{gy:.1}\"/><line \
         x1=\"{gx:.1}\" y1=\"{:.1}\" x2=\"{gx:.1}\" y2=\"{:.1}\"/><text x=\"{:.1}\" y=\"{:.1}\" \
         font-weight=\"bold\" fill=\"#a50f15\" stroke=\"#ffffff\" stroke-width=\"3\" \
         paint-order=\"stroke\">goal</text></g>",
        gx - 5.0,
        gx + 5.0,
        gy - 5.0,
        gy + 5.0,
        gx + 11.0,
        gy + 18.0
    );
}

fn render_scale_bar(s: &mut String, f: &Frame) {
    let length_m = nice_step((f.max.x - f.min.x) / 5.0);
    let length_px = length_m * f.scale;
    let x0 = f.left;
    let y = f.top + f.world_h + 40.0;
    let _ = writeln!(
        s,
        "<g class=\"scale-bar\" stroke=\"#000000\" stroke-width=\"2\"><line x1=\"{x0:.1}\" y1=\"{y:.1}\" \
         x2=\"{:.1}\" y2=\"{y:.1}\"/><line x1=\"{x0:.1}\" y1=\"{:.1}\" x2=\"{x0:.1}\" y2=\"{:.1}\"/><line \
         x1=\"{:.1}\" y1=\"{:.1}\" x2=\"{:.1}\" y2=\"{:.1}\"/><text x=\"{:.1}\" y=\"{:.1}\" \
         stroke=\"none\">{} m</text></g>",
        x0 + length_px,
        y - 4.0,
        y + 4.0,
        x0 + length_px,
        y - 4.0,
        x0 + length_px,
        y + 4.0,
        x0 + length_px + 8.0,
        y + 4.5,
        tick_label(length_m, length_m)
    );
}

fn render_raster(s: &mut String, f: &Frame, r: &Raster) {
    // Renderers that smooth images (librsvg ignores `pixelated`) blur big cells: repeat each
    // cell over about a screen pixel's worth of image pixels, within a budget.
    let cell_px = r.cell_m * f.scale;
    let cells = (r.width * r.height).max(1) as f32;
    let budget = libm::sqrtf(4.0e6 / cells);
    let factor = libm::floorf(cell_px.min(budget).min(16.0));
    let factor = if factor.is_finite() && factor >= 2.0 { factor as usize } else { 1 };
    let Some(png) = encode_png(r, factor) else { return };
    let top_left = r.origin + Vec2::new(0.0, r.height as f32 * r.cell_m);
    let (x, y) = f.px(top_left);
    let (w, h) = (r.width as f32 * r.cell_m * f.scale, r.height as f32 * r.cell_m * f.scale);
    if ![x, y, w, h].iter().all(|v| v.is_finite()) {
        return;
    }
    let _ = writeln!(
        s,
        "<image x=\"{x:.2}\" y=\"{y:.2}\" width=\"{w:.2}\" height=\"{h:.2}\" opacity=\"{}\" \
         preserveAspectRatio=\"none\" image-rendering=\"optimizeSpeed\" \
         style=\"image-rendering:pixelated\" \
         href=\"data:image/png;base64,{}\"/>",
        r.opacity,
        base64(&png)
    );
}

/// RGBA pixels of a `width × height` grid in image order (row 0 at the top) from a colour per
/// cell (`row` 0 at the bottom); `None` for an empty or absurdly large grid.
fn raster_rgba(
    width: usize,
    height: usize,
    colour: impl Fn(usize, usize) -> [u8; 4],
) -> Option<Vec<u8>> {
    let cells = width.checked_mul(height)?;
    if cells == 0 || cells > crate::map::MAX_MAP_CELLS || u32::try_from(width.max(height)).is_err()
    {
        return None;
    }
    let mut rgba = Vec::with_capacity(cells * 4);
    for image_row in 0..height {
        let row = height - 1 - image_row;
        for col in 0..width {
            rgba.extend_from_slice(&colour(col, row));
        }
    }
    Some(rgba)
}

/// The raster as PNG bytes, each cell repeated `factor` × `factor` times.
fn encode_png(r: &Raster, factor: usize) -> Option<Vec<u8>> {
    let (w, h) = (r.width.checked_mul(factor)?, r.height.checked_mul(factor)?);
    let (w32, h32) = (u32::try_from(w).ok()?, u32::try_from(h).ok()?);
    let pixels = if factor == 1 {
        r.rgba.clone()
    } else {
        let mut out = Vec::with_capacity(w.checked_mul(h)?.checked_mul(4)?);
        for row in r.rgba.chunks_exact(r.width * 4) {
            let mut line = Vec::with_capacity(w * 4);
            for px in row.chunks_exact(4) {
                for _ in 0..factor {
                    line.extend_from_slice(px);
                }
            }
            for _ in 0..factor {
                out.extend_from_slice(&line);
            }
        }
        out
    };
    let image = image::RgbaImage::from_raw(w32, h32, pixels)?;
    let mut out = std::io::Cursor::new(Vec::new());
    image.write_to(&mut out, image::ImageFormat::Png).ok()?;
    Some(out.into_inner())
}

/// Standard base64 with padding.
fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let sym = |i: u32| char::from(ALPHABET.get((i & 63) as usize).copied().unwrap_or(b'A'));
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = |i: usize| u32::from(chunk.get(i).copied().unwrap_or(0));
        let n = (b(0) << 16) | (b(1) << 8) | b(2);
        out.push(sym(n >> 18));
        out.push(sym(n >> 12));
        out.push(if chunk.len() > 1 { sym(n >> 6) } else { '=' });
        out.push(if chunk.len() > 2 { sym(n) } else { '=' });
    }
    out
}

/// The viridis colour map at `t` in [0, 1], piecewise linear through five stops.
fn viridis(t: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [
        [68.0, 1.0, 84.0],
        [59.0, 82.0, 139.0],
        [33.0, 145.0, 140.0],
        [94.0, 201.0, 98.0],
        [253.0, 231.0, 37.0],
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * 4.0;
    let i = (x as usize).min(3);
    let u = x - i as f32;
    let (a, b) =
        (STOPS.get(i).copied().unwrap_or([0.0; 3]), STOPS.get(i + 1).copied().unwrap_or([0.0; 3]));
    let mix = |k: usize| {
        let (p, q) = (a.get(k).copied().unwrap_or(0.0), b.get(k).copied().unwrap_or(0.0));
        (p + (q - p) * u).round().clamp(0.0, 255.0) as u8
    };
    [mix(0), mix(1), mix(2)]
}

/// A round step (1, 2 or 5 × 10^k) near `raw`.
fn nice_step(raw: f32) -> f32 {
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let k = libm::floorf(libm::log10f(raw));
    let base = libm::powf(10.0, k);
    let m = raw / base;
    let n = if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    };
    n * base
}

/// Multiples of `step` within [lo, hi] (at most 200).
fn ticks(lo: f32, hi: f32, step: f32) -> impl Iterator<Item = f32> {
    let first = libm::ceilf(lo / step - 1e-4);
    (0..200).map(move |i| (first + i as f32) * step).take_while(move |&v| v <= hi + step * 1e-4)
}

fn tick_label(v: f32, step: f32) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-libm::floorf(libm::log10f(step))) as usize };
    let v = if v.abs() < step * 1e-3 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

/// `text` with XML's special characters escaped.
fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for ch in text.chars() {
        match ch {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc_4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (plain, encoded) in cases {
            assert_eq!(base64(plain.as_bytes()), encoded);
        }
    }

    #[test]
    fn nice_steps_are_one_two_five() {
        assert_eq!(nice_step(1.2), 1.0);
        assert_eq!(nice_step(2.4), 2.0);
        assert_eq!(nice_step(0.6), 0.5);
        assert_eq!(nice_step(40.0), 50.0);
        assert_eq!(nice_step(f32::NAN), 1.0);
    }

    #[test]
    fn escape_handles_markup() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }

    #[test]
    fn viridis_runs_from_purple_to_yellow() {
        assert_eq!(viridis(0.0), [68, 1, 84]);
        assert_eq!(viridis(1.0), [253, 231, 37]);
        assert_eq!(viridis(f32::NAN), [68, 1, 84]);
    }

    #[test]
    fn raster_rows_are_flipped_to_image_order() {
        let rgba = raster_rgba(1, 2, |_, row| [row as u8, 0, 0, 255]);
        assert_eq!(rgba, Some(vec![1, 0, 0, 255, 0, 0, 0, 255]));
        assert_eq!(raster_rgba(0, 3, |_, _| [0; 4]), None);
    }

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
    fn the_legend_box_grows_to_its_longest_label() {
        let world = World::new(Vec2::new(12.0, 12.0)).unwrap();
        let short = Picture::new(&world).path("a", &[]);
        assert_eq!(short.legend_box_px(), LEGEND_PX - LEGEND_GAPS_PX, "never narrower");
        let label = "attempt 1: reached, 15.6 m";
        let long = Picture::new(&world).path("a", &[]).path(label, &[]);
        let text_right = LEGEND_TEXT_X_PX + text_width_px(label, FONT_PX);
        assert!(long.legend_box_px() >= text_right + LEGEND_PAD_PX - 1e-3);
        // DejaVu Sans at 13 px sets this label 188 px wide.
        assert!(text_width_px(label, FONT_PX) >= 188.0, "{}", text_width_px(label, FONT_PX));
        // The canvas holds the box with its margins.
        let (a, b) = (short.render(), long.render());
        let width = |svg: &str| -> f32 {
            let w = svg.split("width=\"").nth(1).unwrap().split('"').next().unwrap();
            w.parse().unwrap()
        };
        let grown = long.legend_box_px() - short.legend_box_px();
        assert!((width(&b) - width(&a) - grown).abs() <= 1.0, "{} {}", width(&a), width(&b));
    }

    #[test]
    fn world_y_up_is_flipped_for_svg() {
        let world = World::new(Vec2::new(10.0, 5.0)).unwrap();
        let frame = Frame::new(&world, 1000.0, 0.0);
        let (x0, y0) = frame.px(Vec2::new(0.0, 0.0));
        let (x1, y1) = frame.px(Vec2::new(10.0, 5.0));
        assert!(x1 > x0 && y1 < y0, "y up in the world is up on the page");
        assert!(((x1 - x0) - 1000.0).abs() < 1e-3 && ((y0 - y1) - 500.0).abs() < 1e-3);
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
