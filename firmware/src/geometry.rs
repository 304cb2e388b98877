//! Planar geometry shared by every stage: points, poses and angle arithmetic.
//!
//! World coordinates are metres in the inertial frame of the paper's figures; headings are
//! radians, counter-clockwise from +x. All maths goes through `libm` so the host and the chip
//! compute the same bits.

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
pub fn unit(angle_rad: f32) -> Vec2 {
    Vec2::new(libm::cosf(angle_rad), libm::sinf(angle_rad))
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
    fn unit_and_angle_of_are_inverse() {
        let a = 1.1;
        assert!((angle_of(unit(a)) - a).abs() < 1e-6);
        assert!((norm(unit(a)) - 1.0).abs() < 1e-6);
        assert!((distance(Vec2::new(0.0, 0.0), Vec2::new(3.0, 4.0)) - 5.0).abs() < 1e-6);
    }
}
