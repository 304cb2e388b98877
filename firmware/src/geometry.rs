//! Planar geometry shared by every stage: points, poses, angles, distances and clamping.
//!
//! Where it sits: below every box of DESIGN.md's flow (sensing, planner, control, improve all
//! use it; it uses none of them). World coordinates are metres in the inertial frame of the
//! paper's figures; headings are radians, counter-clockwise from +x. All maths goes through
//! `libm` so the host and the chip compute the same bits.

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

/// Unit vector at `angle_rad`.
///
/// One `sincosf`, not a `cosf` and a `sinf`: the same bits (it shares their argument reduction
/// and kernels, which on the chip run in software double precision), for little more than
/// the price of one.
pub fn unit(angle_rad: f32) -> Vec2 {
    let (sin, cos) = libm::sincosf(angle_rad);
    Vec2::new(cos, sin)
}

/// Direction of `v` in radians, (−π, π].
pub fn angle_of(v: Vec2) -> f32 {
    libm::atan2f(v.y, v.x)
}

/// Euclidean length of `v`.
pub fn norm(v: Vec2) -> f32 {
    libm::sqrtf(v.x * v.x + v.y * v.y)
}

/// Distance between two points.
pub fn distance(a: Vec2, b: Vec2) -> f32 {
    norm(b - a)
}

/// Distance from `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let l2 = ab.dot(&ab);
    let t = if l2 > 0.0 { within((p - a).dot(&ab) / l2, 0.0, 1.0) } else { 0.0 };
    distance(p, a + ab * t)
}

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
    x.max(lo).min(hi)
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

    #[test]
    fn unit_is_bit_for_bit_cos_and_sin() {
        // Paths, and the host/chip digest, rest on these bits: `sincosf` must give exactly
        // what `cosf` and `sinf` give, across and beyond the angles the loop meets.
        for i in -200_000..=200_000 {
            let a = i as f32 * 1.9e-4;
            let u = unit(a);
            assert_eq!(u.x.to_bits(), libm::cosf(a).to_bits(), "cos {a}");
            assert_eq!(u.y.to_bits(), libm::sinf(a).to_bits(), "sin {a}");
        }
        for a in [1e5f32, -3.5e7, 1e30, f32::MIN_POSITIVE, -0.0] {
            assert_eq!(
                (unit(a).x.to_bits(), unit(a).y.to_bits()),
                (libm::cosf(a).to_bits(), libm::sinf(a).to_bits()),
                "{a}"
            );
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
