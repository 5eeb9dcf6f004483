//! Each stage's one step, from input sample to output sample: state built from config, and a
//! pure function (the [`Stage`] trait). The same steps run across processes (the runtime's
//! runner drives them over iceoryx2) and in one process (`mission::simulate`), and in replay.
//!
//! - [`OdometryStage`]: telemetry in, pose estimate out (`wheel-odometry`'s math).
//! - [`PlannerStage`]: pose estimate in, setpoint out (`apf`'s math).
//! - [`SimMicrocontroller`]: the simulated microcontroller (`plant`'s model) as a source of
//!   telemetry and a sink of setpoints.
//! - [`RouteStage`]: pose estimate (and scan) in, the pose with the route in force out (the
//!   route process), and [`FollowingPlanner`], the planner that steps on it.
//! - [`SensorStage`]: telemetry (its true pose) in, a range scan of the world out (`plant::Scanner`).

mod goals;
mod map_sample;
mod mcu;
mod odometry;
mod planner;
mod resume;
mod route;
mod route_stage;
mod sensor;
mod stage;

pub use goals::{scenario_goals, GoalEntry, GoalQueue, MAX_GOALS};
pub use map_sample::fill_map_sample;
pub use mcu::{Received, SimMicrocontroller};
pub use odometry::{OdometryConfig, OdometryStage};
pub use planner::{PlannerConfig, PlannerStage, DEFAULT_MAX_SCAN_AGE_CYCLES};
pub use resume::ResumePoint;
pub use route::{plan_known_route, Replan, ReplanReason, RouteFailure, RouteMemory};
pub use route_stage::{FollowingPlanner, RouteCounters, RouteStage};
pub use sensor::SensorStage;
pub use stage::{SideStage, Stage, StepOutcome};

// The plant fills fixed arrays that the telemetry sample carries: one size for both.
const _: () = assert!(plant::MAX_PI_PERIODS == shared_types::MAX_PI_PERIODS);
// The scanner's scan fits the scan sample.
const _: () = assert!(world::MAX_BEAMS == shared_types::MAX_SCAN_BEAMS);
