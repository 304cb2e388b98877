//! The sonar ring model: cones sampled by rays, maximum range, noise, dropouts and ranging time.
//!
//! Where it sits: [`crate::devices::SimCore`] answers an SRF08 ranging command with
//! [`SonarModel::measure`], taken at the pose when the ranging started: the random part
//! ([`SonarModel::draw`]) when the command arrives on the bus, the ray casting
//! ([`SonarModel::resolve`]) while simulated time passes (`SimCore::advance`); the firmware's
//! `sensing` step (paper Step 1) only ever sees the bytes. Transducer `i` sits on the body
//! edge at heading + i·2π/count and looks outward; its range is measured from that face. The
//! echo is the nearest hit of `rays_per_beam` rays spread evenly over the full cone
//! `beam_rad` (edges included). No echo within range is reported as such, never as an
//! obstacle at the maximum range ε.
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::fmt;

use firmware::config::MAX_SONARS;
use firmware::geometry::{Pose, unit};

use crate::rng::Rng;
use crate::validate::{check, non_negative, positive};
use crate::world::{When, World};

/// 7-bit I2C address of transducer 0; transducer i answers at this + i.
pub const SRF08_BASE_ADDRESS: u8 = 0x70;

/// Most rays one cone is sampled with.
pub const MAX_RAYS_PER_BEAM: usize = 64;

/// Parameters of the simulated sonar ring.
///
/// Defaults: 16 transducers, ε = 3 m, 25° cone sampled by 7 rays, no noise, no dropouts,
/// 65 ms ranging time (SRF08), transducers 0.2 m from the centre (on the default body edge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SonarModel {
    /// Number of transducers, evenly spaced (1..=[`MAX_SONARS`]).
    pub count: usize,
    /// Maximum range ε, metres from the transducer face.
    pub range_m: f32,
    /// Full cone angle, radians.
    pub beam_rad: f32,
    /// Rays sampling one cone (1..=[`MAX_RAYS_PER_BEAM`]; 1 = the axis only).
    pub rays_per_beam: usize,
    /// Standard deviation of the Gaussian range noise, metres.
    pub noise_m: f32,
    /// Probability in [0, 1] that a measurement is lost.
    pub dropout: f32,
    /// Time from the ranging command to the result, µs.
    pub ranging_time_us: u32,
    /// Distance of each transducer face from the body centre, metres.
    pub mount_radius_m: f32,
}

impl Default for SonarModel {
    fn default() -> Self {
        Self {
            count: 16,
            range_m: 3.0,
            beam_rad: 25.0 * (core::f32::consts::PI / 180.0),
            rays_per_beam: 7,
            noise_m: 0.0,
            dropout: 0.0,
            ranging_time_us: 65_000,
            mount_radius_m: 0.2,
        }
    }
}

/// A [`SonarModel`] field out of its range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SonarError {
    /// `count` is 0 or above [`MAX_SONARS`].
    Count,
    /// `range_m` is not finite and above zero.
    Range,
    /// `beam_rad` is not finite in [0, π).
    Beam,
    /// `rays_per_beam` is 0 or above [`MAX_RAYS_PER_BEAM`].
    RaysPerBeam,
    /// `noise_m` is not finite and ≥ 0.
    Noise,
    /// `dropout` is not in [0, 1].
    Dropout,
    /// `ranging_time_us` is 0.
    RangingTime,
    /// `mount_radius_m` is not finite and ≥ 0.
    MountRadius,
}

impl SonarError {
    /// Name of the bad field, as spelled in [`SonarModel`].
    pub fn field(&self) -> &'static str {
        match self {
            Self::Count => "count",
            Self::Range => "range_m",
            Self::Beam => "beam_rad",
            Self::RaysPerBeam => "rays_per_beam",
            Self::Noise => "noise_m",
            Self::Dropout => "dropout",
            Self::RangingTime => "ranging_time_us",
            Self::MountRadius => "mount_radius_m",
        }
    }
}

impl fmt::Display for SonarError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Count => write!(f, "count must be 1..={MAX_SONARS}"),
            Self::Range => write!(f, "range_m must be a finite number above zero"),
            Self::Beam => write!(f, "beam_rad must be finite, at least 0 and below pi"),
            Self::RaysPerBeam => write!(f, "rays_per_beam must be 1..={MAX_RAYS_PER_BEAM}"),
            Self::Noise => write!(f, "noise_m must be finite and at least 0"),
            Self::Dropout => write!(f, "dropout must be in [0, 1]"),
            Self::RangingTime => write!(f, "ranging_time_us must be above zero"),
            Self::MountRadius => write!(f, "mount_radius_m must be finite and at least 0"),
        }
    }
}

impl core::error::Error for SonarError {}

/// The outcome of one ranging.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Measurement {
    /// First echo at this distance from the transducer face, metres (noise included).
    Echo(f32),
    /// Nothing within range.
    NoEcho,
    /// The measurement was lost (a dropout).
    Dropped,
}

impl SonarModel {
    /// Checks every field, in declaration order; the error names the first bad one.
    ///
    /// # Errors
    /// The [`SonarError`] of the first field out of range.
    ///
    /// ```
    /// use hal_sim::sonar::{SonarError, SonarModel};
    /// assert!(SonarModel::default().validate().is_ok());
    /// let too_many = SonarModel { count: 17, ..SonarModel::default() };
    /// assert_eq!(too_many.validate(), Err(SonarError::Count));
    /// assert_eq!(SonarError::Count.field(), "count");
    /// ```
    pub fn validate(&self) -> Result<(), SonarError> {
        use SonarError as E;
        check((1..=MAX_SONARS).contains(&self.count), E::Count)?;
        check(positive(self.range_m), E::Range)?;
        check(non_negative(self.beam_rad) && self.beam_rad < core::f32::consts::PI, E::Beam)?;
        check((1..=MAX_RAYS_PER_BEAM).contains(&self.rays_per_beam), E::RaysPerBeam)?;
        check(non_negative(self.noise_m), E::Noise)?;
        check((0.0..=1.0).contains(&self.dropout), E::Dropout)?;
        check(self.ranging_time_us > 0, E::RangingTime)?;
        check(non_negative(self.mount_radius_m), E::MountRadius)?;
        Ok(())
    }

    /// Axis direction of transducer `index` for a robot heading, radians (not wrapped).
    pub fn axis_rad(&self, heading_rad: f32, index: usize) -> f32 {
        let count = self.count.max(1);
        heading_rad + index as f32 * (core::f32::consts::TAU / count as f32)
    }

    /// Pose of transducer `index`'s face (position on the mount circle, heading along its
    /// axis) for the robot at `robot`; `None` if `index >= count`.
    pub fn transducer_pose(&self, robot: Pose, index: usize) -> Option<Pose> {
        if index >= self.count {
            return None;
        }
        let axis = self.axis_rad(robot.heading_rad, index);
        Some(Pose {
            position: robot.position + unit(axis) * self.mount_radius_m,
            heading_rad: axis,
        })
    }

    /// Direction of ray `k` of a cone around `axis_rad`: evenly spread from −beam/2 to
    /// +beam/2, edges included (one ray = the axis).
    pub fn ray_angle_rad(&self, axis_rad: f32, k: usize) -> f32 {
        let n = self.rays_per_beam.clamp(1, MAX_RAYS_PER_BEAM);
        if n == 1 {
            return axis_rad;
        }
        axis_rad + self.beam_rad * (k as f32 / (n - 1) as f32 - 0.5)
    }

    /// Noise-free distance from transducer `index`'s face to the nearest hit in its cone
    /// within `max_range_m`, or `None` (also for `index >= count`), in the world at
    /// [`When::START`].
    pub fn true_echo_m(
        &self,
        world: &World<'_>,
        robot: Pose,
        index: usize,
        max_range_m: f32,
    ) -> Option<f32> {
        self.echo_m(world, When::START, robot, index, max_range_m, None)
    }

    /// Noise-free distance from transducer `index`'s face to the nearest hit in its cone
    /// within `max_range_m` in the world at `when`, or `None` (also for `index >= count`).
    /// With `specular_cos`, a ray whose incidence on the surface it meets has a cosine below
    /// it is reflected away and brings no echo (a specular miss).
    pub fn echo_m(
        &self,
        world: &World<'_>,
        when: When,
        robot: Pose,
        index: usize,
        max_range_m: f32,
        specular_cos: Option<f32>,
    ) -> Option<f32> {
        let face = self.transducer_pose(robot, index)?;
        let n = self.rays_per_beam.clamp(1, MAX_RAYS_PER_BEAM);
        (0..n)
            .filter_map(|k| {
                let a = self.ray_angle_rad(face.heading_rad, k);
                let hit = world.ray_hit_at(face.position, a, max_range_m, when)?;
                let returns = specular_cos.is_none_or(|c| hit.cos_incidence >= c);
                returns.then_some(hit.distance_m)
            })
            .reduce(f32::min)
    }

    /// One noisy ranging by transducer `index` with reach `max_range_m` (≤ `range_m` is
    /// used): a dropout with probability `dropout`, else the true echo plus Gaussian noise
    /// of std `noise_m`, kept within [0, reach]. Always draws the same number of samples
    /// from `rng` (one uniform, one Gaussian), so streams stay aligned for a seed.
    ///
    /// The same as [`SonarModel::draw`] followed by [`SonarModel::resolve`].
    pub fn measure(
        &self,
        world: &World<'_>,
        robot: Pose,
        index: usize,
        max_range_m: f32,
        rng: &mut Rng,
    ) -> Measurement {
        let draw = self.draw(rng);
        self.resolve(world, robot, index, max_range_m, draw)
    }

    /// The random part of one ranging, drawn when it starts: whether it is lost and its
    /// noise. Draws one uniform and one Gaussian from `rng`, in that order.
    pub fn draw(&self, rng: &mut Rng) -> Draw {
        let lost = rng.chance(self.dropout);
        let noise_m = rng.gaussian() * self.noise_m;
        Draw { lost, noise_m }
    }

    /// The measurement of a ranging whose randomness `draw` was drawn: the ray casting of
    /// [`SonarModel::measure`], with no draws from the random stream (so it can run later
    /// than the draw, for the pose at the draw, without changing the result).
    pub fn resolve(
        &self,
        world: &World<'_>,
        robot: Pose,
        index: usize,
        max_range_m: f32,
        draw: Draw,
    ) -> Measurement {
        let ping = Ping { world, when: When::START, robot, index };
        self.resolve_with(&ping, max_range_m, draw, None)
    }

    /// [`SonarModel::resolve`] of `ping`, with specular misses below `specular_cos`
    /// ([`SonarModel::echo_m`]).
    pub fn resolve_with(
        &self,
        ping: &Ping<'_, '_>,
        max_range_m: f32,
        draw: Draw,
        specular_cos: Option<f32>,
    ) -> Measurement {
        let reach = self.reach_m(max_range_m);
        if draw.lost {
            return Measurement::Dropped;
        }
        let Ping { world, when, robot, index } = *ping;
        match self.echo_m(world, when, robot, index, reach, specular_cos) {
            Some(d) => Measurement::Echo((d + draw.noise_m).clamp(0.0, reach)),
            None => Measurement::NoEcho,
        }
    }

    /// The reach of a ranging asked for `max_range_m`: at most the ring's range, at least 0.
    pub fn reach_m(&self, max_range_m: f32) -> f32 {
        max_range_m.min(self.range_m).max(0.0)
    }
}

/// One ranging as the world answers it: transducer `index` fired from `robot` in `world` at
/// `when`.
#[derive(Clone, Copy, Debug)]
pub struct Ping<'a, 'w> {
    /// The world as it is.
    pub world: &'a World<'w>,
    /// The moment of the attempt.
    pub when: When,
    /// The robot's pose when it fired.
    pub robot: Pose,
    /// The transducer.
    pub index: usize,
}

/// The random part of one ranging ([`SonarModel::draw`]), kept until it is resolved.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Draw {
    /// The measurement is lost (a dropout).
    pub lost: bool,
    /// Range noise to add to the true echo, metres.
    pub noise_m: f32,
}
