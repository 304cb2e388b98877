//! What a run has learned, kept across a restart: the best stored path (Eq. 4) and the
//! occupancy memory, given out after a run and taken back before the next one's first step.
//!
//! Where it sits in DESIGN.md's flow: beside the attempts (`mod.rs`). A board keeps it in
//! flash or on a card, the simulator in a file (`ehpf-sim run --save-learned` /
//! `--load-learned`); either way the loop starts its first attempt as an improved one (§2.3,
//! and through the memory when guided), as if the earlier run's best attempt had just ended.
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; bad input is an error and changes nothing.

use super::{ControlLoop, Status};
use crate::error::Error;
use crate::grid::GridError;
use crate::memory::{MAX_PATH_POINTS, PathPoint};
use crate::occupancy::Occupancy;

/// What a run learned: its shortest attempt that reached and the occupancy memory.
#[derive(Clone, Copy, Debug)]
pub struct Learned<'a> {
    /// The best attempt's stored path, start to goal.
    pub path: &'a [PathPoint],
    /// The occupancy memory at the end of the run.
    pub occupancy: &'a Occupancy,
}

impl<const W: usize, const H: usize> ControlLoop<W, H> {
    /// What this run has learned; `None` before an attempt reached the goal.
    pub fn learned(&self) -> Option<Learned<'_>> {
        let best = self.memory.best_attempt()?;
        let path = self.memory.attempt(best)?;
        Some(Learned { path, occupancy: &self.guidance.occupancy })
    }

    /// Starts from what an earlier run learned, before the first attempt's first step: `path`
    /// becomes an earlier attempt that reached, the memory is put back (`memory_bytes` as
    /// [`Occupancy::as_bytes`] gave them, cell (0, 0) at world-lattice index `origin`), and
    /// the attempt begins again at `now_us` as an improved one.
    ///
    /// # Errors
    /// [`Error::Busy`] once the loop has stepped or run more than one attempt;
    /// [`Error::Grid`] for a path point that is not finite, a memory cell size other than
    /// the configuration's `memory_cell_m`, or bytes of the wrong length;
    /// [`Error::PathFull`] for a path longer than the path memory holds. On error the loop is
    /// unchanged.
    pub fn adopt_learned(
        &mut self,
        path: &[PathPoint],
        memory_cell_m: f32,
        origin: (i32, i32),
        memory_bytes: &[u8],
        now_us: u64,
    ) -> Result<(), Error> {
        let fresh = self.status == Status::Running
            && self.stats.cycles == 0
            && self.memory.attempts() == 1
            && self.memory.current().is_empty();
        if !fresh {
            return Err(Error::Busy);
        }
        let finite = |p: &PathPoint| {
            p.position.x.is_finite() && p.position.y.is_finite() && p.clearance_m.is_finite()
        };
        if path.len() < 2 || !path.iter().all(finite) {
            return Err(Error::Grid(GridError::OutOfGrid));
        }
        if memory_cell_m.to_bits() != self.cfg.memory_cell_m.to_bits()
            || memory_bytes.len() != Occupancy::BYTES
        {
            return Err(Error::Grid(GridError::BadCellSize));
        }
        if path.len() > MAX_PATH_POINTS {
            return Err(Error::PathFull(crate::memory::AttemptsFull));
        }
        self.guidance.occupancy.restore(memory_cell_m, origin, memory_bytes)?;
        self.guidance.anchored = true;
        self.memory.clear();
        self.memory.begin_attempt()?;
        for &p in path {
            // Fits: at most MAX_PATH_POINTS into an empty memory.
            let _ = self.memory.push(p);
        }
        self.memory.end_attempt(true);
        self.status = Status::Reached;
        self.begin_attempt(now_us)
    }
}

#[cfg(test)]
mod tests {
    extern crate std;
    use std::vec;
    use std::vec::Vec;

    use crate::config::Config;
    use crate::control::Status;
    use crate::error::Error;
    use crate::memory::PathPoint;
    use crate::occupancy::Occupancy;
    use crate::testkit::{in_paper_world, run};

    #[test]
    fn a_run_started_from_what_another_learned_is_no_longer_than_its_best() {
        let cfg = Config::default();
        let (mut first, world) = in_paper_world(cfg);
        let r = run(&mut first, &world, 0, 3000);
        assert_eq!(r.status, Status::Reached);
        let learned = first.learned().expect("a reached attempt is learned");
        let path: Vec<PathPoint> = learned.path.to_vec();
        let bytes = learned.occupancy.as_bytes().to_vec();
        let origin = learned.occupancy.origin_index();
        let cell_m = learned.occupancy.cell_m();
        assert!(learned.occupancy.census().2 > 0, "the memory holds obstacles");

        let (mut second, world) = in_paper_world(cfg);
        second.adopt_learned(&path, cell_m, origin, &bytes, 0).unwrap();
        assert_eq!(second.memory().attempts(), 2);
        assert_eq!(second.occupancy().as_bytes(), &bytes[..]);
        let again = run(&mut second, &world, 0, 3000);
        assert_eq!(again.status, Status::Reached);
        assert_eq!(again.collisions, 0);
        assert!(again.path_m <= r.path_m * 1.02, "{} m after {} m", again.path_m, r.path_m);
    }

    #[test]
    fn bad_learned_state_is_refused_and_changes_nothing() {
        let cfg = Config::default();
        let (mut lp, world) = in_paper_world(cfg);
        let bytes = Occupancy::new().as_bytes().to_vec();
        let p =
            |x: f32| PathPoint { position: crate::geometry::Vec2::new(x, 1.0), clearance_m: 0.5 };
        let path = [p(1.0), p(2.0)];
        let m = cfg.memory_cell_m;
        let nan = [p(1.0), p(f32::NAN)];
        assert!(matches!(lp.adopt_learned(&nan, m, (0, 0), &bytes, 0), Err(Error::Grid(_))));
        assert!(matches!(lp.adopt_learned(&path, 2.0 * m, (0, 0), &bytes, 0), Err(Error::Grid(_))));
        assert!(matches!(lp.adopt_learned(&path, m, (0, 0), &bytes[1..], 0), Err(Error::Grid(_))));
        assert!(matches!(lp.adopt_learned(&path[..1], m, (0, 0), &bytes, 0), Err(Error::Grid(_))));
        let long = vec![p(1.0); crate::memory::MAX_PATH_POINTS + 1];
        assert!(matches!(lp.adopt_learned(&long, m, (0, 0), &bytes, 0), Err(Error::PathFull(_))));
        assert_eq!(lp.memory().attempts(), 1, "a refusal changed the loop");
        // Once stepped, too late.
        run(&mut lp, &world, 0, 1);
        assert_eq!(lp.adopt_learned(&path, m, (0, 0), &bytes, 0), Err(Error::Busy));
    }
}
