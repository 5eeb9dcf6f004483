//! A* over the clearance grid, then the path smoothed.

use crate::astar::GridSearch;
use crate::grid::{Cell, ClearanceGrid, GridSpec};
use crate::smooth::smooth_into;
use world::Point2;

/// How the route treats the body and what it prefers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteSettings {
    /// The radius of the circle that holds the robot: a cell whose centre is this close to an
    /// obstacle is blocked (the body would touch it there).
    pub body_radius_m: f64,
    /// Clearance wanted beyond the body, for odometry drift and the local field's swing: cells
    /// inside it are passable at a cost, so a gap narrower than body + margin on both sides is
    /// still used when it is the only way.
    pub margin_m: f64,
    /// How many times a clear step's cost a step into a tight cell costs (a whole number, so
    /// the search's costs stay exact integers).
    pub tight_cost_factor: u32,
}

impl Default for RouteSettings {
    fn default() -> Self {
        Self {
            body_radius_m: 0.10,
            margin_m: 0.10,
            tight_cost_factor: 5,
        }
    }
}

impl RouteSettings {
    /// The clearance below which a cell is tight.
    pub fn comfortable_m(&self) -> f64 {
        self.body_radius_m + self.margin_m
    }
}

/// A route from the start to the goal: straight segments between `waypoints` (the first is the
/// start, the last the goal).
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    pub waypoints: Vec<Point2>,
    pub length_m: f64,
    /// The smallest cell-centre clearance along the smoothed route (the true clearance of the
    /// segments is at least this minus half a cell's diagonal, and always more than the body's
    /// radius: a cell is passable only when all of it clears the body).
    pub min_clearance_m: f64,
    /// How many cells A* expanded (the cost of the search).
    pub expanded_cells: usize,
}

/// Why there is no route.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RouteError {
    #[error("the {what} ({x_m:.3}, {y_m:.3}) is outside the route grid")]
    OutsideGrid {
        what: &'static str,
        x_m: f64,
        y_m: f64,
    },
    #[error(
        "the goal ({x_m:.3}, {y_m:.3}) is {clearance_m:.3} m from an obstacle, less than the \
         body radius {body_radius_m} m: the robot cannot stand there"
    )]
    GoalBlocked {
        x_m: f64,
        y_m: f64,
        clearance_m: f64,
        body_radius_m: f64,
    },
    #[error(
        "no path from the start to the goal clears the body ({body_radius_m} m radius): every way \
         is blocked ({expanded_cells} cells searched)"
    )]
    NoPath {
        body_radius_m: f64,
        expanded_cells: usize,
    },
}

/// Plan a route on `grid` from `start` to `goal`, with fresh buffers (see [`plan_route_with`]
/// to reuse them). The start cell is taken as it is, even when
/// it is blocked (the robot is where it is; it leaves through passable neighbours); the goal
/// must be passable.
pub fn plan_route(
    grid: &ClearanceGrid,
    start: Point2,
    goal: Point2,
    settings: &RouteSettings,
) -> Result<Route, RouteError> {
    plan_route_with(&mut GridSearch::new(), grid, start, goal, settings)
}

/// [`plan_route`] with the search's buffers kept in `search`: a replan on a grid no larger than
/// the last allocates only the route's waypoints.
pub fn plan_route_with(
    search: &mut GridSearch,
    grid: &ClearanceGrid,
    start: Point2,
    goal: Point2,
    settings: &RouteSettings,
) -> Result<Route, RouteError> {
    let mut points = Vec::new();
    let mut waypoints = Vec::new();
    let facts = plan_into(
        search,
        grid,
        start,
        goal,
        settings,
        &mut points,
        &mut waypoints,
    )?;
    Ok(Route {
        waypoints,
        length_m: facts.length_m,
        min_clearance_m: facts.min_clearance_m,
        expanded_cells: facts.expanded_cells,
    })
}

/// What a plan found, beside its waypoints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RouteFacts {
    pub length_m: f64,
    /// As [`Route::min_clearance_m`].
    pub min_clearance_m: f64,
    pub expanded_cells: usize,
}

/// A planner that keeps every buffer between replans: once they have grown to the grid and the
/// longest route, a replan allocates nothing (the route stage replans inside the cycle).
#[derive(Debug, Clone, Default)]
pub struct Replanner {
    search: GridSearch,
    path: Vec<Point2>,
    waypoints: Vec<Point2>,
}

impl Replanner {
    /// Buffers for a grid of `cells` cells and routes of up to `points` grid steps.
    pub fn with_capacity(cells: usize, points: usize) -> Self {
        Self {
            search: GridSearch::with_cells(cells),
            path: Vec::with_capacity(points),
            waypoints: Vec::with_capacity(points),
        }
    }

    /// Plan as [`plan_route`] does. When that finds no path from a start inside the blocked
    /// band around an obstacle (odometry drift, or an obstacle just seen beside the robot), the
    /// start is left by a straight step to the nearest passable cell within `body_radius_m +
    /// margin_m`, so that standing a cell too close is not taken for "no way to the goal".
    pub fn plan(
        &mut self,
        grid: &ClearanceGrid,
        start: Point2,
        goal: Point2,
        settings: &RouteSettings,
    ) -> Result<RouteFacts, RouteError> {
        let direct = plan_into(
            &mut self.search,
            grid,
            start,
            goal,
            settings,
            &mut self.path,
            &mut self.waypoints,
        );
        let start_blocked = grid
            .spec()
            .cell_of(start)
            .is_some_and(|c| !crate::astar::passable(grid, c, settings));
        let exit = match &direct {
            Err(RouteError::NoPath { .. }) if start_blocked => {
                nearest_passable(grid, start, settings.comfortable_m(), settings)
            }
            _ => None,
        };
        let Some(exit) = exit else {
            return direct;
        };
        let facts = plan_into(
            &mut self.search,
            grid,
            exit,
            goal,
            settings,
            &mut self.path,
            &mut self.waypoints,
        )?;
        self.waypoints.insert(0, start);
        Ok(RouteFacts {
            length_m: facts.length_m + start.distance_m(exit),
            ..facts
        })
    }

    /// The last route planned (start first, goal last); empty before any.
    pub fn waypoints(&self) -> &[Point2] {
        &self.waypoints
    }
}

/// The centre of the passable cell nearest to `p` within `radius_m`, if any.
fn nearest_passable(
    grid: &ClearanceGrid,
    p: Point2,
    radius_m: f64,
    settings: &RouteSettings,
) -> Option<Point2> {
    let spec = grid.spec();
    let c = spec.cell_of(p)?;
    let reach = (radius_m / spec.resolution_m).ceil() as i32;
    let mut best: Option<(f64, Point2)> = None;
    for dy in -reach..=reach {
        for dx in -reach..=reach {
            let Some(n) = spec.neighbour(c, dx, dy) else {
                continue;
            };
            let q = spec.centre_of(n);
            let d = q.distance_m(p);
            if d <= radius_m
                && crate::astar::passable(grid, n, settings)
                && best.is_none_or(|(bd, _)| d < bd)
            {
                best = Some((d, q));
            }
        }
    }
    best.map(|(_, q)| q)
}

/// A* and smoothing into the caller's buffers: `points` (scratch) and `waypoints` (the
/// route), cleared first; neither allocates once it holds the longest path.
fn plan_into(
    search: &mut GridSearch,
    grid: &ClearanceGrid,
    start: Point2,
    goal: Point2,
    settings: &RouteSettings,
    points: &mut Vec<Point2>,
    waypoints: &mut Vec<Point2>,
) -> Result<RouteFacts, RouteError> {
    let expanded_cells = grid_path_into(search, grid, start, goal, settings, points)?;
    let spec = grid.spec();
    smooth_into(grid, points, settings, waypoints);
    let length_m = waypoints.windows(2).map(|w| w[0].distance_m(w[1])).sum();
    let min_clearance_m = segment_cells(spec, waypoints)
        .skip(1)
        .map(|c| grid.clearance_m(c))
        .fold(grid.interest_m(), f64::min);
    Ok(RouteFacts {
        length_m,
        min_clearance_m,
        expanded_cells,
    })
}

/// A*'s path as cell centres (the start and goal themselves at its ends), and the number of
/// cells it expanded.
#[cfg(test)]
pub(crate) fn grid_path(
    search: &mut GridSearch,
    grid: &ClearanceGrid,
    start: Point2,
    goal: Point2,
    settings: &RouteSettings,
) -> Result<(Vec<Point2>, usize), RouteError> {
    let mut points = Vec::new();
    let expanded = grid_path_into(search, grid, start, goal, settings, &mut points)?;
    Ok((points, expanded))
}

/// [`grid_path`] into `points`.
fn grid_path_into(
    search: &mut GridSearch,
    grid: &ClearanceGrid,
    start: Point2,
    goal: Point2,
    settings: &RouteSettings,
    points: &mut Vec<Point2>,
) -> Result<usize, RouteError> {
    let spec = *grid.spec();
    let outside = |what, p: Point2| RouteError::OutsideGrid {
        what,
        x_m: p.x_m,
        y_m: p.y_m,
    };
    let s = spec.cell_of(start).ok_or_else(|| outside("start", start))?;
    let g = spec.cell_of(goal).ok_or_else(|| outside("goal", goal))?;
    let goal_clearance_m = grid.clearance_m(g);
    if goal_clearance_m <= crate::astar::blocked_below_m(&spec, settings) {
        return Err(RouteError::GoalBlocked {
            x_m: goal.x_m,
            y_m: goal.y_m,
            clearance_m: goal_clearance_m,
            body_radius_m: settings.body_radius_m,
        });
    }

    let (cells, expanded_cells) =
        search
            .run(grid, s, g, settings)
            .map_err(|expanded_cells| RouteError::NoPath {
                body_radius_m: settings.body_radius_m,
                expanded_cells,
            })?;
    points.clear();
    points.extend(
        cells
            .iter()
            .map(|&i| spec.centre_of(spec.cell_at(i as usize))),
    );
    if let Some(first) = points.first_mut() {
        *first = start;
    }
    if let Some(last) = points.last_mut() {
        *last = goal;
    }
    Ok(expanded_cells)
}

/// Every cell the polyline's segments pass through, in order (a cell shared by two segments
/// appears twice).
pub(crate) fn segment_cells<'a>(
    spec: &'a GridSpec,
    points: &'a [Point2],
) -> impl Iterator<Item = Cell> + 'a {
    points
        .windows(2)
        .flat_map(move |w| crate::smooth::cells_on_segment(spec, w[0], w[1]))
}
