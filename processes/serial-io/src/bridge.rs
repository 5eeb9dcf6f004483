//! Pure conversions between wire frames and pipeline samples (no I/O, unit-tested).

use link_protocol::{
    check_robot_facts, mrad_s_to_rad_s, McuHello, RobotFacts, StatusFlags,
    Telemetry as WireTelemetry, WheelSpeeds as WireSpeeds,
};
use scenario::{RobotParams, Scenario};
use shared_types::{Telemetry, WheelPair, STATUS_FAULT, STATUS_STOPPED, STATUS_WATCHDOG};
use std::path::Path;

/// The robot facts (docs/protocol.md section 5.4) of a scenario's robot, as the McuHello
/// carries them.
pub fn host_robot_facts(robot: &RobotParams) -> RobotFacts {
    RobotFacts::from_si(
        robot.motor.counts_per_wheel_rev(),
        robot.wheel_radius_m,
        robot.wheel_separation_m,
    )
}

/// Step 5 of the handshake (docs/protocol.md section 7): the McuHello's robot facts must equal
/// the scenario's robot. The error names the fact and both values, e.g. "robot mismatch:
/// microcontroller reports wheel radius 30000 um, host expects 34000 um (scenario X)".
pub fn check_robot(hello: &McuHello, host: &RobotFacts, scenario: &str) -> Result<(), String> {
    check_robot_facts(hello, host).map_err(|e| format!("{e} (scenario {scenario})"))
}

/// The robot facts of a scenario file, to check each McuHello against.
pub fn scenario_robot_facts(scenario: &Path) -> Result<RobotFacts, String> {
    let (s, _) = Scenario::load(scenario).map_err(|e| {
        format!(
            "cannot check the microcontroller's robot facts against the scenario {}: {e}",
            scenario.display()
        )
    })?;
    Ok(host_robot_facts(&s.robot))
}

/// The wire's status flags as the pipeline's STATUS_* bits. Saturation bits have no pipeline
/// counterpart; `STATUS_SIMULATED` is never set (a real link has no true pose).
pub fn status_bits(flags: StatusFlags) -> u32 {
    let mut s = 0;
    if flags.contains(StatusFlags::WATCHDOG_TRIPPED) {
        s |= STATUS_WATCHDOG;
    }
    if flags.contains(StatusFlags::FAULT) {
        s |= STATUS_FAULT;
    }
    if flags.contains(StatusFlags::STOPPED) {
        s |= STATUS_STOPPED;
    }
    s
}

pub fn wheel_pair(w: WireSpeeds) -> WheelPair {
    WheelPair {
        right_rad_s: mrad_s_to_rad_s(w.right_mrad_s),
        left_rad_s: mrad_s_to_rad_s(w.left_mrad_s),
    }
}

/// One Telemetry frame as the pipeline's sample. `cycle` is the host's cycle number,
/// `setpoint_next` the last setpoint the host sent (as quantised on the wire) and
/// `last_setpoint_seq` the sample sequence number it came from. Stamps are the caller's.
pub fn telemetry_sample(
    frame: &WireTelemetry,
    hello: &McuHello,
    cycle: u64,
    setpoint_next: WheelPair,
    last_setpoint_seq: u64,
) -> Telemetry {
    let mut t = Telemetry {
        n_periods: frame.periods.len() as u32,
        status: status_bits(frame.status),
        pi_period_s: f64::from(hello.pi_period_us) / 1e6,
        lag_s: f64::from(frame.lag_us) / 1e6,
        setpoint_in_force: wheel_pair(frame.setpoint),
        setpoint_next,
        last_setpoint_seq,
        count_right: frame.counts.right,
        count_left: frame.counts.left,
        mcu_cycle: frame.cycle,
        counts_per_wheel_rev: hello.robot.counts_per_wheel_rev,
        ..Default::default()
    };
    t.header.cycle = cycle;
    for (dst, src) in t.measured.iter_mut().zip(frame.periods.iter()) {
        *dst = wheel_pair(*src);
    }
    t
}

/// Extends the MCU's u32 cycle counter to the host's monotonic u64 cycle number: a forward jump
/// (lost frames) is kept, a backward one (the MCU rebooted) counts as one cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleCounter {
    last: Option<(u32, u64)>,
}

impl CycleCounter {
    /// The MCU's `cycle` of host cycle `host`, counted back from the newest telemetry (a
    /// setpoint answers one of the last few); `None` before any telemetry or for a cycle
    /// after the newest.
    pub fn mcu_cycle_of(&self, host: u64) -> Option<u32> {
        let (mcu, newest) = self.last?;
        let back = newest.checked_sub(host)?;
        Some(mcu.wrapping_sub(back as u32))
    }

    pub fn next(&mut self, mcu_cycle: u32) -> u64 {
        let host = match self.last {
            None => u64::from(mcu_cycle),
            Some((prev, host)) => {
                let d = mcu_cycle.wrapping_sub(prev);
                if d > 0 && d < 1 << 31 {
                    host + u64::from(d)
                } else {
                    host + 1
                }
            }
        };
        self.last = Some((mcu_cycle, host));
        host
    }
}

/// Remembers which pipeline sample each recent Setpoint frame carried, so an echoed wire `seq`
/// maps back to the sample's sequence number. Fixed size, no allocation.
#[derive(Debug, Clone, Copy, Default)]
pub struct SentSetpoints {
    ring: [(u16, u64); 32],
    next: usize,
}

impl SentSetpoints {
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    pub fn record(&mut self, wire_seq: u16, sample_seq: u64) {
        self.ring[self.next % self.ring.len()] = (wire_seq, sample_seq);
        self.next = self.next.wrapping_add(1);
    }

    /// The sample sequence number sent with `wire_seq`, 0 when unknown (none yet, or too old).
    pub fn sample_seq(&self, wire_seq: u16) -> u64 {
        self.ring
            .iter()
            .find(|(w, s)| *w == wire_seq && *s != 0)
            .map_or(0, |(_, s)| *s)
    }
}

/// Wire time of `bytes` at `baud` (10 bits per byte), in ns.
pub fn wire_time_ns(bytes: usize, baud: u32) -> u64 {
    (bytes as u64 * 10 * 1_000_000_000) / u64::from(baud.max(1))
}

#[cfg(test)]
mod tests {
    use super::*;
    use link_protocol::{
        decode, encode, Frame, Message, PeriodSpeeds, RobotFacts, WheelCounts, MAX_FRAME_LEN,
    };

    fn hello() -> McuHello {
        McuHello {
            protocol_version: 1,
            firmware_version: 0x0100,
            pi_period_us: 33_000,
            max_periods: 13,
            watchdog_cycles: 2,
            robot: RobotFacts::from_si(576, 0.034, 0.147),
        }
    }

    fn wire(n: usize, status: StatusFlags) -> WireTelemetry {
        let mut periods = PeriodSpeeds::new();
        for i in 0..n {
            periods
                .push(WireSpeeds::new(1000 + i as i16, -(i as i16) * 500))
                .unwrap();
        }
        WireTelemetry {
            tick_ms: 4800,
            cycle: 10,
            lag_us: 51_000,
            status,
            last_setpoint_seq: 7,
            setpoint: WireSpeeds::new(3000, -1500),
            counts: WheelCounts::new(1000, -1000),
            periods,
        }
    }

    #[test]
    fn telemetry_converts_units_and_fields() {
        // Through the real encoder and decoder, as on the wire.
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(
            &Frame::new(3, Message::Telemetry(wire(13, StatusFlags::empty()))),
            &mut buf,
        );
        let Message::Telemetry(w) = decode(&buf[..n]).unwrap().message else {
            panic!("not a telemetry frame")
        };
        let next = WheelPair {
            right_rad_s: 2.5,
            left_rad_s: 2.0,
        };
        let t = telemetry_sample(&w, &hello(), 42, next, 99);
        assert_eq!(t.header.cycle, 42);
        assert_eq!(t.n_periods, 13);
        assert_eq!(t.status, 0);
        assert!((t.pi_period_s - 0.033).abs() < 1e-12);
        assert!((t.lag_s - 0.051).abs() < 1e-12);
        assert_eq!(t.measured[0].right_rad_s, 1.0);
        assert_eq!(t.measured[12].right_rad_s, 1.012);
        assert_eq!(t.measured[12].left_rad_s, -6.0);
        assert_eq!(t.measured[13], WheelPair::default());
        assert_eq!(t.setpoint_in_force.right_rad_s, 3.0);
        assert_eq!(t.setpoint_in_force.left_rad_s, -1.5);
        assert_eq!(t.setpoint_next, next);
        assert_eq!(t.last_setpoint_seq, 99);
        assert_eq!(t.true_pose, Default::default());
        assert!(t.check().is_ok());
    }

    #[test]
    fn telemetry_carries_the_counts_and_the_mcu_cycle() {
        let mut w = wire(13, StatusFlags::empty());
        w.counts = WheelCounts::new(i32::MAX, i32::MIN);
        w.cycle = u32::MAX;
        let t = telemetry_sample(&w, &hello(), 42, WheelPair::default(), 0);
        assert_eq!((t.count_right, t.count_left), (i32::MAX, i32::MIN));
        assert_eq!(t.mcu_cycle, u32::MAX);
        assert_eq!(t.counts_per_wheel_rev, 576);
    }

    #[test]
    fn the_scenario_robot_must_match_the_mcu_hello() {
        let paper =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml");
        let mut h = hello();
        h.protocol_version = link_protocol::PROTOCOL_VERSION;
        let facts = scenario_robot_facts(&paper).expect("the paper's robot");
        let source = paper.display().to_string();
        assert_eq!(check_robot(&h, &facts, &source), Ok(()));
        h.robot.wheel_separation_um = 150_000;
        let e = check_robot(&h, &facts, &source).expect_err("a mismatch");
        assert!(
            e.contains("wheel separation 2L 150000 um, host expects 147000 um"),
            "{e}"
        );
        assert!(e.contains("paper.toml"), "{e}");
        let e = scenario_robot_facts(std::path::Path::new("/nonexistent.toml"))
            .expect_err("no scenario");
        assert!(
            e.contains("cannot check the microcontroller's robot facts"),
            "{e}"
        );
    }

    #[test]
    fn status_bits_map_and_simulated_is_never_set() {
        use shared_types::STATUS_SIMULATED;
        assert_eq!(status_bits(StatusFlags::WATCHDOG_TRIPPED), STATUS_WATCHDOG);
        assert_eq!(status_bits(StatusFlags::FAULT), STATUS_FAULT);
        assert_eq!(status_bits(StatusFlags::STOPPED), STATUS_STOPPED);
        let all = status_bits(StatusFlags::from_bits(0xFF));
        assert_eq!(all, STATUS_WATCHDOG | STATUS_FAULT | STATUS_STOPPED);
        assert_eq!(all & STATUS_SIMULATED, 0);
        assert_eq!(
            status_bits(StatusFlags::SATURATED_LEFT | StatusFlags::SATURATED_RIGHT),
            0
        );
        let t = telemetry_sample(
            &wire(0, StatusFlags::STOPPED | StatusFlags::WATCHDOG_TRIPPED),
            &hello(),
            0,
            WheelPair::default(),
            0,
        );
        assert_eq!(t.status, STATUS_STOPPED | STATUS_WATCHDOG);
        assert_eq!(t.n_periods, 0);
    }

    #[test]
    fn cycle_numbers_stay_monotonic() {
        let mut c = CycleCounter::default();
        assert_eq!(c.next(5), 5);
        assert_eq!(c.next(6), 6);
        assert_eq!(c.next(9), 9, "lost frames leave a gap");
        assert_eq!(c.next(0), 10, "MCU reboot: one more cycle");
        assert_eq!(c.next(1), 11);
        let mut w = CycleCounter::default();
        assert_eq!(w.next(u32::MAX), u64::from(u32::MAX));
        assert_eq!(w.next(0), u64::from(u32::MAX) + 1, "u32 wrap");
        assert_eq!(
            w.next(0),
            u64::from(u32::MAX) + 2,
            "a repeat is not a step back"
        );
    }

    #[test]
    fn echoed_wire_seq_maps_back_to_the_sample() {
        let mut s = SentSetpoints::default();
        assert_eq!(s.sample_seq(0), 0);
        for k in 0..40u16 {
            s.record(k, 1000 + u64::from(k));
        }
        assert_eq!(s.sample_seq(39), 1039);
        assert_eq!(s.sample_seq(8), 1008);
        assert_eq!(s.sample_seq(7), 0, "older than the ring");
        s.clear();
        assert_eq!(s.sample_seq(39), 0);
    }

    #[test]
    fn wire_time_matches_the_byte_budget() {
        // docs/protocol.md section 10: 82 B telemetry + 14 B setpoint = 8333 us at 115200.
        assert_eq!(wire_time_ns(96, 115_200), 8_333_333);
        assert_eq!(wire_time_ns(14, 115_200), 1_215_277);
    }
}
