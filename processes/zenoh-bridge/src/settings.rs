//! The bridge's settings: the `[zenoh]` table of launch.toml, beside the slot keys.

use std::net::IpAddr;
use std::time::Duration;

/// Where this host's bridge listens by default: loopback only.
pub const DEFAULT_LISTEN: &str = "tcp/127.0.0.1:7447";

/// The longest wait for the other host's bridge: long enough to start a launcher by hand on
/// the other machine; the run's `max_duration` bounds it as well.
pub const MAX_PEER_TIMEOUT: Duration = Duration::from_secs(600);

#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSettings {
    /// This host's samples go out on `<key_prefix>/<service>` (`apfnav/robot/telemetry`).
    pub key_prefix: String,
    /// The other host's bridge publishes on `<peer_prefix>/<service>`: what a remote slot's
    /// samples are taken from (and nothing else is).
    pub peer_prefix: String,
    /// Zenoh endpoints to listen on (`tcp/HOST:PORT`).
    pub listen: Vec<String>,
    /// Zenoh endpoints to connect to (the other host's `listen`).
    pub connect: Vec<String>,
    /// Allow an endpoint that is not a loopback address (a security choice: any host that
    /// reaches it may read the run, and publish into the slots configured as remote).
    pub allow_remote: bool,
    /// With a remote slot: how long to wait at start for the other host's bridge.
    #[serde(with = "humantime_serde")]
    pub peer_timeout: Duration,
    /// Take goals from Zenoh peers on `<key_prefix>/goal` into the run's `goal` service. Off, a
    /// goal published there is refused (answered on `<key_prefix>/goal_status`) and counted,
    /// and nothing enters the run (the launcher's `--goals` turns it on).
    pub accept_goals: bool,
}

impl Default for ZenohSettings {
    fn default() -> Self {
        Self {
            key_prefix: "apfnav/robot".into(),
            peer_prefix: "apfnav/remote".into(),
            listen: vec![DEFAULT_LISTEN.into()],
            connect: Vec::new(),
            allow_remote: false,
            peer_timeout: Duration::from_secs(30),
            accept_goals: false,
        }
    }
}

/// A key prefix is literal: no wildcards or empty chunks, so it names exactly one set of keys.
fn prefix_problem(prefix: &str) -> Option<String> {
    let ok_chunk = |c: &str| {
        !c.is_empty()
            && c.bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.')
    };
    if prefix.split('/').all(ok_chunk) {
        None
    } else {
        Some(format!(
            "is {prefix:?}: chunks of A-Z, a-z, 0-9, '_', '-', '.' separated by '/', no wildcards"
        ))
    }
}

/// The host of a `tcp/HOST:PORT` endpoint, or why it is not one.
fn endpoint_host(endpoint: &str) -> Result<&str, String> {
    let rest = endpoint.strip_prefix("tcp/").ok_or_else(|| {
        format!("{endpoint:?} is not a tcp/HOST:PORT endpoint (only TCP is built)")
    })?;
    let (host, port) = rest
        .rsplit_once(':')
        .ok_or_else(|| format!("{endpoint:?} has no :PORT"))?;
    port.parse::<u16>()
        .map_err(|_| format!("{endpoint:?}: port {port:?} is not a number 0-65535"))?;
    Ok(host.trim_start_matches('[').trim_end_matches(']'))
}

fn is_loopback(host: &str) -> bool {
    host == "localhost" || host.parse::<IpAddr>().is_ok_and(|ip| ip.is_loopback())
}

impl ZenohSettings {
    /// The first key with a bad value, and why (the launcher names it `zenoh.KEY`).
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if let Some(why) = prefix_problem(&self.key_prefix) {
            return Some(("key_prefix", why));
        }
        if let Some(why) = prefix_problem(&self.peer_prefix) {
            return Some(("peer_prefix", why));
        }
        if self.key_prefix == self.peer_prefix {
            return Some((
                "peer_prefix",
                format!(
                    "is {:?}, the same as key_prefix: each host publishes under its own",
                    self.peer_prefix
                ),
            ));
        }
        for (key, endpoints) in [("listen", &self.listen), ("connect", &self.connect)] {
            for e in endpoints {
                match endpoint_host(e) {
                    Err(why) => return Some((key, why)),
                    Ok(host) if !self.allow_remote && !is_loopback(host) => {
                        return Some((
                            key,
                            format!(
                                "has {e:?}, not a loopback address: set zenoh.allow_remote = true \
                                 to open the run to other hosts (see docs/remote.md)"
                            ),
                        ))
                    }
                    Ok(_) => {}
                }
            }
        }
        if self.peer_timeout.is_zero() {
            return Some((
                "peer_timeout",
                "is 0: give the other host time to start".into(),
            ));
        }
        if self.peer_timeout > MAX_PEER_TIMEOUT {
            return Some((
                "peer_timeout",
                format!(
                    "is {} s: at most {} s (10 min)",
                    self.peer_timeout.as_secs_f64(),
                    MAX_PEER_TIMEOUT.as_secs()
                ),
            ));
        }
        None
    }
}

/// Where the bridge's settings are in the launch file.
pub struct ZenohSection;

impl runtime::Section for ZenohSection {
    type Settings = ZenohSettings;
    const NAME: &'static str = "zenoh";
    const IN_SLOT: bool = true;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_is_the_default_and_anything_else_needs_allow_remote() {
        assert_eq!(ZenohSettings::default().problem(), None);
        for e in ["tcp/127.0.0.1:0", "tcp/localhost:7447", "tcp/[::1]:7447"] {
            let s = ZenohSettings {
                listen: vec![e.into()],
                ..Default::default()
            };
            assert_eq!(s.problem(), None, "{e}");
        }
        let open = ZenohSettings {
            connect: vec!["tcp/192.168.1.20:7447".into()],
            ..Default::default()
        };
        let (key, why) = open.problem().expect("refused");
        assert_eq!(key, "connect");
        assert!(why.contains("allow_remote"), "{why}");
        let allowed = ZenohSettings {
            allow_remote: true,
            ..open
        };
        assert_eq!(allowed.problem(), None);
        let wild = ZenohSettings {
            listen: vec!["tcp/0.0.0.0:7447".into()],
            ..Default::default()
        };
        assert_eq!(wild.problem().map(|p| p.0), Some("listen"));
    }

    #[test]
    fn the_wait_for_the_peer_is_bounded() {
        let wait = |secs: u64| ZenohSettings {
            peer_timeout: Duration::from_secs(secs),
            ..Default::default()
        };
        assert_eq!(wait(600).problem(), None);
        let (key, why) = wait(114 * 365 * 24 * 3600).problem().expect("refused");
        assert_eq!(key, "peer_timeout");
        assert!(why.contains("at most 600 s (10 min)"), "{why}");
        assert_eq!(wait(0).problem().map(|p| p.0), Some("peer_timeout"));
    }

    #[test]
    fn prefixes_are_literal_and_endpoints_tcp() {
        for (bad, key) in [
            (
                ZenohSettings {
                    key_prefix: "apfnav/*".into(),
                    ..Default::default()
                },
                "key_prefix",
            ),
            (
                ZenohSettings {
                    peer_prefix: "a//b".into(),
                    ..Default::default()
                },
                "peer_prefix",
            ),
            (
                ZenohSettings {
                    peer_prefix: "apfnav/robot".into(),
                    ..Default::default()
                },
                "peer_prefix",
            ),
            (
                ZenohSettings {
                    listen: vec!["udp/127.0.0.1:1".into()],
                    ..Default::default()
                },
                "listen",
            ),
            (
                ZenohSettings {
                    listen: vec!["tcp/127.0.0.1".into()],
                    ..Default::default()
                },
                "listen",
            ),
        ] {
            assert_eq!(bad.problem().map(|p| p.0), Some(key), "{bad:?}");
        }
    }
}
