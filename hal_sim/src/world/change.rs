//! What changes in a world: the moment a query asks about ([`When`]), the attempts and seconds
//! a shape is there ([`Presence`]), and the disks that walk their tracks ([`Mover`]).
//!
//! Where it sits: part of [`crate::world`], whose queries all take a [`When`].
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use firmware::geometry::Vec2;

use super::MAX_MOVER_POINTS;

/// A moment of a run as the world sees it: which attempt, and how far into it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct When {
    /// The attempt, from 1.
    pub attempt: u32,
    /// Simulated seconds since the attempt began.
    pub time_s: f32,
}

impl When {
    /// The start of the run: attempt 1, second 0.
    pub const START: Self = Self { attempt: 1, time_s: 0.0 };
}

/// When a rectangle or polygon is in the world: attempts `from_attempt..=until_attempt`, and
/// within each of them the seconds `from_s..until_s` of the attempt (from included, until
/// not). [`Presence::ALWAYS`] is every attempt, every second.
///
/// ```
/// use hal_sim::world::{Presence, When};
/// // A door that closes before attempt 2 (present from attempt 2 on):
/// let door = Presence { from_attempt: 2, ..Presence::ALWAYS };
/// assert!(!door.at(When { attempt: 1, time_s: 5.0 }));
/// assert!(door.at(When { attempt: 2, time_s: 0.0 }));
/// // A box dropped 30 s into every attempt:
/// let dropped = Presence { from_s: 30.0, ..Presence::ALWAYS };
/// assert!(!dropped.at(When { attempt: 1, time_s: 29.9 }) && dropped.at(When { attempt: 3, time_s: 30.0 }));
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Presence {
    /// First attempt it is in (attempts count from 1).
    pub from_attempt: u32,
    /// Last attempt it is in (included).
    pub until_attempt: u32,
    /// Second of the attempt it appears at (included).
    pub from_s: f32,
    /// Second of the attempt it is gone at (excluded).
    pub until_s: f32,
}

impl Presence {
    /// Always there.
    pub const ALWAYS: Self =
        Self { from_attempt: 1, until_attempt: u32::MAX, from_s: 0.0, until_s: f32::INFINITY };

    /// Whether the shape is there at `when`.
    pub fn at(&self, when: When) -> bool {
        (self.from_attempt..=self.until_attempt).contains(&when.attempt)
            && when.time_s >= self.from_s
            && when.time_s < self.until_s
    }

    /// Whether it is there at every moment (not a timed shape).
    pub fn is_always(&self) -> bool {
        self.from_attempt <= 1
            && self.until_attempt == u32::MAX
            && self.from_s <= 0.0
            && self.until_s == f32::INFINITY
    }

    /// Whether its fields make sense: attempts from 1 with from ≤ until, seconds not NaN,
    /// from ≥ 0 and from < until.
    pub(super) fn is_valid(&self) -> bool {
        self.from_attempt >= 1
            && self.from_attempt <= self.until_attempt
            && self.from_s.is_finite()
            && self.from_s >= 0.0
            && !self.until_s.is_nan()
            && self.from_s < self.until_s
    }
}

/// A disk walking its track back and forth: from the first point to the last at
/// `speed_mps`, back to the first, and so on, starting from the first point at second 0 of
/// every attempt. It walks regardless of the robot (a person not looking): a mover walking
/// into a standing robot passes through it, the robot driving into a mover is a collision.
#[derive(Clone, Debug, PartialEq)]
pub struct Mover {
    pub(super) radius_m: f32,
    pub(super) speed_mps: f32,
    pub(super) points: heapless::Vec<Vec2, MAX_MOVER_POINTS>,
    pub(super) length_m: f32,
}

impl Mover {
    /// The disk's radius, metres.
    pub fn radius_m(&self) -> f32 {
        self.radius_m
    }

    /// Walking speed, m/s.
    pub fn speed_mps(&self) -> f32 {
        self.speed_mps
    }

    /// The track's points, in walking order.
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    /// Where the disk's centre is `time_s` seconds into an attempt.
    pub fn position_at(&self, time_s: f32) -> Vec2 {
        let first = self.points.first().copied().unwrap_or_else(Vec2::zeros);
        let len = f64::from(self.length_m);
        let walked = f64::from(self.speed_mps) * f64::from(time_s.max(0.0));
        if !(len > 0.0 && walked.is_finite()) {
            return first;
        }
        // Back and forth: arc length along the track, folded into [0, len].
        let folded = libm::fmod(walked, 2.0 * len);
        let mut s = (if folded > len { 2.0 * len - folded } else { folded }) as f32;
        for (a, b) in self.points.iter().copied().zip(self.points.iter().copied().skip(1)) {
            let seg = libm::sqrtf((b - a).dot(&(b - a)));
            if s <= seg && seg > 0.0 {
                return a + (b - a) * (s / seg);
            }
            s -= seg;
        }
        self.points.last().copied().unwrap_or(first)
    }
}
