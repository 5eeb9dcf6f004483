//! What the link counts (the facts file's `counters`; the names are part of the facts format).

use link_protocol::DecodeError;

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counters {
    pub telemetry_published: u64,
    pub telemetry_held_no_subscriber: u64,
    pub telemetry_before_handshake: u64,
    pub mcu_hellos: u64,
    pub wrong_direction_frames: u64,
    pub duplicates: u64,
    pub out_of_order: u64,
    pub resyncs: u64,
    pub lost_frames: u64,
    pub setpoints_written: u64,
    pub setpoints_refused: u64,
    pub setpoints_link_down: u64,
    pub setpoints_after_stop: u64,
    pub stop_frames_sent: u64,
    pub stale_setpoint_stops: u64,
    /// Telemetry after a stall of the microcontroller: its `tick_ms` stepped further than its
    /// cycles explain, or it counted cycles it sent no Telemetry for.
    pub stalls: u64,
    /// Resets of the microcontroller seen mid-run (the run then ends).
    pub mcu_resets: u64,
    pub bytes_in: u64,
    pub bytes_out: u64,
    pub link_losses: u64,
    pub reconnects: u64,
    pub open_failures: u64,
}

/// Rejected frames by kind (the `DecoderCounters` kinds), split by link state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BadFrames {
    pub oversize: u64,
    pub bad_cobs: u64,
    pub truncated: u64,
    pub bad_trailer: u64,
    pub bad_crc: u64,
    pub bad_length: u64,
    pub unknown_type: u64,
}

impl BadFrames {
    pub fn count(&mut self, e: &DecodeError) {
        let c = match e {
            DecodeError::Oversize { .. } => &mut self.oversize,
            DecodeError::BadCobs => &mut self.bad_cobs,
            DecodeError::Truncated { .. } => &mut self.truncated,
            DecodeError::BadTrailer => &mut self.bad_trailer,
            DecodeError::BadCrc { .. } => &mut self.bad_crc,
            DecodeError::LengthMismatch { .. } | DecodeError::BadPayloadLength { .. } => {
                &mut self.bad_length
            }
            DecodeError::UnknownType(_) => &mut self.unknown_type,
        };
        *c += 1;
    }

    pub fn total(&self) -> u64 {
        self.oversize
            + self.bad_cobs
            + self.truncated
            + self.bad_trailer
            + self.bad_crc
            + self.bad_length
            + self.unknown_type
    }

    pub fn to_json(self) -> serde_json::Value {
        serde_json::json!({
            "total": self.total(),
            "bad_crc": self.bad_crc,
            "bad_cobs": self.bad_cobs,
            "truncated": self.truncated,
            "bad_trailer": self.bad_trailer,
            "oversize": self.oversize,
            "bad_length": self.bad_length,
            "unknown_type": self.unknown_type,
        })
    }
}
