//! The bridge as a `runtime::SampleSink`: each sample goes, as the logger's JSON, to its
//! service's channel, and its Foxglove messages (`views::derived`) to theirs. A channel no
//! client subscribed to costs a counter increment: nothing is encoded for it.

use crate::counters::BridgeCounters;
use crate::server::Watch;
use foxglove::{PartialMetadata, RawChannel};
use runtime::SampleSink;
use serde::Serialize;
use shared_types::Sample;
use std::any::Any;
use std::error::Error;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use views::derived::{Derived, View};

/// One channel of the server.
pub struct Out {
    pub topic: &'static str,
    pub channel: Arc<RawChannel>,
    pub sent: u64,
}

/// One service read from the bus and its channel.
pub struct ServiceOut {
    pub out: Out,
    last_seq: Option<u64>,
}

impl ServiceOut {
    pub fn new(out: Out) -> Self {
        Self {
            out,
            last_seq: None,
        }
    }
}

pub struct BridgeSink {
    /// Topic = service name, in the order of `shared_types::services::ALL`.
    pub services: Vec<ServiceOut>,
    /// In the order of `View::ALL`.
    pub views: Vec<Out>,
    pub world: Out,
    pub scenario: scenario::Scenario,
    pub derived: Derived,
    /// Unix-epoch time minus CLOCK_MONOTONIC time, ns (as in run.mcap).
    pub unix_offset_ns: i128,
    pub watch: Arc<Watch>,
    /// Reused for every encoded message.
    pub buf: Vec<u8>,
    pub received: u64,
    pub missed: u64,
    pub unsubscribed: u64,
}

/// Encodes `message` into `buf` and logs it on `out` if anyone listens; counts either way.
fn send(
    out: &mut Out,
    buf: &mut Vec<u8>,
    unsubscribed: &mut u64,
    unix_ns: u64,
    message: &impl Serialize,
) -> Result<(), String> {
    if !out.channel.has_sinks() {
        *unsubscribed += 1;
        return Ok(());
    }
    buf.clear();
    serde_json::to_writer(&mut *buf, message)
        .map_err(|e| format!("encoding a {} message: {e}", out.topic))?;
    // Never blocks: the SDK puts the message in each subscribed client's bounded queue.
    out.channel
        .log_with_meta(buf, PartialMetadata::with_log_time(unix_ns));
    out.sent += 1;
    Ok(())
}

impl BridgeSink {
    pub fn unix_ns(&self, monotonic_ns: u64) -> u64 {
        (monotonic_ns as i128 + self.unix_offset_ns).clamp(0, u64::MAX as i128) as u64
    }

    /// The scenario on `/world` and `/scene` (with the trail so far), for clients that
    /// subscribed since they were last sent.
    fn send_world(&mut self, unix_ns: u64) -> Result<(), String> {
        let world = views::schema::world_message(&self.scenario);
        send(
            &mut self.world,
            &mut self.buf,
            &mut self.unsubscribed,
            unix_ns,
            &world,
        )?;
        let scene_at = View::ALL
            .iter()
            .position(|v| *v == View::Scene)
            .ok_or("no /scene view")?;
        let scene = views::foxglove::scene_update(unix_ns, &self.scenario);
        let trail = self.derived.trail_message(unix_ns);
        let out = &mut self.views[scene_at];
        send(out, &mut self.buf, &mut self.unsubscribed, unix_ns, &scene)?;
        send(out, &mut self.buf, &mut self.unsubscribed, unix_ns, &trail)
    }

    pub fn counters(&self, address: String) -> BridgeCounters {
        let outs = self
            .services
            .iter()
            .map(|s| &s.out)
            .chain(&self.views)
            .chain(std::iter::once(&self.world));
        BridgeCounters {
            address,
            received: self.received,
            missed: self.missed,
            sent: outs.clone().map(|o| o.sent).sum(),
            unsubscribed: self.unsubscribed,
            clients_connected: self.watch.connected.load(Ordering::Relaxed),
            subscriptions: self.watch.subscriptions.load(Ordering::Relaxed),
            sent_by_topic: outs.map(|o| (o.topic.to_string(), o.sent)).collect(),
        }
    }
}

impl SampleSink for BridgeSink {
    fn record<T: Sample + Serialize>(
        &mut self,
        sample: &T,
        now_ns: u64,
    ) -> Result<(), Box<dyn Error>> {
        let unix_ns = self.unix_ns(now_ns);
        // The derived messages carry the time of their cycle's data in their own timestamps, not
        // of their receipt. The frames go out with their send time: back-dated frame times made
        // the SDK's server lose messages (a client missed /tf frames in 3 of 9 runs of the
        // live-client test; with send times, in 0 of 6).
        let data_unix_ns = self.unix_ns(views::derived::data_time_ns(sample as &dyn Any, now_ns));
        let Self {
            services,
            views,
            derived,
            buf,
            unsubscribed,
            received,
            missed,
            ..
        } = self;
        let service = services
            .iter_mut()
            .find(|s| s.out.topic == T::SERVICE)
            .ok_or_else(|| format!("no channel for service {}", T::SERVICE))?;
        let seq = sample.header().seq;
        *received += 1;
        if let Some(last) = service.last_seq {
            // A lower number is a restarted publisher, not a loss.
            *missed += seq.saturating_sub(last).saturating_sub(1);
        }
        service.last_seq = Some(seq);
        send(&mut service.out, buf, unsubscribed, unix_ns, sample)?;
        derived.on_sample(sample as &dyn Any, data_unix_ns, &mut |view, message| {
            let at = View::ALL
                .iter()
                .position(|v| *v == view)
                .ok_or_else(|| format!("no channel for {}", view.topic()))?;
            send(&mut views[at], buf, unsubscribed, unix_ns, message)
        })?;
        Ok(())
    }

    fn after_wake(&mut self, now_ns: u64) -> Result<(), Box<dyn Error>> {
        if self.watch.world_wanted.swap(false, Ordering::AcqRel) {
            self.send_world(self.unix_ns(now_ns))?;
        }
        Ok(())
    }
}
