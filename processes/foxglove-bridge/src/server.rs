//! The Foxglove SDK's WebSocket server: started on the configured address, read-only unless
//! `accept_goals` (then only `clientPublish` with the JSON encoding; never services, parameters
//! or assets), and a listener that counts clients, notes who asked for the latched `/scene` and
//! `/world`, and hands what clients publish to the [`GoalIntake`].

use crate::goal_pose::JSON_ENCODING;
use crate::intake::GoalIntake;
use crate::settings::FoxgloveSettings;
use foxglove::websocket::{Capability, ChannelView, Client, ClientChannel, ServerListener};
use foxglove::{Context, WebSocketServerHandle};
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;
use views::foxglove::SCENE_TOPIC;
use views::grid::MAP_TOPIC;

/// The topic of the scenario message (the logger's `/world`).
pub const WORLD_TOPIC: &str = "/world";

/// How long a client's subscriptions must rest before the bridge joins the run.
pub const SUBSCRIPTIONS_SETTLE: Duration = Duration::from_millis(200);

/// What the server's callbacks saw (they run on the SDK's threads).
#[derive(Debug)]
pub struct Watch {
    pub connected: AtomicU64,
    pub subscriptions: AtomicU64,
    /// A client subscribed to `/scene` or `/world`: their one-time messages are due again
    /// (the protocol has no latching; a late client would never see the obstacles).
    pub world_wanted: AtomicBool,
    /// A client subscribed to `/map`: the last map is due again (a known world's comes once,
    /// on the first cycle).
    pub map_wanted: AtomicBool,
    /// Set (and signalled) at the first subscription.
    subscribed: (Mutex<bool>, Condvar),
    /// Where client messages go.
    pub intake: GoalIntake,
}

impl Watch {
    pub fn new(intake: GoalIntake) -> Self {
        Self {
            connected: AtomicU64::new(0),
            subscriptions: AtomicU64::new(0),
            world_wanted: AtomicBool::new(false),
            map_wanted: AtomicBool::new(false),
            subscribed: (Mutex::new(false), Condvar::new()),
            intake,
        }
    }

    /// Blocks until a client subscribed to a channel and its subscriptions settled (none new
    /// for [`SUBSCRIPTIONS_SETTLE`]), or `stop()` is true (checked every 100 ms); true when a
    /// client subscribed. A client's one `subscribe` message reaches the listener as one call
    /// per channel: joining the run at the first would drop the first cycles of the others.
    pub fn wait_subscribed(&self, stop: impl Fn() -> bool) -> bool {
        let (lock, cv) = &self.subscribed;
        {
            let Ok(mut done) = lock.lock() else {
                return false;
            };
            while !*done && !stop() {
                done = match cv.wait_timeout(done, Duration::from_millis(100)) {
                    Ok((guard, _)) => guard,
                    Err(_) => return false,
                };
            }
            if !*done {
                return false;
            }
        }
        loop {
            let seen = self.subscriptions.load(Ordering::Acquire);
            std::thread::sleep(SUBSCRIPTIONS_SETTLE);
            if stop() || self.subscriptions.load(Ordering::Acquire) == seen {
                return !stop();
            }
        }
    }
}

impl ServerListener for Watch {
    fn on_client_connect(&self) {
        self.connected.fetch_add(1, Ordering::Relaxed);
    }

    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        self.subscriptions.fetch_add(1, Ordering::AcqRel);
        let (lock, cv) = &self.subscribed;
        if let Ok(mut done) = lock.lock() {
            *done = true;
            cv.notify_all();
        }
        if matches!(channel.topic(), SCENE_TOPIC | WORLD_TOPIC) {
            self.world_wanted.store(true, Ordering::Release);
        }
        if channel.topic() == MAP_TOPIC {
            self.map_wanted.store(true, Ordering::Release);
        }
    }

    fn on_client_advertise(&self, client: Client, channel: &ClientChannel) {
        self.intake.on_advertise(&client, channel);
    }

    fn on_message_data(&self, client: Client, channel: &ClientChannel, payload: &[u8]) {
        self.intake.on_message(&client, channel, payload);
    }
}

pub struct Live {
    pub handle: WebSocketServerHandle,
    pub address: SocketAddr,
    pub watch: Arc<Watch>,
}

/// Starts the server on `settings.bind` (checked first) for the channels of `ctx`; client
/// messages go to `intake`.
pub fn start(
    ctx: &Arc<Context>,
    settings: &FoxgloveSettings,
    intake: GoalIntake,
) -> Result<Live, crate::node::BridgeError> {
    settings.check()?;
    let watch = Arc::new(Watch::new(intake));
    let bind = settings.bind;
    let mut server = ctx.websocket_server();
    if settings.accept_goals {
        server = server
            .capabilities([Capability::ClientPublish])
            .supported_encodings([JSON_ENCODING]);
    }
    let handle = server
        .name("apf-nav")
        .bind(bind.ip().to_string(), bind.port())
        .message_backlog_size(settings.message_backlog)
        .listener(watch.clone())
        .start_blocking()
        .map_err(|source| crate::node::BridgeError::Listen { bind, source })?;
    let address = SocketAddr::new(bind.ip(), handle.port());
    Ok(Live {
        handle,
        address,
        watch,
    })
}
