//! Frame encoding and the streaming decoder.

use std::fmt;

use crate::cobs::{self, CobsError};
use crate::message::{msg_type, Message, ParseError, MAX_PAYLOAD_LEN};
use crate::{CRC_LEN, HEADER_LEN, MAX_FRAME_LEN, MAX_RAW_FRAME_LEN, MIN_RAW_FRAME_LEN};

/// CRC-16/CCITT-FALSE (a.k.a. CRC-16/IBM-3740): poly 0x1021, init 0xFFFF,
/// no reflection, xorout 0x0000, check("123456789") = 0x29B1.
const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// The frame CRC (CRC-16/CCITT-FALSE) of `bytes`.
pub fn crc16(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

/// One frame: a sequence number and a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Sender's sequence number (one counter per direction, +1 per frame, wraps).
    pub seq: u16,
    /// The message.
    pub message: Message,
}

impl Frame {
    /// Shorthand constructor.
    pub const fn new(seq: u16, message: Message) -> Self {
        Frame { seq, message }
    }
}

/// Writes the un-stuffed frame (header, payload, CRC) into `out` and returns
/// its length. This is the byte string the CRC and COBS operate on; most
/// callers want [`encode`].
pub fn encode_raw(frame: &Frame, out: &mut [u8; MAX_RAW_FRAME_LEN]) -> usize {
    let mut payload = [0u8; MAX_PAYLOAD_LEN];
    let plen = frame.message.write_payload(&mut payload);
    let [s0, s1] = frame.seq.to_le_bytes();
    let header = [frame.message.type_code(), s0, s1, plen as u8];
    let body_len = HEADER_LEN + plen;
    let (head, rest) = out.split_at_mut(HEADER_LEN);
    head.copy_from_slice(&header);
    if let Some(dst) = rest.get_mut(..plen) {
        dst.copy_from_slice(payload.get(..plen).unwrap_or(&[]));
    }
    let crc = crc16(out.get(..body_len).unwrap_or(&[]));
    if let Some(dst) = out.get_mut(body_len..body_len + CRC_LEN) {
        dst.copy_from_slice(&crc.to_le_bytes());
    }
    body_len + CRC_LEN
}

/// Encodes `frame` into `out`: COBS-stuffed bytes followed by the `0x00`
/// delimiter. Returns the number of bytes written (at most [`MAX_FRAME_LEN`]).
/// Does not allocate.
pub fn encode(frame: &Frame, out: &mut [u8; MAX_FRAME_LEN]) -> usize {
    let mut raw = [0u8; MAX_RAW_FRAME_LEN];
    let n = encode_raw(frame, &mut raw);
    let (body, _) = out.split_at_mut(MAX_FRAME_LEN - 1);
    // `body` holds cobs::max_encoded_len(MAX_RAW_FRAME_LEN) bytes, so this cannot fail.
    let m = cobs::encode(raw.get(..n).unwrap_or(&[]), body).unwrap_or(0);
    out[m] = 0; // m <= MAX_FRAME_LEN - 1
    m + 1
}

/// What was wrong with a received frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DecodeError {
    /// More than `MAX_FRAME_LEN - 1` bytes arrived without a `0x00`
    /// delimiter; everything up to the next delimiter was discarded.
    Oversize {
        /// Bytes received before the delimiter (saturating).
        len: usize,
    },
    /// The bytes are not a valid COBS encoding.
    BadCobs,
    /// The decoded frame is shorter than a header plus CRC.
    Truncated {
        /// Decoded length.
        len: usize,
    },
    /// The CRC does not match.
    BadCrc {
        /// CRC carried by the frame.
        received: u16,
        /// CRC computed over the frame.
        computed: u16,
    },
    /// The header's payload-length byte disagrees with the frame size.
    LengthMismatch {
        /// Length byte in the header.
        declared: u8,
        /// Payload bytes actually present.
        actual: usize,
    },
    /// The message type code is not defined in this protocol version.
    UnknownType(u8),
    /// The payload length is not valid for the message type.
    BadPayloadLength {
        /// Message type code.
        msg_type: u8,
        /// Payload length.
        len: u8,
    },
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            DecodeError::Oversize { len } => write!(
                f,
                "frame too long: {len} bytes before the 0x00 delimiter, at most {} allowed",
                MAX_FRAME_LEN - 1
            ),
            DecodeError::BadCobs => write!(f, "invalid COBS encoding"),
            DecodeError::Truncated { len } => write!(
                f,
                "frame too short: {len} bytes after COBS decoding, at least {MIN_RAW_FRAME_LEN} \
                 (header + CRC) required"
            ),
            DecodeError::BadCrc { received, computed } => write!(
                f,
                "CRC mismatch: frame carries 0x{received:04X}, computed 0x{computed:04X}"
            ),
            DecodeError::LengthMismatch { declared, actual } => write!(
                f,
                "header declares a {declared}-byte payload but the frame carries {actual} bytes"
            ),
            DecodeError::UnknownType(t) => write!(f, "unknown message type 0x{t:02X}"),
            DecodeError::BadPayloadLength { msg_type: t, len } => write!(
                f,
                "a {len}-byte payload is invalid for message type 0x{t:02X} ({})",
                msg_type::name(t)
            ),
        }
    }
}

impl std::error::Error for DecodeError {}

/// Decodes one COBS-encoded frame: the bytes between two `0x00` delimiters
/// (a trailing delimiter, if present, is ignored).
pub fn decode(encoded: &[u8]) -> Result<Frame, DecodeError> {
    let encoded = match encoded.split_last() {
        Some((0, rest)) => rest,
        _ => encoded,
    };
    if encoded.len() > MAX_FRAME_LEN - 1 {
        return Err(DecodeError::Oversize { len: encoded.len() });
    }
    let mut raw = [0u8; MAX_RAW_FRAME_LEN];
    let n = cobs::decode(encoded, &mut raw).map_err(|e| match e {
        CobsError::Malformed => DecodeError::BadCobs,
        // Unreachable for inputs within MAX_FRAME_LEN, reported sensibly anyway.
        CobsError::OutputFull => DecodeError::Oversize { len: encoded.len() },
    })?;
    let raw = raw.get(..n).ok_or(DecodeError::BadCobs)?;
    decode_raw(raw)
}

/// Decodes an un-stuffed frame (header, payload, CRC).
pub fn decode_raw(raw: &[u8]) -> Result<Frame, DecodeError> {
    if raw.len() < MIN_RAW_FRAME_LEN {
        return Err(DecodeError::Truncated { len: raw.len() });
    }
    let (body, crc_bytes) = raw.split_at(raw.len() - CRC_LEN);
    let received = u16::from_le_bytes([crc_bytes[0], crc_bytes[1]]);
    let computed = crc16(body);
    if received != computed {
        return Err(DecodeError::BadCrc { received, computed });
    }
    let (header, payload) = body.split_at(HEADER_LEN);
    let [ty, s0, s1, declared] = [header[0], header[1], header[2], header[3]];
    if usize::from(declared) != payload.len() {
        return Err(DecodeError::LengthMismatch {
            declared,
            actual: payload.len(),
        });
    }
    let message = Message::parse(ty, payload).map_err(|e| match e {
        ParseError::UnknownType => DecodeError::UnknownType(ty),
        ParseError::BadLength => DecodeError::BadPayloadLength {
            msg_type: ty,
            len: declared,
        },
    })?;
    Ok(Frame {
        seq: u16::from_le_bytes([s0, s1]),
        message,
    })
}

/// Running totals kept by a [`Decoder`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct DecoderCounters {
    /// Bytes pushed, delimiters included.
    pub bytes: u64,
    /// Frames decoded successfully.
    pub frames_ok: u64,
    /// Empty frames (two consecutive delimiters); silently skipped.
    pub empty_frames: u64,
    /// [`DecodeError::Oversize`] count.
    pub oversize: u64,
    /// [`DecodeError::BadCobs`] count.
    pub bad_cobs: u64,
    /// [`DecodeError::Truncated`] count.
    pub truncated: u64,
    /// [`DecodeError::BadCrc`] count.
    pub bad_crc: u64,
    /// [`DecodeError::LengthMismatch`] + [`DecodeError::BadPayloadLength`] count.
    pub bad_length: u64,
    /// [`DecodeError::UnknownType`] count.
    pub unknown_type: u64,
}

impl DecoderCounters {
    /// Total frames rejected, all causes.
    pub fn errors(&self) -> u64 {
        self.oversize
            .saturating_add(self.bad_cobs)
            .saturating_add(self.truncated)
            .saturating_add(self.bad_crc)
            .saturating_add(self.bad_length)
            .saturating_add(self.unknown_type)
    }
}

/// Streaming frame decoder with a fixed internal buffer (no allocation).
///
/// Feed it received bytes one at a time with [`Decoder::push`]; it answers
/// only when a `0x00` delimiter ends a non-empty frame. After any error it
/// resynchronises on the next delimiter.
#[derive(Clone, Debug)]
pub struct Decoder {
    buf: [u8; MAX_FRAME_LEN - 1],
    len: usize,
    /// Bytes seen since the last delimiter (may exceed the buffer).
    seen: usize,
    counters: DecoderCounters,
}

impl Default for Decoder {
    fn default() -> Self {
        Decoder::new()
    }
}

impl Decoder {
    /// A decoder expecting the start of a frame.
    pub const fn new() -> Self {
        Decoder {
            buf: [0; MAX_FRAME_LEN - 1],
            len: 0,
            seen: 0,
            counters: DecoderCounters {
                bytes: 0,
                frames_ok: 0,
                empty_frames: 0,
                oversize: 0,
                bad_cobs: 0,
                truncated: 0,
                bad_crc: 0,
                bad_length: 0,
                unknown_type: 0,
            },
        }
    }

    /// Processes one received byte. Returns `Some` only when the byte is the
    /// delimiter ending a non-empty frame.
    pub fn push(&mut self, byte: u8) -> Option<Result<Frame, DecodeError>> {
        let c = &mut self.counters;
        c.bytes = c.bytes.saturating_add(1);
        if byte != 0 {
            if let Some(slot) = self.buf.get_mut(self.len) {
                *slot = byte;
                self.len += 1;
            }
            self.seen = self.seen.saturating_add(1);
            return None;
        }
        let (len, seen) = (self.len, self.seen);
        self.len = 0;
        self.seen = 0;
        if seen == 0 {
            c.empty_frames = c.empty_frames.saturating_add(1);
            return None;
        }
        let result = if seen > len {
            Err(DecodeError::Oversize { len: seen })
        } else {
            decode(self.buf.get(..len).unwrap_or(&[]))
        };
        let counter = match result {
            Ok(_) => &mut c.frames_ok,
            Err(DecodeError::Oversize { .. }) => &mut c.oversize,
            Err(DecodeError::BadCobs) => &mut c.bad_cobs,
            Err(DecodeError::Truncated { .. }) => &mut c.truncated,
            Err(DecodeError::BadCrc { .. }) => &mut c.bad_crc,
            Err(DecodeError::LengthMismatch { .. } | DecodeError::BadPayloadLength { .. }) => {
                &mut c.bad_length
            }
            Err(DecodeError::UnknownType(_)) => &mut c.unknown_type,
        };
        *counter = counter.saturating_add(1);
        Some(result)
    }

    /// Pushes every byte of `bytes`, yielding each frame result in order.
    pub fn feed<'a>(
        &'a mut self,
        bytes: &'a [u8],
    ) -> impl Iterator<Item = Result<Frame, DecodeError>> + 'a {
        bytes.iter().filter_map(move |&b| self.push(b))
    }

    /// Discards any partial frame (e.g. after reopening the port). Counters are kept.
    pub fn reset(&mut self) {
        self.len = 0;
        self.seen = 0;
    }

    /// True if bytes of an unfinished frame are buffered.
    pub fn in_frame(&self) -> bool {
        self.seen > 0
    }

    /// The running totals.
    pub fn counters(&self) -> DecoderCounters {
        self.counters
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{HostHello, McuHello, StatusFlags, WheelSpeeds};

    /// COBS-encodes `header ++ payload ++ crc(header ++ payload)` (+ delimiter).
    fn wire_from_parts(ty: u8, seq: u16, declared_len: u8, payload: &[u8]) -> Vec<u8> {
        let mut raw = vec![ty];
        raw.extend_from_slice(&seq.to_le_bytes());
        raw.push(declared_len);
        raw.extend_from_slice(payload);
        let crc = crc16(&raw);
        raw.extend_from_slice(&crc.to_le_bytes());
        wire_from_raw(&raw)
    }

    fn wire_from_raw(raw: &[u8]) -> Vec<u8> {
        let mut out = vec![0u8; cobs::max_encoded_len(raw.len()) + 1];
        let n = cobs::encode(raw, &mut out).unwrap();
        out.truncate(n);
        out.push(0);
        out
    }

    fn push_all(d: &mut Decoder, bytes: &[u8]) -> Vec<Result<Frame, DecodeError>> {
        d.feed(bytes).collect()
    }

    #[test]
    fn each_error_is_named_and_counted() {
        let mut d = Decoder::new();
        let cases: Vec<(Vec<u8>, DecodeError)> = vec![
            (vec![0x05, 0x11, 0x00], DecodeError::BadCobs),
            (
                wire_from_raw(&[0x03, 0x00, 0x00, 0x00, 0x12]),
                DecodeError::Truncated { len: 5 },
            ),
            (
                wire_from_raw(&[0x03, 0x00, 0x00, 0x00, 0x12, 0x34]),
                DecodeError::BadCrc {
                    received: 0x3412,
                    computed: crc16(&[0x03, 0, 0, 0]),
                },
            ),
            (
                wire_from_parts(0x02, 1, 5, &[1, 2, 3, 4]),
                DecodeError::LengthMismatch {
                    declared: 5,
                    actual: 4,
                },
            ),
            (
                wire_from_parts(0x42, 1, 0, &[]),
                DecodeError::UnknownType(0x42),
            ),
            (
                wire_from_parts(msg_type::STOP, 1, 1, &[9]),
                DecodeError::BadPayloadLength {
                    msg_type: msg_type::STOP,
                    len: 1,
                },
            ),
            (
                wire_from_parts(msg_type::SETPOINT, 1, 3, &[1, 2, 3]),
                DecodeError::BadPayloadLength {
                    msg_type: msg_type::SETPOINT,
                    len: 3,
                },
            ),
            (
                wire_from_parts(msg_type::MCU_HELLO, 1, 8, &[1; 8]),
                DecodeError::BadPayloadLength {
                    msg_type: msg_type::MCU_HELLO,
                    len: 8,
                },
            ),
            (
                wire_from_parts(msg_type::HOST_HELLO, 1, 0, &[]),
                DecodeError::BadPayloadLength {
                    msg_type: msg_type::HOST_HELLO,
                    len: 0,
                },
            ),
        ];
        for (bytes, want) in &cases {
            assert_eq!(push_all(&mut d, bytes), vec![Err(*want)], "{want:?}");
        }
        let c = d.counters();
        assert_eq!(c.bad_cobs, 1);
        assert_eq!(c.truncated, 1);
        assert_eq!(c.bad_crc, 1);
        assert_eq!(c.bad_length, 5);
        assert_eq!(c.unknown_type, 1);
        assert_eq!(c.frames_ok, 0);
        assert_eq!(c.errors(), cases.len() as u64);
        let total: usize = cases.iter().map(|(b, _)| b.len()).sum();
        assert_eq!(c.bytes, total as u64);
    }

    #[test]
    fn telemetry_period_count_must_match_length() {
        let mut payload = vec![0u8; 20 + 4];
        payload[19] = 2; // claims 2 periods, carries 1
        let w = wire_from_parts(msg_type::TELEMETRY, 0, 24, &payload);
        let bad = DecodeError::BadPayloadLength {
            msg_type: msg_type::TELEMETRY,
            len: 24,
        };
        assert_eq!(decode(&w), Err(bad));
        let mut payload = vec![0u8; 20];
        payload[19] = 17; // more than MAX_PERIODS
        let w = wire_from_parts(msg_type::TELEMETRY, 0, 20, &payload);
        assert!(matches!(
            decode(&w),
            Err(DecodeError::BadPayloadLength { .. })
        ));
        // Too short to hold the fixed part.
        let w = wire_from_parts(msg_type::TELEMETRY, 0, 19, &[0; 19]);
        assert!(matches!(
            decode(&w),
            Err(DecodeError::BadPayloadLength { .. })
        ));
        // Consistent: 1 period.
        let mut payload = vec![0u8; 24];
        payload[19] = 1;
        payload[20..24].copy_from_slice(&[0xE8, 0x03, 0x18, 0xFC]); // 1000, -1000
        let w = wire_from_parts(msg_type::TELEMETRY, 0, 24, &payload);
        let Ok(Frame {
            message: Message::Telemetry(t),
            ..
        }) = decode(&w)
        else {
            panic!("telemetry expected");
        };
        assert_eq!(t.periods.as_slice(), &[WheelSpeeds::new(1000, -1000)]);
        assert_eq!(t.status, StatusFlags::empty());
    }

    #[test]
    fn hello_payloads_may_grow() {
        // A later protocol version may append fields to Hello: they are ignored.
        let w = wire_from_parts(msg_type::HOST_HELLO, 3, 3, &[2, 0xAA, 0xBB]);
        assert_eq!(
            decode(&w),
            Ok(Frame::new(
                3,
                Message::HostHello(HostHello {
                    protocol_version: 2
                })
            ))
        );
        let mut p = vec![2, 0x03, 0x00, 0x10, 0x27, 0x00, 0x00, 8, 3];
        p.extend_from_slice(&[0xEE; 10]);
        let w = wire_from_parts(msg_type::MCU_HELLO, 0, p.len() as u8, &p);
        let want = McuHello {
            protocol_version: 2,
            firmware_version: 3,
            pi_period_us: 10_000,
            max_periods: 8,
            watchdog_cycles: 3,
        };
        assert_eq!(decode(&w), Ok(Frame::new(0, Message::McuHello(want))));
        assert!(crate::handshake_check(&want).is_err());
    }

    #[test]
    fn oversize_then_resync() {
        let mut d = Decoder::new();
        let good = {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = encode(&Frame::new(9, Message::Stop), &mut buf);
            buf[..n].to_vec()
        };
        assert_eq!(d.feed(&[0x7F; MAX_FRAME_LEN - 1]).count(), 0);
        // Exactly MAX_FRAME_LEN - 1 bytes still fit (they are just not a valid frame).
        assert!(matches!(d.push(0), Some(Err(DecodeError::BadCobs))));
        assert_eq!(d.feed(&[0x7F; MAX_FRAME_LEN]).count(), 0);
        assert!(d.in_frame());
        assert_eq!(
            d.push(0),
            Some(Err(DecodeError::Oversize { len: MAX_FRAME_LEN }))
        );
        assert_eq!(
            push_all(&mut d, &good),
            vec![Ok(Frame::new(9, Message::Stop))]
        );
        assert_eq!(d.counters().oversize, 1);
        assert_eq!(d.counters().frames_ok, 1);
        assert_eq!(
            decode(&[0x7F; MAX_FRAME_LEN]),
            Err(DecodeError::Oversize { len: MAX_FRAME_LEN })
        );
    }

    #[test]
    fn empty_frames_and_partial_start() {
        let mut d = Decoder::new();
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&Frame::new(1, Message::Stop), &mut buf);
        // Port opened mid-frame: the tail of a frame, then leading delimiters.
        let mut stream = buf[3..n].to_vec();
        stream.extend_from_slice(&[0, 0, 0]);
        stream.extend_from_slice(&buf[..n]);
        let got = push_all(&mut d, &stream);
        assert_eq!(got.len(), 2);
        assert!(got[0].is_err());
        assert_eq!(got[1], Ok(Frame::new(1, Message::Stop)));
        assert_eq!(d.counters().empty_frames, 3);
    }

    #[test]
    fn reset_drops_partial_frame() {
        let mut d = Decoder::new();
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&Frame::new(1, Message::Stop), &mut buf);
        let _ = push_all(&mut d, &buf[..3]);
        assert!(d.in_frame());
        d.reset();
        assert!(!d.in_frame());
        assert_eq!(
            push_all(&mut d, &buf[..n]),
            vec![Ok(Frame::new(1, Message::Stop))]
        );
    }

    #[test]
    fn error_messages() {
        let msgs = [
            (
                DecodeError::Oversize { len: 100 },
                "frame too long: 100 bytes",
            ),
            (DecodeError::BadCobs, "invalid COBS encoding"),
            (
                DecodeError::Truncated { len: 3 },
                "frame too short: 3 bytes",
            ),
            (
                DecodeError::BadCrc {
                    received: 0x1234,
                    computed: 0xABCD,
                },
                "CRC mismatch: frame carries 0x1234, computed 0xABCD",
            ),
            (
                DecodeError::LengthMismatch {
                    declared: 5,
                    actual: 4,
                },
                "header declares a 5-byte payload but the frame carries 4 bytes",
            ),
            (DecodeError::UnknownType(0x42), "unknown message type 0x42"),
            (
                DecodeError::BadPayloadLength {
                    msg_type: 0x03,
                    len: 1,
                },
                "a 1-byte payload is invalid for message type 0x03 (Stop)",
            ),
        ];
        for (e, want) in msgs {
            assert!(e.to_string().starts_with(want), "{e}");
            let _: &dyn std::error::Error = &e;
        }
    }
}
