//! The serial-io process.
//!
//! One thread, `runtime::run_fd_link`: one wait (a `ppoll(2)`) on three fds: the
//! serial port, the setpoint listener and the command listener. The MCU owns the cycle clock:
//! every Telemetry frame becomes a `Telemetry` sample, every `SetpointSample` is written as a
//! Setpoint frame the moment it arrives. Timers (HostHello repeats, handshake timeout, reconnect
//! backoff, link silence) only shorten the wait; a 100 ms cap lets the loop notice SIGTERM.
//! The link's logic is `crate::machine` (no I/O); this file wires it to the port and the bus.
//! Nothing on the per-byte or per-cycle path allocates: bytes are read into a fixed buffer.

use crate::counters::BadFrames;
use crate::machine::{LinkConfig, LinkMachine, Uplink};
use crate::port::{ReadOutcome, SerialWire};
use crate::{SerialSection, SerialSettings};
use clap::Parser;
use runtime::{
    run_fd_link, Clock, CommonArgs, FdLink, LinkHandler, LinkSide, MonotonicClock, RuntimeError,
    Settings, Termination,
};
use shared_types::{SetpointSample, Telemetry};
use std::error::Error;
use std::ffi::OsString;
use std::os::fd::RawFd;

#[derive(Debug, Clone, Parser)]
#[command(
    name = "serial-io",
    about = "Serial link to the robot's microcontroller"
)]
pub struct Args {
    /// The `[serial]` table of the launch file (`port`, `baud`, `hello_timeout`,
    /// `stale_setpoint_cycles`); `args.baud` reads it through `Deref`.
    #[command(flatten)]
    pub serial: Settings<SerialSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// Do not publish telemetry before this many subscribers listen to it.
    #[arg(long, default_value_t = 1)]
    pub wait_subscribers: usize,
}

impl std::ops::Deref for Args {
    type Target = SerialSettings;
    fn deref(&self) -> &SerialSettings {
        &self.serial
    }
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("serial-io", args, run)
}

/// Longest wait, so a termination request is noticed.
const IDLE_WAKE_NS: u64 = 100_000_000;

/// The machine and its port: what the link side hands setpoints and Stop commands to.
struct Driver {
    machine: LinkMachine,
    wire: SerialWire,
    subscribers: usize,
    buf: [u8; 512],
}

impl FdLink for Driver {
    fn fd(&self) -> RawFd {
        self.wire.fd()
    }

    fn tick(&mut self, now_ns: u64) -> Result<u64, Box<dyn Error>> {
        self.machine.tick(now_ns, &mut self.wire)
    }

    fn on_ready(&mut self, link: &mut LinkSide) -> Result<(), Box<dyn Error>> {
        let clock = MonotonicClock;
        match self.wire.read(&mut self.buf) {
            ReadOutcome::Bytes(n) => {
                let mut up = BusUplink {
                    link,
                    subscribers: self.subscribers,
                    clock: &clock,
                };
                self.machine
                    .on_bytes(&self.buf[..n], &clock, &mut self.wire, &mut up)?;
            }
            ReadOutcome::Nothing => {}
            ReadOutcome::Lost(why) => self.machine.lose(clock.now_ns(), &why, &mut self.wire),
        }
        Ok(())
    }
}

impl LinkHandler for Driver {
    fn on_stop(&mut self, now_ns: u64) {
        self.machine.command_stop(now_ns, &mut self.wire);
    }

    fn on_setpoint(&mut self, s: &SetpointSample, received_ns: u64) -> Option<u64> {
        self.machine.on_setpoint(s, received_ns, &mut self.wire)
    }
}

/// The telemetry's way onto the bus, held until enough subscribers listen.
struct BusUplink<'a, C: Clock> {
    link: &'a mut LinkSide,
    subscribers: usize,
    clock: &'a C,
}

impl<C: Clock> Uplink for BusUplink<'_, C> {
    fn subscribers_ready(&self) -> bool {
        self.link.subscribers_ready(self.subscribers)
    }

    fn publish(&mut self, t: Telemetry) -> Result<(), RuntimeError> {
        self.link.publish(t, self.clock).map(|_| ())
    }
}

fn counters_json(m: &LinkMachine) -> serde_json::Value {
    let c = &m.counters;
    let d = m.decoder().counters();
    let bad = |b: BadFrames| b.to_json();
    serde_json::json!({
        "port": m.config().port_name,
        "baud": m.config().baud,
        "telemetry_published": c.telemetry_published,
        "telemetry_held_no_subscriber": c.telemetry_held_no_subscriber,
        "telemetry_before_handshake": c.telemetry_before_handshake,
        "mcu_hellos": c.mcu_hellos,
        "wrong_direction_frames": c.wrong_direction_frames,
        "duplicates": c.duplicates,
        "out_of_order": c.out_of_order,
        "resyncs": c.resyncs,
        "lost_frames": c.lost_frames,
        "setpoints_written": c.setpoints_written,
        "setpoints_refused": c.setpoints_refused,
        "setpoints_link_down": c.setpoints_link_down,
        "setpoints_after_stop": c.setpoints_after_stop,
        "stop_frames_sent": c.stop_frames_sent,
        "stale_setpoint_stops": c.stale_setpoint_stops,
        "stalls": c.stalls,
        "mcu_resets": c.mcu_resets,
        "stopped_by_command": m.stopped_by_command(),
        "bytes_in": c.bytes_in,
        "bytes_out": c.bytes_out,
        "link_losses": c.link_losses,
        "reconnects": c.reconnects,
        "open_failures": c.open_failures,
        "frames_good": d.frames_ok,
        "frames_bad": bad(m.bad_linked),
        "frames_bad_before_handshake": bad(m.bad_unlinked),
        "decoder": {
            "bytes": d.bytes,
            "frames_ok": d.frames_ok,
            "errors": d.errors(),
            "empty_frames": d.empty_frames,
        },
    })
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    if args.baud == 0 {
        return Err("--baud must be positive".into());
    }
    let port_name = args
        .port
        .to_str()
        .ok_or_else(|| format!("--port {:?} is not valid UTF-8", args.port))?
        .to_string();
    let silence_ns = args
        .hello_timeout
        .max(args.common.cycle * 4)
        .as_nanos()
        .min(u128::from(u64::MAX)) as u64;
    let config = LinkConfig {
        port_name: port_name.clone(),
        baud: args.baud,
        hello_timeout: args.hello_timeout,
        stale_setpoint_cycles: args.stale_setpoint_cycles,
        silence_ns,
        robot: Some((
            crate::bridge::scenario_robot_facts(&args.common.scenario)?,
            args.common.scenario.display().to_string(),
        )),
        cycle_us: Some(args.common.cycle.as_micros().min(u128::from(u64::MAX)) as u64),
    };
    let termination = Termination::install()?;
    let (bus, scheduling) = args.common.start("serial-io")?;
    let mut link = LinkSide::open(&bus, 16)?;
    let clock = MonotonicClock;
    let mut d = Driver {
        machine: LinkMachine::new(config),
        wire: SerialWire::new(port_name, args.baud),
        subscribers: args.wait_subscribers,
        buf: [0; 512],
    };
    d.machine.open(clock.now_ns(), &mut d.wire)?;

    let result = run_fd_link(&mut link, &mut d, &clock, &termination, IDLE_WAKE_NS);
    // Whatever ended the loop, the wheels end stopped.
    d.machine.shutdown(clock.now_ns(), &mut d.wire);
    args.common
        .finish("serial-io", scheduling, counters_json(&d.machine));
    result
}
