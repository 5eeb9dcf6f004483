//! The link's state machine, without I/O: time, received bytes, setpoints and Stop commands in;
//! frames out through a [`Wire`], telemetry out through an [`Uplink`]. It does the handshake
//! (HostHello repeats, timeout), the fail-safe stop on a stale setpoint stream, losing the link
//! and reopening it with backoff, and the sequence and cycle bookkeeping. Unit-tested with a
//! fake wire and a manual clock; `crate::port` is the real wire.
//!
//! Nothing on the per-byte or per-cycle path allocates: frames are encoded into a stack buffer
//! and decoded by the fixed-buffer `Decoder`.

use crate::bridge::{telemetry_sample, wheel_pair, wire_time_ns, CycleCounter, SentSetpoints};
use crate::counters::{BadFrames, Counters};
use link_protocol::{
    encode, handshake_check, DecodeError, Decoder, Frame, HostHello, McuHello, Message, SeqClass,
    SequenceTracker, Setpoint, StatusFlags, Telemetry as WireTelemetry, WheelSpeeds as WireSpeeds,
    MAX_FRAME_LEN,
};
use runtime::{Clock, RuntimeError};
use shared_types::{SetpointSample, Stamp, Telemetry, WheelPair, STATUS_STALL};
use std::error::Error;
use std::time::Duration;

pub const HELLO_REPEAT_NS: u64 = 500_000_000;
pub const BACKOFF_MIN_NS: u64 = 100_000_000;
pub const BACKOFF_MAX_NS: u64 = 2_000_000_000;
/// Stop frames sent on a command, at shutdown and by the fail-safe (each with its own seq).
pub const STOP_REPEAT: usize = 3;

/// The port as the machine sees it.
pub trait Wire {
    /// Opens the port (and drops what its input buffer held).
    fn open(&mut self) -> std::io::Result<()>;
    fn close(&mut self);
    fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()>;
}

/// Where the machine's telemetry goes.
pub trait Uplink {
    /// Whether enough subscribers listen to start publishing.
    fn subscribers_ready(&self) -> bool;
    /// Publishes, stamped `TelemetryPublished` now.
    fn publish(&mut self, t: Telemetry) -> Result<(), RuntimeError>;
}

/// The machine's settings.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// The port's name, for messages.
    pub port_name: String,
    pub baud: u32,
    pub hello_timeout: Duration,
    /// Send Stop when this many cycles of telemetry passed without a fresh setpoint.
    pub stale_setpoint_cycles: u64,
    /// The link is lost after this long without a frame.
    pub silence_ns: u64,
    /// The robot facts the host's scenario expects, and the scenario they come from: a
    /// McuHello that reports others is refused (None: not checked).
    pub robot: Option<(link_protocol::RobotFacts, String)>,
    /// The host's cycle (the launch file's, MCU time, µs): a board whose first Telemetry
    /// after a handshake reports another cycle length is refused (None: not checked).
    pub cycle_us: Option<u64>,
}

/// How far the board's cycle length (n × `pi_period_us` + `lag_us`) may be from the host's
/// before the link is refused, as a fraction of the host's: far more than the tens of µs a
/// board's lag is short by (protocol.md section 5.5), far less than a board built for
/// another cycle.
pub const CYCLE_MISMATCH_FRACTION: f64 = 0.1;

/// Why a board whose Telemetry reports `board_cycle_us` cannot run a host cycling every
/// `host_cycle_us` (None: close enough). The cycle length is not in the McuHello (protocol.md
/// section 5.7), so the first Telemetry is the first place it shows.
pub fn cycle_mismatch(board_cycle_us: u64, host_cycle_us: u64) -> Option<String> {
    let off = board_cycle_us.abs_diff(host_cycle_us) as f64;
    (off > CYCLE_MISMATCH_FRACTION * host_cycle_us as f64).then(|| {
        format!(
            "the microcontroller cycles every {:.1} ms (n_periods x pi_period_us + lag_us of its \
             Telemetry) but the host's cycle is {:.1} ms (launch.toml `cycle`): set `cycle` to \
             the board's, or flash a firmware built for the host's",
            board_cycle_us as f64 / 1e3,
            host_cycle_us as f64 / 1e3
        )
    })
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum State {
    Down { retry_at: u64 },
    Handshaking { deadline: u64, next_hello: u64 },
    Up { hello: McuHello, last_frame_ns: u64 },
}

pub struct LinkMachine {
    config: LinkConfig,
    open: bool,
    state: State,
    backoff_ns: u64,
    ever_linked: bool,
    decoder: Decoder,
    tracker: SequenceTracker,
    tx_seq: u16,
    cycles: CycleCounter,
    sent: SentSetpoints,
    last_sent: WheelPair,
    /// Bytes of the frame being received, delimiter included.
    frame_bytes: usize,
    last_telemetry_len: usize,
    last_telemetry_cycle: Option<u64>,
    /// The last Telemetry's `tick_ms`, `cycle` and cycle length (n × T + lag, µs): what the
    /// next one's clock step is checked against.
    last_clock: Option<(u32, u32, u32)>,
    /// HostHellos sent that no McuHello has answered yet: an McuHello beyond them was not
    /// asked for (the board rebooted).
    hellos_outstanding: u32,
    /// Telemetry was taken since the McuHello that brought the link up.
    telemetry_since_hello: bool,
    /// Telemetry was taken at all: from then on the board has run cycles of the mission.
    telemetry_ever: bool,
    /// Frames rejected while linked since the last Telemetry taken: the sequence numbers of
    /// the next Telemetry count them as lost, unless a reset restarts the numbering first.
    bad_since_telemetry: u64,
    /// The port was lost after telemetry flowed (why): the McuHello after reopening it is a
    /// reset (opening the port resets an Arduino; an unplugged board lost its power).
    reopened_mid_run: Option<String>,
    /// A reset mid-run was seen and Stop sent: the fault the run ends with, once a Telemetry
    /// of the board reports the wheels stopped or at the deadline (ns) without one.
    resetting: Option<(u64, String)>,
    /// Host cycle of the newest telemetry when the last setpoint arrived.
    last_setpoint_cycle: Option<u64>,
    stale_stopped: bool,
    stopped_by_command: bool,
    streaming: bool,
    pub counters: Counters,
    /// Bad frames while linked, and before a handshake (a port opened mid-frame starts with a
    /// partial one, which the protocol says to discard).
    pub bad_linked: BadFrames,
    pub bad_unlinked: BadFrames,
}

impl LinkMachine {
    pub fn new(config: LinkConfig) -> Self {
        Self {
            config,
            open: false,
            state: State::Down { retry_at: 0 },
            backoff_ns: BACKOFF_MIN_NS,
            ever_linked: false,
            decoder: Decoder::new(),
            tracker: SequenceTracker::new(),
            tx_seq: 0,
            cycles: CycleCounter::default(),
            sent: SentSetpoints::default(),
            last_sent: WheelPair::default(),
            frame_bytes: 0,
            last_telemetry_len: 0,
            last_telemetry_cycle: None,
            last_clock: None,
            hellos_outstanding: 0,
            telemetry_since_hello: false,
            telemetry_ever: false,
            bad_since_telemetry: 0,
            reopened_mid_run: None,
            resetting: None,
            last_setpoint_cycle: None,
            stale_stopped: false,
            stopped_by_command: false,
            streaming: false,
            counters: Counters::default(),
            bad_linked: BadFrames::default(),
            bad_unlinked: BadFrames::default(),
        }
    }

    pub fn config(&self) -> &LinkConfig {
        &self.config
    }

    pub fn state(&self) -> State {
        self.state
    }

    pub fn is_up(&self) -> bool {
        matches!(self.state, State::Up { .. })
    }

    pub fn is_open(&self) -> bool {
        self.open
    }

    pub fn stopped_by_command(&self) -> bool {
        self.stopped_by_command
    }

    pub fn decoder(&self) -> &Decoder {
        &self.decoder
    }

    fn hello_timeout_ns(&self) -> u64 {
        self.config
            .hello_timeout
            .as_nanos()
            .min(u128::from(u64::MAX)) as u64
    }

    /// Encodes and writes one frame; returns its length on the wire.
    fn send(&mut self, wire: &mut impl Wire, message: Message) -> std::io::Result<usize> {
        if !self.open {
            return Err(std::io::Error::new(
                std::io::ErrorKind::NotConnected,
                "port not open",
            ));
        }
        let mut buf = [0u8; MAX_FRAME_LEN];
        let n = encode(&Frame::new(self.tx_seq, message), &mut buf);
        wire.write_all(&buf[..n])?;
        self.tx_seq = self.tx_seq.wrapping_add(1);
        if matches!(message, Message::HostHello(_)) {
            self.hellos_outstanding = self.hellos_outstanding.saturating_add(1);
        }
        self.counters.bytes_out += n as u64;
        Ok(n)
    }

    /// Sends Stop a few times (each a new seq, so the MCU applies the first that arrives).
    pub fn send_stop(&mut self, now: u64, wire: &mut impl Wire) {
        for _ in 0..STOP_REPEAT {
            match self.send(wire, Message::Stop) {
                Ok(_) => self.counters.stop_frames_sent += 1,
                Err(e) => {
                    self.lose(now, &format!("writing Stop: {e}"), wire);
                    return;
                }
            }
        }
        self.last_sent = WheelPair::default();
    }

    /// The Stop command: the wheels stop, and no setpoint is written any more.
    pub fn command_stop(&mut self, now: u64, wire: &mut impl Wire) {
        if self.stopped_by_command {
            return;
        }
        runtime::say!("serial-io: Stop command: stopping the wheels");
        self.stopped_by_command = true;
        self.send_stop(now, wire);
    }

    /// At the end of the run: the wheels end stopped, if the link is up.
    pub fn shutdown(&mut self, now: u64, wire: &mut impl Wire) {
        if self.open && self.is_up() {
            self.send_stop(now, wire);
        }
    }

    /// The port failed (read or write error, end of file, silence): close it, retry later.
    pub fn lose(&mut self, now: u64, why: &str, wire: &mut impl Wire) {
        if !self.open {
            return;
        }
        runtime::say!(
            "serial-io: FAULT: link to {} lost ({why}); no telemetry until it is back, \
             reconnecting{}",
            self.config.port_name,
            if self.telemetry_ever {
                " (a reopened port is a reset: the run ends as a fault once the board answers)"
            } else {
                ""
            }
        );
        wire.close();
        self.open = false;
        self.counters.link_losses += 1;
        if self.telemetry_ever && self.reopened_mid_run.is_none() {
            self.reopened_mid_run = Some(why.to_string());
        }
        // The MCU's own watchdog covers the outage; the fail-safe re-arms with the first
        // setpoint after the reconnect (a cycle gap across the outage is not a stale stream).
        self.last_setpoint_cycle = None;
        self.state = State::Down {
            retry_at: now + self.backoff_ns,
        };
    }

    /// Opens the port and starts the handshake. Failing to open is fatal before the first link
    /// and retried with backoff afterwards.
    pub fn open(&mut self, now: u64, wire: &mut impl Wire) -> Result<(), Box<dyn Error>> {
        match wire.open() {
            Ok(()) => {
                self.open = true;
                // A fresh port: the host's numbering starts at 0 (protocol section 6).
                self.tx_seq = 0;
                self.sent.clear();
                self.tracker.reset();
                self.hellos_outstanding = 0;
                self.telemetry_since_hello = false;
                self.bad_since_telemetry = 0;
                self.state = State::Handshaking {
                    deadline: now + self.hello_timeout_ns(),
                    next_hello: now + HELLO_REPEAT_NS,
                };
                if let Err(e) = self.send(wire, Message::HostHello(HostHello::current())) {
                    self.lose(now, &format!("writing HostHello: {e}"), wire);
                }
                Ok(())
            }
            Err(e) if !self.ever_linked => Err(format!(
                "opening serial port {} at {} baud: {e}",
                self.config.port_name, self.config.baud
            )
            .into()),
            Err(e) => {
                self.counters.open_failures += 1;
                if self.counters.open_failures == 1 || self.backoff_ns == BACKOFF_MAX_NS {
                    runtime::say!(
                        "serial-io: reopening {} failed: {e}; retrying in {} ms",
                        self.config.port_name,
                        self.backoff_ns / 1_000_000
                    );
                }
                self.retry_later(now);
                Ok(())
            }
        }
    }

    fn retry_later(&mut self, now: u64) {
        self.state = State::Down {
            retry_at: now + self.backoff_ns,
        };
        self.backoff_ns = (self.backoff_ns * 2).min(BACKOFF_MAX_NS);
    }

    /// Acts on the timers; returns the next deadline.
    pub fn tick(&mut self, now: u64, wire: &mut impl Wire) -> Result<u64, Box<dyn Error>> {
        if let Some((deadline, fault)) = &self.resetting {
            if now < *deadline {
                return Ok(*deadline);
            }
            return Err(Box::new(runtime::McuReset(format!(
                "{fault}; no Telemetry of the board confirmed the stop within {} ms",
                self.config.silence_ns / 1_000_000
            ))));
        }
        match self.state {
            State::Down { retry_at } if now >= retry_at => self.open(now, wire)?,
            State::Handshaking { deadline, .. } if now >= deadline => {
                if !self.ever_linked {
                    return Err(self.no_hello_error().into());
                }
                runtime::say!(
                    "serial-io: no McuHello from {} within {:?}; retrying",
                    self.config.port_name,
                    self.config.hello_timeout
                );
                wire.close();
                self.open = false;
                self.retry_later(now);
            }
            State::Handshaking {
                deadline,
                next_hello,
            } if now >= next_hello => {
                self.state = State::Handshaking {
                    deadline,
                    next_hello: now + HELLO_REPEAT_NS,
                };
                if let Err(e) = self.send(wire, Message::HostHello(HostHello::current())) {
                    self.lose(now, &format!("writing HostHello: {e}"), wire);
                }
            }
            State::Up { last_frame_ns, .. }
                if now.saturating_sub(last_frame_ns) > self.config.silence_ns =>
            {
                let why = format!(
                    "no frame for {} ms",
                    now.saturating_sub(last_frame_ns) / 1_000_000
                );
                self.lose(now, &why, wire);
            }
            _ => {}
        }
        Ok(match self.state {
            State::Down { retry_at } => retry_at,
            State::Handshaking {
                deadline,
                next_hello,
            } => deadline.min(next_hello),
            State::Up { last_frame_ns, .. } => last_frame_ns + self.config.silence_ns + 1,
        })
    }

    fn no_hello_error(&self) -> String {
        let bad = self.bad_unlinked;
        let hint = if bad.total() > 0 {
            format!(
                "; frames rejected meanwhile: {}, with a malformed trailer: {} (as frames of a \
                 protocol v1 microcontroller are; this host speaks v{})",
                bad.total(),
                bad.bad_trailer,
                link_protocol::PROTOCOL_VERSION
            )
        } else {
            String::new()
        };
        format!(
            "no McuHello from {} within {:?} (HostHello sent every 500 ms): is the \
             microcontroller connected, running and speaking this protocol at {} baud?{hint}",
            self.config.port_name, self.config.hello_timeout, self.config.baud
        )
    }

    /// Bytes read from the port: acts on each complete frame.
    pub fn on_bytes(
        &mut self,
        bytes: &[u8],
        clock: &impl Clock,
        wire: &mut impl Wire,
        uplink: &mut impl Uplink,
    ) -> Result<(), Box<dyn Error>> {
        self.counters.bytes_in += bytes.len() as u64;
        for &b in bytes {
            self.frame_bytes += 1;
            let result = self.decoder.push(b);
            if b == 0 {
                let len = self.frame_bytes;
                self.frame_bytes = 0;
                match result {
                    Some(Ok(frame)) => self.on_frame(frame, len, clock, wire, uplink)?,
                    Some(Err(e)) => {
                        if self.is_up() {
                            self.bad_linked.count(&e);
                            self.bad_since_telemetry += 1;
                            self.report_bad_frame(&e);
                        } else {
                            self.bad_unlinked.count(&e);
                        }
                    }
                    None => {}
                }
            }
        }
        Ok(())
    }

    fn report_bad_frame(&self, e: &DecodeError) {
        let bad = self.bad_linked.total();
        if bad <= 5 || bad.is_multiple_of(100) {
            runtime::say!(
                "serial-io: bad frame from {} ({e}); {bad} so far, resynchronised",
                self.config.port_name
            );
        }
    }

    fn on_frame(
        &mut self,
        frame: Frame,
        len: usize,
        clock: &impl Clock,
        wire: &mut impl Wire,
        uplink: &mut impl Uplink,
    ) -> Result<(), Box<dyn Error>> {
        let arrived = clock.now_ns();
        match frame.message {
            Message::McuHello(hello) => {
                self.counters.mcu_hellos += 1;
                if self.resetting.is_some() {
                    // The answer to the reset's HostHello: the run is ending anyway.
                    return Ok(());
                }
                let check = handshake_check(&hello)
                    .map_err(|e| e.to_string())
                    .and_then(|()| match &self.config.robot {
                        Some((facts, source)) => crate::bridge::check_robot(&hello, facts, source),
                        None => Ok(()),
                    });
                if let Err(e) = check {
                    // Refuse the link: no Setpoint, port closed.
                    wire.close();
                    self.open = false;
                    return Err(format!("{}: {e}; link refused", self.config.port_name).into());
                }
                if let Some(lost) = self.reopened_mid_run.take() {
                    // Whatever its seq: the host cannot tell a board that kept running from one
                    // that reset when the port opened, so it takes the worse.
                    let why = format!(
                        "the port was reopened after the link was lost ({lost}): opening the \
                         port resets an Arduino (DTR), and an unplugged board lost its power"
                    );
                    // Up, so that the board's Telemetry can confirm the stop.
                    self.state = State::Up {
                        hello,
                        last_frame_ns: arrived,
                    };
                    return self.mcu_reset(arrived, &why, wire);
                }
                let was_up = self.is_up();
                // A boot McuHello (seq 0: the MCU numbers its frames from 0 at boot) or one
                // nobody asked for, after telemetry flowed: the board reset mid-run.
                let unasked = self.hellos_outstanding == 0;
                self.hellos_outstanding = self.hellos_outstanding.saturating_sub(1);
                if was_up && self.telemetry_since_hello && (frame.seq == 0 || unasked) {
                    let why = format!(
                        "an unexpected McuHello (seq {}{})",
                        frame.seq,
                        if frame.seq == 0 {
                            ", a boot Hello"
                        } else {
                            ", not asked for"
                        }
                    );
                    return self.mcu_reset(arrived, &why, wire);
                }
                // The MCU may have rebooted: its numbering and its clock start again.
                self.tracker.reset();
                self.last_clock = None;
                self.telemetry_since_hello = false;
                self.tracker.classify(frame.seq);
                self.state = State::Up {
                    hello,
                    last_frame_ns: arrived,
                };
                self.backoff_ns = BACKOFF_MIN_NS;
                if !was_up {
                    self.announce(&hello);
                }
                self.ever_linked = true;
            }
            Message::Telemetry(w) => {
                let State::Up { hello, .. } = self.state else {
                    self.counters.telemetry_before_handshake += 1;
                    return Ok(());
                };
                self.state = State::Up {
                    hello,
                    last_frame_ns: arrived,
                };
                if let Some((_, fault)) = &self.resetting {
                    return self.confirm_reset_stop(&w, &hello, arrived, fault.clone(), uplink);
                }
                // Frames lost on the wire since the last one (unknown after a resync).
                let lost = match self.tracker.classify(frame.seq) {
                    SeqClass::Duplicate => {
                        self.counters.duplicates += 1;
                        return Ok(());
                    }
                    SeqClass::OutOfOrder => {
                        self.counters.out_of_order += 1;
                        return Ok(());
                    }
                    SeqClass::Resync => {
                        self.counters.resyncs += 1;
                        None
                    }
                    SeqClass::New { lost } => {
                        self.counters.lost_frames += u64::from(lost);
                        Some(u64::from(lost))
                    }
                };
                // The rejected frames since the last Telemetry are in `lost` (or unknown after
                // a resync); a Telemetry that shows a reset restarted the numbering, so they
                // are counted there.
                let rejected = std::mem::take(&mut self.bad_since_telemetry);
                if let Some(why) = self.reset_evidence(&w) {
                    self.bad_since_telemetry = rejected;
                    return self.mcu_reset(arrived, &why, wire);
                }
                if !self.telemetry_since_hello {
                    let board_us = (w.periods.len() as u64) * u64::from(hello.pi_period_us)
                        + u64::from(w.lag_us);
                    if let Some(why) = self
                        .config
                        .cycle_us
                        .and_then(|host_us| cycle_mismatch(board_us, host_us))
                    {
                        // Refuse the link as a McuHello with other facts is, with the wheels
                        // stopped first: nothing drives on a clock the host does not share.
                        self.send_stop(arrived, wire);
                        wire.close();
                        self.open = false;
                        return Err(
                            format!("{}: {why}; link refused", self.config.port_name).into()
                        );
                    }
                }
                self.telemetry_ever = true;
                self.telemetry_since_hello = true;
                let cycle = self.cycles.next(w.cycle);
                self.last_telemetry_len = len;
                self.last_telemetry_cycle = Some(cycle);
                let setpoint_seq = self.sent.sample_seq(w.last_setpoint_seq);
                let mut t = telemetry_sample(&w, &hello, cycle, self.last_sent, setpoint_seq);
                t.header.stamps.set(Stamp::TelemetryArrived, arrived);
                if self.stalled(&w, &hello, lost) {
                    t.status |= STATUS_STALL;
                }
                self.fail_safe(cycle, arrived, wire);
                if self.streaming || uplink.subscribers_ready() {
                    self.streaming = true;
                    uplink.publish(t)?;
                    self.counters.telemetry_published += 1;
                } else {
                    self.counters.telemetry_held_no_subscriber += 1;
                }
            }
            Message::HostHello(_) | Message::Setpoint(_) | Message::Stop => {
                self.counters.wrong_direction_frames += 1;
            }
        }
        Ok(())
    }

    /// A Telemetry that only a reboot explains (its boot McuHello lost): the cycle counter or
    /// the clock stepped back. Both live in the board's RAM with the counts, so the counts
    /// restarted with them.
    fn reset_evidence(&self, w: &WireTelemetry) -> Option<String> {
        let (tick, mcu_cycle, _) = self.last_clock?;
        if link_protocol::cycle_gap(mcu_cycle, w.cycle) >= 1 << 31 {
            return Some(format!(
                "its cycle counter went back from {mcu_cycle} to {}",
                w.cycle
            ));
        }
        if w.cycle != mcu_cycle && w.tick_ms.wrapping_sub(tick) >= 1 << 31 {
            return Some(format!(
                "its clock went back from {tick} ms to {} ms",
                w.tick_ms
            ));
        }
        None
    }

    /// The board reset mid-run. Policy (docs/protocol.md section 7.1): the run ends as a fault
    /// with the wheels stopped. The counts and the motion since the last Telemetry went with
    /// the board's RAM, so the pose can no longer be measured, and a pose that is not
    /// measured must not end the mission as reached. A HostHello first (a board that waits for
    /// one after its boot answers it), then Stop; no setpoint is written any more. The first
    /// Telemetry that reports `STOPPED` is published (the run sees the robot stopped) and ends
    /// the process with `runtime::EXIT_MCU_RESET` ([`Self::confirm_reset_stop`]); so does the
    /// silence limit without one ([`Self::tick`]).
    fn mcu_reset(
        &mut self,
        now: u64,
        why: &str,
        wire: &mut impl Wire,
    ) -> Result<(), Box<dyn Error>> {
        self.counters.mcu_resets += 1;
        // Frames the board sent before it reset that arrived cut or corrupted (a reset while
        // a Telemetry was on the wire): its numbering restarted, so no later seq counts them.
        let cut = std::mem::take(&mut self.bad_since_telemetry);
        self.counters.lost_frames += cut;
        let cut_note = match cut {
            0 => String::new(),
            1 => "; 1 frame before it arrived cut or corrupted, counted as lost".to_string(),
            n => format!("; {n} frames before it arrived cut or corrupted, counted as lost"),
        };
        if let Err(e) = self.send(wire, Message::HostHello(HostHello::current())) {
            self.lose(now, &format!("writing HostHello: {e}"), wire);
        }
        self.send_stop(now, wire);
        self.stopped_by_command = true;
        let last = self
            .last_clock
            .map_or_else(|| "none".to_string(), |(_, c, _)| c.to_string());
        let fault = format!(
            "FAULT: the microcontroller on {} reset during the run ({why}; last Telemetry at \
             MCU cycle {last}{cut_note}): the motion since then is lost with its RAM, so the \
             pose is no longer measured; Stop sent, the run ends as a fault",
            self.config.port_name
        );
        runtime::say!("serial-io: {fault}; waiting for the board to report its wheels stopped");
        self.resetting = Some((now.saturating_add(self.config.silence_ns), fault));
        Ok(())
    }

    /// A Telemetry after a reset's Stop: one that reports `STOPPED` is published, so that the
    /// run sees the wheels stopped, and ends the process with the reset's fault; others are
    /// dropped.
    fn confirm_reset_stop(
        &mut self,
        w: &WireTelemetry,
        hello: &McuHello,
        arrived: u64,
        fault: String,
        uplink: &mut impl Uplink,
    ) -> Result<(), Box<dyn Error>> {
        if !w.status.contains(StatusFlags::STOPPED) {
            return Ok(());
        }
        let cycle = self.cycles.next(w.cycle);
        let mut t = telemetry_sample(w, hello, cycle, WheelPair::default(), 0);
        t.header.stamps.set(Stamp::TelemetryArrived, arrived);
        if self.streaming || uplink.subscribers_ready() {
            uplink.publish(t)?;
            self.counters.telemetry_published += 1;
        }
        Err(Box::new(runtime::McuReset(format!(
            "{fault}; the board reports its wheels stopped (MCU cycle {})",
            w.cycle
        ))))
    }

    /// Whether the MCU stalled between the last Telemetry and `w`: its clock stepped by more or
    /// less than the cycles between them explain, or it counted cycles for which it sent no
    /// frame (`lost`: the frames the sequence numbers say were lost on the wire). Counted and
    /// said.
    fn stalled(&mut self, w: &WireTelemetry, hello: &McuHello, lost: Option<u64>) -> bool {
        let cycle_us = (w.periods.len() as u32)
            .saturating_mul(hello.pi_period_us)
            .saturating_add(w.lag_us);
        let prev = self.last_clock.replace((w.tick_ms, w.cycle, cycle_us));
        let Some((tick, mcu_cycle, prev_cycle_us)) = prev else {
            return false;
        };
        let gap = link_protocol::cycle_gap(mcu_cycle, w.cycle);
        // A step back is a reboot, not a stall (the cycle counter restarted).
        if gap == 0 || gap >= 1 << 31 {
            return false;
        }
        let clock_ok = link_protocol::clock_step_explained(tick, w.tick_ms, gap, prev_cycle_us);
        let unsent = lost.map_or(0, |l| u64::from(gap - 1).saturating_sub(l));
        if clock_ok && unsent == 0 {
            return false;
        }
        self.counters.stalls += 1;
        if self.counters.stalls <= 5 || self.counters.stalls.is_multiple_of(100) {
            runtime::say!(
                "serial-io: the microcontroller stalled before MCU cycle {}: its clock stepped \
                 {} ms over {gap} cycle(s) of {} us, {unsent} of them without a Telemetry sent; \
                 odometry measures the stall from the counts",
                w.cycle,
                w.tick_ms.wrapping_sub(tick),
                prev_cycle_us,
            );
        }
        true
    }

    fn announce(&mut self, hello: &McuHello) {
        if self.ever_linked {
            self.counters.reconnects += 1;
            runtime::say!("serial-io: link to {} restored", self.config.port_name);
        } else {
            runtime::say!(
                "serial-io: linked to {}: protocol v{}, firmware 0x{:04X}, PI period {} us, up \
                 to {} periods, watchdog {} cycles",
                self.config.port_name,
                hello.protocol_version,
                hello.firmware_version,
                hello.pi_period_us,
                hello.max_periods,
                hello.watchdog_cycles
            );
        }
    }

    /// Fail-safe: the pipeline went quiet while the wheels may be turning.
    fn fail_safe(&mut self, cycle: u64, now: u64, wire: &mut impl Wire) {
        let Some(sp_cycle) = self.last_setpoint_cycle else {
            return;
        };
        if !self.stale_stopped
            && !self.stopped_by_command
            && cycle.saturating_sub(sp_cycle) > self.config.stale_setpoint_cycles
        {
            runtime::say!(
                "serial-io: no fresh setpoint for {} cycles: sending Stop",
                cycle - sp_cycle
            );
            self.stale_stopped = true;
            self.counters.stale_setpoint_stops += 1;
            self.send_stop(now, wire);
        }
    }

    /// A setpoint from the pipeline, taken at `received`: written as a Setpoint frame. Returns
    /// the wire time of the cycle (telemetry + setpoint frames) when it was written, `None`
    /// when it was not (stopped, link down, write failed).
    pub fn on_setpoint(
        &mut self,
        s: &SetpointSample,
        received: u64,
        wire: &mut impl Wire,
    ) -> Option<u64> {
        if self.stopped_by_command {
            self.counters.setpoints_after_stop += 1;
            return None;
        }
        if !self.is_up() {
            self.counters.setpoints_link_down += 1;
            return None;
        }
        let wheels = match s.check() {
            Ok(()) => s.wheels,
            Err(e) => {
                self.counters.setpoints_refused += 1;
                runtime::say!("serial-io: {e}; sending zero speeds instead");
                WheelPair::default()
            }
        };
        let speeds = WireSpeeds::from_rad_s(wheels.right_rad_s, wheels.left_rad_s);
        // The Telemetry this setpoint answers, in the MCU's numbering: the MCU refuses it if
        // it reaches a cycle start too late (protocol section 8).
        let answers_cycle = self.cycles.mcu_cycle_of(s.header.cycle).unwrap_or(0);
        let seq = self.tx_seq;
        let setpoint = Setpoint::new(speeds, answers_cycle);
        let n = match self.send(wire, Message::Setpoint(setpoint)) {
            Ok(n) => n,
            Err(e) => {
                self.lose(received, &format!("writing Setpoint: {e}"), wire);
                return None;
            }
        };
        self.counters.setpoints_written += 1;
        self.sent.record(seq, s.header.seq);
        self.last_sent = wheel_pair(speeds);
        self.last_setpoint_cycle = self.last_telemetry_cycle;
        self.stale_stopped = false;
        Some(wire_time_ns(self.last_telemetry_len + n, self.config.baud))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::ManualClock;
    use virtual_mcu::Firmware;

    #[derive(Default)]
    struct FakeWire {
        written: Vec<u8>,
        fail_open: bool,
        fail_write: bool,
        opens: u32,
        closes: u32,
    }

    impl Wire for FakeWire {
        fn open(&mut self) -> std::io::Result<()> {
            self.opens += 1;
            if self.fail_open {
                return Err(std::io::Error::new(std::io::ErrorKind::NotFound, "gone"));
            }
            Ok(())
        }
        fn close(&mut self) {
            self.closes += 1;
        }
        fn write_all(&mut self, bytes: &[u8]) -> std::io::Result<()> {
            if self.fail_write {
                return Err(std::io::Error::new(std::io::ErrorKind::BrokenPipe, "cut"));
            }
            self.written.extend_from_slice(bytes);
            Ok(())
        }
    }

    impl FakeWire {
        /// The messages written since the last call.
        fn take_messages(&mut self) -> Vec<Message> {
            let mut d = Decoder::new();
            let out = self
                .written
                .iter()
                .filter_map(|&b| d.push(b))
                .map(|f| f.expect("a well-formed frame").message)
                .collect();
            self.written.clear();
            out
        }
    }

    #[derive(Default)]
    struct FakeUplink {
        ready: bool,
        published: Vec<Telemetry>,
    }

    impl Uplink for FakeUplink {
        fn subscribers_ready(&self) -> bool {
            self.ready
        }
        fn publish(&mut self, t: Telemetry) -> Result<(), RuntimeError> {
            self.published.push(t);
            Ok(())
        }
    }

    fn firmware() -> Firmware {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml");
        let (scenario, _) = scenario::Scenario::load(std::path::Path::new(path)).expect("scenario");
        let sim = plant::SimSettings::DEFAULT;
        Firmware::new(sim.config(&scenario, 0.48), link_protocol::PROTOCOL_VERSION)
    }

    fn machine() -> LinkMachine {
        LinkMachine::new(LinkConfig {
            robot: None,
            cycle_us: Some(480_000),
            port_name: "/dev/fake".to_string(),
            baud: 115_200,
            hello_timeout: Duration::from_secs(3),
            stale_setpoint_cycles: 2,
            silence_ns: 3_000_000_000,
        })
    }

    struct Rig {
        m: LinkMachine,
        fw: Firmware,
        wire: FakeWire,
        up: FakeUplink,
        clock: ManualClock,
    }

    impl Rig {
        fn new() -> Self {
            Self {
                m: machine(),
                fw: firmware(),
                wire: FakeWire::default(),
                up: FakeUplink {
                    ready: true,
                    ..Default::default()
                },
                clock: ManualClock::new(1_000_000),
            }
        }
        fn feed(&mut self, bytes: &[u8]) -> Result<(), Box<dyn Error>> {
            self.m
                .on_bytes(bytes, &self.clock, &mut self.wire, &mut self.up)
        }
        fn hello(&mut self) {
            let mut f = [0u8; MAX_FRAME_LEN];
            let n = self.fw.hello_frame(&mut f);
            self.feed(&f[..n]).expect("hello");
        }
        fn telemetry(&mut self) {
            let mut f = [0u8; MAX_FRAME_LEN];
            let (_, n) = self.fw.run_cycle(&mut f);
            self.feed(&f[..n]).expect("telemetry");
        }
        fn linked() -> Self {
            let mut r = Self::new();
            r.m.open(r.clock.now_ns(), &mut r.wire).expect("open");
            r.hello();
            r.wire.take_messages();
            r
        }
    }

    #[test]
    fn the_handshake_sends_host_hello_and_the_mcu_hello_brings_the_link_up() {
        let mut r = Rig::new();
        r.m.open(r.clock.now_ns(), &mut r.wire).expect("open");
        assert!(matches!(r.m.state(), State::Handshaking { .. }));
        assert!(matches!(
            r.wire.take_messages()[..],
            [Message::HostHello(_)]
        ));
        // Telemetry before the handshake is not published.
        r.telemetry();
        assert_eq!(r.m.counters.telemetry_before_handshake, 1);
        // HostHello is repeated every 500 ms until the McuHello comes.
        r.clock.advance_ns(HELLO_REPEAT_NS);
        let deadline = r.m.tick(r.clock.now_ns(), &mut r.wire).expect("tick");
        assert_eq!(deadline, r.clock.now_ns() + HELLO_REPEAT_NS);
        assert!(matches!(
            r.wire.take_messages()[..],
            [Message::HostHello(_)]
        ));
        r.hello();
        assert!(r.m.is_up());
        assert_eq!(r.m.counters.mcu_hellos, 1);
        r.telemetry();
        assert_eq!(r.up.published.len(), 1);
        let t = r.up.published[0];
        assert_eq!(
            t.header.stamps.get(Stamp::TelemetryArrived),
            r.clock.now_ns()
        );
        assert_eq!(r.m.counters.telemetry_published, 1);
    }

    /// A board built for another cycle (600 ms against the host's 480 ms) is refused at its
    /// first Telemetry, with a Stop and both cycles named; none of its Telemetry is published.
    #[test]
    fn a_board_on_another_cycle_is_refused_at_its_first_telemetry() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenarios/paper.toml");
        let (scenario, _) = scenario::Scenario::load(std::path::Path::new(path)).expect("scenario");
        let sim = plant::SimSettings::DEFAULT;
        let mut r = Rig::new();
        r.fw = Firmware::new(sim.config(&scenario, 0.6), link_protocol::PROTOCOL_VERSION);
        r.m.open(r.clock.now_ns(), &mut r.wire).expect("open");
        r.hello();
        assert!(r.m.is_up());
        r.wire.take_messages();
        let mut f = [0u8; MAX_FRAME_LEN];
        let (_, n) = r.fw.run_cycle(&mut f);
        let e = r.feed(&f[..n]).expect_err("refused");
        let text = e.to_string();
        assert!(
            text.contains("cycles every 600.0 ms") && text.contains("host's cycle is 480.0 ms"),
            "{text}"
        );
        assert!(
            text.contains("/dev/fake") && text.contains("link refused"),
            "{text}"
        );
        assert!(r.up.published.is_empty());
        assert!(r
            .wire
            .take_messages()
            .iter()
            .any(|m| matches!(m, Message::Stop)));
        assert_eq!(r.wire.closes, 1);
        // The board of the host's cycle is taken (the rig's own firmware, 480 ms).
        let mut ok = Rig::linked();
        ok.telemetry();
        assert_eq!(ok.up.published.len(), 1);
    }

    #[test]
    fn the_cycle_check_allows_a_lag_short_by_tens_of_microseconds_not_another_cycle() {
        assert_eq!(cycle_mismatch(480_000 - 60, 480_000), None);
        assert_eq!(cycle_mismatch(10_000, 10_000), None);
        assert!(cycle_mismatch(600_000, 480_000).is_some());
        assert!(cycle_mismatch(400_000, 480_000).is_some());
        assert!(cycle_mismatch(12_000, 10_000).is_some());
    }

    #[test]
    fn no_mcu_hello_before_the_first_link_is_an_error_naming_the_port() {
        let mut r = Rig::new();
        r.m.open(r.clock.now_ns(), &mut r.wire).expect("open");
        r.clock.advance_ns(3_000_000_000);
        let e = r.m.tick(r.clock.now_ns(), &mut r.wire).unwrap_err();
        assert!(e.to_string().contains("no McuHello from /dev/fake"), "{e}");
        r.wire.fail_open = true;
        let e = machine().open(0, &mut r.wire).unwrap_err();
        assert!(
            e.to_string().contains("opening serial port /dev/fake"),
            "{e}"
        );
    }

    #[test]
    fn telemetry_is_held_until_subscribers_listen_then_streams() {
        let mut r = Rig::linked();
        r.up.ready = false;
        r.telemetry();
        assert_eq!(r.m.counters.telemetry_held_no_subscriber, 1);
        r.up.ready = true;
        r.telemetry();
        r.up.ready = false;
        r.telemetry();
        assert_eq!(
            r.up.published.len(),
            2,
            "once streaming, it keeps streaming"
        );
    }

    #[test]
    fn setpoints_are_written_and_a_stop_command_ends_them() {
        let mut r = Rig::linked();
        r.telemetry();
        let mut s = SetpointSample::default();
        s.header.seq = 5;
        s.wheels.right_rad_s = 1.0;
        let wire_time = r.m.on_setpoint(&s, 0, &mut r.wire).expect("written");
        assert!(wire_time > 0);
        assert!(matches!(r.wire.take_messages()[..], [Message::Setpoint(_)]));
        assert_eq!(r.m.counters.setpoints_written, 1);
        r.m.command_stop(0, &mut r.wire);
        r.m.command_stop(0, &mut r.wire);
        let stops = r.wire.take_messages();
        assert_eq!(
            stops.len(),
            STOP_REPEAT,
            "one command, {STOP_REPEAT} Stop frames"
        );
        assert!(stops.iter().all(|m| matches!(m, Message::Stop)));
        assert_eq!(r.m.on_setpoint(&s, 0, &mut r.wire), None);
        assert_eq!(r.m.counters.setpoints_after_stop, 1);
        assert!(r.m.stopped_by_command());
    }

    #[test]
    fn a_stale_setpoint_stream_sends_stop_once() {
        let mut r = Rig::linked();
        r.telemetry();
        let s = SetpointSample::default();
        r.m.on_setpoint(&s, 0, &mut r.wire).expect("written");
        r.wire.take_messages();
        for _ in 0..5 {
            r.telemetry();
        }
        assert_eq!(r.m.counters.stale_setpoint_stops, 1);
        assert_eq!(r.wire.take_messages().len(), STOP_REPEAT);
    }

    #[test]
    fn a_failed_write_loses_the_link_and_reopening_backs_off() {
        let mut r = Rig::linked();
        r.wire.fail_write = true;
        let now = r.clock.now_ns();
        assert_eq!(
            r.m.on_setpoint(&SetpointSample::default(), now, &mut r.wire),
            None
        );
        assert_eq!(r.m.counters.link_losses, 1);
        assert!(!r.m.is_open());
        assert_eq!(
            r.m.state(),
            State::Down {
                retry_at: now + BACKOFF_MIN_NS
            }
        );
        assert_eq!(
            r.m.on_setpoint(&SetpointSample::default(), 0, &mut r.wire),
            None
        );
        assert_eq!(r.m.counters.setpoints_link_down, 1);
        // Reopening fails: not fatal once linked, retried later and later.
        r.wire.fail_open = true;
        r.clock.advance_ns(BACKOFF_MIN_NS);
        let next = r.m.tick(r.clock.now_ns(), &mut r.wire).expect("tick");
        assert_eq!(next, r.clock.now_ns() + BACKOFF_MIN_NS);
        r.clock.advance_ns(BACKOFF_MIN_NS);
        let next = r.m.tick(r.clock.now_ns(), &mut r.wire).expect("tick");
        assert_eq!(next, r.clock.now_ns() + 2 * BACKOFF_MIN_NS);
        assert_eq!(r.m.counters.open_failures, 2);
        // The port is back: a new handshake, and the link comes up as a reconnect.
        r.wire.fail_open = false;
        r.wire.fail_write = false;
        r.clock.advance_ns(2 * BACKOFF_MIN_NS);
        r.m.tick(r.clock.now_ns(), &mut r.wire).expect("tick");
        assert!(matches!(r.m.state(), State::Handshaking { .. }));
        r.hello();
        assert!(r.m.is_up());
        assert_eq!(r.m.counters.reconnects, 1);
    }

    /// A reset while a Telemetry is on the wire: the cut frame is rejected, then the boot
    /// McuHello restarts the board's numbering, so no later seq would count the cut frame. It
    /// is counted as lost, and the fault says so.
    #[test]
    fn a_telemetry_cut_by_a_reset_is_counted_as_lost() {
        let mut r = Rig::linked();
        for _ in 0..3 {
            r.telemetry();
        }
        assert_eq!(r.m.counters.lost_frames, 0);
        let mut f = [0u8; MAX_FRAME_LEN];
        let (_, n) = r.fw.run_cycle(&mut f);
        r.feed(&f[..n / 2]).expect("half a frame");
        r.fw.boot_slot();
        let mut h = [0u8; MAX_FRAME_LEN];
        let m = r.fw.hello_frame(&mut h);
        let mut boot = vec![0u8];
        boot.extend_from_slice(&h[..m]);
        r.feed(&boot)
            .expect("a reset mid-run: HostHello and Stop sent");
        assert!(matches!(
            r.wire.take_messages()[..],
            [
                Message::HostHello(_),
                Message::Stop,
                Message::Stop,
                Message::Stop
            ]
        ));
        let published = r.up.published.len();
        // The rebooted board's first Telemetry (stopped since its boot) confirms the stop.
        let mut f = [0u8; MAX_FRAME_LEN];
        let (_, n) = r.fw.run_cycle(&mut f);
        let e = r.feed(&f[..n]).expect_err("the reset's fault");
        assert!(e.downcast_ref::<runtime::McuReset>().is_some(), "{e}");
        assert!(
            e.to_string()
                .contains("the board reports its wheels stopped"),
            "{e}"
        );
        assert_eq!(r.up.published.len(), published + 1);
        let last = r.up.published[published];
        assert_ne!(last.status & shared_types::STATUS_STOPPED, 0, "{last:?}");
        assert!(
            e.to_string()
                .contains("1 frame before it arrived cut or corrupted, counted as lost"),
            "{e}"
        );
        assert_eq!(r.m.counters.lost_frames, 1);
        assert_eq!(r.m.counters.mcu_resets, 1);
    }

    /// Reopening the port after telemetry flowed is a reset, whatever the McuHello's seq (on
    /// an Arduino opening the port resets the board): HostHello, Stop, the reset's fault.
    #[test]
    fn a_port_reopened_mid_run_is_a_reset() {
        let mut r = Rig::linked();
        r.telemetry();
        r.telemetry();
        let now = r.clock.now_ns();
        r.m.lose(now, "read error", &mut r.wire);
        r.clock.advance_ns(BACKOFF_MIN_NS);
        r.m.tick(r.clock.now_ns(), &mut r.wire).expect("reopened");
        assert!(matches!(r.m.state(), State::Handshaking { .. }));
        assert!(matches!(
            r.wire.take_messages()[..],
            [Message::HostHello(_)]
        ));
        // This board kept running (its McuHello answers the HostHello, seq not 0).
        let mut f = [0u8; MAX_FRAME_LEN];
        let n = r.fw.hello_frame(&mut f);
        r.feed(&f[..n]).expect("a reset: HostHello and Stop sent");
        let sent = r.wire.take_messages();
        assert!(
            matches!(
                sent[..],
                [
                    Message::HostHello(_),
                    Message::Stop,
                    Message::Stop,
                    Message::Stop
                ]
            ),
            "{sent:?}"
        );
        assert_eq!(r.m.counters.mcu_resets, 1);
        assert_eq!(r.m.counters.reconnects, 0);
        // No Telemetry confirms the stop: the fault at the silence limit, saying so.
        r.clock.advance_ns(3_000_000_000);
        let e =
            r.m.tick(r.clock.now_ns(), &mut r.wire)
                .expect_err("the fault");
        assert!(e.downcast_ref::<runtime::McuReset>().is_some(), "{e}");
        assert!(e.to_string().contains("the port was reopened"), "{e}");
        assert!(
            e.to_string()
                .contains("no Telemetry of the board confirmed"),
            "{e}"
        );
    }

    #[test]
    fn silence_loses_the_link() {
        let mut r = Rig::linked();
        r.clock.advance_ns(3_000_000_001);
        r.m.tick(r.clock.now_ns(), &mut r.wire).expect("tick");
        assert_eq!(r.m.counters.link_losses, 1);
        assert!(matches!(r.m.state(), State::Down { .. }));
    }
}
