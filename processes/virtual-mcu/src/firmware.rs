//! The firmware's protocol side: frames in, frames out, around a `SimMicrocontroller`.

use link_protocol::{
    encode, setpoint_age, Decoder, DecoderCounters, Frame, McuHello, Message, PeriodSpeeds,
    RobotFacts, SequenceTracker, Setpoint, StatusFlags, Telemetry as WireTelemetry, WheelCounts,
    WheelSpeeds as WireSpeeds, MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use plant::SimRobotConfig;
use shared_types::{
    SetpointSample, Telemetry, WheelPair, STATUS_FAULT, STATUS_STOPPED, STATUS_WATCHDOG,
};
use stages::{Received, SimMicrocontroller};

/// Firmware build version announced in the McuHello (major × 256 + minor).
pub const FIRMWARE_VERSION: u16 = 0x0100;

/// What a received byte completed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RxEvent {
    /// A HostHello: the caller sends an McuHello.
    HelloRequested,
    Setpoint,
    Stop,
    /// A frame that is not for the MCU, a stale Setpoint, or a bad frame.
    Ignored,
}

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FirmwareCounters {
    pub host_hellos: u64,
    pub version_mismatches: u64,
    pub setpoints: u64,
    pub stale_setpoints: u64,
    /// Setpoints refused at the cycle start for their age (more than
    /// `link_protocol::MAX_SETPOINT_AGE_CYCLES` cycles since the Telemetry they answer).
    pub aged_setpoints: u64,
    pub setpoints_ignored_version: u64,
    pub stops: u64,
    pub wrong_direction: u64,
    /// Cycles' worth of time the loop stalled (`stall_slot`).
    pub stalled_slots: u64,
    /// Reboots (`boot_slot`): RAM lost, counts, clock and cycle counter restarted.
    pub reboots: u64,
}

/// Shared status bits to the wire's.
pub fn status_to_wire(status: u32) -> StatusFlags {
    let mut f = StatusFlags::empty();
    if status & STATUS_WATCHDOG != 0 {
        f.insert(StatusFlags::WATCHDOG_TRIPPED);
    }
    if status & STATUS_FAULT != 0 {
        f.insert(StatusFlags::FAULT);
    }
    if status & STATUS_STOPPED != 0 {
        f.insert(StatusFlags::STOPPED);
    }
    f
}

fn speeds(w: WheelPair) -> WireSpeeds {
    WireSpeeds::from_rad_s(w.right_rad_s, w.left_rad_s)
}

/// One simulated cycle's telemetry as the firmware sends it; `counts` are the encoders'
/// cumulative counts at the end of the last PI period (sent as wrapping i32).
pub fn telemetry_to_wire(
    t: &Telemetry,
    tick_ms: u32,
    last_setpoint_seq: u16,
    counts: (i64, i64),
) -> WireTelemetry {
    let mut periods = PeriodSpeeds::new();
    let n = (t.n_periods as usize).min(t.measured.len());
    for m in &t.measured[..n] {
        // At most MAX_PI_PERIODS = MAX_PERIODS entries: push cannot fail.
        let _ = periods.push(speeds(*m));
    }
    WireTelemetry {
        tick_ms,
        cycle: t.header.cycle as u32,
        lag_us: (t.lag_s * 1e6).round() as u32,
        status: status_to_wire(t.status),
        last_setpoint_seq,
        setpoint: speeds(t.setpoint_in_force),
        // The firmware's i32 counters: the low 32 bits, wrapping (protocol section 5.5).
        counts: WheelCounts::new(counts.0 as i32, counts.1 as i32),
        periods,
    }
}

/// The firmware: the simulated microcontroller plus the protocol state of section 6-9.
pub struct Firmware {
    mcu: SimMicrocontroller,
    decoder: Decoder,
    rx_seq: SequenceTracker,
    tx_seq: u16,
    hello: McuHello,
    cycle_ms: f64,
    /// `millis()`: robot time since the last boot, ms.
    clock_ms: f64,
    /// The simulated cycle and encoder counts at the last boot: the wire's cycle counter and
    /// cumulative counts start from them at 0 (they live in RAM).
    cycle_base: u64,
    count_base: (i64, i64),
    /// The newest new Setpoint since the last cycle start, and its `seq`.
    pending: Option<(u16, Setpoint)>,
    last_setpoint_seq: u16,
    /// False after a HostHello of another protocol version, until a matching one.
    version_ok: bool,
    pub counters: FirmwareCounters,
}

impl Firmware {
    pub fn new(config: SimRobotConfig, announced_version: u8) -> Self {
        let pi_period_us = (config.robot.pi_period_s(config.cycle_s) * 1e6).round() as u32;
        let hello = McuHello {
            protocol_version: announced_version,
            firmware_version: FIRMWARE_VERSION,
            pi_period_us: pi_period_us.max(1),
            max_periods: config.robot.pi_periods_per_cycle.min(16) as u8,
            watchdog_cycles: config.watchdog_cycles.min(255) as u8,
            robot: RobotFacts::from_si(
                (f64::from(config.robot.motor.encoder_counts_per_rev)
                    * config.robot.motor.gear_ratio)
                    .round() as u32,
                config.robot.wheel_radius_m,
                config.robot.wheel_separation_m,
            ),
        };
        Self {
            cycle_ms: config.cycle_s * 1e3,
            clock_ms: 0.0,
            cycle_base: 0,
            count_base: (0, 0),
            mcu: SimMicrocontroller::new(config),
            decoder: Decoder::new(),
            rx_seq: SequenceTracker::new(),
            tx_seq: 0,
            hello,
            pending: None,
            last_setpoint_seq: 0,
            version_ok: true,
            counters: FirmwareCounters::default(),
        }
    }

    pub fn mcu(&self) -> &SimMicrocontroller {
        &self.mcu
    }

    pub fn hello(&self) -> McuHello {
        self.hello
    }

    pub fn decoder_counters(&self) -> DecoderCounters {
        self.decoder.counters()
    }

    fn frame(&mut self, message: Message, out: &mut [u8; MAX_FRAME_LEN]) -> usize {
        let n = encode(&Frame::new(self.tx_seq, message), out);
        self.tx_seq = self.tx_seq.wrapping_add(1);
        n
    }

    /// Encodes the McuHello into `out`.
    pub fn hello_frame(&mut self, out: &mut [u8; MAX_FRAME_LEN]) -> usize {
        self.frame(Message::McuHello(self.hello), out)
    }

    /// Runs one cycle: returns the simulated telemetry (with the true pose) and encodes the
    /// cycle's Telemetry frame into `out`, returning its length.
    pub fn run_cycle(&mut self, out: &mut [u8; MAX_FRAME_LEN]) -> (Telemetry, usize) {
        // Cycle start: the pending Setpoint is latched if it answers one of the last
        // MAX_SETPOINT_AGE_CYCLES Telemetry frames (protocol section 8), else refused. The
        // simulated microcontroller applies the rule, given the cycle the Setpoint answers in
        // its own numbering.
        if let Some((seq, sp)) = self.pending.take() {
            let age = setpoint_age(self.next_cycle(), sp.answers_cycle);
            let mut s = SetpointSample::default();
            s.header.seq = u64::from(seq);
            s.header.cycle = self.mcu.cycle().wrapping_sub(u64::from(age));
            s.wheels = WheelPair {
                right_rad_s: sp.speeds.right_rad_s(),
                left_rad_s: sp.speeds.left_rad_s(),
            };
            match self.mcu.receive(&s) {
                Ok(Received::Latched) => {
                    self.last_setpoint_seq = seq;
                    self.counters.setpoints += 1;
                }
                Ok(Received::Aged { .. }) => self.counters.aged_setpoints += 1,
                // Finite by construction (i16 mrad/s): never refused as non-finite.
                Err(_) => {}
            }
        }
        let tick_ms = self.clock_ms as u64 as u32;
        let t = self.mcu.run_cycle();
        self.clock_ms += self.cycle_ms;
        let (r, l) = self.mcu.robot().period_end_counts();
        let counts = (r - self.count_base.0, l - self.count_base.1);
        let mut wire = telemetry_to_wire(&t, tick_ms, self.last_setpoint_seq, counts);
        wire.cycle = t.header.cycle.wrapping_sub(self.cycle_base) as u32;
        let n = self.frame(Message::Telemetry(wire), out);
        (t, n)
    }

    /// The `cycle` the next Telemetry will carry.
    pub fn next_cycle(&self) -> u32 {
        self.mcu.cycle().wrapping_sub(self.cycle_base) as u32
    }

    /// A cycle's worth of time in which the loop hangs (fault injection): the motors hold
    /// their last command, the clock runs on, nothing is received, latched or sent.
    /// `counted`: the cycle counter counts the stalled slot (the other reading of a stall).
    pub fn stall_slot(&mut self, counted: bool) {
        let in_force = self.mcu.latch().in_force();
        self.mcu.run_silent_slot(in_force, counted);
        self.clock_ms += self.cycle_ms;
        self.counters.stalled_slots += 1;
    }

    /// A cycle's worth of time in which a booted board waits for the host (fault injection: a
    /// firmware that runs no cycle before a HostHello): motors off, the clock runs on, nothing
    /// is latched, counted or sent.
    pub fn wait_slot(&mut self) {
        self.mcu
            .run_silent_slot(kinematics::WheelSpeeds::ZERO, false);
        self.clock_ms += self.cycle_ms;
    }

    /// A reset (fault injection): RAM is lost and the motors are off while the board boots
    /// (one cycle's worth of time, the wheels running down); the sketch then starts as at
    /// power-up: stopped, clock, cycle counter, counts and sequence numbers at 0, receiver
    /// empty. The caller sends the boot McuHello.
    pub fn boot_slot(&mut self) {
        self.mcu.receive_stop();
        self.mcu
            .run_silent_slot(kinematics::WheelSpeeds::ZERO, false);
        self.clock_ms = 0.0;
        self.cycle_base = self.mcu.cycle();
        self.count_base = self.mcu.robot().period_end_counts();
        self.tx_seq = 0;
        self.decoder = Decoder::new();
        self.rx_seq.reset();
        self.pending = None;
        self.last_setpoint_seq = 0;
        self.version_ok = true;
        self.counters.reboots += 1;
    }

    /// Feeds one received byte; `drop_frame` decides whether a decoded frame is lost (fault
    /// injection) before it is acted on.
    pub fn push_byte(&mut self, byte: u8, drop_frame: impl FnOnce() -> bool) -> RxEvent {
        let Some(result) = self.decoder.push(byte) else {
            return RxEvent::Ignored;
        };
        let Ok(frame) = result else {
            return RxEvent::Ignored;
        };
        if drop_frame() {
            return RxEvent::Ignored;
        }
        self.apply(frame)
    }

    fn apply(&mut self, frame: Frame) -> RxEvent {
        match frame.message {
            Message::HostHello(h) => {
                self.counters.host_hellos += 1;
                // The host may have restarted: its numbering starts again.
                self.rx_seq.reset();
                self.version_ok = h.protocol_version == PROTOCOL_VERSION;
                if !self.version_ok {
                    self.counters.version_mismatches += 1;
                    // Stopped; setpoints are ignored until a matching HostHello, and the next
                    // one after that resumes motion.
                    self.mcu.receive_stop();
                }
                RxEvent::HelloRequested
            }
            Message::Setpoint(sp) => {
                if !self.version_ok {
                    self.counters.setpoints_ignored_version += 1;
                    return RxEvent::Ignored;
                }
                if !self.rx_seq.classify(frame.seq).is_new() {
                    self.counters.stale_setpoints += 1;
                    return RxEvent::Ignored;
                }
                // Latched (or refused for its age) at the next cycle start.
                self.pending = Some((frame.seq, sp));
                RxEvent::Setpoint
            }
            Message::Stop => {
                // Section 8: stopped at once, whatever the seq (a Stop is always obeyed, also a
                // duplicate or old one, and also after a HostHello of another version); only a
                // new one is echoed. A later new Setpoint resumes motion.
                if self.rx_seq.classify(frame.seq).is_new() {
                    self.last_setpoint_seq = frame.seq;
                }
                self.mcu.receive_stop();
                self.pending = None;
                self.counters.stops += 1;
                RxEvent::Stop
            }
            Message::McuHello(_) | Message::Telemetry(_) => {
                self.counters.wrong_direction += 1;
                RxEvent::Ignored
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use link_protocol::{decode, HostHello};

    fn firmware() -> Firmware {
        let mut config = SimRobotConfig::paper(kinematics::Pose2::new(0.0, 0.0, 0.0));
        config.cycle_s = 0.48;
        Firmware::new(config, PROTOCOL_VERSION)
    }

    /// A Setpoint of `mrad_s` on both wheels answering the last Telemetry, as a host sends it.
    fn send_sp(fw: &mut Firmware, seq: u16, mrad_s: i16) -> Vec<RxEvent> {
        let answers = fw.next_cycle().wrapping_sub(1);
        let m = Message::Setpoint(Setpoint::new(WireSpeeds::new(mrad_s, mrad_s), answers));
        send(fw, seq, m)
    }

    fn send(fw: &mut Firmware, seq: u16, m: Message) -> Vec<RxEvent> {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&Frame::new(seq, m), &mut buf);
        buf[..n]
            .iter()
            .map(|&b| fw.push_byte(b, || false))
            .filter(|e| *e != RxEvent::Ignored)
            .collect()
    }

    #[test]
    fn hello_announces_the_paper_cycle() {
        let mut fw = firmware();
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = fw.hello_frame(&mut buf);
        let f = decode(&buf[..n]).unwrap();
        assert_eq!(f.seq, 0);
        let Message::McuHello(h) = f.message else {
            panic!("{f:?}")
        };
        assert_eq!(h.protocol_version, PROTOCOL_VERSION);
        assert_eq!(h.max_periods, 13);
        assert!(
            (h.pi_period_us as f64 - 0.48 * 1e6 * 0.0688).abs() < 2000.0,
            "{h:?}"
        );
        assert_eq!(h.watchdog_cycles, 2);
        assert_eq!(h.robot, RobotFacts::from_si(576, 0.034, 0.147));
        assert_eq!(link_protocol::handshake_check(&h), Ok(()));
    }

    #[test]
    fn telemetry_carries_cumulative_counts_and_every_cycle_is_counted() {
        let mut fw = firmware();
        send(&mut fw, 0, Message::HostHello(HostHello::current()));
        let mut prev: Option<WireTelemetry> = None;
        for k in 0..6u16 {
            send_sp(&mut fw, 1 + k, 3000);
            let w = telemetry(&mut fw);
            assert_eq!(w.cycle, u32::from(k));
            let (r, l) = fw.mcu().robot().period_end_counts();
            assert_eq!(w.counts, WheelCounts::new(r as i32, l as i32));
            if let Some(p) = prev {
                assert_eq!(link_protocol::cycle_gap(p.cycle, w.cycle), 1);
                let d = w.counts.delta_since(p.counts);
                // The periods' counts plus the lag's: at least the periods' own.
                let per_period: f64 = w.periods.iter().map(|s| s.right_rad_s()).sum::<f64>()
                    * (h_period_s(&fw))
                    * 576.0
                    / std::f64::consts::TAU;
                assert!(
                    f64::from(d.right) >= per_period - 13.0,
                    "{d:?} vs {per_period}"
                );
            }
            prev = Some(w);
        }
        let p = prev.unwrap();
        assert!(p.counts.right > 500 && p.counts.left > 500, "{p:?}");
    }

    fn h_period_s(fw: &Firmware) -> f64 {
        f64::from(fw.hello().pi_period_us) * 1e-6
    }

    /// Protocol section 6/8: a Stop is obeyed whatever its seq; only a new one is echoed.
    #[test]
    fn a_stale_stop_is_obeyed() {
        let mut fw = firmware();
        send(&mut fw, 0, Message::HostHello(HostHello::current()));
        send_sp(&mut fw, 50, 3000);
        let w = telemetry(&mut fw);
        assert!(!w.status.contains(StatusFlags::STOPPED));
        assert_eq!(w.last_setpoint_seq, 50);
        // seq 10 is older than 50: a Setpoint would be ignored, a Stop is obeyed.
        assert_eq!(send(&mut fw, 10, Message::Stop), vec![RxEvent::Stop]);
        let w = telemetry(&mut fw);
        assert!(w.status.contains(StatusFlags::STOPPED), "{w:?}");
        assert_eq!(w.setpoint, WireSpeeds::ZERO);
        assert_eq!(w.last_setpoint_seq, 50);
        // A duplicate of the last Setpoint's seq: obeyed too (already stopped, stays stopped).
        send_sp(&mut fw, 51, 3000);
        assert_eq!(send(&mut fw, 51, Message::Stop), vec![RxEvent::Stop]);
        let w = telemetry(&mut fw);
        assert!(w.status.contains(StatusFlags::STOPPED), "{w:?}");
        assert_eq!(fw.counters.stops, 2);
    }

    #[test]
    fn setpoints_drive_the_wheels_and_are_echoed() {
        let mut fw = firmware();
        let mut buf = [0u8; MAX_FRAME_LEN];
        assert_eq!(
            send(&mut fw, 0, Message::HostHello(HostHello::current())),
            vec![RxEvent::HelloRequested]
        );
        let mut last = None;
        for k in 0..8u16 {
            let ev = send_sp(&mut fw, 1 + k, 3000);
            assert_eq!(ev, vec![RxEvent::Setpoint]);
            let (t, n) = fw.run_cycle(&mut buf);
            let Message::Telemetry(w) = decode(&buf[..n]).unwrap().message else {
                panic!()
            };
            assert_eq!(w.cycle as u64, t.header.cycle);
            assert_eq!(w.last_setpoint_seq, 1 + k);
            assert_eq!(w.periods.len(), 13);
            last = Some(w);
        }
        let w = last.unwrap();
        let p = w.periods[12];
        assert!((p.right_mrad_s - 3000).abs() < 300, "{w:?}");
        assert!((p.left_mrad_s - 3000).abs() < 300, "{w:?}");
        assert!(!w.status.contains(StatusFlags::WATCHDOG_TRIPPED));
        // A duplicate is not applied.
        assert_eq!(
            send(
                &mut fw,
                8,
                Message::Setpoint(Setpoint::new(WireSpeeds::ZERO, 7))
            ),
            vec![]
        );
        assert_eq!(fw.counters.stale_setpoints, 1);
        // Stop is immediate.
        assert_eq!(send(&mut fw, 9, Message::Stop), vec![RxEvent::Stop]);
        let (_, n) = fw.run_cycle(&mut buf);
        let Message::Telemetry(w) = decode(&buf[..n]).unwrap().message else {
            panic!()
        };
        assert!(w.status.contains(StatusFlags::STOPPED));
        assert_eq!(w.setpoint, WireSpeeds::ZERO);
        assert_eq!(w.last_setpoint_seq, 9);
    }

    /// Protocol section 8 (v4): a Setpoint that reaches a cycle start more than
    /// MAX_SETPOINT_AGE_CYCLES after the Telemetry it answers (it waited in a buffer during a
    /// stall) is refused; a fresh one is latched.
    #[test]
    fn a_setpoint_older_than_its_age_limit_is_refused() {
        let mut fw = firmware();
        send(&mut fw, 0, Message::HostHello(HostHello::current()));
        for _ in 0..5 {
            telemetry(&mut fw);
        }
        let next = fw.next_cycle();
        let speeds = WireSpeeds::new(3000, 3000);
        let aged = Setpoint::new(speeds, next.wrapping_sub(3));
        send(&mut fw, 1, Message::Setpoint(aged));
        let w = telemetry(&mut fw);
        assert_eq!(fw.counters.aged_setpoints, 1);
        assert_eq!(fw.counters.setpoints, 0);
        assert_eq!(w.last_setpoint_seq, 0, "not latched: {w:?}");
        assert_eq!(w.setpoint, WireSpeeds::ZERO);
        // Two cycles old (a fast cycle's answer): latched.
        let ok = Setpoint::new(speeds, fw.next_cycle().wrapping_sub(2));
        send(&mut fw, 2, Message::Setpoint(ok));
        let w = telemetry(&mut fw);
        assert_eq!(w.last_setpoint_seq, 2);
        assert_eq!(fw.counters.setpoints, 1);
        // In force after the simulated robot's actuation delay.
        assert_eq!(telemetry(&mut fw).setpoint, speeds);
    }

    #[test]
    fn a_silent_host_trips_the_watchdog() {
        let mut fw = firmware();
        let mut buf = [0u8; MAX_FRAME_LEN];
        send_sp(&mut fw, 0, 3000);
        let flags: Vec<bool> = (0..5)
            .map(|_| {
                let (_, n) = fw.run_cycle(&mut buf);
                let Message::Telemetry(w) = decode(&buf[..n]).unwrap().message else {
                    panic!()
                };
                w.status.contains(StatusFlags::WATCHDOG_TRIPPED)
            })
            .collect();
        assert_eq!(flags, vec![false, false, true, true, true]);
    }

    #[test]
    fn a_host_of_another_version_stops_the_mcu() {
        let mut fw = firmware();
        send(
            &mut fw,
            0,
            Message::HostHello(HostHello {
                protocol_version: 9,
            }),
        );
        assert_eq!(fw.counters.version_mismatches, 1);
        assert_eq!(send_sp(&mut fw, 1, 1), vec![]);
        assert_eq!(fw.counters.setpoints_ignored_version, 1);
        assert!(fw.mcu().latch().stopped());
        // A matching HostHello, then a Setpoint: the MCU leaves the stopped state.
        send(&mut fw, 0, Message::HostHello(HostHello::current()));
        assert_eq!(send_sp(&mut fw, 1, 1), vec![RxEvent::Setpoint]);
        let mut buf = [0u8; MAX_FRAME_LEN];
        fw.run_cycle(&mut buf);
        assert!(!fw.mcu().latch().stopped());
    }

    fn telemetry(fw: &mut Firmware) -> WireTelemetry {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let (_, n) = fw.run_cycle(&mut buf);
        match decode(&buf[..n]).map(|f| f.message) {
            Ok(Message::Telemetry(w)) => w,
            other => panic!("telemetry expected, got {other:?}"),
        }
    }

    /// Protocol section 8: Stop zeroes at once, a later new Setpoint resumes motion.
    #[test]
    fn a_setpoint_after_a_stop_resumes_motion() {
        let mut fw = firmware();
        send(&mut fw, 0, Message::HostHello(HostHello::current()));
        fn drive(fw: &mut Firmware, seq: &mut u16, cycles: usize) -> WireTelemetry {
            let mut w = None;
            for _ in 0..cycles {
                send_sp(fw, *seq, 3000);
                *seq += 1;
                w = Some(telemetry(fw));
            }
            w.unwrap()
        }
        let mut seq = 1u16;
        let w = drive(&mut fw, &mut seq, 8);
        assert!((w.periods[12].right_mrad_s - 3000).abs() < 300, "{w:?}");
        assert_eq!(send(&mut fw, 100, Message::Stop), vec![RxEvent::Stop]);
        let w = telemetry(&mut fw);
        assert!(w.status.contains(StatusFlags::STOPPED));
        assert_eq!(w.setpoint, WireSpeeds::ZERO);
        assert_eq!(w.last_setpoint_seq, 100);
        // Still stopped while no Setpoint comes.
        let w = telemetry(&mut fw);
        assert!(w.status.contains(StatusFlags::STOPPED), "{w:?}");
        assert!(w.periods[12].right_mrad_s.abs() < 100, "{w:?}");
        // Setpoints again (new seq numbers): moving at speed within a few cycles.
        seq = 101;
        let w = drive(&mut fw, &mut seq, 1);
        assert!(!w.status.contains(StatusFlags::STOPPED), "{w:?}");
        assert_eq!(w.last_setpoint_seq, 101);
        let w = drive(&mut fw, &mut seq, 7);
        assert!((w.periods[12].right_mrad_s - 3000).abs() < 300, "{w:?}");
        assert_eq!(w.setpoint, WireSpeeds::new(3000, 3000));
        assert_eq!(fw.counters.stops, 1);
    }
}
