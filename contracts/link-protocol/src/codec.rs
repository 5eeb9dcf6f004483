//! Frame encoding and the streaming decoder.

use std::fmt;

use crate::cobs;
use crate::message::{msg_type, Message, ParseError, MAX_PAYLOAD_LEN};
use crate::{
    CRC_LEN, HEADER_LEN, MAX_FRAME_LEN, MAX_RAW_FRAME_LEN, MIN_FRAME_LEN, MIN_RAW_FRAME_LEN,
    TRAILER_LEN,
};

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

/// Bit 7, set in every trailer byte so that none of them is `0x00`.
pub const TRAILER_FLAG: u8 = 0x80;

/// The trailer's length byte for a payload of `plen` bytes.
const fn length_byte(plen: usize) -> u8 {
    TRAILER_FLAG | (plen as u8 & 0x7F)
}

/// The three trailer bytes carrying `crc`: bits 0-6, 7-13, 14-15, each
/// with [`TRAILER_FLAG`] set.
const fn crc_bytes(crc: u16) -> [u8; CRC_LEN] {
    [
        TRAILER_FLAG | (crc & 0x7F) as u8,
        TRAILER_FLAG | ((crc >> 7) & 0x7F) as u8,
        TRAILER_FLAG | (crc >> 14) as u8,
    ]
}

/// Inverse of [`crc_bytes`]; `None` unless the bytes are exactly of that form.
fn crc_from_bytes(b: [u8; CRC_LEN]) -> Option<u16> {
    let [b0, b1, b2] = b;
    if b0 & TRAILER_FLAG == 0 || b1 & TRAILER_FLAG == 0 || b2 & !0x03 != TRAILER_FLAG {
        return None;
    }
    Some(u16::from(b0 & 0x7F) | u16::from(b1 & 0x7F) << 7 | u16::from(b2 & 0x03) << 14)
}

/// Writes the raw (un-stuffed) frame, header and payload, into `out` and
/// returns its length. This is the byte string COBS operates on; most
/// callers want [`encode`].
pub fn encode_raw(frame: &Frame, out: &mut [u8; MAX_RAW_FRAME_LEN]) -> usize {
    let mut payload = [0u8; MAX_PAYLOAD_LEN];
    let plen = frame.message.write_payload(&mut payload);
    let [s0, s1] = frame.seq.to_le_bytes();
    let header = [frame.message.type_code(), s0, s1, plen as u8];
    let (head, rest) = out.split_at_mut(HEADER_LEN);
    head.copy_from_slice(&header);
    if let Some(dst) = rest.get_mut(..plen) {
        dst.copy_from_slice(payload.get(..plen).unwrap_or(&[]));
    }
    HEADER_LEN + plen
}

/// Encodes `frame` into `out`: the COBS-stuffed raw frame, the trailer
/// (length byte and CRC-16 of everything before the CRC, as three bytes with
/// bit 7 set) and the `0x00` delimiter. Returns the number of bytes written
/// (payload length + [`FRAME_OVERHEAD`](crate::FRAME_OVERHEAD), at most
/// [`MAX_FRAME_LEN`]). Does not allocate.
pub fn encode(frame: &Frame, out: &mut [u8; MAX_FRAME_LEN]) -> usize {
    let mut raw = [0u8; MAX_RAW_FRAME_LEN];
    let n = encode_raw(frame, &mut raw);
    let (body, _) = out.split_at_mut(MAX_FRAME_LEN - 1 - TRAILER_LEN);
    // `body` holds cobs::max_encoded_len(MAX_RAW_FRAME_LEN) bytes, so this cannot fail.
    let mut m = cobs::encode(raw.get(..n).unwrap_or(&[]), body).unwrap_or(0);
    // m + TRAILER_LEN + 1 <= MAX_FRAME_LEN: the indexing below is in bounds.
    out[m] = length_byte(n - HEADER_LEN);
    m += 1;
    let crc = crc16(out.get(..m).unwrap_or(&[]));
    for b in crc_bytes(crc) {
        out[m] = b;
        m += 1;
    }
    out[m] = 0;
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
    /// Fewer than [`MIN_FRAME_LEN`] bytes before the delimiter (from
    /// [`decode_raw`]: fewer than [`MIN_RAW_FRAME_LEN`] raw bytes).
    Truncated {
        /// Bytes received before the delimiter (raw bytes, from [`decode_raw`]).
        len: usize,
    },
    /// A trailer byte is malformed: a byte without bit 7, or a last CRC byte
    /// with bits other than 7, 1 and 0 set.
    BadTrailer,
    /// The CRC does not match.
    BadCrc {
        /// CRC carried by the frame.
        received: u16,
        /// CRC computed over the frame.
        computed: u16,
    },
    /// The trailer's or the header's payload length disagrees with the
    /// frame size.
    LengthMismatch {
        /// Payload length declared by the trailer (checked first, before the
        /// CRC) or the header (checked after COBS decoding).
        declared: u8,
        /// Payload bytes actually present (frame length - overhead).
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
                "frame too short: {len} bytes before the 0x00 delimiter, at least \
                 {MIN_FRAME_LEN} (header, COBS code and trailer) required"
            ),
            DecodeError::BadTrailer => write!(
                f,
                "malformed trailer: every trailer byte must have bit 7 set, the last one \
                 carries only two CRC bits"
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

/// Decodes one frame: the bytes between two `0x00` delimiters (a trailing
/// delimiter, if present, is ignored). The checks, in order: length bounds
/// [`Oversize`](DecodeError::Oversize), [`Truncated`](DecodeError::Truncated);
/// trailer form [`BadTrailer`](DecodeError::BadTrailer); trailer length
/// [`LengthMismatch`](DecodeError::LengthMismatch); CRC of the encoded bytes
/// [`BadCrc`](DecodeError::BadCrc); COBS [`BadCobs`](DecodeError::BadCobs);
/// header length, type and payload ([`decode_raw`]).
pub fn decode(encoded: &[u8]) -> Result<Frame, DecodeError> {
    let encoded = match encoded.split_last() {
        Some((0, rest)) => rest,
        _ => encoded,
    };
    let n = encoded.len();
    if n > MAX_FRAME_LEN - 1 {
        return Err(DecodeError::Oversize { len: n });
    }
    if n < MIN_FRAME_LEN {
        return Err(DecodeError::Truncated { len: n });
    }
    let (covered, crc_field) = encoded.split_at(n - CRC_LEN);
    let (stuffed, len_byte) = covered.split_at(covered.len() - 1);
    let crc_field: [u8; CRC_LEN] = crc_field.try_into().map_err(|_| DecodeError::BadTrailer)?;
    let received = crc_from_bytes(crc_field).ok_or(DecodeError::BadTrailer)?;
    let declared = len_byte.first().copied().unwrap_or(0);
    if declared & TRAILER_FLAG == 0 {
        return Err(DecodeError::BadTrailer);
    }
    let declared = declared & !TRAILER_FLAG;
    let actual = n - (MIN_FRAME_LEN);
    if usize::from(declared) != actual {
        return Err(DecodeError::LengthMismatch { declared, actual });
    }
    let computed = crc16(covered);
    if received != computed {
        return Err(DecodeError::BadCrc { received, computed });
    }
    let mut raw = [0u8; MAX_RAW_FRAME_LEN];
    let m = cobs::decode(stuffed, &mut raw).map_err(|_| DecodeError::BadCobs)?;
    // Raw frames are shorter than 254 bytes, so a canonical encoding is
    // exactly one byte longer than the raw frame.
    if m + 1 != stuffed.len() {
        return Err(DecodeError::BadCobs);
    }
    decode_raw(raw.get(..m).ok_or(DecodeError::BadCobs)?)
}

/// Decodes a raw (un-stuffed) frame: header and payload. This checks the
/// header's length byte against the raw frame's size, the type and the
/// payload length, but not the CRC (which covers the COBS-encoded form);
/// received frames go through [`decode`].
pub fn decode_raw(raw: &[u8]) -> Result<Frame, DecodeError> {
    if raw.len() < MIN_RAW_FRAME_LEN {
        return Err(DecodeError::Truncated { len: raw.len() });
    }
    let (header, payload) = raw.split_at(HEADER_LEN);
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
    /// [`DecodeError::BadTrailer`] count.
    pub bad_trailer: u64,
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
            .saturating_add(self.bad_trailer)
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
                bad_trailer: 0,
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
            Err(DecodeError::BadTrailer) => &mut c.bad_trailer,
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
    use crate::{
        HostHello, McuHello, StatusFlags, WheelSpeeds, MCU_HELLO_PAYLOAD_LEN, TELEMETRY_FIXED_LEN,
    };

    /// Builds a frame from parts: COBS(`header ++ payload`), the trailer with
    /// the actual payload length and the CRC, the delimiter.
    fn wire_from_parts(ty: u8, seq: u16, declared_len: u8, payload: &[u8]) -> Vec<u8> {
        let mut raw = vec![ty];
        raw.extend_from_slice(&seq.to_le_bytes());
        raw.push(declared_len);
        raw.extend_from_slice(payload);
        wire_from_raw(&raw, length_byte(payload.len()))
    }

    /// COBS(`raw`), `len_byte`, CRC of both, delimiter.
    fn wire_from_raw(raw: &[u8], len_byte: u8) -> Vec<u8> {
        let mut out = vec![0u8; cobs::max_encoded_len(raw.len()) + 1];
        let n = cobs::encode(raw, &mut out).unwrap();
        out.truncate(n);
        out.push(len_byte);
        let crc = crc16(&out);
        out.extend_from_slice(&crc_bytes(crc));
        out.push(0);
        out
    }

    #[test]
    fn crc_field_round_trip_and_form() {
        for crc in [0u16, 1, 0x7F, 0x80, 0x3FFF, 0x4000, 0xC000, 0xFFFF, 0x29B1] {
            let b = crc_bytes(crc);
            assert!(b.iter().all(|&x| x & TRAILER_FLAG != 0));
            assert_eq!(crc_from_bytes(b), Some(crc));
        }
        assert_eq!(crc_from_bytes([0x80, 0x80, 0x84]), None);
        assert_eq!(crc_from_bytes([0x00, 0x80, 0x80]), None);
        assert_eq!(crc_from_bytes([0x80, 0x7F, 0x80]), None);
        assert_eq!(crc_from_bytes([0x80, 0x80, 0x03]), None);
        // Injective on well-formed fields: 2^16 distinct values.
        let mut seen = std::collections::HashSet::new();
        for b0 in 0x80..=0xFFu8 {
            for b1 in 0x80..=0xFFu8 {
                for b2 in 0x80..=0x83u8 {
                    assert!(seen.insert(crc_from_bytes([b0, b1, b2])));
                }
            }
        }
        assert_eq!(seen.len(), 1 << 16);
    }

    fn push_all(d: &mut Decoder, bytes: &[u8]) -> Vec<Result<Frame, DecodeError>> {
        d.feed(bytes).collect()
    }

    #[test]
    fn each_error_is_named_and_counted() {
        let mut d = Decoder::new();
        let stop = [0x03, 0x00, 0x00, 0x00];
        let mut bad_crc = wire_from_raw(&stop, 0x80);
        bad_crc[6] ^= 0x01; // the CRC's low bits
        let received = crc_from_bytes([bad_crc[6], bad_crc[7], bad_crc[8]]).unwrap();
        let computed = crc16(&bad_crc[..6]);
        let mut bad_trailer = wire_from_raw(&stop, 0x80);
        bad_trailer[8] |= 0x04;
        let mut cobs_hole = wire_from_raw(&stop, 0x80);
        // Replace the code byte 0x02 by 0x07: points past the encoded part.
        cobs_hole[0] = 0x07;
        let crc = crc16(&cobs_hole[..6]);
        cobs_hole[6..9].copy_from_slice(&crc_bytes(crc));
        let cases: Vec<(Vec<u8>, DecodeError)> = vec![
            (cobs_hole, DecodeError::BadCobs),
            (
                vec![0x05, 0x11, 0x22, 0x33, 0x80, 0x80, 0x80, 0x80, 0x00],
                DecodeError::Truncated { len: 8 },
            ),
            (bad_trailer, DecodeError::BadTrailer),
            (bad_crc, DecodeError::BadCrc { received, computed }),
            (
                wire_from_raw(&stop, 0x81),
                DecodeError::LengthMismatch {
                    declared: 1,
                    actual: 0,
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
                // Of this version (4): every field required.
                wire_from_parts(msg_type::MCU_HELLO, 1, 8, &[4; 8]),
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
        assert_eq!(c.bad_trailer, 1);
        assert_eq!(c.bad_crc, 1);
        assert_eq!(c.bad_length, 6);
        assert_eq!(c.unknown_type, 1);
        assert_eq!(c.frames_ok, 0);
        assert_eq!(c.errors(), cases.len() as u64);
        let total: usize = cases.iter().map(|(b, _)| b.len()).sum();
        assert_eq!(c.bytes, total as u64);
    }

    #[test]
    fn telemetry_period_count_must_match_length() {
        const F: usize = TELEMETRY_FIXED_LEN; // 28; n_periods is byte F - 1
        let mut payload = vec![0u8; F + 4];
        payload[F - 1] = 2; // claims 2 periods, carries 1
        let w = wire_from_parts(msg_type::TELEMETRY, 0, (F + 4) as u8, &payload);
        let bad = DecodeError::BadPayloadLength {
            msg_type: msg_type::TELEMETRY,
            len: (F + 4) as u8,
        };
        assert_eq!(decode(&w), Err(bad));
        let mut payload = vec![0u8; F];
        payload[F - 1] = 17; // more than MAX_PERIODS
        let w = wire_from_parts(msg_type::TELEMETRY, 0, F as u8, &payload);
        assert!(matches!(
            decode(&w),
            Err(DecodeError::BadPayloadLength { .. })
        ));
        // Too short to hold the fixed part (a version 2 Telemetry with no period: 20 bytes).
        for short in [F - 1, 20] {
            let w = wire_from_parts(msg_type::TELEMETRY, 0, short as u8, &vec![0; short]);
            assert!(matches!(
                decode(&w),
                Err(DecodeError::BadPayloadLength { .. })
            ));
        }
        // Consistent: 1 period, and the counts at bytes 19..27.
        let mut payload = vec![0u8; F + 4];
        payload[19..23].copy_from_slice(&(-2i32).to_le_bytes());
        payload[23..27].copy_from_slice(&i32::MAX.to_le_bytes());
        payload[F - 1] = 1;
        payload[F..F + 4].copy_from_slice(&[0xE8, 0x03, 0x18, 0xFC]); // 1000, -1000
        let w = wire_from_parts(msg_type::TELEMETRY, 0, (F + 4) as u8, &payload);
        let Ok(Frame {
            message: Message::Telemetry(t),
            ..
        }) = decode(&w)
        else {
            panic!("telemetry expected");
        };
        assert_eq!(t.periods.as_slice(), &[WheelSpeeds::new(1000, -1000)]);
        assert_eq!(t.counts, crate::WheelCounts::new(-2, i32::MAX));
        assert_eq!(t.status, StatusFlags::empty());
    }

    #[test]
    fn hello_payloads_may_grow() {
        // A later protocol version may append fields to Hello: they are ignored.
        let w = wire_from_parts(msg_type::HOST_HELLO, 3, 3, &[3, 0xAA, 0xBB]);
        assert_eq!(
            decode(&w),
            Ok(Frame::new(
                3,
                Message::HostHello(HostHello {
                    protocol_version: 3
                })
            ))
        );
        let mut p = vec![5, 0x03, 0x00, 0x10, 0x27, 0x00, 0x00, 8, 3];
        p.extend_from_slice(&576u32.to_le_bytes());
        p.extend_from_slice(&34_000u32.to_le_bytes());
        p.extend_from_slice(&147_000u32.to_le_bytes());
        p.push(0x01);
        p.extend_from_slice(&[0xEE; 10]);
        let w = wire_from_parts(msg_type::MCU_HELLO, 0, p.len() as u8, &p);
        let want = McuHello {
            protocol_version: 5,
            firmware_version: 3,
            pi_period_us: 10_000,
            max_periods: 8,
            watchdog_cycles: 3,
            robot: crate::RobotFacts::from_si(576, 0.034, 0.147),
        };
        assert_eq!(decode(&w), Ok(Frame::new(0, Message::McuHello(want))));
        assert!(crate::handshake_check(&want).is_err());
        // A version 2 McuHello (9 bytes) decodes, with the later fields 0, so that the
        // host can name both versions when it refuses it.
        let v2 = [2, 0x02, 0x01, 0x30, 0x75, 0x00, 0x00, 13, 2];
        let w = wire_from_parts(msg_type::MCU_HELLO, 0, 9, &v2);
        let want = McuHello {
            protocol_version: 2,
            firmware_version: 0x0102,
            pi_period_us: 30_000,
            max_periods: 13,
            watchdog_cycles: 2,
            robot: crate::RobotFacts {
                counts_per_wheel_rev: 0,
                wheel_radius_um: 0,
                wheel_separation_um: 0,
                turn_sign: 0,
            },
        };
        assert_eq!(decode(&w), Ok(Frame::new(0, Message::McuHello(want))));
        assert_eq!(
            crate::handshake_check(&want).unwrap_err().to_string(),
            "protocol version mismatch: microcontroller speaks protocol v2, host speaks v4"
        );
        // Only the version byte: still named. Of this version, every field is required.
        let w = wire_from_parts(msg_type::MCU_HELLO, 0, 1, &[7]);
        assert!(matches!(
            decode(&w).map(|f| f.message),
            Ok(Message::McuHello(McuHello {
                protocol_version: 7,
                ..
            }))
        ));
        let mut v3 = p[..MCU_HELLO_PAYLOAD_LEN - 1].to_vec();
        v3[0] = crate::PROTOCOL_VERSION;
        let w = wire_from_parts(msg_type::MCU_HELLO, 0, v3.len() as u8, &v3);
        assert!(matches!(
            decode(&w),
            Err(DecodeError::BadPayloadLength { len: 21, .. })
        ));
        let w = wire_from_parts(msg_type::MCU_HELLO, 0, 0, &[]);
        assert!(matches!(
            decode(&w),
            Err(DecodeError::BadPayloadLength { len: 0, .. })
        ));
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
        assert!(matches!(d.push(0), Some(Err(DecodeError::BadTrailer))));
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
            (DecodeError::BadTrailer, "malformed trailer"),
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
