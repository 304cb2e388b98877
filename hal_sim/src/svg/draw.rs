//! The layers of a [`Picture`] as SVG elements: axes, map cells, obstacles, the outer wall,
//! paths, rays, the robot, streamlines, markers, start and goal, the scale bar.
//!
//! Where it sits: under [`super`], called by [`Picture::render`] in drawing order. Each writer
//! appends to the document and skips what is not finite.

use std::fmt::Write as _;

use firmware::geometry::{Pose, Vec2};

use super::frame::{Frame, nice_step, tick_label, ticks};
use super::raster::{Raster, raster_rgba, render_raster};
use super::{Item, MOVER_COLOUR, OBSTACLE_FILL, Picture, TIMED_FILL, TIMED_OPACITY};
use crate::world::Presence;

impl Picture<'_> {
    pub(super) fn render_axes(&self, s: &mut String, f: &Frame) {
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

    pub(super) fn render_world(&self, s: &mut String, f: &Frame) {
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

    pub(super) fn render_obstacles(&self, s: &mut String, f: &Frame) {
        let w = self.world;
        let always = Presence::ALWAYS;
        let rects = w.rects().iter().map(|r| r.corners().to_vec());
        let rect_times = w.rect_presence().iter().chain(core::iter::repeat(&always));
        let polygons = w.polygons().iter().map(|g| g.points().to_vec());
        let polygon_times = w.polygon_presence().iter().chain(core::iter::repeat(&always));
        let shapes: Vec<(Vec<Vec2>, Presence)> =
            rects.zip(rect_times.copied()).chain(polygons.zip(polygon_times.copied())).collect();
        let _ = writeln!(s, r##"<g fill="{OBSTACLE_FILL}" stroke="#222222" stroke-width="1">"##);
        for (points, _) in shapes.iter().filter(|(_, p)| p.is_always()) {
            let _ = writeln!(s, r#"<polygon points="{}"/>"#, f.points(points));
        }
        s.push_str("</g>\n");
        // Shapes there only at times: light, dashed, their times written in them.
        let _ = writeln!(
            s,
            r##"<g class="timed" fill="{TIMED_FILL}" fill-opacity="{TIMED_OPACITY}" stroke="#54278f" stroke-width="1.5" stroke-dasharray="6 3">"##
        );
        for (points, p) in shapes.iter().filter(|(_, p)| !p.is_always()) {
            let _ = writeln!(s, r#"<polygon points="{}"/>"#, f.points(points));
            let n = points.len().max(1) as f32;
            let centre = points.iter().fold(Vec2::zeros(), |a, &b| a + b) / n;
            let (x, y) = f.px(centre);
            if x.is_finite() && y.is_finite() {
                let _ = writeln!(
                    s,
                    "<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"11\" \
                     fill=\"#3f007d\" fill-opacity=\"1\" stroke=\"#ffffff\" stroke-width=\"3\" \
                     stroke-dasharray=\"none\" paint-order=\"stroke\">{}</text>",
                    y + 4.0,
                    escape(&presence_label(p))
                );
            }
        }
        s.push_str("</g>\n");
        self.render_movers(s, f);
    }

    /// Each mover's track (dashed) and its disk at the first point.
    fn render_movers(&self, s: &mut String, f: &Frame) {
        let movers = self.world.movers();
        if movers.is_empty() {
            return;
        }
        let _ = writeln!(s, r#"<g class="movers" stroke="{MOVER_COLOUR}">"#);
        for m in movers {
            let points = m.points();
            if points.len() > 1 {
                let _ = writeln!(
                    s,
                    r#"<polyline points="{}" fill="none" stroke-width="2" stroke-dasharray="8 4"/>"#,
                    f.points(points)
                );
            }
            let Some(&first) = points.first() else { continue };
            let (cx, cy) = f.px(first);
            let r = m.radius_m() * f.scale;
            if cx.is_finite() && cy.is_finite() && r.is_finite() {
                let _ = writeln!(
                    s,
                    r#"<circle cx="{cx:.1}" cy="{cy:.1}" r="{r:.1}" fill="{MOVER_COLOUR}" fill-opacity="0.35" stroke-width="1.5"/><text x="{:.1}" y="{:.1}" font-size="11" fill="{MOVER_COLOUR}" stroke="none">{:.1} m/s</text>"#,
                    cx + r + 3.0,
                    cy + 4.0,
                    m.speed_mps()
                );
            }
        }
        s.push_str("</g>\n");
    }

    /// The outer wall: the world's edge.
    pub(super) fn render_wall(&self, s: &mut String, f: &Frame) {
        let (x0, y0) = f.px(Vec2::new(f.min.x, f.max.y));
        // The edge of a part of the world is a thin line, not its wall.
        let (colour, width) = if f.cropped { ("#888888", 1) } else { ("#222222", 4) };
        let _ = writeln!(
            s,
            "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" \
             stroke=\"{colour}\" stroke-width=\"{width}\"/>",
            f.world_w, f.world_h
        );
    }
}

pub(super) fn render_item(s: &mut String, f: &Frame, item: &Item) {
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
pub(super) fn render_start_goal(s: &mut String, f: &Frame, start: Pose, goal: Vec2) {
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

pub(super) fn render_scale_bar(s: &mut String, f: &Frame) {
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
/// When a timed shape is there, in words: "attempts 2–3, 10–30 s".
pub(super) fn presence_label(p: &Presence) -> String {
    let attempts = match (p.from_attempt, p.until_attempt) {
        (1, u32::MAX) => None,
        (a, u32::MAX) => Some(format!("from attempt {a}")),
        (1, b) => Some(format!("until attempt {b}")),
        (a, b) if a == b => Some(format!("attempt {a}")),
        (a, b) => Some(format!("attempts {a}–{b}")),
    };
    let seconds = match (p.from_s, p.until_s) {
        (a, b) if a <= 0.0 && b == f32::INFINITY => None,
        (a, b) if b == f32::INFINITY => Some(format!("from {a} s")),
        (a, b) if a <= 0.0 => Some(format!("until {b} s")),
        (a, b) => Some(format!("{a}–{b} s")),
    };
    match (attempts, seconds) {
        (Some(a), Some(s)) => format!("{a}, {s}"),
        (Some(a), None) => a,
        (None, Some(s)) => s,
        (None, None) => "always".to_owned(),
    }
}

/// `text` with XML's special characters escaped.
pub(super) fn escape(text: &str) -> String {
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
    fn presence_labels_say_when() {
        let p = Presence::ALWAYS;
        assert_eq!(presence_label(&Presence { from_attempt: 2, ..p }), "from attempt 2");
        assert_eq!(presence_label(&Presence { until_attempt: 1, ..p }), "until attempt 1");
        let mid_run = Presence { from_attempt: 2, until_attempt: 3, from_s: 10.0, until_s: 30.0 };
        assert_eq!(presence_label(&mid_run), "attempts 2–3, 10–30 s");
        assert_eq!(presence_label(&Presence { from_s: 5.0, ..p }), "from 5 s");
    }

    #[test]
    fn escape_handles_markup() {
        assert_eq!(escape("a<b & \"c\""), "a&lt;b &amp; &quot;c&quot;");
    }
}
