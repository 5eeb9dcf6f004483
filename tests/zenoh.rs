//! The Zenoh bridge on loopback: two launchers on one machine in different namespaces with the
//! planner on the second (experiment 2), an independent Zenoh client (the zenoh crate itself,
//! in this test process, not the bridge's code) reading the telemetry, and the robot stopped
//! when the planner's host dies. Each test has its own free port and key prefixes.

mod common;

use common::{read_json, repo, temp_dir, wait_running, EXE};
use serde_json::Value;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};
use zenoh::Wait;

/// A port nothing listens on now (the OS picks it; the tests' ports differ).
fn free_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind a free port");
    l.local_addr().expect("local addr").port()
}

/// Key prefixes of their own per test, so two tests' bridges never hear each other.
fn prefixes() -> (String, String) {
    static N: AtomicU32 = AtomicU32::new(0);
    let tag = format!(
        "t{}_{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    );
    (
        format!("apfnav/{tag}/robot"),
        format!("apfnav/{tag}/remote"),
    )
}

fn toml_list(endpoint: &str) -> String {
    format!("[\"{endpoint}\"]")
}

/// The robot's host: link, odometry, logger here, the planner remote, the bridge listening on
/// `port`.
fn robot_host(out: &Path, port: u16, keys: &(String, String), sets: &[&str]) -> Command {
    robot_host_within(out, port, keys, sets, "120s")
}

/// [`robot_host`] with its own `--max-duration`.
fn robot_host_within(
    out: &Path,
    port: u16,
    keys: &(String, String),
    sets: &[&str],
    max_duration: &str,
) -> Command {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .arg("--max-duration")
        .arg(max_duration)
        .args(["--swap", "zenoh=builtin", "--swap", "planner=remote"])
        .args(["--set", &format!("zenoh.key_prefix=\"{}\"", keys.0)])
        .args(["--set", &format!("zenoh.peer_prefix=\"{}\"", keys.1)])
        .args([
            "--set",
            &format!(
                "zenoh.listen={}",
                toml_list(&format!("tcp/127.0.0.1:{port}"))
            ),
        ]);
    for s in sets {
        c.arg("--set").arg(s);
    }
    c
}

/// The planner's host: launch-remote-planner.toml, connecting to `port`.
fn planner_host(out: &Path, port: u16, keys: &(String, String), sets: &[&str]) -> Command {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch-remote-planner.toml"))
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .arg("--max-duration")
        .arg("120s")
        .args(["--set", &format!("zenoh.key_prefix=\"{}\"", keys.1)])
        .args(["--set", &format!("zenoh.peer_prefix=\"{}\"", keys.0)])
        .args([
            "--set",
            &format!(
                "zenoh.connect={}",
                toml_list(&format!("tcp/127.0.0.1:{port}"))
            ),
        ]);
    for s in sets {
        c.arg("--set").arg(s);
    }
    c
}

fn summary(out: &Path) -> Value {
    read_json(&out.join("summary.json")).expect("summary.json written")
}

fn describe(o: &Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn counters<'a>(s: &'a Value, slot: &str) -> &'a Value {
    &s["processes"][slot]["facts"]["counters"]
}

fn n(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("a count, not {v}"))
}

const FAST: &[&str] = &["sim.lockstep=true"];

#[test]
fn a_remote_planner_over_zenoh_reaches_the_goal_and_both_launchers_exit_0() {
    let (port, keys) = (free_port(), prefixes());
    let (robot_out, planner_out) = (temp_dir("zenoh-robot"), temp_dir("zenoh-planner"));
    // The planner's host first: it waits for the robot's bridge (peer_timeout).
    let planner = planner_host(&planner_out, port, &keys, FAST)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("planner host starts");
    let robot = robot_host(&robot_out, port, &keys, FAST)
        .output()
        .expect("robot host runs");
    let planner = planner.wait_with_output().expect("planner host ends");
    let (r, p) = (summary(&robot_out), summary(&planner_out));
    assert_eq!(r["end_reason"], "goal_reached", "{}", describe(&robot));
    assert_eq!(robot.status.code(), Some(0), "{}", describe(&robot));
    assert_eq!(p["end_reason"], "goal_reached", "{}", describe(&planner));
    assert_eq!(planner.status.code(), Some(0), "{}", describe(&planner));
    assert_ne!(r["namespace"], p["namespace"]);
    assert_eq!(r["robot_stopped"], true);
    // The same mission as in one process: the setpoints crossed bit for bit.
    let o = mission::simulate(
        &scenario::Scenario::paper(),
        &mission::MissionOptions::EXPERIMENT_2,
    )
    .0;
    let x = r["final_pose"]["x_m"].as_f64().expect("x");
    let y = r["final_pose"]["y_m"].as_f64().expect("y");
    assert!((x - o.final_pose.x_m).abs() < 1e-3, "{r}\n{o:?}");
    assert!((y - o.final_pose.y_m).abs() < 1e-3, "{r}\n{o:?}");
    // Every setpoint the remote planner computed entered the robot's run, and nothing else did.
    let (rz, pz) = (counters(&r, "zenoh"), counters(&p, "zenoh"));
    let planned = n(&counters(&p, "planner")["processed"]);
    assert!(planned >= 60, "{p}");
    assert_eq!(n(&rz["received"]["setpoint"]), planned, "{rz}");
    for service in ["telemetry", "pose", "cycle_report", "command"] {
        assert_eq!(n(&rz["received"][service]), 0, "{service}: {rz}");
    }
    assert_eq!(n(&pz["published"]["setpoint"]), planned, "{pz}");
    // Every pose was planned until the mission's end; the last ones may cross after a host
    // began to stop (each ends on the verdict, on its own).
    let crossed = n(&pz["received"]["pose"]);
    assert!(
        planned <= crossed && crossed <= n(&rz["published"]["pose"]),
        "{pz}\n{rz}"
    );
    for c in [rz, pz] {
        for key in [
            "missed",
            "out_queue_full",
            "put_errors",
            "refused_invalid",
            "refused_format",
            "in_queue_full",
        ] {
            assert_eq!(n(&c[key]), 0, "{key}: {c}");
        }
    }
    for s in [&r, &p] {
        for (slot, proc) in s["processes"].as_object().expect("processes") {
            assert_eq!(proc["exit"], "exit status: 0", "{slot}: {proc}");
        }
        assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
        assert_eq!(s["deadline_misses"], 0, "{s}");
    }
    assert!(p["processes"].get("link").is_none() && p["processes"].get("odometry").is_none());
    assert!(r["processes"].get("planner").is_none());
}

/// What the independent client received: (key, encoding, bytes) per sample.
type Received = std::sync::Arc<std::sync::Mutex<Vec<(String, String, Vec<u8>)>>>;

#[test]
fn telemetry_reaches_an_independent_zenoh_client_during_a_run() {
    let (port, keys) = (free_port(), prefixes());
    // The client listens; the run's bridge connects to it (so it is there from the first cycle).
    let mut config = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        (
            "listen/endpoints",
            toml_list(&format!("tcp/127.0.0.1:{port}")),
        ),
        ("connect/endpoints", "[]".into()),
        ("scouting/multicast/enabled", "false".into()),
    ] {
        config.insert_json5(k, &v).expect("client config");
    }
    let session = zenoh::open(config).wait().expect("client session");
    let received: Received = Default::default();
    let sink = std::sync::Arc::clone(&received);
    let _sub = session
        .declare_subscriber(format!("{}/telemetry", keys.0))
        .callback(move |s| {
            let item = (
                s.key_expr().as_str().to_string(),
                s.encoding().to_string(),
                s.payload().to_bytes().into_owned(),
            );
            sink.lock().expect("lock").push(item);
        })
        .wait()
        .expect("subscriber");
    let out = temp_dir("zenoh-client");
    let o = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args([
            "--quiet",
            "--max-duration",
            "120s",
            "--swap",
            "zenoh=builtin",
        ])
        .args(["--set", "sim.lockstep=true"])
        .args(["--set", &format!("zenoh.key_prefix=\"{}\"", keys.0)])
        .args(["--set", &format!("zenoh.peer_prefix=\"{}\"", keys.1)])
        .args(["--set", "zenoh.listen=[]"])
        .args([
            "--set",
            &format!(
                "zenoh.connect={}",
                toml_list(&format!("tcp/127.0.0.1:{port}"))
            ),
        ])
        .output()
        .expect("launcher runs");
    let s = summary(&out);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    assert_eq!(s["end_reason"], "goal_reached");
    let published = n(&counters(&s, "zenoh")["published"]["telemetry"]);
    let cycles = n(&counters(&s, "link")["cycles"]);
    // Every telemetry sample of the run was put: none missed, none dropped.
    assert_eq!(published, cycles + 1, "{s}");
    assert_eq!(counters(&s, "zenoh")["missed"], 0, "{s}");
    assert_eq!(counters(&s, "zenoh")["out_queue_full"], 0, "{s}");
    // The bridge's put is done when the run ends; the last samples may still be in flight.
    let deadline = Instant::now() + Duration::from_secs(20);
    while (received.lock().expect("lock").len() as u64) < published && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let got = received.lock().expect("lock").clone();
    // Decoded here from the documented layout (docs/zenoh.md), not by the bridge's codec:
    // 448 bytes, the header's cycle a u64 LE at offset 0, n_periods a u32 at offset 80.
    let mut cycles_seen = Vec::new();
    for (key, encoding, bytes) in &got {
        assert_eq!(key, &format!("{}/telemetry", keys.0));
        assert_eq!(encoding, "application/octet-stream;apfnav.Telemetry.v3");
        assert_eq!(bytes.len(), 448);
        let cycle = u64::from_le_bytes(bytes[0..8].try_into().expect("8 bytes"));
        let n_periods = u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes"));
        assert_eq!(n_periods, 13, "the paper's 13 PI periods per cycle");
        cycles_seen.push(cycle);
    }
    // Reliable and in order: every sample put, each cycle once.
    assert_eq!(got.len() as u64, published, "{cycles_seen:?}");
    assert!(
        cycles_seen.windows(2).all(|w| w[1] == w[0] + 1),
        "{cycles_seen:?}"
    );
}

fn kill(child: &mut Child) {
    // SAFETY: kill(2) on the pid of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGKILL) };
    let _ = child.wait();
}

#[test]
fn killing_the_remote_planners_launcher_stops_the_robot_and_ends_the_run_as_a_fault() {
    let (port, keys) = (free_port(), prefixes());
    let (robot_out, planner_out) = (temp_dir("zenoh-kill-robot"), temp_dir("zenoh-kill-planner"));
    // Clocked (not lockstep), ten times real time: the link's cycle goes on without setpoints.
    let sets = ["sim.time_scale=10"];
    let mut planner = planner_host(&planner_out, port, &keys, &sets)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("planner host starts");
    let robot = robot_host(&robot_out, port, &keys, &sets)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("robot host starts");
    wait_running(&robot_out, 10);
    // The planner's host dies with its children (PR_SET_PDEATHSIG): no goodbye on Zenoh.
    kill(&mut planner);
    let robot = robot.wait_with_output().expect("robot host ends");
    let s = summary(&robot_out);
    assert_eq!(s["end_reason"], "fault", "{}", describe(&robot));
    assert_eq!(robot.status.code(), Some(3), "{}", describe(&robot));
    let events = s["events"].to_string();
    assert!(events.contains("planner (remote) silent"), "{events}");
    // The link's watchdog stopped the wheels before the launcher's stop command.
    assert!(n(&s["watchdog_cycles_seen"]) > 0, "{s}");
    assert!(n(&counters(&s, "link")["watchdog_trips"]) > 0, "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
    // What the killed launcher left (its namespace) is removed by `apf-nav clean`.
    let clean = Command::new(EXE).arg("clean").output().expect("clean runs");
    assert!(clean.status.success(), "{}", describe(&clean));
}

#[test]
fn a_non_loopback_endpoint_or_a_remote_slot_without_the_bridge_is_refused() {
    let validate = |file: &str, flags: &[&str]| {
        let o = Command::new(EXE)
            .arg("validate")
            .arg(repo().join(file))
            .args(flags)
            .output()
            .expect("validate runs");
        (o.status.code(), describe(&o))
    };
    let (code, text) = validate(
        "launch.toml",
        &[
            "--swap",
            "zenoh=builtin",
            "--set",
            "zenoh.listen=[\"tcp/0.0.0.0:7447\"]",
        ],
    );
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("zenoh.listen") && text.contains("allow_remote"),
        "{text}"
    );
    let (code, text) = validate(
        "launch.toml",
        &[
            "--swap",
            "zenoh=builtin",
            "--set",
            "zenoh.listen=[\"tcp/0.0.0.0:7447\"]",
            "--set",
            "zenoh.allow_remote=true",
        ],
    );
    assert_eq!(code, Some(0), "{text}");
    let (code, text) = validate("launch.toml", &["--swap", "planner=remote"]);
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("planner.impl") && text.contains("zenoh.impl"),
        "{text}"
    );
    let (code, text) = validate("launch-remote-planner.toml", &[]);
    assert_eq!(code, Some(0), "{text}");
}

/// A peer session of the test's own, connecting to the robot host's bridge on `port`.
fn peer_session(port: u16) -> zenoh::Session {
    let mut config = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", "[]".into()),
        (
            "connect/endpoints",
            toml_list(&format!("tcp/127.0.0.1:{port}")),
        ),
        ("scouting/multicast/enabled", "false".into()),
    ] {
        config.insert_json5(k, &v).expect("peer config");
    }
    zenoh::open(config).wait().expect("peer session")
}

/// A setpoint as docs/zenoh.md lays it out: the header's cycle at 0, zero wheels, `state` at
/// 144 (1 = goal reached).
fn setpoint_bytes(cycle: u64, state: u32) -> Vec<u8> {
    let mut b = vec![0u8; 152];
    b[0..8].copy_from_slice(&cycle.to_le_bytes());
    b[144..148].copy_from_slice(&state.to_le_bytes());
    b
}

/// A rogue planner host: announces itself as the robot's peer and answers the poses it gets
/// with `answer(pose's cycle, answers so far)`, until the robot's host stops publishing poses.
/// Returns how many setpoints it put.
fn rogue_planner(
    port: u16,
    keys: &(String, String),
    mut answer: impl FnMut(u64, u64) -> Option<Vec<u8>>,
) -> u64 {
    let session = peer_session(port);
    let _token = session
        .liveliness()
        .declare_token(format!("{}/bridge_alive", keys.1))
        .wait()
        .expect("token");
    let poses = session
        .declare_subscriber(format!("{}/pose", keys.0))
        .wait()
        .expect("pose subscriber");
    let encoding =
        zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM.with_schema("apfnav.SetpointSample.v1");
    let mut sent = 0;
    while let Ok(Some(pose)) = poses.recv_timeout(Duration::from_secs(10)) {
        let bytes = pose.payload().to_bytes();
        let cycle = u64::from_le_bytes(bytes[0..8].try_into().expect("a pose's cycle"));
        if let Some(setpoint) = answer(cycle, sent) {
            session
                .put(format!("{}/setpoint", keys.1), setpoint)
                .encoding(encoding.clone())
                .wait()
                .expect("put");
            sent += 1;
        }
    }
    sent
}

/// With the planner remote, a peer that says "goal reached" 3.5 m from the goal does not end
/// the run as a success: the robot host judges the claim on its own pose estimate against the
/// precision circle, says so in the events, and ends the run on its own verdict (here the
/// peer then falls silent: a fault, the robot stopped).
#[test]
fn a_remote_goal_reached_far_from_the_goal_is_not_a_success() {
    let (port, keys) = (free_port(), prefixes());
    let out = temp_dir("zenoh-false-goal");
    let robot = robot_host(&out, port, &keys, &["sim.time_scale=10"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("robot host starts");
    // One setpoint, for the third pose's cycle, saying the goal is reached.
    let sent = rogue_planner(port, &keys, |cycle, sent| {
        (cycle >= 2 && sent == 0).then(|| setpoint_bytes(cycle, 1))
    });
    let robot = robot.wait_with_output().expect("robot host ends");
    let s = summary(&out);
    assert_eq!(sent, 1, "{}", describe(&robot));
    assert_eq!(n(&counters(&s, "zenoh")["received"]["setpoint"]), 1, "{s}");
    assert_ne!(s["end_reason"], "goal_reached", "{}", describe(&robot));
    assert_eq!(s["reached"], false, "{s}");
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert_eq!(robot.status.code(), Some(3), "{}", describe(&robot));
    let events = s["events"].to_string();
    assert!(
        events.contains("verdict disagreement") && events.contains("said goal_reached"),
        "{events}"
    );
    assert!(s["goal_error_m"].as_f64().expect("goal error") > 3.0, "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
}

/// A peer answering every pose with a setpoint stamped a million cycles ahead of the link's
/// answers none of them: the robot host measures the planner's silence by arrival against its
/// own link's cycles, so the run ends promptly as a fault (not at `max_duration` as a
/// timeout), the robot stopped.
#[test]
fn remote_setpoints_stamped_ahead_of_the_link_are_silence() {
    let (port, keys) = (free_port(), prefixes());
    let out = temp_dir("zenoh-ahead");
    let robot = robot_host(&out, port, &keys, &["sim.time_scale=10"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("robot host starts");
    let sent = rogue_planner(port, &keys, |cycle, _| {
        Some(setpoint_bytes(cycle + 1_000_000, 0))
    });
    let robot = robot.wait_with_output().expect("robot host ends");
    let s = summary(&out);
    assert!(sent > 0, "{}", describe(&robot));
    assert!(n(&counters(&s, "zenoh")["received"]["setpoint"]) > 0, "{s}");
    assert_eq!(s["end_reason"], "fault", "{}", describe(&robot));
    assert_eq!(robot.status.code(), Some(3), "{}", describe(&robot));
    let events = s["events"].to_string();
    assert!(events.contains("planner (remote) silent"), "{events}");
    assert!(!events.contains("max duration"), "{events}");
    assert_eq!(s["robot_stopped"], true, "{s}");
}

/// A rogue "planner host": announces itself as the robot's peer and answers each pose with
/// setpoints the robot's bridge must refuse (a NaN speed, a wrong schema, a wrong size), and
/// tries a Stop command and a pose, which it must never even subscribe to.
#[test]
fn setpoints_from_zenoh_that_fail_the_checks_never_reach_the_link() {
    let (port, keys) = (free_port(), prefixes());
    let mut config = zenoh::Config::default();
    for (k, v) in [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", "[]".into()),
        (
            "connect/endpoints",
            toml_list(&format!("tcp/127.0.0.1:{port}")),
        ),
        ("scouting/multicast/enabled", "false".into()),
    ] {
        config.insert_json5(k, &v).expect("rogue config");
    }
    let out = temp_dir("zenoh-rogue");
    let robot = robot_host(&out, port, &keys, &["sim.time_scale=10"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("robot host starts");
    let session = zenoh::open(config).wait().expect("rogue session");
    let _token = session
        .liveliness()
        .declare_token(format!("{}/bridge_alive", keys.1))
        .wait()
        .expect("token");
    let poses = session
        .declare_subscriber(format!("{}/pose", keys.0))
        .wait()
        .expect("pose subscriber");
    let setpoint_key = format!("{}/setpoint", keys.1);
    let schema = zenoh::bytes::Encoding::APPLICATION_OCTET_STREAM;
    let good_schema = schema.clone().with_schema("apfnav.SetpointSample.v1");
    let mut nan = vec![0u8; 152];
    nan[80..88].copy_from_slice(&f64::NAN.to_le_bytes()); // wheels.right_rad_s
    let mut sent = 0;
    while let Ok(Some(_pose)) = poses.recv_timeout(Duration::from_secs(10)) {
        let put = |bytes: &[u8], encoding: &zenoh::bytes::Encoding| {
            session
                .put(&setpoint_key, bytes)
                .encoding(encoding.clone())
                .wait()
                .expect("put");
        };
        put(&nan, &good_schema);
        put(
            &[0u8; 152],
            &schema.clone().with_schema("apfnav.SetpointSample.v0"),
        );
        put(&[0u8; 100], &good_schema);
        for key in ["command", "pose"] {
            session
                .put(format!("{}/{key}", keys.1), vec![0u8; 88])
                .wait()
                .expect("put");
        }
        sent += 1;
    }
    let robot = robot.wait_with_output().expect("robot host ends");
    let s = summary(&out);
    assert!(
        sent > 0,
        "no pose reached the rogue peer: {}",
        describe(&robot)
    );
    assert_eq!(s["end_reason"], "fault", "{}", describe(&robot));
    assert_eq!(robot.status.code(), Some(3));
    let z = counters(&s, "zenoh");
    assert_eq!(n(&z["received"]["setpoint"]), 0, "{z}");
    assert_eq!(n(&z["received"]["command"]), 0, "{z}");
    assert_eq!(n(&z["received"]["pose"]), 0, "{z}");
    // Each answer was one NaN, one wrong schema, one wrong size, all refused and counted (the
    // answers to the last poses may come after the robot's bridge stopped).
    let (invalid, format) = (n(&z["refused_invalid"]), n(&z["refused_format"]));
    assert!(invalid >= 1 && format >= 2, "{z}");
    assert!(invalid <= sent && invalid + format <= 3 * sent, "{z}");
    // Nothing reached the link: it drove on no setpoint, and its watchdog held the robot.
    assert_eq!(n(&counters(&s, "link")["rejected_setpoints"]), 0, "{s}");
    assert!(n(&s["watchdog_cycles_seen"]) > 0, "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    assert!(
        s["events"].to_string().contains("planner (remote) silent"),
        "{s}"
    );
}

/// A remote slot waits for its peer (`peer_timeout`, at most 10 min) within the run's
/// `max_duration`: with no peer and a 2 s limit, start-up ends at the limit, naming it.
#[test]
fn a_remote_slot_waiting_for_its_peer_cannot_outlast_max_duration() {
    let (port, keys) = (free_port(), prefixes());
    let out = temp_dir("zenoh-no-peer");
    let mut robot = robot_host_within(&out, port, &keys, &["zenoh.peer_timeout=\"10m\""], "2s")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("robot host starts");
    // Only a guard against a hang (the peer wait is 10 min): the limit under test is 2 s.
    let guard = Instant::now() + Duration::from_secs(120);
    while robot.try_wait().expect("wait").is_none() {
        if Instant::now() > guard {
            kill(&mut robot);
            panic!("start-up outlasted max_duration");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = robot.wait_with_output().expect("output");
    assert_eq!(o.status.code(), Some(3), "{}", describe(&o));
    let text = describe(&o);
    assert!(
        text.contains("max_duration (2s) ran out during start-up"),
        "{text}"
    );
    let (code, text) = {
        let o = Command::new(EXE)
            .arg("validate")
            .arg(repo().join("launch.toml"))
            .args([
                "--swap",
                "zenoh=builtin",
                "--set",
                "zenoh.peer_timeout=\"1000000h\"",
            ])
            .output()
            .expect("validate runs");
        (o.status.code(), describe(&o))
    };
    assert_eq!(code, Some(1), "{text}");
    assert!(
        text.contains("peer_timeout") && text.contains("at most 600 s"),
        "{text}"
    );
}

/// A goal request as docs/zenoh.md lays it out (136 bytes): id @80, source @88 (3 = Zenoh),
/// mode @92 (0 = replace), x_m @96, y_m @104, heading_rad @112, has_heading @120,
/// precision_m @128.
fn goal_bytes(id: u64, source: u32, x_m: f64, y_m: f64) -> Vec<u8> {
    let mut b = vec![0u8; 136];
    b[80..88].copy_from_slice(&id.to_le_bytes());
    b[88..92].copy_from_slice(&source.to_le_bytes());
    b[96..104].copy_from_slice(&x_m.to_le_bytes());
    b[104..112].copy_from_slice(&y_m.to_le_bytes());
    b
}

/// A goal state as docs/zenoh.md lays it out (136 bytes): (id @80, state @92, refusal @96).
fn goal_status_fields(b: &[u8]) -> (u64, u32, u32) {
    assert_eq!(b.len(), 136, "a GoalStatusSample");
    let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
    (
        u64::from_le_bytes(b[80..88].try_into().expect("8 bytes")),
        u32_at(92),
        u32_at(96),
    )
}

const GOAL_ENCODING: &str = "application/octet-stream;apfnav.GoalSample.v1";

/// A real-time run (about 30 s) with the bridge listening on `port`, on its own namespace.
fn goal_run(out: &Path, port: u16, keys: &(String, String), ns: &str, goals: bool) -> Child {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--max-duration", "120s", "--namespace", ns])
        .args(["--swap", "zenoh=builtin"])
        .args(["--set", &format!("zenoh.key_prefix=\"{}\"", keys.0)])
        .args(["--set", &format!("zenoh.peer_prefix=\"{}\"", keys.1)])
        .args([
            "--set",
            &format!(
                "zenoh.listen={}",
                toml_list(&format!("tcp/127.0.0.1:{port}"))
            ),
        ]);
    if goals {
        c.arg("--goals");
    }
    c.stdout(Stdio::null()).stderr(Stdio::null());
    c.spawn().expect("launcher starts")
}

/// The test's peer, once the run's bridge is there (its liveliness token is declared after its
/// subscribers), with the goal states it hears.
fn goal_peer(port: u16, keys: &(String, String)) -> (zenoh::Session, Received) {
    let session = peer_session(port);
    let alive = format!("{}/bridge_alive", keys.0);
    let deadline = Instant::now() + Duration::from_secs(60);
    'wait: loop {
        assert!(Instant::now() < deadline, "the bridge never appeared");
        let replies = session.liveliness().get(&alive).wait().expect("liveliness");
        while let Ok(r) = replies.recv() {
            if r.result().is_ok() {
                break 'wait;
            }
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let heard: Received = Default::default();
    let sink = std::sync::Arc::clone(&heard);
    session
        .declare_subscriber(format!("{}/goal_status", keys.0))
        .callback(move |s| {
            let item = (
                s.key_expr().as_str().to_string(),
                s.encoding().to_string(),
                s.payload().to_bytes().into_owned(),
            );
            sink.lock().expect("lock").push(item);
        })
        .background()
        .wait()
        .expect("goal_status subscriber");
    (session, heard)
}

fn put(session: &zenoh::Session, key: &str, encoding: &str, bytes: Vec<u8>) {
    session
        .put(key, bytes)
        .encoding(zenoh::bytes::Encoding::from(encoding))
        .wait()
        .expect("put");
}

/// The stand-in mission's mark on its states: the run's own planner answers the same goals,
/// and these tests read only the stand-in's states and the refusals.
const STAND_IN_ERROR_M: f64 = 1.25;

/// Waits until `heard` holds `n` goal states that are refusals or the stand-in's; returns
/// (id, state, refusal) of each.
fn goal_states(heard: &Received, n: usize) -> Vec<(u64, u32, u32)> {
    use shared_types::GoalState;
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        let got: Vec<(u64, u32, u32)> = heard
            .lock()
            .expect("lock")
            .iter()
            .map(|(_, encoding, b)| {
                assert_eq!(
                    encoding,
                    "application/octet-stream;apfnav.GoalStatusSample.v2"
                );
                let error = f64::from_le_bytes(b[120..128].try_into().expect("8 bytes"));
                (goal_status_fields(b), error)
            })
            .filter(|((_, state, _), error)| {
                *state == GoalState::Refused as u32 || *error == STAND_IN_ERROR_M
            })
            .map(|(fields, _)| fields)
            .collect();
        if got.len() >= n {
            return got;
        }
        assert!(
            Instant::now() < deadline,
            "goal states heard: {}",
            got.len()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn namespace(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "{tag}{}_{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// The run's bus, once the bridge is on it (its reader of goal states is there).
fn bus_with_bridge(ns: &str) -> runtime::Bus {
    let bus = runtime::Bus::open(ns, "test-mission").expect("the run's bus");
    let deadline = Instant::now() + Duration::from_secs(60);
    while bus
        .subscriber_count::<shared_types::GoalStatusSample>()
        .expect("count")
        == 0
    {
        assert!(Instant::now() < deadline, "the bridge never joined the bus");
        std::thread::sleep(Duration::from_millis(20));
    }
    bus
}

#[test]
fn goals_from_a_zenoh_peer_reach_the_bus_checked_and_the_runs_goal_states_reach_the_peer() {
    use shared_types::{GoalRefusal, GoalSample, GoalState, GoalStatusSample};
    let (port, keys, ns) = (free_port(), prefixes(), namespace("zg"));
    let out = temp_dir("zenoh-goals");
    let mut child = goal_run(&out, port, &keys, &ns, true);
    wait_running(&out, 1);
    // The test stands in for the mission: it reads `goal` and answers on `goal_status`.
    let bus = bus_with_bridge(&ns);
    let goals_in = bus.input::<GoalSample>(64).expect("goal input");
    let mut status_out = bus.output::<GoalStatusSample>().expect("status output");
    let (peer, heard) = goal_peer(port, &keys);
    let key = format!("{}/goal", keys.0);

    put(&peer, &key, GOAL_ENCODING, goal_bytes(11, 3, 2.0, 1.0));
    put(
        &peer,
        &key,
        GOAL_ENCODING,
        goal_bytes(12, 3, 2.0, 1.0)[..100].to_vec(),
    );
    put(
        &peer,
        &key,
        "application/octet-stream;apfnav.Other.v1",
        goal_bytes(13, 3, 2.0, 1.0),
    );
    put(&peer, &key, GOAL_ENCODING, goal_bytes(14, 3, f64::NAN, 1.0));
    put(&peer, &key, GOAL_ENCODING, goal_bytes(15, 1, 2.0, 1.0));
    put(&peer, &key, GOAL_ENCODING, goal_bytes(16, 3, 0.5, 0.25));
    // Only the two valid requests entered the run, whole and in order.
    let deadline = Instant::now() + Duration::from_secs(60);
    let mut got = Vec::new();
    while got.len() < 2 {
        assert!(Instant::now() < deadline, "goals on the bus: {got:?}");
        match goals_in.try_take().expect("receive") {
            Some(g) => got.push(g),
            None => std::thread::sleep(Duration::from_millis(10)),
        }
    }
    assert_eq!(
        got.iter().map(|g| (g.id, g.x_m, g.y_m)).collect::<Vec<_>>(),
        vec![(11, 2.0, 1.0), (16, 0.5, 0.25)]
    );
    assert_eq!(
        goals_in.try_take().expect("receive"),
        None,
        "nothing else came"
    );
    // The refusals were answered on goal_status, each with its reason, before any state of
    // the run (the bridge answers each request as it takes it).
    let refused = goal_states(&heard, 4);
    let refused_state = GoalState::Refused as u32;
    assert_eq!(
        refused,
        vec![
            (0, refused_state, GoalRefusal::Malformed as u32),
            (0, refused_state, GoalRefusal::Malformed as u32),
            (14, refused_state, GoalRefusal::NotFinite as u32),
            (15, refused_state, GoalRefusal::Malformed as u32),
        ]
    );
    // The run's own states go out on the same key.
    for (g, state) in got.iter().zip([GoalState::Preempted, GoalState::Active]) {
        status_out
            .publish(GoalStatusSample {
                id: g.id,
                source: g.source,
                state: state as u32,
                x_m: g.x_m,
                y_m: g.y_m,
                estimated_error_m: STAND_IN_ERROR_M,
                ..GoalStatusSample::default()
            })
            .expect("status");
    }
    let states = goal_states(&heard, 6);
    assert_eq!(
        states[4..],
        [
            (11, GoalState::Preempted as u32, 0),
            (16, GoalState::Active as u32, 0)
        ]
    );
    drop((goals_in, status_out, bus, peer));

    let status = child.wait().expect("launcher exits");
    let s = summary(&out);
    assert!(status.success(), "{status}: {s}");
    // The run's planner took goal 16 (0.5, 0.25), the last request, and reached it.
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    let c = &counters(&s, "zenoh")["goals"];
    assert_eq!(n(&c["received"]), 2, "{c}");
    assert_eq!(n(&c["refused_format"]), 2, "{c}");
    assert_eq!(n(&c["refused_invalid"]), 2, "{c}");
    assert_eq!(n(&c["refused_not_accepted"]), 0, "{c}");
    // The 4 refusals and the stand-in's 2 states, and the run's own planner's states of the
    // same goals (it answers them too).
    assert!(n(&c["statuses_published"]) >= 6, "{c}");
}

#[test]
fn without_accept_goals_a_zenoh_goal_is_refused_counted_and_never_enters_the_run() {
    use shared_types::{GoalRefusal, GoalSample, GoalState};
    let (port, keys, ns) = (free_port(), prefixes(), namespace("zn"));
    let out = temp_dir("zenoh-no-goals");
    let mut child = goal_run(&out, port, &keys, &ns, false);
    wait_running(&out, 1);
    let bus = bus_with_bridge(&ns);
    assert_eq!(
        bus.publisher_count::<GoalSample>().expect("count"),
        0,
        "the bridge is no publisher of goals"
    );
    drop(bus);
    let (peer, heard) = goal_peer(port, &keys);
    put(
        &peer,
        &format!("{}/goal", keys.0),
        GOAL_ENCODING,
        goal_bytes(21, 3, 2.0, 1.0),
    );
    assert_eq!(
        goal_states(&heard, 1),
        vec![(
            21,
            GoalState::Refused as u32,
            GoalRefusal::NotAccepted as u32
        )]
    );
    drop(peer);
    let status = child.wait().expect("launcher exits");
    let s = summary(&out);
    assert!(status.success(), "{status}: {s}");
    assert_eq!(s["end_reason"], "goal_reached", "the run unchanged");
    let c = &counters(&s, "zenoh")["goals"];
    assert_eq!(n(&c["refused_not_accepted"]), 1, "{c}");
    assert_eq!(n(&c["received"]), 0, "{c}");
}

#[test]
fn goals_from_a_python_zenoh_peer_are_reached_preempted_and_refused_in_a_held_run() {
    let (port, keys) = (free_port(), prefixes());
    let out = temp_dir("zenoh-held");
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--max-duration", "300s", "--goals"])
        .args(["--swap", "zenoh=builtin"])
        .args(["--set", "mission.hold=true", "--set", "sim.time_scale=5"])
        .args(["--set", &format!("zenoh.key_prefix=\"{}\"", keys.0)])
        .args(["--set", &format!("zenoh.peer_prefix=\"{}\"", keys.1)])
        .args([
            "--set",
            &format!(
                "zenoh.listen={}",
                toml_list(&format!("tcp/127.0.0.1:{port}"))
            ),
        ])
        .stdout(Stdio::null());
    let mut child = c.spawn().expect("launcher starts");
    // The independent peer (PyPI eclipse-zenoh): a goal reached, one preempted by the next,
    // then a NaN, a point obstacle of the paper's and a point far outside, each refused with
    // its code (1 not finite, 3 inside an obstacle, 2 out of bounds) while the robot stays.
    let o = Command::new("python3")
        .arg(repo().join("tests/zenoh_goal_client.py"))
        .arg(format!("tcp/127.0.0.1:{port}"))
        .arg(&keys.0)
        .args([
            "reach:3.0,3.0",
            "preempt:3.5,0.5:3.5,3.0",
            "refuse:nan,1.0:1",
            "refuse:1.48,1.44:3",
            "refuse:20000.0,50.0:2",
        ])
        .output()
        .expect("python3 runs");
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    let ok = o.status.success();
    // SAFETY: a plain kill(2) of our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().expect("launcher exits");
    assert!(ok, "{}\n{stdout}", String::from_utf8_lossy(&o.stderr));
    let result: Value = serde_json::from_str(stdout.trim()).expect("the client's JSON line");
    for g in result["goals"].as_array().expect("goals") {
        if g["state"] == "reached" {
            let e = g["true_error_m"].as_f64().expect("true error");
            println!("goal {}: true error {e:.3} m", g["id"]);
            assert!(e <= 0.25, "{g}");
        }
    }
    let s = summary(&out);
    // The exit code is the last goal's outcome: reached (the refused ones never became goals).
    assert_eq!(status.code(), Some(0), "{s}");
    let goals = &counters(&s, "zenoh")["goals"];
    // The NaN is the bridge's to refuse; the obstacle and the bounds are the mission's.
    assert_eq!(n(&goals["received"]), 5, "{goals}");
    assert_eq!(n(&goals["refused_invalid"]), 1, "{goals}");
}

/// The route variant's route and map reach an independent peer (PyPI eclipse-zenoh, decoding
/// the documented layout): a sensed world, so the map changes as the scans see the walls.
#[test]
fn the_route_and_the_map_reach_a_python_zenoh_client() {
    let (port, keys) = (free_port(), prefixes());
    let out = temp_dir("zenoh-route");
    let ready = temp_dir("zenoh-route-ready").join("ready");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    // The client listens and subscribes first; the run's bridge connects to it.
    let client = Command::new("python3")
        .arg(repo().join("tests/zenoh_client.py"))
        .arg(&out)
        .arg(&endpoint)
        .arg(&ready)
        .arg(&keys.0)
        .arg("--route")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python3 runs");
    let deadline = Instant::now() + Duration::from_secs(60);
    while !ready.exists() {
        assert!(
            Instant::now() < deadline,
            "the Python client never got ready"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let o = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--max-duration", "300s"])
        .args(["--swap", "zenoh=builtin"])
        .args(["--set", "sim.lockstep=true"])
        .args(["--set", "scenario=\"scenarios/u_trap_sensed.toml\""])
        .args(["--set", "planner.variant=\"route\""])
        .args(["--set", &format!("zenoh.key_prefix=\"{}\"", keys.0)])
        .args(["--set", &format!("zenoh.peer_prefix=\"{}\"", keys.1)])
        .args(["--set", "zenoh.listen=[]"])
        .args(["--set", &format!("zenoh.connect={}", toml_list(&endpoint))])
        .output()
        .expect("launcher runs");
    let client = client.wait_with_output().expect("the client ends");
    let said = String::from_utf8_lossy(&client.stdout).to_string();
    let s = summary(&out);
    assert_eq!(o.status.code(), Some(0), "{}", describe(&o));
    assert!(
        client.status.success(),
        "{said}{}",
        String::from_utf8_lossy(&client.stderr)
    );
    println!("{}", said.trim());
    assert_eq!(s["end_reason"], "goal_reached");
    let lines = |name: &str| {
        std::fs::read_to_string(out.join("log").join(name))
            .map(|t| t.lines().count() as u64)
            .unwrap_or(0)
    };
    // Every route and map the planner published was put: as many as the logger logged.
    let published = &counters(&s, "zenoh")["published"];
    assert_eq!(n(&published["route"]), lines("route.jsonl"), "{published}");
    assert_eq!(n(&published["map"]), lines("map.jsonl"), "{published}");
    assert!(n(&published["map"]) >= 2, "{published}");
    assert_eq!(counters(&s, "zenoh")["out_queue_full"], 0, "{s}");
}
