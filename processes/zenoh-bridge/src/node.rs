//! The bridge process: a Zenoh session, the outbound publishers in the sink runner, and for
//! remote slots the inbound subscribers and their publishing thread.

use crate::egress::Egress;
use crate::goals::GoalIntake;
use crate::ingress::Ingress;
use crate::services::{alive_key, RemoteSlot};
use crate::{session, BridgeError, ZenohSection, ZenohSettings};
use clap::Parser;
use runtime::{
    run_sink, run_sink_after_cycle, AfterCycleInputs, AllInputs, BridgeCounters, CommonArgs,
    MonotonicClock, SampleSink, Settings, Termination,
};
use shared_types::Sample;
use std::error::Error;
use std::ffi::OsString;
use std::time::{Duration, Instant};
use zenoh::Wait;

#[derive(Debug, Parser)]
#[command(
    name = "zenoh-bridge",
    about = "The run's samples on Zenoh; a remote slot's samples from it"
)]
pub struct Args {
    /// The `[zenoh]` table of the launch file, beside the slot keys.
    #[command(flatten)]
    pub settings: Settings<ZenohSection>,
    #[command(flatten)]
    pub common: CommonArgs,
    /// A slot whose process runs on the other host (repeatable; the launcher passes each slot
    /// with `impl = "remote"`): its services are taken from Zenoh, and only those.
    #[arg(long = "remote", value_enum)]
    pub remote: Vec<RemoteSlot>,
}

impl std::ops::Deref for Args {
    type Target = ZenohSettings;
    fn deref(&self) -> &ZenohSettings {
        &self.settings
    }
}

pub fn main_entry(args: impl IntoIterator<Item = OsString>) -> i32 {
    runtime::entry("zenoh-bridge", args, run)
}

fn run(args: Args) -> Result<(), Box<dyn Error>> {
    let termination = Termination::install()?;
    run_with(&args, &termination)?;
    Ok(())
}

/// Polls the other host's liveliness token until it answers, `timeout` passes or the run ends
/// (start-up only, not a cycle path).
fn wait_for_peer(
    session: &zenoh::Session,
    key: &str,
    timeout: Duration,
    termination: &Termination,
) -> Result<(), BridgeError> {
    let start = Instant::now();
    while !termination.requested() {
        let replies = session
            .liveliness()
            .get(key)
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| BridgeError::Zenoh {
                what: format!("asking for {key}"),
                cause: e.to_string(),
            })?;
        while let Ok(reply) = replies.recv() {
            if reply.result().is_ok() {
                return Ok(());
            }
        }
        if start.elapsed() > timeout {
            return Err(BridgeError::PeerTimeout {
                key: key.to_string(),
                timeout,
            });
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    Ok(())
}

/// What the sink runner feeds: the samples out, and after each wake-up the goals in and the
/// goal states out.
struct Bridge {
    egress: Egress,
    goals: GoalIntake,
    /// The last cycle seen (goals and refusals are stamped with it).
    cycle: u64,
}

impl SampleSink for Bridge {
    fn record<T: Sample + serde::Serialize>(
        &mut self,
        sample: &T,
        now_ns: u64,
    ) -> Result<(), Box<dyn Error>> {
        self.cycle = self.cycle.max(sample.header().cycle);
        self.egress.record(sample, now_ns)
    }

    fn after_wake(&mut self, now_ns: u64) -> Result<(), Box<dyn Error>> {
        self.egress.after_wake(now_ns)?;
        self.goals.pass(&mut self.egress, self.cycle)
    }
}

/// How the bridge reads the run: woken by every sample, or once per cycle.
enum Inputs {
    Each(Box<AllInputs>),
    AfterCycle(Box<AfterCycleInputs>),
}

/// Bridges until `termination` is requested and returns the counters (also written to the
/// facts file).
pub fn run_with(args: &Args, termination: &Termination) -> Result<BridgeCounters, BridgeError> {
    let settings: &ZenohSettings = args;
    if let Some((key, why)) = settings.problem() {
        return Err(BridgeError::Setting { key, why });
    }
    let session = session::open(settings)?;
    let (bus, scheduling) = args.common.start("zenoh-bridge")?;
    // With no remote slot only observers read what the bridge puts: it takes each cycle's
    // samples once the cycle is over, so no publisher on the cycle's path notifies it (a
    // notified reader measurably slowed the link -> odometry hop, docs/live-view.md,
    // "Never slowing the cycle"). A remote stage waits on what the bridge forwards: then every sample wakes it.
    let inputs = if args.remote.is_empty() {
        Inputs::AfterCycle(Box::new(AfterCycleInputs::open(&bus, 256)?))
    } else {
        Inputs::Each(Box::new(AllInputs::open(&bus, 256)?))
    };
    let egress = Egress::declare(&session, &settings.key_prefix, &args.remote)?;
    let goals = GoalIntake::declare(&session, &bus, &settings.key_prefix, settings.accept_goals)?;
    let mut bridge = Bridge {
        egress,
        goals,
        cycle: 0,
    };
    let ingress = if args.remote.is_empty() {
        None
    } else {
        Some(Ingress::declare(
            &session,
            &settings.peer_prefix,
            &args.remote,
        )?)
    };
    // Declared after the subscribers: a peer that sees the token finds them in place.
    let alive = alive_key(&settings.key_prefix);
    let _token = session
        .liveliness()
        .declare_token(alive.clone())
        .wait()
        .map_err(|e| BridgeError::Zenoh {
            what: format!("declaring {alive}"),
            cause: e.to_string(),
        })?;
    let thread = match ingress {
        None => None,
        Some(ingress) => {
            let peer = alive_key(&settings.peer_prefix);
            wait_for_peer(&session, &peer, settings.peer_timeout, termination)?;
            runtime::say!(
                "zenoh-bridge: {peer} is up; taking {:?} from it",
                args.remote
            );
            Some(ingress.spawn(
                args.common.namespace()?,
                args.remote.clone(),
                termination.clone(),
            ))
        }
    };
    let tick = Duration::from_millis(100);
    let sunk = match &inputs {
        Inputs::Each(i) => run_sink(i, &mut bridge, &MonotonicClock, termination, tick),
        Inputs::AfterCycle(i) => {
            run_sink_after_cycle(i, &mut bridge, &MonotonicClock, termination, tick)
        }
    };
    let mut counters = BridgeCounters::default();
    let Bridge { egress, goals, .. } = bridge;
    egress.finish(&mut counters)?;
    goals.counts(&mut counters.goals);
    let inbound = thread.map(|t| t.join().map_err(|_| BridgeError::Panicked));
    if let Some(result) = inbound {
        let c = result??;
        counters.received = c.received;
        counters.refused_invalid = c.refused_invalid;
        counters.refused_format = c.refused_format;
        counters.in_queue_full = c.in_queue_full;
    }
    args.common.finish("zenoh-bridge", scheduling, &counters);
    sunk.map_err(|e| BridgeError::Sink(e.to_string()))?;
    Ok(counters)
}
