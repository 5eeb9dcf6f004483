//! The bridge as a `runtime::SampleSink`: each sample goes, as the logger's JSON, to its
//! service's channel, and its Foxglove messages (`views::derived`) to theirs. A channel no
//! client subscribed to costs a counter increment: nothing is encoded for it. After each
//! wake-up it publishes the goals clients sent on the run's `goal` service, and puts every goal
//! state of the run (`goal_status`) and the bridge's own refusals on `/goal_status`.

use crate::counters::{BridgeCounters, GoalCounters};
use crate::intake::Intake;
use crate::server::Watch;
use foxglove::{PartialMetadata, RawChannel};
use runtime::{Input, Output, SampleSink};
use serde::Serialize;
use shared_types::{GoalSample, GoalStatusSample, Sample};
use std::any::Any;
use std::error::Error;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::Receiver;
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
    pub goals: GoalLane,
    /// The last `/map` grid, sent again to a client that subscribes later.
    pub last_map: Option<serde_json::Value>,
}

/// Goals in and goal states out.
pub struct GoalLane {
    /// `/goal_status`.
    pub status_out: Out,
    /// The run's goal states.
    pub status_in: Input<GoalStatusSample>,
    /// What clients sent, checked (see `intake`).
    pub intake: Receiver<Intake>,
    /// The run's `goal` service; opened only when the bridge takes goals.
    pub goal_out: Option<Output<GoalSample>>,
    pub forwarded: u64,
    /// The last cycle seen (a goal is stamped with it).
    pub cycle: u64,
    /// Error statuses the SDK sent to clients (`sdk_refusals`), if counted.
    pub sdk_refusals: Option<Arc<AtomicU64>>,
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

    /// The last map on `/map`, for clients that subscribed since it came (nothing before the
    /// first).
    fn send_last_map(&mut self, unix_ns: u64) -> Result<(), String> {
        let Some(map) = &self.last_map else {
            return Ok(());
        };
        let at = View::ALL
            .iter()
            .position(|v| *v == View::Map)
            .ok_or("no /map view")?;
        send(
            &mut self.views[at],
            &mut self.buf,
            &mut self.unsubscribed,
            unix_ns,
            map,
        )
    }

    pub fn counters(&self, address: String) -> BridgeCounters {
        let outs = self
            .services
            .iter()
            .map(|s| &s.out)
            .chain(&self.views)
            .chain([&self.world, &self.goals.status_out]);
        BridgeCounters {
            address,
            received: self.received,
            missed: self.missed,
            sent: outs.clone().map(|o| o.sent).sum(),
            unsubscribed: self.unsubscribed,
            clients_connected: self.watch.connected.load(Ordering::Relaxed),
            subscriptions: self.watch.subscriptions.load(Ordering::Relaxed),
            sent_by_topic: outs.map(|o| (o.topic.to_string(), o.sent)).collect(),
            goals: self.goal_counters(),
        }
    }

    fn goal_counters(&self) -> GoalCounters {
        let mut c = GoalCounters::default();
        self.watch.intake.counters(&mut c);
        c.forwarded = self.goals.forwarded;
        c.statuses_sent = self.goals.status_out.sent;
        c.refused_by_server = self
            .goals
            .sdk_refusals
            .as_ref()
            .map_or(0, |n| n.load(Ordering::Relaxed));
        c
    }

    /// Publishes the goals clients sent, and sends the run's goal states and the refusals.
    fn pass_goals(&mut self, unix_ns: u64) -> Result<(), Box<dyn Error>> {
        let Self {
            goals,
            buf,
            unsubscribed,
            ..
        } = self;
        goals.status_in.clear_events();
        while let Some(status) = goals.status_in.try_take()? {
            let message = views::goal::goal_status_message(&status, None);
            send(&mut goals.status_out, buf, unsubscribed, unix_ns, &message)?;
        }
        while let Ok(item) = goals.intake.try_recv() {
            match item {
                Intake::Goal(mut goal) => {
                    // Queued only when the bridge takes goals, which opened the output.
                    if let Some(out) = &mut goals.goal_out {
                        goal.header.cycle = goals.cycle;
                        out.publish(goal)?;
                        goals.forwarded += 1;
                    }
                }
                Intake::Refused(mut status, reason) => {
                    status.header.cycle = goals.cycle;
                    let message = views::goal::goal_status_message(&status, Some(&reason));
                    send(&mut goals.status_out, buf, unsubscribed, unix_ns, &message)?;
                }
            }
        }
        Ok(())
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
            last_map,
            ..
        } = self;
        let service = services
            .iter_mut()
            .find(|s| s.out.topic == T::SERVICE)
            .ok_or_else(|| format!("no channel for service {}", T::SERVICE))?;
        let seq = sample.header().seq;
        self.goals.cycle = self.goals.cycle.max(sample.header().cycle);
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
            if view == View::Map {
                *last_map = Some(message.clone());
            }
            send(&mut views[at], buf, unsubscribed, unix_ns, message)
        })?;
        Ok(())
    }

    fn after_wake(&mut self, now_ns: u64) -> Result<(), Box<dyn Error>> {
        if self.watch.world_wanted.swap(false, Ordering::AcqRel) {
            self.send_world(self.unix_ns(now_ns))?;
        }
        if self.watch.map_wanted.swap(false, Ordering::AcqRel) {
            self.send_last_map(self.unix_ns(now_ns))?;
        }
        self.pass_goals(self.unix_ns(now_ns))
    }
}
