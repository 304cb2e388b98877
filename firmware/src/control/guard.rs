//! The too-close stop of Step 3's note, all of it: when it fires, what it does, and the
//! inflation the next plan keeps afterwards.
//!
//! Where it sits in DESIGN.md's flow: in `firmware::control`, right after sensing and before
//! any planning, every cycle. The paper: "When the movement in the mobile is generated and
//! the sensors detect a very close obstacle (< 1.5δ), stop the mobile, saving the current
//! position as the q_p value and turns to step 1."
//!
//! # How it is read
//!
//! While driving forward (faster than [`MOVING_MPS`]), an echo of the last [`FRESH_SWEEPS`]
//! sweeps nearer than `too_close_factor` · δ to the robot centre stops the motors at once
//! (brake, no ramp) if it is straight ahead within the body, or if the segment about to be
//! driven passes it closer than the body ([`Zone::threat`]; each echo is tested at the middle
//! and both edges of its cone). So the robot may pass close to a corner its path curves away
//! from, and never creeps into one its path runs into. The current position becomes q_p:
//! the loop plans again from Step 1, the stopped segment's q_p is penalised, and the next
//! plan inflates obstacles up to the too-close distance ([`ControlLoop::extra_inflation_m`]),
//! so it does not stop again at once.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; the test is bounded by the ring size and the streamline
//! capacity.
#![allow(clippy::doc_markdown)]

use super::devices::{Drive, Hardware, Ranger};
use super::report::{Event, StepReport};
use super::{ControlLoop, Mode};
use crate::config::Config;
use crate::error::Error;
use crate::geometry::{Pose, Vec2, distance, point_segment_distance, unit};
use crate::sensing::Scan;

/// Commanded forward speed above which the robot counts as moving, m/s.
const MOVING_MPS: f32 = 0.02;

/// Echoes from this many sweeps of the ring back count for the stop (older ones may be from
/// somewhere else).
const FRESH_SWEEPS: u64 = 2;

/// The body the stop keeps clear: δ plus this share of `clearance_margin_m`.
const BODY_MARGIN_FRACTION: f32 = 0.5;

/// What the too-close stop watches in one cycle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Zone {
    /// Echoes nearer than this to the robot centre count, metres (`too_close_factor` · δ).
    radius_m: f32,
    /// The body kept clear, metres.
    body_m: f32,
    /// Echoes taken before this time do not count, microseconds.
    since_us: u64,
}

impl Zone {
    /// The zone of `cfg` at `now_us` for a ring fired in `groups` groups.
    fn of(cfg: &Config, now_us: u64, groups: usize) -> Self {
        Self {
            radius_m: cfg.too_close_factor * cfg.robot_radius_m,
            body_m: cfg.robot_radius_m + BODY_MARGIN_FRACTION * cfg.clearance_margin_m,
            since_us: now_us.saturating_sub(FRESH_SWEEPS * cfg.period_us() * groups as u64),
        }
    }

    /// Whether an echo of `scan` in the zone is in the way of the robot at `pose` about to
    /// drive the path `ahead` (its points in order; those within 2 · `radius_m` count):
    /// straight ahead within `body_m` of the centre, or within `body_m` of that path.
    fn threat<const N: usize>(&self, scan: &Scan<N>, pose: Pose, ahead: &[Vec2]) -> bool {
        let (radius_m, body_m) = (self.radius_m, self.body_m);
        let fwd = unit(pose.heading_rad);
        let at = pose.position;
        let near = |p: Vec2| distance(p, at) <= 2.0 * radius_m;
        let half = scan.half_beam_rad();
        for k in 0..scan.len() {
            let Some(s) = scan.sample(k) else { continue };
            if s.time_us < self.since_us {
                continue;
            }
            let (Some(r), Some(o), Some(axis)) =
                (s.reading.range_m(), scan.origin(k), scan.axis_rad(k))
            else {
                continue;
            };
            for off in [-half, 0.0, half] {
                let e = o + unit(axis + off) * r;
                let d = e - at;
                if d.dot(&d) >= radius_m * radius_m {
                    continue;
                }
                // Straight ahead of the robot: in the way even before the path bends.
                let mut hit = d.dot(&fwd) > 0.0 && distance(e, at) < body_m;
                // Anywhere near: in the way if the path about to be driven passes it closer
                // than the body (the robot's own position excluded, so an obstacle beside a
                // path leading away does not freeze it).
                let mut prev: Option<Vec2> = None;
                for &q in ahead.iter().take_while(|q| near(**q)) {
                    if hit {
                        break;
                    }
                    hit = match prev {
                        Some(p) => point_segment_distance(e, p, q) < body_m,
                        None => distance(e, q) < body_m,
                    };
                    prev = Some(q);
                }
                if hit {
                    return true;
                }
            }
        }
        false
    }
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// Step 3's note: while following a segment forward, stops the motors at once if an
    /// echo is too close in the way; the loop then plans again from here.
    ///
    /// # Errors
    /// [`Error::Drive`] if the motors fault while stopping.
    pub(super) fn guard<R: Ranger, D: Drive, P>(
        &mut self,
        now_us: u64,
        pose: Pose,
        hw: &mut Hardware<R, D, P>,
        report: &mut StepReport,
    ) -> Result<(), Error> {
        if self.mode != Mode::Follow || !self.moving_forward() {
            return Ok(());
        }
        let zone = Zone::of(&self.cfg, now_us, hw.ranger.groups().max(1));
        let ahead =
            self.view.as_ref().and_then(|v| v.points.get(self.follow.index()..)).unwrap_or(&[]);
        if !zone.threat(&self.scan, pose, ahead) {
            return Ok(());
        }
        log::warn!(
            "too close at ({:.2}, {:.2}): stop, q_p = here, sense again",
            pose.position.x,
            pose.position.y
        );
        self.wheels = (0.0, 0.0);
        self.drive_result(hw.drive.stop())?;
        self.stats.too_close_stops = self.stats.too_close_stops.saturating_add(1);
        // That segment led into something: its q_p is not to be tried again soon.
        if let Some(v) = self.view.as_ref() {
            self.planner.penalise(v.target, &self.cfg);
        }
        self.after_too_close = true;
        self.guidance.last_stop = Some(pose.position);
        self.mode = Mode::Plan;
        report.event = Event::TooClose;
        Ok(())
    }

    /// Whether the wheels are commanded forward (the stop watches only then).
    fn moving_forward(&self) -> bool {
        0.5 * (self.wheels.0 + self.wheels.1) > MOVING_MPS
    }

    /// Inflation the plan after a stop adds on top of δ + margin, metres: up to the
    /// too-close distance, and half a cell; 0 for any other plan.
    pub(super) fn extra_inflation_m(&self) -> f32 {
        if !self.after_too_close {
            return 0.0;
        }
        (self.cfg.too_close_factor * self.cfg.robot_radius_m - self.cfg.inflation_m()).max(0.0)
            + 0.5 * self.cfg.cell_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    extern crate std;
    use crate::testkit::{Seg, boxed, hardware, in_room, scan_of, seg_distance};

    #[test]
    fn threat_follows_the_path_to_be_driven() {
        let cfg = Config::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        // A post 0.28 m ahead and 0.1 m to the left.
        let post = boxed(Vec2::new(0.28, 0.05), Vec2::new(0.4, 0.15));
        let scan = scan_of(&cfg, pose, &post);
        let zone = Zone { radius_m: 0.3, body_m: 0.22, since_us: 0 };
        let straight: std::vec::Vec<Vec2> =
            (1..10).map(|i| Vec2::new(0.05 * i as f32, 0.0)).collect();
        assert!(zone.threat(&scan, pose, &straight), "straight on runs into it");
        let away: std::vec::Vec<Vec2> =
            (1..10).map(|i| Vec2::new(0.03 * i as f32, -0.05 * i as f32)).collect();
        assert!(!zone.threat(&scan, pose, &away), "curving away passes it");
        // Stale readings do not count.
        let later = Zone { since_us: 1, ..zone };
        assert!(!later.threat(&scan, pose, &straight));
    }

    #[test]
    fn too_close_stop_fires_below_1_5_delta() {
        // Drive straight at a wall the plan does not know about: appear it after planning.
        let cfg = Config::default();
        let (mut lp, world) =
            in_room(cfg, (10.0, 10.0), Pose::new(1.0, 5.0, 0.0), Vec2::new(8.0, 5.0));
        let period = cfg.period_us();
        let mut hw = hardware(&world);
        let mut fired = false;
        for i in 0..600u64 {
            if lp.mode == Mode::Follow && world.borrow().walls.len() == 4 {
                // A wall just ahead of the robot, now that it is moving.
                let p = world.borrow().pose.position;
                world
                    .borrow_mut()
                    .walls
                    .push(Seg(p + Vec2::new(0.6, -1.0), p + Vec2::new(0.6, 1.0)));
            }
            let r = lp.step(i * period, &mut hw).unwrap();
            if r.event == Event::TooClose {
                fired = true;
                let w = world.borrow();
                let wall = w.walls.last().unwrap();
                let d = seg_distance(w.pose.position, wall);
                assert!(d < 1.5 * cfg.robot_radius_m + 0.05, "fired at {d} m");
                assert_eq!(w.wheels, (0.0, 0.0), "motors stopped at once");
                break;
            }
            world.borrow_mut().advance(cfg.period_s());
        }
        assert!(fired);
        assert_eq!(world.borrow().collisions, 0);
        // The next plan (set up in the same cycle, or still to come) keeps the distance.
        assert!(lp.after_too_close || lp.last_plan().is_some_and(|v| v.after_too_close));
    }

    #[test]
    fn the_plan_after_a_stop_keeps_the_too_close_distance() {
        let cfg = Config::default();
        let mut lp = ControlLoop::<64, 64>::new(cfg, Vec2::new(8.0, 5.0)).unwrap();
        assert_eq!(lp.extra_inflation_m(), 0.0);
        lp.after_too_close = true;
        let extra = lp.extra_inflation_m();
        let kept = cfg.inflation_m() + extra;
        assert!(kept >= cfg.too_close_factor * cfg.robot_radius_m, "{kept}");
    }
}
