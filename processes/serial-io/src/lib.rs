//! serial-io: the link between the pipeline and the robot's microcontroller over a serial port.
//!
//! It speaks the protocol of `docs/protocol.md` (crate `link-protocol`): handshake, one
//! Telemetry frame per MCU cycle turned into a `shared_types::Telemetry` sample, each
//! `SetpointSample` written as a Setpoint frame at once, Stop on command, shutdown and a stale
//! setpoint stream, and reconnection when the port goes away.
//!
//! - [`machine`]: the link's state machine, no I/O (unit-tested with a fake wire).
//! - [`counters`]: what it counts.
//! - [`port`]: the serial port as the machine's wire.
//! - [`node`]: arguments, the bus, the wait.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod bridge;
pub mod counters;
pub mod machine;
pub mod node;
pub mod port;
pub mod settings;

pub use settings::{SerialSection, SerialSettings};
