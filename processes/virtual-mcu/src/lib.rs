//! virtual-mcu: the robot's microcontroller as a process behind a pseudo-terminal.
//!
//! It owns a pty pair, publishes the slave's path as a symlink, and behaves like the firmware of
//! `docs/protocol.md`: McuHello at boot and on every HostHello, one Telemetry frame per cycle
//! paced at the wire speed of the configured baud, Setpoint/Stop frames applied to a
//! [`stages::SimMicrocontroller`]. It is "hardware", not on iceoryx2: the true pose of each
//! cycle goes to a text file for scoring. Faults (drops, bit flips, delays, noise bursts, the port
//! vanishing) are injected from a seeded generator and counted.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

mod counters;
mod device;
mod faults;
mod firmware;
pub mod node;
mod pty;
mod settings;
mod txqueue;

pub use faults::{
    FaultConfig, FaultCounters, FaultInjector, LossKind, Reset, ResetPoint, Stall, TelemetryLoss,
};
pub use firmware::{status_to_wire, telemetry_to_wire, Firmware, FirmwareCounters, RxEvent};
pub use pty::{Pty, PtyLink};
pub use settings::McuSettings;
pub use txqueue::TxQueue;
