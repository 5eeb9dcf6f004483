//! The virtual MCU's loop body as a `runtime::FdDevice`: one simulated cycle per wall cycle,
//! its Telemetry frame queued and paced onto the pty at the wire speed, the port vanishing and
//! coming back, host bytes into the firmware. `runtime::run_fd_device` waits on the pty.

use crate::counters::RunCounters;
use crate::txqueue::{wire_ns, CHUNK};
use crate::{FaultInjector, Firmware, PtyLink, RxEvent, TxQueue};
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

    fn cycle(&mut self, now: u64) -> Result<(), Box<dyn Error>> {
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
                if driven.is_none_or(|c| faults.scheduled_telemetry(c, &mut self.frame[..len])) {
                    self.tx.push(&self.frame[..len]);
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
        let wall = self.config.wall_cycle_ns;
        self.next_cycle += wall;
        if self.next_cycle <= now {
            n.cycle_overruns += 1;
            self.next_cycle = now + wall;
        }
        Ok(())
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
            let len = self.fw.hello_frame(&mut self.frame);
            self.tx.clear();
            self.tx.push(&[0]);
            self.tx.push(&self.frame[..len]);
            self.counters.hellos_sent += 1;
            self.next_tx = now;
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
        for &b in &self.rx[..len] {
            let b = self.faults.corrupt_rx(b);
            let faults = &mut self.faults;
            if self.fw.push_byte(b, || faults.drop_rx_frame()) == RxEvent::HelloRequested {
                let m = self.fw.hello_frame(&mut self.frame);
                self.tx.push(&self.frame[..m]);
                self.counters.hellos_sent += 1;
            }
        }
        Ok(())
    }
}
