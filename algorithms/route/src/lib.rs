//! A global route for the potential field to follow, the layer above the paper's local method.
//!
//! The paper's planner (Eq. 3-13) only sees the obstacles around it, so it stalls in a U, in a
//! room whose door faces away from the goal, and wherever the vortex turns the wrong way. Mature
//! stacks split navigation into a global route on a map and a local controller that follows it;
//! this crate is the first half, pure geometry with no samples and no transport:
//!
//! - [`ClearanceGrid`]: the plane cut into square cells, each holding its centre's clearance (the
//!   distance to the nearest obstacle), rasterised from a [`world::World`];
//! - [`plan_route`]: A* over the cells that the body clears, with a
//!   cost that prefers the cells which also keep the margin, then the path smoothed by shortcuts
//!   that never lose clearance ([`smooth`]);
//! - [`ScanMap`]: a log-odds occupancy grid built from range scans (unknown cells free), with
//!   the clearance grid derived from it kept up to date as cells turn occupied or free;
//! - [`Replanner`]: [`plan_route`] with every buffer kept, so a replan inside the cycle
//!   allocates nothing;
//! - [`RouteFollower`]: the carrot point a lookahead distance along the route, which the
//!   planner attracts towards instead of the goal (no allocation per call).
//!
//! Conventions: the body is a circle of `body_radius_m` around the axle's midpoint; a cell is
//! *blocked* when its centre's clearance is at most the body radius plus half the cell's
//! diagonal (somewhere in the cell the body would touch), and *tight* when it is at most
//! `body_radius_m + margin_m` (passable, at a cost). Cells on the grid's edge are blocked. So
//! every point of a route clears the body: its true clearance exceeds `body_radius_m`.

mod astar;
mod follow;
mod grid;
mod occupancy;
mod search;
mod smooth;

pub use astar::GridSearch;
pub use follow::RouteFollower;
pub use grid::{Cell, ClearanceGrid, GridError, GridSpec, MAX_CELLS};
pub use occupancy::{Beam, MapUpdate, OccupancyModel, ScanMap};
pub use search::{
    plan_route, plan_route_with, Replanner, Route, RouteError, RouteFacts, RouteSettings,
};
pub use smooth::{smooth, smooth_into};

#[cfg(test)]
mod tests;
