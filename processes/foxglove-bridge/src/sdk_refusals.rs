//! The SDK's server refuses some client messages itself, before the bridge's listener sees
//! them: an advertisement while the bridge declares no `clientPublish` (goals off), data on a
//! channel the client never advertised, a message that is not the protocol's. It tells the
//! client with an error status and reports nothing to the listener; its only trace is its own
//! `tracing` log ("Sending error to client ..."). This subscriber counts those events and
//! ignores every other, so each refused client message is counted whoever refused it.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use tracing::field::{Field, Visit};
use tracing::subscriber::Interest;
use tracing::{span, Event, Level, Metadata, Subscriber};

/// The SDK module that handles a client's messages.
const CLIENT_TARGET: &str = "foxglove::websocket::connected_client";
/// How that module's log line of an error status to a client starts.
const ERROR_STATUS: &str = "Sending error to client";

/// Counts the error statuses the SDK sends to clients.
pub struct SdkRefusals {
    count: Arc<AtomicU64>,
}

impl SdkRefusals {
    /// Installs the counter as the process's `tracing` subscriber; the count it keeps. `None`
    /// when another subscriber was installed first (then nothing is counted).
    pub fn install() -> Option<Arc<AtomicU64>> {
        let count = Arc::new(AtomicU64::new(0));
        let subscriber = Self {
            count: Arc::clone(&count),
        };
        tracing::subscriber::set_global_default(subscriber)
            .ok()
            .map(|()| count)
    }

    fn wanted(metadata: &Metadata<'_>) -> bool {
        metadata.is_event()
            && metadata.target() == CLIENT_TARGET
            && *metadata.level() == Level::DEBUG
    }
}

/// The event's message, formatted only for the few events [`SdkRefusals::wanted`] lets in.
#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

impl Subscriber for SdkRefusals {
    fn register_callsite(&self, metadata: &'static Metadata<'static>) -> Interest {
        if Self::wanted(metadata) {
            Interest::always()
        } else {
            Interest::never()
        }
    }

    fn enabled(&self, metadata: &Metadata<'_>) -> bool {
        Self::wanted(metadata)
    }

    fn new_span(&self, _: &span::Attributes<'_>) -> span::Id {
        span::Id::from_u64(1)
    }

    fn record(&self, _: &span::Id, _: &span::Record<'_>) {}

    fn record_follows_from(&self, _: &span::Id, _: &span::Id) {}

    fn event(&self, event: &Event<'_>) {
        let mut message = Message::default();
        event.record(&mut message);
        if message.0.starts_with(ERROR_STATUS) {
            self.count.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn enter(&self, _: &span::Id) {}

    fn exit(&self, _: &span::Id) {}
}
