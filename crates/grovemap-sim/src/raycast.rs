//! Ray casting against circles: a uniform grid over static circles traversed by a DDA, and the
//! brute-force oracle it is tested against.

use grovemap::{Point2, Real, Vector2};

use crate::error::{Result, SimError, positive};

/// A circle in the world frame: a trunk, a weed patch, a stool or a walking person.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre, world frame, metres.
    pub center: Point2,
    /// Radius, metres.
    pub radius_m: Real,
}

impl Circle {
    /// A circle at `center` with radius `radius_m`.
    pub const fn new(center: Point2, radius_m: Real) -> Self {
        Self { center, radius_m }
    }
}

/// The distance along a ray from `origin` in the unit direction `dir` to where it enters
/// `circle`, or `None` if it misses the circle or starts inside it (a sensor inside a circle
/// does not see that circle).
#[inline]
pub fn ray_circle(origin: Point2, dir: Vector2, circle: &Circle) -> Option<Real> {
    let ox = origin.x - circle.center.x;
    let oy = origin.y - circle.center.y;
    let b = ox * dir.x + oy * dir.y;
    let c = ox * ox + oy * oy - circle.radius_m * circle.radius_m;
    if c < 0.0 || b > 0.0 {
        // Inside, or outside and pointing away.
        return None;
    }
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    Some(-b - disc.sqrt())
}

/// The nearest hit of a ray among `circles` within `max_range_m`, by testing every circle:
/// the `O(n)` oracle for [`CircleGrid::cast`].
pub fn cast_brute_force(
    circles: &[Circle],
    origin: Point2,
    dir: Vector2,
    max_range_m: Real,
) -> Option<Real> {
    let mut best = Real::INFINITY;
    for c in circles {
        if let Some(t) = ray_circle(origin, dir, c)
            && t < best
        {
            best = t;
        }
    }
    (best <= max_range_m).then_some(best)
}

/// A uniform grid of square cells over a fixed set of circles, for fast ray casting.
///
/// Each circle is listed in every cell its bounding box overlaps (compressed rows: one offset
/// per cell, one `u32` per listing). [`CircleGrid::cast`] walks the cells the ray crosses in
/// order (the Amanatides-Woo DDA), tests the circles listed in each, and stops as soon as the
/// best hit so far is no farther than where the ray leaves the current cell: every point of a
/// circle lies in a cell that lists it, so no later cell can hold a nearer hit. The cost is the
/// number of cells crossed plus the circles listed in them, independent of the total count.
///
/// Invariant: the circles never change after construction (build a new grid instead).
///
/// ```
/// use grovemap::{Point2, Vector2};
/// use grovemap_sim::{Circle, CircleGrid};
/// let grid = CircleGrid::new(vec![Circle::new(Point2::new(5.0, 0.0), 0.5)], 1.0)?;
/// let t = grid.cast(Point2::new(0.0, 0.0), Vector2::new(1.0, 0.0), 30.0).unwrap();
/// assert!((t - 4.5).abs() < 1e-12);
/// assert_eq!(grid.cast(Point2::new(0.0, 0.0), Vector2::new(0.0, 1.0), 30.0), None);
/// # Ok::<(), grovemap_sim::SimError>(())
/// ```
#[derive(Debug, Clone)]
pub struct CircleGrid {
    circles: Vec<Circle>,
    min: Point2,
    cell_m: Real,
    inv_cell: Real,
    nx: usize,
    ny: usize,
    /// `cell_start[c]..cell_start[c + 1]` indexes `items` for cell `c = iy * nx + ix`.
    cell_start: Vec<u32>,
    items: Vec<u32>,
}

/// At most this many cells per grid (keeps memory bounded for sparse, far-flung circles).
const MAX_CELLS: usize = 1 << 24;

impl CircleGrid {
    /// A grid with square cells of side `cell_m` over the bounding box of `circles`.
    /// `O(n + cells)`.
    ///
    /// Errors: [`SimError::InvalidParameter`] for a cell size that is not positive, a circle
    /// with a non-finite centre or a negative or non-finite radius, more than `2^32` circles,
    /// or a bounding box that would need more than `2^24` cells.
    pub fn new(circles: Vec<Circle>, cell_m: Real) -> Result<Self> {
        positive("ray casting cell size", cell_m)?;
        if circles.len() > u32::MAX as usize {
            return Err(SimError::InvalidParameter {
                name: "circle count",
                value: circles.len() as f64,
                expected: "at most 2^32 circles",
            });
        }
        let (mut lo, mut hi) = (
            Point2::new(Real::INFINITY, Real::INFINITY),
            Point2::new(Real::NEG_INFINITY, Real::NEG_INFINITY),
        );
        for c in &circles {
            if !(c.center.x.is_finite()
                && c.center.y.is_finite()
                && c.radius_m.is_finite()
                && c.radius_m >= 0.0)
            {
                return Err(SimError::InvalidParameter {
                    name: "circle",
                    value: if c.radius_m.is_finite() {
                        c.center.x + c.center.y
                    } else {
                        c.radius_m
                    },
                    expected: "a finite centre and a finite radius >= 0",
                });
            }
            lo.x = lo.x.min(c.center.x - c.radius_m);
            lo.y = lo.y.min(c.center.y - c.radius_m);
            hi.x = hi.x.max(c.center.x + c.radius_m);
            hi.y = hi.y.max(c.center.y + c.radius_m);
        }
        if circles.is_empty() {
            lo = Point2::origin();
            hi = Point2::new(cell_m, cell_m);
        }
        let nx = (((hi.x - lo.x) / cell_m).floor() as usize).saturating_add(1);
        let ny = (((hi.y - lo.y) / cell_m).floor() as usize).saturating_add(1);
        if nx.saturating_mul(ny) > MAX_CELLS {
            return Err(SimError::InvalidParameter {
                name: "ray casting cell size",
                value: cell_m,
                expected: "a cell size giving at most 2^24 cells over the circles' bounding box",
            });
        }
        let mut grid = Self {
            circles,
            min: lo,
            cell_m,
            inv_cell: 1.0 / cell_m,
            nx,
            ny,
            cell_start: vec![0; nx * ny + 1],
            items: Vec::new(),
        };
        // Two passes: count the listings per cell, then fill.
        for c in &grid.circles {
            let (x0, x1, y0, y1) = grid.cell_span(c);
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    grid.cell_start[iy * nx + ix + 1] += 1;
                }
            }
        }
        for i in 0..nx * ny {
            grid.cell_start[i + 1] += grid.cell_start[i];
        }
        let mut fill: Vec<u32> = grid.cell_start[..nx * ny].to_vec();
        grid.items = vec![0; grid.cell_start[nx * ny] as usize];
        for (k, c) in grid.circles.iter().enumerate() {
            let (x0, x1, y0, y1) = grid.cell_span(c);
            for iy in y0..=y1 {
                for ix in x0..=x1 {
                    let cell = iy * nx + ix;
                    grid.items[fill[cell] as usize] = k as u32;
                    fill[cell] += 1;
                }
            }
        }
        Ok(grid)
    }

    fn cell_span(&self, c: &Circle) -> (usize, usize, usize, usize) {
        let cx = |x: Real| {
            (((x - self.min.x) * self.inv_cell).floor().max(0.0) as usize).min(self.nx - 1)
        };
        let cy = |y: Real| {
            (((y - self.min.y) * self.inv_cell).floor().max(0.0) as usize).min(self.ny - 1)
        };
        (
            cx(c.center.x - c.radius_m),
            cx(c.center.x + c.radius_m),
            cy(c.center.y - c.radius_m),
            cy(c.center.y + c.radius_m),
        )
    }

    /// The circles, in the order given to [`CircleGrid::new`].
    pub fn circles(&self) -> &[Circle] {
        &self.circles
    }

    /// The cell side, metres.
    pub fn cell_m(&self) -> Real {
        self.cell_m
    }

    /// The number of cells along x and y.
    pub fn dims(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// The distance along the ray from `origin` in the unit direction `dir` to the nearest
    /// circle it enters within `max_range_m`, or `None`. Circles containing `origin` are not
    /// seen. Same answer as [`cast_brute_force`] (up to floating-point ties).
    pub fn cast(&self, origin: Point2, dir: Vector2, max_range_m: Real) -> Option<Real> {
        // Clip the ray to the grid's box (slab method).
        let (bx0, by0) = (self.min.x, self.min.y);
        let (bx1, by1) = (
            bx0 + self.nx as Real * self.cell_m,
            by0 + self.ny as Real * self.cell_m,
        );
        let mut t0: Real = 0.0;
        let mut t1: Real = max_range_m;
        for (o, d, lo, hi) in [(origin.x, dir.x, bx0, bx1), (origin.y, dir.y, by0, by1)] {
            if d == 0.0 {
                if o < lo || o > hi {
                    return None;
                }
            } else {
                let inv = 1.0 / d;
                let (mut ta, mut tb) = ((lo - o) * inv, (hi - o) * inv);
                if ta > tb {
                    std::mem::swap(&mut ta, &mut tb);
                }
                t0 = t0.max(ta);
                t1 = t1.min(tb);
            }
        }
        if t0 > t1 || t0.is_nan() || t1.is_nan() {
            return None;
        }
        let px = origin.x + dir.x * t0;
        let py = origin.y + dir.y * t0;
        let fx = (px - bx0) * self.inv_cell;
        let fy = (py - by0) * self.inv_cell;
        let mut ix = (fx.floor().max(0.0) as usize).min(self.nx - 1) as isize;
        let mut iy = (fy.floor().max(0.0) as usize).min(self.ny - 1) as isize;
        let (step_x, mut t_max_x, t_delta_x) = axis_setup(origin.x, dir.x, bx0, ix, self.cell_m);
        let (step_y, mut t_max_y, t_delta_y) = axis_setup(origin.y, dir.y, by0, iy, self.cell_m);
        let mut best = Real::INFINITY;
        loop {
            let cell = iy as usize * self.nx + ix as usize;
            let (a, b) = (
                self.cell_start[cell] as usize,
                self.cell_start[cell + 1] as usize,
            );
            for &k in &self.items[a..b] {
                if let Some(t) = ray_circle(origin, dir, &self.circles[k as usize])
                    && t < best
                {
                    best = t;
                }
            }
            let t_exit = t_max_x.min(t_max_y);
            if best <= t_exit || t_exit > t1 {
                break;
            }
            if t_max_x < t_max_y {
                ix += step_x;
                if ix < 0 || ix >= self.nx as isize {
                    break;
                }
                t_max_x += t_delta_x;
            } else {
                iy += step_y;
                if iy < 0 || iy >= self.ny as isize {
                    break;
                }
                t_max_y += t_delta_y;
            }
        }
        (best <= max_range_m).then_some(best)
    }
}

/// DDA set-up along one axis: the step (-1, 0, +1), the ray parameter of the first cell
/// boundary crossed, and the parameter distance between boundaries.
#[inline]
fn axis_setup(o: Real, d: Real, lo: Real, i: isize, cell: Real) -> (isize, Real, Real) {
    if d > 0.0 {
        let boundary = lo + (i + 1) as Real * cell;
        (1, (boundary - o) / d, cell / d)
    } else if d < 0.0 {
        let boundary = lo + i as Real * cell;
        (-1, (boundary - o) / d, -cell / d)
    } else {
        (0, Real::INFINITY, Real::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starting_inside_a_circle_ignores_it() {
        let c = Circle::new(Point2::new(0.0, 0.0), 1.0);
        assert_eq!(
            ray_circle(Point2::origin(), Vector2::new(1.0, 0.0), &c),
            None
        );
        let grid = CircleGrid::new(vec![c, Circle::new(Point2::new(3.0, 0.0), 0.5)], 0.7).unwrap();
        let t = grid
            .cast(Point2::origin(), Vector2::new(1.0, 0.0), 30.0)
            .unwrap();
        assert!((t - 2.5).abs() < 1e-12);
    }

    #[test]
    fn rays_from_outside_the_grid_enter_it() {
        let grid = CircleGrid::new(vec![Circle::new(Point2::new(10.0, 10.0), 1.0)], 1.0).unwrap();
        let d = Vector2::new(1.0, 1.0).normalize();
        let t = grid.cast(Point2::new(0.0, 0.0), d, 30.0).unwrap();
        assert!((t - (200f64.sqrt() - 1.0)).abs() < 1e-9);
        assert_eq!(grid.cast(Point2::new(0.0, 0.0), d, 5.0), None);
        assert_eq!(grid.cast(Point2::new(0.0, 0.0), -d, 30.0), None);
    }

    #[test]
    fn empty_grid_never_hits() {
        let grid = CircleGrid::new(Vec::new(), 1.0).unwrap();
        assert_eq!(
            grid.cast(Point2::new(0.5, 0.5), Vector2::new(1.0, 0.0), 30.0),
            None
        );
    }
}
