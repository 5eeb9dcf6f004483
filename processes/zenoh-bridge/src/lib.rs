//! The Zenoh bridge: puts the run's samples on Zenoh keys `<key_prefix>/<service>` (their
//! `#[repr(C)]` bytes, little-endian; docs/zenoh.md), and, for the slots configured as
//! remote (`impl = "remote"`), takes those slots' samples from the other host's bridge
//! (`<peer_prefix>/<service>`) into the run, checked first.
//!
//! - [`codec`]: the wire format.
//! - [`services`]: which services cross in which direction.
//! - [`egress`]: out, as a `runtime::SampleSink` in the sink runner.
//! - [`ingress`]: in, a thread with its own iceoryx2 node.
//! - [`session`]: the Zenoh configuration (loopback by default, no scouting).
//! - [`goal_request`], [`goals`]: goal requests from peers on `<key_prefix>/goal` (checked,
//!   and only with `accept_goals`) into the run, and its goal states out on
//!   `<key_prefix>/goal_status`.

// A node's stderr is its log file in the run directory: `eprintln!` would panic when that
// cannot be written (a full disk), so nodes write through `runtime::say!`.
#![deny(clippy::print_stderr)]

pub mod codec;
#[cfg(feature = "transport")]
pub mod egress;
pub mod goal_request;
#[cfg(feature = "transport")]
pub mod goals;
#[cfg(feature = "transport")]
pub mod ingress;
#[cfg(feature = "transport")]
pub mod node;
pub mod services;
#[cfg(feature = "transport")]
pub mod session;
pub mod settings;

pub use services::{RemoteSlot, Service};
pub use settings::{ZenohSection, ZenohSettings};

/// Why the bridge could not run.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error("[zenoh] {key} {why}")]
    Setting { key: &'static str, why: String },
    #[error("zenoh configuration {key} = {value}: {cause}")]
    Config {
        key: String,
        value: String,
        cause: String,
    },
    #[error("zenoh: {what}: {cause}")]
    Zenoh { what: String, cause: String },
    #[error("the other host's bridge ({key}) did not appear within {timeout:?}")]
    PeerTimeout {
        key: String,
        timeout: std::time::Duration,
    },
    #[error(transparent)]
    Runtime(#[from] runtime::RuntimeError),
    #[error("the ingress thread panicked")]
    Panicked,
    #[error("{0}")]
    Sink(String),
}
