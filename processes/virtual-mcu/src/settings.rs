//! The virtual microcontroller's fault settings in a launch file: the `[mcu]` table, so a
//! whole run (`--swap link=virtual-serial`) can lose telemetry frames, stall or reset the
//! board on purpose:
//!
//! ```toml
//! [mcu]
//! lose_telemetry_after = 40    # cycles after the first host setpoint
//! lose_telemetry_frames = 3
//! lose_telemetry_by = "drop"   # or "corrupt"
//! stall_after = 20             # the loop hangs, motors on, for stall_cycles cycles
//! stall_cycles = 3
//! stall_counts_cycles = false  # true: the cycle counter counts the stalled slots
//! reset_after = 20             # the board resets
//! reset_at = "cycle-start"     # or "mid-cycle", "telemetry"
//! reset_waits_for_host_hello = false  # true: after its boot, no cycle until a HostHello
//! ```
//!
//! The same as the `--lose-telemetry-*`, `--stall-*` and `--reset-*` flags of a virtual-mcu
//! started by hand (a fault given by flags wins over the table's).

use crate::{LossKind, ResetPoint};

/// `[mcu]`: the virtual microcontroller's scheduled faults (none by default).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct McuSettings {
    /// Lose the Telemetry frames of `lose_telemetry_frames` consecutive cycles, starting this
    /// many cycles after the first cycle a host Setpoint had arrived before.
    pub lose_telemetry_after: Option<u64>,
    pub lose_telemetry_frames: u64,
    /// `"drop"` (not sent) or `"corrupt"` (sent with a bit flipped).
    pub lose_telemetry_by: LossKind,
    /// Stall the firmware's loop this many cycles after the first host Setpoint, for
    /// `stall_cycles` cycles' worth of time, the motors holding their last command.
    pub stall_after: Option<u64>,
    pub stall_cycles: u64,
    /// The stalled slots advance the cycle counter (protocol v4's rule; false: it stands).
    pub stall_counts_cycles: bool,
    /// Reset the board this many cycles after the first host Setpoint, at `reset_at`.
    pub reset_after: Option<u64>,
    pub reset_at: ResetPoint,
    /// After the reset's boot McuHello, the board runs no cycle until a HostHello arrives.
    pub reset_waits_for_host_hello: bool,
}

impl McuSettings {
    pub const DEFAULT: Self = Self {
        lose_telemetry_after: None,
        lose_telemetry_frames: 1,
        lose_telemetry_by: LossKind::Drop,
        stall_after: None,
        stall_cycles: 3,
        stall_counts_cycles: false,
        reset_after: None,
        reset_at: ResetPoint::CycleStart,
        reset_waits_for_host_hello: false,
    };
}

impl Default for McuSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}
