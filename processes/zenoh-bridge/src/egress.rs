//! Out: the run's samples onto Zenoh. The sink runner hands each sample to [`Egress`], which
//! encodes it into a fixed buffer and queues it (bounded, preallocated: no allocation, never a
//! wait); one sender thread puts the queue on Zenoh. A full queue (the network or the other
//! host is slower than the cycle) drops the sample and counts it (`out_queue_full`), so the
//! iceoryx2 side never waits. The sender's publishers block rather than drop
//! (`CongestionControl::Block`): Zenoh's own drops under `Drop` are not reported to the
//! caller, and every drop must be counted; only the sender thread ever waits. They are express
//! (not batched) at `InteractiveHigh` priority, for the hop's latency.

use crate::codec::{encode, encode_valid, MAX_VALID_WIRE_BYTES, MAX_WIRE_BYTES};
use crate::services::{
    goal_status_key, map_key, octet_stream, route_key, RemoteSlot, Service, GOAL_STATUS_SCHEMA,
    MAP_SCHEMA, ROUTE_SCHEMA,
};
use crate::BridgeError;
use runtime::{BridgeCounters, SampleSink, ServiceCounts};
use shared_types::{services, GoalStatusSample, Sample};
use std::error::Error;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// Samples waiting for the sender thread (as many as an iceoryx2 input buffers).
const QUEUE: usize = 256;
/// Buffers for routes and maps (each published at most once a cycle, most cycles not at all).
const LARGE_BUFFERS: usize = 4;

/// Where an encoded sample goes: a service's key, `<key_prefix>/goal_status`, `route` or `map`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lane {
    Sample(Service),
    GoalStatus,
    Route,
    Map,
}

type LargeBuffer = Box<[u8; MAX_VALID_WIRE_BYTES]>;

/// One encoded sample: its lane, length and bytes (a route or map in a pool's buffer). The
/// samples are the common case and travel inline: boxing them would allocate per sample.
#[allow(clippy::large_enum_variant)]
enum Item {
    Small(Lane, usize, [u8; MAX_WIRE_BYTES]),
    Large(Lane, usize, LargeBuffer),
}

/// The publishers of the sender thread.
struct Publishers {
    samples: [Option<Publisher<'static>>; 5],
    goal_status: Publisher<'static>,
    route: Publisher<'static>,
    map: Publisher<'static>,
}

/// What the sender thread counted.
#[derive(Debug, Default, Clone, Copy)]
struct SendCounts {
    published: ServiceCounts,
    goal_statuses: u64,
    put_errors: u64,
}

pub fn count(c: &mut ServiceCounts, s: Service) -> &mut u64 {
    match s {
        Service::Telemetry => &mut c.telemetry,
        Service::Pose => &mut c.pose,
        Service::Setpoint => &mut c.setpoint,
        Service::CycleReport => &mut c.cycle_report,
        Service::Command => &mut c.command,
    }
}

/// The sink side: encodes and queues.
pub struct Egress {
    tx: Option<SyncSender<Item>>,
    /// Route and map buffers the sender thread has put and handed back.
    free: Receiver<LargeBuffer>,
    /// A buffer whose sample the full queue refused.
    spare: Option<LargeBuffer>,
    sender: Option<JoinHandle<SendCounts>>,
    outbound: [bool; 5],
    last_seq: [u64; 5],
    buf: [u8; MAX_WIRE_BYTES],
    missed: u64,
    out_queue_full: u64,
}

fn send(publishers: Publishers, rx: Receiver<Item>, free: SyncSender<LargeBuffer>) -> SendCounts {
    let mut c = SendCounts::default();
    // Ends when the sink side is dropped and the queue is empty.
    while let Ok(item) = rx.recv() {
        let (lane, put) = {
            let (lane, bytes) = match &item {
                Item::Small(lane, len, bytes) => (*lane, &bytes[..*len]),
                Item::Large(lane, len, bytes) => (*lane, &bytes[..*len]),
            };
            let p = match lane {
                Lane::Sample(service) => publishers.samples[service.index()].as_ref(),
                Lane::GoalStatus => Some(&publishers.goal_status),
                Lane::Route => Some(&publishers.route),
                Lane::Map => Some(&publishers.map),
            };
            let Some(p) = p else { continue };
            (lane, p.put(bytes).wait())
        };
        match (put, lane) {
            (Ok(()), Lane::Sample(service)) => *count(&mut c.published, service) += 1,
            (Ok(()), Lane::GoalStatus) => c.goal_statuses += 1,
            (Ok(()), Lane::Route) => c.published.route += 1,
            (Ok(()), Lane::Map) => c.published.map += 1,
            (Err(_), _) => c.put_errors += 1,
        }
        if let Item::Large(_, _, buffer) = item {
            // The pool has room for every buffer it started with.
            let _ = free.try_send(buffer);
        }
    }
    c
}

fn declare_publisher(
    session: &zenoh::Session,
    key: String,
    encoding: zenoh::bytes::Encoding,
) -> Result<Publisher<'static>, BridgeError> {
    session
        .declare_publisher(key.clone())
        .encoding(encoding)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::InteractiveHigh)
        .express(true)
        .wait()
        .map_err(|e| BridgeError::Zenoh {
            what: format!("declaring the publisher {key}"),
            cause: e.to_string(),
        })
}

impl Egress {
    /// Declares `<prefix>/<service>` for every service whose producer runs on this host,
    /// `<prefix>/goal_status`, `<prefix>/route` and `<prefix>/map`, and starts the sender
    /// thread.
    pub fn declare(
        session: &zenoh::Session,
        prefix: &str,
        remote: &[RemoteSlot],
    ) -> Result<Self, BridgeError> {
        let mut publishers: [Option<Publisher<'static>>; 5] = Default::default();
        let mut outbound = [false; 5];
        for s in Service::ALL.into_iter().filter(|s| !s.is_inbound(remote)) {
            publishers[s.index()] = Some(declare_publisher(session, s.key(prefix), s.encoding())?);
            outbound[s.index()] = true;
        }
        let publishers = Publishers {
            samples: publishers,
            goal_status: declare_publisher(
                session,
                goal_status_key(prefix),
                octet_stream(GOAL_STATUS_SCHEMA),
            )?,
            route: declare_publisher(session, route_key(prefix), octet_stream(ROUTE_SCHEMA))?,
            map: declare_publisher(session, map_key(prefix), octet_stream(MAP_SCHEMA))?,
        };
        let (tx, rx) = sync_channel(QUEUE);
        let (free_tx, free) = sync_channel(LARGE_BUFFERS);
        for _ in 0..LARGE_BUFFERS {
            let buffer: LargeBuffer = vec![0u8; MAX_VALID_WIRE_BYTES]
                .into_boxed_slice()
                .try_into()
                .map_err(|_| BridgeError::Sink("a route buffer of the wrong size".into()))?;
            free_tx
                .try_send(buffer)
                .map_err(|_| BridgeError::Sink("the route buffers' pool is full".into()))?;
        }
        let sender = std::thread::Builder::new()
            .name("zenoh-out".into())
            .spawn(move || send(publishers, rx, free_tx))
            .map_err(|e| BridgeError::Sink(format!("cannot start the sender thread: {e}")))?;
        Ok(Self {
            tx: Some(tx),
            free,
            spare: None,
            sender: Some(sender),
            outbound,
            last_seq: [0; 5],
            buf: [0; MAX_WIRE_BYTES],
            missed: 0,
            out_queue_full: 0,
        })
    }

    /// Lets the sender thread put what is queued, waits for it, and fills the counters.
    pub fn finish(mut self, into: &mut BridgeCounters) -> Result<(), BridgeError> {
        drop(self.tx.take());
        let sent = self
            .sender
            .take()
            .map(|t| t.join().map_err(|_| BridgeError::Panicked))
            .transpose()?
            .unwrap_or_default();
        into.published = sent.published;
        into.goals.statuses_published = sent.goal_statuses;
        into.put_errors = sent.put_errors;
        into.missed = self.missed;
        into.out_queue_full = self.out_queue_full;
        Ok(())
    }
}

impl SampleSink for Egress {
    fn record<T: Sample + serde::Serialize>(
        &mut self,
        sample: &T,
        _now_ns: u64,
    ) -> Result<(), Box<dyn Error>> {
        match T::SERVICE {
            services::ROUTE => return self.put_valid(Lane::Route, sample),
            services::MAP => return self.put_valid(Lane::Map, sample),
            _ => {}
        }
        let Some(service) = Service::of_iceoryx2_name(T::SERVICE) else {
            return Ok(());
        };
        let i = service.index();
        if !self.outbound[i] {
            // Fed from Zenoh by this bridge: not sent back.
            return Ok(());
        }
        let seq = sample.header().seq;
        // A restarted publisher starts again at 1: not a gap.
        if self.last_seq[i] != 0 && seq > self.last_seq[i] + 1 {
            self.missed += seq - self.last_seq[i] - 1;
        }
        self.last_seq[i] = seq;
        let len = encode(sample, &mut self.buf)?.len();
        let Some(tx) = &self.tx else { return Ok(()) };
        match tx.try_send(Item::Small(Lane::Sample(service), len, self.buf)) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) => self.out_queue_full += 1,
            Err(TrySendError::Disconnected(_)) => {
                return Err("the Zenoh sender thread ended".into());
            }
        }
        Ok(())
    }

    fn after_wake(&mut self, _now_ns: u64) -> Result<(), Box<dyn Error>> {
        Ok(())
    }
}

impl Egress {
    /// Queues a goal state for `<key_prefix>/goal_status` (never waits: a full queue drops it
    /// and counts it in `out_queue_full`, as any sample).
    pub fn put_goal_status(&mut self, status: &GoalStatusSample) -> Result<(), Box<dyn Error>> {
        let len = encode(status, &mut self.buf)?.len();
        let Some(tx) = &self.tx else { return Ok(()) };
        match tx.try_send(Item::Small(Lane::GoalStatus, len, self.buf)) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(_)) => {
                self.out_queue_full += 1;
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => Err("the Zenoh sender thread ended".into()),
        }
    }
}

impl Egress {
    /// Queues a route or map in a free buffer of the pool (none free: dropped and counted in
    /// `out_queue_full`).
    fn put_valid<T: Sample + serde::Serialize>(
        &mut self,
        lane: Lane,
        sample: &T,
    ) -> Result<(), Box<dyn Error>> {
        let Some(mut buffer) = self.spare.take().or_else(|| self.free.try_recv().ok()) else {
            self.out_queue_full += 1;
            return Ok(());
        };
        let len = encode_valid(sample, &mut buffer)?.len();
        let Some(tx) = &self.tx else { return Ok(()) };
        match tx.try_send(Item::Large(lane, len, buffer)) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(item)) => {
                if let Item::Large(_, _, buffer) = item {
                    self.spare = Some(buffer);
                }
                self.out_queue_full += 1;
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => Err("the Zenoh sender thread ended".into()),
        }
    }
}
