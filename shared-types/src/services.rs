//! Service names. A run's isolation comes from the iceoryx2 prefix, not from these names.

pub const TELEMETRY: &str = "apfnav/telemetry";
pub const POSE: &str = "apfnav/pose";
pub const SETPOINT: &str = "apfnav/setpoint";
pub const CYCLE_REPORT: &str = "apfnav/cycle_report";
pub const COMMAND: &str = "apfnav/command";
/// The range sensor's scans (only when the `[sensor]` slot is on).
pub const SCAN: &str = "apfnav/scan";
/// The route variant's route, published when it changes (`RouteSample`).
pub const ROUTE: &str = "apfnav/route";
/// The route variant's map, decimated (`MapSample`): on the first cycle, then when it changed,
/// at most every few cycles.
pub const MAP: &str = "apfnav/map";
/// Each cycle's pose with the route in force (`RoutedPose`), from the route process to the
/// planner (only when the `[route]` slot is on). Not in [`ALL`]: the log has the poses
/// (`pose`) and the routes (`route`) it is made of.
pub const ROUTED_POSE: &str = "apfnav/routed_pose";
/// Goal requests at run time (`GoalSample`), and what became of each (`GoalStatusSample`,
/// the planner's).
pub const GOAL: &str = "apfnav/goal";
pub const GOAL_STATUS: &str = "apfnav/goal_status";

/// Every pub-sub service, for the logger and for cleanup checks.
pub const ALL: [&str; 10] = [
    TELEMETRY,
    POSE,
    SETPOINT,
    CYCLE_REPORT,
    COMMAND,
    SCAN,
    GOAL,
    GOAL_STATUS,
    ROUTE,
    MAP,
];
