//! Planar geometry shared by every stage: points, poses, angles, distances and clamping.
//!
//! Where it sits: below every box of DESIGN.md's flow (sensing, planner, control, improve all
//! use it; it uses none of them). World coordinates are metres in the inertial frame of the
//! paper's figures; headings are radians, counter-clockwise from +x. All maths is plain `f32`
//! arithmetic in a fixed order or goes through `libm`, so the host and the chip compute the
//! same bits; sine and cosine are this module's own [`sincos`], in `f32` (libm's run in
//! software double precision on the chip).

use core::cmp::Ordering;

/// A point or vector in the plane, metres.
pub type Vec2 = nalgebra::Vector2<f32>;

/// Position and heading of the robot in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position, metres.
    pub position: Vec2,
    /// Heading, radians counter-clockwise from +x.
    pub heading_rad: f32,
}

impl Pose {
    /// A pose at `(x_m, y_m)` facing `heading_rad`.
    pub const fn new(x_m: f32, y_m: f32, heading_rad: f32) -> Self {
        Self { position: Vec2::new(x_m, y_m), heading_rad }
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(angle_rad: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    if !angle_rad.is_finite() {
        return 0.0;
    }
    let mut a = libm::fmodf(angle_rad, TAU);
    if a > PI {
        a -= TAU;
    } else if a <= -PI {
        a += TAU;
    }
    a
}

/// Unit vector at `angle_rad` ([`sincos`]).
pub fn unit(angle_rad: f32) -> Vec2 {
    let (sin, cos) = sincos(angle_rad);
    Vec2::new(cos, sin)
}

/// Largest |angle| [`sincos`] reduces itself; beyond it (never met by the loop) `libm` does.
const SINCOS_FAST_MAX: f32 = 8192.0;

/// Below this |angle| [`sincos`] is (x, 1): 2⁻¹².
const SINCOS_TINY: f32 = 1.0 / 4096.0;

/// π/2 in three parts, P1 + P2 + P3 (within 2·10⁻¹⁵): P1 has 8 significant bits and P2 11,
/// so n·P1 and n·P2 are exact in `f32` for every quadrant count n of |x| ≤
/// [`SINCOS_FAST_MAX`] (n < 2¹³).
const FRAC_PI_2_PARTS: [f32; 3] = [1.570_312_5, 4.837_513e-4, 7.549_79e-8];

/// sin and cos of `x`, radians, to within 2 ulp or 10⁻⁹ absolute (near a zero of either,
/// at large |x|), all in `f32`.
///
/// `libm::sincosf` evaluates its kernels in `f64`, which a Cortex-M4F runs in software:
/// ~2 k instructions a call, and the loop makes dozens a cycle (arcs, cones, the guard, the
/// follower, odometry). Here the angle is reduced by Cody–Waite with π/2 in three parts
/// (exact products, so r = x − n·π/2 to within ~10⁻¹¹ for |x| ≤ 8192) and sin and cos of
/// |r| ≤ π/4 are their Taylor polynomials through r⁹ and r¹⁰ (truncation below 3·10⁻⁹).
/// Plain `f32` arithmetic in a fixed order: the host and the chip get the same bits.
pub fn sincos(x: f32) -> (f32, f32) {
    if x.is_nan() || x.abs() > SINCOS_FAST_MAX {
        // NaN, ±∞ (NaN for both) and huge angles.
        return libm::sincosf(x);
    }
    if x.abs() < SINCOS_TINY {
        // sin x = x and cos x = 1 to within half an ulp (x³/6 < 2⁻²⁶·|x|, x²/2 < 2⁻²⁵); the
        // sign of a zero is kept.
        return (x, 1.0);
    }
    let [p1, p2, p3] = FRAC_PI_2_PARTS;
    // The nearest quadrant count (the cast truncates x·2/π ± ½ toward zero).
    let t = x * core::f32::consts::FRAC_2_PI;
    let n = (t + if t < 0.0 { -0.5 } else { 0.5 }) as i32;
    let nf = n as f32;
    let r = ((x - nf * p1) - nf * p2) - nf * p3;
    let r2 = r * r;
    let s = r + r * r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 / 362_880.0)));
    let c_tail =
        r2 * r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 - r2 / 3_628_800.0)));
    let c = (1.0 - 0.5 * r2) + c_tail;
    match n & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Direction of `v` in radians, (−π, π].
pub fn angle_of(v: Vec2) -> f32 {
    libm::atan2f(v.y, v.x)
}

/// Euclidean length of `v`.
pub fn norm(v: Vec2) -> f32 {
    libm::sqrtf(norm2(v))
}

/// The squared length of `v`, `x² + y²` (what [`norm`] takes the root of).
#[inline]
pub fn norm2(v: Vec2) -> f32 {
    v.x * v.x + v.y * v.y
}

/// Distance between two points.
pub fn distance(a: Vec2, b: Vec2) -> f32 {
    norm(b - a)
}

/// Distance from `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    libm::sqrtf(point_segment_distance2(p, a, b))
}

/// The square of [`point_segment_distance`], before its square root.
fn point_segment_distance2(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let l2 = ab.dot(&ab);
    let t = if l2 > 0.0 { within((p - a).dot(&ab) / l2, 0.0, 1.0) } else { 0.0 };
    norm2(p - (a + ab * t))
}

/// `point_segment_distance(p, a, b) <= r`, decided without the square root but within a hair
/// of r ([`cmp_root`]).
pub fn within_segment(p: Vec2, a: Vec2, b: Vec2, r: f32) -> bool {
    matches!(cmp_root(point_segment_distance2(p, a, b), r), Some(Ordering::Less | Ordering::Equal))
}

/// Whether `distance(a, b) >= r`, decided without the square root but within a hair of r
/// ([`cmp_root`]).
pub fn at_least_apart(a: Vec2, b: Vec2, r: f32) -> bool {
    matches!(cmp_root(norm2(b - a), r), Some(Ordering::Greater | Ordering::Equal))
}

/// Whether `distance(a, b) < r`, decided without the square root but within a hair of r
/// ([`cmp_root`]).
pub fn closer_than(a: Vec2, b: Vec2, r: f32) -> bool {
    cmp_root(norm2(b - a), r) == Some(Ordering::Less)
}

/// Whether `distance(a, b) > r`, decided without the square root but within a hair of r
/// ([`cmp_root`]).
pub fn farther_than(a: Vec2, b: Vec2, r: f32) -> bool {
    cmp_root(norm2(b - a), r) == Some(Ordering::Greater)
}

/// Whether `distance(a, b) <= r` (false if it is not a number), decided without the square
/// root but within a hair of r ([`cmp_root`]).
pub fn within_distance(a: Vec2, b: Vec2, r: f32) -> bool {
    matches!(cmp_root(norm2(b - a), r), Some(Ordering::Less | Ordering::Equal))
}

/// `libm::sqrtf(x).partial_cmp(&r)`, exactly, from `x` against r² where it is far from it (a
/// few instructions against ~70 for the square root in software on the chip), by the root
/// itself within [`NEAR_SQUARE`] of r², where r² is not a normal float and for x < 0.
pub fn cmp_root(x: f32, r: f32) -> Option<Ordering> {
    let r2 = r * r;
    if r >= 0.0 && r2 >= f32::MIN_POSITIVE {
        // Outside the band the root lies more than NEAR_SQUARE / 3 from r, far beyond the
        // rounding of the square, the band's ends and the root (a few 2⁻²⁴ each).
        if x >= 0.0 && x < r2 * (1.0 - NEAR_SQUARE) {
            return Some(Ordering::Less);
        }
        if x > r2 * (1.0 + NEAR_SQUARE) {
            return Some(Ordering::Greater);
        }
    }
    libm::sqrtf(x).partial_cmp(&r)
}

/// Relative band around r² inside which [`cmp_root`] takes the square root: far wider than
/// the rounding of a square (2⁻²³), far narrower than any distance that matters.
const NEAR_SQUARE: f32 = 1e-4;

/// Length of the polyline through `points`, in order; 0 for fewer than two points.
pub fn polyline_length(points: &[Vec2]) -> f32 {
    points
        .windows(2)
        .map(|w| match w {
            [a, b] => distance(*a, *b),
            _ => 0.0,
        })
        .sum()
}

/// `m` metres in whole millimetres (rounded, saturating; NaN reads 0), for log lines: a
/// warning on the chip then formats an integer, not a float (whose formatting alone costs
/// ~17 KiB of flash and ~2 KiB of stack).
#[inline]
pub fn millimetres(m: f32) -> i32 {
    libm::roundf(m * 1000.0) as i32
}

/// `m` metres in whole centimetres, rounded and saturating at ±327 m (NaN reads 0): a
/// position kept in 4 bytes where a centimetre is precision enough.
#[inline]
pub fn centimetres(m: f32) -> i16 {
    let cm = libm::roundf(m * 100.0);
    if cm.is_finite() { cm.clamp(f32::from(i16::MIN), f32::from(i16::MAX)) as i16 } else { 0 }
}

/// `x` limited to [lo, hi] by `max`/`min` (never panics, unlike `clamp`; NaN gives `lo`).
#[inline]
pub fn within(x: f32, lo: f32, hi: f32) -> f32 {
    fmin(fmax(x, lo), hi)
}

/// `libm::floorf(x)`, bit for bit, inline: truncation by the float-to-integer conversion and a
/// step down for negatives with a fraction (the Cortex-M4F has no `VRINTM`, and `floorf` in
/// software is a call of ~40 instructions). Every float of magnitude 2²³ or more is whole
/// already, and so are infinities and NaNs; zeros keep their sign. Out of line: inlined into
/// its callers it made the route wave's loop longer on the chip (worst cycle 6.17 M against
/// 6.33 M), the call itself is a few instructions.
#[inline(never)]
pub fn floor(x: f32) -> f32 {
    // Whole already (NaN too: it is not below), or a zero.
    if x.abs() >= 8_388_608.0 || x.is_nan() || x == 0.0 {
        return x;
    }
    let t = x as i32 as f32;
    if t > x { t - 1.0 } else { t }
}

/// `a.max(b)`, inline: the larger, or the number if one is not (`fmaxf`'s own choice, tie and
/// all). On a core without `VMAXNM` (the Cortex-M4F) `f32::max` is a call to that software
/// `fmaxf`, ~15 instructions with the call against ~5.
#[inline(always)]
pub fn fmax(a: f32, b: f32) -> f32 {
    if a < b || a.is_nan() { b } else { a }
}

/// `a.min(b)`, inline, as [`fmax`] is `f32::max` (`fminf`'s own choice, tie and all).
#[inline(always)]
pub fn fmin(a: f32, b: f32) -> f32 {
    if a < b || b.is_nan() { a } else { b }
}

/// Steps of `step_m` that cover `len_m` (rounded up), at most `max_steps`; 0 if that is not a
/// finite number (a zero step, an infinite length).
pub fn steps_along(len_m: f32, step_m: f32, max_steps: usize) -> usize {
    let steps = libm::ceilf(len_m / step_m);
    if steps.is_finite() { (steps as usize).min(max_steps) } else { 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f32::consts::PI;

    #[test]
    fn wrap_angle_lands_in_half_open_range() {
        for k in -10..=10 {
            let a = k as f32 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -PI - 1e-6 && w <= PI + 1e-6, "{a} -> {w}");
            assert!((libm::sinf(w) - libm::sinf(a)).abs() < 1e-4);
            assert!((libm::cosf(w) - libm::cosf(a)).abs() < 1e-4);
        }
        assert_eq!(wrap_angle(f32::NAN), 0.0);
    }

    /// Error of `got` against the exact `want`, in units in the last place of `want` as an
    /// `f32` — but at least 2⁻³⁰ (~10⁻⁹): near a zero of sin or cos what counts is the
    /// absolute error, and an `f32` angle of thousands of radians is itself only known to
    /// ~10⁻⁴.
    fn ulps(got: f32, want: f64) -> f64 {
        let w = (want as f32).abs();
        let ulp = f64::from(f32::from_bits(w.to_bits() + 1)) - f64::from(w);
        (f64::from(got) - want).abs() / ulp.max(2f64.powi(-30))
    }

    #[test]
    fn sincos_is_within_two_ulp_of_the_exact_values() {
        let mut worst = (0.0f64, 0.0f32);
        let mut check = |a: f32| {
            let (s, c) = sincos(a);
            let x = f64::from(a);
            for (got, want) in [(s, x.sin()), (c, x.cos())] {
                let e = ulps(got, want);
                if e > worst.0 {
                    worst = (e, a);
                }
            }
        };
        for i in -400_000..=400_000 {
            check(i as f32 * 1.9e-4);
        }
        for i in 0..200_000u32 {
            // Spread over the whole fast range, and tiny angles.
            let a = (i as f32 / 200_000.0 - 0.5) * 2.0 * SINCOS_FAST_MAX;
            check(a);
            check(a * 1e-6);
        }
        assert!(worst.0 <= 2.0, "{} ulp at {}", worst.0, worst.1);
    }

    #[test]
    fn sincos_keeps_its_special_values() {
        assert_eq!(sincos(0.0), (0.0, 1.0));
        assert!(sincos(-0.0).0.is_sign_negative());
        assert_eq!(sincos(1e-30), (1e-30, 1.0));
        for a in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            let (s, c) = sincos(a);
            assert!(s.is_nan() && c.is_nan(), "{a}");
        }
        // Beyond the fast range, libm's values.
        for a in [8192.5f32, -1e5, 3.5e7, 1e30] {
            assert_eq!(sincos(a), libm::sincosf(a), "{a}");
        }
        // Never outside [−1, 1], so a unit vector is never longer than one.
        for i in -100_000..=100_000 {
            let (s, c) = sincos(i as f32 * 7.3e-3);
            assert!(s.abs() <= 1.0 && c.abs() <= 1.0);
        }
    }

    #[test]
    fn unit_and_angle_of_are_inverse() {
        let a = 1.1;
        assert!((angle_of(unit(a)) - a).abs() < 1e-6);
        assert!((norm(unit(a)) - 1.0).abs() < 1e-6);
        assert!((distance(Vec2::new(0.0, 0.0), Vec2::new(3.0, 4.0)) - 5.0).abs() < 1e-6);
    }

    #[test]
    fn segment_distance_clamps_to_the_ends() {
        let (a, b) = (Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0));
        assert_eq!(point_segment_distance(Vec2::new(1.0, 0.5), a, b), 0.5);
        assert_eq!(point_segment_distance(Vec2::new(3.0, 0.0), a, b), 1.0);
        assert_eq!(point_segment_distance(Vec2::new(0.0, 1.0), a, a), 1.0, "a point segment");
    }

    proptest::proptest! {
        /// Within r of a segment is exactly the distance's own answer, at any r, even 0 or
        /// negative, and on the boundary.
        #[test]
        fn within_segment_is_the_distances_answer(
            px in -3.0f32..3.0, py in -3.0f32..3.0, ax in -3.0f32..3.0, ay in -3.0f32..3.0,
            bx in -3.0f32..3.0, by in -3.0f32..3.0, r in -0.5f32..4.0, snap in proptest::bool::ANY,
        ) {
            let (p, a, b) = (Vec2::new(px, py), Vec2::new(ax, ay), Vec2::new(bx, by));
            // Half the cases on the boundary itself.
            let r = if snap { point_segment_distance(p, a, b) } else { r };
            proptest::prop_assert_eq!(within_segment(p, a, b, r), point_segment_distance(p, a, b) <= r);
            proptest::prop_assert_eq!(at_least_apart(p, a, r), distance(p, a) >= r);
            proptest::prop_assert_eq!(closer_than(p, b, r), distance(p, b) < r);
            proptest::prop_assert_eq!(farther_than(a, b, r), distance(a, b) > r);
            proptest::prop_assert_eq!(within_distance(b, p, r), distance(b, p) <= r);
        }

        /// The inline floor is libm's, bit for bit, for every float.
        #[test]
        fn floor_is_libms(x in proptest::num::f32::ANY, near in -2.0e7f32..2.0e7) {
            for v in [x, near, near / 1024.0] {
                let (got, want) = (floor(v), libm::floorf(v));
                proptest::prop_assert!(got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()), "{} {} {}", v, got, want);
            }
        }

        /// The inline max and min are `f32::max` and `f32::min`, NaNs and infinities too.
        #[test]
        fn fmax_and_fmin_are_the_library_ones(
            a in proptest::num::f32::ANY, b in proptest::num::f32::ANY,
        ) {
            let same = |x: f32, y: f32| x.to_bits() == y.to_bits() || (x == y) || (x.is_nan() && y.is_nan());
            proptest::prop_assert!(same(fmax(a, b), a.max(b)), "{} {}", a, b);
            proptest::prop_assert!(same(fmin(a, b), a.min(b)), "{} {}", a, b);
        }

        /// The comparison of a root is the root's own, at every scale, near the boundary,
        /// for negative, subnormal, huge and not-a-number bounds.
        #[test]
        fn cmp_root_is_the_roots_comparison(
            x in proptest::num::f32::ANY, r in proptest::num::f32::ANY, near in -64i32..64,
        ) {
            proptest::prop_assert_eq!(cmp_root(x, r), libm::sqrtf(x).partial_cmp(&r));
            // x a few ulps from r².
            let r = r.abs();
            let x = f32::from_bits((r * r).to_bits().wrapping_add_signed(near));
            proptest::prop_assert_eq!(cmp_root(x, r), libm::sqrtf(x).partial_cmp(&r));
        }
    }

    #[test]
    fn polyline_length_sums_its_pieces() {
        let pts = [Vec2::new(0.0, 0.0), Vec2::new(3.0, 4.0), Vec2::new(3.0, 5.0)];
        assert_eq!(polyline_length(&pts), 6.0);
        assert_eq!(polyline_length(&pts[..1]), 0.0);
    }

    #[test]
    fn within_and_steps_never_panic() {
        assert_eq!(within(f32::NAN, 0.0, 1.0), 0.0);
        assert_eq!(within(2.0, 0.0, 1.0), 1.0);
        assert_eq!(steps_along(1.0, 0.3, 10), 4);
        assert_eq!(steps_along(100.0, 0.1, 10), 10);
        assert_eq!(steps_along(1.0, 0.0, 10), 0, "a zero step");
    }
}
