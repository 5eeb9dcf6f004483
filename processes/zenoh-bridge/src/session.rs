//! The Zenoh session: peer mode on the configured endpoints only, no scouting, so nothing is
//! found or opened beyond what the launch file names.

use crate::settings::ZenohSettings;
use crate::BridgeError;

fn json_list(items: &[String]) -> String {
    serde_json::Value::from(items.to_vec()).to_string()
}

/// The session's configuration: `listen` and `connect` as given, multicast and gossip
/// scouting off (no discovery traffic, no peers beyond `connect`).
pub fn config(settings: &ZenohSettings) -> Result<zenoh::Config, BridgeError> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| BridgeError::Config {
                key: key.to_string(),
                value,
                cause: e.to_string(),
            })
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(&mut c, "listen/endpoints", json_list(&settings.listen))?;
    set(&mut c, "connect/endpoints", json_list(&settings.connect))?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(&mut c, "scouting/gossip/enabled", "false".into())?;
    // Opening waits this long for the `connect` endpoints (the other host may start later),
    // then goes on retrying in the background; the peer's liveliness token is what counts.
    let timeout_ms = settings.peer_timeout.as_millis().min(i64::MAX as u128);
    set(&mut c, "connect/timeout_ms", timeout_ms.to_string())?;
    Ok(c)
}

pub fn open(settings: &ZenohSettings) -> Result<zenoh::Session, BridgeError> {
    use zenoh::Wait;
    zenoh::open(config(settings)?)
        .wait()
        .map_err(|e| BridgeError::Zenoh {
            what: format!(
                "opening a session (listen {:?}, connect {:?})",
                settings.listen, settings.connect
            ),
            cause: e.to_string(),
        })
}
