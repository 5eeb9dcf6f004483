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
}
