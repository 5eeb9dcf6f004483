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
