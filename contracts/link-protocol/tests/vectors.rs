#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
//! Fixed test vectors. The byte arrays below were worked out independently
//! of this crate (bitwise CRC-16/CCITT-FALSE and a separate COBS encoder) and
//! are shared with the firmware through `test-vectors.json`.

use link_protocol::*;

/// Independent bitwise CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no
/// reflection, no final xor.
fn crc16_bitwise(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

#[test]
fn crc_check_value() {
    // Published check value of CRC-16/CCITT-FALSE (CRC-16/IBM-3740).
    assert_eq!(crc16(b"123456789"), 0x29B1);
    assert_eq!(crc16_bitwise(b"123456789"), 0x29B1);
    assert_eq!(crc16(b""), 0xFFFF);
    let data: Vec<u8> = (0..=255u8).cycle().take(1000).collect();
    for n in 0..data.len() {
        assert_eq!(crc16(&data[..n]), crc16_bitwise(&data[..n]), "length {n}");
    }
}

#[allow(clippy::too_many_arguments)]
fn telemetry(
    tick_ms: u32,
    cycle: u32,
    lag_us: u32,
    status: StatusFlags,
    last_setpoint_seq: u16,
    setpoint: (i16, i16),
    counts: (i32, i32),
    periods: &[(i16, i16)],
) -> Message {
    let mut p = PeriodSpeeds::new();
    for &(r, l) in periods {
        p.push(WheelSpeeds::new(r, l)).unwrap();
    }
    Message::Telemetry(Telemetry {
        tick_ms,
        cycle,
        lag_us,
        status,
        last_setpoint_seq,
        setpoint: WheelSpeeds::new(setpoint.0, setpoint.1),
        counts: WheelCounts::new(counts.0, counts.1),
        periods: p,
    })
}

/// The Setpoint of the vectors: 1.5 rad/s forward on the right wheel, 1.5 rad/s backward on
/// the left, answering the Telemetry of cycle 41.
fn setpoint_1500() -> Message {
    Message::Setpoint(Setpoint::new(WheelSpeeds::new(1500, -1500), 41))
}

/// The example frames, by test-vector name, with the description written to the JSON.
fn example_frames() -> Vec<(&'static str, &'static str, Frame)> {
    let periods13: Vec<(i16, i16)> = (0..13).map(|i| (1990 + i, 1010 - i)).collect();
    vec![
        (
            "host_hello",
            "HostHello { protocol_version: 4 }, seq 0",
            Frame::new(0, Message::HostHello(HostHello::current())),
        ),
        (
            "mcu_hello",
            "McuHello { protocol_version: 4, firmware_version: 0x0102, pi_period_us: 33000, \
             max_periods: 13, watchdog_cycles: 2, counts_per_wheel_rev: 576, \
             wheel_radius_um: 34000, wheel_separation_um: 147000, turn_sign: +1 }, seq 0",
            Frame::new(
                0,
                Message::McuHello(McuHello {
                    protocol_version: 4,
                    firmware_version: 0x0102,
                    pi_period_us: 33_000,
                    max_periods: 13,
                    watchdog_cycles: 2,
                    robot: RobotFacts {
                        counts_per_wheel_rev: 576,
                        wheel_radius_um: 34_000,
                        wheel_separation_um: 147_000,
                        turn_sign: 1,
                    },
                }),
            ),
        ),
        (
            "setpoint",
            "Setpoint { right_mrad_s: 1500, left_mrad_s: -1500, answers_cycle: 41 }, seq 0x1234",
            Frame::new(0x1234, setpoint_1500()),
        ),
        (
            "stop",
            "Stop, seq 0x0100",
            Frame::new(0x0100, Message::Stop),
        ),
        (
            "telemetry_3_periods",
            "Telemetry { tick_ms: 123456, cycle: 42, lag_us: 90000, status: SATURATED_LEFT \
             (0x04), last_setpoint_seq: 41, setpoint: (1500, -1500), counts: (right 123456, \
             left -654321), periods: [(1480, -1510), (1502, -1499), (0, -32768)] }, seq 7",
            Frame::new(
                7,
                telemetry(
                    123_456,
                    42,
                    90_000,
                    StatusFlags::SATURATED_LEFT,
                    41,
                    (1500, -1500),
                    (123_456, -654_321),
                    &[(1480, -1510), (1502, -1499), (0, -32768)],
                ),
            ),
        ),
        (
            "telemetry_stopped",
            "Telemetry { tick_ms: 0, cycle: 0, lag_us: 0, status: WATCHDOG_TRIPPED | STOPPED \
             (0x11), last_setpoint_seq: 0, setpoint: (0, 0), counts: (0, 0), periods: [] }, \
             seq 65535",
            Frame::new(
                0xFFFF,
                telemetry(
                    0,
                    0,
                    0,
                    StatusFlags::WATCHDOG_TRIPPED | StatusFlags::STOPPED,
                    0,
                    (0, 0),
                    (0, 0),
                    &[],
                ),
            ),
        ),
        (
            "telemetry_13_periods",
            "Telemetry { tick_ms: 4294967295, cycle: 100000, lag_us: 90000, status: 0, \
             last_setpoint_seq: 99999 mod 65536 = 34463, setpoint: (2000, 1000), counts: \
             (right 2147483647 = i32::MAX, left -2147483648 = i32::MIN), periods: 13 x \
             (right 1990 + i, left 1010 - i) for i = 0, 1, ..., 12 }, seq 0xFFFE",
            Frame::new(
                0xFFFE,
                telemetry(
                    u32::MAX,
                    100_000,
                    90_000,
                    StatusFlags::empty(),
                    34_463,
                    (2000, 1000),
                    (i32::MAX, i32::MIN),
                    &periods13,
                ),
            ),
        ),
    ]
}

const HOST_HELLO: [u8; 11] = [
    0x02, 0x01, 0x01, 0x03, 0x01, 0x04, 0x81, 0xDD, 0xBE, 0x82, 0x00,
];
const MCU_HELLO: [u8; 32] = [
    0x02, 0x81, 0x01, 0x07, 0x16, 0x04, 0x02, 0x01, 0xE8, 0x80, 0x01, 0x05, 0x0D, 0x02, 0x40, 0x02,
    0x01, 0x03, 0xD0, 0x84, 0x01, 0x04, 0x38, 0x3E, 0x02, 0x02, 0x01, 0x96, 0xBC, 0x91, 0x83, 0x00,
];
const SETPOINT: [u8; 18] = [
    0x0A, 0x02, 0x34, 0x12, 0x08, 0xDC, 0x05, 0x24, 0xFA, 0x29, 0x01, 0x01, 0x01, 0x88, 0xAC, 0xC3,
    0x83, 0x00,
];
const STOP: [u8; 10] = [0x02, 0x03, 0x02, 0x01, 0x01, 0x80, 0xE3, 0xA6, 0x80, 0x00];
const TELEMETRY_3_PERIODS: [u8; 50] = [
    0x03, 0x82, 0x07, 0x05, 0x28, 0x40, 0xE2, 0x01, 0x02, 0x2A, 0x01, 0x01, 0x04, 0x90, 0x5F, 0x01,
    0x03, 0x04, 0x29, 0x08, 0xDC, 0x05, 0x24, 0xFA, 0x40, 0xE2, 0x01, 0x0E, 0x0F, 0x04, 0xF6, 0xFF,
    0x03, 0xC8, 0x05, 0x1A, 0xFA, 0xDE, 0x05, 0x25, 0xFA, 0x01, 0x01, 0x02, 0x80, 0xA8, 0xE5, 0xED,
    0x83, 0x00,
];
const TELEMETRY_STOPPED: [u8; 38] = [
    0x05, 0x82, 0xFF, 0xFF, 0x1C, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x02, 0x11, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01, 0x01,
    0x01, 0x9C, 0xC0, 0xE8, 0x80, 0x00,
];
const TELEMETRY_13_PERIODS: [u8; 90] = [
    0x0C, 0x82, 0xFE, 0xFF, 0x50, 0xFF, 0xFF, 0xFF, 0xFF, 0xA0, 0x86, 0x01, 0x04, 0x90, 0x5F, 0x01,
    0x01, 0x0B, 0x9F, 0x86, 0xD0, 0x07, 0xE8, 0x03, 0xFF, 0xFF, 0xFF, 0x7F, 0x01, 0x01, 0x37, 0x80,
    0x0D, 0xC6, 0x07, 0xF2, 0x03, 0xC7, 0x07, 0xF1, 0x03, 0xC8, 0x07, 0xF0, 0x03, 0xC9, 0x07, 0xEF,
    0x03, 0xCA, 0x07, 0xEE, 0x03, 0xCB, 0x07, 0xED, 0x03, 0xCC, 0x07, 0xEC, 0x03, 0xCD, 0x07, 0xEB,
    0x03, 0xCE, 0x07, 0xEA, 0x03, 0xCF, 0x07, 0xE9, 0x03, 0xD0, 0x07, 0xE8, 0x03, 0xD1, 0x07, 0xE7,
    0x03, 0xD2, 0x07, 0xE6, 0x03, 0xD0, 0xF1, 0xD1, 0x83, 0x00,
];

fn expected_bytes(name: &str) -> &'static [u8] {
    match name {
        "host_hello" => &HOST_HELLO,
        "mcu_hello" => &MCU_HELLO,
        "setpoint" => &SETPOINT,
        "stop" => &STOP,
        "telemetry_3_periods" => &TELEMETRY_3_PERIODS,
        "telemetry_stopped" => &TELEMETRY_STOPPED,
        "telemetry_13_periods" => &TELEMETRY_13_PERIODS,
        other => panic!("no fixed bytes for {other}"),
    }
}

fn encoded(frame: &Frame) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(frame, &mut buf);
    buf[..n].to_vec()
}

#[test]
fn encoder_matches_fixed_vectors() {
    for (name, _, frame) in example_frames() {
        let want = expected_bytes(name);
        assert_eq!(encoded(&frame), want, "{name}");
        assert_eq!(frame.message.encoded_len(), want.len(), "{name}");
    }
}

#[test]
fn decoder_accepts_fixed_vectors() {
    for (name, _, frame) in example_frames() {
        let mut d = Decoder::new();
        let got: Vec<_> = d.feed(expected_bytes(name)).collect();
        assert_eq!(got, vec![Ok(frame)], "{name}");
        assert_eq!(decode(expected_bytes(name)), Ok(frame), "{name}");
    }
}

/// The trailer's CRC field (3 bytes, 7 + 7 + 2 bits, bit 7 set in each).
fn crc_field(c: u16) -> [u8; 3] {
    [
        0x80 | (c & 0x7F) as u8,
        0x80 | ((c >> 7) & 0x7F) as u8,
        0x80 | (c >> 14) as u8,
    ]
}

#[test]
fn fixed_vectors_crc_checks_out_independently() {
    // Raw (pre-COBS) bytes of the setpoint vector, spelled out field by field.
    let raw = [
        0x02, 0x34, 0x12, 0x08, 0xDC, 0x05, 0x24, 0xFA, 0x29, 0x00, 0x00, 0x00,
    ];
    let mut buf = [0u8; MAX_RAW_FRAME_LEN];
    let frame = Frame::new(0x1234, setpoint_1500());
    let n = encode_raw(&frame, &mut buf);
    assert_eq!(&buf[..n], &raw[..]);
    // COBS: code 0x0A = the 9 non-zero bytes up to answers_cycle's 0x29 and the first zero,
    // then 01 01 for the other two zeros and 01 to end; then the length byte 0x80 | 8; the
    // CRC covers those fourteen bytes.
    let covered = [
        0x0A, 0x02, 0x34, 0x12, 0x08, 0xDC, 0x05, 0x24, 0xFA, 0x29, 0x01, 0x01, 0x01, 0x88,
    ];
    let crc = crc16_bitwise(&covered);
    assert_eq!(crc_field(crc), [0xAC, 0xC3, 0x83]);
    // Every vector: the last three bytes before the delimiter carry the
    // bitwise CRC of everything before them, and the byte before those is
    // 0x80 | payload length.
    for (name, _, frame) in example_frames() {
        let w = expected_bytes(name);
        let n = w.len() - 1;
        assert_eq!(w[n], 0, "{name}");
        assert_eq!(crc_field(crc16_bitwise(&w[..n - 3])), w[n - 3..n], "{name}");
        assert_eq!(
            usize::from(w[n - 4]),
            0x80 | frame.message.payload_len(),
            "{name}"
        );
        assert_eq!(
            w.len(),
            frame.message.payload_len() + FRAME_OVERHEAD,
            "{name}"
        );
    }
}

fn from_hex(s: &str) -> Vec<u8> {
    assert!(s.len().is_multiple_of(2), "odd hex length");
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex digit"))
        .collect()
}

fn to_hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The JSON text of `test-vectors.json` as the encoder produces it (keys in the order name,
/// description, hex; two-space indent).
fn json_text() -> String {
    let q = |s: &str| serde_json::to_string(s).expect("serialisable");
    let entries: Vec<String> = example_frames()
        .iter()
        .map(|(name, desc, frame)| {
            format!(
                "  {{\n    \"name\": {},\n    \"description\": {},\n    \"hex\": {}\n  }}",
                q(name),
                q(desc),
                q(&to_hex(&encoded(frame)))
            )
        })
        .collect();
    format!("[\n{}\n]\n", entries.join(",\n"))
}

/// `test-vectors.json` is generated from `example_frames()` by this test:
/// `UPDATE_TEST_VECTORS=1 cargo test -p link-protocol --test vectors json_file_matches_encoder`
/// rewrites it; otherwise the file must match byte for byte. The fixed byte arrays above are
/// the independent check (`tests/independent_vectors.py`), and the firmware's C encoder checks
/// the JSON again (`make -C firmware test`).
#[test]
fn json_file_matches_encoder() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/test-vectors.json");
    if std::env::var_os("UPDATE_TEST_VECTORS").is_some() {
        std::fs::write(path, json_text()).expect("writing test-vectors.json");
    }
    let text = std::fs::read_to_string(path).expect("reading test-vectors.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let entries = json.as_array().expect("top level is a list");
    let frames = example_frames();
    assert_eq!(entries.len(), frames.len(), "vector count");
    for (entry, (name, desc, frame)) in entries.iter().zip(&frames) {
        assert_eq!(entry["name"].as_str(), Some(*name));
        assert_eq!(entry["description"].as_str(), Some(*desc), "{name}");
        let hex = from_hex(entry["hex"].as_str().expect("hex"));
        assert_eq!(hex, encoded(frame), "{name}: JSON vs encoder");
        assert_eq!(hex, expected_bytes(name), "{name}: JSON vs fixed bytes");
        assert_eq!(decode(&hex), Ok(*frame), "{name}: decode");
    }
    assert_eq!(text, json_text(), "test-vectors.json is not as generated");
}

/// Exhaustive single-byte corruption of every example frame: each byte
/// (delimiter included) replaced by each of the other 255 values. Every
/// result is rejected: nothing is accepted, neither a different frame nor
/// the original (docs/protocol.md section 4 has the argument).
#[test]
fn every_single_byte_corruption_is_rejected() {
    let mut rejected = 0u64;
    for (name, _, _) in example_frames() {
        let wire = expected_bytes(name);
        for pos in 0..wire.len() {
            for v in 0..=255u8 {
                if v == wire[pos] {
                    continue;
                }
                let mut bad = wire.to_vec();
                bad[pos] = v;
                bad.push(0); // flush in case the delimiter itself was hit
                let mut d = Decoder::new();
                for r in d.feed(&bad) {
                    assert!(r.is_err(), "{name}: byte {pos} -> {v:#04X} accepted: {r:?}");
                    rejected += 1;
                }
            }
        }
    }
    assert!(rejected > 0);
}

/// Survey: exhaustive single-byte corruption of many pseudo-random frames
/// with zero-rich payloads (many COBS code bytes), counting corruptions
/// accepted as a *different* frame (protocol v1 let 66 in 306 M through);
/// asserts there are none, and that nothing is accepted at all.
/// Run with
/// `cargo test --release -p link-protocol --test vectors -- --ignored --nocapture`;
/// `SURVEY_FRAMES` sets the number of frames (default 2000).
#[test]
#[ignore = "slow survey; prints the residual false-accept rate"]
fn corruption_survey() {
    let frames: usize = std::env::var("SURVEY_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let mut state: u64 = 0x1234_5678_9ABC_DEF0;
    let mut rnd = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut trials, mut code_trials, mut accepted_different, mut accepted_same) =
        (0u64, 0u64, 0u64, 0u64);
    for _ in 0..frames {
        let n = (rnd() % (MAX_PERIODS as u64 + 1)) as usize;
        let mut p = PeriodSpeeds::new();
        for _ in 0..n {
            let x = rnd();
            p.push(WheelSpeeds::new(
                x as i16 & 0x0F0F,
                (x >> 16) as i16 & 0x00FF,
            ))
            .unwrap();
        }
        let message = Message::Telemetry(Telemetry {
            tick_ms: (rnd() & 0x00FF_00FF) as u32,
            cycle: (rnd() % 300) as u32,
            lag_us: 0,
            status: StatusFlags::empty(),
            last_setpoint_seq: rnd() as u16 & 0xFF,
            setpoint: WheelSpeeds::new(rnd() as i16 & 0xFF, 0),
            counts: WheelCounts::new((rnd() & 0x00FF_0F00) as i32, -((rnd() & 0xFF) as i32)),
            periods: p,
        });
        let frame = Frame::new(rnd() as u16 & 0xFF, message);
        let wire = encoded(&frame);
        let mut code_pos = Vec::new();
        let mut i = 0;
        while i < wire.len() - 1 - TRAILER_LEN {
            code_pos.push(i);
            i += usize::from(wire[i]);
        }
        for pos in 0..wire.len() {
            for v in 0..=255u8 {
                if v == wire[pos] {
                    continue;
                }
                let mut bad = wire.clone();
                bad[pos] = v;
                bad.push(0);
                trials += 1;
                if v != 0 && code_pos.contains(&pos) {
                    code_trials += 1;
                }
                let mut d = Decoder::new();
                for r in d.feed(&bad) {
                    match r {
                        Ok(f) if f == frame => accepted_same += 1,
                        Ok(_) => accepted_different += 1,
                        Err(_) => {}
                    }
                }
            }
        }
    }
    println!(
        "{frames} frames, {trials} single-byte corruptions ({code_trials} on COBS code bytes): \
         {accepted_different} accepted as a different frame ({:.2e} per corruption, \
         {:.2e} per code-byte corruption)",
        accepted_different as f64 / trials as f64,
        accepted_different as f64 / code_trials.max(1) as f64
    );
    assert_eq!(accepted_different, 0);
    assert_eq!(accepted_same, 0);
}

#[test]
fn largest_telemetry_fills_max_frame_len() {
    let periods: Vec<(i16, i16)> = (0..MAX_PERIODS as i16).map(|i| (i + 1, -i - 1)).collect();
    let frame = Frame::new(
        1,
        telemetry(1, 2, 3, StatusFlags::FAULT, 4, (5, 6), (7, -8), &periods),
    );
    let wire = encoded(&frame);
    assert_eq!(wire.len(), MAX_FRAME_LEN);
    assert_eq!(frame.message.encoded_len(), MAX_FRAME_LEN);
    assert_eq!(decode(&wire), Ok(frame));
}
