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
        "/goal_status",
        "/map",
        "apfnav/telemetry",
        "apfnav/pose",
        "apfnav/setpoint",
        "apfnav/cycle_report",
        "apfnav/command",
        "apfnav/scan",
        "apfnav/goal",
        "apfnav/goal_status",
        "apfnav/route",
        "apfnav/map",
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

/// The route variant in the live view, seen by the independent Python client (`websockets`):
/// the route, and the map as a `foxglove.Grid` on `/map` whose cells are the map sample's. A
/// known world's map never changes: one map, on the first cycle.
#[test]
fn the_route_variants_map_reaches_a_live_client_as_a_foxglove_grid() {
    let out = temp_dir("foxglove-map");
    let mut child = start_run(
        &out,
        &[
            "scenario=\"scenarios/u_trap.toml\"",
            "planner.variant=\"route\"",
        ],
    );
    let o = Command::new("python3")
        .arg(repo().join("tests/foxglove_ws_client.py"))
        .arg(&out)
        .arg("--route")
        .output()
        .expect("python3 runs");
    let status = child.wait().expect("launcher exits");
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stderr),
        String::from_utf8_lossy(&o.stdout)
    );
    println!("{}", String::from_utf8_lossy(&o.stdout).trim());
    assert!(status.success(), "{status}");
    let summary = read_json(&out.join("summary.json")).expect("summary.json");
    let sent = &summary["processes"]["foxglove"]["facts"]["counters"]["sent_by_topic"];
    assert_eq!(sent["/map"], 1, "{sent}");
    assert_eq!(sent["apfnav/map"], 1, "{sent}");
}

/// The protocol has no latched messages and a known world's map comes once, on the first
/// cycle: a client that subscribes to `/map` later gets the last map sent again.
#[test]
fn a_client_that_subscribes_after_the_map_came_gets_it() {
    let out = temp_dir("foxglove-late-map");
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--max-duration", "120s"])
        .args(["--swap", "foxglove=builtin"])
        .args(["--set", "foxglove.bind=\"127.0.0.1:0\""])
        .args(["--set", "mission.hold=true"])
        .args(["--set", "scenario=\"scenarios/u_trap.toml\""])
        .args(["--set", "planner.variant=\"route\""])
        .stdout(std::process::Stdio::null());
    let mut child = c.spawn().expect("launcher starts");
    let address = wait_address(&out, &mut child);
    // The logger has the map: the bridge sent it, to nobody.
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::metadata(out.join("log/map.jsonl")).map_or(0, |m| m.len()) == 0 {
        assert!(Instant::now() < deadline, "no map was logged");
        assert!(child.try_wait().expect("poll").is_none(), "the run ended");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut ws = connect(&address);
    let mut map_channel = None;
    while map_channel.is_none() {
        let m = next_json(&mut ws);
        if m["op"] == "advertise" {
            map_channel = m["channels"]
                .as_array()
                .expect("channels")
                .iter()
                .find(|c| c["topic"] == "/map")
                .and_then(|c| c["id"].as_u64());
        }
    }
    ws.send(Message::text(
        json!({ "op": "subscribe", "subscriptions": [{ "id": 0, "channelId": map_channel }] })
            .to_string(),
    ))
    .expect("subscribe");
    // The bridge wakes at least every 100 ms: the map comes within far less than this.
    if let tungstenite::stream::MaybeTlsStream::Plain(tcp) = ws.get_mut() {
        tcp.set_read_timeout(Some(Duration::from_secs(30)))
            .expect("read timeout");
    }
    let grid = loop {
        match ws.read().expect("the map within 30 s") {
            Message::Binary(b) => {
                if let Some((0, v)) = message_data(&b) {
                    break v;
                }
            }
            _ => continue,
        }
    };
    // SAFETY: a plain kill(2) of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    child.wait().expect("launcher exits");
    assert_eq!(grid["frame_id"], "world", "{grid}");
    assert!(grid["column_count"].as_u64() > Some(0), "{grid}");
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

/// A namespace of its own per run, so that the test can open the run's bus.
fn namespace(tag: &str) -> String {
    static N: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!("{tag}{}_{n}", std::process::id())
}

/// A real-time run (about 30 s: time to talk to the bridge) on its own namespace, the bridge
/// holding it until a client subscribed.
fn start_goal_run(out: &Path, ns: &str, goals: bool) -> Child {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--max-duration", "120s", "--namespace", ns])
        .args(["--swap", "foxglove=builtin"])
        .args(["--set", "foxglove.bind=\"127.0.0.1:0\""])
        .args(["--set", "foxglove.wait_for_client=true"]);
    if goals {
        c.arg("--goals");
    }
    c.stdout(std::process::Stdio::null());
    c.spawn().expect("launcher starts")
}

/// serverInfo, then the server's channels by topic.
fn handshake(ws: &mut Ws) -> (Value, BTreeMap<String, u64>) {
    let info = next_json(ws);
    assert_eq!(info["op"], "serverInfo", "{info}");
    let mut channels = BTreeMap::new();
    while !channels.contains_key("/goal_status") {
        let m = next_json(ws);
        if m["op"] != "advertise" {
            continue;
        }
        for c in m["channels"].as_array().expect("channels") {
            let topic = c["topic"].as_str().expect("topic").to_string();
            channels.insert(topic, c["id"].as_u64().expect("id"));
        }
    }
    (info, channels)
}

fn send_json(ws: &mut Ws, v: Value) {
    ws.send(Message::text(v.to_string())).expect("send");
}

/// A client `messageData` frame: opcode 1, the client channel id, the payload.
fn publish(ws: &mut Ws, channel: u32, payload: &str) {
    let mut frame = vec![1u8];
    frame.extend_from_slice(&channel.to_le_bytes());
    frame.extend_from_slice(payload.as_bytes());
    ws.send(Message::binary(frame)).expect("publish");
}

fn pose_stamped(frame: &str, x: f64, y: f64, yaw: f64) -> String {
    json!({
        "header": { "stamp": { "sec": 0, "nanosec": 0 }, "frame_id": frame },
        "pose": {
            "position": { "x": x, "y": y, "z": 0.0 },
            "orientation": { "x": 0.0, "y": 0.0, "z": (yaw / 2.0).sin(), "w": (yaw / 2.0).cos() },
        },
    })
    .to_string()
}

/// Reads until `done` says the `/goal_status` messages and server statuses so far suffice.
/// The run's own planner answers goals too (the scenario's goal is preempted by the client's):
/// this test reads only the stand-in mission's answers (marked by their estimated error) and the
/// bridge's own refusals (id 0).
fn from_the_stand_in(status: &Value) -> bool {
    status["id"] == 0 || status["estimated_error_m"] == STAND_IN_ERROR_M
}

const STAND_IN_ERROR_M: f64 = 1.25;

fn read_statuses(
    ws: &mut Ws,
    goal_status_sub: u32,
    mut done: impl FnMut(&[Value], &[Value]) -> bool,
) -> (Vec<Value>, Vec<Value>) {
    let (mut goal_status, mut server_status) = (Vec::new(), Vec::new());
    let deadline = Instant::now() + Duration::from_secs(60);
    while !done(&goal_status, &server_status) {
        assert!(
            Instant::now() < deadline,
            "waiting for statuses; /goal_status {goal_status:?}, server {server_status:?}"
        );
        match ws.read().expect("the bridge is up") {
            Message::Binary(b) => {
                if let Some((id, v)) = message_data(&b) {
                    if id == goal_status_sub && from_the_stand_in(&v) {
                        goal_status.push(v);
                    }
                }
            }
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).expect("JSON");
                if v["op"] == "status" {
                    server_status.push(v);
                }
            }
            _ => {}
        }
    }
    (goal_status, server_status)
}

/// Takes the goals the bridge published on the run's bus until `n` came.
fn take_goals(
    input: &runtime::Input<shared_types::GoalSample>,
    n: usize,
) -> Vec<shared_types::GoalSample> {
    let mut got = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(60);
    while got.len() < n {
        assert!(Instant::now() < deadline, "goals on the bus: {got:?}");
        match input.try_take().expect("receive") {
            Some(g) => got.push(g),
            None => std::thread::sleep(Duration::from_millis(10)),
        }
    }
    got
}

#[test]
fn a_clients_goal_pose_reaches_the_bus_and_the_runs_goal_states_reach_the_client() {
    use shared_types::{GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample};
    let (out, ns) = (temp_dir("foxglove-goals"), namespace("fxg"));
    let mut child = start_goal_run(&out, &ns, true);
    let address = wait_address(&out, &mut child);
    // The test stands in for the mission: it reads the `goal` service and answers on
    // `goal_status`, as the planner will.
    let bus = runtime::Bus::open(&ns, "test-mission").expect("the run's bus");
    let goals_in = bus.input::<GoalSample>(64).expect("goal input");
    let mut status_out = bus.output::<GoalStatusSample>().expect("status output");

    let mut ws = connect(&address);
    let (info, channels) = handshake(&mut ws);
    let caps = info["capabilities"].as_array().cloned().unwrap_or_default();
    assert_eq!(caps, vec![json!("clientPublish")], "{info}");
    assert_eq!(info["supportedEncodings"], json!(["json"]), "{info}");
    send_json(
        &mut ws,
        json!({ "op": "subscribe", "subscriptions": [{ "id": 0, "channelId": channels["/goal_status"] }] }),
    );
    let channel = |id: u32, topic: &str, encoding: &str, schema: &str| json!({ "id": id, "topic": topic, "encoding": encoding, "schemaName": schema });
    send_json(
        &mut ws,
        json!({ "op": "advertise", "channels": [
            channel(1, "/goal_pose", "json", "geometry_msgs/msg/PoseStamped"),
            channel(2, "/goal_pose", "json", "foxglove.PoseInFrame"),
            channel(3, "/cmd_vel", "json", "geometry_msgs/msg/Twist"),
            channel(4, "/goal_pose", "cdr", "geometry_msgs/msg/PoseStamped"),
            channel(5, "/goal_pose", "json", "geometry_msgs/msg/PointStamped"),
        ]}),
    );

    // Two goals, the way the 3D panel's pose tool and a PoseInFrame publisher send them.
    publish(
        &mut ws,
        1,
        &pose_stamped("world", 2.0, 1.0, std::f64::consts::FRAC_PI_2),
    );
    let in_frame = json!({
        "timestamp": { "sec": 0, "nsec": 0 }, "frame_id": "world",
        "pose": { "position": { "x": 1.5, "y": 0.5, "z": 0.0 },
                  "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } },
    });
    publish(&mut ws, 2, &in_frame.to_string());
    let got = take_goals(&goals_in, 2);
    for (g, (x, y, heading)) in got
        .iter()
        .zip([(2.0, 1.0, std::f64::consts::FRAC_PI_2), (1.5, 0.5, 0.0)])
    {
        assert_eq!((g.x_m, g.y_m), (x, y), "{g:?}");
        assert!(
            (g.heading_rad - heading).abs() < 1e-9 && g.has_heading == 1,
            "{g:?}"
        );
        assert_eq!(g.source, GoalSource::Foxglove as u32);
        assert_eq!(g.refusal(), GoalRefusal::None, "{g:?}");
    }
    assert!(got[1].id > got[0].id, "ids go up: {got:?}");

    // The run's answers (here the stand-in mission's) reach the client on /goal_status.
    let answer = |g: &GoalSample, state: GoalState, refusal: GoalRefusal| GoalStatusSample {
        id: g.id,
        source: g.source,
        state: state as u32,
        refusal: refusal as u32,
        x_m: g.x_m,
        y_m: g.y_m,
        estimated_error_m: STAND_IN_ERROR_M,
        ..GoalStatusSample::default()
    };
    status_out
        .publish(answer(&got[0], GoalState::Active, GoalRefusal::None))
        .expect("status");
    status_out
        .publish(answer(
            &got[1],
            GoalState::Refused,
            GoalRefusal::InsideObstacle,
        ))
        .expect("status");
    let (goal_status, _) = read_statuses(&mut ws, 0, |g, _| g.len() >= 2);
    assert_eq!(goal_status[0]["id"], got[0].id, "{goal_status:?}");
    assert_eq!(goal_status[0]["state"], "active");
    assert_eq!(goal_status[1]["state"], "refused");
    assert_eq!(goal_status[1]["refusal"], "inside_obstacle");
    assert!(
        goal_status[1]["reason"]
            .as_str()
            .is_some_and(|r| r.contains("obstacle")),
        "{goal_status:?}"
    );

    // Everything else is refused, told to the client and on /goal_status, never on the bus.
    // Spaced so that the rate (a burst of 5, then 2 per second) takes each.
    let refused = [
        (
            3,
            pose_stamped("world", 1.0, 1.0, 0.0),
            "topic \"/cmd_vel\"",
        ),
        (4, pose_stamped("world", 1.0, 1.0, 0.0), "encoding \"cdr\""),
        (
            5,
            pose_stamped("world", 1.0, 1.0, 0.0),
            "schema \"geometry_msgs/msg/PointStamped\"",
        ),
        (1, "{\"header\":".to_string(), "malformed"),
        (1, pose_stamped("map", 1.0, 1.0, 0.0), "frame_id \"map\""),
    ];
    for (ch, payload, _) in &refused {
        std::thread::sleep(Duration::from_millis(600));
        publish(&mut ws, *ch, payload);
    }
    let (goal_status, server_status) = read_statuses(&mut ws, 0, |g, _| g.len() >= refused.len());
    for ((_, _, why), status) in refused.iter().zip(&goal_status) {
        assert_eq!(status["state"], "refused", "{status}");
        assert_eq!(status["refusal"], "malformed", "{status}");
        assert_eq!(status["id"], 0, "{status}");
        let reason = status["reason"].as_str().unwrap_or("");
        assert!(reason.contains(why), "{why:?} not in {reason:?}");
    }
    assert!(
        server_status.iter().any(|s| s["message"]
            .as_str()
            .is_some_and(|m| m.contains("goal refused"))),
        "{server_status:?}"
    );

    // A flood: only what the rate allows is read at all, and none of it is a goal.
    let flood = 30;
    let started = Instant::now();
    for _ in 0..flood {
        publish(&mut ws, 3, &pose_stamped("world", 1.0, 1.0, 0.0));
    }
    let flood_s = started.elapsed().as_secs_f64();
    // Then one more goal: once it is on the bus, everything sent before it was handled.
    std::thread::sleep(Duration::from_millis(1200));
    publish(&mut ws, 1, &pose_stamped("world", 0.5, 0.5, 0.0));
    let last = take_goals(&goals_in, 1);
    assert_eq!(
        (last[0].x_m, last[0].y_m),
        (0.5, 0.5),
        "only the last goal came: {last:?}"
    );
    assert_eq!(
        goals_in.try_take().expect("receive"),
        None,
        "nothing else on the bus"
    );
    drop((goals_in, status_out, bus));
    let _ = ws.close(None);

    let status = child.wait().expect("launcher exits");
    let summary = read_json(&out.join("summary.json")).expect("summary.json");
    assert!(status.success(), "{status}: {summary}");
    // No mission takes goals yet: the run is the scenario's.
    assert_eq!(summary["end_reason"], "goal_reached");
    let c = &summary["processes"]["foxglove"]["facts"]["counters"]["goals"];
    let n = |k: &str| c[k].as_u64().unwrap_or_else(|| panic!("{k} in {c}"));
    assert_eq!(n("forwarded"), 3, "{c}");
    assert_eq!(n("refused_encoding"), 1, "{c}");
    assert_eq!(n("refused_schema"), 1, "{c}");
    assert_eq!(n("refused_malformed"), 1, "{c}");
    assert_eq!(n("refused_frame"), 1, "{c}");
    // The flood's messages were refused by the rate or, within it, by their topic.
    assert_eq!(n("refused_topic") - 1 + n("refused_flood"), flood, "{c}");
    let allowed = (5.0 + 2.0 * flood_s).ceil() as u64;
    assert!(n("refused_flood") >= flood - allowed, "{c} ({flood_s} s)");
    assert_eq!(n("refused_not_accepted"), 0, "{c}");
    assert!(n("statuses_sent") >= 7, "{c}");
}

#[test]
fn without_accept_goals_the_server_is_read_only_and_a_published_goal_is_refused_and_counted() {
    let (out, ns) = (temp_dir("foxglove-no-goals"), namespace("fxn"));
    let mut child = start_goal_run(&out, &ns, false);
    let address = wait_address(&out, &mut child);
    let mut ws = connect(&address);
    let (info, channels) = handshake(&mut ws);
    let caps = info["capabilities"].as_array().cloned().unwrap_or_default();
    assert!(!caps.contains(&json!("clientPublish")), "{info}");
    send_json(
        &mut ws,
        json!({ "op": "subscribe", "subscriptions": [{ "id": 0, "channelId": channels["/goal_status"] }] }),
    );
    send_json(
        &mut ws,
        json!({ "op": "advertise", "channels": [
            { "id": 1, "topic": "/goal_pose", "encoding": "json", "schemaName": "geometry_msgs/msg/PoseStamped" },
        ]}),
    );
    publish(&mut ws, 1, &pose_stamped("world", 2.0, 1.0, 0.0));
    // The SDK's server refuses both, the advertisement and the data, with an error status each.
    let (_, server_status) = read_statuses(&mut ws, 0, |_, s| s.len() >= 2);
    let messages: Vec<&str> = server_status
        .iter()
        .filter_map(|s| s["message"].as_str())
        .collect();
    assert!(messages[0].contains("clientPublish"), "{messages:?}");
    assert!(messages[1].contains("Unknown channel"), "{messages:?}");
    // Nothing could reach the bus: once the bridge is on it (its reader of goal states is
    // there), it is no publisher of goals at all.
    let bus = runtime::Bus::open(&ns, "test-observer").expect("the run's bus");
    let deadline = Instant::now() + Duration::from_secs(60);
    while bus
        .subscriber_count::<shared_types::GoalStatusSample>()
        .expect("count")
        == 0
    {
        assert!(Instant::now() < deadline, "the bridge never joined the bus");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(
        bus.publisher_count::<shared_types::GoalSample>()
            .expect("count"),
        0
    );
    drop(bus);
    let _ = ws.close(None);

    let status = child.wait().expect("launcher exits");
    let summary = read_json(&out.join("summary.json")).expect("summary.json");
    assert!(status.success(), "{status}: {summary}");
    assert_eq!(summary["end_reason"], "goal_reached", "the run unchanged");
    let c = &summary["processes"]["foxglove"]["facts"]["counters"]["goals"];
    assert_eq!(c["forwarded"], 0, "{c}");
    assert!(c["refused_by_server"].as_u64() >= Some(2), "{c}");
}

/// A held run taking goals from Foxglove, at 5x real time, with `scenario`.
fn held_goal_run(out: &Path, scenario: &str) -> Child {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--max-duration", "300s", "--goals"])
        .args(["--swap", "foxglove=builtin"])
        .args(["--set", "foxglove.bind=\"127.0.0.1:0\""])
        .args(["--set", "foxglove.wait_for_client=true"])
        .args(["--set", "mission.hold=true"])
        .args(["--set", "sim.time_scale=5"])
        .args(["--set", &format!("scenario=\"{scenario}\"")]);
    c.stdout(std::process::Stdio::null());
    c.spawn().expect("launcher starts")
}

/// Runs the independent Python client (`websockets`) with `steps`; its JSON line.
fn python_goal_client(out: &Path, steps: &[&str]) -> Value {
    let o = Command::new("python3")
        .arg(repo().join("tests/foxglove_goal_client.py"))
        .arg(out)
        .args(steps)
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{}\n{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(stdout.trim()).expect("the client's JSON line")
}

/// Ends a held run as a person would, with Ctrl-C; its exit status and summary.
fn interrupt(mut child: Child, out: &Path) -> (std::process::ExitStatus, Value) {
    // SAFETY: a plain kill(2) of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().expect("launcher exits");
    (
        status,
        read_json(&out.join("summary.json")).expect("summary.json"),
    )
}

#[test]
fn a_pose_published_from_foxglove_is_reached_and_a_second_one_preempts_the_first() {
    let out = temp_dir("foxglove-held");
    let child = held_goal_run(&out, "scenarios/paper.toml");
    // (3, 3) beyond the scenario's goal, then (3.5, 0.5), replaced on the way by (3.5, 3): all
    // more than 1.3 m from every obstacle.
    let result = python_goal_client(&out, &["reach:3.0,3.0", "preempt:3.5,0.5:3.5,3.0"]);
    let goals = result["goals"].as_array().expect("goals");
    let states: Vec<&str> = goals.iter().filter_map(|g| g["state"].as_str()).collect();
    assert_eq!(states, ["reached", "preempted", "reached"], "{result}");
    for g in goals.iter().filter(|g| g["state"] == "reached") {
        let e = g["true_error_m"].as_f64().expect("true error");
        println!("goal ({}, {}): true error {e:.3} m", g["x_m"], g["y_m"]);
        assert!(e <= 0.25, "{g}");
    }
    let (status, summary) = interrupt(child, &out);
    // The exit code is the last goal's outcome: reached.
    assert_eq!(status.code(), Some(0), "{summary}");
    let c = &summary["processes"]["foxglove"]["facts"]["counters"]["goals"];
    assert_eq!(c["forwarded"], 3, "{c}");
}

#[test]
fn goals_in_a_wall_or_far_outside_are_refused_on_goal_status_and_the_robot_stays() {
    let out = temp_dir("foxglove-refused");
    let child = held_goal_run(&out, "scenarios/room_door.toml");
    // First the robot is brought to rest at the scenario's goal; then the wall dividing the
    // rooms (x = 1.5) and a point beyond the world's bound (±10 km, as for a scenario's goal).
    let result = python_goal_client(
        &out,
        &[
            "reach:2.5,1.1",
            "refuse:1.5,0.3:inside_obstacle",
            "refuse:20000.0,50.0:out_of_bounds",
        ],
    );
    let goals = result["goals"].as_array().expect("goals");
    for g in &goals[1..] {
        assert_eq!(g["state"], "refused", "{result}");
        println!("refused: {} (moved {} m)", g["reason"], g["moved_m"]);
    }
    let (_, summary) = interrupt(child, &out);
    let c = &summary["processes"]["foxglove"]["facts"]["counters"]["goals"];
    assert_eq!(c["forwarded"], 3, "{c}");
}
