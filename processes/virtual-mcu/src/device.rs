//! The virtual MCU's loop body as a `runtime::FdDevice`: one simulated cycle per wall cycle,
//! its Telemetry frame queued and paced onto the pty at the wire speed, the port vanishing and
//! coming back, host bytes into the firmware. `runtime::run_fd_device` waits on the pty.

use crate::counters::RunCounters;
use crate::txqueue::{wire_ns, CHUNK};
use crate::{FaultInjector, Firmware, PtyLink, ResetPoint, RxEvent, TxQueue};
use link_protocol::MAX_FRAME_LEN;
use runtime::FdDevice;
use std::error::Error;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::os::fd::RawFd;
use std::time::Duration;

/// When the port vanishes and for how long, the pacing, the cycle limit.
pub struct DeviceConfig {
    pub wall_cycle_ns: u64,
    pub baud: u32,
    pub vanish_at_cycle: Option<u64>,
    pub vanish_for: Duration,
    pub max_cycles: Option<u64>,
}

pub struct Device {
    pub config: DeviceConfig,
    pub fw: Firmware,
    pub faults: FaultInjector,
    pub truth: Option<BufWriter<File>>,
    pub link: PtyLink,
    pub tx: TxQueue,
    pub counters: RunCounters,
    frame: [u8; MAX_FRAME_LEN],
    chunk: [u8; CHUNK],
    rx: [u8; 256],
    next_cycle: u64,
    next_tx: u64,
    back_at: Option<u64>,
    /// The first cycle run after a host Setpoint arrived (a scheduled telemetry loss counts
    /// from it, so it hits the same point of a mission whatever the host's start-up time).
    driven_since: Option<u64>,
    /// A scheduled stall or reset in progress: what the next cycle slots are instead of cycles.
    slot: Option<Slot>,
    /// Host bytes that arrived while the loop was stalled: the UART holds them until it runs.
    held_rx: Vec<u8>,
    stall_done: bool,
    reset_done: bool,
    /// Booted after the scheduled reset, the board runs no cycle until a HostHello
    /// (`Reset::waits_for_host_hello`).
    waiting_for_host_hello: bool,
}

/// What a cycle slot is while a scheduled fault runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Slot {
    /// The loop hangs for this many more slots.
    Stall { left: u64, counted: bool },
    /// The board is in reset and its bootloader: the next slot boots the sketch.
    Boot,
}

impl Device {
    /// Boots at `now`: one delimiter, then the McuHello (seq 0); the first cycle one wall cycle
    /// later.
    pub fn boot(
        config: DeviceConfig,
        mut fw: Firmware,
        faults: FaultInjector,
        truth: Option<BufWriter<File>>,
        link: PtyLink,
        now: u64,
    ) -> Self {
        let mut tx = TxQueue::new();
        let mut frame = [0u8; MAX_FRAME_LEN];
        let mut counters = RunCounters::default();
        let len = fw.hello_frame(&mut frame);
        tx.push(&[0]);
        tx.push(&frame[..len]);
        counters.hellos_sent += 1;
        Self {
            driven_since: None,
            slot: None,
            held_rx: Vec::with_capacity(64),
            stall_done: false,
            reset_done: false,
            waiting_for_host_hello: false,
            next_cycle: now + config.wall_cycle_ns,
            config,
            fw,
            faults,
            truth,
            link,
            tx,
            counters,
            frame,
            chunk: [0; CHUNK],
            rx: [0; 256],
            next_tx: now,
            back_at: None,
        }
    }

    /// The cycle slot that starts now: a cycle, or a slot of a scheduled stall or reset.
    fn cycle(&mut self, now: u64) -> Result<(), Box<dyn Error>> {
        let driven = self
            .driven_since
            .map(|c0| self.fw.mcu().cycle().saturating_sub(c0));
        let faults = *self.faults.config();
        if let (Some(stall), Some(c), false) = (faults.stall, driven, self.stall_done) {
            if c >= stall.at_cycle && stall.cycles > 0 {
                self.stall_done = true;
                runtime::say!(
                    "virtual-mcu: the loop stalls at cycle {} for {} cycles{}",
                    self.fw.mcu().cycle(),
                    stall.cycles,
                    if stall.counted { " (counted)" } else { "" }
                );
                self.slot = Some(Slot::Stall {
                    left: stall.cycles,
                    counted: stall.counted,
                });
            }
        }
        let reset = faults
            .reset
            .filter(|r| !self.reset_done && driven.is_some_and(|c| c >= r.at_cycle));
        if reset.is_some_and(|r| r.at == ResetPoint::CycleStart) && self.slot.is_none() {
            self.reset(true);
            return self.next_slot(now);
        }
        match self.slot {
            Some(Slot::Stall { left, counted }) => {
                self.fw.stall_slot(counted);
                self.slot = (left > 1).then_some(Slot::Stall {
                    left: left - 1,
                    counted,
                });
                return self.next_slot(now);
            }
            Some(Slot::Boot) => {
                self.fw.boot_slot();
                self.slot = None;
                self.waiting_for_host_hello =
                    self.reset_done && faults.reset.is_some_and(|r| r.waits_for_host_hello);
                let len = self.fw.hello_frame(&mut self.frame);
                self.tx.push(&[0]);
                self.tx.push(&self.frame[..len]);
                self.counters.hellos_sent += 1;
                self.next_tx = self.next_tx.max(now);
                return self.next_slot(now);
            }
            None if self.waiting_for_host_hello => {
                self.fw.wait_slot();
                return self.next_slot(now);
            }
            None => {}
        }
        // The loop runs again: it reads what the UART held, then starts the cycle.
        if !self.held_rx.is_empty() {
            let held = std::mem::take(&mut self.held_rx);
            self.receive(&held);
            self.held_rx = held;
            self.held_rx.clear();
        }
        let (t, len) = self.fw.run_cycle(&mut self.frame);
        let n = &mut self.counters;
        n.cycles += 1;
        if self.driven_since.is_none() && self.fw.counters.setpoints > 0 {
            self.driven_since = Some(t.header.cycle);
        }
        if let Some(w) = self.truth.as_mut() {
            let p = t.true_pose;
            // The fourth column: the cycle's smallest clearance over its path ("inf": none).
            let clearance_m = t.true_min_clearance_m;
            let line = write!(
                w,
                "{} {:.9} {:.9} {:.9} ",
                t.header.cycle, p.x_m, p.y_m, p.theta_rad
            );
            line.and_then(|_| {
                if clearance_m < shared_types::NO_CLEARANCE_M {
                    writeln!(w, "{clearance_m:.9}")
                } else {
                    writeln!(w, "inf")
                }
            })
            .and_then(|_| w.flush())
            .map_err(|e| format!("virtual-mcu: writing the truth file: {e}"))?;
        }
        let faults = &mut self.faults;
        if self.link.pty.is_some() {
            if !faults.drop_tx_frame() {
                if let Some(d) = faults.delay_tx_frame() {
                    self.next_tx = self.next_tx.max(now) + d.as_nanos() as u64;
                }
                let driven = self.driven_since.map(|c0| t.header.cycle - c0);
                let sent = match reset.map(|r| r.at) {
                    // The reset comes before the frame is built: it never goes out.
                    Some(ResetPoint::MidCycle) => 0,
                    // The reset cuts the frame on the wire.
                    Some(ResetPoint::Telemetry) => len / 2,
                    _ => len,
                };
                if sent > 0
                    && driven.is_none_or(|c| faults.scheduled_telemetry(c, &mut self.frame[..len]))
                {
                    self.tx.push(&self.frame[..sent]);
                }
            }
            if let Some(noise) = faults.noise_burst(n.cycles) {
                self.tx.push(&noise);
            }
        }
        if self.config.vanish_at_cycle == Some(n.cycles) && self.back_at.is_none() {
            runtime::say!(
                "virtual-mcu: port vanishes at cycle {} for {:?}",
                n.cycles,
                self.config.vanish_for
            );
            self.link.vanish();
            self.tx.clear();
            faults.counters.vanishes += 1;
            self.back_at = Some(now + self.config.vanish_for.as_nanos() as u64);
        }
        if let Some(r) = reset {
            // Cut on the wire: the half already queued goes out, the rest never existed.
            self.reset(r.at != ResetPoint::Telemetry);
        }
        self.next_slot(now)
    }

    /// The board resets now: the motors go off, what it had queued to send is lost with RAM
    /// (`clear_tx`), and the next slot is its boot.
    fn reset(&mut self, clear_tx: bool) {
        runtime::say!(
            "virtual-mcu: the board resets at cycle {}",
            self.fw.mcu().cycle()
        );
        self.reset_done = true;
        if clear_tx {
            self.tx.clear();
        }
        self.slot = Some(Slot::Boot);
    }

    fn next_slot(&mut self, now: u64) -> Result<(), Box<dyn Error>> {
        let wall = self.config.wall_cycle_ns;
        self.next_cycle += wall;
        if self.next_cycle <= now {
            self.counters.cycle_overruns += 1;
            self.next_cycle = now + wall;
        }
        Ok(())
    }

    /// Host bytes into the firmware (an McuHello answers a HostHello).
    fn receive(&mut self, bytes: &[u8]) {
        for &b in bytes {
            let b = self.faults.corrupt_rx(b);
            let faults = &mut self.faults;
            if self.fw.push_byte(b, || faults.drop_rx_frame()) == RxEvent::HelloRequested {
                self.waiting_for_host_hello = false;
                let m = self.fw.hello_frame(&mut self.frame);
                self.tx.push(&self.frame[..m]);
                self.counters.hellos_sent += 1;
            }
        }
    }
}

impl FdDevice for Device {
    fn fd(&self) -> RawFd {
        self.link.pty.as_ref().map_or(-1, |p| p.master_fd())
    }

    fn finished(&self) -> bool {
        self.config
            .max_cycles
            .is_some_and(|m| self.counters.cycles >= m)
    }

    fn tick(&mut self, now: u64) -> Result<u64, Box<dyn Error>> {
        if self.back_at.is_some_and(|t| now >= t) {
            self.link.reappear()?;
            self.back_at = None;
            // Plugged in again: the board powers up (unplugged, it lost its USB power), so the
            // next slot is its boot and its boot McuHello.
            self.tx.clear();
            self.slot = Some(Slot::Boot);
        }
        if now >= self.next_cycle {
            self.cycle(now)?;
        }
        if let Some(pty) = &self.link.pty {
            if !self.tx.is_empty() && now >= self.next_tx {
                let len = self.tx.pop_into(&mut self.chunk);
                self.faults.corrupt_tx(&mut self.chunk[..len]);
                let written = pty.write(&self.chunk[..len])?;
                // A full pty buffer (nobody reading) loses the bytes, like a UART with no peer.
                self.counters.bytes_lost_no_reader += (len - written) as u64;
                self.counters.bytes_out += written as u64;
                self.next_tx = now + wire_ns(len, self.config.baud);
            }
        }
        // The next thing to do: the next chunk, the next cycle, the port coming back (a byte
        // from the host wakes the wait as well).
        let mut deadline = self.next_cycle;
        if !self.tx.is_empty() {
            deadline = deadline.min(self.next_tx);
        }
        if let Some(t) = self.back_at {
            deadline = deadline.min(t);
        }
        Ok(deadline)
    }

    fn on_readable(&mut self) -> Result<(), Box<dyn Error>> {
        let Some(pty) = &self.link.pty else {
            return Ok(());
        };
        let len = pty.read(&mut self.rx)?;
        self.counters.bytes_in += len as u64;
        let rx = self.rx;
        match self.slot {
            // A hung loop reads nothing: the UART's 64-byte buffer keeps the first bytes.
            Some(Slot::Stall { .. }) => {
                let room = 64usize.saturating_sub(self.held_rx.len());
                self.held_rx.extend_from_slice(&rx[..len.min(room)]);
            }
            // In reset and the bootloader: lost.
            Some(Slot::Boot) => {}
            None => self.receive(&rx[..len]),
        }
        Ok(())
    }
}
