//! Property: in random worlds with a free route carved from start to goal, the closed loop
//! ends `reached` or `unreachable` in bounded time, never collides and never panics. Small
//! rooms and few cases, so the whole property stays within seconds.

use firmware::geometry::{Pose, Vec2};
use hal_sim::sim::{AttemptEnd, SimSetup, run_digest};
use hal_sim::world::{Rect, World};
use proptest::prelude::*;

const SIZE: Vec2 = Vec2::new(10.0, 8.0);
const START: Vec2 = Vec2::new(1.0, 1.0);
const GOAL: Vec2 = Vec2::new(9.0, 7.0);
/// Half the width of the carved route: δ + the firmware's margin and then some.
const ROUTE_HALF_WIDTH_M: f32 = 0.75;

/// A rectangle, as drawn: corner, sides and heading in degrees.
fn rect() -> impl Strategy<Value = Rect> {
    (0.0f32..10.0, 0.0f32..8.0, 0.2f32..2.5, 0.2f32..1.5, -90.0f32..90.0).prop_map(
        |(x, y, length_m, width_m, heading_deg)| Rect {
            corner: Vec2::new(x, y),
            length_m,
            width_m,
            heading_rad: heading_deg.to_radians(),
        },
    )
}

/// The world of `rects`, leaving out every one that comes within the route's half width of
/// the route start → `via` → goal.
fn carve(rects: &[Rect], via: Vec2) -> World<'static> {
    let route = [START, via, GOAL];
    let mut world = World::new(SIZE).unwrap();
    for r in rects {
        let mut alone = World::new(Vec2::new(1e3, 1e3)).unwrap();
        let shifted = Rect { corner: r.corner + Vec2::new(500.0, 500.0), ..*r };
        alone.add_rect(shifted).unwrap();
        let clear = route.windows(2).all(|leg| {
            let (a, b) = (leg[0], leg[1]);
            let steps = ((b - a).norm() / 0.05).ceil() as usize;
            (0..=steps).all(|k| {
                let p = a + (b - a) * (k as f32 / steps as f32) + Vec2::new(500.0, 500.0);
                alone.clearance(p) > ROUTE_HALF_WIDTH_M
            })
        });
        // Away from the walls too, so the route stays open where it meets them.
        let inside =
            r.corners().iter().all(|c| c.x > 0.0 && c.y > 0.0 && c.x < SIZE.x && c.y < SIZE.y);
        if clear && inside {
            world.add_rect(*r).unwrap();
        }
    }
    world
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn a_carved_world_is_crossed_or_given_up_without_collision(
        rects in prop::collection::vec(rect(), 0..10),
        via_x in 2.0f32..8.0,
        via_y in 1.5f32..6.5,
        seed in any::<u64>(),
    ) {
        let world = carve(&rects, Vec2::new(via_x, via_y));
        let setup = SimSetup {
            start: Pose { position: START, heading_rad: 0.0 },
            goal: GOAL,
            attempts: 1,
            max_time_us: 600_000_000,
            seed,
            ..SimSetup::paper()
        };
        let (summary, _) = run_digest(&world, &setup).unwrap();
        prop_assert!(
            matches!(summary.end, AttemptEnd::Reached | AttemptEnd::Unreachable),
            "{:?} after {} cycles in {} rectangles",
            summary.end,
            summary.cycles,
            world.rects().len()
        );
        prop_assert_eq!(summary.collisions, 0, "{} rectangles", world.rects().len());
    }
}
