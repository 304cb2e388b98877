//! The world rasterised into configuration space: the grid the optimal-length reference
//! searches.
//!
//! Where it sits: inside [`crate::baseline`], under [`super::theta_star`]. A cell is blocked
//! when a disk of radius δ at its centre touches an obstacle or the outer wall; outside the
//! raster counts as blocked. Line of sight is an Amanatides–Woo traversal over the blocked
//! cells that refuses to squeeze between two cells meeting at a corner.

use firmware::Vec2;

use crate::world::World;

/// The world on a square raster: a cell is blocked when a disk of radius δ at its centre
/// touches an obstacle or the outer wall.
#[derive(Clone, Debug)]
pub struct Raster {
    origin: [f64; 2],
    cell_m: f64,
    width: usize,
    height: usize,
    blocked: Vec<bool>,
}

impl Raster {
    /// `world` rasterised at `cell_m` with obstacles inflated by `radius_m`.
    pub fn of_world(world: &World<'_>, radius_m: f32, cell_m: f32) -> Self {
        let (min, max) = (world.min(), world.max());
        let cell = f64::from(cell_m.max(1e-3));
        let width = ((f64::from(max.x - min.x) / cell).ceil() as usize).max(1);
        let height = ((f64::from(max.y - min.y) / cell).ceil() as usize).max(1);
        let mut r = Self {
            origin: [f64::from(min.x), f64::from(min.y)],
            cell_m: cell,
            width,
            height,
            blocked: vec![false; width * height],
        };
        for row in 0..height {
            for col in 0..width {
                let c = r.centre(col, row);
                r.blocked[row * width + col] = world.disk_collides(c, radius_m);
            }
        }
        r
    }

    /// Columns and rows.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Cell size, metres.
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Whether the cell (col, row) lies on the raster.
    pub fn contains(&self, (col, row): (i64, i64)) -> bool {
        col >= 0 && row >= 0 && col < self.width as i64 && row < self.height as i64
    }

    /// Whether (col, row) is blocked (outside counts as blocked).
    pub fn is_blocked(&self, col: i64, row: i64) -> bool {
        if !self.contains((col, row)) {
            return true;
        }
        self.blocked[row as usize * self.width + col as usize]
    }

    /// Share of cells that are free.
    pub fn free_fraction(&self) -> f64 {
        self.blocked.iter().filter(|b| !**b).count() as f64 / self.blocked.len().max(1) as f64
    }

    /// Centre of (col, row) in the world.
    pub fn centre(&self, col: usize, row: usize) -> Vec2 {
        Vec2::new(
            (self.origin[0] + (col as f64 + 0.5) * self.cell_m) as f32,
            (self.origin[1] + (row as f64 + 0.5) * self.cell_m) as f32,
        )
    }

    /// The cell containing `p` (may lie outside the raster).
    pub fn cell_of(&self, p: Vec2) -> (i64, i64) {
        (
            ((f64::from(p.x) - self.origin[0]) / self.cell_m).floor() as i64,
            ((f64::from(p.y) - self.origin[1]) / self.cell_m).floor() as i64,
        )
    }

    /// Whether every cell the segment `a`–`b` passes through is free, apart from the cells
    /// listed in `allow` (the start and goal cells, which may touch the inflation).
    /// Amanatides–Woo traversal; a step through a grid vertex checks both side cells.
    pub fn line_of_sight(&self, a: Vec2, b: Vec2, allow: &[(i64, i64)]) -> bool {
        let free = |c: (i64, i64)| allow.contains(&c) || !self.is_blocked(c.0, c.1);
        let to = |p: Vec2| {
            [
                (f64::from(p.x) - self.origin[0]) / self.cell_m,
                (f64::from(p.y) - self.origin[1]) / self.cell_m,
            ]
        };
        let (pa, pb) = (to(a), to(b));
        let (mut cx, mut cy) = (pa[0].floor() as i64, pa[1].floor() as i64);
        let (ex, ey) = (pb[0].floor() as i64, pb[1].floor() as i64);
        let d = [pb[0] - pa[0], pb[1] - pa[1]];
        let step = |v: f64| if v > 0.0 { 1 } else { -1 };
        let (sx, sy) = (step(d[0]), step(d[1]));
        let next = |p: f64, c: i64, dv: f64| {
            if dv == 0.0 {
                f64::INFINITY
            } else {
                let edge = if dv > 0.0 { (c + 1) as f64 } else { c as f64 };
                (edge - p) / dv
            }
        };
        let mut tx = next(pa[0], cx, d[0]);
        let mut ty = next(pa[1], cy, d[1]);
        let dtx = if d[0] == 0.0 { f64::INFINITY } else { 1.0 / d[0].abs() };
        let dty = if d[1] == 0.0 { f64::INFINITY } else { 1.0 / d[1].abs() };
        if !free((cx, cy)) {
            return false;
        }
        let limit = (ex - cx).abs() + (ey - cy).abs() + 2;
        for _ in 0..limit {
            if (cx, cy) == (ex, ey) {
                return true;
            }
            if (tx - ty).abs() < 1e-12 {
                // Through a vertex: both side cells must be free (no squeezing between corners).
                if !free((cx + sx, cy)) || !free((cx, cy + sy)) {
                    return false;
                }
                cx += sx;
                cy += sy;
                tx += dtx;
                ty += dty;
            } else if tx < ty {
                cx += sx;
                tx += dtx;
            } else {
                cy += sy;
                ty += dty;
            }
            if !free((cx, cy)) {
                return false;
            }
        }
        (cx, cy) == (ex, ey)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_of_sight_is_blocked_by_a_blocked_cell_and_by_a_corner_squeeze() {
        let mut r = Raster {
            origin: [0.0, 0.0],
            cell_m: 1.0,
            width: 4,
            height: 4,
            blocked: vec![false; 16],
        };
        assert!(r.line_of_sight(Vec2::new(0.5, 0.5), Vec2::new(3.5, 3.5), &[]));
        r.blocked[4 + 2] = true; // (2, 1)
        r.blocked[2 * 4 + 1] = true; // (1, 2)
        // The diagonal passes exactly through the vertex (2, 2) between the two blocked cells.
        assert!(!r.line_of_sight(Vec2::new(0.5, 0.5), Vec2::new(3.5, 3.5), &[]));
        assert!(r.line_of_sight(Vec2::new(0.5, 0.5), Vec2::new(3.5, 0.5), &[]));
    }
}
