//! The bridge's settings: the `[foxglove]` table of launch.toml, beside the slot keys.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};

/// The Foxglove app's usual address for a local live connection.
pub const DEFAULT_BIND: SocketAddr = SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), 8765);
/// The SDK's own default per-client queue length (messages).
pub const DEFAULT_MESSAGE_BACKLOG: usize = 1024;

#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FoxgloveSettings {
    /// The address the WebSocket server listens on; port 0 takes any free port (the bound
    /// address is written to the run directory, see `node::ADDRESS_FILE`).
    pub bind: SocketAddr,
    /// Listening on an address other than loopback lets anyone who can reach it watch the
    /// run: refused unless set to true.
    pub allow_remote: bool,
    /// Messages queued per client; when a slow client's queue is full the oldest is dropped.
    pub message_backlog: usize,
    /// Hold the run until a client has subscribed and its subscriptions settled (none new for
    /// 200 ms): the bridge joins the bus (and the launcher starts the link) only then, so the
    /// viewer sees the run from its first cycle on every channel it asked for. The launcher gives a starting process 20 s.
    pub wait_for_client: bool,
    /// Run every thread of the bridge under SCHED_IDLE (unless the slot sets a `priority`):
    /// it gets a CPU only when the pipeline does not want it, so a sample waking the bridge
    /// never delays the link, odometry or planner on the same core (docs/live-view.md has the
    /// measurement).
    pub sched_idle: bool,
    /// Take goals from clients: declare the `clientPublish` capability (JSON) and forward each
    /// valid `/goal_pose` message to the run's `goal` service. Off, the server stays read-only
    /// (the launcher's `--goals` turns it on).
    pub accept_goals: bool,
}

impl Default for FoxgloveSettings {
    fn default() -> Self {
        Self {
            bind: DEFAULT_BIND,
            allow_remote: false,
            message_backlog: DEFAULT_MESSAGE_BACKLOG,
            wait_for_client: false,
            sched_idle: true,
            accept_goals: false,
        }
    }
}

/// Settings the bridge refuses.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SettingsError {
    #[error(
        "`foxglove.bind` is {0}, not a loopback address: anyone who reaches it could watch \
         the run; set `foxglove.allow_remote = true` to allow it"
    )]
    RemoteNotAllowed(SocketAddr),
    #[error("`foxglove.message_backlog` is 0: each client needs room for at least one message")]
    NoBacklog,
}

impl FoxgloveSettings {
    /// Why these settings cannot be used, if they cannot.
    pub fn check(&self) -> Result<(), SettingsError> {
        if !self.bind.ip().is_loopback() && !self.allow_remote {
            return Err(SettingsError::RemoteNotAllowed(self.bind));
        }
        if self.message_backlog == 0 {
            return Err(SettingsError::NoBacklog);
        }
        Ok(())
    }
}

/// Where the bridge's settings are in the launch file.
pub struct FoxgloveSection;

impl runtime::Section for FoxgloveSection {
    type Settings = FoxgloveSettings;
    const NAME: &'static str = "foxglove";
    const IN_SLOT: bool = true;
    fn problem(settings: &FoxgloveSettings) -> Option<String> {
        settings.check().err().map(|e| e.to_string())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<FoxgloveSettings, toml::de::Error> {
        toml::from_str(text)
    }

    #[test]
    fn defaults_listen_on_loopback_8765() {
        let s = parse("").expect("parses");
        assert_eq!(s.bind.to_string(), "127.0.0.1:8765");
        assert!(!s.allow_remote);
        assert!(!s.accept_goals, "read-only unless asked");
        s.check().expect("the defaults are usable");
    }

    #[test]
    fn a_remote_bind_needs_allow_remote() {
        let s = parse("bind = \"0.0.0.0:8765\"").expect("parses");
        let e = s.check().expect_err("refused");
        assert!(e.to_string().contains("allow_remote"), "{e}");
        let s = parse("bind = \"0.0.0.0:8765\"\nallow_remote = true").expect("parses");
        s.check().expect("allowed explicitly");
        // IPv6 loopback is loopback.
        parse("bind = \"[::1]:0\"")
            .expect("parses")
            .check()
            .expect("loopback");
    }

    #[test]
    fn bad_values_are_refused() {
        assert!(parse("bind = \"localhost\"").is_err());
        assert!(parse("bind_port = 1").is_err());
        let s = parse("message_backlog = 0").expect("parses");
        assert_eq!(s.check(), Err(SettingsError::NoBacklog));
    }
}
