//! The optimal-length reference: Theta* (any-angle A*) on the configuration-space raster.
//!
//! Where it sits: inside [`crate::baseline`], on [`Raster`]. A* over the 8 neighbours without
//! corner cutting, with Theta*'s second path: a node takes its parent's parent when that one
//! sees it ([`Raster::line_of_sight`]), so the path bends only at obstacle corners. The start
//! and goal cells count as free even if they touch the inflation (a valid start may lie closer
//! than half a cell to it).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use firmware::Vec2;

use super::{Baseline, BaselineConfig, BaselineRun, NEIGHBOURS8, Raster};
use crate::report::Outcome;
use crate::world::World;

/// The optimal-length reference: Theta* from `start` to `goal` on the world rasterised at
/// `cfg.raster_m` with obstacles inflated by δ (see the module doc). `unreachable` when the
/// goal is not connected to the start.
pub fn shortest_path(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    let raster = Raster::of_world(world, cfg.radius_m, cfg.raster_m);
    theta_star(&raster, start, goal)
}

/// Theta* on `raster`; the start and goal cells count as free even if they touch the
/// inflation.
pub fn theta_star(raster: &Raster, start: Vec2, goal: Vec2) -> BaselineRun {
    let (s_cell, g_cell) = (raster.cell_of(start), raster.cell_of(goal));
    if !raster.contains(s_cell) || !raster.contains(g_cell) {
        return BaselineRun::stopped(
            Baseline::Optimal.name(),
            Outcome::Unreachable,
            start,
            0,
            "start or goal outside the world",
        );
    }
    let mut search = Search::new(raster, (start, s_cell), (goal, g_cell));
    let expanded = search.run();
    let Some(path) = search.path() else {
        return BaselineRun::stopped(
            Baseline::Optimal.name(),
            Outcome::Unreachable,
            start,
            expanded,
            "no collision-free path on the inflated raster",
        );
    };
    let (w, h) = raster.size();
    BaselineRun {
        name: Baseline::Optimal.name(),
        outcome: Outcome::Reached,
        note: format!(
            "Theta* on a {w}x{h} raster at {:.3} m, {:.0}% free after inflation",
            raster.cell_m(),
            100.0 * raster.free_fraction()
        ),
        path,
        steps: expanded,
        sweeps: 0,
    }
}

/// A min-heap entry: (priority, node).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Open(f64, usize);

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then_with(|| other.1.cmp(&self.1))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

/// One Theta* search: costs, parents and the closed set over the raster's cells, indexed
/// row-major.
struct Search<'r> {
    raster: &'r Raster,
    width: usize,
    start: Vec2,
    goal: Vec2,
    /// The start and goal cells, free whatever the raster says.
    allow: [(i64, i64); 2],
    /// Indices of the start and goal cells.
    s: usize,
    g: usize,
    gcost: Vec<f64>,
    parent: Vec<usize>,
    closed: Vec<bool>,
}

impl<'r> Search<'r> {
    /// A search from `start` in cell `s_cell` to `goal` in `g_cell`, both on the raster.
    fn new(
        raster: &'r Raster,
        (start, s_cell): (Vec2, (i64, i64)),
        (goal, g_cell): (Vec2, (i64, i64)),
    ) -> Self {
        let (w, h) = raster.size();
        let idx = |c: (i64, i64)| c.1 as usize * w + c.0 as usize;
        Self {
            raster,
            width: w,
            start,
            goal,
            allow: [s_cell, g_cell],
            s: idx(s_cell),
            g: idx(g_cell),
            gcost: vec![f64::INFINITY; w * h],
            parent: vec![usize::MAX; w * h],
            closed: vec![false; w * h],
        }
    }

    fn index(&self, c: (i64, i64)) -> usize {
        c.1 as usize * self.width + c.0 as usize
    }

    /// Where the path goes through node `i`: the exact start and goal, else the cell centre.
    fn pos(&self, i: usize) -> Vec2 {
        if i == self.s {
            self.start
        } else if i == self.g {
            self.goal
        } else {
            self.raster.centre(i % self.width, i / self.width)
        }
    }

    fn free(&self, c: (i64, i64)) -> bool {
        self.allow.contains(&c) || !self.raster.is_blocked(c.0, c.1)
    }

    /// Expands nodes from the start until the goal is closed or nothing is open; returns the
    /// number of nodes expanded.
    fn run(&mut self) -> u64 {
        self.gcost[self.s] = 0.0;
        self.parent[self.s] = self.s;
        let mut open = BinaryHeap::new();
        open.push(Open(dist(self.start, self.goal), self.s));
        let mut expanded = 0u64;
        while let Some(Open(_, u)) = open.pop() {
            if self.closed[u] {
                continue;
            }
            self.closed[u] = true;
            expanded += 1;
            if u == self.g {
                break;
            }
            self.relax_neighbours(u, &mut open);
        }
        expanded
    }

    /// Offers each free neighbour of `u` a cheaper parent: `u`'s own parent when it sees the
    /// neighbour (Theta*'s path 2), else `u`.
    fn relax_neighbours(&mut self, u: usize, open: &mut BinaryHeap<Open>) {
        let (uc, ur) = ((u % self.width) as i64, (u / self.width) as i64);
        for (dx, dy) in NEIGHBOURS8 {
            let n = (uc + dx, ur + dy);
            if !self.raster.contains(n) || !self.free(n) {
                continue;
            }
            if dx != 0 && dy != 0 && (!self.free((uc + dx, ur)) || !self.free((uc, ur + dy))) {
                continue;
            }
            let v = self.index(n);
            if self.closed[v] {
                continue;
            }
            let pv = self.pos(v);
            let pu = self.parent[u];
            let (cand_parent, cand_g) =
                if pu != u && self.raster.line_of_sight(self.pos(pu), pv, &self.allow) {
                    (pu, self.gcost[pu] + dist(self.pos(pu), pv))
                } else {
                    (u, self.gcost[u] + dist(self.pos(u), pv))
                };
            if cand_g < self.gcost[v] {
                self.gcost[v] = cand_g;
                self.parent[v] = cand_parent;
                open.push(Open(cand_g + dist(pv, self.goal), v));
            }
        }
    }

    /// The path from the start to the goal through the parents, once the goal is closed.
    fn path(&self) -> Option<Vec<Vec2>> {
        if !self.closed[self.g] {
            return None;
        }
        let mut chain = vec![self.g];
        let mut at = self.g;
        while at != self.s && chain.len() <= self.parent.len() {
            at = self.parent[at];
            chain.push(at);
        }
        chain.reverse();
        Some(chain.into_iter().map(|i| self.pos(i)).collect())
    }
}

/// Euclidean distance in f64.
fn dist(a: Vec2, b: Vec2) -> f64 {
    f64::from(a.x - b.x).hypot(f64::from(a.y - b.y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report;
    use crate::world::Rect;

    fn room() -> World<'static> {
        World::new(Vec2::new(12.0, 12.0)).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn shortest_path_in_an_empty_room_is_the_straight_line() {
        let (s, g) = (Vec2::new(1.0, 1.0), Vec2::new(9.0, 7.0));
        let run = shortest_path(&room(), s, g, &BaselineConfig::default());
        assert_eq!(run.outcome, Outcome::Reached);
        let len = report::path_length_m(&run.path);
        assert!((len - 10.0).abs() < 1e-3, "{len}");
    }

    #[test]
    fn shortest_path_goes_round_the_paper_obstacle_near_its_end() {
        let (s, g) = (crate::paper::START.position, crate::paper::GOAL);
        let world = crate::paper::world().unwrap_or_else(|e| panic!("{e}"));
        let run = shortest_path(&world, s, g, &BaselineConfig::default());
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        // Round the west end (4, 7..7.5) inflated by 0.2: via about (3.8, 7.7) and (3.8, 6.8).
        let via = |a: Vec2, b: Vec2, c: Vec2| (a - b).norm() + (b - c).norm();
        let lower = via(s, Vec2::new(3.8, 7.7), g) - 0.05;
        let len = report::path_length_m(&run.path) as f32;
        assert!(len > lower && len < lower + 0.4, "{len} vs {lower}");
    }

    #[test]
    fn enclosed_goal_is_unreachable_for_the_search() {
        let mut w = room();
        for (corner, length, heading) in [
            (Vec2::new(1.0, 1.0), 3.0, 0.0),
            (Vec2::new(4.0, 1.0), 3.0, core::f32::consts::FRAC_PI_2),
            (Vec2::new(4.0, 4.0), 3.0, core::f32::consts::PI),
            (Vec2::new(1.0, 4.0), 3.0, -core::f32::consts::FRAC_PI_2),
        ] {
            w.add_rect(Rect { corner, length_m: length, width_m: 0.2, heading_rad: heading })
                .unwrap_or_else(|e| panic!("{e}"));
        }
        let run =
            shortest_path(&w, Vec2::new(8.0, 8.0), Vec2::new(2.5, 2.5), &BaselineConfig::default());
        assert_eq!(run.outcome, Outcome::Unreachable);
    }
}
