//! Path memory: the whole path of each attempt (Eq. 4), with the clearance seen at each point.
//!
//! Where it sits in DESIGN.md's flow: the control loop records where the robot went, every
//! `path_spacing_m`, as the segments P_i of Eq. 4 are driven; [`crate::improve`] reads the
//! last attempt back to plan the next one (§2.3: "the agent is programmed to store in memory
//! the whole path, so it learns"). Each point carries the radius of the disk the sonar showed
//! free around it, which is what lets the improvements cut corners only through space known
//! to be free.
//!
//! Capacity is fixed ([`MAX_PATH_POINTS`] points, [`MAX_ATTEMPTS`] attempts); growth is
//! fallible ([`PathMemory::push`] returns the point when full) and
//! [`PathMemory::make_room`] frees space without losing the best attempt that reached or the
//! current attempt's extent: it drops the oldest other finished attempts first, then thins
//! the larger of the best and the current one to every other point. Each attempt keeps the
//! length it was driven, which thinning does not shorten. Nothing here panics or allocates.

use crate::geometry::Vec2;

/// Most path points stored over all attempts.
pub const MAX_PATH_POINTS: usize = 160;

/// Most attempts remembered.
pub const MAX_ATTEMPTS: usize = 8;

/// One stored point of a path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPoint {
    /// Robot position, metres.
    pub position: Vec2,
    /// Radius of the disk around `position` the sonar showed free, metres.
    pub clearance_m: f32,
}

/// One attempt's span in the point buffer.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Span {
    start: u16,
    reached: bool,
    open: bool,
    /// Length of the path as recorded, metres (kept when its points are thinned).
    length_m: f32,
}

/// The paths of the attempts so far, oldest first, in one fixed buffer.
///
/// ```
/// use firmware::memory::{PathMemory, PathPoint, MAX_PATH_POINTS};
/// use firmware::Vec2;
///
/// let mut mem = PathMemory::new();
/// mem.begin_attempt().map_err(|_| "no attempt")?;
/// let p = PathPoint { position: Vec2::new(1.0, 2.0), clearance_m: 0.5 };
/// for _ in 0..MAX_PATH_POINTS {
///     mem.push(p).map_err(|_| "full too early")?;
/// }
/// // Full: the point comes back instead of being dropped silently.
/// assert_eq!(mem.push(p), Err(p));
/// # Ok::<(), &'static str>(())
/// ```
#[derive(Clone, Debug, Default)]
pub struct PathMemory {
    points: heapless::Vec<PathPoint, MAX_PATH_POINTS>,
    spans: heapless::Vec<Span, MAX_ATTEMPTS>,
}

/// Why [`PathMemory::begin_attempt`] failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AttemptsFull;

impl core::fmt::Display for AttemptsFull {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("path memory holds its most attempts")
    }
}

impl core::error::Error for AttemptsFull {}

impl PathMemory {
    /// An empty memory.
    pub const fn new() -> Self {
        Self { points: heapless::Vec::new(), spans: heapless::Vec::new() }
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        self.points.clear();
        self.spans.clear();
    }

    /// Closes any open attempt and opens a new one; returns its index. With
    /// [`MAX_ATTEMPTS`] attempts stored, the oldest but the best one that reached is dropped
    /// first.
    ///
    /// # Errors
    /// [`AttemptsFull`] only if the oldest attempt cannot be dropped (never with
    /// `MAX_ATTEMPTS` ≥ 2).
    pub fn begin_attempt(&mut self) -> Result<usize, AttemptsFull> {
        if let Some(last) = self.spans.last_mut() {
            last.open = false;
        }
        // Every attempt is finished now, the one just closed too.
        let finished = self.spans.len();
        if self.spans.is_full() && !self.spare(finished).is_some_and(|i| self.drop_attempt(i)) {
            return Err(AttemptsFull);
        }
        let start = self.points.len() as u16;
        let span = Span { start, reached: false, open: true, length_m: 0.0 };
        self.spans.push(span).map_err(|_| AttemptsFull)?;
        Ok(self.spans.len() - 1)
    }

    /// Closes the current attempt, noting whether it reached the goal.
    pub fn end_attempt(&mut self, reached: bool) {
        if let Some(last) = self.spans.last_mut() {
            last.reached = reached;
            last.open = false;
        }
    }

    /// Appends a point to the current attempt.
    ///
    /// # Errors
    /// The point back if the buffer is full or no attempt is open.
    pub fn push(&mut self, p: PathPoint) -> Result<(), PathPoint> {
        let Some(span) = self.spans.last_mut().filter(|s| s.open) else { return Err(p) };
        let last = self.points.last().filter(|_| self.points.len() > usize::from(span.start));
        let step = last.map(|q| crate::geometry::distance(q.position, p.position));
        self.points.push(p)?;
        span.length_m += step.unwrap_or(0.0);
        Ok(())
    }

    /// Frees room for more points, never at the cost of the best attempt that reached (it is
    /// what later attempts learn from and fall back on): drops the oldest other finished
    /// attempt if there is one; else thins the larger of the best attempt and the current one
    /// to every other point (keeping its first and last). Returns whether anything was freed.
    pub fn make_room(&mut self) -> bool {
        let before = self.points.len();
        // Bounded by the attempts stored: each pass drops one.
        for _ in 0..MAX_ATTEMPTS {
            let Some(i) = self.spare(self.spans.len().saturating_sub(1)) else { break };
            self.drop_attempt(i);
            if self.points.len() < before {
                return true;
            }
        }
        let current = self.spans.len().saturating_sub(1);
        let size = |i: usize| self.attempt(i).map_or(0, <[PathPoint]>::len);
        match self.best_attempt() {
            Some(best) if best != current && size(best) > size(current) => self.thin(best),
            _ => self.thin(current),
        }
    }

    /// The oldest of the first `finished` attempts that is not the best one that reached.
    fn spare(&self, finished: usize) -> Option<usize> {
        let best = self.best_attempt();
        (0..finished).find(|&i| Some(i) != best)
    }

    /// Thins attempt `i` to every other point, keeping its first and last; whether any point
    /// went.
    fn thin(&mut self, i: usize) -> bool {
        self.keep_points(i, |k, n| n < 3 || k % 2 == 0 || k + 1 == n) > 0
    }

    /// Drops attempt `i` and its points; the later attempts move down one index.
    fn drop_attempt(&mut self, i: usize) -> bool {
        if i >= self.spans.len() {
            return false;
        }
        self.keep_points(i, |_, _| false);
        // Shift the later spans down by one (no `remove`: its bounds check could panic).
        let spans = self.spans.len();
        for k in i + 1..spans {
            if let Some(&next) = self.spans.get(k) {
                if let Some(slot) = self.spans.get_mut(k - 1) {
                    *slot = next;
                }
            }
        }
        self.spans.truncate(spans.saturating_sub(1));
        true
    }

    /// Keeps of attempt `i`'s n points those whose index k in it passes `keep(k, n)`, moving
    /// the later attempts' points down after them; returns how many went.
    fn keep_points(&mut self, i: usize, keep: impl Fn(usize, usize) -> bool) -> usize {
        let Some(start) = self.spans.get(i).map(|s| usize::from(s.start)) else { return 0 };
        let end = self.spans.get(i + 1).map_or(self.points.len(), |s| usize::from(s.start));
        let (len, n) = (self.points.len(), end.saturating_sub(start));
        let mut write = start;
        for read in start..len {
            if read >= end || keep(read - start, n) {
                if let Some(&p) = self.points.get(read) {
                    if let Some(slot) = self.points.get_mut(write) {
                        *slot = p;
                    }
                }
                write += 1;
            }
        }
        let freed = len.saturating_sub(write);
        self.points.truncate(write);
        for s in self.spans.iter_mut().skip(i + 1) {
            s.start = s.start.saturating_sub(freed as u16);
        }
        freed
    }

    /// Attempts stored.
    pub fn attempts(&self) -> usize {
        self.spans.len()
    }

    /// Points of attempt `i` (0 = oldest stored).
    pub fn attempt(&self, i: usize) -> Option<&[PathPoint]> {
        let start = usize::from(self.spans.get(i)?.start);
        let end = self.spans.get(i + 1).map_or(self.points.len(), |s| usize::from(s.start));
        self.points.get(start..end)
    }

    /// Whether attempt `i` reached the goal.
    pub fn reached(&self, i: usize) -> bool {
        self.spans.get(i).is_some_and(|s| s.reached)
    }

    /// Points of the newest attempt (empty if none).
    pub fn current(&self) -> &[PathPoint] {
        self.spans.len().checked_sub(1).and_then(|i| self.attempt(i)).unwrap_or(&[])
    }

    /// Points stored over all attempts.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether no point is stored.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Whether the point buffer is full.
    pub fn is_full(&self) -> bool {
        self.points.is_full()
    }

    /// The shortest attempt that reached the goal, if any.
    pub fn best_attempt(&self) -> Option<usize> {
        (0..self.attempts())
            .filter(|&i| self.reached(i))
            .min_by(|&a, &b| self.path_length_m(a).total_cmp(&self.path_length_m(b)))
    }

    /// Length of attempt `i`'s path as it was recorded, metres (its points may have been
    /// thinned since; 0 for no such attempt).
    pub fn path_length_m(&self, i: usize) -> f32 {
        self.spans.get(i).map_or(0.0, |s| s.length_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(x: f32) -> PathPoint {
        pt_at(x, 0.0)
    }

    fn pt_at(x: f32, y: f32) -> PathPoint {
        PathPoint { position: Vec2::new(x, y), clearance_m: 1.0 }
    }

    #[test]
    fn push_without_attempt_is_refused() {
        let mut m = PathMemory::new();
        assert_eq!(m.push(pt(0.0)), Err(pt(0.0)));
    }

    #[test]
    fn push_returns_err_when_full() {
        let mut m = PathMemory::new();
        m.begin_attempt().unwrap();
        for i in 0..MAX_PATH_POINTS {
            assert!(m.push(pt(i as f32)).is_ok());
        }
        assert!(m.is_full());
        assert_eq!(m.push(pt(-1.0)), Err(pt(-1.0)));
    }

    #[test]
    fn attempts_are_delimited() {
        let mut m = PathMemory::new();
        assert_eq!(m.begin_attempt(), Ok(0));
        m.push(pt(0.0)).unwrap();
        m.push(pt(1.0)).unwrap();
        m.end_attempt(true);
        assert_eq!(m.push(pt(9.0)), Err(pt(9.0)), "a closed attempt takes no points");
        assert_eq!(m.begin_attempt(), Ok(1));
        m.push(pt(5.0)).unwrap();
        assert_eq!(m.attempts(), 2);
        assert_eq!(m.attempt(0).unwrap().len(), 2);
        assert_eq!(m.attempt(1).unwrap(), &[pt(5.0)]);
        assert!(m.reached(0) && !m.reached(1));
        assert!((m.path_length_m(0) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn make_room_keeps_the_best_attempt_and_thins_the_larger_of_it_and_the_current() {
        let mut m = PathMemory::new();
        // A failed attempt, the best one (it reached), and the current one.
        for (len, reached) in [(10, false), (10, true)] {
            m.begin_attempt().unwrap();
            for i in 0..len {
                m.push(pt(i as f32)).unwrap();
            }
            m.end_attempt(reached);
        }
        m.begin_attempt().unwrap();
        for i in 0..7 {
            m.push(pt(100.0 + i as f32)).unwrap();
        }
        // The failed attempt goes first.
        assert!(m.make_room());
        assert_eq!((m.attempts(), m.best_attempt(), m.len()), (2, Some(0), 17));
        // Then the best, larger than the current, is thinned (first and last kept) ...
        assert!(m.make_room());
        let xs = |m: &PathMemory, i| -> heapless::Vec<f32, 16> {
            m.attempt(i).unwrap().iter().map(|p| p.position.x).collect()
        };
        assert_eq!(xs(&m, 0).as_slice(), &[0.0, 2.0, 4.0, 6.0, 8.0, 9.0]);
        assert_eq!(m.current().len(), 7);
        // ... and then the current one, now the larger.
        assert!(m.make_room());
        assert_eq!(xs(&m, 1).as_slice(), &[100.0, 102.0, 104.0, 106.0]);
        assert_eq!(xs(&m, 0).len(), 6);
        assert!(m.reached(0) && m.best_attempt() == Some(0));
        assert!(m.push(pt(200.0)).is_ok());
    }

    #[test]
    fn a_thinned_attempt_keeps_the_length_it_was_driven() {
        let mut m = PathMemory::new();
        m.begin_attempt().unwrap();
        // A zigzag: thinning to every other point would straighten it to 4 m.
        for i in 0..9 {
            m.push(pt_at(i as f32 * 0.5, if i % 2 == 1 { 0.5 } else { 0.0 })).unwrap();
        }
        let driven = m.path_length_m(0);
        assert!((driven - 8.0 * libm::sqrtf(0.5)).abs() < 1e-5, "{driven}");
        m.end_attempt(true);
        m.begin_attempt().unwrap();
        m.push(pt(100.0)).unwrap();
        assert!(m.make_room());
        assert_eq!(m.attempt(0).unwrap().len(), 5);
        assert_eq!(m.path_length_m(0), driven);
        assert_eq!(m.path_length_m(7), 0.0);
    }

    #[test]
    fn make_room_goes_on_past_an_attempt_without_points() {
        let mut m = PathMemory::new();
        m.begin_attempt().unwrap();
        m.end_attempt(false);
        m.begin_attempt().unwrap();
        for i in 0..6 {
            m.push(pt(i as f32)).unwrap();
        }
        m.end_attempt(true);
        m.begin_attempt().unwrap();
        m.push(pt(50.0)).unwrap();
        let before = m.len();
        assert!(m.make_room());
        assert!(m.len() < before, "room was made");
        assert_eq!(m.best_attempt(), Some(0));
    }

    #[test]
    fn without_a_best_attempt_make_room_drops_the_oldest_then_thins_the_current() {
        let mut m = PathMemory::new();
        m.begin_attempt().unwrap();
        for i in 0..10 {
            m.push(pt(i as f32)).unwrap();
        }
        m.end_attempt(false);
        m.begin_attempt().unwrap();
        for i in 0..7 {
            m.push(pt(100.0 + i as f32)).unwrap();
        }
        assert!(m.make_room());
        assert_eq!(m.attempts(), 1);
        assert!(m.make_room());
        let xs: heapless::Vec<f32, 8> = m.current().iter().map(|p| p.position.x).collect();
        assert_eq!(xs.as_slice(), &[100.0, 102.0, 104.0, 106.0]);
        // Two points cannot be thinned.
        let mut tiny = PathMemory::new();
        tiny.begin_attempt().unwrap();
        tiny.push(pt(1.0)).unwrap();
        tiny.push(pt(2.0)).unwrap();
        assert!(!tiny.make_room());
    }

    #[test]
    fn with_every_attempt_slot_taken_the_best_attempt_stays() {
        let mut m = PathMemory::new();
        for a in 0..MAX_ATTEMPTS + 3 {
            m.begin_attempt().unwrap();
            m.push(pt(a as f32)).unwrap();
            m.push(pt(a as f32 + 0.5)).unwrap();
            // Only the second attempt reaches.
            m.end_attempt(a == 1);
        }
        assert_eq!(m.attempts(), MAX_ATTEMPTS);
        let best = m.best_attempt().unwrap();
        assert_eq!(m.attempt(best).unwrap().first().unwrap().position.x, 1.0);
    }

    #[test]
    fn oldest_attempt_goes_when_attempts_are_full() {
        let mut m = PathMemory::new();
        for a in 0..MAX_ATTEMPTS + 2 {
            m.begin_attempt().unwrap();
            m.push(pt(a as f32)).unwrap();
        }
        assert_eq!(m.attempts(), MAX_ATTEMPTS);
        assert_eq!(m.attempt(0).unwrap(), &[pt(2.0)]);
    }
}
