//! In: a remote slot's samples from Zenoh into the run. Zenoh's callbacks only check the
//! schema and queue the bytes (bounded: a full queue drops and counts); one thread, with its
//! own iceoryx2 node, decodes each sample, checks it with the sample's own `check()` and
//! publishes it (waking the readers). Anything that fails is counted and dropped. Only the
//! services of the slots configured as remote are subscribed to: a peer can publish nothing
//! else into the run.

use crate::codec::{decode, CodecError};
use crate::egress::count;
use crate::services::{RemoteSlot, Service};
use crate::BridgeError;
use runtime::{Bus, Output, ServiceCounts, Termination};
use shared_types::{CycleReport, PoseEstimate, Sample, SampleError, SetpointSample, Telemetry};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use zenoh::pubsub::Subscriber;
use zenoh::Wait;

/// Samples waiting between Zenoh's callback and the publishing thread.
const QUEUE: usize = 64;
/// Refusals printed to the log (the counters have them all).
const LOGGED_REFUSALS: u64 = 5;

#[derive(Default)]
struct CallbackCounts {
    refused_format: AtomicU64,
    in_queue_full: AtomicU64,
}

/// What the publishing thread counted.
#[derive(Debug, Default, Clone, Copy)]
pub struct InCounts {
    pub received: ServiceCounts,
    pub refused_invalid: u64,
    pub refused_format: u64,
    pub in_queue_full: u64,
}

/// The subscribers (declared at once) and the queue they fill.
pub struct Ingress {
    _subscribers: Vec<Subscriber<()>>,
    rx: Receiver<(Service, Vec<u8>)>,
    counts: Arc<CallbackCounts>,
}

impl Ingress {
    /// Subscribes to `<peer_prefix>/<service>` of every service a remote slot produces.
    pub fn declare(
        session: &zenoh::Session,
        peer_prefix: &str,
        remote: &[RemoteSlot],
    ) -> Result<Self, BridgeError> {
        let (tx, rx) = sync_channel(QUEUE);
        let counts = Arc::new(CallbackCounts::default());
        let mut subscribers = Vec::new();
        for s in Service::ALL.into_iter().filter(|s| s.is_inbound(remote)) {
            let key = s.key(peer_prefix);
            let (tx, counts) = (tx.clone(), Arc::clone(&counts));
            let encoding = s.encoding();
            let sub = session
                .declare_subscriber(key.clone())
                .callback(move |sample| {
                    if *sample.encoding() != encoding {
                        counts.refused_format.fetch_add(1, Ordering::Relaxed);
                        return;
                    }
                    let bytes = sample.payload().to_bytes().into_owned();
                    if let Err(TrySendError::Full(_)) = tx.try_send((s, bytes)) {
                        counts.in_queue_full.fetch_add(1, Ordering::Relaxed);
                    }
                })
                .wait()
                .map_err(|e| BridgeError::Zenoh {
                    what: format!("subscribing to {key}"),
                    cause: e.to_string(),
                })?;
            subscribers.push(sub);
        }
        Ok(Self {
            _subscribers: subscribers,
            rx,
            counts,
        })
    }

    /// Starts the thread that publishes into the run (its outputs are opened first: the
    /// launcher sees them as the bridge's readiness). It ends on `termination`.
    pub fn spawn(
        self,
        namespace: String,
        remote: Vec<RemoteSlot>,
        termination: Termination,
    ) -> JoinHandle<Result<InCounts, BridgeError>> {
        std::thread::spawn(move || {
            let result = self.serve(&namespace, &remote, &termination);
            // A failed thread ends the bridge (the launcher then sees it exit).
            termination.request();
            result
        })
    }

    fn serve(
        &self,
        namespace: &str,
        remote: &[RemoteSlot],
        termination: &Termination,
    ) -> Result<InCounts, BridgeError> {
        let bus = Bus::open(namespace, "zenoh-bridge-in")?;
        let mut outs = Outputs::open(&bus, remote)?;
        let mut c = InCounts::default();
        let mut logged = 0;
        while !termination.requested() {
            let (s, bytes) = match self.rx.recv_timeout(Duration::from_millis(100)) {
                Ok(item) => item,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => break,
            };
            match outs.forward(s, &bytes) {
                Ok(()) => *count(&mut c.received, s) += 1,
                Err(refusal) => {
                    match refusal {
                        Refusal::Format(_) => c.refused_format += 1,
                        Refusal::Invalid(_) => c.refused_invalid += 1,
                        Refusal::Publish(e) => return Err(e),
                    }
                    if logged < LOGGED_REFUSALS {
                        logged += 1;
                        runtime::say!(
                            "zenoh-bridge: {} from Zenoh dropped: {refusal}",
                            s.key_suffix()
                        );
                    }
                }
            }
        }
        c.refused_format += self.counts.refused_format.load(Ordering::Relaxed);
        c.in_queue_full = self.counts.in_queue_full.load(Ordering::Relaxed);
        Ok(c)
    }
}

/// Why a sample from Zenoh did not enter the run.
#[derive(Debug, thiserror::Error)]
enum Refusal {
    #[error("{0}")]
    Format(#[from] CodecError),
    #[error("{0}")]
    Invalid(#[from] SampleError),
    #[error("{0}")]
    Publish(BridgeError),
}

/// The outputs of the inbound services.
struct Outputs {
    telemetry: Option<Output<Telemetry>>,
    pose: Option<Output<PoseEstimate>>,
    setpoint: Option<Output<SetpointSample>>,
    cycle_report: Option<Output<CycleReport>>,
}

fn open<T: Sample>(
    bus: &Bus,
    s: Service,
    remote: &[RemoteSlot],
) -> Result<Option<Output<T>>, BridgeError> {
    Ok(if s.is_inbound(remote) {
        Some(bus.output()?)
    } else {
        None
    })
}

fn publish<T: Sample + serde::de::DeserializeOwned>(
    out: &mut Option<Output<T>>,
    bytes: &[u8],
    check: impl Fn(&T) -> Result<(), SampleError>,
) -> Result<(), Refusal> {
    let sample: T = decode(bytes)?;
    check(&sample)?;
    if let Some(out) = out {
        out.publish(sample)
            .map_err(|e| Refusal::Publish(BridgeError::from(e)))?;
    }
    Ok(())
}

impl Outputs {
    fn open(bus: &Bus, remote: &[RemoteSlot]) -> Result<Self, BridgeError> {
        Ok(Self {
            telemetry: open(bus, Service::Telemetry, remote)?,
            pose: open(bus, Service::Pose, remote)?,
            setpoint: open(bus, Service::Setpoint, remote)?,
            cycle_report: open(bus, Service::CycleReport, remote)?,
        })
    }

    fn forward(&mut self, s: Service, bytes: &[u8]) -> Result<(), Refusal> {
        match s {
            Service::Telemetry => publish(&mut self.telemetry, bytes, Telemetry::check),
            Service::Pose => publish(&mut self.pose, bytes, PoseEstimate::check),
            Service::Setpoint => publish(&mut self.setpoint, bytes, SetpointSample::check),
            // A cycle report is stamps and counters: any bit pattern is a valid one.
            Service::CycleReport => publish(&mut self.cycle_report, bytes, |_| Ok(())),
            // Never subscribed to (the launcher's commands never come from another host).
            Service::Command => Ok(()),
        }
    }
}
