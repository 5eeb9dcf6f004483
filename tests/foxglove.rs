//! The live Foxglove bridge during a real launcher run, seen by an independent WebSocket client
//! (`tungstenite`, not the Foxglove SDK): serverInfo, the advertised channels, and at least one
//! `/tf` and one pose message per cycle, attributed to cycles by the samples' cycle numbers.

mod common;

use common::{read_json, repo, temp_dir, EXE};
use serde_json::{json, Value};
use std::collections::{BTreeMap, BTreeSet};
use std::net::TcpStream;
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// The Foxglove SDK 0.30 negotiates `foxglove.sdk.v1` (or `.v1.1`, whose advertisements point
/// into a schema table): the `foxglove.websocket.v1` protocol under its new name, the same
/// messages. A client that offers only the old name is refused (see the second test).
const SUBPROTOCOL: &str = "foxglove.sdk.v1";

/// A run with the bridge on, on a free port, holding the run until the client subscribed.
fn start_run(out: &Path, extra: &[&str]) -> Child {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--max-duration", "120s"])
        .args(["--swap", "foxglove=builtin"])
        .args(["--set", "foxglove.bind=\"127.0.0.1:0\""])
        .args(["--set", "foxglove.wait_for_client=true"])
        .args(["--set", "sim.time_scale=20"]);
    for s in extra {
        c.arg("--set").arg(s);
    }
    c.stdout(std::process::Stdio::null());
    c.spawn().expect("launcher starts")
}

/// The address the bridge wrote once it listened.
fn wait_address(out: &Path, child: &mut Child) -> String {
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Ok(a) = std::fs::read_to_string(out.join("foxglove.addr")) {
            return a.trim().to_string();
        }
        if let Some(status) = child.try_wait().expect("poll") {
            panic!("the launcher ended ({status}) before the bridge listened");
        }
        assert!(
            Instant::now() < deadline,
            "the bridge never wrote its address"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

type Ws = WebSocket<tungstenite::stream::MaybeTlsStream<TcpStream>>;

fn request(address: &str, subprotocol: &str) -> tungstenite::handshake::client::Request {
    let mut request = format!("ws://{address}")
        .into_client_request()
        .expect("request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        subprotocol.parse().expect("header value"),
    );
    request
}

fn connect(address: &str) -> Ws {
    let (ws, response) = tungstenite::connect(request(address, SUBPROTOCOL)).expect("connects");
    assert_eq!(
        response
            .headers()
            .get("Sec-WebSocket-Protocol")
            .and_then(|v| v.to_str().ok()),
        Some(SUBPROTOCOL)
    );
    ws
}

fn next_json(ws: &mut Ws) -> Value {
    loop {
        match ws.read().expect("a message") {
            Message::Text(t) => return serde_json::from_str(t.as_str()).expect("JSON"),
            Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("expected a JSON message, got {other:?}"),
        }
    }
}

/// A binary `messageData` frame: opcode 1, subscription id, timestamp, payload.
fn message_data(b: &[u8]) -> Option<(u32, Value)> {
    if b.len() < 13 || b[0] != 1 {
        return None;
    }
    let id = u32::from_le_bytes(b[1..5].try_into().ok()?);
    Some((id, serde_json::from_slice(&b[13..]).ok()?))
}

#[test]
fn a_websocket_client_sees_tf_and_poses_every_cycle_of_a_live_run() {
    let out = temp_dir("foxglove-ws");
    let mut child = start_run(&out, &[]);
    let address = wait_address(&out, &mut child);
    // The protocol's old name is refused at the handshake (HTTP 400), before any subscription.
    match tungstenite::connect(request(&address, "foxglove.websocket.v1")) {
        Err(tungstenite::Error::Http(r)) => assert_eq!(r.status(), 400),
        other => panic!("foxglove.websocket.v1 alone: expected HTTP 400, got {other:?}"),
    }
    let mut ws = connect(&address);

    let info = next_json(&mut ws);
    assert_eq!(info["op"], "serverInfo", "{info}");
    // Read-only: no publishing, services or parameters offered.
    let caps = info["capabilities"].as_array().cloned().unwrap_or_default();
    for refused in [
        "clientPublish",
        "services",
        "parameters",
        "parametersSubscribe",
    ] {
        assert!(!caps.contains(&json!(refused)), "{refused} in {caps:?}");
    }
    let expected = [
        "/tf",
        "/odometry/pose",
        "/true/pose",
        "/scene",
        "/world",
        "/scan",
        "apfnav/telemetry",
        "apfnav/pose",
        "apfnav/setpoint",
        "apfnav/cycle_report",
        "apfnav/command",
        "apfnav/scan",
        "apfnav/route",
    ];
    let mut channels: BTreeMap<String, (u64, Value)> = BTreeMap::new();
    while channels.len() < expected.len() {
        let m = next_json(&mut ws);
        if m["op"] != "advertise" {
            continue;
        }
        for c in m["channels"].as_array().expect("channels") {
            let topic = c["topic"].as_str().expect("topic").to_string();
            channels.insert(topic, (c["id"].as_u64().expect("id"), c.clone()));
        }
    }
    let topics: BTreeSet<&str> = channels.keys().map(String::as_str).collect();
    assert_eq!(topics, expected.into_iter().collect(), "advertised topics");
    for (topic, (_, c)) in &channels {
        assert_eq!(c["encoding"], "json", "{topic}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{topic}");
        let schema: Value =
            serde_json::from_str(c["schema"].as_str().expect("schema text")).expect("schema JSON");
        assert!(schema.is_object(), "{topic}: {schema}");
    }
    assert_eq!(channels["/tf"].1["schemaName"], "foxglove.FrameTransform");
    assert_eq!(
        channels["/odometry/pose"].1["schemaName"],
        "foxglove.PoseInFrame"
    );

    // Subscribe to all; subscription id = index in this list.
    let subscribed: Vec<&str> = expected.to_vec();
    let subs: Vec<Value> = subscribed
        .iter()
        .enumerate()
        .map(|(i, t)| json!({ "id": i, "channelId": channels[*t].0 }))
        .collect();
    ws.send(Message::text(
        json!({ "op": "subscribe", "subscriptions": subs }).to_string(),
    ))
    .expect("subscribe");

    // Each derived message belongs to the cycle of the sample it was made from, which the
    // bridge sends just before it on this ordered stream.
    let (mut telemetry_cycle, mut pose_cycle) = (None::<u64>, None::<u64>);
    let mut tf_true: BTreeMap<u64, u32> = BTreeMap::new();
    let mut tf_estimate: BTreeMap<u64, u32> = BTreeMap::new();
    let mut odometry_pose: BTreeMap<u64, u32> = BTreeMap::new();
    let mut true_pose: BTreeMap<u64, u32> = BTreeMap::new();
    let mut received: BTreeMap<&str, u64> = BTreeMap::new();
    let mut scene_entities = BTreeSet::new();
    loop {
        let frame = match ws.read() {
            Ok(Message::Binary(b)) => b,
            Ok(Message::Close(_)) | Err(_) => break, // the bridge stopped at the run's end
            Ok(_) => continue,
        };
        let Some((id, v)) = message_data(&frame) else {
            continue;
        };
        let topic = subscribed[id as usize];
        *received.entry(topic).or_default() += 1;
        let bump = |m: &mut BTreeMap<u64, u32>, c: Option<u64>| {
            *m.entry(c.expect("a sample came before its derived message"))
                .or_default() += 1
        };
        match topic {
            "apfnav/telemetry" => telemetry_cycle = v["header"]["cycle"].as_u64(),
            "apfnav/pose" => pose_cycle = v["header"]["cycle"].as_u64(),
            "/true/pose" => bump(&mut true_pose, telemetry_cycle),
            "/odometry/pose" => bump(&mut odometry_pose, pose_cycle),
            "/tf" if v["child_frame_id"] == "base_link" => bump(&mut tf_true, telemetry_cycle),
            "/tf" => bump(&mut tf_estimate, pose_cycle),
            "/scene" => {
                for e in v["entities"].as_array().expect("entities") {
                    scene_entities.insert(e["id"].as_str().unwrap_or("").to_string());
                }
            }
            _ => {}
        }
    }
    let status = child.wait().expect("launcher exits");
    let summary = read_json(&out.join("summary.json")).expect("summary.json");
    assert!(status.success(), "{status}: {summary}");
    assert_eq!(summary["end_reason"], "goal_reached");
    let cycles = summary["cycles"].as_u64().expect("cycles");
    assert!(cycles >= 20, "a real mission: {cycles} cycles");

    // The bridge held the run until we subscribed: every cycle from the first is there.
    let last = cycles - 1;
    for (name, m) in [
        ("/tf base_link", &tf_true),
        ("/tf base_link_estimate", &tf_estimate),
        ("/true/pose", &true_pose),
        ("/odometry/pose", &odometry_pose),
    ] {
        let missing: Vec<u64> = (1..last).filter(|c| !m.contains_key(c)).collect();
        assert!(
            missing.is_empty(),
            "{name}: no message in cycles {missing:?}"
        );
    }
    assert!(scene_entities.contains("world"), "{scene_entities:?}");
    assert!(scene_entities.contains("trail"), "{scene_entities:?}");

    // What the client got is what the bridge says it sent: nothing dropped for this client.
    let counters = &summary["processes"]["foxglove"]["facts"]["counters"];
    assert_eq!(counters["clients_connected"], 1, "{counters}");
    assert_eq!(counters["missed"], 0, "{counters}");
    for topic in ["/tf", "/odometry/pose", "apfnav/telemetry", "apfnav/pose"] {
        assert_eq!(
            counters["sent_by_topic"][topic].as_u64(),
            received.get(topic).copied(),
            "{topic}: {counters}"
        );
    }
}

#[test]
fn a_remote_bind_address_is_refused_without_allow_remote() {
    let out = temp_dir("foxglove-remote");
    let o = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--swap", "foxglove=builtin"])
        .args(["--set", "foxglove.bind=\"0.0.0.0:0\""])
        .output()
        .expect("launcher runs");
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("foxglove.bind") && err.contains("allow_remote"),
        "{err}"
    );
    assert!(!out.join("summary.json").exists(), "nothing started");
}
