//! Out: the run's samples onto Zenoh, from the runtime's sink runner. A put never waits: the
//! publishers drop under congestion (`CongestionControl::Drop`) and are express (not batched),
//! and the bridge is only one more iceoryx2 subscriber, so a slow network or a slow bridge
//! loses the bridge samples (counted), never a cycle.

use crate::codec::{encode, MAX_WIRE_BYTES};
use crate::services::{RemoteSlot, Service};
use crate::BridgeError;
use runtime::{BridgeCounters, SampleSink, ServiceCounts};
use shared_types::Sample;
use std::error::Error;
use zenoh::pubsub::Publisher;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::Wait;

/// One publisher per outbound service; `None` where the service comes from Zenoh.
pub struct Egress {
    publishers: [Option<Publisher<'static>>; 5],
    last_seq: [u64; 5],
    buf: [u8; MAX_WIRE_BYTES],
    pub published: ServiceCounts,
    pub missed: u64,
    pub put_errors: u64,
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

impl Egress {
    /// Declares `<prefix>/<service>` for every service whose producer runs on this host.
    pub fn declare(
        session: &zenoh::Session,
        prefix: &str,
        remote: &[RemoteSlot],
    ) -> Result<Self, BridgeError> {
        let mut publishers: [Option<Publisher<'static>>; 5] = Default::default();
        for s in Service::ALL.into_iter().filter(|s| !s.is_inbound(remote)) {
            let key = s.key(prefix);
            let p = session
                .declare_publisher(key.clone())
                .encoding(s.encoding())
                .congestion_control(CongestionControl::Drop)
                .priority(Priority::InteractiveHigh)
                .express(true)
                .wait()
                .map_err(|e| BridgeError::Zenoh {
                    what: format!("declaring the publisher {key}"),
                    cause: e.to_string(),
                })?;
            publishers[s.index()] = Some(p);
        }
        Ok(Self {
            publishers,
            last_seq: [0; 5],
            buf: [0; MAX_WIRE_BYTES],
            published: ServiceCounts::default(),
            missed: 0,
            put_errors: 0,
        })
    }

    pub fn counters(&self, into: &mut BridgeCounters) {
        into.published = self.published;
        into.missed = self.missed;
        into.put_errors = self.put_errors;
    }
}

impl SampleSink for Egress {
    fn record<T: Sample + serde::Serialize>(
        &mut self,
        sample: &T,
        _now_ns: u64,
    ) -> Result<(), Box<dyn Error>> {
        let Some(service) = Service::of_iceoryx2_name(T::SERVICE) else {
            return Ok(());
        };
        let i = service.index();
        let Some(publisher) = &self.publishers[i] else {
            // Fed from Zenoh by this bridge: not sent back.
            return Ok(());
        };
        let seq = sample.header().seq;
        // A restarted publisher starts again at 1: not a gap.
        if self.last_seq[i] != 0 && seq > self.last_seq[i] + 1 {
            self.missed += seq - self.last_seq[i] - 1;
        }
        self.last_seq[i] = seq;
        let bytes = encode(sample, &mut self.buf)?;
        match publisher.put(bytes).wait() {
            Ok(()) => *count(&mut self.published, service) += 1,
            Err(_) => self.put_errors += 1,
        }
        Ok(())
    }

    fn after_wake(&mut self, _now_ns: u64) -> Result<(), Box<dyn Error>> {
        Ok(())
    }
}
