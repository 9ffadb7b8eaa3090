//! The one geometry vocabulary every module uses: scalar, point, vector and rectangle types.
//!
//! World coordinates are metres in a right-handed frame (x east, y north, angles
//! counter-clockwise from +x), the frame the paper's Section 4 uses for the robot pose.

/// The scalar type of the public API (metres, seconds, radians, densities).
pub type Real = f64;

/// A point in the world frame, metres.
pub type Point2 = nalgebra::Point2<Real>;

/// A displacement in the world frame, metres.
pub type Vector2 = nalgebra::Vector2<Real>;

/// An axis-aligned rectangle `[min.x, max.x] x [min.y, max.y]` in the world frame, metres.
///
/// Built only through [`Rect::new`] or [`Rect::around`], so `min <= max` on both axes and every
/// corner is finite.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    min: Point2,
    max: Point2,
}

impl Rect {
    /// The rectangle spanned by two opposite corners, in any order.
    ///
    /// Returns `None` if a coordinate is NaN or infinite.
    ///
    /// ```
    /// use grovemap::{Point2, Rect};
    /// let r = Rect::new(Point2::new(2.0, 1.0), Point2::new(0.0, 3.0)).unwrap();
    /// assert_eq!(r.min(), Point2::new(0.0, 1.0));
    /// assert_eq!(r.area(), 4.0);
    /// ```
    pub fn new(a: Point2, b: Point2) -> Option<Self> {
        if !(a.x.is_finite() && a.y.is_finite() && b.x.is_finite() && b.y.is_finite()) {
            return None;
        }
        Some(Self {
            min: Point2::new(a.x.min(b.x), a.y.min(b.y)),
            max: Point2::new(a.x.max(b.x), a.y.max(b.y)),
        })
    }

    /// The rectangle `[c.x - half_x, c.x + half_x] x [c.y - half_y, c.y + half_y]`.
    ///
    /// Returns `None` if a value is not finite or a half-width is negative.
    pub fn around(c: Point2, half_x: Real, half_y: Real) -> Option<Self> {
        if !(half_x >= 0.0 && half_y >= 0.0) {
            return None;
        }
        Self::new(
            Point2::new(c.x - half_x, c.y - half_y),
            Point2::new(c.x + half_x, c.y + half_y),
        )
    }

    /// The corner with the smallest coordinates.
    pub fn min(&self) -> Point2 {
        self.min
    }

    /// The corner with the largest coordinates.
    pub fn max(&self) -> Point2 {
        self.max
    }

    /// Width along x, metres.
    pub fn width(&self) -> Real {
        self.max.x - self.min.x
    }

    /// Height along y, metres.
    pub fn height(&self) -> Real {
        self.max.y - self.min.y
    }

    /// Area, square metres.
    pub fn area(&self) -> Real {
        self.width() * self.height()
    }

    /// Whether `p` lies in the closed rectangle.
    pub fn contains(&self, p: Point2) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// The same rectangle grown by `dx` on the left and right and `dy` at the bottom and top.
    pub fn expanded(&self, dx: Real, dy: Real) -> Self {
        Self {
            min: Point2::new(self.min.x - dx, self.min.y - dy),
            max: Point2::new(self.max.x + dx, self.max.y + dy),
        }
    }
}

/// Wraps an angle to `(-pi, pi]`, radians.
///
/// ```
/// use grovemap::wrap_angle;
/// assert!((wrap_angle(3.0 * std::f64::consts::PI) - std::f64::consts::PI).abs() < 1e-12);
/// ```
pub fn wrap_angle(a_rad: Real) -> Real {
    use std::f64::consts::{PI, TAU};
    let r = (a_rad + PI).rem_euclid(TAU) - PI;
    if r == -PI { PI } else { r }
}
