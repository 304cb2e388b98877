//! D* Lite in unknown terrain: the sensor-based baseline a roboticist would pick.
//!
//! Where it sits: beside the closed loop, on the host only, like [`crate::baseline`]; `ehpf-sim
//! bench maps` runs it on every pair next to EHPF and measures its path with
//! [`BaselineRun::report`], exactly as the other baselines. Unlike those it does NOT know the
//! map: it senses it as it drives, with the same range as the robot's sonar.
//!
//! Reference: S. Koenig and M. Likhachev, "D* Lite", AAAI 2002 (the version of its Fig. 3,
//! with the right-hand sides recomputed from the successors).
//!
//! - **Graph.** The cells of the δ-inflated [`Raster`] (a cell is blocked when a disk of
//!   radius δ at its centre touches an obstacle), 8-connected, a step costing its length in
//!   integer units (1000 straight, 1414 diagonal: exact sums, so equal keys compare equal), a
//!   diagonal step only when both side cells are passable (no corner cutting, as Theta* in
//!   [`crate::baseline::theta_star`]). Cells the robot has not seen
//!   blocked are assumed free (optimistic); the start and goal cells always count as free.
//! - **Sensing.** From the centre of its cell the robot casts [`DStarConfig::rays`] rays,
//!   evenly spaced, through the real world out to [`DStarConfig::sensor_range_m`] beyond a
//!   ring of radius δ (where the sonar sits); each ray stops at the first obstacle, and every
//!   cell within δ of that echo is learnt blocked — the echo inflated by the robot's radius,
//!   as a costmap inflates its obstacles. (Marking only the one inflated cell a ray reaches
//!   first leaves holes where a wall is seen at a grazing angle, and the robot then probes
//!   them one by one.) Only cells the true raster blocks are learnt, so what the robot knows
//!   is always true; a neighbour it would step into unsensed would be learnt as a bump
//!   instead (counted in the note; the tests check it never enters a blocked cell).
//! - **Search from the goal.** g and rhs are costs-to-goal; the heuristic is the octile
//!   distance to the robot's cell, so moves of the robot do not restart the search, only
//!   raise the key modifier `k_m` by the heuristic distance moved.
//! - **Every move** (the trap of `shared/notes/occupancy-memory.md`): `k_m` is updated, the
//!   cells around any newly sensed blocked cell are re-costed, and ComputeShortestPath runs —
//!   even when the scan changed nothing — so the robot's own cell is always consistent before
//!   it picks its next one. Updating only when a scan changed something lets the robot step
//!   into a cell left inconsistent and oscillate between two cells in a maze.
//! - **Moves.** To the neighbour minimising `c(s, s') + g(s')` (ties to the one nearer the
//!   goal); the path is the start, the centres of the cells entered, and the goal.
//! - **Ends.** `reached` in the goal's cell; `unreachable` when `g` of the robot's cell is
//!   infinite (no path even through unknown cells, proven on what was sensed); `timeout` after
//!   [`DStarConfig::max_moves`] moves or [`DStarConfig::max_expansions`] expansions.
//!
//! Every loop is bounded: each ray by its range, each ComputeShortestPath and the whole run by
//! the expansion budget, the run by the move budget.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use firmware::Vec2;

use crate::baseline::{BaselineRun, Raster};
use crate::report::Outcome;
use crate::world::World;

/// Name of the baseline in reports.
pub const NAME: &str = "dstar_lite";

/// Parameters of the D* Lite baseline, with documented defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DStarConfig {
    /// Robot radius δ, metres: the inflation of the raster and of every echo.
    pub radius_m: f32,
    /// Range of the sensing rays from a ring of radius δ, metres (the sonar's ε).
    pub sensor_range_m: f32,
    /// Rays per scan, evenly spaced over the full circle.
    pub rays: u32,
    /// Most moves (one cell each) before the run ends `timeout`.
    pub max_moves: u64,
    /// Most vertex expansions over the whole run before it ends `timeout`.
    pub max_expansions: u64,
}

impl Default for DStarConfig {
    /// δ = 0.2 m, 3 m, 720 rays (0.5° apart), a million moves, a billion expansions: bounds no
    /// pair of the map benchmark comes near (a million moves of 0.05 m are 50 km).
    fn default() -> Self {
        Self {
            radius_m: 0.2,
            sensor_range_m: 3.0,
            rays: 720,
            max_moves: 1_000_000,
            max_expansions: 1_000_000_000,
        }
    }
}

/// The run of D* Lite from `start` to `goal` in `world`, planning on `truth` (the world's
/// raster inflated by [`DStarConfig::radius_m`], e.g. [`Raster::of_world`]) of which it knows
/// only what it has sensed, as a [`BaselineRun`] named [`NAME`]; `steps` counts vertex
/// expansions.
pub fn dstar_lite(
    world: &World<'_>,
    truth: &Raster,
    start: Vec2,
    goal: Vec2,
    cfg: &DStarConfig,
) -> BaselineRun {
    let (w, h) = truth.size();
    let inside = |c: (i64, i64)| c.0 >= 0 && c.1 >= 0 && c.0 < w as i64 && c.1 < h as i64;
    let (s_cell, g_cell) = (truth.cell_of(start), truth.cell_of(goal));
    if !inside(s_cell) || !inside(g_cell) {
        return BaselineRun {
            name: NAME,
            outcome: Outcome::Unreachable,
            path: vec![start],
            steps: 0,
            sweeps: 0,
            note: "start or goal outside the world".to_string(),
        };
    }
    let mut d = DStarLite::new(world, truth, s_cell, g_cell, cfg);
    let mut path = vec![start];
    let outcome = d.drive(&mut path);
    if outcome == Outcome::Reached {
        path.push(goal);
    }
    let note = format!(
        "{} after {} moves; {} expansions, {} scans, {} blocked cells sensed of {} in the \
         {w}x{h} raster at {:.3} m{}",
        outcome.as_str(),
        d.moves,
        d.expansions,
        d.scans,
        d.learned,
        d.truth_blocked(),
        truth.cell_m(),
        if d.bumps > 0 {
            format!("; {} bumps into unsensed blocked cells", d.bumps)
        } else {
            String::new()
        },
    );
    BaselineRun { name: NAME, outcome, path, steps: d.expansions, sweeps: 0, note }
}

/// Cost of a straight step, in the integer cost unit (one cell = 1000).
const STRAIGHT: u64 = 1000;
/// Cost of a diagonal step: √2 rounded down to the unit, so the octile heuristic computed with
/// the same two numbers is exactly a path cost, hence consistent.
const DIAGONAL: u64 = 1414;
/// An infinite cost (sums saturate at it).
const INF: u64 = u64::MAX;

/// A D* Lite priority: `[min(g, rhs) + h(s_start, s) + k_m; min(g, rhs)]`, compared
/// lexicographically. Costs are integers: with floating-point costs the many equal keys of a
/// grid differ in their last bit, the search stops one vertex early, and the robot follows g
/// values that are too low — into a dead end, over and over.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Key(u64, u64);

/// An entry of the open list; stale when its version is not the cell's current one (lazy
/// deletion keeps the heap a plain binary heap).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Entry {
    key: Key,
    cell: usize,
    version: u32,
}

impl Eq for Entry {}

impl Ord for Entry {
    fn cmp(&self, other: &Self) -> Ordering {
        // Min-heap on the key, then on the cell index for a deterministic order.
        other.key.cmp(&self.key).then_with(|| other.cell.cmp(&self.cell))
    }
}

impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

const NEIGHBOURS8: [(i64, i64); 8] =
    [(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)];

/// The search state over the raster.
struct DStarLite<'r> {
    world: &'r World<'r>,
    truth: &'r Raster,
    cfg: DStarConfig,
    w: usize,
    h: usize,
    /// Metres per cell.
    cell: f64,
    /// Cells sensed blocked.
    known: Vec<bool>,
    /// Cost to the goal (integer units, [`INF`] unknown).
    g: Vec<u64>,
    /// One-step lookahead of g.
    rhs: Vec<u64>,
    /// Current version of each cell's open-list entry; `open[i]` whether it is in the list.
    version: Vec<u32>,
    open: Vec<bool>,
    heap: BinaryHeap<Entry>,
    k_m: u64,
    /// The robot's cell (s_start of the paper) and the cell k_m was last updated at.
    s_start: usize,
    s_last: usize,
    s_goal: usize,
    /// The start cell of the run, which counts as free (as in Theta*) even if it touches the
    /// inflation.
    first_cell: usize,
    moves: u64,
    expansions: u64,
    scans: u64,
    learned: u64,
    bumps: u64,
}

impl<'r> DStarLite<'r> {
    /// Initialize() of the paper: all g = rhs = ∞, rhs(goal) = 0, the goal in the open list.
    fn new(
        world: &'r World<'r>,
        truth: &'r Raster,
        s: (i64, i64),
        g: (i64, i64),
        cfg: &DStarConfig,
    ) -> Self {
        let (w, h) = truth.size();
        let n = w * h;
        let idx = |c: (i64, i64)| c.1 as usize * w + c.0 as usize;
        let mut d = Self {
            world,
            truth,
            cfg: *cfg,
            w,
            h,
            cell: truth.cell_m(),
            known: vec![false; n],
            g: vec![INF; n],
            rhs: vec![INF; n],
            version: vec![0; n],
            open: vec![false; n],
            heap: BinaryHeap::new(),
            k_m: 0,
            s_start: idx(s),
            s_last: idx(s),
            s_goal: idx(g),
            first_cell: idx(s),
            moves: 0,
            expansions: 0,
            scans: 0,
            learned: 0,
            bumps: 0,
        };
        d.rhs[d.s_goal] = 0;
        let key = d.key(d.s_goal);
        d.push(d.s_goal, key);
        d
    }

    fn col_row(&self, i: usize) -> (i64, i64) {
        ((i % self.w) as i64, (i / self.w) as i64)
    }

    fn index(&self, col: i64, row: i64) -> Option<usize> {
        (col >= 0 && row >= 0 && col < self.w as i64 && row < self.h as i64)
            .then(|| row as usize * self.w + col as usize)
    }

    /// Whether the robot believes `i` passable (not sensed blocked).
    fn passable(&self, i: usize) -> bool {
        !self.known[i]
    }

    /// Octile distance between two cells in cost units: the cost of a free path, so
    /// consistent with the step costs.
    fn heuristic(&self, a: usize, b: usize) -> u64 {
        let ((ac, ar), (bc, br)) = (self.col_row(a), self.col_row(b));
        let (dx, dy) = (ac.abs_diff(bc), ar.abs_diff(br));
        (dx.max(dy) - dx.min(dy)) * STRAIGHT + dx.min(dy) * DIAGONAL
    }

    /// CalculateKey(s).
    fn key(&self, i: usize) -> Key {
        let m = self.g[i].min(self.rhs[i]);
        Key(m.saturating_add(self.heuristic(self.s_start, i)).saturating_add(self.k_m), m)
    }

    /// The neighbours of `i` with the cost of the step to each (∞ when the robot believes the
    /// step blocked: either end sensed blocked, or a diagonal past a sensed blocked side cell).
    fn steps(&self, i: usize) -> impl Iterator<Item = (usize, u64)> + '_ {
        let (c, r) = self.col_row(i);
        NEIGHBOURS8.iter().filter_map(move |&(dx, dy)| {
            let j = self.index(c + dx, r + dy)?;
            let diagonal = dx != 0 && dy != 0;
            let blocked = !self.passable(i)
                || !self.passable(j)
                || (diagonal
                    && (self.index(c + dx, r).is_none_or(|k| !self.passable(k))
                        || self.index(c, r + dy).is_none_or(|k| !self.passable(k))));
            let cost = if blocked {
                INF
            } else if diagonal {
                DIAGONAL
            } else {
                STRAIGHT
            };
            Some((j, cost))
        })
    }

    /// rhs(u) = min over successors s' of c(u, s') + g(s') (0 at the goal).
    fn recompute_rhs(&mut self, u: usize) {
        if u == self.s_goal {
            return;
        }
        let best = self.steps(u).map(|(j, c)| c.saturating_add(self.g[j])).min().unwrap_or(INF);
        self.rhs[u] = best;
    }

    fn push(&mut self, i: usize, key: Key) {
        self.version[i] = self.version[i].wrapping_add(1);
        self.open[i] = true;
        self.heap.push(Entry { key, cell: i, version: self.version[i] });
    }

    fn remove(&mut self, i: usize) {
        self.version[i] = self.version[i].wrapping_add(1);
        self.open[i] = false;
    }

    /// The open list's top entry, dropping stale ones.
    fn top(&mut self) -> Option<Entry> {
        while let Some(&e) = self.heap.peek() {
            if self.open[e.cell] && self.version[e.cell] == e.version {
                return Some(e);
            }
            self.heap.pop();
        }
        None
    }

    /// UpdateVertex(u): in the open list with its key exactly while inconsistent.
    fn update_vertex(&mut self, u: usize) {
        if self.g[u] != self.rhs[u] {
            let key = self.key(u);
            self.push(u, key);
        } else if self.open[u] {
            self.remove(u);
        }
    }

    /// ComputeShortestPath(): expands until the robot's cell is consistent and no open vertex
    /// has a smaller key. Returns false when the expansion budget ran out.
    fn compute_shortest_path(&mut self) -> bool {
        loop {
            let start_key = self.key(self.s_start);
            let top = self.top();
            let behind = top.is_some_and(|e| e.key < start_key);
            if !behind && self.rhs[self.s_start] == self.g[self.s_start] {
                return true;
            }
            let Some(e) = top else {
                // Nothing left to expand: the robot's cell keeps the value it has.
                return true;
            };
            if self.expansions >= self.cfg.max_expansions {
                return false;
            }
            self.expansions += 1;
            let u = e.cell;
            let k_new = self.key(u);
            if e.key < k_new {
                self.push(u, k_new);
            } else if self.g[u] > self.rhs[u] {
                // Overconsistent: settle g and tell the predecessors.
                self.g[u] = self.rhs[u];
                self.remove(u);
                self.neighbours_changed(u);
            } else {
                // Underconsistent: raise g to ∞ and re-evaluate u and its predecessors.
                self.g[u] = INF;
                self.recompute_rhs(u);
                self.update_vertex(u);
                self.neighbours_changed(u);
            }
        }
    }

    /// Re-evaluates every neighbour of `u` after g(u) changed (costs are symmetric, so
    /// predecessors are the neighbours).
    fn neighbours_changed(&mut self, u: usize) {
        let (c, r) = self.col_row(u);
        for (dx, dy) in NEIGHBOURS8 {
            if let Some(j) = self.index(c + dx, r + dy) {
                self.recompute_rhs(j);
                self.update_vertex(j);
            }
        }
    }

    /// A cell sensed blocked: its edges, and the diagonals it was the side cell of, become ∞.
    fn learn_blocked(&mut self, i: usize) {
        if self.known[i] || i == self.s_goal || i == self.first_cell {
            return;
        }
        self.known[i] = true;
        self.learned += 1;
        self.recompute_rhs(i);
        self.update_vertex(i);
        self.neighbours_changed(i);
    }

    /// Whether the true raster blocks `i` (the start and goal cells never do).
    fn truly_blocked(&self, i: usize) -> bool {
        let (c, r) = self.col_row(i);
        i != self.s_goal && i != self.first_cell && self.truth.is_blocked(c, r)
    }

    /// Blocked cells of the true raster, for the note.
    fn truth_blocked(&self) -> u64 {
        (0..self.w * self.h).filter(|&i| self.truly_blocked(i)).count() as u64
    }

    /// One scan from the centre of the robot's cell: every ray through the real world to its
    /// first obstacle within range, and every cell of the true raster within δ of that echo
    /// learnt blocked (the echo inflated by the robot's radius, as a costmap does).
    fn sense(&mut self) {
        self.scans += 1;
        let range = self.cfg.sensor_range_m + self.cfg.radius_m;
        let (c, r) = self.col_row(self.s_start);
        let origin = self.truth.centre(c as usize, r as usize);
        let rays = self.cfg.rays.max(1);
        for k in 0..rays {
            let angle = core::f32::consts::TAU * k as f32 / rays as f32;
            if let Some(t) = self.world.ray_cast(origin, angle, range) {
                let echo = origin + Vec2::new(libm::cosf(angle), libm::sinf(angle)) * t;
                self.learn_around(echo);
            }
        }
    }

    /// Learns every cell whose centre lies within δ of `echo` and that the true raster blocks
    /// (so what is learnt is always true: the raster blocks exactly the cells whose δ-disk
    /// touches an obstacle).
    fn learn_around(&mut self, echo: Vec2) {
        let reach = f64::from(self.cfg.radius_m);
        let (c, r) = self.truth.cell_of(echo);
        let k = (reach / self.cell).ceil() as i64 + 1;
        for row in (r - k)..=(r + k) {
            for col in (c - k)..=(c + k) {
                let Some(i) = self.index(col, row) else { continue };
                if self.known[i] || !self.truly_blocked(i) {
                    continue;
                }
                let centre = self.truth.centre(col as usize, row as usize);
                if f64::from((centre - echo).norm()) <= reach + 1e-6 {
                    self.learn_blocked(i);
                }
            }
        }
    }

    /// The neighbour to move to: least `c(s, s') + g(s')`, ties to the one nearer the goal.
    fn next_cell(&self) -> Option<usize> {
        let (gc, gr) = self.col_row(self.s_goal);
        let dist_goal = |j: usize| {
            let (c, r) = self.col_row(j);
            ((c - gc) as f64).hypot((r - gr) as f64)
        };
        let mut best: Option<(u64, f64, usize)> = None;
        for (j, c) in self.steps(self.s_start) {
            let v = c.saturating_add(self.g[j]);
            if v == INF {
                continue;
            }
            let d = dist_goal(j);
            let better = match best {
                None => true,
                Some((bv, bd, _)) => v < bv || (v == bv && d < bd),
            };
            if better {
                best = Some((v, d, j));
            }
        }
        best.map(|(_, _, j)| j)
    }

    /// Main() of the paper: sense, plan, move cell by cell, pushing each cell's centre onto
    /// `path`, until the goal cell, a proof that there is no path, or a budget runs out.
    fn drive(&mut self, path: &mut Vec<Vec2>) -> Outcome {
        self.sense();
        if !self.compute_shortest_path() {
            return Outcome::Timeout;
        }
        loop {
            if let Some(end) = self.step(path) {
                return end;
            }
        }
    }

    /// One pass of Main()'s loop: the end if there is one, else one move (or bump), the scan
    /// from the new cell and the repair.
    fn step(&mut self, path: &mut Vec<Vec2>) -> Option<Outcome> {
        if self.s_start == self.s_goal {
            return Some(Outcome::Reached);
        }
        if self.rhs[self.s_start] == INF {
            return Some(Outcome::Unreachable);
        }
        if self.moves >= self.cfg.max_moves {
            return Some(Outcome::Timeout);
        }
        let Some(next) = self.next_cell() else {
            return Some(Outcome::Unreachable);
        };
        if self.truly_blocked(next) {
            // A blocked neighbour no echo revealed (a corner between two rays): the robot
            // bumps, learns the cell and replans without entering it.
            self.bumps += 1;
            self.learn_blocked(next);
        } else {
            self.s_start = next;
            self.moves += 1;
            let (c, r) = self.col_row(next);
            path.push(self.truth.centre(c as usize, r as usize));
        }
        // Every move: k_m, the scan's changes, and the repair of the robot's own cell.
        self.k_m = self.k_m.saturating_add(self.heuristic(self.s_last, self.s_start));
        self.s_last = self.s_start;
        self.sense();
        (!self.compute_shortest_path()).then_some(Outcome::Timeout)
    }

    /// Dijkstra from the goal over what the robot knows: the cost D* Lite's g must equal at
    /// the robot's cell after every repair.
    #[cfg(test)]
    fn fresh_cost_to_goal(&self) -> u64 {
        let mut dist = vec![INF; self.w * self.h];
        let mut heap = BinaryHeap::new();
        dist[self.s_goal] = 0;
        heap.push(Entry { key: Key(0, 0), cell: self.s_goal, version: 0 });
        while let Some(e) = heap.pop() {
            if e.key.0 > dist[e.cell] {
                continue;
            }
            if e.cell == self.s_start {
                return e.key.0;
            }
            for (j, c) in self.steps(e.cell) {
                let d = e.key.0.saturating_add(c);
                if d < dist[j] {
                    dist[j] = d;
                    heap.push(Entry { key: Key(d, 0), cell: j, version: 0 });
                }
            }
        }
        INF
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::baseline::theta_star;
    use crate::report::path_length_m;
    use crate::world::{Rect, World};

    const RADIUS_M: f32 = 0.2;
    const RASTER_M: f32 = 0.05;
    const MAPS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/maps");

    fn room() -> World<'static> {
        World::new(Vec2::new(12.0, 12.0)).unwrap_or_else(|e| panic!("{e}"))
    }

    fn with_rects(rects: &[Rect]) -> World<'static> {
        let mut w = room();
        for r in rects {
            w.add_rect(*r).unwrap_or_else(|e| panic!("{e}"));
        }
        w
    }

    fn rect(x: f32, y: f32, length_m: f32, width_m: f32, heading_rad: f32) -> Rect {
        Rect { corner: Vec2::new(x, y), length_m, width_m, heading_rad }
    }

    /// Every point the robot stopped at (the cells it entered) is free in the true raster,
    /// and it never had to bump into a cell it had not sensed.
    fn assert_never_enters_blocked(raster: &Raster, run: &BaselineRun) {
        let inner = &run.path[1..run.path.len().saturating_sub(1)];
        for p in inner {
            let (c, r) = raster.cell_of(*p);
            assert!(!raster.is_blocked(c, r), "entered blocked cell ({c}, {r}) at {p:?}");
        }
        assert!(!run.note.contains("bump"), "{}", run.note);
    }

    /// Most times any cell of the path was entered.
    fn most_visits(raster: &Raster, run: &BaselineRun) -> usize {
        let mut seen = std::collections::HashMap::new();
        for p in &run.path {
            *seen.entry(raster.cell_of(*p)).or_insert(0usize) += 1;
        }
        seen.values().copied().max().unwrap_or(0)
    }

    #[test]
    fn open_room_is_a_straight_line() {
        let world = room();
        let raster = Raster::of_world(&world, RADIUS_M, RASTER_M);
        let (s, g) = (Vec2::new(1.0, 6.0), Vec2::new(11.0, 6.0));
        let run = dstar_lite(&world, &raster, s, g, &DStarConfig::default());
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        let len = path_length_m(&run.path);
        assert!((len - 10.0).abs() < 0.1, "{len}");
        assert!(run.path.iter().all(|p| (p.y - 6.0).abs() < 0.05), "{:?}", run.path);
        assert_never_enters_blocked(&raster, &run);
        // A diagonal is a diagonal too.
        let run = dstar_lite(&world, &raster, s, Vec2::new(6.0, 11.0), &DStarConfig::default());
        let len = path_length_m(&run.path);
        assert!((len - 50f64.sqrt()).abs() < 0.1, "{len}");
    }

    #[test]
    fn g_at_the_robot_is_the_true_cost_on_what_it_knows_after_every_move() {
        // The room map at 0.1 m, where floating-point keys once stopped the repair early.
        let path = std::path::Path::new(MAPS).join("movingai/mapf/room-64-64-8.map");
        let map = crate::map::load_movingai(&path, 1.0).unwrap_or_else(|e| panic!("{e}"));
        let world = World::from_map(map.as_map());
        let raster = Raster::of_world(&world, RADIUS_M, 0.1);
        let (s, g) = (raster.cell_of(Vec2::new(22.5, 56.5)), raster.cell_of(Vec2::new(19.5, 42.5)));
        let mut d = DStarLite::new(&world, &raster, s, g, &DStarConfig::default());
        d.sense();
        assert!(d.compute_shortest_path());
        let mut path = Vec::new();
        for _ in 0..150 {
            assert_eq!(d.g[d.s_start], d.fresh_cost_to_goal(), "after {} moves", d.moves);
            assert_eq!(d.g[d.s_start], d.rhs[d.s_start]);
            if d.step(&mut path).is_some() {
                break;
            }
        }
        assert!(d.moves >= 150, "{}", d.moves);
    }

    #[test]
    fn gets_out_of_a_u_trap_with_the_goal_behind_its_base() {
        // A U open to the west; the robot inside, the goal east of the base.
        let half_pi = core::f32::consts::FRAC_PI_2;
        let world = with_rects(&[
            rect(4.0, 4.0, 4.0, 0.3, 0.0),
            rect(4.0, 7.7, 4.0, 0.3, 0.0),
            rect(7.7, 4.0, 4.0, 0.3, half_pi),
        ]);
        let raster = Raster::of_world(&world, RADIUS_M, RASTER_M);
        let (s, g) = (Vec2::new(6.5, 6.0), Vec2::new(10.5, 6.0));
        let run = dstar_lite(&world, &raster, s, g, &DStarConfig::default());
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        assert_never_enters_blocked(&raster, &run);
        let optimal = path_length_m(&theta_star(&raster, s, g).path);
        let len = path_length_m(&run.path);
        // It drives into the base first (it cannot know), then round an arm.
        assert!(len > optimal && len < 2.0 * optimal, "{len} vs optimal {optimal}");
        let m = run.report(&world, RADIUS_M, 0.5);
        assert_eq!(m.metrics.collisions, 0);
    }

    #[test]
    fn solves_a_maze_without_oscillating() {
        let path = std::path::Path::new(MAPS).join("movingai/mapf/maze-32-32-2.map");
        let map = crate::map::load_movingai(&path, 1.0).unwrap_or_else(|e| panic!("{e}"));
        let world = World::from_map(map.as_map());
        let raster = Raster::of_world(&world, RADIUS_M, RASTER_M);
        // The first problem of maze-32-32-2-random-1.scen: (15, 2) → (1, 27), 64.31 cells.
        let cell = |x: f32, y: f32| Vec2::new(x + 0.5, 32.0 - y - 0.5);
        let (s, g) = (cell(15.0, 2.0), cell(1.0, 27.0));
        let run = dstar_lite(&world, &raster, s, g, &DStarConfig::default());
        assert_eq!(run.outcome, Outcome::Reached, "{}", run.note);
        assert_never_enters_blocked(&raster, &run);
        let optimal = path_length_m(&theta_star(&raster, s, g).path);
        assert!(optimal > 55.0 && optimal < 64.4, "{optimal}");
        let len = path_length_m(&run.path);
        // Exploring dead ends costs, but the walk is bounded: no cell entered over and over.
        assert!(len < 5.0 * optimal, "{len} vs optimal {optimal}; {}", run.note);
        eprintln!("maze: {len:.1} m vs optimal {optimal:.1} m; {}", run.note);
        assert!(most_visits(&raster, &run) <= 4, "{}", most_visits(&raster, &run));
    }

    #[test]
    fn an_enclosed_goal_is_unreachable_in_bounded_work() {
        let (pi, half_pi) = (core::f32::consts::PI, core::f32::consts::FRAC_PI_2);
        let world = with_rects(&[
            rect(1.0, 1.0, 3.0, 0.2, 0.0),
            rect(4.0, 1.0, 3.0, 0.2, half_pi),
            rect(4.0, 4.0, 3.0, 0.2, pi),
            rect(1.0, 4.0, 3.0, 0.2, -half_pi),
        ]);
        let raster = Raster::of_world(&world, RADIUS_M, RASTER_M);
        let cfg = DStarConfig::default();
        let run = dstar_lite(&world, &raster, Vec2::new(8.0, 8.0), Vec2::new(2.5, 2.5), &cfg);
        assert_eq!(run.outcome, Outcome::Unreachable, "{}", run.note);
        assert_never_enters_blocked(&raster, &run);
        // It goes to the box (5 m) and round it (18 m) until every side is seen: tens of metres.
        let len = path_length_m(&run.path);
        assert!(len > 5.0 && len < 60.0, "{len}; {}", run.note);
        let (w, h) = raster.size();
        assert!(run.steps < 20 * (w * h) as u64, "{}", run.note);
    }

    #[test]
    fn budgets_end_the_run_as_timeout() {
        let world = room();
        let raster = Raster::of_world(&world, RADIUS_M, RASTER_M);
        let cfg = DStarConfig { max_moves: 10, ..DStarConfig::default() };
        let run = dstar_lite(&world, &raster, Vec2::new(1.0, 6.0), Vec2::new(11.0, 6.0), &cfg);
        assert_eq!(run.outcome, Outcome::Timeout);
        assert_eq!(run.path.len(), 11);
        let outside = dstar_lite(&world, &raster, Vec2::new(1.0, 6.0), Vec2::new(13.0, 6.0), &cfg);
        assert_eq!(outside.outcome, Outcome::Unreachable);
    }
}
