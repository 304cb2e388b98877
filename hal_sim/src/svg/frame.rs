//! Where the world sits on the canvas, and the round numbers of its axes and scale bar.
//!
//! Where it sits: under [`super`]; every drawing goes through [`Frame::px`], which maps world
//! metres (y up) to canvas pixels (y down).

use std::fmt::Write as _;

use firmware::geometry::Vec2;

use super::{BOTTOM_PX, MARGIN_PX, TITLE_PX};
use crate::world::World;

/// Where the world sits on the canvas.
pub(super) struct Frame {
    pub(super) min: Vec2,
    pub(super) max: Vec2,
    pub(super) scale: f32,
    pub(super) left: f32,
    pub(super) top: f32,
    pub(super) world_w: f32,
    pub(super) world_h: f32,
    pub(super) canvas_w: f32,
    pub(super) canvas_h: f32,
    /// Whether only part of the world is drawn (its edge is then no wall).
    pub(super) cropped: bool,
}

/// Space drawn around what a picture is about when it shows only part of a world, metres.
pub(super) const FOCUS_PAD_M: f32 = 2.0;

/// A world is drawn whole unless what the picture is about spans less than this share of it
/// (both ways).
pub(super) const CROP_BELOW: f32 = 0.7;

impl Frame {
    /// The frame of `world` drawn `size_px` on its longest side, with a legend column of
    /// `legend_w` pixels on the right (0 = none). With `focus` (the box of what the picture
    /// is about: paths, start and goal) much smaller than the world — a short run on a large
    /// map — only that box and [`FOCUS_PAD_M`] round it are drawn.
    pub(super) fn new(
        world: &World<'_>,
        size_px: f32,
        legend_w: f32,
        focus: Option<(Vec2, Vec2)>,
    ) -> Self {
        let (mut min, mut max) = (world.min(), world.max());
        if !(min.x.is_finite() && min.y.is_finite() && max.x.is_finite() && max.y.is_finite()) {
            (min, max) = (Vec2::new(0.0, 0.0), Vec2::new(1.0, 1.0));
        }
        let pad = Vec2::new(FOCUS_PAD_M, FOCUS_PAD_M);
        let crop = focus.map(|(lo, hi)| (lo - pad, hi + pad)).filter(|(lo, hi)| {
            let (span, whole) = (*hi - *lo, max - min);
            span.x < CROP_BELOW * whole.x && span.y < CROP_BELOW * whole.y
        });
        let cropped = crop.is_some();
        if let Some((lo, hi)) = crop {
            (min, max) = (lo.sup(&min), hi.inf(&max));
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
            cropped,
        }
    }

    /// Canvas pixel of world point `p` (y flipped).
    pub(super) fn px(&self, p: Vec2) -> (f32, f32) {
        (self.left + (p.x - self.min.x) * self.scale, self.top + (self.max.y - p.y) * self.scale)
    }

    /// An SVG `points` list of the finite points.
    pub(super) fn points(&self, points: &[Vec2]) -> String {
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

/// A round step (1, 2 or 5 × 10^k) near `raw`.
pub(super) fn nice_step(raw: f32) -> f32 {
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
pub(super) fn ticks(lo: f32, hi: f32, step: f32) -> impl Iterator<Item = f32> {
    let first = libm::ceilf(lo / step - 1e-4);
    (0..200).map(move |i| (first + i as f32) * step).take_while(move |&v| v <= hi + step * 1e-4)
}

pub(super) fn tick_label(v: f32, step: f32) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-libm::floorf(libm::log10f(step))) as usize };
    let v = if v.abs() < step * 1e-3 { 0.0 } else { v };
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_are_one_two_five() {
        assert_eq!(nice_step(1.2), 1.0);
        assert_eq!(nice_step(2.4), 2.0);
        assert_eq!(nice_step(0.6), 0.5);
        assert_eq!(nice_step(40.0), 50.0);
        assert_eq!(nice_step(f32::NAN), 1.0);
    }

    #[test]
    fn world_y_up_is_flipped_for_svg() {
        let world = World::new(Vec2::new(10.0, 5.0)).unwrap();
        let frame = Frame::new(&world, 1000.0, 0.0, None);
        let (x0, y0) = frame.px(Vec2::new(0.0, 0.0));
        let (x1, y1) = frame.px(Vec2::new(10.0, 5.0));
        assert!(x1 > x0 && y1 < y0, "y up in the world is up on the page");
        assert!(((x1 - x0) - 1000.0).abs() < 1e-3 && ((y0 - y1) - 500.0).abs() < 1e-3);
    }

    #[test]
    fn a_short_run_on_a_large_world_is_drawn_round_itself() {
        let world = World::new(Vec2::new(40.0, 30.0)).unwrap();
        let (lo, hi) = (Vec2::new(5.0, 6.0), Vec2::new(9.0, 8.0));
        let frame = Frame::new(&world, 1000.0, 0.0, Some((lo, hi)));
        assert!(frame.cropped);
        assert_eq!((frame.min, frame.max), (Vec2::new(3.0, 4.0), Vec2::new(11.0, 10.0)));
        // Near the world's edge the box stops at the edge.
        let edge = Frame::new(&world, 1000.0, 0.0, Some((Vec2::new(0.5, 1.0), hi)));
        assert_eq!(edge.min, Vec2::new(0.0, 0.0));
        // A run over most of the world shows it whole, its wall drawn.
        let most =
            Frame::new(&world, 1000.0, 0.0, Some((Vec2::new(2.0, 2.0), Vec2::new(36.0, 8.0))));
        assert!(!most.cropped);
        assert_eq!((most.min, most.max), (Vec2::new(0.0, 0.0), Vec2::new(40.0, 30.0)));
    }
}
