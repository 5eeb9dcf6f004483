//! The Foxglove bridge: subscribes to every service of a run (as the logger does) and serves
//! them live with the Foxglove SDK's WebSocket server (subprotocol `foxglove.sdk.v1`, the
//! renamed `foxglove.websocket.v1`), on the same
//! channels, JSON encoding and JSON schemas as the logger's run.mcap (both come from the
//! `views` crate). Read-only unless `accept_goals`: then clients may publish goals on
//! `/goal_pose` (`goal_pose`, `intake`), which the bridge forwards to the run's `goal` service,
//! and every goal's state is served on `/goal_status`. No services or parameters, ever.
//!
//! It never slows the cycle: it reads telemetry, pose and setpoint without listeners and wakes
//! on the cycle report (`runtime::run_sink_after_cycle`), so no publisher of the cycle's path
//! notifies it; it runs under SCHED_IDLE; a bridge that lags loses samples (iceoryx2's safe
//! overflow; counted from sequence numbers) instead of holding up a publisher; and the SDK
//! hands each message to each client's bounded queue without waiting (a full queue drops its
//! oldest message, see docs/live-view.md).

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

mod counters;
#[cfg(feature = "server")]
pub mod goal_pose;
#[cfg(feature = "server")]
pub mod intake;
#[cfg(feature = "server")]
pub mod node;
#[cfg(feature = "server")]
mod sdk_refusals;
#[cfg(feature = "server")]
mod server;
pub mod settings;
#[cfg(feature = "server")]
mod sink;

pub use counters::{BridgeCounters, GoalCounters};
pub use settings::{FoxgloveSection, FoxgloveSettings, SettingsError};
