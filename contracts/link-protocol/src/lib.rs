//! Wire protocol between the host and the microcontroller.
//!
//! Framed binary protocol over a 115200-baud 8N1 UART (protocol version 4).
//! Every frame on the wire is
//!
//! ```text
//! COBS(raw) | 0x80|N | crc[6:0]|0x80 | crc[13:7]|0x80 | crc[15:14]|0x80 | 0x00
//! ```
//!
//! where `raw` (the *raw frame*, before COBS) is
//!
//! | offset | size | field                                   |
//! |--------|------|-----------------------------------------|
//! | 0      | 1    | message type (bit 7 set = MCU -> host)  |
//! | 1      | 2    | sequence number, u16 little-endian      |
//! | 3      | 1    | payload length N                        |
//! | 4      | N    | payload (little-endian fields)          |
//!
//! followed by a 4-byte *trailer* whose bytes all have bit 7 set (so none is
//! `0x00`): the payload length again (`0x80 | N`) and the CRC-16/CCITT-FALSE
//! of the COBS-encoded bytes plus that length byte, 7 + 7 + 2 bits, low bits
//! first. The CRC covers the bytes as sent, so a corrupted COBS code byte
//! is a one-byte error for the CRC; the length at both ends rejects both
//! fragments of a frame split by a corrupted `0x00`. The protocol version is
//! exchanged in the Hello messages. `docs/protocol.md` in the workspace is
//! the normative description.
//!
//! ```
//! use link_protocol::*;
//!
//! let speeds = WheelSpeeds::from_rad_s(1.5, -1.5);
//! let frame = Frame::new(7, Message::Setpoint(Setpoint::new(speeds, 41)));
//! let mut wire = [0u8; MAX_FRAME_LEN];
//! let n = encode(&frame, &mut wire);
//!
//! let mut decoder = Decoder::new();
//! let got: Vec<_> = decoder.feed(&wire[..n]).collect();
//! assert_eq!(got, vec![Ok(frame)]);
//! ```
#![forbid(unsafe_code)]
#![warn(missing_docs)]
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

mod cobs;
mod codec;
mod handshake;
mod message;
mod seq;

pub use codec::{
    crc16, decode, decode_raw, encode, encode_raw, DecodeError, Decoder, DecoderCounters, Frame,
    TRAILER_FLAG,
};
pub use handshake::{check_robot_facts, handshake_check, HandshakeError, RobotFact};
pub use message::{
    clock_step_explained, count_delta, cycle_gap, mrad_s_to_rad_s, msg_type, rad_s_to_mrad_s,
    rad_s_to_mrad_s_checked, setpoint_age, setpoint_is_fresh, CapacityError, Direction, HostHello,
    McuHello, Message, PeriodSpeeds, RobotFacts, Setpoint, StatusFlags, Telemetry, WheelCounts,
    WheelSpeeds, CLOCK_SLACK_MS, HOST_HELLO_PAYLOAD_LEN, MAX_PAYLOAD_LEN, MAX_SETPOINT_AGE_CYCLES,
    MAX_SPEED_RAD_S, MCU_HELLO_PAYLOAD_LEN, SETPOINT_PAYLOAD_LEN, STOP_PAYLOAD_LEN,
    TELEMETRY_FIXED_LEN, TELEMETRY_PERIOD_LEN, TURN_SIGN_CCW_POSITIVE,
};
pub use seq::{SeqClass, SequenceCounters, SequenceTracker, RESYNC_RUN};

/// Protocol version exchanged in the Hello messages. Version 2 changed the
/// frame layout (CRC over the COBS-encoded bytes, trailer with the length);
/// version 3 added the cumulative encoder counts to Telemetry and the robot's
/// odometry facts ([`RobotFacts`]) to McuHello; version 4 the Telemetry cycle each
/// [`Setpoint`] answers, so that the MCU refuses a stale one.
pub const PROTOCOL_VERSION: u8 = 4;

/// Most PI periods one Telemetry frame can carry.
pub const MAX_PERIODS: usize = 16;

/// Frame header length: type (1), sequence number (2), payload length (1).
pub const HEADER_LEN: usize = 4;

/// Trailer length: payload length with bit 7 set (1), CRC-16 in three
/// bytes of 7, 7 and 2 bits, each with bit 7 set (3).
pub const TRAILER_LEN: usize = 4;

/// Bytes of the trailer that carry the CRC.
pub const CRC_LEN: usize = 3;

/// Shortest raw frame (header, empty payload).
pub const MIN_RAW_FRAME_LEN: usize = HEADER_LEN;

/// Longest raw frame (header + largest payload) = 96.
pub const MAX_RAW_FRAME_LEN: usize = HEADER_LEN + MAX_PAYLOAD_LEN;

/// Bytes a frame adds to its payload on the wire: header, COBS code byte,
/// trailer, delimiter = 10. Every frame is exactly `payload + FRAME_OVERHEAD`
/// bytes long (raw frames are shorter than 254 bytes, so COBS adds one byte).
pub const FRAME_OVERHEAD: usize = HEADER_LEN + 1 + TRAILER_LEN + 1;

/// Shortest frame on the wire before its delimiter (empty payload) = 9.
pub const MIN_FRAME_LEN: usize = FRAME_OVERHEAD - 1;

/// Longest frame on the wire: COBS-encoded [`MAX_RAW_FRAME_LEN`], trailer
/// and the `0x00` delimiter = 102 bytes.
pub const MAX_FRAME_LEN: usize = cobs::max_encoded_len(MAX_RAW_FRAME_LEN) + TRAILER_LEN + 1;

/// Nominal line rate.
pub const BAUD_RATE: u32 = 115_200;

/// Bits on the wire per byte with 8N1 framing (start + 8 data + stop).
pub const BITS_PER_BYTE: u32 = 10;

/// The longest Setpoint frame on the wire (COBS at its worst).
pub const MAX_SETPOINT_FRAME_LEN: usize =
    cobs::max_encoded_len(HEADER_LEN + message::SETPOINT_PAYLOAD_LEN) + TRAILER_LEN + 1;

/// How long one cycle's traffic takes on the wire at [`BAUD_RATE`], in microseconds: the
/// longest Telemetry frame one way and a Setpoint frame the other. A cycle (of wall time)
/// shorter than this cannot carry the protocol, which is why the launcher refuses it on a
/// serial link.
pub fn max_cycle_wire_us() -> f64 {
    wire_time_us(MAX_FRAME_LEN + MAX_SETPOINT_FRAME_LEN, BAUD_RATE)
}

/// Time in microseconds to transmit `bytes` bytes at `baud` with 8N1
/// framing (10 bits per byte). `baud == 0` yields infinity.
pub fn wire_time_us(bytes: usize, baud: u32) -> f64 {
    bytes as f64 * f64::from(BITS_PER_BYTE) * 1e6 / f64::from(baud)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constants() {
        assert_eq!(MAX_PAYLOAD_LEN, 92);
        assert_eq!(MAX_RAW_FRAME_LEN, 96);
        assert_eq!(MAX_FRAME_LEN, 102);
        // The trailer's length byte carries N in 7 bits.
        const { assert!(MAX_PAYLOAD_LEN <= 0x7F) };
        assert_eq!(MAX_FRAME_LEN, MAX_PAYLOAD_LEN + FRAME_OVERHEAD);
        assert_eq!(MIN_FRAME_LEN, 9);
    }

    #[test]
    fn wire_time() {
        assert!((wire_time_us(1, BAUD_RATE) - 86.805_555).abs() < 1e-3);
        assert!((wire_time_us(1152, BAUD_RATE) - 100_000.0).abs() < 1e-6);
        assert_eq!(wire_time_us(0, BAUD_RATE), 0.0);
        assert!(wire_time_us(1, 0).is_infinite());
    }
}
