//! Seeded fault injection on the virtual wire.

use serde_json::json;
use std::time::Duration;

/// How a scheduled telemetry loss loses its frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LossKind {
    /// The frame is not sent at all (lost on the wire, or a silent microcontroller).
    #[default]
    Drop,
    /// The frame is sent with one bit flipped in the middle; the host's checks reject it.
    Corrupt,
}

/// A deterministic telemetry loss: the Telemetry frames of `frames` consecutive cycles,
/// starting with cycle `at_cycle` (as the caller counts cycles: the process counts from the
/// first cycle after a host Setpoint arrived), are lost as `kind` says. The cycles still run;
/// only their frames are lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TelemetryLoss {
    pub at_cycle: u64,
    pub frames: u64,
    pub kind: LossKind,
}

impl TelemetryLoss {
    fn covers(&self, cycle: u64) -> bool {
        cycle >= self.at_cycle && cycle - self.at_cycle < self.frames
    }
}

/// A scheduled firmware stall: at the start of cycle `at_cycle` (counted like a
/// [`TelemetryLoss`]) the loop hangs for `cycles` cycles' worth of time with the motors
/// holding their last command; no cycle runs, nothing is received or sent, the clock runs on.
/// `counted`: the cycle counter counts the stalled slots (the other way a board may report a
/// stall).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stall {
    pub at_cycle: u64,
    pub cycles: u64,
    pub counted: bool,
}

/// Where in its cycle a scheduled reset hits the board.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ResetPoint {
    /// Before the cycle runs: the last Telemetry went out whole.
    CycleStart,
    /// After the cycle's periods, before its Telemetry: the cycle's motion is lost with RAM.
    MidCycle,
    /// While the cycle's Telemetry is on the wire: the frame is cut after half its bytes.
    Telemetry,
}

/// A scheduled reset at cycle `at_cycle` (counted like a [`TelemetryLoss`]): RAM lost, the
/// motors off through one cycle's worth of boot time, then the boot McuHello.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Reset {
    pub at_cycle: u64,
    pub at: ResetPoint,
    /// After its boot McuHello the board waits for a HostHello before it runs a cycle (a
    /// firmware written that way; this project's does not wait).
    pub waits_for_host_hello: bool,
}

/// What to inject (all probabilities in [0, 1]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultConfig {
    /// Probability that a frame (either direction) is dropped whole.
    pub drop_rate: f64,
    /// Probability that a byte (either direction) gets one random bit flipped.
    pub corrupt_rate: f64,
    /// Probability that an outgoing frame is held back by `delay`.
    pub delay_rate: f64,
    pub delay: Duration,
    /// Every this many cycles, 32 random bytes are sent (0: never).
    pub noise_burst_every: u64,
    pub seed: u64,
    /// A scheduled loss of telemetry frames (no random draw: the same cycles in every run).
    pub telemetry_loss: Option<TelemetryLoss>,
    pub stall: Option<Stall>,
    pub reset: Option<Reset>,
}

impl Default for FaultConfig {
    fn default() -> Self {
        Self {
            drop_rate: 0.0,
            corrupt_rate: 0.0,
            delay_rate: 0.0,
            delay: Duration::from_millis(20),
            noise_burst_every: 0,
            seed: 1,
            telemetry_loss: None,
            stall: None,
            reset: None,
        }
    }
}

impl FaultConfig {
    pub fn check(&self) -> Result<(), String> {
        for (name, p) in [
            ("--drop-rate", self.drop_rate),
            ("--corrupt-rate", self.corrupt_rate),
            ("--delay-rate", self.delay_rate),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{name} {p} must be a probability between 0 and 1"));
            }
        }
        Ok(())
    }
}

/// How many faults were injected.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FaultCounters {
    pub dropped_tx_frames: u64,
    pub dropped_rx_frames: u64,
    pub corrupted_tx_bytes: u64,
    pub corrupted_rx_bytes: u64,
    pub delayed_frames: u64,
    pub noise_bursts: u64,
    pub noise_bytes: u64,
    pub vanishes: u64,
    /// Telemetry frames lost by the scheduled loss (`--lose-telemetry-*`).
    pub scheduled_dropped_telemetry: u64,
    pub scheduled_corrupted_telemetry: u64,
}

impl FaultCounters {
    pub fn to_json(&self) -> serde_json::Value {
        json!({
            "dropped_tx_frames": self.dropped_tx_frames,
            "dropped_rx_frames": self.dropped_rx_frames,
            "corrupted_tx_bytes": self.corrupted_tx_bytes,
            "corrupted_rx_bytes": self.corrupted_rx_bytes,
            "delayed_frames": self.delayed_frames,
            "noise_bursts": self.noise_bursts,
            "noise_bytes": self.noise_bytes,
            "vanishes": self.vanishes,
            "scheduled_dropped_telemetry": self.scheduled_dropped_telemetry,
            "scheduled_corrupted_telemetry": self.scheduled_corrupted_telemetry,
        })
    }
}

/// One SplitMix64 stream.
#[derive(Debug, Clone, Copy)]
struct Stream(u64);

impl Stream {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// True with probability `p` (never draws when `p` is 0, so a fault-free run is unaffected).
    fn chance(&mut self, p: f64) -> bool {
        if p <= 0.0 {
            return false;
        }
        ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64) < p
    }

    fn flip(&mut self, b: u8) -> u8 {
        b ^ (1u8 << (self.next_u64() % 8))
    }
}

/// The seeded generators and the counters. The two directions draw from separate streams, so
/// the faults of one direction depend only on the seed and that direction's traffic (frame and
/// byte order), never on how the two directions interleave in time: the k-th outgoing frame's
/// fate is the same in every run with the same seed (tests rely on that).
#[derive(Debug, Clone)]
pub struct FaultInjector {
    config: FaultConfig,
    tx: Stream,
    rx: Stream,
    pub counters: FaultCounters,
}

impl FaultInjector {
    pub fn new(config: FaultConfig) -> Self {
        Self {
            tx: Stream(config.seed),
            rx: Stream(config.seed ^ 0xD1B5_4A32_D192_ED03),
            config,
            counters: FaultCounters::default(),
        }
    }

    pub fn config(&self) -> &FaultConfig {
        &self.config
    }

    pub fn drop_tx_frame(&mut self) -> bool {
        let d = self.tx.chance(self.config.drop_rate);
        self.counters.dropped_tx_frames += u64::from(d);
        d
    }

    pub fn drop_rx_frame(&mut self) -> bool {
        let d = self.rx.chance(self.config.drop_rate);
        self.counters.dropped_rx_frames += u64::from(d);
        d
    }

    /// The extra hold-back of an outgoing frame, if this one is delayed.
    pub fn delay_tx_frame(&mut self) -> Option<Duration> {
        if self.tx.chance(self.config.delay_rate) {
            self.counters.delayed_frames += 1;
            Some(self.config.delay)
        } else {
            None
        }
    }

    pub fn corrupt_tx(&mut self, bytes: &mut [u8]) {
        for b in bytes {
            if self.tx.chance(self.config.corrupt_rate) {
                *b = self.tx.flip(*b);
                self.counters.corrupted_tx_bytes += 1;
            }
        }
    }

    pub fn corrupt_rx(&mut self, b: u8) -> u8 {
        if self.rx.chance(self.config.corrupt_rate) {
            self.counters.corrupted_rx_bytes += 1;
            self.rx.flip(b)
        } else {
            b
        }
    }

    /// The scheduled telemetry loss for the Telemetry frame of the microcontroller's cycle
    /// `cycle` (`frame`: its bytes on the wire, delimiter last): false = drop it; a corrupted
    /// frame gets bit 0 of its middle byte flipped (the delimiter is never touched) and is sent.
    pub fn scheduled_telemetry(&mut self, cycle: u64, frame: &mut [u8]) -> bool {
        let Some(loss) = self.config.telemetry_loss.filter(|l| l.covers(cycle)) else {
            return true;
        };
        match loss.kind {
            LossKind::Drop => {
                self.counters.scheduled_dropped_telemetry += 1;
                false
            }
            LossKind::Corrupt => {
                if frame.len() >= 2 {
                    let i = (frame.len() - 1) / 2;
                    frame[i] ^= 0x01;
                }
                self.counters.scheduled_corrupted_telemetry += 1;
                true
            }
        }
    }

    /// 32 random bytes if a noise burst is due after `cycle` cycles.
    pub fn noise_burst(&mut self, cycles_done: u64) -> Option<[u8; 32]> {
        let every = self.config.noise_burst_every;
        if every == 0 || cycles_done == 0 || !cycles_done.is_multiple_of(every) {
            return None;
        }
        let mut out = [0u8; 32];
        for chunk in out.chunks_mut(8) {
            let r = self.tx.next_u64().to_le_bytes();
            chunk.copy_from_slice(&r[..chunk.len()]);
        }
        self.counters.noise_bursts += 1;
        self.counters.noise_bytes += 32;
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_respected_and_seeded() {
        let config = FaultConfig {
            corrupt_rate: 0.1,
            drop_rate: 0.5,
            seed: 42,
            ..Default::default()
        };
        let mut a = FaultInjector::new(config);
        let mut b = FaultInjector::new(config);
        let mut bytes_a = [0x55u8; 10_000];
        let mut bytes_b = [0x55u8; 10_000];
        a.corrupt_tx(&mut bytes_a);
        b.corrupt_tx(&mut bytes_b);
        assert_eq!(bytes_a, bytes_b, "same seed, same faults");
        let flipped = bytes_a.iter().filter(|&&x| x != 0x55).count() as u64;
        assert_eq!(flipped, a.counters.corrupted_tx_bytes);
        assert!((700..1300).contains(&flipped), "{flipped} of 10000 at 10 %");
        // Every corrupted byte differs from the original in exactly one bit.
        assert!(bytes_a.iter().all(|&x| (x ^ 0x55).count_ones() <= 1));
        let drops = (0..1000).filter(|_| a.drop_tx_frame()).count();
        assert!((400..600).contains(&drops), "{drops}");
    }

    #[test]
    fn the_directions_draw_independently() {
        let config = FaultConfig {
            drop_rate: 0.3,
            seed: 9,
            ..Default::default()
        };
        let mut a = FaultInjector::new(config);
        let mut b = FaultInjector::new(config);
        // `a` interleaves receive-side draws, `b` does not: the transmit side is the same.
        let tx_a: Vec<bool> = (0..200)
            .map(|i| {
                if i % 3 == 0 {
                    let _ = a.drop_rx_frame();
                    let _ = a.corrupt_rx(0x55);
                }
                a.drop_tx_frame()
            })
            .collect();
        let tx_b: Vec<bool> = (0..200).map(|_| b.drop_tx_frame()).collect();
        assert_eq!(tx_a, tx_b);
        let rx_b: Vec<bool> = (0..67).map(|_| b.drop_rx_frame()).collect();
        assert!(rx_b.iter().any(|&d| d) && tx_b.iter().any(|&d| d));
    }

    #[test]
    fn a_scheduled_loss_hits_exactly_its_cycles() {
        for kind in [LossKind::Drop, LossKind::Corrupt] {
            let mut f = FaultInjector::new(FaultConfig {
                telemetry_loss: Some(TelemetryLoss {
                    at_cycle: 20,
                    frames: 3,
                    kind,
                }),
                ..Default::default()
            });
            let mut hit = Vec::new();
            for cycle in 0..40 {
                let mut frame = [0x11u8, 0x22, 0x33, 0x44, 0x00];
                let sent = f.scheduled_telemetry(cycle, &mut frame);
                if !sent || frame != [0x11, 0x22, 0x33, 0x44, 0x00] {
                    hit.push(cycle);
                    assert_eq!(sent, kind == LossKind::Corrupt);
                    assert_eq!(frame[4], 0x00, "the delimiter is kept");
                }
            }
            assert_eq!(hit, vec![20, 21, 22], "{kind:?}");
            let c = f.counters;
            assert_eq!(
                c.scheduled_dropped_telemetry + c.scheduled_corrupted_telemetry,
                3
            );
        }
    }

    #[test]
    fn nothing_happens_without_faults() {
        let mut f = FaultInjector::new(FaultConfig::default());
        let mut bytes = [1u8, 2, 3];
        f.corrupt_tx(&mut bytes);
        assert_eq!(bytes, [1, 2, 3]);
        assert!(!f.drop_tx_frame() && !f.drop_rx_frame());
        assert!(f.delay_tx_frame().is_none());
        assert!(f.noise_burst(10).is_none());
        assert_eq!(f.counters, FaultCounters::default());
        let mut g = FaultInjector::new(FaultConfig {
            noise_burst_every: 5,
            ..Default::default()
        });
        assert!(g.noise_burst(4).is_none());
        assert!(g.noise_burst(5).is_some());
        assert_eq!(g.counters.noise_bursts, 1);
    }
}
