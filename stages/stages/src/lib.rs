//! Each stage's one step, from input sample to output sample: state built from config, and a
//! pure function (the [`Stage`] trait). The same steps run across processes (the runtime's
//! runner drives them over iceoryx2) and in one process (`mission::simulate`), and in replay.
//!
//! - [`OdometryStage`]: telemetry in, pose estimate out (`wheel-odometry`'s math).
//! - [`PlannerStage`]: pose estimate in, setpoint out (`apf`'s math).
//! - [`SimMicrocontroller`]: the simulated microcontroller (`plant`'s model) as a source of
//!   telemetry and a sink of setpoints.

mod mcu;
mod odometry;
mod planner;
mod resume;
mod stage;

pub use mcu::SimMicrocontroller;
pub use odometry::{OdometryConfig, OdometryStage};
pub use planner::{PlannerConfig, PlannerStage};
pub use resume::ResumePoint;
pub use stage::{Stage, StepOutcome};

// The plant fills fixed arrays that the telemetry sample carries: one size for both.
const _: () = assert!(plant::MAX_PI_PERIODS == shared_types::MAX_PI_PERIODS);
