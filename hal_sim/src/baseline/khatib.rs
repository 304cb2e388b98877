//! Khatib's attractive/repulsive potential field (1985; the paper's Fig. 1) with fixed-step
//! gradient descent: the classical local-minimum trap.
//!
//! Where it sits: inside [`crate::baseline`]. `U = U_att + U_rep`, `U_att = ½ζd²` (conic,
//! `ζ d* d − ½ζd*²`, beyond `d*`) with d the distance to the goal, `U_rep = ½η(1/ρ − 1/ρ₀)²`
//! for ρ ≤ ρ₀ with ρ the gap between the robot's disk and the nearest obstacle; the descent
//! takes steps of [`BaselineConfig::step_m`] down a central-difference gradient and is stuck
//! when it makes less than [`BaselineConfig::stuck_progress_m`] of net progress over
//! [`BaselineConfig::stuck_window`] steps.

use firmware::Vec2;

use super::{Baseline, BaselineConfig, BaselineRun};
use crate::report::Outcome;
use crate::world::World;

/// Step of the central-difference gradient, metres.
const GRADIENT_STEP_M: f32 = 0.01;

/// Khatib's attractive/repulsive potential at `p` (see the module doc).
pub fn khatib_potential(world: &World<'_>, goal: Vec2, p: Vec2, cfg: &BaselineConfig) -> f64 {
    let d = f64::from((p - goal).norm());
    let (zeta, d_star) = (f64::from(cfg.zeta), f64::from(cfg.d_star_m));
    let att = if d <= d_star {
        0.5 * zeta * d * d
    } else {
        zeta * d_star * d - 0.5 * zeta * d_star * d_star
    };
    let rho = f64::from(world.clearance(p) - cfg.radius_m).max(1e-3);
    let rho0 = f64::from(cfg.rho0_m);
    let rep =
        if rho <= rho0 { 0.5 * f64::from(cfg.eta) * (1.0 / rho - 1.0 / rho0).powi(2) } else { 0.0 };
    att + rep
}

/// Khatib's field with fixed-step gradient descent from `start`: `reached` within the goal
/// tolerance, `stuck` at a local minimum (no net progress over the window), `timeout` after
/// `max_steps`.
pub fn attractive_repulsive(
    world: &World<'_>,
    start: Vec2,
    goal: Vec2,
    cfg: &BaselineConfig,
) -> BaselineRun {
    let h = GRADIENT_STEP_M;
    let mut p = start;
    let mut path = vec![p];
    let window = cfg.stuck_window.max(1) as usize;
    let mut outcome = Outcome::Timeout;
    let mut steps = 0u64;
    let mut note = format!("no goal after {} steps", cfg.max_steps);
    for _ in 0..cfg.max_steps {
        if (p - goal).norm() <= cfg.goal_tolerance_m {
            outcome = Outcome::Reached;
            note = "descent reached the goal".to_string();
            break;
        }
        let u = |q: Vec2| khatib_potential(world, goal, q, cfg);
        let gx = (u(p + Vec2::new(h, 0.0)) - u(p - Vec2::new(h, 0.0))) / f64::from(2.0 * h);
        let gy = (u(p + Vec2::new(0.0, h)) - u(p - Vec2::new(0.0, h))) / f64::from(2.0 * h);
        let g = gx.hypot(gy);
        if g < 1e-12 {
            outcome = Outcome::Stuck;
            note = format!("zero gradient at ({:.2}, {:.2})", p.x, p.y);
            break;
        }
        let dir = Vec2::new((-gx / g) as f32, (-gy / g) as f32);
        let to_goal = (goal - p).norm();
        p += dir * cfg.step_m.min(to_goal);
        steps += 1;
        path.push(p);
        if path.len() > window {
            let back = path[path.len() - 1 - window];
            if (p - back).norm() < cfg.stuck_progress_m {
                outcome = Outcome::Stuck;
                note = format!(
                    "local minimum near ({:.2}, {:.2}), {:.2} m from the goal",
                    p.x,
                    p.y,
                    (p - goal).norm()
                );
                break;
            }
        }
    }
    let name = Baseline::AttractiveRepulsive.name();
    BaselineRun { name, outcome, path, steps, sweeps: 0, note }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Rect;

    #[test]
    fn khatib_is_trapped_in_a_u_facing_the_goal() {
        // A U open to the west, the goal east of its base: the descent runs into the pocket.
        let room = || World::new(Vec2::new(12.0, 12.0)).unwrap_or_else(|e| panic!("{e}"));
        let mut w = room();
        for r in [
            Rect { corner: Vec2::new(4.0, 4.0), length_m: 4.0, width_m: 0.3, heading_rad: 0.0 },
            Rect { corner: Vec2::new(4.0, 7.7), length_m: 4.0, width_m: 0.3, heading_rad: 0.0 },
            Rect {
                corner: Vec2::new(7.7, 4.0),
                length_m: 4.0,
                width_m: 0.3,
                heading_rad: core::f32::consts::FRAC_PI_2,
            },
        ] {
            w.add_rect(r).unwrap_or_else(|e| panic!("{e}"));
        }
        let cfg = BaselineConfig::default();
        let run = attractive_repulsive(&w, Vec2::new(2.0, 6.0), Vec2::new(10.5, 6.0), &cfg);
        assert_eq!(run.outcome, Outcome::Stuck, "{}", run.note);
        let free = attractive_repulsive(&room(), Vec2::new(2.0, 6.0), Vec2::new(10.5, 6.0), &cfg);
        assert_eq!(free.outcome, Outcome::Reached, "{}", free.note);
    }
}
