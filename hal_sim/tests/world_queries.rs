//! Ray casts, clearance, occupancy and disk collision against analytic answers: outer walls,
//! axis-aligned and rotated rectangles, polygons and map cells.

use core::f32::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};

use firmware::geometry::{Vec2, unit};
use hal_sim::map::OccupancyMap;
use hal_sim::world::{MAX_POLYGON_POINTS, MAX_POLYGONS, MAX_RECTS, Rect, World, WorldError};
use proptest::prelude::*;

fn v(x: f32, y: f32) -> Vec2 {
    Vec2::new(x, y)
}

/// The paper's single-obstacle world: a 12 m room, a 6 m × 0.5 m wall from (4, 7) at 0°.
fn paper_world() -> World<'static> {
    hal_sim::paper::world().unwrap()
}

/// A 45° rectangle from (5, 5): 2 m along the diagonal, 1 m to its left.
fn rotated_world() -> World<'static> {
    let mut w = World::new(v(12.0, 12.0)).unwrap();
    w.add_rect(Rect { corner: v(5.0, 5.0), length_m: 2.0, width_m: 1.0, heading_rad: FRAC_PI_4 })
        .unwrap();
    w
}

/// A triangle and an L-shaped (concave) polygon.
fn polygon_world() -> World<'static> {
    let mut w = World::new(v(12.0, 12.0)).unwrap();
    w.add_polygon(&[v(2.0, 8.0), v(4.0, 8.0), v(3.0, 10.0)]).unwrap();
    w.add_polygon(&[v(1.0, 1.0), v(5.0, 1.0), v(5.0, 2.0), v(2.0, 2.0), v(2.0, 5.0), v(1.0, 5.0)])
        .unwrap();
    w
}

/// 10 × 10 cells of 0.5 m from origin (1, 2); cells (5, 3) and (4, 4) occupied.
fn map_cells() -> [u8; 100] {
    let mut cells = [0u8; 100];
    cells[3 * 10 + 5] = 1;
    cells[4 * 10 + 4] = 1;
    cells
}

fn check_rays(name: &str, world: &World<'_>, cases: &[(Vec2, f32, f32, Option<f32>)]) {
    for (i, &(o, angle, range, want)) in cases.iter().enumerate() {
        let got = world.ray_cast(o, angle, range);
        match (got, want) {
            (Some(g), Some(w)) => assert!((g - w).abs() < 1e-4, "{name} #{i}: got {g}, want {w}"),
            (None, None) => {}
            _ => panic!("{name} #{i}: got {got:?}, want {want:?}"),
        }
    }
}

#[test]
fn ray_casts_hit_the_outer_walls() {
    let w = World::new(v(12.0, 12.0)).unwrap();
    check_rays(
        "walls",
        &w,
        &[
            (v(6.0, 6.0), 0.0, 20.0, Some(6.0)),
            (v(6.0, 6.0), FRAC_PI_2, 20.0, Some(6.0)),
            (v(6.0, 6.0), PI, 20.0, Some(6.0)),
            (v(6.0, 6.0), -FRAC_PI_2, 20.0, Some(6.0)),
            (v(6.0, 6.0), FRAC_PI_4, 20.0, Some(6.0 * SQRT_2)),
            (v(2.0, 3.0), 0.0, 20.0, Some(10.0)),
            (v(2.0, 3.0), PI, 20.0, Some(2.0)),
            // atan(0.5) from (2, 3): hits x = 12 at y = 8 → √(100 + 25).
            (v(2.0, 3.0), libm::atanf(0.5), 20.0, Some(libm::sqrtf(125.0))),
            (v(6.0, 6.0), 0.0, 3.0, None),
            (v(6.0, 6.0), 0.0, 6.0, Some(6.0)),
            // Outside the room is obstacle: the ray starts in it.
            (v(-1.0, 6.0), 0.0, 3.0, Some(0.0)),
        ],
    );
}

#[test]
fn ray_casts_hit_axis_aligned_and_rotated_rectangles() {
    check_rays(
        "paper",
        &paper_world(),
        &[
            (v(7.0, 2.0), FRAC_PI_2, 20.0, Some(5.0)),
            (v(7.0, 11.0), -FRAC_PI_2, 20.0, Some(3.5)),
            (v(1.0, 7.25), 0.0, 20.0, Some(3.0)),
            (v(11.0, 7.25), PI, 20.0, Some(1.0)),
            (v(7.0, 2.0), FRAC_PI_2, 4.9, None),
            // Passing below the wall's end: from (11, 6) toward (10, 7) grazes the corner.
            (v(11.0, 6.0), 0.75 * PI, 20.0, Some(SQRT_2)),
            (v(7.0, 7.25), 0.0, 20.0, Some(0.0)),
        ],
    );
    check_rays(
        "rotated",
        &rotated_world(),
        &[
            // x = 6 meets the lower edge y = x at (6, 6).
            (v(6.0, 0.0), FRAC_PI_2, 20.0, Some(6.0)),
            // y = 6 meets the left short edge at x = 6 − √2.
            (v(0.0, 6.0), 0.0, 20.0, Some(6.0 - SQRT_2)),
            // Along the far long edge's outward normal, from 1 m beyond its middle.
            (
                v(5.0, 5.0) + unit(FRAC_PI_4) + unit(3.0 * FRAC_PI_4) * 2.0,
                -FRAC_PI_4,
                20.0,
                Some(1.0),
            ),
        ],
    );
}

#[test]
fn ray_casts_hit_convex_and_concave_polygons() {
    check_rays(
        "polygons",
        &polygon_world(),
        &[
            (v(3.0, 6.0), FRAC_PI_2, 20.0, Some(2.0)),
            // y = 9 meets the triangle's left edge (2, 8)–(3, 10) at x = 2.5.
            (v(0.0, 9.0), 0.0, 20.0, Some(2.5)),
            (v(3.0, 4.0), -FRAC_PI_2, 20.0, Some(2.0)),
            (v(3.0, 4.0), PI, 20.0, Some(1.0)),
            // Inside the L's notch looking out along +x: the far wall.
            (v(3.0, 3.0), 0.0, 20.0, Some(9.0)),
            (v(1.5, 3.0), 0.0, 20.0, Some(0.0)),
        ],
    );
}

#[test]
fn ray_casts_hit_map_cells_and_the_map_edge() {
    let cells = map_cells();
    let map = OccupancyMap::new(&cells, 10, 10, 0.5, v(1.0, 2.0)).unwrap();
    let w = World::from_map(map);
    assert_eq!((w.min(), w.max()), (v(1.0, 2.0), v(6.0, 7.0)));
    check_rays(
        "map",
        &w,
        &[
            // Row 3 spans y ∈ [3.5, 4]; cell (5, 3) starts at x = 3.5.
            (v(1.25, 3.75), 0.0, 20.0, Some(2.25)),
            (v(5.75, 3.75), PI, 20.0, Some(1.75)),
            // y = x + 0.75 enters cell (4, 4) through its floor at (3.25, 4).
            (v(1.5, 2.25), FRAC_PI_4, 20.0, Some(1.75 * SQRT_2)),
            (v(1.25, 3.75), 0.0, 2.0, None),
            // The map's extent is the world's wall.
            (v(2.0, 3.0), PI, 20.0, Some(1.0)),
            (v(2.0, 3.0), FRAC_PI_2, 20.0, Some(4.0)),
            (v(3.75, 3.75), 0.0, 20.0, Some(0.0)),
        ],
    );
}

#[test]
fn clearance_is_the_distance_to_the_nearest_surface() {
    let paper = paper_world();
    let rotated = rotated_world();
    let polys = polygon_world();
    let cells = map_cells();
    let map = World::from_map(OccupancyMap::new(&cells, 10, 10, 0.5, v(1.0, 2.0)).unwrap());
    let cases: &[(&str, &World<'_>, Vec2, f32)] = &[
        ("room centre", &paper, v(6.0, 3.0), 3.0),
        ("below the wall", &paper, v(7.0, 6.0), 1.0),
        ("left of the wall", &paper, v(3.5, 7.25), 0.5),
        ("near its corner", &paper, v(10.5, 8.0), libm::sqrtf(0.5)),
        ("inside the wall", &paper, v(7.0, 7.25), 0.0),
        ("outside the room", &paper, v(13.0, 6.0), 0.0),
        ("rotated, off the long edge", &rotated, v(6.0, 6.0) + unit(-FRAC_PI_4) * 0.3, 0.3),
        ("triangle base", &polys, v(3.0, 7.5), 0.5),
        ("L notch", &polys, v(3.0, 3.0), 1.0),
        ("map cell side", &map, v(4.5, 3.75), 0.5),
        ("map cell corner", &map, v(4.5, 3.0), libm::sqrtf(0.5)),
        ("map edge", &map, v(1.25, 6.0), 0.25),
    ];
    for &(name, w, p, want) in cases {
        let got = w.clearance(p);
        assert!((got - want).abs() < 1e-5, "{name}: got {got}, want {want}");
    }
}

#[test]
fn a_disk_collides_at_contact_and_not_before() {
    let paper = paper_world();
    let cells = map_cells();
    let map = World::from_map(OccupancyMap::new(&cells, 10, 10, 0.5, v(1.0, 2.0)).unwrap());
    let cases: &[(&str, &World<'_>, Vec2, f32, bool)] = &[
        ("touching the wall's underside", &paper, v(7.0, 6.75), 0.25, true),
        ("1 cm short of it", &paper, v(7.0, 6.74), 0.25, false),
        ("overlapping it", &paper, v(7.0, 6.9), 0.25, true),
        ("touching the room wall", &paper, v(0.25, 3.0), 0.25, true),
        ("free in the room", &paper, v(6.0, 3.0), 0.25, false),
        ("touching a map cell", &map, v(3.25, 3.75), 0.25, true),
        ("short of the map cell", &map, v(3.2, 3.6), 0.25, false),
        (
            "touching a cell corner diagonally",
            &map,
            v(3.5, 3.5) - unit(FRAC_PI_4) * 0.25,
            0.25,
            true,
        ),
    ];
    for &(name, w, c, r, want) in cases {
        assert_eq!(w.disk_collides(c, r), want, "{name}");
    }
}

#[test]
fn occupancy_covers_every_obstacle_kind() {
    let paper = paper_world();
    assert!(paper.is_occupied(v(7.0, 7.25)));
    assert!(paper.is_occupied(v(4.0, 7.0)), "the boundary belongs to the rectangle");
    assert!(!paper.is_occupied(v(7.0, 6.99)));
    assert!(paper.is_occupied(v(-0.01, 5.0)));
    let polys = polygon_world();
    assert!(polys.is_occupied(v(1.5, 3.0)));
    assert!(!polys.is_occupied(v(3.0, 3.0)), "the L's notch is free");
    assert!(polys.is_occupied(v(3.0, 9.0)));
}

#[test]
fn bad_shapes_and_full_worlds_are_refused_with_their_reason() {
    assert_eq!(World::new(v(0.0, 1.0)).err(), Some(WorldError::BadSize));
    assert_eq!(World::new(v(1.0, -1.0)).err(), Some(WorldError::BadSize));
    assert_eq!(World::new(v(f32::NAN, 1.0)).err(), Some(WorldError::BadSize));
    assert_eq!(World::new(v(f32::INFINITY, 1.0)).err(), Some(WorldError::BadSize));

    let mut w = World::new(v(12.0, 12.0)).unwrap();
    let r = Rect { corner: v(1.0, 1.0), length_m: 1.0, width_m: 1.0, heading_rad: 0.0 };
    for bad in [
        Rect { length_m: 0.0, ..r },
        Rect { width_m: -1.0, ..r },
        Rect { heading_rad: f32::NAN, ..r },
        Rect { corner: v(f32::INFINITY, 0.0), ..r },
    ] {
        assert_eq!(w.add_rect(bad), Err(WorldError::BadRect), "{bad:?}");
    }
    let poly_cases: &[(&str, &[Vec2], WorldError)] = &[
        ("two points", &[v(0.0, 0.0), v(1.0, 0.0)], WorldError::TooFewPoints),
        ("NaN", &[v(0.0, 0.0), v(1.0, f32::NAN), v(1.0, 1.0)], WorldError::NonFinitePoint),
        ("bow tie", &[v(0.0, 0.0), v(1.0, 1.0), v(1.0, 0.0), v(0.0, 1.0)], WorldError::NotSimple),
        ("collinear", &[v(0.0, 0.0), v(1.0, 0.0), v(2.0, 0.0)], WorldError::NotSimple),
        (
            "repeated point",
            &[v(0.0, 0.0), v(1.0, 0.0), v(1.0, 0.0), v(0.0, 1.0)],
            WorldError::NotSimple,
        ),
        (
            "folds back",
            &[v(0.0, 0.0), v(2.0, 0.0), v(1.0, 0.0), v(1.0, 1.0)],
            WorldError::NotSimple,
        ),
    ];
    for &(name, pts, want) in poly_cases {
        assert_eq!(w.add_polygon(pts), Err(want), "{name}");
    }
    let many: Vec<Vec2> = (0..=MAX_POLYGON_POINTS)
        .map(|k| unit(k as f32 * core::f32::consts::TAU / (MAX_POLYGON_POINTS + 1) as f32))
        .map(|p| p + v(6.0, 6.0))
        .collect();
    assert_eq!(w.add_polygon(&many), Err(WorldError::TooManyPoints));
    assert!(w.add_polygon(&many[..MAX_POLYGON_POINTS]).is_ok(), "a 32-gon is fine, clockwise too");
    let cw: Vec<Vec2> = many[..5].iter().rev().copied().collect();
    for _ in 1..MAX_POLYGONS {
        w.add_polygon(&cw).unwrap();
    }
    assert_eq!(w.add_polygon(&cw), Err(WorldError::TooManyPolygons));
    for _ in 0..MAX_RECTS {
        w.add_rect(r).unwrap();
    }
    assert_eq!(w.add_rect(r), Err(WorldError::TooManyRects));
    assert_eq!(w.rects().len(), MAX_RECTS);
    assert_eq!(w.polygons().len(), MAX_POLYGONS);
    assert!(WorldError::NotSimple.to_string().contains("not simple"));
}

#[test]
fn rect_corners_go_counter_clockwise_from_the_start_corner() {
    let r = hal_sim::paper::OBSTACLE;
    assert_eq!(r.corners(), [v(4.0, 7.0), v(10.0, 7.0), v(10.0, 7.5), v(4.0, 7.5)]);
}

fn arb_world() -> impl Strategy<Value = Vec<Rect>> {
    proptest::collection::vec(
        (0.5f32..11.5, 0.5f32..11.5, 0.05f32..3.0, 0.05f32..3.0, -PI..PI).prop_map(
            |(x, y, l, w, h)| Rect { corner: v(x, y), length_m: l, width_m: w, heading_rad: h },
        ),
        0..8,
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// A hit lies on a surface, the ray before it is free, and no hit is nearer than the
    /// clearance of the origin.
    #[test]
    fn ray_hits_lie_on_surfaces_beyond_the_clearance(
        rects in arb_world(), ox in 0.1f32..11.9, oy in 0.1f32..11.9, angle in -PI..PI,
    ) {
        let mut w = World::new(v(12.0, 12.0)).unwrap();
        for r in rects {
            w.add_rect(r).unwrap();
        }
        let o = v(ox, oy);
        let t = w.ray_cast(o, angle, 20.0).expect("a closed room always gives a hit");
        prop_assert!(t + 1e-4 >= w.clearance(o));
        let hit = o + unit(angle) * t;
        prop_assert!(w.clearance(hit) < 1e-3, "hit {hit:?} clearance {}", w.clearance(hit));
        if t > 1e-3 {
            for k in 1..10 {
                let p = o + unit(angle) * (t * k as f32 / 10.0 * 0.999);
                prop_assert!(!w.is_occupied(p), "{p:?} before the hit at {t}");
            }
        }
    }

    /// Ray casts on a random map agree with marching along the ray: every point up to the
    /// hit is free, and the hit touches an occupied cell.
    #[test]
    fn map_ray_casts_agree_with_fine_marching(
        cells in proptest::collection::vec(prop::sample::select(vec![0u8, 0, 0, 1]), 64),
        ox in 0.05f32..3.95, oy in 0.05f32..3.95, angle in -PI..PI,
    ) {
        let map = OccupancyMap::new(&cells, 8, 8, 0.5, v(0.0, 0.0)).unwrap();
        let w = World::from_map(map);
        let o = v(ox, oy);
        let t = w.ray_cast(o, angle, 10.0).unwrap();
        if !w.is_occupied(o) {
            let mut s = 0.0f32;
            while s < t - 0.002 {
                prop_assert!(!w.is_occupied(o + unit(angle) * s), "occupied at {s}, before the hit at {t}");
                s += 0.001;
            }
            let hit = o + unit(angle) * t;
            prop_assert!(w.clearance(hit) < 1e-4, "hit {hit:?} is {} from any cell", w.clearance(hit));
        }
    }
}
