//! Detours cut out of a traced streamline: where the streamline's own arc between two of its
//! points is much longer than the straight line between them and that line runs through open
//! cells of the same grid, the arc is replaced by the line.
//!
//! Why a streamline of Eq. 3 can loop: q_s is a point source, so the field leaves it in every
//! direction. When the robot stands beside an obstacle that lies between it and q_p (a goal
//! round the end of a wall, 0.9 m away), every open way out of the source cell points away
//! from q_p, and the streamline from there is a dipole's field line: it swings out through
//! Ω_s and comes back to q_p from the far side (one measured on the warehouse map ran 5.6 m
//! for a goal 0.85 m away, out of the 112 points the buffer holds). The cut is §2.3 case 2's
//! loop removal, done on the segment before it is driven rather than on the stored path after.
//!
//! Where it sits in DESIGN.md's flow: after [`super::trace`], in the control loop's trace
//! step, guided mode only (the paper's planner drives its streamlines as traced).
//!
//! # No-panic contract
//!
//! Nothing here panics or allocates: the search looks at most N² pairs of points and walks
//! its straight lines in at most [`MAX_STEPS`] half-cell moves in all (a line blocked near
//! its start costs little, so a blocked start does not use up the search); points are
//! written only through `get_mut`.

use super::move_is_open;
use crate::geometry::{Vec2, distance};
use crate::grid::LocalGrid;

/// An arc is a detour if it is longer than this many times its chord (plus [`SLACK_M`]): a
/// streamline bending round an obstacle has no open chord, and one easing round a corner
/// stays well under it.
pub const RATIO: f32 = 1.5;

/// The part of an arc that is never a detour, metres: half a metre of wriggle is the
/// follower's business, not a loop.
pub const SLACK_M: f32 = 0.5;

/// Most half-cell moves walked along chords for one streamline. On the emulated Cortex-M4F
/// the search costs about 45 k instructions a trace on the paper scenario, where it cuts
/// nothing (the trace phase's worst 132 k → 178 k): the pairs' arithmetic, not the walks.
pub const MAX_STEPS: usize = 4096;

/// Cuts the detours of `points` (a streamline traced on `grid`, first point q_s): from each
/// kept point, the farthest later point whose arc from it is a detour ([`RATIO`],
/// [`SLACK_M`]) and whose chord stays in open cells is kept next, and the points between are
/// dropped. The first and last points always stay. Returns the metres cut.
pub fn cut_detours<const W: usize, const H: usize, const N: usize>(
    grid: &LocalGrid<W, H>,
    points: &mut heapless::Vec<Vec2, N>,
) -> f32 {
    let n = points.len();
    if n < 3 {
        return 0.0;
    }
    // Arc length from the first point to each point.
    let mut arc = [0.0f32; N];
    for k in 1..n {
        let (Some(&a), Some(&b)) = (points.get(k - 1), points.get(k)) else { return 0.0 };
        let before = arc.get(k - 1).copied().unwrap_or(0.0);
        if let Some(s) = arc.get_mut(k) {
            *s = before + distance(a, b);
        }
    }
    let total = arc.get(n - 1).copied().unwrap_or(0.0);
    let mut budget = MAX_STEPS;
    let (mut i, mut write, mut kept_m) = (0usize, 1usize, 0.0f32);
    while i + 1 < n {
        let mut next = i + 1;
        let (Some(&p), Some(&s_i)) = (points.get(i), arc.get(i)) else { break };
        for j in (i + 2..n).rev() {
            let (Some(&q), Some(&s_j)) = (points.get(j), arc.get(j)) else { break };
            let along = s_j - s_i - SLACK_M;
            // Arcs only get shorter toward i.
            if along <= 0.0 || budget == 0 {
                break;
            }
            let chord = along / RATIO;
            if (q - p).norm_squared() >= chord * chord {
                continue;
            }
            if line_is_open(grid, p, q, &mut budget) {
                next = j;
                break;
            }
        }
        let (Some(&q), Some(&s_next)) = (points.get(next), arc.get(next)) else { break };
        kept_m += if next == i + 1 { s_next - s_i } else { distance(p, q) };
        // `write` ≤ i + 1 ≤ next: nothing still to be read is overwritten.
        if let Some(slot) = points.get_mut(write) {
            *slot = q;
        }
        write += 1;
        i = next;
    }
    points.truncate(write);
    (total - kept_m).max(0.0)
}

/// Whether the straight line `a`–`b` stays in open cells of `grid`, walked in half-cell moves
/// (each checked as the tracer checks its steps, corners included) taken from `budget`; false
/// once the budget runs out.
fn line_is_open<const W: usize, const H: usize>(
    grid: &LocalGrid<W, H>,
    a: Vec2,
    b: Vec2,
    budget: &mut usize,
) -> bool {
    let step = 0.5 * grid.cell_m();
    let n = libm::ceilf(distance(a, b) / step);
    if !n.is_finite() || n > MAX_STEPS as f32 {
        return false;
    }
    let n = (n as usize).max(1);
    let mut at = a;
    (1..=n).all(|k| {
        let Some(left) = budget.checked_sub(1) else { return false };
        *budget = left;
        let next = a + (b - a) * (k as f32 / n as f32);
        let open = move_is_open(grid, at, next);
        at = next;
        open
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::polyline_length;
    use crate::grid::CellKind;
    extern crate std;

    /// A 4 m × 4 m grid of 0.1 m cells, all open, with the cells of `walls` (min, max
    /// corners) made obstacles.
    fn grid(walls: &[(Vec2, Vec2)]) -> LocalGrid<40, 40> {
        let mut g = LocalGrid::<40, 40>::new(0.1).unwrap();
        g.recentre(Vec2::new(2.0, 2.0));
        for row in 0..40 {
            for col in 0..40 {
                let c = g.cell(col, row).unwrap();
                let p = g.centre(c);
                let wall = walls
                    .iter()
                    .any(|(lo, hi)| p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y);
                g.set_kind(c, if wall { CellKind::Obstacle } else { CellKind::Free });
            }
        }
        g
    }

    /// Points every 0.05 m along straight pieces through `corners`.
    fn polyline<const N: usize>(corners: &[Vec2]) -> heapless::Vec<Vec2, N> {
        let mut out = heapless::Vec::new();
        out.push(corners[0]).unwrap();
        for w in corners.windows(2) {
            let n = libm::ceilf(distance(w[0], w[1]) / 0.05) as usize;
            for k in 1..=n {
                out.push(w[0] + (w[1] - w[0]) * (k as f32 / n as f32)).unwrap();
            }
        }
        out
    }

    #[test]
    fn a_loop_through_open_space_is_cut_to_its_chord() {
        let g = grid(&[]);
        // Out 1.2 m and back beside the way out, then on 0.8 m: a loop whose chord is open.
        let corners = [
            Vec2::new(1.0, 2.0),
            Vec2::new(1.0, 3.2),
            Vec2::new(1.4, 3.2),
            Vec2::new(1.4, 2.0),
            Vec2::new(2.2, 2.0),
        ];
        let mut line = polyline::<128>(&corners);
        let before = polyline_length(&line);
        let cut = cut_detours(&g, &mut line);
        let after = polyline_length(&line);
        assert!((before - after - cut).abs() < 1e-3, "{before} {after} {cut}");
        assert!(after < 1.25, "a 1.2 m chord is what is left, not {after} m");
        assert_eq!(line.first(), Some(&corners[0]));
        assert_eq!(line.last(), Some(&corners[4]));
    }

    /// The line through `corners` on `g` comes out of the cut point for point, nothing cut.
    fn assert_kept(g: &LocalGrid<40, 40>, corners: &[Vec2]) {
        let mut line = polyline::<128>(corners);
        let before = line.clone();
        assert_eq!(cut_detours(g, &mut line), 0.0);
        assert_eq!(line, before);
    }

    #[test]
    fn an_arc_round_an_obstacle_is_kept() {
        // A wall between the ends: the arc round it has no open chord.
        let g = grid(&[(Vec2::new(1.75, 0.5), Vec2::new(2.25, 3.0))]);
        assert_kept(
            &g,
            &[Vec2::new(1.2, 2.0), Vec2::new(1.2, 3.5), Vec2::new(2.8, 3.5), Vec2::new(2.8, 2.0)],
        );
    }

    #[test]
    fn a_gentle_bend_is_kept_point_for_point() {
        let corners = [Vec2::new(0.5, 0.5), Vec2::new(2.0, 1.5), Vec2::new(3.5, 1.0)];
        assert_kept(&grid(&[]), &corners);
    }

    #[test]
    fn two_points_are_left_alone() {
        let g = grid(&[]);
        let mut two: heapless::Vec<Vec2, 4> = heapless::Vec::new();
        two.extend([Vec2::new(1.0, 1.0), Vec2::new(1.5, 1.0)]);
        assert_eq!(cut_detours(&g, &mut two), 0.0);
        assert_eq!(two.len(), 2);
    }

    proptest::proptest! {
        /// On random walls and random wandering lines: what is left is the line's own points
        /// in order, from its first to its last, no longer than it was, and every new chord
        /// stays in open cells.
        #[test]
        fn a_cut_line_keeps_its_ends_and_its_own_points_and_is_open(
            walls in proptest::collection::vec((0.0f32..4.0, 0.0f32..4.0), 0..6),
            turns in proptest::collection::vec(-3.2f32..3.2, 1..12),
            start in (0.2f32..3.8, 0.2f32..3.8),
        ) {
            let boxes: std::vec::Vec<_> = walls
                .iter()
                .map(|&(x, y)| (Vec2::new(x, y), Vec2::new(x + 0.4, y + 0.4)))
                .collect();
            let g = grid(&boxes);
            // A wander of 0.05 m steps, turning at random, ended where it would leave the
            // open cells.
            let mut line: heapless::Vec<Vec2, 112> = heapless::Vec::new();
            let mut p = Vec2::new(start.0, start.1);
            let mut heading = 0.0f32;
            line.push(p).unwrap();
            'walk: for t in &turns {
                heading += t;
                for _ in 0..10 {
                    let q = p + Vec2::new(libm::cosf(heading), libm::sinf(heading)) * 0.05;
                    if !move_is_open(&g, p, q) || line.push(q).is_err() {
                        break 'walk;
                    }
                    p = q;
                }
            }
            let before = line.clone();
            let cut = cut_detours(&g, &mut line);
            proptest::prop_assert_eq!(line.first(), before.first());
            proptest::prop_assert_eq!(line.last(), before.last());
            let (len_before, len_after) = (polyline_length(&before), polyline_length(&line));
            proptest::prop_assert!(len_after <= len_before + 1e-3);
            proptest::prop_assert!((len_before - len_after - cut).abs() < 1e-2);
            let mut from = 0usize;
            for w in line.windows(2) {
                let k = before[from..].iter().position(|q| *q == w[1]);
                proptest::prop_assert!(k.is_some(), "a point not on the line");
                let k = from + k.unwrap();
                if k > from + 1 {
                    let mut unbounded = usize::MAX;
                    proptest::prop_assert!(line_is_open(&g, w[0], w[1], &mut unbounded));
                }
                from = k;
            }
        }
    }
}
