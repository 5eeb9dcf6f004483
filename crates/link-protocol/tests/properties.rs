//! Property tests of the encoder, the streaming decoder and resynchronisation.

use link_protocol::*;
use proptest::prelude::*;

fn speeds() -> impl Strategy<Value = WheelSpeeds> {
    (any::<i16>(), any::<i16>()).prop_map(|(r, l)| WheelSpeeds::new(r, l))
}

fn telemetry() -> impl Strategy<Value = Telemetry> {
    (
        (any::<u32>(), any::<u32>(), any::<u32>()),
        any::<u8>(),
        any::<u16>(),
        speeds(),
        prop::collection::vec(speeds(), 0..=MAX_PERIODS),
    )
        .prop_map(
            |((tick_ms, cycle, lag_us), status, last_setpoint_seq, setpoint, periods)| Telemetry {
                tick_ms,
                cycle,
                lag_us,
                status: StatusFlags::from_bits(status),
                last_setpoint_seq,
                setpoint,
                periods: PeriodSpeeds::from_slice(&periods).expect("<= MAX_PERIODS"),
            },
        )
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        any::<u8>().prop_map(|v| Message::HostHello(HostHello {
            protocol_version: v
        })),
        speeds().prop_map(Message::Setpoint),
        Just(Message::Stop),
        (
            any::<u8>(),
            any::<u16>(),
            any::<u32>(),
            any::<u8>(),
            any::<u8>()
        )
            .prop_map(
                |(
                    protocol_version,
                    firmware_version,
                    pi_period_us,
                    max_periods,
                    watchdog_cycles,
                )| {
                    Message::McuHello(McuHello {
                        protocol_version,
                        firmware_version,
                        pi_period_us,
                        max_periods,
                        watchdog_cycles,
                    })
                }
            ),
        telemetry().prop_map(Message::Telemetry),
    ]
}

fn frame() -> impl Strategy<Value = Frame> {
    (any::<u16>(), message()).prop_map(|(seq, message)| Frame { seq, message })
}

/// Positions of the COBS code bytes in an encoded frame (delimiter excluded).
fn code_positions(w: &[u8]) -> Vec<usize> {
    let mut v = Vec::new();
    let mut i = 0;
    while i + 1 < w.len() {
        v.push(i);
        i += usize::from(w[i]);
    }
    v
}

/// What replacing byte `i` of the encoded frame `w` by `new` is guaranteed to do.
#[derive(Debug, PartialEq)]
enum Guarantee {
    /// Every resulting frame is rejected (or identical): the delimiter was
    /// replaced (the merged frame is longer than its length field says), or a
    /// data byte got another non-zero value (one decoded byte changes, and
    /// CRC-16 detects every error burst of up to 16 bits).
    Rejected,
    /// Replaced by 0x00: the frame splits in two. The first fragment is always
    /// rejected (too short for a header + CRC, or shorter than its length
    /// field says); the second, a strict suffix, is checked by CRC-16 only.
    FirstFragmentRejected,
    /// A COBS code byte got another non-zero value: the stuffing chain may
    /// shift and change several decoded bytes; CRC-16 rejects that with
    /// probability 1 - 2^-16 only.
    Probabilistic,
}

fn corruption_guarantee(w: &[u8], i: usize, new: u8) -> Guarantee {
    if i == w.len() - 1 {
        Guarantee::Rejected
    } else if new == 0 {
        Guarantee::FirstFragmentRejected
    } else if code_positions(w).contains(&i) {
        Guarantee::Probabilistic
    } else {
        Guarantee::Rejected
    }
}

fn wire(frame: &Frame) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(frame, &mut buf);
    buf[..n].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// Arbitrary input never panics the decoder, and the counters add up.
    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2048)) {
        let mut d = Decoder::new();
        let mut ok = 0u64;
        let mut err = 0u64;
        for &b in &bytes {
            match d.push(b) {
                Some(Ok(_)) => ok += 1,
                Some(Err(e)) => { err += 1; let _ = e.to_string(); }
                None => {}
            }
        }
        let c = d.counters();
        prop_assert_eq!(c.bytes, bytes.len() as u64);
        prop_assert_eq!(c.frames_ok, ok);
        prop_assert_eq!(c.errors(), err);
        let zeros = bytes.iter().filter(|&&b| b == 0).count() as u64;
        prop_assert_eq!(c.frames_ok + c.errors() + c.empty_frames, zeros);
        let _ = decode(&bytes);
    }

    /// Random bytes biased towards plausible frame starts (type codes and
    /// small lengths) and frequent delimiters also never panic.
    #[test]
    fn structured_noise_never_panics(
        chunks in prop::collection::vec(
            (prop::sample::select(vec![0x01u8, 0x02, 0x03, 0x81, 0x82, 0x00, 0xFF]),
             prop::collection::vec(any::<u8>(), 0..100)),
            0..30)
    ) {
        let mut d = Decoder::new();
        for (t, rest) in &chunks {
            let _ = d.push(*t);
            for &b in rest { let _ = d.push(b); }
            let _ = d.push(0);
        }
    }

    /// Encode/decode round trip; the wire form has no interior zero and
    /// fits MAX_FRAME_LEN.
    #[test]
    fn round_trip(f in frame()) {
        let w = wire(&f);
        prop_assert!(w.len() <= MAX_FRAME_LEN);
        prop_assert_eq!(w.len(), f.message.encoded_len());
        prop_assert_eq!(w.last(), Some(&0u8));
        prop_assert!(!w[..w.len() - 1].contains(&0));
        prop_assert_eq!(decode(&w), Ok(f));
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&w).collect();
        prop_assert_eq!(got, vec![Ok(f)]);
        prop_assert!(!d.in_frame());
    }

    /// Frames interleaved with arbitrary noise, each noise burst followed by
    /// a delimiter, are all recovered in order.
    #[test]
    fn frames_recovered_through_noise(
        items in prop::collection::vec(
            (prop::collection::vec(any::<u8>(), 0..200), frame()), 0..20),
        trailing_noise in prop::collection::vec(any::<u8>(), 0..50),
    ) {
        let mut stream = Vec::new();
        for (noise, f) in &items {
            stream.extend_from_slice(noise);
            stream.push(0);
            stream.extend_from_slice(&wire(f));
        }
        stream.extend_from_slice(&trailing_noise);
        let mut d = Decoder::new();
        let got: Vec<Frame> = d.feed(&stream).filter_map(Result::ok).collect();
        let want: Vec<Frame> = items.iter().map(|(_, f)| *f).collect();
        prop_assert_eq!(got, want);
    }

    /// Replacing any one byte of an encoded frame with any other value never
    /// yields a different accepted frame, for every corruption class where
    /// that is guaranteed (see [`Guarantee`]). The other cases (a shifted
    /// COBS chain, the tail fragment of a split) are rejected by CRC-16 with
    /// probability 1 - 2^-16 only: they are checked for no panic here and
    /// measured by the ignored `corruption_survey` test in tests/vectors.rs.
    #[test]
    fn single_byte_corruption_never_yields_a_different_frame(
        f in frame(), pos in any::<prop::sample::Index>(), x in 1..=255u8,
    ) {
        let mut w = wire(&f);
        let i = pos.index(w.len());
        let guaranteed = corruption_guarantee(&w, i, w[i] ^ x);
        w[i] ^= x;
        w.push(0); // flush, in case the delimiter itself was hit
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&w).collect();
        for (k, r) in got.iter().enumerate() {
            if let Ok(g) = r {
                match guaranteed {
                    Guarantee::Rejected => prop_assert_eq!(g, &f),
                    Guarantee::FirstFragmentRejected if k == 0 && i > 0 => {
                        prop_assert_eq!(g, &f)
                    }
                    _ => {}
                }
            }
        }
    }

    /// Same as above, restricted to data bytes (not COBS code bytes): the
    /// decoded frame then differs in exactly one byte, which CRC-16 always
    /// detects.
    #[test]
    fn data_byte_corruption_is_always_rejected(
        f in frame(), pos in any::<prop::sample::Index>(), v in 1..=255u8,
    ) {
        let mut w = wire(&f);
        let codes = code_positions(&w);
        let data: Vec<usize> = (0..w.len() - 1).filter(|i| !codes.contains(i)).collect();
        prop_assume!(!data.is_empty());
        let i = data[pos.index(data.len())];
        prop_assume!(w[i] != v);
        w[i] = v;
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&w).collect();
        prop_assert_eq!(got.len(), 1);
        prop_assert!(matches!(got[0], Err(DecodeError::BadCrc { .. })), "{:?}", got[0]);
    }

    /// The decoder resynchronises after an oversize run of non-zero bytes.
    #[test]
    fn resync_after_oversize(len in MAX_FRAME_LEN..1000usize, f in frame()) {
        let mut d = Decoder::new();
        let junk = vec![0x55u8; len];
        prop_assert_eq!(d.feed(&junk).count(), 0);
        prop_assert_eq!(d.push(0), Some(Err(DecodeError::Oversize { len })));
        let got: Vec<_> = d.feed(&wire(&f)).collect();
        prop_assert_eq!(got, vec![Ok(f)]);
        prop_assert_eq!(d.counters().oversize, 1);
    }
}
