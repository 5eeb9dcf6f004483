//! What a virtual-mcu run counts (the facts file's `counters`; the names are part of the facts
//! format).

use crate::{FaultInjector, Firmware, TxQueue};

/// The loop's own counters; the firmware, fault injector and tx queue keep the rest.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunCounters {
    pub cycles: u64,
    pub cycle_overruns: u64,
    pub bytes_out: u64,
    pub bytes_in: u64,
    pub bytes_lost_no_reader: u64,
    pub hellos_sent: u64,
}

impl RunCounters {
    pub fn to_json(self, fw: &Firmware, faults: &FaultInjector, tx: &TxQueue) -> serde_json::Value {
        let d = fw.decoder_counters();
        let c = fw.counters;
        serde_json::json!({
            "cycles": self.cycles,
            "cycle_overruns": self.cycle_overruns,
            "bytes_out": self.bytes_out,
            "bytes_in": self.bytes_in,
            "bytes_lost_no_reader": self.bytes_lost_no_reader,
            "tx_queue_overflow_bytes": tx.overflowed(),
            "hellos_sent": self.hellos_sent,
            "host_hellos": c.host_hellos,
            "version_mismatches": c.version_mismatches,
            "setpoints_applied": c.setpoints,
            "stale_setpoints": c.stale_setpoints,
            "aged_setpoints": c.aged_setpoints,
            "stops": c.stops,
            "stalled_slots": c.stalled_slots,
            "reboots": c.reboots,
            "stopped_at_end": fw.mcu().latch().stopped(),
            "watchdog_trips": fw.mcu().latch().watchdog_trips(),
            "frames_ok": d.frames_ok,
            "bad_frames": d.errors(),
            "faults": faults.counters.to_json(),
        })
    }
}
