//! The sonar scan (paper Step 1): latest reading per transducer, the flags S_k, and its
//! rasterisation into the local grid Ω_s.
//!
//! Where it sits in DESIGN.md's flow: after the sonar driver (ranges per transducer) and
//! before the planner. [`Scan`] keeps, per transducer, the latest [`Reading`] together with
//! the [`Pose`] it was taken from and its time, so readings gathered over several control
//! cycles (one firing group per cycle) are each drawn from where the robot was when it
//! pinged. [`Scan::flag`] is the paper's S_k: 1 when transducer k has an echo within ε.
//!
//! # The sensing model ([`draw`], then [`finish`])
//!
//! Transducer k sits on the body edge at `heading + k·2π/N` and sees a cone of full angle
//! `beam` (25°). Its first echo at range r says: *nothing* lies in the cone nearer than r
//! (the cone up to r is free), and *something* lies somewhere on the arc at r across the cone.
//! The grid, recentred at q_s, is drawn in this order:
//!
//! 1. every cell is unknown (a Neumann wall: the edge of Ω_s);
//! 2. an obstacle arc across the whole cone at each echo (Γ');
//! 3. the free sector of each cone up to its reading (up to ε for a no-echo: that edge is the
//!    free boundary Γ''), *overriding obstacle arcs of other cones*. It is drawn from the
//!    robot centre, out to the reading plus the mount radius: the cones of one ring then
//!    overlap from the body outward (from the transducers themselves, neighbouring cones
//!    only meet 1.8 m out and leave thin unseen wedges that would cut Ω_s apart). A cone's
//!    free claim is certain, while an arc only says "somewhere on here", so where another
//!    beam saw through a part of an arc, that part is carved away. `Invalid` draws nothing
//!    (stays unknown). Behind each echo within ε a shadow [`SHADOW_M`] deep is an obstacle
//!    too (unknown cells
//!    only): what stands there hides what is behind, and without it the unknown notches
//!    between the arcs of neighbouring cones would look like ways through a solid wall;
//! 4. the robot's own disk is free (it stands there);
//! 5. obstacles are inflated by δ + margin (configuration space; unknown stays unknown);
//!    between 4 and 5 the planner carries its memory of earlier scans over the grid
//!    ([`crate::planner::Masks::remember`]), which is why the model is two functions;
//! 6. the cell under q_s is free (the source must be open).
//!
//! The arc of a far echo is wide (a 25° cone at 1 m spans 0.44 m), so from a distance a
//! passage just wider than 2δ looks closed in configuration space: only the one cone that
//! sees through it certifies free space, and a cone narrower than the robot cannot. The
//! carving in step 3 keeps every part of a passage that *any* beam has seen through; the
//! planner's memory ([`crate::planner::Masks::remember`]) adds what beams saw from earlier
//! poses, so more of it opens as the robot moves or turns; and the planner drives up to such
//! a squeeze, where nearer readings open it (see [`crate::planner`]).
//!
//! Geometry helpers for the rest of the loop: [`Scan::clearance_m`] (the disk known free
//! around a point, stored with the path) and [`Scan::nearest_echo_m`] (the follower slows
//! near obstacles). The too-close stop reads the scan in [`crate::control`].
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates; every loop is bounded by the ring size `N` and the grid
//! operations' own bounds (W·H cells).

use crate::config::{Config, MAX_SONARS};
use crate::drivers::sonar::Reading;
use crate::geometry::{Pose, Vec2, distance, fmax, fmin, unit, wrap_angle};
use crate::grid::{CellKind, LocalGrid};
use crate::sector::{HalfAngle, Sector};

/// One transducer's latest reading and where it was taken.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// What the transducer reported.
    pub reading: Reading,
    /// Robot pose when the transducer fired.
    pub pose: Pose,
    /// Time of the firing, microseconds (the caller's clock).
    pub time_us: u64,
}

/// The ring's latest readings, one [`Sample`] per transducer, and the flags S_k of Step 1.
///
/// ```
/// use firmware::config::Config;
/// use firmware::drivers::sonar::Reading;
/// use firmware::sensing::Scan;
/// use firmware::Pose;
///
/// let mut scan: Scan = Scan::new(&Config::default());
/// assert!(!scan.is_complete());
/// assert!(scan.update(0, Reading::Range(1.0), Pose::new(0.0, 0.0, 0.0), 0));
/// assert!(scan.flag(0)); // an echo within ε
/// // A transducer the ring does not have is refused, not a panic:
/// assert!(!scan.update(99, Reading::NoEcho, Pose::new(0.0, 0.0, 0.0), 0));
/// ```
#[derive(Clone, Debug)]
pub struct Scan<const N: usize = MAX_SONARS> {
    samples: [Option<Sample>; N],
    /// Each sample's axis and origin, worked out once when it arrives: every consumer of a
    /// reading (the planner's memory, the occupancy memory and its seen-through test over
    /// the whole ring, the guard) needs them, and the seen-through test needs every other
    /// transducer's for each arc it notes.
    rays: [Ray; N],
    /// The half beam's cosine and sine, once known.
    half: Option<HalfAngle>,
    count: usize,
    range_m: f32,
    mount_radius_m: f32,
    half_beam_rad: f32,
}

/// Where a sample looked: its world axis (wrapped), that axis as a unit vector, and the
/// transducer's position on the body edge.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Ray {
    axis_rad: f32,
    dir: Vec2,
    origin: Vec2,
}

impl Ray {
    const NONE: Self =
        Self { axis_rad: 0.0, dir: Vec2::new(0.0, 0.0), origin: Vec2::new(0.0, 0.0) };
}

impl<const N: usize> Scan<N> {
    /// An empty scan for the ring of `cfg` (at most `N` transducers are kept).
    pub const fn new(cfg: &Config) -> Self {
        Self {
            samples: [None; N],
            rays: [Ray::NONE; N],
            half: None,
            count: if cfg.sonar_count < N { cfg.sonar_count } else { N },
            range_m: cfg.sonar_range_m,
            mount_radius_m: cfg.sonar_mount_radius_m,
            half_beam_rad: 0.5 * cfg.sonar_beam_rad,
        }
    }

    /// [`new`](Self::new) in place, for the ring of `cfg`: no temporary of the scan's size on
    /// the stack.
    pub fn reset(&mut self, cfg: &Config) {
        self.samples = [None; N];
        self.half = None;
        self.count = if cfg.sonar_count < N { cfg.sonar_count } else { N };
        self.range_m = cfg.sonar_range_m;
        self.mount_radius_m = cfg.sonar_mount_radius_m;
        self.half_beam_rad = 0.5 * cfg.sonar_beam_rad;
    }

    /// Forgets every reading.
    pub fn clear(&mut self) {
        self.samples = [None; N];
    }

    /// Transducers on the ring.
    pub fn len(&self) -> usize {
        self.count
    }

    /// Whether the ring has no transducer.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Stores transducer `k`'s reading taken from `pose` at `time_us`; false if there is no
    /// transducer `k`.
    pub fn update(&mut self, k: usize, reading: Reading, pose: Pose, time_us: u64) -> bool {
        if k >= self.count {
            return false;
        }
        let mount = self.mount_angle_rad(k);
        let (Some(slot), Some(ray)) = (self.samples.get_mut(k), self.rays.get_mut(k)) else {
            return false;
        };
        *slot = Some(Sample { reading, pose, time_us });
        // The origin turns by the unwrapped axis, the direction is the wrapped one's: the
        // two may differ in their last bit, and each consumer has always had its own.
        let axis_rad = wrap_angle(pose.heading_rad + mount);
        let origin = pose.position + unit(pose.heading_rad + mount) * self.mount_radius_m;
        *ray = Ray { axis_rad, dir: unit(axis_rad), origin };
        if self.half.is_none() {
            self.half = HalfAngle::new(self.half_beam_rad);
        }
        true
    }

    /// Transducer `k`'s latest sample, if it has one.
    pub fn sample(&self, k: usize) -> Option<&Sample> {
        if k >= self.count {
            return None;
        }
        self.samples.get(k).and_then(Option::as_ref)
    }

    /// Every transducer with a sample, with its index.
    pub fn samples(&self) -> impl Iterator<Item = (usize, &Sample)> + '_ {
        self.samples
            .iter()
            .take(self.count)
            .enumerate()
            .filter_map(|(k, s)| s.as_ref().map(|s| (k, s)))
    }

    /// Whether every transducer has reported at least once.
    pub fn is_complete(&self) -> bool {
        self.samples.iter().take(self.count).all(Option::is_some)
    }

    /// Whether every transducer has reported at or after `time_us`.
    pub fn is_fresh_since(&self, time_us: u64) -> bool {
        self.samples.iter().take(self.count).all(|s| s.is_some_and(|s| s.time_us >= time_us))
    }

    /// S_k of Step 1: transducer `k` has an echo within ε.
    pub fn flag(&self, k: usize) -> bool {
        self.sample(k).is_some_and(|s| matches!(s.reading, Reading::Range(r) if r <= self.range_m))
    }

    /// ε, metres.
    pub fn range_m(&self) -> f32 {
        self.range_m
    }

    /// Distance of each transducer from the robot centre, metres.
    pub fn mount_radius_m(&self) -> f32 {
        self.mount_radius_m
    }

    /// Half the cone angle, radians.
    pub fn half_beam_rad(&self) -> f32 {
        self.half_beam_rad
    }

    /// Angle of transducer `k` on the ring relative to the heading: k·2π/N.
    pub fn mount_angle_rad(&self, k: usize) -> f32 {
        k as f32 * core::f32::consts::TAU / self.count.max(1) as f32
    }

    /// The ray of transducer `k`'s sample, if it has one.
    fn ray(&self, k: usize) -> Option<&Ray> {
        self.sample(k).and(self.rays.get(k))
    }

    /// World direction of transducer `k`'s axis when it fired, in (−π, π].
    pub fn axis_rad(&self, k: usize) -> Option<f32> {
        self.ray(k).map(|r| r.axis_rad)
    }

    /// [`axis_rad`](Self::axis_rad) as a unit vector (`unit` of it, the same bits).
    pub fn axis_dir(&self, k: usize) -> Option<Vec2> {
        self.ray(k).map(|r| r.dir)
    }

    /// Half the cone angle with its cosine and sine; `None` before the first reading or if
    /// the beam is not below a half turn wide.
    pub fn half_angle(&self) -> Option<HalfAngle> {
        self.half
    }

    /// World position of transducer `k` when it fired (on the body edge).
    pub fn origin(&self, k: usize) -> Option<Vec2> {
        self.ray(k).map(|r| r.origin)
    }

    /// The echo of transducer `k` on its axis, if it has a range.
    pub fn echo_point(&self, k: usize) -> Option<Vec2> {
        let r = self.sample(k)?.reading.range_m()?;
        let ray = self.ray(k)?;
        Some(ray.origin + ray.dir * r)
    }

    /// How far transducer `k`'s cone is known free: its range, ε for no echo, `None` if
    /// invalid or missing.
    pub fn free_range_m(&self, k: usize) -> Option<f32> {
        match self.sample(k)?.reading {
            Reading::Range(r) => Some(r),
            Reading::NoEcho => Some(self.range_m),
            Reading::Invalid => None,
        }
    }

    /// Radius of the disk around `at` that the scan shows free: the nearest cone edge of any
    /// transducer (its range plus the mount radius, less how far it fired from `at`); an
    /// invalid or missing transducer leaves only the body disk (the mount radius) known.
    pub fn clearance_m(&self, at: Vec2) -> f32 {
        let mut clear = f32::INFINITY;
        for k in 0..self.count {
            let known = match self.sample(k) {
                Some(s) => {
                    let shift = distance(s.pose.position, at);
                    match self.free_range_m(k) {
                        Some(r) => r + self.mount_radius_m - shift,
                        None => self.mount_radius_m - shift,
                    }
                }
                None => self.mount_radius_m,
            };
            clear = fmin(clear, known);
        }
        if clear.is_finite() { fmax(clear, 0.0) } else { 0.0 }
    }

    /// Distance from `at` to the nearest echo (on its transducer's axis); ∞ with no echo.
    pub fn nearest_echo_m(&self, at: Vec2) -> f32 {
        (0..self.count)
            .filter_map(|k| self.echo_point(k))
            .map(|p| distance(p, at))
            .fold(f32::INFINITY, f32::min)
    }
}

/// Cells drawn by one rasterisation ([`draw`] then [`finish`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RasterReport {
    /// Transducers whose cone was drawn (range or no echo).
    pub cones: usize,
    /// Obstacle cells set by the echo arcs (before carving).
    pub arc_cells: usize,
    /// Free cells at the end.
    pub free_cells: usize,
    /// Cells the inflation turned into obstacles.
    pub inflated_cells: usize,
}

/// Steps 1–4 of the model: recentres `grid` on the lattice cell of `q_s` and draws arcs, free cones and the
/// robot's disk, before any inflation.
pub fn draw<const W: usize, const H: usize, const N: usize>(
    scan: &Scan<N>,
    q_s: Vec2,
    robot_radius_m: f32,
    grid: &mut LocalGrid<W, H>,
) -> RasterReport {
    let mut report = RasterReport::default();
    grid.recentre(lattice_centre(q_s, grid.cell_m()));
    let half = scan.half_beam_rad();
    // 2. Obstacle arcs at each echo, across the whole cone.
    for k in 0..scan.len() {
        let (Some(s), Some(o), Some(axis)) = (scan.sample(k), scan.origin(k), scan.axis_rad(k))
        else {
            continue;
        };
        if let Reading::Range(r) = s.reading {
            report.arc_cells += grid.mark_arc(o, r, axis - half, axis + half, CellKind::Obstacle);
        }
    }
    // 3. Free cones up to each reading, overriding other cones' arcs. Drawn from the robot
    //    centre (radius + mount), so the cones of one pose overlap from the body outward
    //    instead of leaving thin unseen wedges between neighbouring transducers. A cell the
    //    own arc crosses has its centre within √2/2 cell of the arc: stop 3/4 cell short.
    let shy = 0.75 * grid.cell_m();
    for k in 0..scan.len() {
        let (Some(s), Some(axis)) = (scan.sample(k), scan.axis_rad(k)) else { continue };
        let radius = match s.reading {
            Reading::Range(r) => r - shy,
            Reading::NoEcho => scan.range_m(),
            Reading::Invalid => continue,
        } + scan.mount_radius_m();
        report.cones += 1;
        if radius > 0.0 {
            grid.mark_sector(
                s.pose.position,
                radius,
                axis - half,
                axis + half,
                CellKind::Free,
                None,
            );
        }
    }
    // 3b. Behind each echo within ε, a shadow `SHADOW_M` deep across the cone: what stands
    //     there hides what is behind it, so unknown cells just behind an echo are no way
    //     through. Only unknown cells change (another cone's free claim stands).
    for k in 0..scan.len() {
        let (Some(s), Some(o), Some(axis)) = (scan.sample(k), scan.origin(k), scan.axis_rad(k))
        else {
            continue;
        };
        if let Reading::Range(r) = s.reading {
            if r <= scan.range_m() {
                report.arc_cells +=
                    mark_band(grid, o, r - shy, r + SHADOW_M, axis, half, CellKind::Obstacle);
            }
        }
    }
    // 4. The robot stands on its own disk.
    grid.mark_sector(
        q_s,
        robot_radius_m,
        0.0,
        core::f32::consts::TAU,
        CellKind::Free,
        Some(CellKind::Unknown),
    );
    report
}

/// The centre of the world-lattice cell holding `q_s`: recentring there keeps every grid's
/// cells on one world lattice (origin a whole number of cells), so what was seen free
/// earlier can be carried from grid to grid ([`crate::planner::Masks::remember`]).
pub fn lattice_centre(q_s: Vec2, cell_m: f32) -> Vec2 {
    let snap = |x: f32| (crate::geometry::floor(x / cell_m) + 0.5) * cell_m;
    Vec2::new(snap(q_s.x), snap(q_s.y))
}

/// Depth of the shadow drawn behind each echo, metres.
pub const SHADOW_M: f32 = 0.3;

/// Sets to `k` every *unknown* cell whose centre lies between `r_in` and `r_out` from
/// `apex` within `half_rad` of direction `axis_rad`; returns how many. Visits at most the
/// cells of the annulus' bounding box (≤ W·H).
fn mark_band<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    apex: Vec2,
    r_in: f32,
    r_out: f32,
    axis_rad: f32,
    half_rad: f32,
    k: CellKind,
) -> usize {
    if !(r_out.is_finite() && apex.x.is_finite() && apex.y.is_finite() && r_out > 0.0) {
        return 0;
    }
    let reach = Vec2::new(r_out, r_out);
    let (cols, rows) = grid.box_cells(apex - reach, apex + reach);
    let cos_half = crate::geometry::sincos(half_rad).1;
    let u = unit(axis_rad);
    let (r_in2, r_out2) = (r_in.max(0.0) * r_in.max(0.0), r_out * r_out);
    // Each row's cells are looked at only around the cone's chord, not across the whole box.
    let cone = Sector::new(apex, r_out, axis_rad, half_rad);
    let origin = grid.origin();
    let cell_m = grid.cell_m();
    let mut count = 0;
    for row in rows {
        let y = origin.y + (row as f32 + 0.5) * cell_m;
        let cols = match &cone {
            Some(s) => s.row_candidates(cols.clone(), |x| (x - origin.x) / cell_m, y),
            None => cols.clone(),
        };
        for col in cols {
            let Some(c) = grid.cell(col, row) else { continue };
            if grid.kind(c) != CellKind::Unknown {
                continue;
            }
            let d = grid.centre(c) - apex;
            let d2 = d.dot(&d);
            if d2 < r_in2 || d2 > r_out2 || d.dot(&u) < cos_half * libm::sqrtf(d2) {
                continue;
            }
            grid.set_kind(c, k);
            count += 1;
        }
    }
    count
}

/// Steps 5–6 of the model: inflates obstacles by `inflation_m` and opens the cell under
/// `q_s`; completes `report`.
pub fn finish<const W: usize, const H: usize>(
    grid: &mut LocalGrid<W, H>,
    q_s: Vec2,
    inflation_m: f32,
    report: &mut RasterReport,
) {
    report.inflated_cells = grid.inflate_obstacles(inflation_m);
    if let Some(c) = grid.cell_at(q_s) {
        grid.set_kind(c, CellKind::Free);
    }
    report.free_cells = grid.count(CellKind::Free);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::{Seg, boxed, scan_of};
    use core::f32::consts::PI;

    /// The whole model: draws `scan` and finishes it with `inflation_m`.
    fn rasterise<const W: usize, const H: usize, const N: usize>(
        scan: &Scan<N>,
        q_s: Vec2,
        robot_radius_m: f32,
        inflation_m: f32,
        grid: &mut LocalGrid<W, H>,
    ) -> RasterReport {
        let mut report = draw(scan, q_s, robot_radius_m, grid);
        finish(grid, q_s, inflation_m, &mut report);
        report
    }

    fn kind_at<const W: usize, const H: usize>(g: &LocalGrid<W, H>, p: Vec2) -> CellKind {
        g.cell_at(p).map_or(CellKind::Unknown, |c| g.kind(c))
    }

    #[test]
    fn a_sample_keeps_the_axis_and_origin_it_was_fired_along_bit_for_bit() {
        let cfg = Config::default();
        let mut scan: Scan = Scan::new(&cfg);
        assert_eq!((scan.axis_dir(3), scan.origin(3), scan.half_angle()), (None, None, None));
        // Headings that wrap, and one far from the origin of angles.
        for (step, heading) in [0.3f32, 3.1, -3.1, 7.5, -20.0, 1234.5].into_iter().enumerate() {
            let pose = Pose::new(1.5 + step as f32, -2.25, heading);
            for k in 0..scan.len() {
                assert!(scan.update(k, Reading::Range(1.0), pose, 0));
                let axis = heading + scan.mount_angle_rad(k);
                assert_eq!(scan.axis_rad(k), Some(wrap_angle(axis)));
                let dir = scan.axis_dir(k).unwrap();
                assert_eq!(dir, unit(wrap_angle(axis)), "k {k} heading {heading}");
                let origin = pose.position + unit(axis) * cfg.sonar_mount_radius_m;
                assert_eq!(scan.origin(k), Some(origin));
                assert_eq!(scan.echo_point(k), Some(origin + dir * 1.0));
            }
        }
        let half = scan.half_angle().unwrap();
        assert_eq!(half.cos(), crate::geometry::sincos(0.5 * cfg.sonar_beam_rad).1);
        // A reset forgets the samples and with them their rays.
        scan.reset(&cfg);
        assert_eq!((scan.axis_dir(3), scan.origin(3), scan.half_angle()), (None, None, None));
    }

    #[test]
    fn flags_follow_echoes_within_range() {
        let cfg = Config::default();
        let mut scan: Scan = Scan::new(&cfg);
        let p = Pose::new(0.0, 0.0, 0.0);
        scan.update(0, Reading::Range(2.9), p, 0);
        scan.update(1, Reading::Range(3.02), p, 0);
        scan.update(2, Reading::NoEcho, p, 0);
        scan.update(3, Reading::Invalid, p, 0);
        assert!(scan.flag(0));
        assert!(!scan.flag(1), "an echo beyond ε is not S_k = 1");
        assert!(!scan.flag(2));
        assert!(!scan.flag(3));
        assert!(!scan.flag(4), "no reading yet");
        assert!(!scan.is_complete());
    }

    #[test]
    fn rasterises_free_sector_arc_and_unknown() {
        let cfg = Config::default();
        let mut scan: Scan = Scan::new(&cfg);
        let pose = Pose::new(0.0, 0.0, 0.0);
        // Transducer 0 (facing +x) sees an echo at 1.5 m; 4 (facing +y) none; 8 (−x) is
        // invalid; 12 (−y) none. The others report nothing.
        scan.update(0, Reading::Range(1.5), pose, 0);
        scan.update(4, Reading::NoEcho, pose, 0);
        scan.update(8, Reading::Invalid, pose, 0);
        scan.update(12, Reading::NoEcho, pose, 0);
        let mut grid = LocalGrid::<64, 64>::new(0.1).unwrap();
        let r = rasterise(&scan, pose.position, 0.2, 0.0, &mut grid);
        assert_eq!(r.cones, 3);
        // Free along +x up to the echo, the arc at 0.2 + 1.5 m, unknown behind it.
        assert_eq!(kind_at(&grid, Vec2::new(1.0, 0.0)), CellKind::Free);
        assert_eq!(kind_at(&grid, Vec2::new(1.7, 0.0)), CellKind::Obstacle);
        let on_arc = Vec2::new(0.2, 0.0) + unit(10.0 * PI / 180.0) * 1.5;
        assert_eq!(kind_at(&grid, on_arc), CellKind::Obstacle, "arc spans the cone");
        assert_eq!(kind_at(&grid, Vec2::new(2.2, 0.0)), CellKind::Unknown);
        // No echo: free out to ε (Γ''), unknown beyond.
        assert_eq!(kind_at(&grid, Vec2::new(0.0, 3.0)), CellKind::Free);
        assert_eq!(kind_at(&grid, Vec2::new(0.0, 3.35)), CellKind::Unknown);
        // Invalid: nothing drawn (beyond the robot's own disk).
        assert_eq!(kind_at(&grid, Vec2::new(-1.0, 0.0)), CellKind::Unknown);
        // Between the drawn cones nothing is known.
        assert_eq!(kind_at(&grid, Vec2::new(1.0, 1.0)), CellKind::Unknown);
        // The robot's own disk is free.
        assert_eq!(kind_at(&grid, Vec2::new(-0.1, 0.0)), CellKind::Free);
    }

    #[test]
    fn inflation_grows_obstacles_by_delta_and_keeps_robot_cell_free() {
        let cfg = Config::default();
        let world = [Seg(Vec2::new(1.0, -3.0), Vec2::new(1.0, 3.0))];
        let pose = Pose::new(0.0, 0.0, 0.0);
        let scan = scan_of(&cfg, pose, &world);
        let mut grid = LocalGrid::<64, 64>::new(0.1).unwrap();
        let r = rasterise(&scan, pose.position, 0.2, 0.25, &mut grid);
        assert!(r.inflated_cells > 0);
        assert_eq!(kind_at(&grid, Vec2::new(1.0, 0.0)), CellKind::Obstacle);
        assert_eq!(kind_at(&grid, Vec2::new(0.8, 0.0)), CellKind::Obstacle, "within δ of the wall");
        assert_eq!(kind_at(&grid, Vec2::new(0.6, 0.0)), CellKind::Free);
        assert_eq!(kind_at(&grid, Vec2::new(0.0, 0.0)), CellKind::Free);
    }

    #[test]
    fn other_beams_carve_an_arc_where_they_see_through() {
        let cfg = Config::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let mut scan: Scan = Scan::new(&cfg);
        // Transducer 1 (22.5°) sees something at 2.5 m across its cone (10°..35°).
        scan.update(1, Reading::Range(2.5), pose, 0);
        let mut alone = LocalGrid::<64, 64>::new(0.1).unwrap();
        rasterise(&scan, pose.position, 0.2, 0.0, &mut alone);
        // Transducer 0 (0°, cone ±12.5° from the centre) sees nothing: the part of the arc
        // inside its cone is carved away, the rest stays.
        scan.update(0, Reading::NoEcho, pose, 0);
        let mut grid = LocalGrid::<64, 64>::new(0.1).unwrap();
        rasterise(&scan, pose.position, 0.2, 0.0, &mut grid);
        let o1 = scan.origin(1).unwrap();
        let in_overlap = o1 + unit(10.6 * PI / 180.0) * 2.5;
        assert!((libm::atan2f(in_overlap.y, in_overlap.x) * 180.0 / PI) < 11.8);
        assert_eq!(kind_at(&alone, in_overlap), CellKind::Obstacle);
        assert_eq!(kind_at(&grid, in_overlap), CellKind::Free);
        assert!(grid.count(CellKind::Obstacle) < alone.count(CellKind::Obstacle));
        let outside = o1 + unit(25.0 * PI / 180.0) * 2.5;
        assert_eq!(kind_at(&grid, outside), CellKind::Obstacle);
    }

    #[test]
    fn clearance_is_the_nearest_cone_edge() {
        let cfg = Config::default();
        let pose = Pose::new(0.0, 0.0, 0.0);
        let world = boxed(Vec2::new(-1.0, -1.0), Vec2::new(2.0, 1.0));
        let scan = scan_of(&cfg, pose, &world);
        let c = scan.clearance_m(pose.position);
        assert!(c > 0.9 && c <= 1.05, "{c}");
        // A missing transducer leaves only the body known.
        let mut partial: Scan = Scan::new(&cfg);
        partial.update(0, Reading::NoEcho, pose, 0);
        assert!((partial.clearance_m(pose.position) - 0.2).abs() < 1e-6);
    }

    proptest::proptest! {
        /// The shadow band marks exactly the unknown cells the plain test over the whole grid
        /// picks: looking only around each row's chord loses none.
        #[test]
        fn a_band_marks_the_cells_the_plain_test_picks(
            ax in 0.0f32..3.0, ay in 0.0f32..2.0, r_in in -0.5f32..2.5, depth in 0.0f32..1.0,
            axis in -7.0f32..7.0, half in 0.0f32..1.6,
        ) {
            let mut g: LocalGrid<32, 24> = LocalGrid::new(0.1).unwrap();
            let apex = Vec2::new(ax, ay);
            // Some cells free: the band only turns unknown ones.
            g.mark_sector(apex, 1.0, axis, axis + 0.5, CellKind::Free, None);
            let before = g.clone();
            let n = mark_band(&mut g, apex, r_in, r_in + depth, axis, half, CellKind::Obstacle);
            let (cos_half, u) = (crate::geometry::sincos(half).1, unit(axis));
            let (r_in2, r_out2) = (r_in.max(0.0) * r_in.max(0.0), (r_in + depth) * (r_in + depth));
            let mut plain = 0;
            for row in 0..24 {
                for col in 0..32 {
                    let c = g.cell(col, row).unwrap();
                    let d = g.centre(c) - apex;
                    let d2 = d.dot(&d);
                    let inside = before.kind(c) == CellKind::Unknown
                        && r_in + depth > 0.0
                        && !(d2 < r_in2 || d2 > r_out2 || d.dot(&u) < cos_half * libm::sqrtf(d2));
                    plain += usize::from(inside);
                    let want = if inside { CellKind::Obstacle } else { before.kind(c) };
                    proptest::prop_assert_eq!(g.kind(c), want, "cell {:?}", c);
                }
            }
            proptest::prop_assert_eq!(n, plain);
        }
    }
}
