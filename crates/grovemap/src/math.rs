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

    /// The same rectangle grown by `dx` on the left and right and `dy` at the bottom and top
    /// (shrunk by a negative one).
    ///
    /// Returns `None` if a corner would not be finite, or a shrink would turn the rectangle
    /// inside out (`dx < -width / 2` or `dy < -height / 2`).
    ///
    /// ```
    /// use grovemap::{Point2, Rect};
    /// let r = Rect::new(Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)).unwrap();
    /// assert_eq!(r.expanded(1.0, 0.0).unwrap().width(), 3.0);
    /// assert_eq!(r.expanded(-0.5, -0.5).unwrap().area(), 0.0);
    /// assert!(r.expanded(-2.0, 0.0).is_none() && r.expanded(f64::NAN, 0.0).is_none());
    /// ```
    pub fn expanded(&self, dx: Real, dy: Real) -> Option<Self> {
        let (min, max) = (
            Point2::new(self.min.x - dx, self.min.y - dy),
            Point2::new(self.max.x + dx, self.max.y + dy),
        );
        if !(min.x <= max.x && min.y <= max.y) {
            return None;
        }
        Self::new(min, max)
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

/// A rigid pose in the plane: a position, metres, and a heading, radians counter-clockwise
/// from +x.
///
/// The paper's vehicle state `x_t = [x_{t,x}, x_{t,y}, x_{t,theta}]^T` (Section 4); also the
/// mounting of a sensor in the robot frame (`x` forward, `y` to the left). The heading is kept
/// as given (not wrapped); [`Pose2::wrapped`] wraps it to `(-pi, pi]`.
///
/// ```
/// use grovemap::{Point2, Pose2};
/// let robot = Pose2::new(10.0, 2.0, std::f64::consts::FRAC_PI_2); // facing +y
/// // A point 1 m ahead of the robot, in the world frame:
/// let p = robot.transform_point(Point2::new(1.0, 0.0));
/// assert!((p - Point2::new(10.0, 3.0)).norm() < 1e-12);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Position along x, metres.
    pub x_m: Real,
    /// Position along y, metres.
    pub y_m: Real,
    /// Heading, radians counter-clockwise from +x.
    pub theta_rad: Real,
}

impl Pose2 {
    /// The pose at `(x_m, y_m)` with heading `theta_rad`.
    pub const fn new(x_m: Real, y_m: Real, theta_rad: Real) -> Self {
        Self {
            x_m,
            y_m,
            theta_rad,
        }
    }

    /// The identity pose: at the origin, facing +x.
    pub const fn identity() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }

    /// The position as a point.
    pub fn position(&self) -> Point2 {
        Point2::new(self.x_m, self.y_m)
    }

    /// Whether all three components are finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_finite()
    }

    /// The same pose with its heading wrapped to `(-pi, pi]` by [`wrap_angle`].
    pub fn wrapped(&self) -> Self {
        Self::new(self.x_m, self.y_m, wrap_angle(self.theta_rad))
    }

    /// Maps a point from this pose's frame to the parent frame: `t + R(theta) p_local`.
    pub fn transform_point(&self, p_local: Point2) -> Point2 {
        let (s, c) = self.theta_rad.sin_cos();
        Point2::new(
            self.x_m + c * p_local.x - s * p_local.y,
            self.y_m + s * p_local.x + c * p_local.y,
        )
    }

    /// Maps a point from the parent frame into this pose's frame: `R(theta)^T (p - t)`.
    pub fn inverse_transform_point(&self, p: Point2) -> Point2 {
        let (s, c) = self.theta_rad.sin_cos();
        let (dx, dy) = (p.x - self.x_m, p.y - self.y_m);
        Point2::new(c * dx + s * dy, -s * dx + c * dy)
    }

    /// The composition `self * local`: the pose, in the parent frame, of a frame given as
    /// `local` in this pose's frame (for example the sensor's world pose from the robot's world
    /// pose and the sensor mounting). Headings add without wrapping.
    ///
    /// ```
    /// use grovemap::Pose2;
    /// let robot = Pose2::new(1.0, 0.0, std::f64::consts::PI);
    /// let mount = Pose2::new(0.5, 0.0, 0.0); // 0.5 m ahead of the robot's centre
    /// let sensor = robot.compose(&mount);
    /// assert!((sensor.x_m - 0.5).abs() < 1e-12 && sensor.y_m.abs() < 1e-12);
    /// ```
    pub fn compose(&self, local: &Pose2) -> Pose2 {
        let p = self.transform_point(local.position());
        Pose2::new(p.x, p.y, self.theta_rad + local.theta_rad)
    }
}
