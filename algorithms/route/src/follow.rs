//! Following a route: the carrot point the local field attracts towards.

use world::Point2;

/// A route being followed, and how far along it the robot has come. Built with room for the
/// longest route once; following allocates nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteFollower {
    waypoints: Vec<Point2>,
    /// The segment the robot was last projected on (`waypoints[segment]`-`waypoints[segment + 1]`).
    segment: usize,
}

impl RouteFollower {
    /// A follower with no route, with room for `capacity` waypoints.
    pub fn with_capacity(capacity: usize) -> Self {
        Self {
            waypoints: Vec::with_capacity(capacity),
            segment: 0,
        }
    }

    /// Take a new route (the robot starts again at its first segment). Allocates only when the
    /// route is longer than any before.
    pub fn set_route(&mut self, waypoints: &[Point2]) {
        self.waypoints.clear();
        self.waypoints.extend_from_slice(waypoints);
        self.segment = 0;
    }

    /// [`Self::set_route`] from points made on the way (a route read off a sample).
    pub fn set_route_points(&mut self, waypoints: impl IntoIterator<Item = Point2>) {
        self.waypoints.clear();
        self.waypoints.extend(waypoints);
        self.segment = 0;
    }

    pub fn waypoints(&self) -> &[Point2] {
        &self.waypoints
    }

    pub fn has_route(&self) -> bool {
        !self.waypoints.is_empty()
    }

    /// Project `position` on the route, ahead of where it was last (progress never goes back,
    /// so a route that folds on itself is followed in order), and return the carrot:
    /// `lookahead_m` further along the route, or its last point. `None` without a route.
    pub fn carrot(&mut self, position: Point2, lookahead_m: f64) -> Option<Point2> {
        let (segment, t) = self.project(position)?;
        self.segment = segment;
        Some(self.walk(segment, t, lookahead_m.max(0.0)))
    }

    /// [`Self::carrot`], and the length of route left from the robot's projection on it to its
    /// end (the progress a route-following robot makes, where the straight distance to the goal
    /// may grow on the way round).
    pub fn carrot_and_remaining(
        &mut self,
        position: Point2,
        lookahead_m: f64,
    ) -> Option<(Point2, f64)> {
        let (segment, t) = self.project(position)?;
        self.segment = segment;
        let carrot = self.walk(segment, t, lookahead_m.max(0.0));
        let mut from = self.point_on(segment, t);
        let mut remaining_m = 0.0;
        for &to in self.waypoints.iter().skip(segment + 1) {
            remaining_m += from.distance_m(to);
            from = to;
        }
        Some((carrot, remaining_m))
    }

    /// The distance from `position` to the route ahead of the robot (to decide that it has left
    /// the route and a replan is due); `None` without a route.
    pub fn distance_from_route_m(&self, position: Point2) -> Option<f64> {
        let (segment, t) = self.project(position)?;
        Some(position.distance_m(self.point_on(segment, t)))
    }

    /// The least cell-centre clearance on `grid` along the route ahead of `position`, leaving
    /// out the first `skip_m` of it (the cells around the robot itself, which drift or a fresh
    /// scan may put inside an obstacle's band: leaving them is the field's work, not a reason to
    /// replan); `None` without a route or with nothing left past `skip_m`. Allocates nothing.
    pub fn clearance_ahead_m(
        &self,
        grid: &crate::ClearanceGrid,
        position: Point2,
        skip_m: f64,
    ) -> Option<f64> {
        let (segment, t) = self.project(position)?;
        let spec = grid.spec();
        let mut from = self.point_on(segment, t);
        let mut skip_m = skip_m.max(0.0);
        let mut least: Option<f64> = None;
        for &to in self.waypoints.iter().skip(segment + 1) {
            let d = from.distance_m(to);
            if d <= skip_m {
                skip_m -= d;
                from = to;
                continue;
            }
            let k = skip_m / d;
            let a = Point2::new(
                from.x_m + (to.x_m - from.x_m) * k,
                from.y_m + (to.y_m - from.y_m) * k,
            );
            skip_m = 0.0;
            for c in crate::smooth::cells_on_segment(spec, a, to) {
                let m = grid.clearance_m(c);
                least = Some(least.map_or(m, |l: f64| l.min(m)));
            }
            from = to;
        }
        least
    }

    /// The nearest point of the segments from the current one on: (segment, fraction).
    fn project(&self, p: Point2) -> Option<(usize, f64)> {
        match self.waypoints.len() {
            0 => None,
            1 => Some((0, 0.0)),
            n => (self.segment.min(n - 2)..n - 1)
                .map(|i| (i, fraction_on(self.waypoints[i], self.waypoints[i + 1], p)))
                .min_by(|a, b| {
                    let da = p.distance_m(self.point_on(a.0, a.1));
                    let db = p.distance_m(self.point_on(b.0, b.1));
                    da.total_cmp(&db)
                }),
        }
    }

    fn point_on(&self, segment: usize, t: f64) -> Point2 {
        let a = self.waypoints[segment];
        let Some(&b) = self.waypoints.get(segment + 1) else {
            return a;
        };
        Point2::new(a.x_m + (b.x_m - a.x_m) * t, a.y_m + (b.y_m - a.y_m) * t)
    }

    /// The point `distance_m` along the route from (segment, t).
    fn walk(&self, segment: usize, t: f64, distance_m: f64) -> Point2 {
        let mut from = self.point_on(segment, t);
        let mut left_m = distance_m;
        for &to in self.waypoints.iter().skip(segment + 1) {
            let d = from.distance_m(to);
            if d >= left_m && d > 0.0 {
                let k = left_m / d;
                return Point2::new(
                    from.x_m + (to.x_m - from.x_m) * k,
                    from.y_m + (to.y_m - from.y_m) * k,
                );
            }
            left_m -= d;
            from = to;
        }
        from
    }
}

/// Where the projection of `p` on the segment `a`-`b` lies, as a fraction in [0, 1].
fn fraction_on(a: Point2, b: Point2, p: Point2) -> f64 {
    let (ux, uy) = (b.x_m - a.x_m, b.y_m - a.y_m);
    let len2 = ux * ux + uy * uy;
    if len2 == 0.0 {
        return 0.0;
    }
    (((p.x_m - a.x_m) * ux + (p.y_m - a.y_m) * uy) / len2).clamp(0.0, 1.0)
}
