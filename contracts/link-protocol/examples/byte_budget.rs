//! Prints every frame's encoded size and wire time at 115200 baud, and the
//! per-cycle link budget quoted in docs/protocol.md.
//!
//! `cargo run -p link-protocol --example byte_budget`

use link_protocol::*;

fn telemetry(n: usize) -> Message {
    let periods = vec![WheelSpeeds::new(1234, -1234); n];
    Message::Telemetry(Telemetry {
        tick_ms: 0,
        cycle: 0,
        lag_us: 0,
        status: StatusFlags::empty(),
        last_setpoint_seq: 0,
        setpoint: WheelSpeeds::ZERO,
        counts: WheelCounts::new(123_456, -123_456),
        periods: PeriodSpeeds::from_slice(&periods).expect("n <= MAX_PERIODS"),
    })
}

/// Encodes the message for real, so the figures are the encoder's output.
fn wire_len(message: Message) -> usize {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode(&Frame::new(0, message), &mut buf);
    assert_eq!(n, message.encoded_len());
    n
}

fn main() {
    let hello = McuHello {
        protocol_version: PROTOCOL_VERSION,
        firmware_version: 1,
        pi_period_us: 30_000,
        max_periods: 13,
        watchdog_cycles: 2,
        robot: RobotFacts::from_si(576, 0.034, 0.147),
    };
    let rows: Vec<(&str, &str, Message)> = vec![
        (
            "HostHello",
            "host -> MCU",
            Message::HostHello(HostHello::current()),
        ),
        (
            "Setpoint",
            "host -> MCU",
            Message::Setpoint(Setpoint::new(WheelSpeeds::new(1000, 1000), 41)),
        ),
        ("Stop", "host -> MCU", Message::Stop),
        ("McuHello", "MCU -> host", Message::McuHello(hello)),
        ("Telemetry, 0 periods", "MCU -> host", telemetry(0)),
        ("Telemetry, 1 period", "MCU -> host", telemetry(1)),
        ("Telemetry, 13 periods", "MCU -> host", telemetry(13)),
        ("Telemetry, 16 periods", "MCU -> host", telemetry(16)),
    ];
    println!(
        "Link: {BAUD_RATE} baud 8N1, {BITS_PER_BYTE} bits/byte = {:.1} us/byte",
        wire_time_us(1, BAUD_RATE)
    );
    println!();
    println!("| frame | direction | payload B | raw frame B | on the wire B | wire time us |");
    println!("|---|---|---:|---:|---:|---:|");
    for (name, dir, m) in &rows {
        let wire = wire_len(*m);
        println!(
            "| {name} | {dir} | {} | {} | {wire} | {:.1} |",
            m.payload_len(),
            m.payload_len() + HEADER_LEN,
            wire_time_us(wire, BAUD_RATE)
        );
    }
    println!();

    let up = wire_len(telemetry(13));
    let down = wire_len(Message::Setpoint(Setpoint::default()));
    let up_us = wire_time_us(up, BAUD_RATE);
    let down_us = wire_time_us(down, BAUD_RATE);
    let both_us = wire_time_us(up + down, BAUD_RATE);
    println!(
        "One cycle's traffic: 1 Telemetry (13 periods) up + 1 Setpoint down = {up} + {down} = {} B",
        up + down
    );
    println!(
        "| cycle | MCU->host busy | host->MCU busy | both, if serialised | spare time, cycle ÷ traffic (serialised) |"
    );
    println!("|---|---:|---:|---:|---:|");
    for cycle_ms in [480.0f64, 10.0] {
        let cycle_us = cycle_ms * 1000.0;
        println!(
            "| {cycle_ms} ms | {up_us:.0} us ({:.1} %) | {down_us:.0} us ({:.1} %) | {both_us:.0} us ({:.1} %) | {:.0} us ({:.1}x) |",
            100.0 * up_us / cycle_us,
            100.0 * down_us / cycle_us,
            100.0 * both_us / cycle_us,
            cycle_us - both_us,
            cycle_us / both_us
        );
    }
    let max_us = wire_time_us(MAX_FRAME_LEN, BAUD_RATE);
    println!();
    println!(
        "Largest frame (Telemetry, {MAX_PERIODS} periods): {MAX_FRAME_LEN} B = {max_us:.0} us ({:.1} % of a 10 ms cycle)",
        100.0 * max_us / 10_000.0
    );
}
