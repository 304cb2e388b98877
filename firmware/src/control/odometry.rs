//! Odometry: the robot's pose integrated from its two wheel encoders, as the loop's [`PoseSource`].
//!
//! Where it sits in DESIGN.md's flow: beside the sonar ring at the input end of the loop. The
//! firmware knows its pose only from its wheels, exactly as on a robot: each cycle
//! [`ControlLoop::step`](super::ControlLoop::step) asks its pose source, and [`Odometry`]
//! reads both [`Encoder`] counters, turns the wrapping differences since the last read into
//! wheel travel (`ticks / ticks_per_m`) and moves the pose along the arc they describe:
//!
//! ```text
//! Δs = (Δl + Δr) / 2,   Δθ = (Δr − Δl) / b,
//! x += Δs · sinc(Δθ/2) · cos(θ + Δθ/2),   y += Δs · sinc(Δθ/2) · sin(θ + Δθ/2),   θ += Δθ
//! ```
//!
//! (the exact chord of a constant-curvature arc; `b` is the wheel base). The heading error is
//! bounded by the counters' resolution (θ is the difference of the two wheels' totals), so
//! the position error grows only with what the wheels cannot tell: slip, unequal wheels, and
//! a path that bends within one cycle.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates. A counter that cannot be read is logged, counted
//! ([`Odometry::read_faults`]) and skipped: the pose stays where it was, and since the
//! counters are cumulative the travel is caught up at the next good read (as long as each
//! wheel moved less than 32767 ticks meanwhile).

use super::devices::PoseSource;
use crate::drivers::encoder::{Encoder, Error as _, ErrorKind, ticks_since};
use crate::geometry::{Pose, wrap_angle};
use crate::validate::{positive, require};

/// What the odometry needs to know of the wheels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OdometryConfig {
    /// Encoder ticks per metre of wheel travel on the ground (counts per revolution / the
    /// wheel's circumference).
    pub ticks_per_m: f32,
    /// Distance between the wheels' contact points, metres (the firmware's `wheel_base_m`).
    pub wheel_base_m: f32,
}

/// An [`OdometryConfig`] field that is not a finite number above zero.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OdometryError {
    /// `ticks_per_m` is not finite and above zero.
    TicksPerMetre,
    /// `wheel_base_m` is not finite and above zero.
    WheelBase,
}

impl OdometryError {
    /// Name of the bad field, as spelled in [`OdometryConfig`].
    pub fn field(&self) -> &'static str {
        match self {
            Self::TicksPerMetre => "ticks_per_m",
            Self::WheelBase => "wheel_base_m",
        }
    }
}

impl core::fmt::Display for OdometryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "odometry {} must be a finite number above zero", self.field())
    }
}

impl core::error::Error for OdometryError {}

impl OdometryConfig {
    /// Checks every field, in declaration order.
    ///
    /// # Errors
    /// The [`OdometryError`] of the first bad field.
    pub fn validate(&self) -> Result<(), OdometryError> {
        require(positive(self.ticks_per_m), OdometryError::TicksPerMetre)?;
        require(positive(self.wheel_base_m), OdometryError::WheelBase)?;
        Ok(())
    }
}

/// The pose integrated from a left and a right wheel [`Encoder`], owned.
///
/// ```
/// use firmware::control::{Odometry, OdometryConfig, OdometryError, PoseSource};
/// use firmware::drivers::encoder::{Encoder, ErrorKind, ErrorType};
/// use firmware::Pose;
///
/// /// A counter that reads what the test sets.
/// struct Counter(u16);
/// impl ErrorType for Counter {
///     type Error = ErrorKind;
/// }
/// impl Encoder for Counter {
///     fn count(&mut self) -> Result<u16, ErrorKind> {
///         Ok(self.0)
///     }
/// }
///
/// let cfg = OdometryConfig { ticks_per_m: 1000.0, wheel_base_m: 0.3 };
/// let mut odo = Odometry::new(Counter(65_000), Counter(65_000), cfg, Pose::new(1.0, 2.0, 0.0))?;
/// // Both wheels 1000 ticks forward (across the counters' wrap): 1 m straight ahead.
/// odo.encoders_mut().0 .0 = 464;
/// odo.encoders_mut().1 .0 = 464;
/// let p = odo.pose();
/// assert!((p.position.x - 2.0).abs() < 1e-6 && (p.position.y - 2.0).abs() < 1e-6);
/// // A wheel base that is not a length is refused, naming the field:
/// let bad = OdometryConfig { wheel_base_m: 0.0, ..cfg };
/// let err = Odometry::new(Counter(0), Counter(0), bad, Pose::new(0.0, 0.0, 0.0)).err();
/// assert_eq!(err, Some(OdometryError::WheelBase));
/// # Ok::<(), OdometryError>(())
/// ```
#[derive(Debug)]
pub struct Odometry<L, R> {
    left: L,
    right: R,
    cfg: OdometryConfig,
    /// The counters at the last good read (`None` until the first).
    last: Option<(u16, u16)>,
    /// The pose as last integrated.
    pose: Pose,
    /// Reads that failed, saturating.
    read_faults: u32,
}

impl<L: Encoder, R: Encoder> Odometry<L, R> {
    /// Takes the encoders, checks `cfg` and starts at `start`, reading both counters as the
    /// baseline (if that read fails, the first good read is).
    ///
    /// # Errors
    /// [`OdometryError`] naming the bad field of `cfg`.
    pub fn new(left: L, right: R, cfg: OdometryConfig, start: Pose) -> Result<Self, OdometryError> {
        cfg.validate()?;
        let mut odo = Self { left, right, cfg, last: None, pose: start, read_faults: 0 };
        odo.reset(start);
        Ok(odo)
    }

    /// Puts the pose at `pose` (the robot was carried there, e.g. back to the start for a new
    /// attempt) and takes the counters as they are now as the new baseline.
    pub fn reset(&mut self, pose: Pose) {
        self.pose = Pose { heading_rad: wrap_angle(pose.heading_rad), ..pose };
        self.last = self.read().ok();
    }

    /// Reads both counters and moves the pose by the travel since the last good read.
    ///
    /// # Errors
    /// The [`ErrorKind`] of a counter that cannot be read; the pose is left as it was (and
    /// the travel is caught up at the next good read).
    pub fn update(&mut self) -> Result<Pose, ErrorKind> {
        let now = self.read()?;
        let Some(before) = self.last.replace(now) else { return Ok(self.pose) };
        let left_m = f32::from(ticks_since(before.0, now.0)) / self.cfg.ticks_per_m;
        let right_m = f32::from(ticks_since(before.1, now.1)) / self.cfg.ticks_per_m;
        self.pose = advance(self.pose, left_m, right_m, self.cfg.wheel_base_m);
        Ok(self.pose)
    }

    /// The pose as last integrated, without reading the counters.
    pub fn estimate(&self) -> Pose {
        self.pose
    }

    /// Counter reads that failed since [`Odometry::new`] (saturating).
    pub fn read_faults(&self) -> u32 {
        self.read_faults
    }

    /// The configuration in use.
    pub fn config(&self) -> &OdometryConfig {
        &self.cfg
    }

    /// The encoders, left and right, to inspect or adjust (tests, mocks).
    pub fn encoders_mut(&mut self) -> (&mut L, &mut R) {
        (&mut self.left, &mut self.right)
    }

    /// Gives the encoders back, left and right.
    pub fn release(self) -> (L, R) {
        (self.left, self.right)
    }

    /// Both counters, or the kind of the first that failed (logged and counted).
    fn read(&mut self) -> Result<(u16, u16), ErrorKind> {
        let both = match (self.left.count(), self.right.count()) {
            (Ok(l), Ok(r)) => return Ok((l, r)),
            (Err(e), _) => ("left", e.kind()),
            (_, Err(e)) => ("right", e.kind()),
        };
        log::warn!("odometry: {} encoder: {}; pose held", both.0, both.1);
        self.read_faults = self.read_faults.saturating_add(1);
        Err(both.1)
    }
}

/// The pose after the wheels travelled `left_m` and `right_m` along a constant-curvature arc
/// (the module doc's formula).
fn advance(p: Pose, left_m: f32, right_m: f32, wheel_base_m: f32) -> Pose {
    let ds = 0.5 * (left_m + right_m);
    let dtheta = (right_m - left_m) / wheel_base_m;
    let half = 0.5 * dtheta;
    let sinc = if half.abs() < 1e-4 {
        1.0 - half * half / 6.0
    } else {
        crate::geometry::sincos(half).0 / half
    };
    let chord = ds * sinc;
    let mean = p.heading_rad + half;
    let mut out = p;
    let (sin, cos) = crate::geometry::sincos(mean);
    out.position.x += chord * cos;
    out.position.y += chord * sin;
    out.heading_rad = wrap_angle(p.heading_rad + dtheta);
    out
}

/// The integrated pose; a counter that cannot be read leaves it where it was (see
/// [`Odometry::update`]).
impl<L: Encoder, R: Encoder> PoseSource for Odometry<L, R> {
    fn pose(&mut self) -> Pose {
        let _ = self.update();
        self.pose
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use crate::drivers::encoder::ErrorType;
    use core::f32::consts::{FRAC_PI_2, PI};
    use std::vec::Vec;

    /// A counter that gives the listed reads in order and checks they were all taken
    /// (`done`), like embedded-hal-mock's devices; `None` is a failing read.
    struct Mock {
        reads: Vec<Option<u16>>,
        taken: usize,
    }

    impl Mock {
        fn new(reads: &[Option<u16>]) -> Self {
            Self { reads: reads.to_vec(), taken: 0 }
        }

        fn done(&self) {
            assert_eq!(self.taken, self.reads.len(), "reads left untaken");
        }
    }

    impl ErrorType for Mock {
        type Error = ErrorKind;
    }

    impl Encoder for Mock {
        fn count(&mut self) -> Result<u16, ErrorKind> {
            let read = self.reads.get(self.taken).copied().expect("an unexpected read");
            self.taken += 1;
            read.ok_or(ErrorKind::Other)
        }
    }

    const CFG: OdometryConfig = OdometryConfig { ticks_per_m: 1000.0, wheel_base_m: 0.3 };

    fn close(a: Pose, x: f32, y: f32, heading: f32) {
        let d = libm::hypotf(a.position.x - x, a.position.y - y);
        assert!(d < 1e-4, "({}, {}) vs ({x}, {y})", a.position.x, a.position.y);
        assert!(wrap_angle(a.heading_rad - heading).abs() < 1e-4, "{} vs {heading}", a.heading_rad);
    }

    #[test]
    fn equal_ticks_drive_straight_along_the_heading() {
        let left = Mock::new(&[Some(100), Some(600), Some(1100)]);
        let right = Mock::new(&[Some(7), Some(507), Some(1007)]);
        let mut odo = Odometry::new(left, right, CFG, Pose::new(1.0, 1.0, FRAC_PI_2)).unwrap();
        close(odo.pose(), 1.0, 1.5, FRAC_PI_2);
        close(odo.pose(), 1.0, 2.0, FRAC_PI_2);
        let (l, r) = odo.release();
        l.done();
        r.done();
    }

    #[test]
    fn opposite_ticks_turn_in_place_by_the_travel_over_the_wheel_base() {
        // A quarter turn: each wheel travels b·π/4 the other way.
        let quarter = (0.3 * PI / 4.0 * 1000.0).round() as u16;
        let left = Mock::new(&[Some(0), Some(0u16.wrapping_sub(quarter))]);
        let right = Mock::new(&[Some(0), Some(quarter)]);
        let mut odo = Odometry::new(left, right, CFG, Pose::new(0.0, 0.0, 0.0)).unwrap();
        let p = odo.pose();
        assert_eq!(p.position, Pose::new(0.0, 0.0, 0.0).position, "in place");
        // Within the counters' resolution: 2 ticks over the wheel base.
        assert!((p.heading_rad - FRAC_PI_2).abs() <= 2.0 / 1000.0 / 0.3, "{}", p.heading_rad);
        let (l, r) = odo.release();
        l.done();
        r.done();
    }

    #[test]
    fn an_arc_lands_on_its_circle_whatever_the_number_of_reads() {
        // Right wheel on a circle of 1.15 m, left on 0.85 m: the centre on one of 1 m.
        let arc = |reads: u16| {
            let (rl, rr) = (0.85f32, 1.15f32);
            let angle = FRAC_PI_2;
            let lt: Vec<Option<u16>> = (0..=reads)
                .map(|k| Some((rl * angle * 1000.0 * f32::from(k) / f32::from(reads)) as u16))
                .collect();
            let rt: Vec<Option<u16>> = (0..=reads)
                .map(|k| Some((rr * angle * 1000.0 * f32::from(k) / f32::from(reads)) as u16))
                .collect();
            let mut odo =
                Odometry::new(Mock::new(&lt), Mock::new(&rt), CFG, Pose::new(0.0, 0.0, 0.0))
                    .unwrap();
            let mut p = odo.estimate();
            for _ in 0..reads {
                p = odo.pose();
            }
            p
        };
        for reads in [1, 3, 40] {
            let p = arc(reads);
            // A quarter circle of radius 1 about (0, 1) ends at (1, 1), heading 90°, within
            // the counters' resolution.
            let d = libm::hypotf(p.position.x - 1.0, p.position.y - 1.0);
            assert!(d < 5e-3, "{reads} reads: off by {d}");
            assert!((p.heading_rad - FRAC_PI_2).abs() < 1e-2);
        }
    }

    #[test]
    fn a_failed_read_holds_the_pose_and_the_travel_is_caught_up() {
        let left = Mock::new(&[Some(0), None, Some(2000)]);
        let right = Mock::new(&[Some(0), Some(1000), Some(2000)]);
        let mut odo = Odometry::new(left, right, CFG, Pose::new(0.0, 0.0, 0.0)).unwrap();
        assert_eq!(odo.update(), Err(ErrorKind::Other));
        close(odo.estimate(), 0.0, 0.0, 0.0);
        assert_eq!(odo.read_faults(), 1);
        close(odo.pose(), 2.0, 0.0, 0.0);
        let (l, r) = odo.release();
        l.done();
        r.done();
    }

    #[test]
    fn a_baseline_that_cannot_be_read_is_taken_at_the_first_good_read() {
        let left = Mock::new(&[None, Some(500), Some(1500)]);
        let right = Mock::new(&[Some(400), Some(500), Some(1500)]);
        let mut odo = Odometry::new(left, right, CFG, Pose::new(3.0, 0.0, PI)).unwrap();
        close(odo.pose(), 3.0, 0.0, PI);
        close(odo.pose(), 2.0, 0.0, PI);
        let (l, r) = odo.release();
        l.done();
        r.done();
    }

    #[test]
    fn reset_moves_the_pose_and_takes_a_new_baseline() {
        let left = Mock::new(&[Some(0), Some(900), Some(1000)]);
        let right = Mock::new(&[Some(0), Some(900), Some(1000)]);
        let mut odo = Odometry::new(left, right, CFG, Pose::new(0.0, 0.0, 0.0)).unwrap();
        odo.reset(Pose::new(5.0, 5.0, 0.0));
        close(odo.pose(), 5.1, 5.0, 0.0);
        let (l, r) = odo.release();
        l.done();
        r.done();
    }

    #[test]
    fn a_bad_config_is_named() {
        let bad = OdometryConfig { ticks_per_m: f32::NAN, ..CFG };
        assert_eq!(bad.validate(), Err(OdometryError::TicksPerMetre));
        assert_eq!(OdometryError::TicksPerMetre.field(), "ticks_per_m");
        use std::string::ToString;
        assert_eq!(
            OdometryError::WheelBase.to_string(),
            "odometry wheel_base_m must be a finite number above zero"
        );
    }
}
