//! A* over the clearance grid, then the path smoothed.

use crate::astar::GridSearch;
use crate::grid::{Cell, ClearanceGrid, GridSpec};
use crate::smooth::smooth;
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
    let (points, expanded_cells) = grid_path(search, grid, start, goal, settings)?;
    let spec = grid.spec();
    let waypoints = smooth(grid, &points, settings);
    let length_m = waypoints.windows(2).map(|w| w[0].distance_m(w[1])).sum();
    let min_clearance_m = segment_cells(spec, &waypoints)
        .skip(1)
        .map(|c| grid.clearance_m(c))
        .fold(grid.interest_m(), f64::min);
    Ok(Route {
        waypoints,
        length_m,
        min_clearance_m,
        expanded_cells,
    })
}

/// A*'s path as cell centres (the start and goal themselves at its ends), and the number of
/// cells it expanded.
pub(crate) fn grid_path(
    search: &mut GridSearch,
    grid: &ClearanceGrid,
    start: Point2,
    goal: Point2,
    settings: &RouteSettings,
) -> Result<(Vec<Point2>, usize), RouteError> {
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
    let mut points: Vec<Point2> = cells
        .iter()
        .map(|&i| spec.centre_of(spec.cell_at(i as usize)))
        .collect();
    if let Some(first) = points.first_mut() {
        *first = start;
    }
    if let Some(last) = points.last_mut() {
        *last = goal;
    }
    Ok((points, expanded_cells))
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
