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
        (any::<i32>(), any::<i32>()),
        prop::collection::vec(speeds(), 0..=MAX_PERIODS),
    )
        .prop_map(
            |((tick_ms, cycle, lag_us), status, last_setpoint_seq, setpoint, (cr, cl), periods)| {
                Telemetry {
                    tick_ms,
                    cycle,
                    lag_us,
                    status: StatusFlags::from_bits(status),
                    last_setpoint_seq,
                    setpoint,
                    counts: WheelCounts::new(cr, cl),
                    periods: PeriodSpeeds::from_slice(&periods).expect("<= MAX_PERIODS"),
                }
            },
        )
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        any::<u8>().prop_map(|v| Message::HostHello(HostHello {
            protocol_version: v
        })),
        (speeds(), any::<u32>()).prop_map(|(s, c)| Message::Setpoint(Setpoint::new(s, c))),
        Just(Message::Stop),
        (
            (
                prop_oneof![Just(PROTOCOL_VERSION), any::<u8>()],
                any::<u16>(),
                any::<u32>(),
                any::<u8>(),
                any::<u8>()
            ),
            (any::<u32>(), any::<u32>(), any::<u32>(), any::<i8>())
        )
            .prop_map(
                |(
                    (
                        protocol_version,
                        firmware_version,
                        pi_period_us,
                        max_periods,
                        watchdog_cycles,
                    ),
                    (counts_per_wheel_rev, wheel_radius_um, wheel_separation_um, turn_sign),
                )| {
                    Message::McuHello(McuHello {
                        protocol_version,
                        firmware_version,
                        pi_period_us,
                        max_periods,
                        watchdog_cycles,
                        robot: RobotFacts {
                            counts_per_wheel_rev,
                            wheel_radius_um,
                            wheel_separation_um,
                            turn_sign,
                        },
                    })
                }
            ),
        telemetry().prop_map(Message::Telemetry),
    ]
}

fn frame() -> impl Strategy<Value = Frame> {
    (any::<u16>(), message()).prop_map(|(seq, message)| Frame { seq, message })
}

/// Positions of the COBS code bytes in an encoded frame (trailer and
/// delimiter excluded).
fn code_positions(w: &[u8]) -> Vec<usize> {
    let mut v = Vec::new();
    let mut i = 0;
    while i < w.len() - 1 - TRAILER_LEN {
        v.push(i);
        i += usize::from(w[i]);
    }
    v
}

/// Frames with many zeros in the raw frame (so many COBS code bytes), of
/// every type and size up to the largest Telemetry.
fn zero_rich_frame() -> impl Strategy<Value = Frame> {
    let small = prop::sample::select(vec![0i16, 0, 0, 1, 0x100, -1, 0x00FF, 0x7F00]);
    let speeds = (small.clone(), small).prop_map(|(r, l)| WheelSpeeds::new(r, l));
    let telemetry = (
        prop::sample::select(vec![0u32, 1, 0x100, 0x0001_0000, u32::MAX]),
        0u32..300,
        prop::sample::select(vec![0u32, 90_000]),
        prop::sample::select(vec![0u8, 0x10, 0x11]),
        0u16..300,
        speeds.clone(),
        prop::sample::select(vec![0i32, 1, -1, 0x100, 0x0001_0000, i32::MIN, i32::MAX]),
        prop::collection::vec(speeds.clone(), 0..=MAX_PERIODS),
    )
        .prop_map(
            |(tick_ms, cycle, lag_us, status, lss, setpoint, count, periods)| {
                Message::Telemetry(Telemetry {
                    tick_ms,
                    cycle,
                    lag_us,
                    status: StatusFlags::from_bits(status),
                    last_setpoint_seq: lss,
                    setpoint,
                    counts: WheelCounts::new(count, count.wrapping_neg()),
                    periods: PeriodSpeeds::from_slice(&periods).expect("<= MAX_PERIODS"),
                })
            },
        );
    let message = prop_oneof![
        4 => telemetry,
        1 => (speeds, any::<u32>()).prop_map(|(s, c)| Message::Setpoint(Setpoint::new(s, c))),
        1 => Just(Message::Stop),
        1 => Just(Message::HostHello(HostHello::current())),
    ];
    (
        prop::sample::select(vec![0u16, 1, 0x100, 0xFF00, 0xFFFF]),
        message,
    )
        .prop_map(|(seq, message)| Frame { seq, message })
}

/// Every single-byte substitution of `w` (each position including the
/// delimiter, each of the 255 other values), followed by a delimiter;
/// returns the first accepted frame, if any, with its position and value.
fn first_accepted_corruption(w: &[u8]) -> Option<(usize, u8, Frame)> {
    let mut bad = w.to_vec();
    bad.push(0); // flush, in case the delimiter itself was hit
    for i in 0..w.len() {
        let orig = w[i];
        for v in (0..=255u8).filter(|&v| v != orig) {
            bad[i] = v;
            let mut d = Decoder::new();
            let accepted = d.feed(&bad).find_map(Result::ok);
            if let Some(f) = accepted {
                return Some((i, v, f));
            }
        }
        bad[i] = orig;
    }
    None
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

    /// A COBS code byte replaced by another non-zero value (protocol v1's weak spot: it moves
    /// zeros of the raw frame) is a one-byte change for the CRC: always `BadCrc`.
    #[test]
    fn code_byte_corruption_is_a_crc_error(
        f in zero_rich_frame(), pos in any::<prop::sample::Index>(), v in 1..=255u8,
    ) {
        let mut w = wire(&f);
        let codes = code_positions(&w);
        let i = codes[pos.index(codes.len())];
        prop_assume!(w[i] != v);
        w[i] = v;
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(&w).collect();
        prop_assert_eq!(got.len(), 1);
        prop_assert!(matches!(got[0], Err(DecodeError::BadCrc { .. })), "{:?}", got[0]);
    }

    /// A non-zero substitution before the trailer (COBS code byte or data
    /// byte alike) changes exactly one byte the CRC covers: always `BadCrc`.
    #[test]
    fn code_and_data_byte_corruption_is_a_crc_error(
        f in zero_rich_frame(), pos in any::<prop::sample::Index>(), v in 1..=255u8,
    ) {
        let mut w = wire(&f);
        let i = pos.index(w.len() - 1 - TRAILER_LEN);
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

proptest! {
    // Each case decodes ~255 x frame length corrupted frames (up to 24 k).
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Replacing any one byte of a frame (delimiter included) with any other
    /// value, exhaustively over positions and values, is always rejected:
    /// nothing is accepted, neither a different frame nor the original.
    /// See docs/protocol.md section 4 for why this holds by construction.
    #[test]
    fn every_single_byte_substitution_is_rejected(f in frame()) {
        let w = wire(&f);
        prop_assert_eq!(first_accepted_corruption(&w), None);
    }

    /// The same on zero-rich frames, whose COBS encoding has many code bytes
    /// (the case protocol v1 only caught with probability 1 - 2^-16).
    #[test]
    fn every_single_byte_substitution_of_zero_rich_frames_is_rejected(f in zero_rich_frame()) {
        let w = wire(&f);
        prop_assert_eq!(first_accepted_corruption(&w), None);
    }
}

// Cumulative counters across their wrap (protocol section 5.5).
proptest! {
    /// Whatever the starting value, a counter that moves by `d` (|d| < 2^31) in wrapping i32
    /// arithmetic gives back exactly `d`, across the wrap at ±2^31 too.
    #[test]
    fn count_delta_is_exact_across_the_wrap(start in any::<i32>(), d in any::<i32>()) {
        let now = start.wrapping_add(d);
        prop_assert_eq!(count_delta(start, now), d);
        prop_assert_eq!(count_delta(now, start), d.wrapping_neg());
    }

    /// Near the wrap: a counter walked in steps through i32::MAX -> i32::MIN (or back); the sum
    /// of the per-frame deltas is the distance walked, as in 64-bit arithmetic.
    #[test]
    fn summed_count_deltas_follow_the_true_count(
        offset in -5000i64..5000,
        steps in prop::collection::vec(-3000i32..3000, 1..50),
    ) {
        let start = i64::from(i32::MAX) + offset;
        let low32 = |t: i64| t as i32; // the MCU's i32 counter: the low 32 bits of the count
        let mut truth = start;
        let mut prev = low32(truth);
        let mut sum = 0i64;
        for s in steps {
            truth += i64::from(s);
            let now = low32(truth);
            let d = count_delta(prev, now);
            prop_assert_eq!(i64::from(d), i64::from(s));
            sum += i64::from(d);
            prev = now;
        }
        prop_assert_eq!(start + sum, truth);
        // One delta over the whole walk (fewer than 2^31 counts) is the same sum.
        let whole = WheelCounts::new(prev, low32(-truth))
            .delta_since(WheelCounts::new(low32(start), low32(-start)));
        prop_assert_eq!(i64::from(whole.right), sum);
        prop_assert_eq!(i64::from(whole.left), -sum);
    }

    /// The cycle counter: k cycles after any value (wrapping u32) is a gap of k.
    #[test]
    fn cycle_gap_is_exact_across_the_wrap(start in any::<u32>(), k in any::<u32>()) {
        prop_assert_eq!(cycle_gap(start, start.wrapping_add(k)), k);
    }

    /// The counts survive the wire unchanged, whatever their value.
    #[test]
    fn counts_round_trip(r in any::<i32>(), l in any::<i32>(), n in 0..=MAX_PERIODS) {
        let t = Telemetry {
            tick_ms: 1,
            cycle: 2,
            lag_us: 3,
            status: StatusFlags::empty(),
            last_setpoint_seq: 4,
            setpoint: WheelSpeeds::ZERO,
            counts: WheelCounts::new(r, l),
            periods: PeriodSpeeds::from_slice(&vec![WheelSpeeds::new(5, 6); n]).expect("<= 16"),
        };
        let f = Frame::new(9, Message::Telemetry(t));
        let w = wire(&f);
        prop_assert_eq!(w.len(), TELEMETRY_FIXED_LEN + TELEMETRY_PERIOD_LEN * n + FRAME_OVERHEAD);
        prop_assert_eq!(decode(&w), Ok(f));
    }
}
