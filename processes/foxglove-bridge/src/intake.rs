//! What clients publish, on the SDK's threads: each message is rate-limited, checked (topic,
//! encoding, schema, JSON, frame) and either queued as a [`GoalSample`] for the sink thread to
//! publish on the bus, or refused: counted, told to the client as a warning status, and queued
//! as a refusal for `/goal_status`. Nothing here waits: a full queue refuses the message.

use crate::counters::GoalCounters;
use crate::goal_pose::{goal_pose, GoalSchema, NotAGoal};
use foxglove::websocket::{Client, ClientChannel, Status};
use shared_types::{GoalMode, GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};
use std::sync::Mutex;
use std::time::Instant;

/// Messages a client may send at once before the rate applies.
pub const BURST: f64 = 5.0;
/// Messages per second taken after a burst (a person clicks goals a few times a minute).
pub const PER_SECOND: f64 = 2.0;
/// Goals and refusals waiting for the sink thread, which takes them every wake-up (each cycle,
/// at least every 100 ms).
const QUEUE: usize = 16;

/// What the sink thread gets.
#[derive(Debug, Clone, PartialEq)]
pub enum Intake {
    /// A goal to publish on the bus.
    Goal(GoalSample),
    /// A refused message, for `/goal_status`, with the reason in words.
    Refused(GoalStatusSample, String),
}

/// A token bucket: [`BURST`] messages at once, then [`PER_SECOND`].
#[derive(Debug)]
pub struct Rate {
    tokens: f64,
    last_s: f64,
}

impl Rate {
    pub fn new() -> Self {
        Self {
            tokens: BURST,
            last_s: 0.0,
        }
    }

    /// Whether a message arriving at `now_s` (seconds on any steady clock) is within the rate.
    pub fn take(&mut self, now_s: f64) -> bool {
        let elapsed = (now_s - self.last_s).max(0.0);
        self.last_s = now_s;
        self.tokens = (self.tokens + elapsed * PER_SECOND).min(BURST);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

impl Default for Rate {
    fn default() -> Self {
        Self::new()
    }
}

#[derive(Debug, Default)]
struct Counts {
    refused_topic: AtomicU64,
    refused_encoding: AtomicU64,
    refused_schema: AtomicU64,
    refused_malformed: AtomicU64,
    refused_frame: AtomicU64,
    refused_flood: AtomicU64,
    refused_not_accepted: AtomicU64,
}

/// The client side of goals, shared with the server's listener.
#[derive(Debug)]
pub struct GoalIntake {
    accept: bool,
    rate: Mutex<Rate>,
    /// A flood is told to the client once, not once per message.
    flooding: AtomicBool,
    epoch: Instant,
    next_id: AtomicU64,
    tx: SyncSender<Intake>,
    counts: Counts,
}

impl GoalIntake {
    /// `first_id`: the id of the first goal (ids go up by one; the node starts them from the
    /// Unix time in microseconds, so a restarted bridge never reuses one).
    pub fn new(accept: bool, first_id: u64) -> (Self, Receiver<Intake>) {
        let (tx, rx) = sync_channel(QUEUE);
        (
            Self {
                accept,
                rate: Mutex::new(Rate::new()),
                flooding: AtomicBool::new(false),
                epoch: Instant::now(),
                next_id: AtomicU64::new(first_id.max(1)),
                tx,
                counts: Counts::default(),
            },
            rx,
        )
    }

    /// The refusals counted here (the sink counts what it forwarded and sent).
    pub fn counters(&self, into: &mut GoalCounters) {
        let c = &self.counts;
        let get = |a: &AtomicU64| a.load(Ordering::Relaxed);
        into.refused_topic = get(&c.refused_topic);
        into.refused_encoding = get(&c.refused_encoding);
        into.refused_schema = get(&c.refused_schema);
        into.refused_malformed = get(&c.refused_malformed);
        into.refused_frame = get(&c.refused_frame);
        into.refused_flood = get(&c.refused_flood);
        into.refused_not_accepted = get(&c.refused_not_accepted);
    }

    /// A client advertised a channel: one it may not publish goals on is named at once.
    pub fn on_advertise(&self, client: &Client, channel: &ClientChannel) {
        if let Err(e) =
            GoalSchema::of_channel(&channel.topic, &channel.encoding, &channel.schema_name)
        {
            client.send_status(Status::warning(format!(
                "apf-nav: nothing published on {} will be taken: {e}",
                channel.topic
            )));
        }
    }

    /// One message from a client.
    pub fn on_message(&self, client: &Client, channel: &ClientChannel, payload: &[u8]) {
        let now_s = self.epoch.elapsed().as_secs_f64();
        let within = self.rate.lock().map(|mut r| r.take(now_s)).unwrap_or(false);
        if !within {
            self.counts.refused_flood.fetch_add(1, Ordering::Relaxed);
            if !self.flooding.swap(true, Ordering::Relaxed) {
                client.send_status(Status::warning(format!(
                    "apf-nav: messages refused: more than {BURST} at once or {PER_SECOND} per \
                     second"
                )));
            }
            return;
        }
        self.flooding.store(false, Ordering::Relaxed);
        if !self.accept {
            self.counts
                .refused_not_accepted
                .fetch_add(1, Ordering::Relaxed);
            self.refuse(client, GoalRefusal::NotAccepted, None, "goals are off");
            return;
        }
        let read = GoalSchema::of_channel(&channel.topic, &channel.encoding, &channel.schema_name)
            .and_then(|schema| goal_pose(schema, payload));
        let pose = match read {
            Ok(pose) => pose,
            Err(e) => {
                let counter = match &e {
                    NotAGoal::Topic(_) => &self.counts.refused_topic,
                    NotAGoal::Encoding(_) => &self.counts.refused_encoding,
                    NotAGoal::Schema(_) => &self.counts.refused_schema,
                    NotAGoal::Malformed { .. } => &self.counts.refused_malformed,
                    NotAGoal::Frame(_) => &self.counts.refused_frame,
                };
                counter.fetch_add(1, Ordering::Relaxed);
                self.refuse(client, GoalRefusal::Malformed, None, &e.to_string());
                return;
            }
        };
        let goal = GoalSample {
            id: self.next_id.fetch_add(1, Ordering::Relaxed),
            source: GoalSource::Foxglove as u32,
            mode: GoalMode::Replace as u32,
            x_m: pose.x_m,
            y_m: pose.y_m,
            heading_rad: pose.heading_rad.unwrap_or(0.0),
            has_heading: u32::from(pose.heading_rad.is_some()),
            ..GoalSample::default()
        };
        if self.tx.try_send(Intake::Goal(goal)).is_err() {
            self.counts.refused_flood.fetch_add(1, Ordering::Relaxed);
            self.refuse(
                client,
                GoalRefusal::QueueFull,
                Some(&goal),
                "the bridge's queue to the run is full",
            );
            return;
        }
        client.send_status(Status::info(format!(
            "apf-nav: goal {} at ({:.3}, {:.3}) sent to the run",
            goal.id, goal.x_m, goal.y_m
        )));
    }

    fn refuse(&self, client: &Client, refusal: GoalRefusal, goal: Option<&GoalSample>, why: &str) {
        client.send_status(Status::warning(format!("apf-nav: goal refused: {why}")));
        let status = GoalStatusSample {
            id: goal.map_or(0, |g| g.id),
            source: GoalSource::Foxglove as u32,
            state: GoalState::Refused as u32,
            refusal: refusal as u32,
            x_m: goal.map_or(0.0, |g| g.x_m),
            y_m: goal.map_or(0.0, |g| g.y_m),
            estimated_error_m: -1.0,
            ..GoalStatusSample::default()
        };
        // A full queue loses only this report; the refusal itself is counted above.
        let _ = self.tx.try_send(Intake::Refused(status, why.to_string()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rate_takes_a_burst_then_two_per_second() {
        let mut r = Rate::new();
        let taken = (0..20).filter(|_| r.take(0.0)).count();
        assert_eq!(taken, BURST as usize);
        assert!(!r.take(0.1), "0.2 of a message earned");
        assert!(r.take(0.5), "one earned by 0.5 s");
        assert!(!r.take(0.5));
        // A long pause earns a burst again, never more.
        let taken = (0..20).filter(|_| r.take(100.0)).count();
        assert_eq!(taken, BURST as usize);
        // A clock that steps back earns nothing.
        assert!(!r.take(50.0));
    }
}
