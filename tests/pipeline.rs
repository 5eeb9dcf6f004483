//! The real multi-process pipeline, started through the launcher binary: every process is a
//! separate OS process talking over iceoryx2 in the run's own namespace.

mod common;

use common::{processes_of, repo, temp_dir, EXE};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn launch(out: &Path, sets: &[&str]) -> Command {
    let mut c = Command::new(EXE);
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .arg("--max-duration")
        .arg("120s");
    for s in sets {
        c.arg("--set").arg(s);
    }
    c
}

fn summary(out: &Path) -> Value {
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json written");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

fn run(tag: &str, sets: &[&str]) -> (Output, Value) {
    let out = temp_dir(tag);
    let o = launch(&out, sets).output().expect("launcher runs");
    // The exit code is the one of the run's end reason (0 only for the goal reached).
    let end_reason = summary(&out)["end_reason"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert_eq!(
        o.status.code(),
        Some(launcher::exit::of_end_reason(&end_reason)),
        "launcher exit for {end_reason}: {}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o, summary(&out))
}

fn f(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

/// Every process ended cleanly and nothing of the run is left in shared memory.
fn assert_clean(s: &Value) {
    for (slot, p) in s["processes"].as_object().expect("processes") {
        assert_eq!(p["exit"], "exit status: 0", "{slot}: {p}");
    }
    assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
    assert_eq!(s["log_dropped"], 0, "{s}");
    for slot in ["odometry", "planner"] {
        assert_eq!(
            s["processes"][slot]["facts"]["counters"]["input_gaps"], 0,
            "{slot}"
        );
    }
}

const LOCKSTEP: &str = "sim.lockstep=true";

fn in_process(experiment: &mission::MissionOptions) -> mission::Outcome {
    mission::simulate(&scenario::Scenario::paper(), experiment).0
}

fn assert_matches_in_process(s: &Value, o: &mission::Outcome) {
    assert_eq!(s["end_reason"], o.end_reason.name(), "{s}");
    assert!(
        (f(&s["final_pose"]["x_m"]) - o.final_pose.x_m).abs() < 1e-3,
        "{s}\n{o:?}"
    );
    assert!(
        (f(&s["final_pose"]["y_m"]) - o.final_pose.y_m).abs() < 1e-3,
        "{s}\n{o:?}"
    );
    assert!((f(&s["min_clearance_m"]) - o.min_clearance_m).abs() < 1e-6);
}

#[test]
fn experiment_1_stalls_through_the_pipeline() {
    let (o, s) = run("exp1", &[LOCKSTEP, "planner.vortex=false"]);
    assert_eq!(s["reached"], false);
    assert_eq!(s["end_reason"], "stalled");
    assert_eq!(
        o.status.code(),
        Some(2),
        "a mission not accomplished exits 2"
    );
    assert!(f(&s["goal_error_m"]) > 1.0, "{s}");
    assert_matches_in_process(&s, &in_process(&mission::MissionOptions::EXPERIMENT_1));
    assert_clean(&s);
}

#[test]
fn experiment_2_reaches_the_goal_through_the_pipeline() {
    let (_, s) = run("exp2", &[LOCKSTEP]);
    assert_eq!(s["reached"], true);
    assert_eq!(s["end_reason"], "goal_reached");
    assert!(f(&s["min_clearance_m"]) > 0.3, "{s}");
    assert_eq!(s["robot_stopped"], true);
    assert_matches_in_process(&s, &in_process(&mission::MissionOptions::EXPERIMENT_2));
    // Every cycle's latency was accounted.
    assert!(
        s["latency_us"]["e2e"]["count"].as_u64().unwrap_or(0) >= 60,
        "{s}"
    );
    assert_clean(&s);
    // run.mcap, read back by an independent reader (the mcap crate's, through the CSV export),
    // holds one message per sample each process sent.
    let dir = PathBuf::from(s["run_dir"].as_str().expect("run_dir"));
    let csv = dir.join("csv-from-mcap");
    export::export_csv_from(&dir, &csv, export::Source::Mcap).expect("export run.mcap");
    let rows = |name: &str| {
        let text = std::fs::read_to_string(csv.join(name)).expect("csv");
        text.lines().count() as u64 - 1
    };
    let counter = |slot: &str, key: &str| {
        s["processes"][slot]["facts"]["counters"][key]
            .as_u64()
            .expect("counter")
    };
    assert_eq!(rows("telemetry.csv"), counter("link", "cycles") + 1, "{s}");
    assert_eq!(rows("pose.csv"), counter("odometry", "processed"), "{s}");
    assert_eq!(rows("setpoint.csv"), counter("planner", "processed"), "{s}");
    // The pictures of the run are written at its end.
    for picture in [
        "trajectory.svg",
        "trajectory.png",
        "wheel_speeds.svg",
        "latency.svg",
    ] {
        let meta = std::fs::metadata(dir.join(picture)).expect(picture);
        assert!(meta.len() > 1000, "{picture} is {} bytes", meta.len());
    }
    // latency.svg states the same p50, p99 and max as summary.json (one set of figures).
    let svg = std::fs::read_to_string(dir.join("latency.svg")).expect("latency.svg");
    let e2e = &s["latency_us"]["e2e"];
    let caption = format!(
        "e2e: n={} p50={:.1} p99={:.1} max={:.1}",
        e2e["count"].as_u64().expect("count"),
        f(&e2e["p50"]),
        f(&e2e["p99"]),
        f(&e2e["max"])
    );
    assert!(svg.contains(&caption), "latency.svg lacks {caption:?}");
}

#[test]
fn experiment_3_reaches_the_goal_with_the_larger_error() {
    let (_, s) = run(
        "exp3",
        &[
            LOCKSTEP,
            "odometry.predict=false",
            "odometry.lag_compensation=false",
        ],
    );
    assert_eq!(s["reached"], true, "{s}");
    assert_matches_in_process(&s, &in_process(&mission::MissionOptions::EXPERIMENT_3));
    let e2 = in_process(&mission::MissionOptions::EXPERIMENT_2);
    assert!(f(&s["goal_error_m"]) > e2.goal_error_m, "{s}");
    assert_clean(&s);
}

#[test]
fn clocked_run_at_twenty_times_real_time_reaches_the_goal() {
    let (_, s) = run("clocked", &["sim.time_scale=20"]);
    assert_eq!(s["reached"], true, "{s}");
    assert_eq!(f(&s["budget_us"]), 24_000.0);
    assert_clean(&s);
}

#[test]
fn two_runs_at_once_stay_isolated() {
    let (a, b) = (temp_dir("iso-a"), temp_dir("iso-b"));
    let mut ca = launch(&a, &[LOCKSTEP, "planner.vortex=false"])
        .spawn()
        .expect("spawn a");
    let mut cb = launch(&b, &[LOCKSTEP]).spawn().expect("spawn b");
    // a stalls by design (no vortex field): a mission not accomplished exits 2.
    assert_eq!(ca.wait().expect("a").code(), Some(2));
    assert!(cb.wait().expect("b").success());
    let (sa, sb) = (summary(&a), summary(&b));
    assert_ne!(sa["namespace"], sb["namespace"]);
    // Each run got exactly its own samples: different outcomes, and no sequence gaps or
    // foreign samples in either.
    assert_eq!(sa["end_reason"], "stalled");
    assert_eq!(sb["end_reason"], "goal_reached");
    assert_clean(&sa);
    assert_clean(&sb);
    // The logger got every telemetry sample its own link sent (the cycles, plus the final
    // one the link sends once stopped), no more and no less.
    for s in [&sa, &sb] {
        let sent = s["processes"]["link"]["facts"]["counters"]["cycles"]
            .as_u64()
            .map(|c| c + 1);
        let logged =
            s["processes"]["logger"]["facts"]["counters"]["telemetry"]["received"].as_u64();
        assert_eq!(logged, sent, "{s}");
    }
}

#[test]
fn malformed_launch_file_is_refused_with_key_and_line() {
    let dir = temp_dir("bad");
    let bad = dir.join("launch.toml");
    std::fs::write(
        &bad,
        "scenario = \"../scenarios/paper.toml\"\n[planner]\nvortx = false\n",
    )
    .expect("write");
    let o = Command::new(EXE)
        .arg("validate")
        .arg(&bad)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("vortx") && err.contains("line 3"), "{err}");
    let out = dir.join("run");
    let o = Command::new(EXE)
        .arg("--config")
        .arg(&bad)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1));
    assert!(!out.exists(), "nothing may start for a bad launch file");
    let o = Command::new(EXE)
        .arg("validate")
        .arg(repo().join("launch.toml"))
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn ctrl_c_mid_run_stops_the_robot_and_leaves_nothing_behind() {
    let out = temp_dir("sigint");
    // Real time: the run takes ~30 s unless interrupted.
    let mut child = launch(&out, &[]).spawn().expect("spawn");
    let deadline = Instant::now() + Duration::from_secs(20);
    // Wait until the robot is driving (the logger has written some telemetry).
    loop {
        let lines = std::fs::read_to_string(out.join("log/telemetry.jsonl"))
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines >= 3 {
            break;
        }
        assert!(Instant::now() < deadline, "the run never started");
        std::thread::sleep(Duration::from_millis(50));
    }
    // SAFETY: signalling the child we spawned.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let status = child.wait().expect("wait");
    assert_eq!(
        status.code(),
        Some(130),
        "interrupted exits 130, as shells expect"
    );
    let s = summary(&out);
    assert_eq!(s["end_reason"], "interrupted");
    assert_eq!(s["reached"], false);
    assert_eq!(s["robot_stopped"], true, "{s}");
    assert!(processes_of(s["namespace"].as_str().expect("ns")).is_empty());
    assert_clean(&s);
}

#[test]
fn experiment_2_reaches_the_goal_over_the_virtual_serial_link() {
    // serial-io against the virtual microcontroller on a pseudo-terminal: every byte of the
    // cycle crosses a real pty at the paced wire speed of 115200 baud.
    let (_, s) = run(
        "vserial",
        &["link.impl=\"virtual-serial\"", "sim.time_scale=10"],
    );
    assert_eq!(s["reached"], true, "{s}");
    assert_eq!(s["config"]["link"], "virtual-serial");
    // Scored on the microcontroller's true pose, not on odometry.
    assert!(f(&s["goal_error_m"]) < 0.3, "{s}");
    assert!(f(&s["min_clearance_m"]) > 0.3, "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    // The wire time of the frames is part of every cycle's end-to-end latency.
    assert!(f(&s["latency_us"]["e2e"]["p50"]) > 7_000.0, "{s}");
    assert_eq!(f(&s["budget_us"]), 48_000.0);
    assert_clean(&s);
}

#[test]
fn an_external_process_can_take_a_slot() {
    // A user's own planner: here the project's planner started as an external command, which
    // finds the run's namespace in APFNAV_NAMESPACE like any user program would.
    let scenario = repo().join("scenarios/paper.toml");
    let command = format!(
        "planner.command=[\"{EXE}\", \"__process\", \"planner\", \"--scenario\", \"{}\"]",
        scenario.display()
    );
    let (_, s) = run(
        "external",
        &[LOCKSTEP, "planner.impl=\"external\"", &command],
    );
    assert_eq!(s["reached"], true, "{s}");
    assert!(
        s["processes"]["planner"]["command"]
            .as_str()
            .is_some_and(|c| c.starts_with(EXE)),
        "{s}"
    );
    assert_matches_in_process(&s, &in_process(&mission::MissionOptions::EXPERIMENT_2));
}

#[test]
fn replaying_a_recorded_run_through_the_unchanged_pipeline_reproduces_its_setpoints() {
    let recorded = temp_dir("recorded");
    let o = launch(&recorded, &[LOCKSTEP]).output().expect("record");
    assert!(o.status.success());
    let replay_of = |tag: &str, extra: &[&str]| {
        let out = temp_dir(tag);
        let mut sets = vec![
            "link.impl=\"replay\"".to_string(),
            format!("replay.run=\"{}\"", recorded.display()),
            "replay.lockstep=true".to_string(),
        ];
        sets.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = sets.iter().map(String::as_str).collect();
        let o = launch(&out, &refs).output().expect("replay");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        summary(&out)
    };
    let same = replay_of("replay-same", &[]);
    let c = &same["processes"]["link"]["facts"]["counters"];
    assert!(c["compared"].as_u64().unwrap_or(0) >= 60, "{same}");
    assert_eq!(c["matches"], c["compared"], "{same}");
    assert_eq!(c["mismatches"], 0, "{same}");
    // A changed planner (no vortex) answers differently, and the comparison says so.
    let changed = replay_of("replay-changed", &["planner.vortex=false"]);
    let c = &changed["processes"]["link"]["facts"]["counters"];
    assert!(c["mismatches"].as_u64().unwrap_or(0) > 0, "{changed}");
}

/// The cluttered field of 36 circles: the paper's planner treats the robot as a point, so its
/// 0.10 m body grazes a circle. The run ends there as `collision`, exits 2, and reports the
/// place and cycle the in-process loop finds.
#[test]
fn a_collision_ends_the_run_where_the_body_touched() {
    let (o, s) = run(
        "collision",
        &[LOCKSTEP, "scenario=\"scenarios/cluttered.toml\""],
    );
    assert_eq!(s["end_reason"], "collision", "{s}");
    assert_eq!(o.status.code(), Some(2), "not accomplished");
    let (scenario, _) =
        scenario::Scenario::load(&repo().join("scenarios/cluttered.toml")).expect("scenario");
    let (expected, _) = mission::simulate(&scenario, &mission::MissionOptions::EXPERIMENT_2);
    let c = expected
        .collision
        .expect("the in-process loop collides too");
    assert_eq!(s["collision"]["cycle"], c.cycle, "{s}");
    assert!((f(&s["collision"]["x_m"]) - c.x_m).abs() < 1e-6, "{s}");
    assert!((f(&s["collision"]["y_m"]) - c.y_m).abs() < 1e-6, "{s}");
    assert_eq!(s["robot_stopped"], true);
}

/// A run directory that already holds a run is refused (it used to mix two runs' logs and
/// pictures), and `--force` replaces it whole.
#[test]
fn a_run_directory_holding_a_run_is_refused_and_force_replaces_it() {
    let out = temp_dir("reuse");
    let (_, first) = run_in(&out, &[LOCKSTEP], &[]);
    assert_eq!(first["end_reason"], "goal_reached");
    let again = launch(&out, &[LOCKSTEP]).output().expect("launcher runs");
    assert_eq!(
        again.status.code(),
        Some(1),
        "a configuration error: {again:?}"
    );
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("already holds a run") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(summary(&out), first, "the first run's summary is untouched");
    let (o, second) = run_in(&out, &[LOCKSTEP], &["--force"]);
    assert_eq!(o.status.code(), Some(0));
    assert_ne!(second["namespace"], first["namespace"], "a new run");
    let mcaps: Vec<_> = std::fs::read_dir(&out)
        .expect("run dir")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().ends_with(".mcap"))
        .collect();
    assert_eq!(
        mcaps.len(),
        1,
        "one run's MCAP, not run.mcap beside run.1.mcap"
    );
    let lines = std::fs::read_to_string(out.join("log/telemetry.jsonl"))
        .expect("telemetry log")
        .lines()
        .count() as u64;
    assert_eq!(
        lines,
        second["processes"]["link"]["facts"]["counters"]["cycles"]
            .as_u64()
            .expect("cycles")
            + 1,
        "the log holds the second run only"
    );
}

/// `launch` into an existing directory, with extra flags; the summary it wrote.
fn run_in(out: &Path, sets: &[&str], flags: &[&str]) -> (Output, Value) {
    let o = launch(out, sets)
        .args(flags)
        .output()
        .expect("launcher runs");
    (o, summary(out))
}

/// Protocol v3 through the whole launcher: the virtual microcontroller loses telemetry frames
/// mid-run (`[mcu]`), and odometry bridges the gap from the cumulative encoder counts, so the
/// true final error stays within 2 cm of the fault-free run's (with v2's per-period speeds a
/// lost frame's displacement was lost for good).
#[test]
fn lost_or_corrupted_telemetry_over_the_virtual_serial_link_costs_no_accuracy() {
    let serial = [
        "link.impl=\"virtual-serial\"",
        // Slow enough that no setpoint is late on a loaded machine: the runs stay comparable.
        "sim.time_scale=2",
    ];
    let final_error = |tag: &str, loss: &[&str]| {
        let sets: Vec<&str> = serial.iter().chain(loss).copied().collect();
        let (_, s) = run(tag, &sets);
        assert_eq!(s["reached"], true, "{tag}: {s}");
        assert_eq!(s["pose_source"], "truth", "{tag}: scored on the true pose");
        f(&s["goal_error_m"])
    };
    let clean = final_error("loss-none", &[]);
    for (tag, loss) in [
        (
            "loss-drop-10",
            [
                "mcu.lose_telemetry_after=40",
                "mcu.lose_telemetry_frames=10",
                "mcu.lose_telemetry_by=\"drop\"",
            ],
        ),
        (
            "loss-corrupt-3",
            [
                "mcu.lose_telemetry_after=40",
                "mcu.lose_telemetry_frames=3",
                "mcu.lose_telemetry_by=\"corrupt\"",
            ],
        ),
    ] {
        let lossy = final_error(tag, &loss);
        eprintln!("{tag}: true final error {lossy:.4} m, fault-free {clean:.4} m");
        assert!(
            (lossy - clean).abs() < 0.02,
            "{tag}: {lossy:.4} m against {clean:.4} m fault-free"
        );
    }
}

/// A gain of 1e308 used to pass validation and make the planner publish NaN speeds that the
/// link refused; the run ended `stalled` with the cause only in a log. Validation now bounds
/// every gain and length so that their products stay finite: the run is refused before
/// anything starts (exit 1), the key and the bound named. (The planner's own refusal of a
/// non-finite output stays, tested in `stages`: `an_overflowing_force_becomes_a_fault_and_a_stop`.)
#[test]
fn an_overflowing_gain_is_refused_before_the_run_with_its_bound() {
    let dir = temp_dir("overflow");
    let text = std::fs::read_to_string(repo().join("scenarios/paper.toml")).expect("paper.toml");
    let scenario = dir.join("overflow.toml");
    std::fs::write(&scenario, text.replace("xi = 2.0", "xi = 1e308")).expect("scenario");
    let set = format!("scenario=\"{}\"", scenario.display());
    let out = dir.join("run");
    let o = launch(&out, &[LOCKSTEP, &set])
        .output()
        .expect("launcher runs");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("`apf.xi` is 1e308: it must be greater than 0 and at most 1000000"),
        "{stderr}"
    );
    assert!(
        !out.join("summary.json").exists(),
        "nothing ran, nothing was written"
    );
}

/// The messages of each topic in a run's run.mcap, and their schema names.
fn mcap_topics(dir: &Path) -> std::collections::BTreeMap<String, (String, u64)> {
    let bytes = std::fs::read(dir.join("run.mcap")).expect("run.mcap");
    let mut topics = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("a message");
        let schema = m
            .channel
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default();
        topics
            .entry(m.channel.topic.clone())
            .or_insert((schema, 0))
            .1 += 1;
    }
    topics
}

/// A world the planner is told nothing of (`perception = "sensed"`), through the
/// launcher. The sensor slot follows the scenario (builtin), the range-sensor process scans
/// each telemetry's true pose, the planner pairs each pose with the scan of its cycle, and the
/// run matches the in-process closed loop of the same scenario. run.mcap holds one
/// foxglove.LaserScan per cycle, in the robot frame /tf places.
#[test]
fn a_sensed_world_reaches_the_goal_on_the_range_sensors_scans() {
    let scenario_file = "scenarios/room_door_sensed.toml";
    let (_, s) = run(
        "sensed",
        &[LOCKSTEP, &format!("scenario=\"{scenario_file}\"")],
    );
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert_clean(&s);
    let (scenario, _) = scenario::Scenario::load(&repo().join(scenario_file)).expect("scenario");
    let (expected, _) = mission::simulate(&scenario, &mission::MissionOptions::EXPERIMENT_2);
    assert_eq!(expected.end_reason, mission::EndReason::GoalReached);
    assert_matches_in_process(&s, &expected);
    let counter = |slot: &str, key: &str| {
        s["processes"][slot]["facts"]["counters"][key]
            .as_u64()
            .unwrap_or_else(|| panic!("{slot} {key}: {s}"))
    };
    let sensor_command = s["processes"]["sensor"]["command"]
        .as_str()
        .expect("sensor");
    assert!(sensor_command.contains("range-sensor"), "{sensor_command}");
    let telemetry = counter("link", "cycles") + 1;
    assert_eq!(
        counter("sensor", "processed"),
        telemetry,
        "a scan per telemetry"
    );
    let dir = PathBuf::from(s["run_dir"].as_str().expect("run_dir"));
    let topics = mcap_topics(&dir);
    assert_eq!(
        topics["/scan"],
        ("foxglove.LaserScan".to_string(), telemetry),
        "{topics:?}"
    );
    assert_eq!(topics["apfnav/scan"].1, telemetry, "{topics:?}");
    // The latency table has the sensor's rows (its scan and its hop from the link).
    for row in ["sensor", "hop_link_sensor"] {
        let n = s["latency_us"][row]["count"].as_u64().unwrap_or(0);
        assert!(n > 0 && n <= telemetry, "{row}: {n} of {telemetry}: {s}");
    }
    // The planner planned every cycle on the scan of that cycle.
    let planner_log = std::fs::read_to_string(dir.join("logs/planner.log")).expect("planner log");
    let paired = format!(
        "{} inputs paired with their apfnav/scan sample, 0 without",
        counter("planner", "processed")
    );
    assert!(planner_log.contains(&paired), "{planner_log}");
    // The LaserScan frame is the true robot's frame, which /tf publishes.
    let bytes = std::fs::read(dir.join("run.mcap")).expect("run.mcap");
    let scan = mcap::MessageStream::new(&bytes)
        .expect("mcap")
        .map(|m| m.expect("message"))
        .find(|m| m.channel.topic == "/scan")
        .expect("a scan");
    let scan: Value = serde_json::from_slice(&scan.data).expect("JSON");
    assert_eq!(scan["frame_id"], "base_link");
    assert_eq!(
        scan["ranges"].as_array().map(Vec::len),
        Some(scenario.sensor.beams as usize)
    );
}

/// `--swap sensor=off` is today's pipeline: on the paper's scenario (known obstacles, where the
/// sensor is off anyway) no sensor process starts, nothing is scanned, and the run is the
/// in-process experiment 2.
#[test]
fn swapping_the_sensor_off_leaves_the_papers_pipeline_unchanged() {
    let out = temp_dir("sensoroff");
    let (o, s) = run_in(&out, &[LOCKSTEP], &["--swap", "sensor=off"]);
    assert_eq!(o.status.code(), Some(0), "{s}");
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert!(s["processes"].get("sensor").is_none(), "{s}");
    assert!(
        s["latency_us"].get("sensor").is_none(),
        "no sensor row: {s}"
    );
    assert_matches_in_process(&s, &in_process(&mission::MissionOptions::EXPERIMENT_2));
    assert_clean(&s);
    let topics = mcap_topics(&out);
    assert!(!topics.contains_key("/scan"), "{topics:?}");
    assert!(!topics.contains_key("apfnav/scan"), "{topics:?}");
}

/// The builtin sensor scans from the simulated robot's true pose; a link without one is
/// refused before anything starts, naming the fix.
#[test]
fn a_builtin_sensor_on_a_serial_link_is_refused() {
    let o = Command::new(EXE)
        .arg("validate")
        .arg(repo().join("launch.toml"))
        .args(["--set", "scenario=\"scenarios/room_door_sensed.toml\""])
        .args(["--swap", "link=serial"])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("sensor.impl") && err.contains("true pose") && err.contains("external"),
        "{err}"
    );
}

/// The route variant through the launcher (`planner.variant = "route"`): the planner process
/// plans the route on the known world when it starts and follows it; the U-shaped trap where
/// the paper's planner stalls is left round its outside, and the run is the in-process one.
#[test]
fn the_route_variant_leaves_the_u_trap_through_the_pipeline_as_in_process() {
    let scenario_file = "scenarios/u_trap.toml";
    let (_, s) = run(
        "route",
        &[
            LOCKSTEP,
            &format!("scenario=\"{scenario_file}\""),
            "planner.variant=\"route\"",
        ],
    );
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert_clean(&s);
    let (scenario, _) = scenario::Scenario::load(&repo().join(scenario_file)).expect("scenario");
    let options = mission::MissionOptions {
        planner: apf::PlannerSettings {
            variant: apf::PlannerVariant::Route,
            ..apf::PlannerSettings::DEFAULT
        },
        ..mission::MissionOptions::EXPERIMENT_2
    };
    let (expected, _) = mission::simulate(&scenario, &options);
    assert_eq!(expected.end_reason, mission::EndReason::GoalReached);
    assert_matches_in_process(&s, &expected);
    let dir = PathBuf::from(s["run_dir"].as_str().expect("run_dir"));
    let planner_log = std::fs::read_to_string(dir.join("logs/planner.log")).expect("planner log");
    assert!(planner_log.contains("waypoints planned"), "{planner_log}");
    // The known world's map never changes: one map sample, from the first cycle, showing the
    // U's walls; in run.mcap once, and once as a foxglove.Grid.
    let maps = logged_maps(&dir);
    assert_eq!(maps.len(), 1, "one map: {:?}", maps.len());
    assert_eq!(maps[0]["source"], shared_types::MAP_KNOWN);
    assert_eq!(maps[0]["maps"], 1);
    assert!(
        maps[0]["occupied_cells"].as_u64() > Some(0),
        "{}",
        maps[0]["occupied_cells"]
    );
    let topics = mcap_topics(&dir);
    assert_eq!(topics["apfnav/map"].1, 1, "{topics:?}");
    assert_eq!(topics["/map"].1, 1, "{topics:?}");
}

/// The map samples of a run's log (`log/map.jsonl`), in order.
fn logged_maps(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("log/map.jsonl"))
        .expect("map.jsonl")
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("JSON"))
        .map(|m| m["sample"].clone())
        .collect()
}

/// The route variant on a sensed world through the launcher: the planner process maps each
/// scan the range-sensor process sends, replans as the U appears on its way, leaves it round
/// its outside, and the run is the in-process one to 1 mm.
#[test]
fn the_route_variant_maps_a_sensed_u_trap_from_the_scans_and_leaves_it_as_in_process() {
    let scenario_file = "scenarios/u_trap_sensed.toml";
    let (_, s) = run(
        "routesensed",
        &[
            LOCKSTEP,
            &format!("scenario=\"{scenario_file}\""),
            "planner.variant=\"route\"",
        ],
    );
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert_clean(&s);
    let (scenario, _) = scenario::Scenario::load(&repo().join(scenario_file)).expect("scenario");
    let options = mission::MissionOptions {
        planner: apf::PlannerSettings {
            variant: apf::PlannerVariant::Route,
            ..apf::PlannerSettings::DEFAULT
        },
        ..mission::MissionOptions::EXPERIMENT_2
    };
    let (expected, _) = mission::simulate(&scenario, &options);
    assert_eq!(expected.end_reason, mission::EndReason::GoalReached);
    assert_matches_in_process(&s, &expected);
    assert!(s["collision"].is_null(), "{s}");
    let dir = PathBuf::from(s["run_dir"].as_str().expect("run_dir"));
    let planner_log = std::fs::read_to_string(dir.join("logs/planner.log")).expect("planner log");
    assert!(planner_log.contains("from the scans"), "{planner_log}");
    // Every route the planner followed is on the bus and in the log, once, when it changed:
    // the first at cycle 0, then the replans, each ending at the goal.
    let routes: Vec<Value> = std::fs::read_to_string(dir.join("log/route.jsonl"))
        .expect("route.jsonl")
        .lines()
        .map(|l| serde_json::from_str::<Value>(l).expect("JSON"))
        .map(|m| m["sample"].clone())
        .collect();
    assert!(routes.len() >= 2, "the start and a replan: {routes:?}");
    assert_eq!(routes[0]["header"]["cycle"], 0);
    let replans: Vec<u64> = routes
        .iter()
        .filter_map(|r| r["replans"].as_u64())
        .collect();
    assert!(replans.windows(2).all(|w| w[0] < w[1]), "{replans:?}");
    for r in &routes {
        let points = r["points"].as_array().expect("points");
        let goal = points.last().expect("a goal");
        assert!((f(&goal["x_m"]) - scenario.goal.x_m).abs() < 1e-9, "{r}");
        assert!((f(&goal["y_m"]) - scenario.goal.y_m).abs() < 1e-9, "{r}");
    }
    let topics = mcap_topics(&dir);
    assert_eq!(topics["apfnav/route"].1, routes.len() as u64, "{topics:?}");
    // The map from the scans: the first cycle's, then published as the scans change it, never
    // twice within MAP_EVERY_CYCLES (5) cycles; its obstacles and its known part grow as the
    // walls come into view, and every sample is in run.mcap and on /map.
    let maps = logged_maps(&dir);
    let cycles = s["cycles"].as_u64().expect("cycles");
    let at: Vec<u64> = maps
        .iter()
        .filter_map(|m| m["header"]["cycle"].as_u64())
        .collect();
    let occupied: Vec<u64> = maps
        .iter()
        .filter_map(|m| m["occupied_cells"].as_u64())
        .collect();
    println!("{cycles} cycles; maps at cycles {at:?}, occupied cells {occupied:?}");
    assert!(maps.len() >= 3, "{} maps", maps.len());
    assert!(at.windows(2).all(|w| w[1] >= w[0] + 5), "map cycles {at:?}");
    assert_eq!(maps[0]["source"], shared_types::MAP_SENSED);
    assert!(occupied[0] < occupied[occupied.len() - 1], "{occupied:?}");
    let seen = |m: &Value| {
        m["cells"]
            .as_array()
            .expect("cells")
            .iter()
            .filter(|c| c.as_i64() != Some(-1))
            .count()
    };
    assert!(
        seen(&maps[0]) < seen(&maps[maps.len() - 1]),
        "the known part grows"
    );
    assert_eq!(topics["apfnav/map"].1, maps.len() as u64, "{topics:?}");
    assert_eq!(topics["/map"].1, maps.len() as u64, "{topics:?}");
}

/// The shipped tour of three waypoints and the goal through the real pipeline (lockstep), as
/// in process: the same goals reached in the same order at the same cycles, with the same
/// errors, and the same end.
#[test]
fn waypoints_are_visited_in_order_through_the_pipeline_as_in_process() {
    let scenario_file = "scenarios/waypoints.toml";
    let (_, s) = run(
        "waypoints",
        &[LOCKSTEP, &format!("scenario=\"{scenario_file}\"")],
    );
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert_clean(&s);
    let (scenario, _) = scenario::Scenario::load(&repo().join(scenario_file)).expect("scenario");
    let (expected, _) = mission::simulate(&scenario, &mission::MissionOptions::EXPERIMENT_2);
    assert_matches_in_process(&s, &expected);
    let goals = s["goals"].as_array().expect("goals");
    assert_eq!(goals.len(), 4, "{s}");
    for (g, e) in goals.iter().zip(&expected.goals) {
        assert_eq!(g["outcome"], "reached", "{g}");
        assert_eq!(
            (g["id"].as_u64(), g["source"].as_str()),
            (Some(e.id), Some(e.source))
        );
        assert_eq!(g["cycles"].as_u64(), Some(e.cycles), "{g}\n{e:?}");
        let close = |key: &str, v: Option<f64>| {
            let v = v.expect("in process");
            assert!((f(&g[key]) - v).abs() < 1e-3, "{key}: {g}\n{e:?}");
        };
        close("estimated_error_m", e.estimated_error_m);
        close("true_error_m", e.true_error_m);
    }
}

/// Only the stages of the cycle listen on its services: the link on setpoints, odometry on
/// telemetry, the planner on poses. The launcher and the logger read them after the cycle's
/// report, so no publish on the cycle's path wakes (or costs a syscall for) anybody else.
#[test]
fn only_the_next_stage_listens_on_each_service_of_the_cycles_path() {
    use shared_types::{CycleReport, PoseEstimate, SetpointSample, Telemetry};
    let out = temp_dir("listeners");
    let ns = format!("listeners{}", std::process::id());
    let mut child = launch(&out, &["sim.time_scale=10"])
        .args(["--namespace", &ns])
        .spawn()
        .expect("launcher runs");
    common::wait_running(&out, 3);
    let bus = runtime::Bus::open(&ns, "listener-counter").expect("the run's bus");
    let counts = [
        ("telemetry", bus.listener_count::<Telemetry>()),
        ("pose", bus.listener_count::<PoseEstimate>()),
        ("setpoint", bus.listener_count::<SetpointSample>()),
    ]
    .map(|(s, n)| (s, n.expect("listener count")));
    // The end of the cycle is where the readers wake: the launcher's monitor and the logger.
    let report_listeners = bus.listener_count::<CycleReport>().expect("count");
    drop(bus);
    let status = child.wait().expect("launcher ends");
    assert_eq!(
        counts,
        [("telemetry", 1), ("pose", 1), ("setpoint", 1)],
        "listeners on the cycle's path"
    );
    assert_eq!(
        report_listeners, 2,
        "the monitor and the logger wake on the report"
    );
    assert!(status.success(), "{status}");
    assert_eq!(summary(&out)["reached"], true);
}
