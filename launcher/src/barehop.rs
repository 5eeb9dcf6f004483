//! The bare iceoryx2 baselines the pipeline is compared with, with the same wait strategy and
//! the same services (opened through `runtime::Bus`):
//!
//! - the bare hop: a publisher sends a stamped sample every cycle, a subscriber waits for it
//!   and records publish -> receive in an hdrhistogram;
//! - the bare chain: the pipeline's ring (link -> odometry -> planner -> link) on the same
//!   cores with empty steps: each relay copies the header it received into its output and
//!   publishes; the link records telemetry -> setpoint received, the bare e2e.

use crate::latency::{summarize, LatencyStats};
use clap::Parser;
use hdrhistogram::Histogram;
use runtime::{Bus, Clock, CommonArgs, Input, MonotonicClock, Output, Termination};
use serde::{Deserialize, Serialize};
use shared_types::{CycleReport, PoseEstimate, Sample, SetpointSample, Stamp, Telemetry};
use std::ffi::OsString;
use std::time::Duration;

/// The bare-hop publisher's counters.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct HopPublisherCounters {
    pub sent: u64,
}

/// The bare-hop subscriber's counters: what arrived and the one-way latency.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct HopCounters {
    pub received: u64,
    pub hop_us: LatencyStats,
}

/// The bare chain's link: cycles sent, setpoints that came back, and the round trip
/// telemetry -> setpoint.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct ChainCounters {
    pub sent: u64,
    pub answered: u64,
    pub e2e_us: LatencyStats,
}

#[derive(Debug, Parser)]
#[command(name = "bare-hop", about = "One bare iceoryx2 hop, measured")]
pub struct Args {
    #[command(flatten)]
    pub common: CommonArgs,
    /// How many samples.
    #[arg(long, default_value_t = 1000)]
    pub count: u64,
    /// Wait for this many subscribers before publishing (publisher side).
    #[arg(long, default_value_t = 1)]
    pub wait_subscribers: usize,
}

/// The publishing side: one sample per cycle (paced by sleeping: it is a clock, not a waiter).
pub fn publisher_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("bare-hop-pub", args, |args: Args| {
        let termination = Termination::install()?;
        let (bus, scheduling) = args.common.start("bare-hop-pub")?;
        let mut out = bus.output::<Telemetry>()?;
        let clock = MonotonicClock;
        while out.subscriber_count() < args.wait_subscribers && !termination.requested() {
            std::thread::sleep(Duration::from_millis(1));
        }
        let period = args.common.cycle;
        let mut next = std::time::Instant::now();
        for i in 0..args.count {
            if termination.requested() {
                break;
            }
            next += period;
            let mut t = Telemetry::default();
            t.header.cycle = i;
            t.header
                .stamps
                .set(Stamp::TelemetryPublished, clock.now_ns());
            out.publish(t)?;
            if let Some(d) = next.checked_duration_since(std::time::Instant::now()) {
                std::thread::sleep(d);
            }
        }
        args.common.finish(
            "bare-hop-pub",
            scheduling,
            HopPublisherCounters {
                sent: out.last_seq(),
            },
        );
        Ok(())
    })
}

/// The receiving side: waits by the strategy and records each sample's one-way latency.
pub fn subscriber_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("bare-hop-sub", args, |args: Args| {
        let termination = Termination::install()?;
        let (bus, scheduling) = args.common.start("bare-hop-sub")?;
        let input = bus.input::<Telemetry>(16)?;
        let clock = MonotonicClock;
        let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
        let mut received = 0u64;
        while received < args.count && !termination.requested() {
            input.wait(args.common.wait, Duration::from_millis(100), &clock)?;
            while let Some(latency) = input.with_next(|t| {
                clock
                    .now_ns()
                    .saturating_sub(t.header.stamps.get(Stamp::TelemetryPublished))
            })? {
                h.saturating_record(latency.max(1));
                received += 1;
            }
        }
        args.common.finish(
            "bare-hop-sub",
            scheduling,
            HopCounters {
                received,
                hop_us: summarize(&h),
            },
        );
        Ok(())
    })
}

/// Which place of the ring a bare-chain process takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ChainRole {
    Link,
    Odometry,
    Planner,
}

#[derive(Debug, Parser)]
#[command(
    name = "bare-chain",
    about = "The pipeline's ring of hops with empty steps"
)]
pub struct ChainArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    #[arg(long, value_enum)]
    pub role: ChainRole,
    /// How many cycles (link).
    #[arg(long, default_value_t = 1000)]
    pub count: u64,
    /// Interleave with the pipeline running in this namespace (link): each cycle half a cycle
    /// after the pipeline's, its phase taken from the pipeline's cycle reports (read without
    /// a listener, so the pipeline's publishes wake nobody more), so that both chains see the
    /// same host in the same time window. The link leaves that namespace before the
    /// pipeline's last `LEAVE_BEFORE_END` cycles, so the pipeline ends as it would alone.
    #[arg(long)]
    pub interleave_with: Option<String>,
}

/// Cycles before the pipeline's last at which an interleaved link stops and leaves its
/// namespace.
const LEAVE_BEFORE_END: u64 = 20;

/// A bare-chain process: the link (clock and e2e) or a relay (an empty step).
pub fn chain_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("bare-chain", args, |args: ChainArgs| {
        let termination = Termination::install()?;
        let name = match args.role {
            ChainRole::Link => "bare-chain-link",
            ChainRole::Odometry => "bare-chain-odometry",
            ChainRole::Planner => "bare-chain-planner",
        };
        let (bus, scheduling) = args.common.start(name)?;
        match args.role {
            ChainRole::Link => {
                let counters = chain_link(&bus, &args, &termination)?;
                args.common.finish(name, scheduling, counters);
            }
            ChainRole::Odometry => {
                let n = relay::<Telemetry, PoseEstimate>(&bus, &args, &termination)?;
                args.common
                    .finish(name, scheduling, HopPublisherCounters { sent: n });
            }
            ChainRole::Planner => {
                let n = relay::<PoseEstimate, SetpointSample>(&bus, &args, &termination)?;
                args.common
                    .finish(name, scheduling, HopPublisherCounters { sent: n });
            }
        }
        Ok(())
    })
}

/// An empty stage: each input's header goes out in a default output. Returns how many.
fn relay<I: Sample, O: Sample>(
    bus: &Bus,
    args: &ChainArgs,
    termination: &Termination,
) -> Result<u64, runtime::RuntimeError> {
    let input: Input<I> = bus.input(16)?;
    let mut output: Output<O> = bus.output()?;
    let clock = MonotonicClock;
    while !termination.requested() {
        input.wait(args.common.wait, Duration::from_millis(100), &clock)?;
        while let Some(header) = input.with_next(|s| *s.header())? {
            let mut out = O::default();
            *out.header_mut() = header;
            output.publish(out)?;
        }
    }
    Ok(output.last_seq())
}

/// The ring's clock: like the pipeline's link (not in lockstep), it publishes a telemetry
/// each cycle and takes setpoints until the cycle's end.
fn chain_link(
    bus: &Bus,
    args: &ChainArgs,
    termination: &Termination,
) -> Result<ChainCounters, Box<dyn std::error::Error>> {
    let mut telemetry: Output<Telemetry> = bus.output()?;
    let setpoints: Input<SetpointSample> = bus.input(16)?;
    let clock = MonotonicClock;
    // The ring is closed once odometry reads telemetry and the planner reads poses.
    while (telemetry.subscriber_count() < 1 || bus.subscriber_count::<PoseEstimate>()? < 1)
        && !termination.requested()
    {
        std::thread::sleep(Duration::from_millis(1));
    }
    let mut h = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
    let period_ns = args.common.cycle.as_nanos() as u64;
    let mut pacer = match &args.interleave_with {
        Some(ns) => Some(Pacer::join(ns, period_ns, termination)?),
        None => None,
    };
    let mut next_cycle_ns = clock.now_ns();
    let mut answered = 0u64;
    for cycle in 0..args.count {
        if termination.requested() {
            break;
        }
        if let Some(p) = pacer.as_mut() {
            // Half a cycle after the pipeline's latest cycle start, on its grid.
            match p.next_start_ns(clock.now_ns(), args.count)? {
                Some(at) => {
                    let now = clock.now_ns();
                    if at > now {
                        std::thread::sleep(Duration::from_nanos(at - now));
                    }
                }
                None => break,
            }
        }
        let mut t = Telemetry::default();
        t.header.cycle = cycle;
        t.header.stamps.set(Stamp::TelemetryArrived, clock.now_ns());
        t.header
            .stamps
            .set(Stamp::TelemetryPublished, clock.now_ns());
        telemetry.publish(t)?;
        next_cycle_ns = match pacer {
            // Until 0.4 of a cycle later: the setpoints come back long before, and the link
            // is asleep again before the pipeline's next cycle starts on the same core.
            Some(_) => clock.now_ns() + period_ns * 2 / 5,
            None => next_cycle_ns + period_ns,
        };
        loop {
            // Every setpoint that comes back counts, a late one too (as the pipeline's cycle
            // reports do): its stamp trail starts at its own telemetry.
            while let Some(arrived) =
                setpoints.with_next(|s| s.header.stamps.get(Stamp::TelemetryArrived))?
            {
                h.saturating_record(clock.now_ns().saturating_sub(arrived).max(1));
                answered += 1;
            }
            let now = clock.now_ns();
            if now >= next_cycle_ns || termination.requested() {
                break;
            }
            setpoints.wait(
                args.common.wait,
                Duration::from_nanos(next_cycle_ns - now),
                &clock,
            )?;
        }
    }
    Ok(ChainCounters {
        sent: telemetry.last_seq(),
        answered,
        e2e_us: summarize(&h),
    })
}

/// The phase of a pipeline running beside the bare chain: its cycle reports, read without a
/// listener from its own namespace.
struct Pacer {
    // Field order is drop order: the reader before its node.
    reports: runtime::Unnotified<CycleReport>,
    _bus: Bus,
    period_ns: u64,
    /// The pipeline's latest cycle start seen (its telemetry's arrival stamp) and its cycle.
    latest: Option<(u64, u64)>,
}

impl Pacer {
    /// Joins `namespace` and waits for the pipeline's first cycle report.
    fn join(
        namespace: &str,
        period_ns: u64,
        termination: &Termination,
    ) -> Result<Self, Box<dyn std::error::Error>> {
        let bus = Bus::open(namespace, "bare-chain-pacer")?;
        let reports = bus.unnotified::<CycleReport>(16)?;
        let mut pacer = Self {
            reports,
            _bus: bus,
            period_ns,
            latest: None,
        };
        while pacer.latest.is_none() && !termination.requested() {
            pacer.read()?;
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(pacer)
    }

    fn read(&mut self) -> Result<(), runtime::RuntimeError> {
        while let Some(r) = self.reports.try_take()? {
            let start = r.header.stamps.get(Stamp::TelemetryArrived);
            if start > 0 {
                self.latest = Some((start, r.header.cycle));
            }
        }
        Ok(())
    }

    /// When the next bare cycle starts: the first point half a cycle after one of the
    /// pipeline's cycle starts (on its grid from the latest report) that is after `now_ns`.
    /// `None` once the pipeline is within `LEAVE_BEFORE_END` cycles of its `cycles`, or when
    /// it has sent no report for five cycles (it ended).
    fn next_start_ns(
        &mut self,
        now_ns: u64,
        cycles: u64,
    ) -> Result<Option<u64>, runtime::RuntimeError> {
        self.read()?;
        let Some((start, cycle)) = self.latest else {
            return Ok(None);
        };
        if cycle + LEAVE_BEFORE_END >= cycles || now_ns.saturating_sub(start) > 5 * self.period_ns {
            return Ok(None);
        }
        let mut at = start + self.period_ns / 2;
        if at <= now_ns {
            at += (now_ns - at) / self.period_ns * self.period_ns + self.period_ns;
        }
        Ok(Some(at))
    }
}
