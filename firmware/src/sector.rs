//! A sonar cone as a region of the plane, walked row by row.
//!
//! Where it sits: below sensing's consumers. Every reading marks the cells of its free cone —
//! in the planner's masks ([`crate::planner::Masks::note_reading`]) and in the occupancy
//! memory ([`crate::occupancy::Occupancy::note_reading`]) — and that is done for every reading
//! of every cycle; each plan's set-up draws the cones and the shadows behind their echoes
//! into Ω_s ([`crate::grid::LocalGrid::mark_sector`], `sensing`'s bands). Testing each cell of
//! a cone's bounding box with `d·u ≥ cos(half)·|d|` costs a square root per cell, and `libm`'s
//! square root is software on the chip (the Cortex-M4F's `vsqrt` is not reachable from
//! stable, safe Rust): with the arcs' sines and cosines, that was most of the sensing phase's
//! instructions and a large part of a plan's set-up. A [`Sector`] instead
//!
//! - tests a point without a square root ([`Sector::contains`]: the same inequality,
//!   squared, which holds because the cone is narrower than a half turn), and
//! - gives, for a row of cell centres, the one run of columns inside it ([`Sector::row_run`]):
//!   the row's chord of the disc cut by the cone's two edges (one square root per row), its
//!   ends then settled by [`Sector::contains`], so the run is exactly the cells the test
//!   holds; or only the chord's candidate columns ([`Sector::row_candidates`]) for a caller
//!   that keeps its own test of each cell.
//!
//! A sector narrower than a half turn is convex, so each row of centres meets it in one run.
//! Every valid configuration's beam is narrower than a half turn (`Config::validate` wants
//! `sonar_beam_rad < π`, so the half-angle is below π/2).
//!
//! # No-panic contract
//!
//! Nothing here panics: [`Sector::row_run`] looks at most two cells past each end of the
//! chord, and every index is clamped into the caller's range.

use crate::geometry::{Vec2, fmax, fmin, unit};
use core::ops::Range;

/// How far a disc must be clear of a sector for [`Sector::may_meet_disc`] to rule it out,
/// metres: a millimetre, where the rounding of a containment test is below a micrometre.
pub const DISC_MARGIN_M: f32 = 1e-3;

/// Cells [`Sector::row_run`] looks past each end of the row's chord, for rounding.
const ROUNDING_CELLS: f32 = 1.0;

/// The points within `radius` of `apex` and within `half` of the direction `axis`, for a
/// half-angle below a quarter turn.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sector {
    apex: Vec2,
    radius: f32,
    r2: f32,
    /// The axis, a unit vector.
    u: Vec2,
    /// cos²(half).
    cos2: f32,
    /// The clockwise edge (axis − half) and the counter-clockwise one (axis + half), unit.
    edges: [Vec2; 2],
}

/// A half-angle in [0, π/2) with its cosine and sine: worked out once for the sectors of a
/// whole ring (one beam width), so each [`Sector`] costs one sine and cosine, its axis's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfAngle {
    cos: f32,
    sin: f32,
}

impl HalfAngle {
    /// `half` radians; `None` unless it is in [0, π/2).
    pub fn new(half: f32) -> Option<Self> {
        (0.0..core::f32::consts::FRAC_PI_2).contains(&half).then(|| {
            let (sin, cos) = crate::geometry::sincos(half);
            Self { cos, sin }
        })
    }

    /// Its cosine.
    pub fn cos(&self) -> f32 {
        self.cos
    }
}

impl Sector {
    /// The sector at `apex` of `radius` around `axis` ± `half` (radians); `None` if any is not
    /// finite, `radius` is negative, or `half` is not in [0, π/2).
    pub fn new(apex: Vec2, radius: f32, axis: f32, half: f32) -> Option<Self> {
        Self::with_half(apex, radius, axis, HalfAngle::new(half)?)
    }

    /// [`new`](Self::new) with the half-angle's cosine and sine known.
    pub fn with_half(apex: Vec2, radius: f32, axis: f32, half: HalfAngle) -> Option<Self> {
        if !axis.is_finite() {
            return None;
        }
        Self::with_dir(apex, radius, unit(axis), half)
    }

    /// [`with_half`](Self::with_half) with the axis given as its unit vector `u` (as
    /// [`unit`] makes it): a sector of a transducer whose direction the scan keeps costs no
    /// sine or cosine at all.
    pub fn with_dir(apex: Vec2, radius: f32, u: Vec2, half: HalfAngle) -> Option<Self> {
        let finite = apex.x.is_finite() && apex.y.is_finite() && u.x.is_finite() && u.y.is_finite();
        if !(finite && radius.is_finite() && radius >= 0.0) {
            return None;
        }
        let (c, s) = (half.cos, half.sin);
        // The axis turned clockwise and counter-clockwise by the half-angle.
        let edges = [
            Vec2::new(u.x * c + u.y * s, u.y * c - u.x * s),
            Vec2::new(u.x * c - u.y * s, u.y * c + u.x * s),
        ];
        Some(Self { apex, radius, r2: radius * radius, u, cos2: c * c, edges })
    }

    /// The apex.
    pub fn apex(&self) -> Vec2 {
        self.apex
    }

    /// The radius.
    pub fn radius(&self) -> f32 {
        self.radius
    }

    /// Whether `p` lies in the sector: |d| ≤ radius and d·u ≥ cos(half)·|d| for d = p − apex,
    /// the second tested squared (d·u ≥ 0 and (d·u)² ≥ cos²(half)·|d|²).
    #[inline]
    pub fn contains(&self, p: Vec2) -> bool {
        let d = p - self.apex;
        let d2 = d.dot(&d);
        let t = d.dot(&self.u);
        d2 <= self.r2 && t >= 0.0 && t * t >= self.cos2 * d2
    }

    /// Whether a point within `rho` of `c` may lie in the sector: false only where the whole
    /// disc is clear of it (beyond the radius, or outside an edge's half-plane, which for a
    /// half-angle below π/2 bound the cone between them) by [`DISC_MARGIN_M`], far beyond
    /// the rounding of [`contains`](Self::contains) — so a caller may skip testing the
    /// disc's points one by one. True if anything is not a number.
    pub fn may_meet_disc(&self, c: Vec2, rho: f32) -> bool {
        let d = c - self.apex;
        let reach = self.radius + rho + DISC_MARGIN_M;
        if d.dot(&d) > reach * reach {
            return false;
        }
        let out = rho + DISC_MARGIN_M;
        let cross = |a: Vec2, b: Vec2| a.x * b.y - a.y * b.x;
        let [cw, ccw] = self.edges;
        // Inside the clockwise edge e: e × d ≥ 0; inside the counter-clockwise one: d × e ≥ 0.
        !(cross(cw, d) < -out || cross(d, ccw) < -out)
    }

    /// The lowest and highest y of the sector: the apex, the ends of its edges, and the top
    /// or bottom of its disc where the cone holds straight up or down.
    pub fn y_extent(&self) -> (f32, f32) {
        let (a, r) = (self.apex.y, self.radius);
        let [e1, e2] = self.edges;
        let (mut lo, mut hi) =
            (fmin(fmin(a, a + r * e1.y), a + r * e2.y), fmax(fmax(a, a + r * e1.y), a + r * e2.y));
        let up = |uy: f32| uy >= 0.0 && uy * uy >= self.cos2;
        if up(self.u.y) {
            hi = a + r;
        }
        if up(-self.u.y) {
            lo = a - r;
        }
        (lo, hi)
    }

    /// The x-extent of the sector on the horizontal line at `y`, if it meets it: the disc's
    /// chord there, cut by the half-planes on the inner side of the two edges.
    pub fn span_at(&self, y: f32) -> Option<(f32, f32)> {
        let dy = y - self.apex.y;
        let rest = self.r2 - dy * dy;
        // NaN too.
        if rest.is_nan() || rest < 0.0 {
            return None;
        }
        let half_chord = bound_sqrt(rest);
        let (mut lo, mut hi) = (-half_chord, half_chord);
        // Inside the clockwise edge e: e × d ≥ 0; inside the counter-clockwise one: d × e ≥ 0.
        // Either is a·dx + b ≥ 0 on the line.
        for (e, sign) in self.edges.iter().zip([1.0f32, -1.0]) {
            let (a, b) = (-sign * e.y, sign * e.x * dy);
            if a > 0.0 {
                lo = fmax(lo, -b / a);
            } else if a < 0.0 {
                hi = fmin(hi, -b / a);
            } else if b < 0.0 {
                return None;
            }
        }
        (lo <= hi).then_some((self.apex.x + lo, self.apex.x + hi))
    }

    /// The columns of `cols` in one row of cells whose centres the sector holds (an empty
    /// range if none): `column_at` maps an x to its fractional column (a cell's centre at
    /// column + 0.5), `centre` gives a column's cell centre, every one at the same height.
    pub fn row_run(
        &self,
        cols: Range<usize>,
        column_at: impl Fn(f32) -> f32,
        centre: impl Fn(usize) -> Vec2,
    ) -> Range<usize> {
        let y = centre(cols.start).y;
        let Range { start: mut lo, end: mut hi } = self.row_candidates(cols, column_at, y);
        while lo < hi && !self.contains(centre(lo)) {
            lo += 1;
        }
        while hi > lo && !self.contains(centre(hi - 1)) {
            hi -= 1;
        }
        lo..hi
    }

    /// The columns of `cols` that may hold a centre of the sector in the row of cells centred
    /// at height `y`: the chord's columns and a cell more on each side (for rounding), for a
    /// caller that tests each cell its own way (a region within a hair of this sector's).
    pub fn row_candidates(
        &self,
        cols: Range<usize>,
        column_at: impl Fn(f32) -> f32,
        y: f32,
    ) -> Range<usize> {
        let empty = cols.start..cols.start;
        let Some((xl, xh)) = self.span_at(y).filter(|_| !cols.is_empty()) else { return empty };
        // ⌊c⌋ clamped to `cols`, without a `floorf` (software on the chip): against the
        // integer ends, c < start ⇔ ⌊c⌋ < start and c ≥ end ⇔ ⌊c⌋ ≥ end, and in between c
        // is not negative, where the cast's truncation is the floor.
        let clamp = |c: f32| {
            if c.is_nan() || c < cols.start as f32 {
                cols.start
            } else if c >= cols.end as f32 {
                cols.end
            } else {
                c as usize
            }
        };
        clamp(column_at(xl) - ROUNDING_CELLS)..clamp(column_at(xh) + ROUNDING_CELLS + 1.0)
    }
}

/// √x to within 10⁻⁶ relative, for the chord of [`Sector::span_at`]: an initial guess from
/// the float's bits and two Newton steps, ~10 instructions against ~70 for `libm::sqrtf` in
/// software on the chip. The chord only bounds the candidate columns of a row, each end a
/// [`ROUNDING_CELLS`] cell beyond it, which every caller then tests cell by cell: an error
/// far below half a cell changes no run and no cell (`x` ≥ 0 and finite; 0 gives ~10⁻²⁰).
fn bound_sqrt(x: f32) -> f32 {
    let y = f32::from_bits(0x1fbd_1df5 + (x.to_bits() >> 1));
    let y = 0.5 * (y + x / y);
    0.5 * (y + x / y)
}

/// `steps + 1` points evenly spaced along the arc of radius `r` around `centre`, counter-
/// clockwise from the direction `from` over `span` radians, both ends included: the first
/// direction turned step by step (one sine and cosine for the turn, not one per point).
pub fn arc_points(centre: Vec2, r: f32, from: f32, span: f32, steps: usize) -> ArcPoints {
    let n = steps.max(1);
    let turn = span / n as f32;
    ArcPoints { centre, r, dir: unit(from), turn: unit(turn), left: steps + 1 }
}

/// The points of [`arc_points`].
#[derive(Clone, Debug)]
pub struct ArcPoints {
    centre: Vec2,
    r: f32,
    /// The next point's direction, unit.
    dir: Vec2,
    /// The turn from one point to the next, as (cos, sin).
    turn: Vec2,
    left: usize,
}

impl Iterator for ArcPoints {
    type Item = Vec2;

    fn next(&mut self) -> Option<Vec2> {
        self.left = self.left.checked_sub(1)?;
        let (d, t) = (self.dir, self.turn);
        self.dir = Vec2::new(d.x * t.x - d.y * t.y, d.x * t.y + d.y * t.x);
        Some(self.centre + d * self.r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    extern crate std;

    /// A row of 0.1 m cells from x = −3 m at height `y`: (column_at, centre).
    fn row(y: f32) -> (impl Fn(f32) -> f32, impl Fn(usize) -> Vec2) {
        (move |x: f32| (x + 3.0) / 0.1, move |c: usize| Vec2::new(-3.0 + (c as f32 + 0.5) * 0.1, y))
    }

    /// The old test, with its square root.
    fn inside_old(apex: Vec2, radius: f32, axis: f32, half: f32, p: Vec2) -> bool {
        let d = p - apex;
        let d2 = d.dot(&d);
        d2 <= radius * radius && d.dot(&unit(axis)) >= libm::cosf(half) * libm::sqrtf(d2)
    }

    #[test]
    fn the_chord_root_is_within_a_millionth() {
        for i in 1..200_000u32 {
            // 10⁻⁶ to 10⁴ m², every chord a cone of up to 100 m meets.
            let x = 1e-6f32 * 1.0001f32.powi(i as i32 / 2);
            if x > 1e4 {
                break;
            }
            let want = f64::from(x).sqrt();
            let got = f64::from(bound_sqrt(x));
            assert!((got - want).abs() <= 1e-6 * want, "sqrt({x}) = {got}, not {want}");
        }
        assert!(bound_sqrt(0.0) < 1e-15);
    }

    #[test]
    fn a_sector_from_its_axis_unit_is_the_one_from_its_axis() {
        let half = HalfAngle::new(0.26).unwrap();
        for axis in [-3.0f32, -1.0, 0.0, 0.7, 2.9] {
            let apex = Vec2::new(0.5, -1.25);
            assert_eq!(
                Sector::with_dir(apex, 3.0, unit(axis), half),
                Sector::with_half(apex, 3.0, axis, half)
            );
        }
        let nan = Vec2::new(f32::NAN, 0.0);
        assert!(Sector::with_dir(Vec2::zeros(), 1.0, nan, half).is_none());
        assert!(Sector::with_half(Vec2::zeros(), 1.0, f32::INFINITY, half).is_none());
    }

    #[test]
    fn bad_sectors_are_refused() {
        let o = Vec2::new(0.0, 0.0);
        assert!(Sector::new(o, 1.0, 0.0, core::f32::consts::FRAC_PI_2).is_none());
        assert!(Sector::new(o, -1.0, 0.0, 0.2).is_none());
        assert!(Sector::new(o, f32::NAN, 0.0, 0.2).is_none());
        assert!(Sector::new(Vec2::new(f32::INFINITY, 0.0), 1.0, 0.0, 0.2).is_none());
        assert!(Sector::new(o, 1.0, 0.0, -0.1).is_none());
        assert!(Sector::new(o, 0.0, 0.0, 0.0).is_some(), "a point is a sector");
    }

    #[test]
    fn a_cone_along_x_holds_its_chord() {
        let s = Sector::new(Vec2::new(0.0, 0.0), 2.0, 0.0, 0.25).unwrap();
        let (lo, hi) = s.span_at(0.0).unwrap();
        assert!(lo.abs() < 1e-6 && (hi - 2.0).abs() < 1e-6, "{lo} {hi}");
        let (lo, hi) = s.span_at(0.2).unwrap();
        assert!((lo - 0.2 / libm::tanf(0.25)).abs() < 1e-4, "the edge cuts the chord: {lo}");
        assert!((hi - libm::sqrtf(4.0 - 0.04)).abs() < 1e-5);
        assert_eq!(s.span_at(-2.5), None, "below the disc");
        assert_eq!(s.span_at(0.6), None, "above the cone, inside the disc");
        let (column_at, centre) = row(0.05);
        let run = s.row_run(0..64, column_at, centre);
        assert!(!run.is_empty() && run.end <= 50, "{run:?}");
    }

    #[test]
    fn arc_points_follow_the_circle_end_to_end() {
        let c = Vec2::new(1.0, -2.0);
        let pts: std::vec::Vec<Vec2> = arc_points(c, 2.5, 0.3, 0.8, 26).collect();
        assert_eq!(pts.len(), 27);
        for (i, p) in pts.iter().enumerate() {
            let want = c + unit(0.3 + 0.8 * i as f32 / 26.0) * 2.5;
            assert!((p - want).norm() < 1e-5, "point {i}: {p:?} against {want:?}");
        }
        assert_eq!(arc_points(c, 1.0, 0.0, 0.0, 0).count(), 1, "no steps: the start alone");
    }

    proptest! {
        /// The run is exactly the cells the old square-root test holds, up to the last bit
        /// of rounding between the two forms of the inequality.
        #[test]
        fn row_runs_are_the_cells_the_old_test_holds(
            ax in -1.0f32..1.0, ay in -1.0f32..1.0, radius in 0.0f32..3.5,
            axis in -7.0f32..7.0, half in 0.0f32..1.5, y in -3.0f32..3.0,
        ) {
            let apex = Vec2::new(ax, ay);
            let s = Sector::new(apex, radius, axis, half).unwrap();
            let (column_at, centre) = row(y);
            let run = s.row_run(0..60, column_at, &centre);
            prop_assert!(run.end <= 60);
            for c in 0..60 {
                let p = centre(c);
                prop_assert_eq!(run.contains(&c), s.contains(p), "column {}", c);
                if inside_old(apex, radius, axis, half, p) != s.contains(p) {
                    // Only on the boundary, where the two forms round differently.
                    let d = p - apex;
                    let edge = (d.dot(&d) - radius * radius).abs() < 1e-4
                        || (d.dot(&unit(axis)) - libm::cosf(half) * libm::sqrtf(d.dot(&d))).abs() < 1e-4;
                    prop_assert!(edge, "column {} disagrees off the boundary", c);
                }
            }
        }

        /// A disc the sector is said not to meet holds no point the sector contains.
        #[test]
        fn a_disc_ruled_out_holds_no_contained_point(
            ax in -1.0f32..1.0, ay in -1.0f32..1.0, radius in 0.0f32..3.5,
            axis in -7.0f32..7.0, half in 0.0f32..1.5,
            cx in -4.0f32..4.0, cy in -4.0f32..4.0, rho in 0.0f32..0.5,
            at in proptest::collection::vec((0.0f32..1.0, 0.0f32..core::f32::consts::TAU), 32),
        ) {
            let s = Sector::new(Vec2::new(ax, ay), radius, axis, half).unwrap();
            let c = Vec2::new(cx, cy);
            if !s.may_meet_disc(c, rho) {
                for &(f, a) in &at {
                    let p = c + unit(a) * (f * rho);
                    prop_assert!(!s.contains(p), "{:?} in the sector", p);
                }
            }
        }
    }
}
