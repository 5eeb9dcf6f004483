//! What the bridge reports in its facts file (summary.json `processes.foxglove.facts`).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct BridgeCounters {
    /// The address the WebSocket server listened on (`ws://` + this).
    pub address: String,
    /// Samples read from the run's services.
    pub received: u64,
    /// Samples the bridge never read: jumps in the publishers' sequence numbers, i.e. the
    /// bridge fell behind and iceoryx2 overwrote them (the publishers never wait for it).
    pub missed: u64,
    /// Messages handed to the SDK while at least one client was subscribed to their channel.
    pub sent: u64,
    /// Messages not encoded at all because no client was subscribed to their channel.
    pub unsubscribed: u64,
    /// Client connections over the run.
    pub clients_connected: u64,
    /// Channel subscriptions made by clients over the run.
    pub subscriptions: u64,
    /// `sent` per topic.
    pub sent_by_topic: BTreeMap<String, u64>,
    /// What clients published, and what became of it.
    #[serde(default)]
    pub goals: GoalCounters,
}

/// Client messages: the goals forwarded to the run, and every message refused, by reason.
/// Nothing refused reaches the bus.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct GoalCounters {
    /// Goals published on the run's `goal` service.
    pub forwarded: u64,
    /// Messages on a client channel whose topic is not `/goal_pose`.
    pub refused_topic: u64,
    /// Messages on `/goal_pose` in an encoding other than JSON.
    pub refused_encoding: u64,
    /// Messages on `/goal_pose` with a schema other than the two taken.
    pub refused_schema: u64,
    /// Messages that are not valid JSON of their schema.
    pub refused_malformed: u64,
    /// Poses in a frame other than `world`.
    pub refused_frame: u64,
    /// Messages beyond the rate (`intake::BURST`, then `intake::PER_SECOND`), and goals the
    /// queue to the bus had no room for.
    pub refused_flood: u64,
    /// Messages that arrived while goals are off (should not happen: the server then declares
    /// no `clientPublish`, and the SDK refuses them itself, counted below).
    pub refused_not_accepted: u64,
    /// Error statuses the SDK's server sent to a client for a message it refused before the
    /// bridge saw it: an advertisement while `accept_goals` is off (no `clientPublish`), data on
    /// a channel the client never advertised, a message that is not the protocol's.
    pub refused_by_server: u64,
    /// Messages sent on `/goal_status` (the run's goal states and the bridge's refusals).
    pub statuses_sent: u64,
}

impl GoalCounters {
    /// Every client message refused, whoever refused it.
    pub fn refused(&self) -> u64 {
        self.refused_topic
            + self.refused_encoding
            + self.refused_schema
            + self.refused_malformed
            + self.refused_frame
            + self.refused_flood
            + self.refused_not_accepted
            + self.refused_by_server
    }
}
