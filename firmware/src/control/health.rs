//! The sonar ring's health: which transducers are trusted, how fast the robot may go on what
//! the trusted ones tell it, and when it cannot go on at all.
//!
//! Where it sits in DESIGN.md's flow: inside `firmware::control`, between the ranger's
//! readings and the scan. Every reading passes [`RingHealth::note`] first; a transducer that is
//! out reads [`Reading::Invalid`] in the scan (nothing known), so neither Step 1 nor the
//! occupancy memory hear it.
//!
//! The rules, per transducer:
//!
//! - **Failing**: [`OUT_AFTER_FAILURES`] invalid readings in a row (no answer, a bus error, an
//!   impossible value) take it out; [`BACK_AFTER_SANE`] valid readings in a row put it back.
//! - **Stuck**: a true range to something in the cone changes when the transducer moves along
//!   its axis (by at least the motion times the cosine of the half beam). The same range
//!   [`OUT_AFTER_REPEATS`] times in a row, each after a move of [`STUCK_MOVE_M`] or more along
//!   the axis, takes it out; a range different from the stuck one puts it back. A robot
//!   driving beside a wall (motion across the axis) or standing still never trips this.
//!
//! For the ring: with fewer than half its transducers trusted the robot slows in proportion
//! ([`RingHealth::speed_factor`]); with none it stops, and after [`BLIND_FAULT_US`] without a
//! sane reading from a trusted transducer the loop ends with `Status::Fault` (all sonars gone:
//! it cannot go on).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; an index beyond the ring is ignored.

use crate::config::MAX_SONARS;
use crate::drivers::sonar::Reading;
use crate::geometry::{Pose, Vec2, centimetres, unit};

/// Invalid readings in a row that take a transducer out.
pub const OUT_AFTER_FAILURES: u8 = 3;

/// Valid readings in a row that put a failing transducer back.
pub const BACK_AFTER_SANE: u8 = 2;

/// Repeats of one range, each after a move along the axis, that take a transducer out.
pub const OUT_AFTER_REPEATS: u8 = 4;

/// Move along a transducer's axis, metres, after which a true range must have changed (5 ×
/// the SRF08's 1 cm step at the cosine of a 15° half beam).
pub const STUCK_MOVE_M: f32 = 0.05;

/// Two ranges closer than this, millimetres, are the same reading (half the SRF08's 1 cm
/// step).
const SAME_RANGE_MM: u16 = 5;

/// Time without a sane reading from a trusted transducer after which the loop ends as a
/// fault, µs (with four firing groups at 10 Hz, nearly four rounds of the ring).
pub const BLIND_FAULT_US: u64 = 1_500_000;

/// Least speed factor while any transducer is trusted.
const MIN_SPEED_FACTOR: f32 = 0.25;

/// No range watched.
const NOT_WATCHED: u16 = u16::MAX;

/// Why a transducer is out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Out {
    /// Trusted.
    In,
    /// Out after failing; back after [`BACK_AFTER_SANE`] valid readings.
    Failing,
    /// Out, stuck at the watched range; back when it reads another.
    Stuck,
}

/// One transducer's record, 10 bytes (a ring's worth is 160 B of the loop's RAM).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Track {
    out: Out,
    /// Invalid readings in a row.
    failures: u8,
    /// Valid readings in a row.
    sane: u8,
    /// Repeats of the watched range after a move along the axis.
    repeats: u8,
    /// The range watched for repeats, millimetres ([`NOT_WATCHED`]: none).
    watched_mm: u16,
    /// Where the transducer stood when the watched range was last read anew or repeated, cm
    /// (saturating: beyond ±327 m the stuck test only weakens).
    from_cm: [i16; 2],
}

/// A change in the ring [`RingHealth::note`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Change {
    /// Nothing changed.
    None,
    /// The transducer was taken out.
    Out,
    /// The transducer was put back.
    Back,
}

/// The ring's health: a record per transducer and when the last sane reading was fired.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RingHealth {
    tracks: [Track; MAX_SONARS],
    count: usize,
    last_sane_us: Option<u64>,
}

impl RingHealth {
    /// A ring of `count` transducers, all trusted (at most [`MAX_SONARS`]).
    pub const fn new(count: usize) -> Self {
        let count = if count < MAX_SONARS { count } else { MAX_SONARS };
        Self { tracks: [Track::NEW; MAX_SONARS], count, last_sane_us: None }
    }

    /// A new attempt: which transducers are out is kept; the blind clock starts again.
    pub fn restart(&mut self) {
        self.last_sane_us = None;
    }

    /// Transducer `k`'s `reading`, fired from `pose` along `axis_rad` (robot frame) at
    /// `fired_us`: returns what the scan may use (the reading, or `Invalid` while `k` is
    /// out) and what changed.
    pub fn note(
        &mut self,
        k: usize,
        reading: Reading,
        pose: Pose,
        axis_rad: f32,
        fired_us: u64,
    ) -> (Reading, Change) {
        let Some(t) = self.tracks.get_mut(k).filter(|_| k < self.count) else {
            return (Reading::Invalid, Change::None);
        };
        let was_out = t.out != Out::In;
        match reading {
            Reading::Invalid => {
                t.failures = t.failures.saturating_add(1);
                t.sane = 0;
                if t.out == Out::In && t.failures >= OUT_AFTER_FAILURES {
                    t.out = Out::Failing;
                }
            }
            Reading::NoEcho => {
                t.failures = 0;
                t.sane = t.sane.saturating_add(1);
                t.repeats = 0;
                t.back_if_sane(None);
                if t.out != Out::Stuck {
                    t.watched_mm = NOT_WATCHED;
                }
            }
            Reading::Range(r) => {
                t.failures = 0;
                t.sane = t.sane.saturating_add(1);
                let mm = libm::roundf(r * 1000.0);
                let mm = if mm.is_finite() { mm.clamp(0.0, 65_000.0) as u16 } else { 65_000 };
                t.back_if_sane(Some(mm));
                t.watch(mm, pose.position, unit(pose.heading_rad + axis_rad));
            }
        }
        let now_out = t.out != Out::In;
        let change = match (was_out, now_out) {
            (false, true) => Change::Out,
            (true, false) => Change::Back,
            _ => Change::None,
        };
        let passed = if now_out { Reading::Invalid } else { reading };
        if passed != Reading::Invalid {
            self.last_sane_us = Some(self.last_sane_us.map_or(fired_us, |t| t.max(fired_us)));
        }
        (passed, change)
    }

    /// Transducers trusted now.
    pub fn trusted(&self) -> usize {
        self.tracks.iter().take(self.count).filter(|t| t.out == Out::In).count()
    }

    /// Whether transducer `k` is trusted.
    pub fn is_trusted(&self, k: usize) -> bool {
        k < self.count && self.tracks.get(k).is_some_and(|t| t.out == Out::In)
    }

    /// The fraction of full speed the robot may drive at on what the trusted transducers see:
    /// 1 with half the ring or more, falling in proportion below, 0 with none.
    pub fn speed_factor(&self) -> f32 {
        let trusted = self.trusted();
        if trusted == 0 || self.count == 0 {
            return 0.0;
        }
        let share = 2.0 * trusted as f32 / self.count as f32;
        share.clamp(MIN_SPEED_FACTOR, 1.0)
    }

    /// True once no trusted transducer has read sanely (a range or no echo) for
    /// [`BLIND_FAULT_US`] before `now_us` (the ring is gone); the clock starts at the first
    /// call.
    pub fn is_gone(&mut self, now_us: u64) -> bool {
        let since = *self.last_sane_us.get_or_insert(now_us);
        now_us.saturating_sub(since) >= BLIND_FAULT_US
    }
}

impl Track {
    const NEW: Self = Self {
        out: Out::In,
        failures: 0,
        sane: 0,
        repeats: 0,
        watched_mm: NOT_WATCHED,
        from_cm: [0; 2],
    };

    /// Watches range `mm` read at `at` for repeats after moves along `axis`.
    fn watch(&mut self, mm: u16, at: Vec2, axis: Vec2) {
        let here = [centimetres(at.x), centimetres(at.y)];
        if self.watched_mm == NOT_WATCHED || self.watched_mm.abs_diff(mm) >= SAME_RANGE_MM {
            self.watched_mm = mm;
            self.from_cm = here;
            self.repeats = 0;
            return;
        }
        let moved = Vec2::new(
            f32::from(here[0].saturating_sub(self.from_cm[0])),
            f32::from(here[1].saturating_sub(self.from_cm[1])),
        ) * 0.01;
        if moved.dot(&axis).abs() >= STUCK_MOVE_M {
            self.repeats = self.repeats.saturating_add(1);
            self.from_cm = here;
            if self.out == Out::In && self.repeats >= OUT_AFTER_REPEATS {
                self.out = Out::Stuck;
            }
        }
    }

    /// Puts an out transducer back on a sane reading (`range_mm`: `None` for no echo).
    fn back_if_sane(&mut self, range_mm: Option<u16>) {
        let back = match self.out {
            Out::In => false,
            Out::Failing => self.sane >= BACK_AFTER_SANE,
            Out::Stuck => range_mm.is_none_or(|r| r.abs_diff(self.watched_mm) >= SAME_RANGE_MM),
        };
        if back {
            self.out = Out::In;
            self.failures = 0;
            self.repeats = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(x: f32) -> Pose {
        Pose::new(x, 0.0, 0.0)
    }

    #[test]
    fn a_transducer_that_keeps_failing_is_out_and_back_when_it_answers() {
        let mut h = RingHealth::new(16);
        for i in 0..OUT_AFTER_FAILURES {
            let (r, c) = h.note(3, Reading::Invalid, at(0.0), 0.0, 0);
            assert_eq!(r, Reading::Invalid);
            let last = i + 1 == OUT_AFTER_FAILURES;
            assert_eq!(c, if last { Change::Out } else { Change::None });
        }
        assert!(!h.is_trusted(3));
        assert_eq!(h.trusted(), 15);
        // One good reading is not enough; the second puts it back.
        assert_eq!(
            h.note(3, Reading::Range(1.0), at(0.0), 0.0, 0),
            (Reading::Invalid, Change::None)
        );
        assert_eq!(h.note(3, Reading::NoEcho, at(0.0), 0.0, 0), (Reading::NoEcho, Change::Back));
        assert!(h.is_trusted(3));
    }

    #[test]
    fn one_failure_among_good_readings_keeps_a_transducer_in() {
        let mut h = RingHealth::new(16);
        for i in 0..20 {
            let reading = if i % 2 == 0 { Reading::Invalid } else { Reading::Range(2.0) };
            h.note(0, reading, at(0.0), 0.0, 0);
        }
        assert!(h.is_trusted(0));
    }

    #[test]
    fn a_range_that_does_not_change_as_the_transducer_moves_along_its_axis_is_stuck() {
        let mut h = RingHealth::new(16);
        let mut change = Change::None;
        for i in 0..=OUT_AFTER_REPEATS {
            // Driving forward along transducer 0's axis (straight ahead) at 0.1 m a reading.
            change = h.note(0, Reading::Range(2.5), at(0.1 * f32::from(i)), 0.0, 0).1;
        }
        assert_eq!(change, Change::Out);
        assert!(!h.is_trusted(0));
        // A different range: it answers sanely again.
        assert_eq!(
            h.note(0, Reading::Range(1.9), at(0.6), 0.0, 0),
            (Reading::Range(1.9), Change::Back)
        );
    }

    #[test]
    fn the_same_range_beside_a_wall_or_standing_still_is_no_fault() {
        let mut h = RingHealth::new(16);
        let side = core::f32::consts::FRAC_PI_2;
        for i in 0..50 {
            // Transducer 4 looks left; the robot drives forward beside a wall 1 m away.
            h.note(4, Reading::Range(1.0), at(0.1 * i as f32), side, 0);
            // Transducer 0 looks ahead at a wall while the robot stands.
            h.note(0, Reading::Range(3.0), at(0.0), 0.0, 0);
        }
        assert!(h.is_trusted(4) && h.is_trusted(0));
    }

    #[test]
    fn slows_below_half_the_ring_and_stops_with_none() {
        let mut h = RingHealth::new(16);
        assert_eq!(h.speed_factor(), 1.0);
        let kill = |h: &mut RingHealth, k: usize| {
            for _ in 0..OUT_AFTER_FAILURES {
                h.note(k, Reading::Invalid, at(0.0), 0.0, 0);
            }
        };
        (0..8).for_each(|k| kill(&mut h, k));
        assert_eq!(h.speed_factor(), 1.0, "half the ring is enough");
        (8..12).for_each(|k| kill(&mut h, k));
        assert!((h.speed_factor() - 0.5).abs() < 1e-6);
        (12..15).for_each(|k| kill(&mut h, k));
        assert_eq!(h.speed_factor(), MIN_SPEED_FACTOR);
        kill(&mut h, 15);
        assert_eq!(h.speed_factor(), 0.0);
    }

    #[test]
    fn a_ring_without_a_sane_reading_for_long_enough_is_gone_and_one_answer_resets_the_clock() {
        let mut h = RingHealth::new(2);
        h.note(0, Reading::Range(1.0), at(0.0), 0.0, 1_000_000);
        for k in 0..2 {
            for _ in 0..OUT_AFTER_FAILURES {
                h.note(k, Reading::Invalid, at(0.0), 0.0, 1_200_000);
            }
        }
        assert!(!h.is_gone(1_000_000 + BLIND_FAULT_US - 1));
        assert!(h.is_gone(1_000_000 + BLIND_FAULT_US));
        for _ in 0..BACK_AFTER_SANE {
            h.note(1, Reading::NoEcho, at(0.0), 0.0, 4_000_000);
        }
        assert!(!h.is_gone(5_000_000));
        assert!(h.is_gone(4_000_000 + BLIND_FAULT_US));
        // A stuck transducer's readings are not sane ones.
        let mut h = RingHealth::new(1);
        for i in 0..10 {
            h.note(0, Reading::Range(2.5), at(0.1 * i as f32), 0.0, 100_000 * i);
        }
        assert!(!h.is_trusted(0));
        assert!(h.is_gone(400_000 + BLIND_FAULT_US));
    }

    #[test]
    fn an_index_beyond_the_ring_is_ignored() {
        let mut h = RingHealth::new(4);
        assert_eq!(
            h.note(4, Reading::Range(1.0), at(0.0), 0.0, 0),
            (Reading::Invalid, Change::None)
        );
        assert_eq!(h.note(99, Reading::Range(1.0), at(0.0), 0.0, 0).1, Change::None);
        assert!(!h.is_trusted(4));
        assert_eq!(RingHealth::new(99).trusted(), MAX_SONARS);
    }

    mod in_the_loop {
        use crate::config::Config;
        use crate::control::Status;
        use crate::control::health::BLIND_FAULT_US;
        use crate::testkit::{hardware, in_paper_world, run};

        #[test]
        fn a_ring_that_dies_on_the_way_ends_as_a_fault_at_rest_within_two_seconds() {
            let cfg = Config::default();
            let (mut lp, world) = in_paper_world(cfg);
            let period = cfg.period_us();
            let before = run(&mut lp, &world, 0, 40);
            assert_eq!(before.status, Status::Running);
            world.borrow_mut().dead = u16::MAX;
            let mut hw = hardware(&world);
            let died_us = 40 * period;
            let mut ended = None;
            for i in 0..40 {
                let now = died_us + i * period;
                let r = lp.step(now, &mut hw).unwrap();
                world.borrow_mut().advance(cfg.period_s());
                if r.status != Status::Running {
                    ended = Some((r.status, now - died_us, r.left_mps, r.right_mps));
                    break;
                }
            }
            let (status, after_us, left, right) = ended.expect("still running two seconds blind");
            assert_eq!(status, Status::Fault);
            // The last sane reading was fired a period or two before the ring died.
            let soonest = BLIND_FAULT_US - 2 * period;
            assert!((soonest..=2_000_000).contains(&after_us), "after {after_us} µs");
            assert_eq!((left, right), (0.0, 0.0));
            assert_eq!(world.borrow().wheels, (0.0, 0.0));
            assert_eq!(world.borrow().collisions, 0);
            assert_eq!(lp.ring_health().trusted(), 0);
        }

        #[test]
        fn a_stuck_and_a_dead_transducer_are_taken_out_and_the_goal_is_reached() {
            let cfg = Config::default();
            let (mut lp, world) = in_paper_world(cfg);
            // Transducer 0 looks ahead and keeps its first range; 5 never answers.
            world.borrow_mut().stuck = 1 << 0;
            world.borrow_mut().dead = 1 << 5;
            let r = run(&mut lp, &world, 0, 3000);
            assert_eq!(r.status, Status::Reached);
            assert_eq!(r.collisions, 0);
            assert!(!lp.ring_health().is_trusted(0), "the stuck transducer is trusted");
            assert!(!lp.ring_health().is_trusted(5), "the dead transducer is trusted");
            assert_eq!(lp.ring_health().trusted(), cfg.sonar_count - 2);
            assert!(lp.stats().sonars_out >= 2);
        }
    }
}
