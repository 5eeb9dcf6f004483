//! The robot's world as plane geometry: walls (line segments with a thickness), circles and
//! polygons; the distance from a point to each shape and to the whole world; and ray casting
//! (where a ray first meets a shape), which the simulated scanner is built on.
//!
//! Pure math: no samples, no transport, no allocation in any query. Shapes deserialize from the
//! scenario file (`[[walls]]`, `[[circles]]`, `[[polygons]]`, see `scenario`); their validity
//! (finite numbers, no degenerate shape) is checked by [`Wall::check`], [`Circle::check`] and
//! [`Polygon::check`], which name the offending field.
//!
//! Conventions:
//! - A **signed distance** is negative inside a shape (minus the depth to its boundary),
//!   zero on the boundary and positive outside. The **distance** is the signed one clamped at
//!   zero: how far the point is from the shape as a filled set.
//! - A world with no shape is infinitely far from every point; a ray meets nothing in it.
//! - A ray that starts inside (or on) a shape hits it at distance 0.
//!
//! [`SensorSettings`] describe a simulated 2D scanner over this geometry (`plant::Scanner`).

mod sensor;
mod shapes;

pub use sensor::{SensorSettings, MAX_BEAMS};
pub use shapes::{Circle, Polygon, ShapeFailure, Wall};

use serde::Deserialize;

/// How far from the origin (in x and in y) any place of a scenario may lie, and the longest
/// length it may give, in metres. Ten kilometres is more than any room or field this robot
/// drives in, and it keeps every product of a length with a bounded gain finite (1e308
/// once passed validation and overflowed in the planner).
pub const WORLD_LIMIT_M: f64 = 1.0e4;

/// A point of the plane, written `[x, y]` in a scenario file (exactly two numbers).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(try_from = "Vec<f64>")]
pub struct Point2 {
    pub x_m: f64,
    pub y_m: f64,
}

impl TryFrom<Vec<f64>> for Point2 {
    type Error = String;
    fn try_from(v: Vec<f64>) -> Result<Self, String> {
        match v[..] {
            [x_m, y_m] => Ok(Self { x_m, y_m }),
            _ => Err(format!(
                "a point is [x, y], two numbers; this one has {}",
                v.len()
            )),
        }
    }
}

impl From<[f64; 2]> for Point2 {
    fn from([x_m, y_m]: [f64; 2]) -> Self {
        Self { x_m, y_m }
    }
}

impl Point2 {
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self { x_m, y_m }
    }

    pub fn distance_m(self, other: Point2) -> f64 {
        (self.x_m - other.x_m).hypot(self.y_m - other.y_m)
    }

    pub fn is_finite(self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite()
    }

    fn sub(self, o: Point2) -> (f64, f64) {
        (self.x_m - o.x_m, self.y_m - o.y_m)
    }

    fn offset(self, dx: f64, dy: f64) -> Point2 {
        Point2::new(self.x_m + dx, self.y_m + dy)
    }
}

/// A half-line from `origin` along the unit vector (`dir_x`, `dir_y`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: Point2,
    dir_x: f64,
    dir_y: f64,
}

impl Ray {
    /// A ray from `origin` at angle `angle_rad` (counter-clockwise from the x axis).
    pub fn new(origin: Point2, angle_rad: f64) -> Self {
        let (dir_y, dir_x) = angle_rad.sin_cos();
        Self {
            origin,
            dir_x,
            dir_y,
        }
    }

    /// The unit direction (x, y).
    pub fn direction(&self) -> (f64, f64) {
        (self.dir_x, self.dir_y)
    }

    /// The point at distance `t_m` along the ray.
    pub fn at(&self, t_m: f64) -> Point2 {
        self.origin.offset(self.dir_x * t_m, self.dir_y * t_m)
    }

    /// The ray from `from` through `to`, with the distance between them; `None` when they are
    /// the same point (no direction).
    pub fn through(from: Point2, to: Point2) -> Option<(Self, f64)> {
        let (dx, dy) = to.sub(from);
        let len_m = dx.hypot(dy);
        (len_m > 0.0 && len_m.is_finite()).then(|| {
            (
                Self {
                    origin: from,
                    dir_x: dx / len_m,
                    dir_y: dy / len_m,
                },
                len_m,
            )
        })
    }
}

/// What every shape answers.
pub trait Shape {
    /// Negative inside, zero on the boundary, positive outside.
    fn signed_distance_m(&self, p: Point2) -> f64;

    /// The point of the (filled) shape closest to `p`; `p` itself when it is inside.
    fn closest_point(&self, p: Point2) -> Point2;

    /// Distance along the ray to its first meeting with the shape (0 when the ray starts
    /// inside or on it), or `None` when it never meets it.
    fn ray_cast_m(&self, ray: &Ray) -> Option<f64>;

    /// Distance along the ray at which a disc of `radius_m` centred on the ray first touches
    /// the shape (0 when it already touches or overlaps it at the origin), or `None` when it
    /// never does: a ray cast against the shape grown by the radius, so a disc moving along a
    /// segment is found at its first contact whatever the segment's length.
    fn disc_contact_m(&self, ray: &Ray, radius_m: f64) -> Option<f64>;

    /// The smallest signed distance from a point of segment `a`-`b` to the shape: how close a
    /// centre moving along the segment comes to it (exact for walls and circles; for a polygon
    /// the segment enters, minus the depth of the deeper end, 0 at least).
    fn segment_signed_distance_m(&self, a: Point2, b: Point2) -> f64;

    /// Distance from `p` to the shape as a filled set: 0 inside.
    fn distance_m(&self, p: Point2) -> f64 {
        self.signed_distance_m(p).max(0.0)
    }
}

/// All the obstacles of a mission as shapes. The scenario's point and circle `obstacles` are
/// among the circles here (a point obstacle is a circle of radius 0).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct World {
    pub walls: Vec<Wall>,
    pub circles: Vec<Circle>,
    pub polygons: Vec<Polygon>,
}

/// The shape of a world nearest to a point, as [`World::nearest`] finds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Nearest {
    pub signed_distance_m: f64,
    /// The closest point of that shape.
    pub point: Point2,
}

impl World {
    pub fn is_empty(&self) -> bool {
        self.walls.is_empty() && self.circles.is_empty() && self.polygons.is_empty()
    }

    /// Every shape, walls first, then circles, then polygons.
    pub fn shapes(&self) -> impl Iterator<Item = &dyn Shape> {
        self.walls
            .iter()
            .map(|w| w as &dyn Shape)
            .chain(self.circles.iter().map(|c| c as &dyn Shape))
            .chain(self.polygons.iter().map(|p| p as &dyn Shape))
    }

    /// The smallest signed distance over the shapes (negative when `p` is inside one);
    /// +infinity for an empty world.
    pub fn signed_distance_m(&self, p: Point2) -> f64 {
        self.shapes()
            .map(|s| s.signed_distance_m(p))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance from `p` to the nearest shape, 0 inside one; +infinity for an empty world.
    pub fn distance_m(&self, p: Point2) -> f64 {
        self.signed_distance_m(p).max(0.0)
    }

    /// The nearest shape's signed distance and closest point, or `None` for an empty world.
    pub fn nearest(&self, p: Point2) -> Option<Nearest> {
        let mut best: Option<(f64, &dyn Shape)> = None;
        for s in self.shapes() {
            let d = s.signed_distance_m(p);
            if best.is_none_or(|(b, _)| d < b) {
                best = Some((d, s));
            }
        }
        best.map(|(signed_distance_m, s)| Nearest {
            signed_distance_m,
            point: s.closest_point(p),
        })
    }

    /// How far a disc of `radius_m` moving straight from `from` to `to` gets before it first
    /// touches a shape: the distance from `from` (0 when it touches there already), or `None`
    /// when it reaches `to` without touching. Exact at any length of the move (no sampling),
    /// so no shape is jumped over however thin or fast. A move of zero length checks `from`.
    pub fn first_contact_m(&self, from: Point2, to: Point2, radius_m: f64) -> Option<f64> {
        let Some((ray, len_m)) = Ray::through(from, to) else {
            return (self.signed_distance_m(from) <= radius_m).then_some(0.0);
        };
        self.shapes()
            .filter_map(|s| s.disc_contact_m(&ray, radius_m))
            .fold(None, |best: Option<f64>, t| {
                Some(best.map_or(t, |b| b.min(t)))
            })
            .filter(|t| *t <= len_m)
    }

    /// The smallest signed distance from any point of segment `a`-`b` to the world (the
    /// clearance of a centre moving along it); +infinity for an empty world.
    pub fn segment_signed_distance_m(&self, a: Point2, b: Point2) -> f64 {
        self.shapes()
            .map(|s| s.segment_signed_distance_m(a, b))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance along the ray to the first shape it meets within `max_range_m`, or `None`.
    pub fn ray_cast_m(&self, ray: &Ray, max_range_m: f64) -> Option<f64> {
        self.shapes()
            .filter_map(|s| s.ray_cast_m(ray))
            .fold(None, |best: Option<f64>, t| {
                Some(best.map_or(t, |b| b.min(t)))
            })
            .filter(|t| *t <= max_range_m)
    }
}

#[cfg(test)]
mod tests;
