//! The three shapes and their geometry.

use crate::{Point2, Ray, Shape, WORLD_LIMIT_M};
use serde::Deserialize;

/// What a shape's check refuses: the field (relative to the shape, e.g. `points[2]`) and why.
pub type ShapeFailure = (String, String);

/// Determinants below this (in m²) count as parallel lines or a zero area.
const EPS: f64 = 1e-12;

fn cross(a: (f64, f64), b: (f64, f64)) -> f64 {
    a.0 * b.1 - a.1 * b.0
}

fn dot(a: (f64, f64), b: (f64, f64)) -> f64 {
    a.0 * b.0 + a.1 * b.1
}

/// The point of segment a-b closest to p.
fn closest_on_segment(p: Point2, a: Point2, b: Point2) -> Point2 {
    let e = b.sub(a);
    let len2 = dot(e, e);
    if len2 == 0.0 {
        return a;
    }
    let s = (dot(p.sub(a), e) / len2).clamp(0.0, 1.0);
    a.offset(e.0 * s, e.1 * s)
}

/// Distance along the ray to where it crosses segment a-b, if it does. A ray parallel to the
/// segment never crosses it (collinear overlap is left to the neighbouring edges or end caps).
fn ray_segment_m(ray: &Ray, a: Point2, b: Point2) -> Option<f64> {
    let d = ray.direction();
    let e = b.sub(a);
    let denom = cross(d, e);
    if denom.abs() < EPS {
        return None;
    }
    let ao = a.sub(ray.origin);
    let t = cross(ao, e) / denom;
    let s = cross(ao, d) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&s)).then_some(t)
}

/// Whether segments a-b and c-d cross or touch.
fn segments_meet(a: Point2, b: Point2, c: Point2, d: Point2) -> bool {
    let side = |p: Point2, q: Point2, r: Point2| cross(q.sub(p), r.sub(p));
    let (d1, d2) = (side(c, d, a), side(c, d, b));
    let (d3, d4) = (side(a, b, c), side(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    // Collinear or touching cases: an end on the other segment.
    let on = |p: Point2, q: Point2, r: Point2| p.distance_m(closest_on_segment(p, q, r)) == 0.0;
    on(a, c, d) || on(b, c, d) || on(c, a, b) || on(d, a, b)
}

/// The smallest distance between a point of segment a-b and a point of segment c-d.
fn segment_segment_distance_m(a: Point2, b: Point2, c: Point2, d: Point2) -> f64 {
    if segments_meet(a, b, c, d) {
        return 0.0;
    }
    let to_cd = |p: Point2| p.distance_m(closest_on_segment(p, c, d));
    let to_ab = |p: Point2| p.distance_m(closest_on_segment(p, a, b));
    to_cd(a).min(to_cd(b)).min(to_ab(c)).min(to_ab(d))
}

/// Distance along the ray to the circle's boundary (0 from inside), if it meets it.
fn ray_circle_m(ray: &Ray, centre: Point2, radius_m: f64) -> Option<f64> {
    let f = ray.origin.sub(centre);
    let c = dot(f, f) - radius_m * radius_m;
    if c <= 0.0 {
        return Some(0.0);
    }
    let b = dot(f, ray.direction());
    let disc = b * b - c;
    if disc < 0.0 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t >= 0.0).then_some(t)
}

fn finite_point(name: &str, p: Point2) -> Result<(), ShapeFailure> {
    if !p.is_finite() {
        return Err((
            name.to_string(),
            format!(
                "is [{}, {}]: both coordinates must be finite numbers",
                p.x_m, p.y_m
            ),
        ));
    }
    if p.x_m.abs() > WORLD_LIMIT_M || p.y_m.abs() > WORLD_LIMIT_M {
        return Err((
            name.to_string(),
            format!(
                "is [{}, {}]: coordinates must lie within ±{WORLD_LIMIT_M} m (the world's bound)",
                p.x_m, p.y_m
            ),
        ));
    }
    Ok(())
}

/// A length of a shape: finite, within the world's bound, and (`zero_ok`) 0 or more, else
/// greater than 0.
fn length(name: &str, v: f64, zero_ok: bool) -> Result<(), ShapeFailure> {
    let sign_ok = if zero_ok { v >= 0.0 } else { v > 0.0 };
    if v.is_finite() && sign_ok && v <= WORLD_LIMIT_M {
        return Ok(());
    }
    let floor = if zero_ok {
        "0 or more"
    } else {
        "greater than 0"
    };
    Err((
        name.to_string(),
        format!("is {v}: it must be a finite number, {floor}, at most {WORLD_LIMIT_M} m"),
    ))
}

/// A wall: every point within `thickness_m / 2` of the segment `from`-`to` (a capsule: its
/// ends are rounded, so walls that share an end point join without a gap).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Wall {
    pub from: Point2,
    pub to: Point2,
    /// The wall's full thickness; 0 is a line (still solid for collisions and rays).
    #[serde(default = "default_thickness_m")]
    pub thickness_m: f64,
}

fn default_thickness_m() -> f64 {
    Wall::DEFAULT_THICKNESS_M
}

impl Wall {
    /// The thickness when a file gives none: 5 cm, a board or a thin partition.
    pub const DEFAULT_THICKNESS_M: f64 = 0.05;

    pub fn new(from: Point2, to: Point2, thickness_m: f64) -> Self {
        Self {
            from,
            to,
            thickness_m,
        }
    }

    pub fn half_thickness_m(&self) -> f64 {
        0.5 * self.thickness_m
    }

    pub fn length_m(&self) -> f64 {
        self.from.distance_m(self.to)
    }

    /// Refuses non-finite numbers, a negative thickness and a zero-length wall.
    pub fn check(&self) -> Result<(), ShapeFailure> {
        finite_point("from", self.from)?;
        finite_point("to", self.to)?;
        length("thickness_m", self.thickness_m, true)?;
        if self.length_m() <= 0.0 {
            return Err((
                "to".into(),
                format!(
                    "is [{}, {}], the same point as `from`: a wall must have a length",
                    self.to.x_m, self.to.y_m
                ),
            ));
        }
        Ok(())
    }
}

impl Shape for Wall {
    fn signed_distance_m(&self, p: Point2) -> f64 {
        p.distance_m(closest_on_segment(p, self.from, self.to)) - self.half_thickness_m()
    }

    fn closest_point(&self, p: Point2) -> Point2 {
        let q = closest_on_segment(p, self.from, self.to);
        let d = p.distance_m(q);
        let r = self.half_thickness_m();
        if d <= r {
            return p;
        }
        let (dx, dy) = p.sub(q);
        q.offset(dx * r / d, dy * r / d)
    }

    fn ray_cast_m(&self, ray: &Ray) -> Option<f64> {
        if self.signed_distance_m(ray.origin) <= 0.0 {
            return Some(0.0);
        }
        let r = self.half_thickness_m();
        let (ex, ey) = self.to.sub(self.from);
        let len = ex.hypot(ey);
        // The unit normal times the half thickness: the capsule's two long sides.
        let (nx, ny) = (-ey / len * r, ex / len * r);
        [
            ray_segment_m(ray, self.from.offset(nx, ny), self.to.offset(nx, ny)),
            ray_segment_m(ray, self.from.offset(-nx, -ny), self.to.offset(-nx, -ny)),
            ray_circle_m(ray, self.from, r),
            ray_circle_m(ray, self.to, r),
        ]
        .into_iter()
        .flatten()
        .fold(None, |best: Option<f64>, t| {
            Some(best.map_or(t, |b| b.min(t)))
        })
    }

    fn disc_contact_m(&self, ray: &Ray, radius_m: f64) -> Option<f64> {
        Wall::new(self.from, self.to, self.thickness_m + 2.0 * radius_m).ray_cast_m(ray)
    }

    fn segment_signed_distance_m(&self, a: Point2, b: Point2) -> f64 {
        segment_segment_distance_m(a, b, self.from, self.to) - self.half_thickness_m()
    }
}

/// A solid disc.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Circle {
    pub centre: Point2,
    pub radius_m: f64,
}

impl Circle {
    pub fn new(centre: Point2, radius_m: f64) -> Self {
        Self { centre, radius_m }
    }

    /// Refuses non-finite numbers and a radius that is not above 0 (a point obstacle is an
    /// `[[obstacles]]` entry).
    pub fn check(&self) -> Result<(), ShapeFailure> {
        finite_point("centre", self.centre)?;
        length("radius_m", self.radius_m, false)?;
        Ok(())
    }
}

impl Shape for Circle {
    fn signed_distance_m(&self, p: Point2) -> f64 {
        p.distance_m(self.centre) - self.radius_m
    }

    fn closest_point(&self, p: Point2) -> Point2 {
        let d = p.distance_m(self.centre);
        if d <= self.radius_m {
            return p;
        }
        let (dx, dy) = p.sub(self.centre);
        self.centre
            .offset(dx * self.radius_m / d, dy * self.radius_m / d)
    }

    /// A point obstacle (radius 0) has no extent: no ray meets it, even one aimed exactly at
    /// it (only the body, which has a radius, collides with it).
    fn ray_cast_m(&self, ray: &Ray) -> Option<f64> {
        if self.radius_m <= 0.0 {
            return None;
        }
        ray_circle_m(ray, self.centre, self.radius_m)
    }

    fn disc_contact_m(&self, ray: &Ray, radius_m: f64) -> Option<f64> {
        ray_circle_m(ray, self.centre, self.radius_m + radius_m)
    }

    fn segment_signed_distance_m(&self, a: Point2, b: Point2) -> f64 {
        self.centre
            .distance_m(closest_on_segment(self.centre, a, b))
            - self.radius_m
    }
}

/// A solid simple polygon: its corners in order (either sense), the last joined to the first.
/// Inside is decided by the even-odd rule; a self-crossing outline is not refused, but its
/// inside is then what that rule says.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Polygon {
    pub points: Vec<Point2>,
}

impl Polygon {
    pub fn new(points: Vec<Point2>) -> Self {
        Self { points }
    }

    /// The edges, each as (start, end).
    pub fn edges(&self) -> impl Iterator<Item = (Point2, Point2)> + '_ {
        let n = self.points.len();
        (0..n).map(move |i| (self.points[i], self.points[(i + 1) % n]))
    }

    /// The enclosed area (shoelace formula), positive for counter-clockwise corners.
    pub fn signed_area_m2(&self) -> f64 {
        0.5 * self
            .edges()
            .map(|(a, b)| a.x_m * b.y_m - b.x_m * a.y_m)
            .sum::<f64>()
    }

    /// Even-odd point-in-polygon test.
    pub fn contains(&self, p: Point2) -> bool {
        let mut inside = false;
        for (a, b) in self.edges() {
            if (a.y_m > p.y_m) != (b.y_m > p.y_m) {
                let x = a.x_m + (p.y_m - a.y_m) / (b.y_m - a.y_m) * (b.x_m - a.x_m);
                if p.x_m < x {
                    inside = !inside;
                }
            }
        }
        inside
    }

    /// Refuses fewer than 3 corners, non-finite numbers and a zero area (corners on a line).
    pub fn check(&self) -> Result<(), ShapeFailure> {
        if self.points.len() < 3 {
            return Err((
                "points".into(),
                format!(
                    "has {} corner(s): a polygon needs at least 3",
                    self.points.len()
                ),
            ));
        }
        for (i, p) in self.points.iter().enumerate() {
            finite_point(&format!("points[{i}]"), *p)?;
        }
        if self.signed_area_m2().abs() < EPS {
            return Err((
                "points".into(),
                "enclose no area (the corners lie on one line)".into(),
            ));
        }
        Ok(())
    }

    fn boundary_distance_m(&self, p: Point2) -> (f64, Point2) {
        let mut best = (f64::INFINITY, p);
        for (a, b) in self.edges() {
            let q = closest_on_segment(p, a, b);
            let d = p.distance_m(q);
            if d < best.0 {
                best = (d, q);
            }
        }
        best
    }
}

impl Shape for Polygon {
    fn signed_distance_m(&self, p: Point2) -> f64 {
        let (d, _) = self.boundary_distance_m(p);
        if self.contains(p) {
            -d
        } else {
            d
        }
    }

    fn closest_point(&self, p: Point2) -> Point2 {
        if self.contains(p) {
            return p;
        }
        self.boundary_distance_m(p).1
    }

    fn ray_cast_m(&self, ray: &Ray) -> Option<f64> {
        if self.contains(ray.origin) {
            return Some(0.0);
        }
        self.edges()
            .filter_map(|(a, b)| ray_segment_m(ray, a, b))
            .fold(None, |best: Option<f64>, t| {
                Some(best.map_or(t, |b| b.min(t)))
            })
    }

    fn disc_contact_m(&self, ray: &Ray, radius_m: f64) -> Option<f64> {
        if self.contains(ray.origin) {
            return Some(0.0);
        }
        // Outside, the polygon grown by the radius is the union of its edges grown into
        // capsules (the inside is only reached through them).
        self.edges()
            .filter_map(|(a, b)| Wall::new(a, b, 2.0 * radius_m).ray_cast_m(ray))
            .fold(None, |best: Option<f64>, t| {
                Some(best.map_or(t, |b| b.min(t)))
            })
    }

    fn segment_signed_distance_m(&self, a: Point2, b: Point2) -> f64 {
        let ends = self.signed_distance_m(a).min(self.signed_distance_m(b));
        if ends <= 0.0 {
            return ends;
        }
        self.edges()
            .map(|(c, d)| segment_segment_distance_m(a, b, c, d))
            .fold(f64::INFINITY, f64::min)
    }
}
