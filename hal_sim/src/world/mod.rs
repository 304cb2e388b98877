//! The simulated world: outer bounds, rectangles, polygons, occupancy maps and movers; ray casts, clearance and collision queries.
//!
//! Where it sits: the firmware never sees this. [`crate::devices::SimCore`] ray casts it to
//! answer the sonar's bus transactions ([`World::ray_hit_at`]) and checks the robot's disk
//! against it after every kinematic sub-step ([`World::disk_collides_at`]); metrics use
//! [`World::clearance_at`]. Obstacles are: everything outside the outer box `min()..max()`
//! (a wall), filled rectangles, filled simple polygons, the occupied cells of an optional
//! [`OccupancyMap`] (outside the map counts as obstacle too) and [`Mover`]s.
//!
//! # A world that changes
//!
//! Every query takes a [`When`]: the attempt (from 1) and the simulated seconds since that
//! attempt began. A rectangle or polygon may be present only then ([`Presence`]: from and
//! until an attempt, from and until a second of the attempt — a door that closes before
//! attempt 2, a box dropped mid-run); a [`Mover`] is a disk walking its points back and forth
//! at its speed, starting again from its first point at every attempt. The queries without
//! `_at` (`ray_cast`, `clearance`, `disk_collides`, `is_occupied`) ask about the world as it
//! stands at [`When::START`] (attempt 1, second 0): what the whole-map baselines and the
//! scenario's start/goal checks see.
//!
//! Capacities are fixed ([`MAX_RECTS`], [`MAX_POLYGONS`], [`MAX_POLYGON_POINTS`],
//! [`MAX_MOVERS`], [`MAX_MOVER_POINTS`]); adding past them is an error, never a truncation.
//! Shapes are checked once when added; after that no query panics, and every loop is bounded
//! by those capacities or the map size.
#![deny(clippy::indexing_slicing, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use core::fmt;

use firmware::geometry::{Vec2, unit};

use crate::map::OccupancyMap;

mod change;
pub use change::{Mover, Presence, When};

/// Most rectangles a world holds.
pub const MAX_RECTS: usize = 64;
/// Most polygons a world holds.
pub const MAX_POLYGONS: usize = 32;
/// Most vertices one polygon has.
pub const MAX_POLYGON_POINTS: usize = 32;
/// Most movers a world holds.
pub const MAX_MOVERS: usize = 8;
/// Most points one mover's track has.
pub const MAX_MOVER_POINTS: usize = 16;

/// Where a ray met a surface: how far, and how squarely.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray, metres.
    pub distance_m: f32,
    /// Cosine of the incidence: the angle between the ray and the surface's normal (1 = head
    /// on, 0 = grazing).
    pub cos_incidence: f32,
}

/// A filled rectangle: from its start `corner`, `length_m` along `heading_rad` and
/// `width_m` to the left of that direction.
///
/// The paper's obstacle "(4, 7, 0°), 6 m long, 0.5 m wide" covers x ∈ [4, 10], y ∈ [7, 7.5].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    /// The start corner, world metres.
    pub corner: Vec2,
    /// Side along the heading, metres.
    pub length_m: f32,
    /// Side to the left of the heading, metres.
    pub width_m: f32,
    /// Direction of the length side, radians counter-clockwise from +x.
    pub heading_rad: f32,
}

impl Rect {
    /// The four corners counter-clockwise from the start corner.
    pub fn corners(&self) -> [Vec2; 4] {
        let u = unit(self.heading_rad);
        let n = Vec2::new(-u.y, u.x);
        let a = self.corner;
        let b = a + u * self.length_m;
        let c = b + n * self.width_m;
        let d = a + n * self.width_m;
        [a, b, c, d]
    }

    /// Whether `p` lies inside or on the rectangle.
    pub fn contains(&self, p: Vec2) -> bool {
        let u = unit(self.heading_rad);
        let n = Vec2::new(-u.y, u.x);
        let d = p - self.corner;
        let along = d.dot(&u);
        let across = d.dot(&n);
        (0.0..=self.length_m).contains(&along) && (0.0..=self.width_m).contains(&across)
    }
}

/// A filled simple polygon (no self-intersections), checked when added to a [`World`].
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    points: heapless::Vec<Vec2, MAX_POLYGON_POINTS>,
}

impl Polygon {
    /// The vertices in the order given.
    pub fn points(&self) -> &[Vec2] {
        &self.points
    }

    /// Whether `p` lies inside the polygon (even–odd rule; boundary points may go either way).
    pub fn contains(&self, p: Vec2) -> bool {
        let mut inside = false;
        for (a, b) in edges(&self.points) {
            if (a.y > p.y) != (b.y > p.y) {
                let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                if p.x < x {
                    inside = !inside;
                }
            }
        }
        inside
    }
}

/// Why a world or shape was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WorldError {
    /// The world size is not finite and positive in both axes.
    BadSize,
    /// A rectangle has a non-finite field or a length or width not above zero.
    BadRect,
    /// Already [`MAX_RECTS`] rectangles.
    TooManyRects,
    /// A polygon has fewer than 3 points.
    TooFewPoints,
    /// A polygon has more than [`MAX_POLYGON_POINTS`] points.
    TooManyPoints,
    /// A polygon point is not finite.
    NonFinitePoint,
    /// A polygon crosses itself, repeats a point or has no area.
    NotSimple,
    /// Already [`MAX_POLYGONS`] polygons.
    TooManyPolygons,
    /// A [`Presence`] with attempts not from 1 with from ≤ until, or seconds not with
    /// 0 ≤ from < until.
    BadPresence,
    /// A mover's radius is not finite and above zero, or its speed not finite and ≥ 0.
    BadMover,
    /// A mover has no points, or more than [`MAX_MOVER_POINTS`], or one not finite.
    BadTrack,
    /// Already [`MAX_MOVERS`] movers.
    TooManyMovers,
}

impl fmt::Display for WorldError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::BadSize => write!(f, "world size must be finite and above zero"),
            Self::BadRect => {
                write!(f, "rectangle needs finite values and a length and width above zero")
            }
            Self::TooManyRects => write!(f, "more than {MAX_RECTS} rectangles"),
            Self::TooFewPoints => write!(f, "polygon needs at least 3 points"),
            Self::TooManyPoints => write!(f, "polygon has more than {MAX_POLYGON_POINTS} points"),
            Self::NonFinitePoint => write!(f, "polygon point is not finite"),
            Self::NotSimple => {
                write!(
                    f,
                    "polygon is not simple (it crosses itself, repeats a point or has no area)"
                )
            }
            Self::TooManyPolygons => write!(f, "more than {MAX_POLYGONS} polygons"),
            Self::BadPresence => write!(
                f,
                "timing needs attempts from 1 with from <= until and seconds with 0 <= from < until"
            ),
            Self::BadMover => {
                write!(f, "mover needs a finite radius above zero and a finite speed of at least 0")
            }
            Self::BadTrack => {
                write!(f, "mover needs 1..={MAX_MOVER_POINTS} finite points")
            }
            Self::TooManyMovers => write!(f, "more than {MAX_MOVERS} movers"),
        }
    }
}

impl core::error::Error for WorldError {}

/// The whole simulated environment: an outer wall box plus obstacles.
#[derive(Clone, Debug)]
pub struct World<'m> {
    min: Vec2,
    max: Vec2,
    rects: heapless::Vec<Rect, MAX_RECTS>,
    rect_presence: heapless::Vec<Presence, MAX_RECTS>,
    polygons: heapless::Vec<Polygon, MAX_POLYGONS>,
    polygon_presence: heapless::Vec<Presence, MAX_POLYGONS>,
    movers: heapless::Vec<Mover, MAX_MOVERS>,
    map: Option<OccupancyMap<'m>>,
}

fn finite(v: Vec2) -> bool {
    v.x.is_finite() && v.y.is_finite()
}

fn cross(a: Vec2, b: Vec2) -> f32 {
    a.x * b.y - a.y * b.x
}

/// The closed chain of edges of a polygon, last point back to the first.
fn edges(points: &[Vec2]) -> impl Iterator<Item = (Vec2, Vec2)> + '_ {
    points.iter().copied().zip(points.iter().copied().cycle().skip(1))
}

/// Cosine of the incidence of unit ray direction `d` on segment a–b (|sin| of the angle
/// between them).
fn cos_on_segment(d: Vec2, a: Vec2, b: Vec2) -> f32 {
    let e = b - a;
    let len = libm::sqrtf(e.dot(&e));
    if len > 0.0 { (cross(d, e) / len).abs().min(1.0) } else { 1.0 }
}

/// Distance along the ray `o + t·d` (|d| = 1, t ≥ 0) to the circle of radius `r` about `c`
/// (`o` outside it), and the cosine of the incidence there.
fn ray_disk(o: Vec2, d: Vec2, c: Vec2, r: f32) -> Option<Hit> {
    let oc = o - c;
    let b = d.dot(&oc);
    let q = oc.dot(&oc) - r * r;
    let disc = b * b - q;
    // NaN (a degenerate ray) misses too.
    if disc.is_nan() || disc < 0.0 {
        return None;
    }
    let t = -b - libm::sqrtf(disc);
    if t.is_nan() || t < 0.0 {
        return None;
    }
    let n = (o + d * t - c) / r.max(f32::MIN_POSITIVE);
    Some(Hit { distance_m: t, cos_incidence: d.dot(&n).abs().min(1.0) })
}

/// Keeps the hit at `t` in `best` if it is nearer (its incidence computed only then).
fn nearer(best: &mut Hit, t: f32, cos_incidence: impl FnOnce() -> f32) {
    if t < best.distance_m {
        *best = Hit { distance_m: t, cos_incidence: cos_incidence() };
    }
}

/// Distance along the ray `o + t·d` (|d| = 1, t ≥ 0) to segment a–b, if it hits.
fn ray_segment(o: Vec2, d: Vec2, a: Vec2, b: Vec2) -> Option<f32> {
    let e = b - a;
    let denom = cross(d, e);
    if denom.abs() < 1e-12 {
        // Parallel: a grazing ray is caught by the neighbouring edges.
        return None;
    }
    let ao = a - o;
    let t = cross(ao, e) / denom;
    let s = cross(ao, d) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
}

/// Distance from `p` to segment a–b.
fn point_segment(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let e = b - a;
    let len2 = e.dot(&e);
    let t = if len2 > 0.0 { ((p - a).dot(&e) / len2).clamp(0.0, 1.0) } else { 0.0 };
    let q = a + e * t;
    let d = p - q;
    libm::sqrtf(d.dot(&d))
}

/// Whether closed segments p1–p2 and q1–q2 touch.
fn segments_touch(p1: Vec2, p2: Vec2, q1: Vec2, q2: Vec2) -> bool {
    let d1 = cross(q2 - q1, p1 - q1);
    let d2 = cross(q2 - q1, p2 - q1);
    let d3 = cross(p2 - p1, q1 - p1);
    let d4 = cross(p2 - p1, q2 - p1);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    let on = |a: Vec2, b: Vec2, p: Vec2, d: f32| {
        d == 0.0
            && p.x >= a.x.min(b.x)
            && p.x <= a.x.max(b.x)
            && p.y >= a.y.min(b.y)
            && p.y <= a.y.max(b.y)
    };
    on(q1, q2, p1, d1) || on(q1, q2, p2, d2) || on(p1, p2, q1, d3) || on(p1, p2, q2, d4)
}

/// Whether the polygon is simple: no repeated points, no crossing of non-adjacent edges, and
/// a nonzero area.
fn is_simple(points: &[Vec2]) -> bool {
    let n = points.len();
    let area2: f32 = edges(points).map(|(a, b)| cross(a, b)).sum();
    if area2.abs() <= f32::EPSILON {
        return false;
    }
    for (i, (a1, a2)) in edges(points).enumerate() {
        if a1 == a2 {
            return false;
        }
        for (j, (b1, b2)) in edges(points).enumerate().skip(i + 1) {
            let adjacent = j == i + 1 || (i == 0 && j == n - 1);
            if adjacent {
                // Adjacent edges share a vertex; they must not fold back onto each other.
                let (shared, other_a, other_b) =
                    if j == i + 1 { (a2, a1, b2) } else { (a1, a2, b1) };
                let ea = other_a - shared;
                let eb = other_b - shared;
                if cross(ea, eb) == 0.0 && ea.dot(&eb) > 0.0 {
                    return false;
                }
            } else if segments_touch(a1, a2, b1, b2) {
                return false;
            }
        }
    }
    true
}

impl<'m> World<'m> {
    /// An empty room from (0, 0) to `size` (width, height), metres; its outer edge is a wall.
    ///
    /// # Errors
    /// [`WorldError::BadSize`] unless both sides are finite and above zero.
    ///
    /// ```
    /// use firmware::geometry::Vec2;
    /// use hal_sim::world::{World, WorldError};
    /// assert!(World::new(Vec2::new(12.0, 12.0)).is_ok());
    /// assert_eq!(World::new(Vec2::new(0.0, 12.0)).err(), Some(WorldError::BadSize));
    /// ```
    pub fn new(size: Vec2) -> Result<Self, WorldError> {
        if !(finite(size) && size.x > 0.0 && size.y > 0.0) {
            return Err(WorldError::BadSize);
        }
        Ok(Self {
            min: Vec2::zeros(),
            max: size,
            rects: heapless::Vec::new(),
            rect_presence: heapless::Vec::new(),
            polygons: heapless::Vec::new(),
            polygon_presence: heapless::Vec::new(),
            movers: heapless::Vec::new(),
            map: None,
        })
    }

    /// A world that is the extent of `map`, in the map's frame; outside the map is obstacle.
    pub fn from_map(map: OccupancyMap<'m>) -> Self {
        Self {
            min: map.origin(),
            max: map.far_corner(),
            rects: heapless::Vec::new(),
            rect_presence: heapless::Vec::new(),
            polygons: heapless::Vec::new(),
            polygon_presence: heapless::Vec::new(),
            movers: heapless::Vec::new(),
            map: Some(map),
        }
    }

    /// Adds a filled rectangle.
    ///
    /// # Errors
    /// [`WorldError::BadRect`] for non-finite values or a side not above zero,
    /// [`WorldError::TooManyRects`] when full.
    pub fn add_rect(&mut self, r: Rect) -> Result<(), WorldError> {
        self.add_rect_timed(r, Presence::ALWAYS)
    }

    /// Adds a filled rectangle that is there only as `presence` says.
    ///
    /// # Errors
    /// As [`World::add_rect`], and [`WorldError::BadPresence`].
    pub fn add_rect_timed(&mut self, r: Rect, presence: Presence) -> Result<(), WorldError> {
        if !presence.is_valid() {
            return Err(WorldError::BadPresence);
        }
        let ok = finite(r.corner)
            && r.heading_rad.is_finite()
            && r.length_m.is_finite()
            && r.width_m.is_finite()
            && r.length_m > 0.0
            && r.width_m > 0.0
            && r.corners().iter().all(|&c| finite(c));
        if !ok {
            return Err(WorldError::BadRect);
        }
        self.rects.push(r).map_err(|_| WorldError::TooManyRects)?;
        // Same capacity as `rects`, so it has room.
        self.rect_presence.push(presence).map_err(|_| WorldError::TooManyRects)
    }

    /// Adds a filled simple polygon with at least 3 finite points, in either winding.
    ///
    /// # Errors
    /// The [`WorldError`] naming what is wrong with the points, or
    /// [`WorldError::TooManyPolygons`] when full.
    pub fn add_polygon(&mut self, points: &[Vec2]) -> Result<(), WorldError> {
        self.add_polygon_timed(points, Presence::ALWAYS)
    }

    /// Adds a filled simple polygon that is there only as `presence` says.
    ///
    /// # Errors
    /// As [`World::add_polygon`], and [`WorldError::BadPresence`].
    pub fn add_polygon_timed(
        &mut self,
        points: &[Vec2],
        presence: Presence,
    ) -> Result<(), WorldError> {
        if !presence.is_valid() {
            return Err(WorldError::BadPresence);
        }
        if points.len() < 3 {
            return Err(WorldError::TooFewPoints);
        }
        if points.iter().any(|&p| !finite(p)) {
            return Err(WorldError::NonFinitePoint);
        }
        let stored = heapless::Vec::from_slice(points).map_err(|_| WorldError::TooManyPoints)?;
        if !is_simple(points) {
            return Err(WorldError::NotSimple);
        }
        self.polygons.push(Polygon { points: stored }).map_err(|_| WorldError::TooManyPolygons)?;
        self.polygon_presence.push(presence).map_err(|_| WorldError::TooManyPolygons)
    }

    /// Adds a mover: a disk of `radius_m` walking `points` back and forth at `speed_mps`
    /// (one point, or speed 0: it stands there).
    ///
    /// # Errors
    /// [`WorldError::BadMover`] for a radius not above zero or a negative speed (or either not
    /// finite), [`WorldError::BadTrack`] for no points, too many or one not finite,
    /// [`WorldError::TooManyMovers`] when full.
    ///
    /// ```
    /// use firmware::geometry::Vec2;
    /// use hal_sim::world::{When, World, WorldError};
    /// let mut w = World::new(Vec2::new(12.0, 12.0)).unwrap();
    /// w.add_mover(0.25, 1.0, &[Vec2::new(2.0, 1.0), Vec2::new(2.0, 5.0)]).unwrap();
    /// // Two seconds in, the person is 2 m along; after 6 s they are walking back.
    /// assert!(w.is_occupied_at(Vec2::new(2.0, 3.0), When { attempt: 1, time_s: 2.0 }));
    /// assert!(w.is_occupied_at(Vec2::new(2.0, 3.0), When { attempt: 2, time_s: 6.0 }));
    /// assert!(!w.is_occupied_at(Vec2::new(2.0, 3.0), When { attempt: 1, time_s: 4.0 }));
    /// assert_eq!(w.add_mover(0.0, 1.0, &[Vec2::new(1.0, 1.0)]), Err(WorldError::BadMover));
    /// ```
    pub fn add_mover(
        &mut self,
        radius_m: f32,
        speed_mps: f32,
        points: &[Vec2],
    ) -> Result<(), WorldError> {
        let ok =
            radius_m.is_finite() && radius_m > 0.0 && speed_mps.is_finite() && speed_mps >= 0.0;
        if !ok {
            return Err(WorldError::BadMover);
        }
        if points.is_empty() || points.iter().any(|&p| !finite(p)) {
            return Err(WorldError::BadTrack);
        }
        let stored = heapless::Vec::from_slice(points).map_err(|_| WorldError::BadTrack)?;
        let length_m = stored
            .iter()
            .zip(stored.iter().skip(1))
            .map(|(&a, &b)| libm::sqrtf((b - a).dot(&(b - a))))
            .sum::<f32>();
        if !length_m.is_finite() {
            return Err(WorldError::BadTrack);
        }
        let mover = Mover { radius_m, speed_mps, points: stored, length_m };
        self.movers.push(mover).map_err(|_| WorldError::TooManyMovers)
    }

    /// Lower-left corner of the outer wall box.
    pub fn min(&self) -> Vec2 {
        self.min
    }

    /// Upper-right corner of the outer wall box.
    pub fn max(&self) -> Vec2 {
        self.max
    }

    /// The rectangles, in the order added.
    pub fn rects(&self) -> &[Rect] {
        &self.rects
    }

    /// The polygons, in the order added.
    pub fn polygons(&self) -> &[Polygon] {
        &self.polygons
    }

    /// When each rectangle is there, in the order of [`World::rects`].
    pub fn rect_presence(&self) -> &[Presence] {
        &self.rect_presence
    }

    /// When each polygon is there, in the order of [`World::polygons`].
    pub fn polygon_presence(&self) -> &[Presence] {
        &self.polygon_presence
    }

    /// The movers, in the order added.
    pub fn movers(&self) -> &[Mover] {
        &self.movers
    }

    /// Whether anything in the world changes over time (a timed shape or a mover).
    pub fn changes(&self) -> bool {
        !self.movers.is_empty()
            || self.rect_presence.iter().chain(&self.polygon_presence).any(|p| !p.is_always())
    }

    /// The rectangles there at `when`.
    fn rects_at(&self, when: When) -> impl Iterator<Item = &Rect> + '_ {
        self.rects.iter().zip(&self.rect_presence).filter(move |(_, p)| p.at(when)).map(|(r, _)| r)
    }

    /// The polygons there at `when`.
    fn polygons_at(&self, when: When) -> impl Iterator<Item = &Polygon> + '_ {
        self.polygons
            .iter()
            .zip(&self.polygon_presence)
            .filter(move |(_, p)| p.at(when))
            .map(|(g, _)| g)
    }

    /// Each mover's centre and radius at `when`.
    fn movers_at(&self, when: When) -> impl Iterator<Item = (Vec2, f32)> + '_ {
        self.movers.iter().map(move |m| (m.position_at(when.time_s), m.radius_m))
    }

    /// The occupancy map, if the world was made from one.
    pub fn map(&self) -> Option<&OccupancyMap<'m>> {
        self.map.as_ref()
    }

    fn inside_box(&self, p: Vec2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// Whether `p` is inside an obstacle at [`When::START`].
    pub fn is_occupied(&self, p: Vec2) -> bool {
        self.is_occupied_at(p, When::START)
    }

    /// Whether `p` is inside an obstacle at `when` (outside the box, in a shape there then, in
    /// an occupied cell or in a mover).
    pub fn is_occupied_at(&self, p: Vec2, when: When) -> bool {
        !finite(p)
            || !self.inside_box(p)
            || self.rects_at(when).any(|r| r.contains(p))
            || self.polygons_at(when).any(|g| g.contains(p))
            || self.map.as_ref().is_some_and(|m| m.is_occupied_at(p))
            || self.movers_at(when).any(|(c, r)| (p - c).dot(&(p - c)) <= r * r)
    }

    /// Distance from `origin` along `angle_rad` to the first obstacle surface at
    /// [`When::START`], or `None` if there is none within `max_range_m`. A ray starting inside
    /// an obstacle hits at 0.
    pub fn ray_cast(&self, origin: Vec2, angle_rad: f32, max_range_m: f32) -> Option<f32> {
        self.ray_hit_at(origin, angle_rad, max_range_m, When::START).map(|h| h.distance_m)
    }

    /// [`World::ray_hit_at`]'s distance.
    pub fn ray_cast_at(
        &self,
        origin: Vec2,
        angle_rad: f32,
        max_range_m: f32,
        when: When,
    ) -> Option<f32> {
        self.ray_hit_at(origin, angle_rad, max_range_m, when).map(|h| h.distance_m)
    }

    /// The first obstacle surface from `origin` along `angle_rad` at `when` — its distance and
    /// the incidence of the ray on it — or `None` if there is none within `max_range_m`. A ray
    /// starting inside an obstacle hits at 0, head on.
    pub fn ray_hit_at(
        &self,
        origin: Vec2,
        angle_rad: f32,
        max_range_m: f32,
        when: When,
    ) -> Option<Hit> {
        if !(finite(origin) && angle_rad.is_finite()) || max_range_m.is_nan() {
            return None;
        }
        if self.is_occupied_at(origin, when) {
            return (max_range_m >= 0.0).then_some(Hit { distance_m: 0.0, cos_incidence: 1.0 });
        }
        let d = unit(angle_rad);
        let mut best = self.box_exit(origin, d);
        for r in self.rects_at(when) {
            for (a, b) in edges(&r.corners()) {
                if let Some(t) = ray_segment(origin, d, a, b) {
                    nearer(&mut best, t, || cos_on_segment(d, a, b));
                }
            }
        }
        for g in self.polygons_at(when) {
            for (a, b) in edges(g.points()) {
                if let Some(t) = ray_segment(origin, d, a, b) {
                    nearer(&mut best, t, || cos_on_segment(d, a, b));
                }
            }
        }
        for (c, r) in self.movers_at(when) {
            if let Some(h) = ray_disk(origin, d, c, r) {
                nearer(&mut best, h.distance_m, || h.cos_incidence);
            }
        }
        if let Some(m) = &self.map {
            if let Some((t, x_face)) = map_ray(m, origin, d, best.distance_m.min(max_range_m)) {
                nearer(&mut best, t, || if x_face { d.x.abs() } else { d.y.abs() });
            }
        }
        (best.distance_m <= max_range_m).then_some(best)
    }

    /// Distance along unit `d` from `o` (inside the box) to the box edge, and the incidence
    /// on the side it meets.
    fn box_exit(&self, o: Vec2, d: Vec2) -> Hit {
        // Along one axis: the time to the side the direction points at.
        let exit = |o: f32, d: f32, lo: f32, hi: f32| {
            if d > 0.0 {
                (hi - o) / d
            } else if d < 0.0 {
                (lo - o) / d
            } else {
                f32::INFINITY
            }
        };
        let tx = exit(o.x, d.x, self.min.x, self.max.x);
        let ty = exit(o.y, d.y, self.min.y, self.max.y);
        let cos_incidence = if tx < ty { d.x.abs() } else { d.y.abs() };
        Hit { distance_m: tx.min(ty).max(0.0), cos_incidence }
    }

    /// Distance from `p` to the nearest obstacle surface at [`When::START`]; 0 inside one.
    pub fn clearance(&self, p: Vec2) -> f32 {
        self.clearance_at(p, When::START)
    }

    /// Distance from `p` to the nearest obstacle surface at `when`; 0 inside an obstacle.
    pub fn clearance_at(&self, p: Vec2, when: When) -> f32 {
        self.clearance_capped(p, f32::INFINITY, when)
    }

    /// [`World::clearance_at`], but any answer above `cap` may come back as `cap` (cheaper on
    /// maps, where the search stops once nothing nearer than `cap` can exist).
    fn clearance_capped(&self, p: Vec2, cap: f32, when: When) -> f32 {
        if self.is_occupied_at(p, when) {
            return 0.0;
        }
        let walls =
            (p.x - self.min.x).min(self.max.x - p.x).min(p.y - self.min.y).min(self.max.y - p.y);
        let mut best = walls.min(cap);
        for r in self.rects_at(when) {
            for (a, b) in edges(&r.corners()) {
                best = best.min(point_segment(p, a, b));
            }
        }
        for g in self.polygons_at(when) {
            for (a, b) in edges(g.points()) {
                best = best.min(point_segment(p, a, b));
            }
        }
        for (c, r) in self.movers_at(when) {
            best = best.min(libm::sqrtf((p - c).dot(&(p - c))) - r);
        }
        if let Some(m) = &self.map {
            best = best.min(map_clearance(m, p, best));
        }
        best.max(0.0)
    }

    /// Whether a disk of `radius_m` centred at `centre` touches or overlaps any obstacle at
    /// [`When::START`] (contact counts).
    pub fn disk_collides(&self, centre: Vec2, radius_m: f32) -> bool {
        self.disk_collides_at(centre, radius_m, When::START)
    }

    /// Whether a disk of `radius_m` centred at `centre` touches or overlaps any obstacle at
    /// `when` (contact counts).
    pub fn disk_collides_at(&self, centre: Vec2, radius_m: f32, when: When) -> bool {
        if !(finite(centre) && radius_m.is_finite()) {
            return true;
        }
        let cap = radius_m.max(0.0) * 1.001 + 1e-6;
        self.clearance_capped(centre, cap, when) <= radius_m
    }
}

/// First occupied (or outside) cell along the ray from `o` (in a free cell) within `limit`
/// metres, by grid traversal (Amanatides–Woo), and whether the ray entered it through a face
/// across x (`true`) or across y. At most width + height + 2 cells are visited.
fn map_ray(m: &OccupancyMap<'_>, o: Vec2, d: Vec2, limit: f32) -> Option<(f32, bool)> {
    let res = m.resolution_m();
    let (mut col, mut row) = m.cell_of(o);
    if m.is_occupied_signed(col, row) {
        return Some((0.0, true));
    }
    let origin = m.origin();
    let step = |dir: f32| -> i64 { if dir > 0.0 { 1 } else { -1 } };
    let (sx, sy) = (step(d.x), step(d.y));
    let (mut t_max_x, t_delta_x) = if d.x != 0.0 {
        let edge = origin.x + (if d.x > 0.0 { col + 1 } else { col }) as f32 * res;
        ((edge - o.x) / d.x, res / d.x.abs())
    } else {
        (f32::INFINITY, f32::INFINITY)
    };
    let (mut t_max_y, t_delta_y) = if d.y != 0.0 {
        let edge = origin.y + (if d.y > 0.0 { row + 1 } else { row }) as f32 * res;
        ((edge - o.y) / d.y, res / d.y.abs())
    } else {
        (f32::INFINITY, f32::INFINITY)
    };
    let bound = m.width().saturating_add(m.height()).saturating_add(2);
    for _ in 0..bound {
        let x_face = t_max_x < t_max_y;
        let t = if x_face {
            col += sx;
            let t = t_max_x;
            t_max_x += t_delta_x;
            t
        } else {
            row += sy;
            let t = t_max_y;
            t_max_y += t_delta_y;
            t
        };
        if t > limit {
            return None;
        }
        if m.is_occupied_signed(col, row) {
            return Some((t.max(0.0), x_face));
        }
    }
    None
}

/// Distance from `p` to the nearest occupied cell of `m` (cells as squares), searching rings
/// of cells outward and stopping once no ring can beat `cap`. Bounded by the map size.
fn map_clearance(m: &OccupancyMap<'_>, p: Vec2, cap: f32) -> f32 {
    let res = m.resolution_m();
    let (cc, cr) = m.cell_of(p);
    let origin = m.origin();
    let cell_distance = |col: i64, row: i64| -> f32 {
        let x0 = origin.x + col as f32 * res;
        let y0 = origin.y + row as f32 * res;
        let dx = (x0 - p.x).max(p.x - (x0 + res)).max(0.0);
        let dy = (y0 - p.y).max(p.y - (y0 + res)).max(0.0);
        libm::sqrtf(dx * dx + dy * dy)
    };
    let mut best = cap;
    let rings = m.width().max(m.height()) as i64 + 1;
    for k in 1..=rings {
        // Any cell k rings out is at least (k − 1) cells away along one axis.
        if (k - 1) as f32 * res >= best {
            break;
        }
        let mut visit = |col: i64, row: i64| {
            if m.is_occupied_signed(col, row) {
                best = best.min(cell_distance(col, row));
            }
        };
        for i in -k..=k {
            visit(cc + i, cr - k);
            visit(cc + i, cr + k);
        }
        for j in (1 - k)..k {
            visit(cc - k, cr + j);
            visit(cc + k, cr + j);
        }
    }
    best
}
