//! Goals over Zenoh: requests from `<key_prefix>/goal` into the run's `goal` service, and every
//! goal state of the run (`goal_status`) out on `<key_prefix>/goal_status`, with the bridge's
//! own refusals. Zenoh's callback only checks the schema and queues the bytes (bounded); the
//! sink thread checks each request (`goal_request`) and publishes it after its wake-up, so
//! nothing here touches the cycle's path.

use crate::egress::Egress;
use crate::goal_request::{check_goal, wrong_schema, Refusal, Refused};
use crate::services::{goal_key, octet_stream, GOAL_SCHEMA};
use crate::BridgeError;
use runtime::{Bus, GoalCounts, Input, Output};
use shared_types::{GoalSample, GoalStatusSample};
use std::error::Error;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, TrySendError};
use std::sync::Arc;
use zenoh::pubsub::Subscriber;
use zenoh::Wait;

/// Requests waiting for the sink thread (taken every wake-up: each cycle, at least every
/// 100 ms).
const QUEUE: usize = 16;
/// Refusals printed to the log (the counters have them all).
const LOGGED_REFUSALS: u64 = 5;

/// A payload with the goal schema, or `None` for one with another schema.
type Item = Option<Vec<u8>>;

pub struct GoalIntake {
    _subscriber: Subscriber<()>,
    rx: Receiver<Item>,
    in_queue_full: Arc<AtomicU64>,
    accept: bool,
    /// Opened only when the bridge takes goals: off, it is no publisher of goals at all.
    goal_out: Option<Output<GoalSample>>,
    status_in: Input<GoalStatusSample>,
    counts: GoalCounts,
    logged: u64,
}

impl GoalIntake {
    /// Subscribes to `<prefix>/goal` and opens the run's goal services.
    pub fn declare(
        session: &zenoh::Session,
        bus: &Bus,
        prefix: &str,
        accept: bool,
    ) -> Result<Self, BridgeError> {
        let (tx, rx) = sync_channel::<Item>(QUEUE);
        let in_queue_full = Arc::new(AtomicU64::new(0));
        let full = Arc::clone(&in_queue_full);
        let key = goal_key(prefix);
        let encoding = octet_stream(GOAL_SCHEMA);
        let subscriber = session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                let item = (*sample.encoding() == encoding)
                    .then(|| sample.payload().to_bytes().into_owned());
                if let Err(TrySendError::Full(_)) = tx.try_send(item) {
                    full.fetch_add(1, Ordering::Relaxed);
                }
            })
            .wait()
            .map_err(|e| BridgeError::Zenoh {
                what: format!("subscribing to {key}"),
                cause: e.to_string(),
            })?;
        Ok(Self {
            _subscriber: subscriber,
            rx,
            in_queue_full,
            accept,
            goal_out: if accept { Some(bus.output()?) } else { None },
            status_in: bus.input(64)?,
            counts: GoalCounts::default(),
            logged: 0,
        })
    }

    /// Puts the run's new goal states on Zenoh, then takes the queued requests: each is
    /// published into the run, or refused, counted and answered. `cycle` stamps both.
    pub fn pass(&mut self, egress: &mut Egress, cycle: u64) -> Result<(), Box<dyn Error>> {
        self.status_in.clear_events();
        while let Some(status) = self.status_in.try_take()? {
            egress.put_goal_status(&status)?;
        }
        while let Ok(item) = self.rx.try_recv() {
            let checked = match &item {
                Some(bytes) => check_goal(bytes, self.accept),
                None => Err(wrong_schema()),
            };
            match (checked, &mut self.goal_out) {
                (Ok(mut goal), Some(out)) => {
                    goal.header.cycle = cycle;
                    out.publish(goal)?;
                    self.counts.received += 1;
                }
                // Checked goals come only when goals are taken, which opened the output.
                (Ok(_), None) => self.counts.refused_not_accepted += 1,
                (Err(refused), _) => {
                    let Refusal { why, .. } = refused;
                    let mut status = refused.status();
                    match why {
                        Refused::Format => self.counts.refused_format += 1,
                        Refused::NotAccepted => self.counts.refused_not_accepted += 1,
                        Refused::Invalid => self.counts.refused_invalid += 1,
                    }
                    if self.logged < LOGGED_REFUSALS {
                        self.logged += 1;
                        runtime::say!(
                            "zenoh-bridge: goal {} from Zenoh refused: {:?} (refusal code {})",
                            status.id,
                            why,
                            status.refusal
                        );
                    }
                    status.header.cycle = cycle;
                    egress.put_goal_status(&status)?;
                }
            }
        }
        Ok(())
    }

    /// The counters (the sender thread's `statuses_published` is filled by [`Egress::finish`]).
    pub fn counts(&self, into: &mut GoalCounts) {
        let statuses_published = into.statuses_published;
        *into = GoalCounts {
            in_queue_full: self.in_queue_full.load(Ordering::Relaxed),
            statuses_published,
            ..self.counts
        };
    }
}
