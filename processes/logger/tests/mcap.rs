//! The logger records real iceoryx2 samples into run.mcap; an independent reader (the `mcap`
//! crate's linear and summary readers) gets them back.

use clap::Parser;
use logger::foxglove::{
    LASER_SCAN_SCHEMA_NAME, ODOMETRY_POSE_TOPIC, POSE_IN_FRAME_SCHEMA_NAME, SCAN_TOPIC,
    SCENE_TOPIC, SCENE_UPDATE_SCHEMA_NAME, TF_TOPIC, TRUE_POSE_TOPIC,
};
use logger::node::{run_with, Args, MCAP_FILE, WORLD_TOPIC};
use runtime::{Bus, Termination};
use shared_types::{
    services, Command, CycleReport, GoalSample, GoalStatusSample, PoseEstimate, PoseSample, Sample,
    ScanSample, SetpointSample, Stamp, Telemetry, STATUS_SIMULATED,
};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

static N: AtomicU32 = AtomicU32::new(0);

fn namespace() -> String {
    format!(
        "t{}x{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

fn scenario_file() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")
}

struct Logger {
    termination: Termination,
    thread: JoinHandle<Result<serde_json::Value, String>>,
}

fn start_logger(ns: &str, out: &Path, chunk_interval: &str) -> Logger {
    let scenario = scenario_file();
    let chunk_interval = format!("chunk_interval={chunk_interval}");
    let args = Args::try_parse_from([
        "logger".as_ref(),
        "--namespace".as_ref(),
        ns.as_ref(),
        "--out".as_ref(),
        out.as_os_str(),
        "--scenario".as_ref(),
        scenario.as_os_str(),
        "--launch-file".as_ref(),
        scenario.as_os_str(),
        "--set".as_ref(),
        chunk_interval.as_ref(),
    ] as [&std::ffi::OsStr; 11])
    .expect("arguments parse");
    let termination = Termination::manual();
    let t = termination.clone();
    let thread = std::thread::spawn(move || run_with(&args, &t).map_err(|e| e.to_string()));
    Logger {
        termination,
        thread,
    }
}

impl Logger {
    fn stop(self) -> serde_json::Value {
        self.termination.request();
        match self.thread.join() {
            Ok(Ok(v)) => v,
            Ok(Err(e)) => panic!("logger failed: {e}"),
            Err(_) => panic!("logger thread panicked"),
        }
    }
}

/// Waits until the logger subscribed to every service (samples sent before are not kept).
fn wait_for_logger(bus: &Bus, logger: &Logger) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let ready = [
            bus.subscriber_count::<Telemetry>(),
            bus.subscriber_count::<PoseEstimate>(),
            bus.subscriber_count::<SetpointSample>(),
            bus.subscriber_count::<CycleReport>(),
            bus.subscriber_count::<Command>(),
            bus.subscriber_count::<ScanSample>(),
            bus.subscriber_count::<GoalSample>(),
            bus.subscriber_count::<GoalStatusSample>(),
            bus.subscriber_count::<shared_types::RouteSample>(),
        ]
        .iter()
        .all(|c| matches!(c, Ok(n) if *n >= 1));
        if ready {
            return;
        }
        assert!(!logger.thread.is_finished(), "the logger stopped early");
        assert!(Instant::now() < deadline, "the logger did not subscribe");
        std::thread::sleep(Duration::from_millis(10));
    }
}

struct Publishers {
    telemetry: runtime::Output<Telemetry>,
    pose: runtime::Output<PoseEstimate>,
    setpoint: runtime::Output<SetpointSample>,
    report: runtime::Output<CycleReport>,
    command: runtime::Output<Command>,
    scan: runtime::Output<ScanSample>,
    goal: runtime::Output<GoalSample>,
    goal_status: runtime::Output<GoalStatusSample>,
    route: runtime::Output<shared_types::RouteSample>,
    map: runtime::Output<shared_types::MapSample>,
}

/// The route's map on Foxglove's 3D panel.
const MAP_TOPIC: &str = "/map";

fn stamped<T: Sample>(cycle: u64) -> T {
    let mut s = T::default();
    s.header_mut().cycle = cycle;
    for (i, stamp) in Stamp::ALL.iter().enumerate() {
        s.header_mut()
            .stamps
            .set(*stamp, 1_000_000 * cycle + 1000 * (i as u64 + 1));
    }
    s
}

/// A pose of cycle `c`, its heading running through all four quadrants.
fn pose_of(c: u64, offset: f64) -> PoseSample {
    PoseSample {
        x_m: 0.1 * c as f64 + offset,
        y_m: -0.05 * c as f64,
        theta_rad: -3.0 + 0.3 * c as f64 + offset,
    }
}

/// Messages per run of `cycles` cycles: 10 services, a `/scene` route line per route sample,
/// a `/map` grid per map sample, `/world`, `/scene`, `/odometry/pose` and
/// `/scan` per cycle, `/true/pose` per simulated (even) cycle.
fn expected_messages(cycles: u64) -> u64 {
    // One /odometry/pose per pose, one /true/pose per simulated telemetry (every other cycle).
    let poses = cycles + cycles / 2;
    // Each pose also moves its frame on /tf; every pose here is a trail point (the test's poses
    // carry no simulated status), and the trail is rewritten in /scene as it grows and once at
    // the end.
    let mut trail = logger::foxglove::Trail::new();
    let trail_writes = (0..poses).filter(|_| trail.push(0.0, 0.0)).count() as u64 + 1;
    // Each cycle's goal status makes its goal active: the current goal shown on /scene.
    let current_goal = cycles;
    let route_lines = cycles;
    let map_grids = cycles;
    10 * cycles
        + route_lines
        + map_grids
        + cycles
        + 1
        + 1
        + poses
        + poses
        + trail_writes
        + current_goal
}

impl Publishers {
    fn open(bus: &Bus) -> Self {
        Self {
            telemetry: bus.output().expect("output"),
            pose: bus.output().expect("output"),
            setpoint: bus.output().expect("output"),
            report: bus.output().expect("output"),
            command: bus.output().expect("output"),
            scan: bus.output().expect("output"),
            goal: bus.output().expect("output"),
            goal_status: bus.output().expect("output"),
            route: bus.output().expect("output"),
            map: bus.output().expect("output"),
        }
    }

    fn publish_cycles(&mut self, cycles: std::ops::Range<u64>) {
        for c in cycles {
            // Even cycles are simulated: they carry a true pose.
            let t = Telemetry {
                n_periods: 2,
                status: if c % 2 == 0 { STATUS_SIMULATED } else { 0 },
                true_pose: pose_of(c, 0.5),
                ..stamped(c)
            };
            self.telemetry.publish(t).expect("publish");
            self.pose
                .publish(PoseEstimate {
                    pose: pose_of(c, 0.0),
                    ..stamped(c)
                })
                .expect("publish");
            self.setpoint
                .publish(SetpointSample {
                    vortex_active: (c % 2) as u32,
                    ..stamped(c)
                })
                .expect("publish");
            self.report.publish(stamped(c)).expect("publish");
            let mut cmd: Command = stamped(c);
            // The command carries no publish stamp: its publish time is the log time.
            cmd.header.stamps = Default::default();
            self.command.publish(cmd).expect("publish");
            let mut scan = ScanSample {
                n_beams: 3,
                angle_increment_rad: 0.5,
                range_max_m: 4.0,
                ..stamped(c)
            };
            scan.ranges_m[..3].copy_from_slice(&[1.0, 2.0, shared_types::SCAN_NO_RETURN]);
            self.scan.publish(scan).expect("publish");
            self.goal
                .publish(GoalSample {
                    id: c + 1,
                    x_m: 1.0,
                    ..stamped(c)
                })
                .expect("publish");
            self.goal_status
                .publish(GoalStatusSample {
                    id: c + 1,
                    state: 1,
                    ..stamped(c)
                })
                .expect("publish");
            let mut route = shared_types::RouteSample {
                reason: shared_types::ROUTE_START,
                n_points: 2,
                ..stamped(c)
            };
            route.points[1] = shared_types::RoutePoint { x_m: 1.0, y_m: 1.0 };
            self.route.publish(route).expect("publish");
            let mut map = shared_types::MapSample {
                source: shared_types::MAP_SENSED,
                width: 2,
                height: 1,
                decimation: 1,
                cell_m: 0.02,
                ..stamped(c)
            };
            map.cells[..2].copy_from_slice(&[0, 100]);
            self.map.publish(map).expect("publish");
        }
    }
}

/// Messages of a (possibly truncated) file, read linearly up to the first unreadable record.
fn read_messages(bytes: &[u8]) -> (Vec<mcap::Message<'static>>, Option<String>) {
    let stream =
        mcap::MessageStream::new_with_options(bytes, mcap::read::Options::IgnoreEndMagic.into())
            .expect("the file starts with the MCAP magic");
    let mut messages = Vec::new();
    for m in stream {
        match m {
            Ok(m) => messages.push(m),
            Err(e) => return (messages, Some(e.to_string())),
        }
    }
    (messages, None)
}

fn by_topic(messages: &[mcap::Message<'static>]) -> BTreeMap<String, Vec<serde_json::Value>> {
    let mut out: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in messages {
        assert_eq!(m.channel.message_encoding, "json");
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("message is JSON");
        out.entry(m.channel.topic.clone()).or_default().push(v);
    }
    out
}

#[test]
fn every_sample_lands_in_run_mcap_with_its_schema_and_times() {
    const CYCLES: u64 = 20;
    let dir = tempfile::tempdir().expect("temp dir");
    let ns = namespace();
    let logger = start_logger(&ns, dir.path(), "1s");
    let bus = Bus::open(&ns, "test").expect("bus");
    wait_for_logger(&bus, &logger);
    let mut p = Publishers::open(&bus);
    p.publish_cycles(1..CYCLES + 1);
    std::thread::sleep(Duration::from_millis(300));
    let counters = logger.stop();
    drop((p, bus));
    Bus::remove_namespace_segment(&ns).expect("remove the namespace segment");
    assert_eq!(counters["telemetry"]["received"], CYCLES);
    assert_eq!(counters["command"]["missing"], 0);

    let bytes = std::fs::read(dir.path().join(MCAP_FILE)).expect("run.mcap exists");
    // A clean stop wrote the summary section.
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("summary present");
    let stats = summary.stats.as_ref().expect("statistics");
    assert_eq!(stats.message_count, expected_messages(CYCLES));
    assert_eq!(summary.attachment_indexes.len(), 2);
    // `run` (the CLI options) and `clock` (Unix minus monotonic time).
    assert_eq!(summary.metadata_indexes.len(), 2);
    let metas: Vec<_> = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).expect("metadata"))
        .collect();
    let meta = metas
        .iter()
        .find(|m| m.name == "run")
        .expect("run metadata");
    assert_eq!(meta.metadata.get("namespace"), Some(&ns));
    let clock = metas
        .iter()
        .find(|m| m.name == "clock")
        .expect("clock metadata");
    let offset: i128 = clock.metadata["unix_minus_monotonic_ns"]
        .parse()
        .expect("an integer offset");
    for schema in summary.schemas.values() {
        assert_eq!(schema.encoding, "jsonschema");
        let s: serde_json::Value = serde_json::from_slice(&schema.data).expect("schema JSON");
        assert!(s["properties"].is_object(), "{}: {s}", schema.name);
    }

    let (messages, error) = read_messages(&bytes);
    assert_eq!(error, None);
    let topics = by_topic(&messages);
    for service in services::ALL {
        let values = topics.get(service).map(Vec::as_slice).unwrap_or_default();
        assert_eq!(values.len() as u64, CYCLES, "{service}");
        let cycles: Vec<u64> = values
            .iter()
            .filter_map(|v| v["header"]["cycle"].as_u64())
            .collect();
        assert_eq!(cycles, (1..CYCLES + 1).collect::<Vec<_>>(), "{service}");
    }
    assert_eq!(topics[services::TELEMETRY][3]["n_periods"], 2);
    assert_eq!(topics[services::SETPOINT][3]["vortex_active"], 0);
    assert_eq!(topics[services::SETPOINT][4]["vortex_active"], 1);

    // Times and sequence numbers.
    for m in &messages {
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
        if [
            ODOMETRY_POSE_TOPIC,
            TRUE_POSE_TOPIC,
            SCENE_TOPIC,
            TF_TOPIC,
            SCAN_TOPIC,
            MAP_TOPIC,
        ]
        .contains(&m.channel.topic.as_str())
        {
            continue; // checked below
        }
        if m.channel.topic == WORLD_TOPIC {
            assert_eq!(v["obstacles"].as_array().map(Vec::len), Some(3));
            assert_eq!(v["goal"]["precision_radius_m"], 0.1);
            assert_eq!(v["obstacles"][0]["influence_radius_m"], 1.0);
            continue;
        }
        assert_eq!(Some(m.sequence as u64), v["header"]["seq"].as_u64());
        // Unix-epoch log times, within a minute of now (Foxglove shows the run when it ran).
        let now_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .expect("after 1970")
            .as_nanos() as u64;
        assert!(
            m.log_time.abs_diff(now_ns) < 60_000_000_000,
            "{}",
            m.log_time
        );
        let stamps = &v["header"]["stamps"]["ns"];
        let expected = match m.channel.topic.as_str() {
            services::TELEMETRY => stamps[Stamp::TelemetryPublished as usize].as_u64(),
            services::POSE => stamps[Stamp::OdometryPublished as usize].as_u64(),
            services::SETPOINT => stamps[Stamp::PlannerPublished as usize].as_u64(),
            services::CYCLE_REPORT => stamps[Stamp::SetpointApplied as usize].as_u64(),
            _ => None,
        };
        // The publisher's monotonic stamp, on the Unix clock of the file.
        let expected = expected.map(|ns| (ns as i128 + offset) as u64);
        let expected = expected.unwrap_or(m.log_time);
        assert_eq!(m.publish_time, expected, "{}", m.channel.topic);
    }

    // The derived messages of a cycle (poses, frames, scan) are logged and stamped at the
    // cycle's telemetry time, not at their receipt: they sort together, cycle by cycle.
    let mut derived_per_cycle: BTreeMap<u64, Vec<String>> = BTreeMap::new();
    for m in &messages {
        let topic = m.channel.topic.as_str();
        if ![ODOMETRY_POSE_TOPIC, TRUE_POSE_TOPIC, TF_TOPIC, SCAN_TOPIC].contains(&topic) {
            continue;
        }
        let since = m.log_time as i128 - offset - 1000;
        assert_eq!(
            since % 1_000_000,
            0,
            "{topic} logged at {}, not at a cycle's telemetry time",
            m.log_time
        );
        let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
        let t = &v["timestamp"];
        let stamp =
            t["sec"].as_u64().unwrap_or(0) * 1_000_000_000 + t["nsec"].as_u64().unwrap_or(0);
        assert_eq!(stamp, m.log_time, "{topic}: its stamp is its log time");
        derived_per_cycle
            .entry((since / 1_000_000) as u64)
            .or_default()
            .push(topic.to_string());
    }
    assert_eq!(
        derived_per_cycle.keys().copied().collect::<Vec<_>>(),
        (1..CYCLES + 1).collect::<Vec<_>>()
    );
    for (c, topics) in &derived_per_cycle {
        let n = |t: &str| topics.iter().filter(|x| *x == t).count();
        let simulated = usize::from(c % 2 == 0);
        assert_eq!(
            (
                n(ODOMETRY_POSE_TOPIC),
                n(TRUE_POSE_TOPIC),
                n(TF_TOPIC),
                n(SCAN_TOPIC)
            ),
            (1, simulated, 1 + simulated, 1),
            "cycle {c}: {topics:?}"
        );
    }

    // The Foxglove channels: schema names, one pose per PoseEstimate, one true pose per
    // simulated telemetry sample, one scene.
    let schema_of = |topic: &str| -> (String, String) {
        let c = summary
            .channels
            .values()
            .find(|c| c.topic == topic)
            .unwrap_or_else(|| panic!("no channel {topic}"));
        let s = c.schema.as_ref().expect("a schema");
        (s.name.clone(), s.encoding.clone())
    };
    let pose_schema = (
        POSE_IN_FRAME_SCHEMA_NAME.to_string(),
        "jsonschema".to_string(),
    );
    assert_eq!(schema_of(ODOMETRY_POSE_TOPIC), pose_schema);
    assert_eq!(schema_of(TRUE_POSE_TOPIC), pose_schema);
    assert_eq!(
        schema_of(SCENE_TOPIC),
        (
            SCENE_UPDATE_SCHEMA_NAME.to_string(),
            "jsonschema".to_string()
        )
    );
    let count = |topic: &str| topics.get(topic).map_or(0, Vec::len) as u64;
    assert_eq!(count(ODOMETRY_POSE_TOPIC), CYCLES);
    assert_eq!(count(TRUE_POSE_TOPIC), CYCLES / 2);
    // The world once, then the trail as it grows and at the end, each goal made active and each route's line.
    let poses = CYCLES + CYCLES / 2;
    let mut trail = logger::foxglove::Trail::new();
    let trail_writes = (0..poses).filter(|_| trail.push(0.0, 0.0)).count() as u64 + 1;
    assert_eq!(count(SCENE_TOPIC), 1 + trail_writes + 2 * CYCLES);
    let current_goals = topics[SCENE_TOPIC]
        .iter()
        .filter(|v| v["entities"][0]["id"] == "current_goal")
        .count() as u64;
    assert_eq!(current_goals, CYCLES);
    let route_lines = topics[SCENE_TOPIC]
        .iter()
        .filter(|m| m["entities"][0]["id"] == logger::foxglove::ROUTE_ID)
        .count() as u64;
    assert_eq!(route_lines, CYCLES);
    // Each map sample as a foxglove.Grid, its cells as they were published.
    assert_eq!(schema_of(MAP_TOPIC).0, "foxglove.Grid");
    assert_eq!(count(MAP_TOPIC), CYCLES);
    assert_eq!(topics[MAP_TOPIC][0]["column_count"], 2);
    assert_eq!(topics[MAP_TOPIC][0]["data"], "AGQ=", "cells 0 and 100");
    assert_eq!(
        schema_of(TF_TOPIC).0,
        logger::foxglove::FRAME_TRANSFORM_SCHEMA_NAME
    );
    // One frame per pose: base_link from the true pose, base_link_estimate from odometry.
    assert_eq!(count(TF_TOPIC), poses);
    let frames = |child: &str| {
        topics[TF_TOPIC]
            .iter()
            .filter(|v| v["child_frame_id"] == child && v["parent_frame_id"] == "world")
            .count() as u64
    };
    assert_eq!(frames(logger::foxglove::BASE_LINK), CYCLES / 2);
    // One LaserScan per scan sample, in the true robot's frame, no return as range 0.
    assert_eq!(schema_of(SCAN_TOPIC).0, LASER_SCAN_SCHEMA_NAME);
    assert_eq!(count(SCAN_TOPIC), CYCLES);
    for v in &topics[SCAN_TOPIC] {
        assert_eq!(v["frame_id"], logger::foxglove::BASE_LINK);
        assert_eq!(v["ranges"], serde_json::json!([1.0, 2.0, 0.0]));
    }
    assert_eq!(frames(logger::foxglove::BASE_LINK_ESTIMATE), CYCLES);
    let check_pose = |v: &serde_json::Value, expected: PoseSample| {
        assert_eq!(v["frame_id"], "world");
        assert!(v["timestamp"]["sec"].as_u64().is_some());
        assert!(v["timestamp"]["nsec"]
            .as_u64()
            .is_some_and(|n| n < 1_000_000_000));
        let p = &v["pose"]["position"];
        // serde_json's default float parsing may be off by one ulp.
        let near = |k: &str, e: f64| p[k].as_f64().is_some_and(|x| (x - e).abs() < 1e-12);
        assert!(near("x", expected.x_m) && near("y", expected.y_m), "{p}");
        assert_eq!(p["z"].as_f64(), Some(0.0));
        let q = &v["pose"]["orientation"];
        let f = |k: &str| q[k].as_f64().expect("a number");
        let norm = (f("x").powi(2) + f("y").powi(2) + f("z").powi(2) + f("w").powi(2)).sqrt();
        assert!((norm - 1.0).abs() < 1e-9, "{q}");
        assert_eq!((f("x"), f("y")), (0.0, 0.0));
        let theta = 2.0 * f("z").atan2(f("w"));
        let d = (theta - expected.theta_rad).rem_euclid(std::f64::consts::TAU);
        assert!(
            d.min(std::f64::consts::TAU - d) < 1e-9,
            "{theta} vs {expected:?}"
        );
    };
    for (i, v) in topics[ODOMETRY_POSE_TOPIC].iter().enumerate() {
        check_pose(v, pose_of(i as u64 + 1, 0.0));
    }
    for (i, v) in topics[TRUE_POSE_TOPIC].iter().enumerate() {
        check_pose(v, pose_of(2 * (i as u64 + 1), 0.5));
    }
    let entity = &topics[SCENE_TOPIC][0]["entities"][0];
    assert_eq!(entity["frame_id"], "world");
    assert_eq!(entity["id"], "world");
    assert_eq!(
        entity["cylinders"].as_array().map(Vec::len),
        Some(2 * 3 + 1)
    );
    assert_eq!(entity["spheres"].as_array().map(Vec::len), Some(1));
    assert_eq!(entity["cylinders"][1]["size"]["x"], 2.0);
    assert_eq!(entity["cylinders"][1]["color"]["a"], 0.15);

    // The JSON Lines files are still written.
    let jsonl = std::fs::read_to_string(dir.path().join("log/telemetry.jsonl")).expect("jsonl");
    assert_eq!(jsonl.lines().count() as u64, CYCLES);
}

#[test]
fn a_file_cut_after_a_complete_chunk_keeps_that_chunks_messages() {
    let dir = tempfile::tempdir().expect("temp dir");
    let ns = namespace();
    let logger = start_logger(&ns, dir.path(), "100ms");
    let bus = Bus::open(&ns, "test").expect("bus");
    wait_for_logger(&bus, &logger);
    let mut p = Publishers::open(&bus);
    // Three batches, each older than the chunk interval before the next: several chunks.
    for batch in 0..3u64 {
        p.publish_cycles(1 + 10 * batch..11 + 10 * batch);
        std::thread::sleep(Duration::from_millis(400));
    }
    logger.stop();
    drop((p, bus));
    Bus::remove_namespace_segment(&ns).expect("remove the namespace segment");
    let bytes = std::fs::read(dir.path().join(MCAP_FILE)).expect("run.mcap exists");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary readable")
        .expect("summary present");
    let mut chunks = summary.chunk_indexes.clone();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    assert!(chunks.len() >= 3, "{} chunks", chunks.len());

    // What a SIGKILL during the last chunk's write leaves: every chunk before it, then part of it.
    let last = &chunks[chunks.len() - 1];
    let cut = (last.chunk_start_offset + last.chunk_length / 2) as usize;
    let count = |c: &mcap::records::ChunkIndex| -> usize {
        if c.message_index_offsets.is_empty() {
            return 0; // a chunk of channel records only
        }
        summary
            .read_message_indexes(&bytes, c)
            .expect("message indexes")
            .values()
            .map(Vec::len)
            .sum()
    };
    let expected: usize = chunks[..chunks.len() - 1].iter().map(count).sum();
    let in_last = count(last);
    assert!(expected > 0 && in_last > 0);

    let (messages, error) = read_messages(&bytes[..cut]);
    assert!(error.is_some(), "the cut must show as an incomplete record");
    assert_eq!(messages.len(), expected);
    let topics = by_topic(&messages);
    // The first batch (cycles 1-10) of every service is in the complete chunks.
    for service in services::ALL {
        let cycles: Vec<u64> = topics
            .get(service)
            .map(Vec::as_slice)
            .unwrap_or_default()
            .iter()
            .filter_map(|v| v["header"]["cycle"].as_u64())
            .collect();
        assert!(
            cycles.starts_with(&(1..11).collect::<Vec<_>>()),
            "{service}: {cycles:?}"
        );
    }
    assert!(
        mcap::Summary::read(&bytes[..cut]).is_err()
            || matches!(mcap::Summary::read(&bytes[..cut]), Ok(None)),
        "a cut file has no summary"
    );

    // Cut exactly at the end of the second-to-last chunk: the same messages, read cleanly up
    // to the end of the data.
    let (messages, _) = read_messages(&bytes[..last.chunk_start_offset as usize]);
    assert_eq!(messages.len(), expected);
}

/// The real process: SIGTERM ends it with the summary written; SIGKILL leaves every chunk
/// flushed before the kill readable.
#[test]
fn the_process_finishes_on_sigterm_and_survives_sigkill() {
    for signal in ["TERM", "KILL"] {
        let dir = tempfile::tempdir().expect("temp dir");
        let ns = namespace();
        let scenario = scenario_file();
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_logger"))
            .args(["--namespace", &ns, "--set", "chunk_interval=200ms", "--out"])
            .arg(dir.path())
            .arg("--scenario")
            .arg(&scenario)
            .spawn()
            .expect("logger starts");
        let bus = Bus::open(&ns, "test").expect("bus");
        let deadline = Instant::now() + Duration::from_secs(10);
        while !matches!(bus.subscriber_count::<Command>(), Ok(n) if n >= 1) {
            assert!(Instant::now() < deadline, "the logger did not subscribe");
            assert!(
                child.try_wait().ok().flatten().is_none(),
                "the logger exited"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut p = Publishers::open(&bus);
        p.publish_cycles(1..16);
        // Longer than the chunk interval plus a wake-up period.
        std::thread::sleep(Duration::from_millis(700));
        let status = std::process::Command::new("kill")
            .arg(format!("-{signal}"))
            .arg(child.id().to_string())
            .status()
            .expect("kill runs");
        assert!(status.success());
        let exit = child.wait().expect("logger exits");
        // What a killed logger left in shared memory, then the namespace itself.
        bus.cleanup_dead_nodes();
        drop((p, bus));
        Bus::remove_namespace_segment(&ns).expect("remove the namespace segment");
        let bytes = std::fs::read(dir.path().join(MCAP_FILE)).expect("run.mcap exists");
        let summary = mcap::Summary::read(&bytes);
        let (messages, _) = read_messages(&bytes);
        let topics = by_topic(&messages);
        for service in services::ALL {
            let n = topics.get(service).map(Vec::len).unwrap_or(0);
            assert_eq!(n, 15, "SIG{signal}: {service}");
        }
        if signal == "TERM" {
            assert!(exit.success(), "{exit:?}");
            let summary = summary.expect("summary readable").expect("summary present");
            assert_eq!(
                summary.stats.map(|s| s.message_count),
                Some(expected_messages(15))
            );
        } else {
            assert!(
                !matches!(summary, Ok(Some(_))),
                "a killed logger wrote no summary"
            );
        }
    }
}

/// The logger reads after the cycle: it adds no listener to the services on the cycle's path
/// (each listener there is one more wake-up in every publish of the link, odometry, planner
/// and sensor), only to the cycle report and the command. Samples of a link that sends no
/// reports still land, on the logger's tick.
#[test]
fn the_logger_adds_no_listener_to_the_cycles_path_and_loses_nothing() {
    let dir = tempfile::tempdir().expect("temp dir");
    let ns = namespace();
    let logger = start_logger(&ns, dir.path(), "1s");
    let bus = Bus::open(&ns, "test").expect("bus");
    wait_for_logger(&bus, &logger);
    let listeners = [
        (services::TELEMETRY, bus.listener_count::<Telemetry>()),
        (services::POSE, bus.listener_count::<PoseEstimate>()),
        (services::SETPOINT, bus.listener_count::<SetpointSample>()),
        (services::SCAN, bus.listener_count::<ScanSample>()),
        (
            services::ROUTE,
            bus.listener_count::<shared_types::RouteSample>(),
        ),
        (
            services::MAP,
            bus.listener_count::<shared_types::MapSample>(),
        ),
        (services::CYCLE_REPORT, bus.listener_count::<CycleReport>()),
        (services::COMMAND, bus.listener_count::<Command>()),
    ]
    .map(|(s, n)| (s, n.expect("listener count")));
    assert_eq!(
        listeners,
        [
            (services::TELEMETRY, 0),
            (services::POSE, 0),
            (services::SETPOINT, 0),
            (services::SCAN, 0),
            (services::ROUTE, 0),
            (services::MAP, 0),
            (services::CYCLE_REPORT, 1),
            (services::COMMAND, 1),
        ]
    );
    // Nearly a whole buffer of cycles at once (the logger may not drain before the last),
    // then telemetry alone (no report wakes the logger: its tick does).
    let cycles = logger::node::BUFFER_SAMPLES as u64 - 20;
    let mut p = Publishers::open(&bus);
    p.publish_cycles(1..cycles + 1);
    for c in cycles + 1..cycles + 11 {
        p.telemetry.publish(stamped(c)).expect("publish");
    }
    std::thread::sleep(Duration::from_millis(400));
    let counters = logger.stop();
    drop((p, bus));
    Bus::remove_namespace_segment(&ns).expect("remove the namespace segment");
    assert_eq!(counters["telemetry"]["received"], cycles + 10, "{counters}");
    for service in [
        "telemetry",
        "pose",
        "setpoint",
        "scan",
        "route",
        "map",
        "cycle_report",
        "command",
    ] {
        assert_eq!(counters[service]["missing"], 0, "{service}: {counters}");
    }
    assert_eq!(counters["scan"]["received"], cycles, "{counters}");
}
