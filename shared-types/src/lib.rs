//! The contract between processes: `#[repr(C)]` sample types with stable iceoryx2 type names,
//! and the service names they travel on.
//!
//! Nothing here depends on a process. Every sample starts with a [`Header`] whose [`Stamps`]
//! follow one cycle through the pipeline, so any process can compute latencies across processes
//! (all stamps are CLOCK_MONOTONIC nanoseconds of the same machine).

mod check;
mod goal;
mod header;
mod map;
mod route;
mod routed;
pub mod run_files;
mod samples;
pub mod services;

pub use check::SampleError;
pub use goal::{GoalMode, GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample};
pub use header::{Header, Stamp, Stamps, SPANS, STAGE_SPAN_COUNT, STAMP_COUNT};
pub use map::{
    MapSample, MAP_KNOWN, MAP_OCCUPIED, MAP_SENSED, MAP_UNKNOWN, MAX_MAP_CELLS, MAX_MAP_SIDE,
};
pub use route::{
    route_reason_name, RoutePoint, RouteSample, MAX_ROUTE_POINTS, ROUTE_BLOCKED, ROUTE_LEFT_ROUTE,
    ROUTE_MAP_CHANGED, ROUTE_NEW_GOAL, ROUTE_NONE, ROUTE_START,
};
pub use routed::RoutedPose;
pub use samples::{
    Command, CommandKind, CycleReport, PoseEstimate, PoseSample, Sample, ScanSample,
    SetpointSample, Telemetry, WheelPair, MAX_PI_PERIODS, MAX_SCAN_BEAMS, NO_CLEARANCE_M,
    POSE_DEGRADED, POSE_FROM_COUNTS, POSE_UNCOUNTED, SCAN_NO_RETURN, STATUS_COLLISION,
    STATUS_FAULT, STATUS_SIMULATED, STATUS_STALL, STATUS_STOPPED, STATUS_WATCHDOG,
};
pub use scenario::MissionState;
