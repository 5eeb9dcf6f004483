//! The replay link: stands where the link (sim-robot, serial-io) stands, but instead of driving a
//! robot it publishes a recorded run's telemetry, in order, and takes the setpoints the pipeline
//! answers with. Each answer is compared with the setpoint recorded for the same cycle; odometry
//! and planner are deterministic, so an unchanged pipeline reproduces every recorded setpoint
//! bit for bit, and any change to them shows as mismatches.
//!
//! - [`recording`]: the recorded run (telemetry with its pacing, the recorded setpoints).
//! - [`compare`]: answered vs recorded setpoints (bitwise f64 equality).
//! - [`report`]: what a replay reports, the stopped telemetry it ends with.
//! - [`node`]: arguments, the recording as a `runtime::Source`.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod compare;
pub mod node;
mod player;
pub mod recording;
pub mod report;
pub mod settings;

pub use compare::{Comparison, Mismatch, SetpointSummary};
pub use recording::Recording;
pub use settings::{ReplaySection, ReplaySettings};
