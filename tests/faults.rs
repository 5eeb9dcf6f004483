//! Fault injection through the real launcher: kill or stop each process mid-run, kill the
//! launcher, feed a NaN, launch twice on one namespace, name a missing port. Each test asserts
//! that the robot is stopped (by the link's own fail-safe where the command path is dead), that
//! the launcher acts by its policy, and that nothing of the run is left behind.

mod common;

use common::{processes_of, read_json, repo, shm_files_of, temp_dir, wait_running, EXE};
use serde_json::Value;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn launch(out: &Path, args: &[&str]) -> Child {
    launch_with_locks(out, args, None)
}

/// `launch`, with its own lock directory when given: a test that leaves a dead launch behind
/// on purpose keeps other tests' launches (which clean dead namespaces at start) away from it.
fn launch_with_locks(out: &Path, args: &[&str], locks: Option<&Path>) -> Child {
    let mut c = Command::new(EXE);
    if let Some(dir) = locks {
        c.env("APFNAV_LOCK_DIR", dir);
    }
    c.arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .arg("--max-duration")
        .arg("60s")
        .args(["--set", "sim.time_scale=10"])
        .stdout(Stdio::null());
    for a in args {
        c.arg(a);
    }
    c.spawn().expect("launcher starts")
}

fn pid_of(status: &Value, slot: &str) -> i32 {
    status["processes"]
        .as_array()
        .and_then(|ps| ps.iter().find(|p| p["slot"] == slot))
        .and_then(|p| p["pid"].as_i64())
        .unwrap_or_else(|| panic!("no pid for {slot} in {status}")) as i32
}

fn signal(pid: i32, sig: i32) {
    // SAFETY: signalling a process of our own test run.
    unsafe { libc::kill(pid, sig) };
}

/// Waits for the launcher; its exit code must be the one of the run's end reason.
fn finish(mut child: Child, out: &Path) -> Value {
    let status = child.wait().expect("launcher ends");
    let s = read_json(&out.join("summary.json")).expect("summary.json");
    let end_reason = s["end_reason"].as_str().unwrap_or_default();
    assert_eq!(
        status.code(),
        Some(launcher::exit::of_end_reason(end_reason)),
        "launcher exit {status} for {end_reason}"
    );
    s
}

fn assert_nothing_left(s: &Value) {
    let ns = s["namespace"].as_str().expect("namespace");
    assert!(processes_of(ns).is_empty(), "processes of {ns} left");
    assert_eq!(s["leftover_resources"], serde_json::json!([]), "{s}");
}

fn jsonl(out: &Path, service: &str) -> Vec<Value> {
    std::fs::read_to_string(out.join("log").join(format!("{service}.jsonl")))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .map(|v| v["sample"].clone())
        .collect()
}

/// The link's own fail-safe stopped the wheels at most three cycles after the last setpoint
/// it got (two cycles tolerated, stopped at the start of the third).
fn assert_link_failsafe_stopped(out: &Path) {
    let last_answered = jsonl(out, "setpoint")
        .iter()
        .filter_map(|s| s["header"]["cycle"].as_u64())
        .max()
        .expect("some setpoints");
    let telemetry = jsonl(out, "telemetry");
    let t = telemetry
        .iter()
        .find(|t| t["header"]["cycle"].as_u64() == Some(last_answered + 3))
        .unwrap_or_else(|| panic!("no telemetry for cycle {}", last_answered + 3));
    assert_ne!(
        t["status"].as_u64().unwrap_or(0) & 1,
        0,
        "watchdog not tripped: {t}"
    );
    assert_eq!(t["setpoint_in_force"]["right_rad_s"], 0.0, "{t}");
    assert_eq!(t["setpoint_in_force"]["left_rad_s"], 0.0, "{t}");
}

#[test]
fn killing_the_planner_stops_the_robot_by_the_links_watchdog() {
    let out = temp_dir("kill-planner");
    let child = launch(&out, &[]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "planner"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert_eq!(launcher::exit::of_end_reason("fault"), 3, "a fault exits 3");
    assert!(
        s["events"]
            .to_string()
            .contains("planner exited unexpectedly"),
        "{s}"
    );
    assert_link_failsafe_stopped(&out);
    assert_eq!(s["robot_stopped"], true);
    assert_nothing_left(&s);
}

#[test]
fn killing_odometry_stops_the_robot_by_the_links_watchdog() {
    let out = temp_dir("kill-odometry");
    let child = launch(&out, &[]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "odometry"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert_link_failsafe_stopped(&out);
    assert_nothing_left(&s);
}

#[test]
fn killing_the_link_ends_the_run_as_a_fault() {
    let out = temp_dir("kill-link");
    let child = launch(&out, &[]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "link"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert!(
        s["events"].to_string().contains("link exited unexpectedly"),
        "{s}"
    );
    assert_nothing_left(&s);
}

#[test]
fn a_planner_restarted_in_time_completes_the_mission() {
    let out = temp_dir("restart-planner");
    let child = launch(&out, &["--set", "planner.restart=\"on-failure\""]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "planner"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["reached"], true, "{s}");
    assert_eq!(s["processes"]["planner"]["restarts"], 1, "{s}");
    assert!(s["events"].to_string().contains("planner restarted"), "{s}");
    assert_nothing_left(&s);
}

#[test]
fn a_killed_logger_is_restarted_and_the_run_goes_on() {
    let out = temp_dir("restart-logger");
    let child = launch(&out, &[]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "logger"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["reached"], true, "{s}");
    assert_eq!(s["processes"]["logger"]["restarts"], 1, "{s}");
    // What the first logger wrote is still there.
    let cycles: Vec<u64> = jsonl(&out, "telemetry")
        .iter()
        .filter_map(|t| t["header"]["cycle"].as_u64())
        .collect();
    assert!(
        cycles.contains(&0) && cycles.contains(&5),
        "early telemetry lost"
    );
    assert_nothing_left(&s);
}

#[test]
fn a_hung_planner_is_detected_and_the_robot_stopped() {
    let out = temp_dir("stop-planner");
    let child = launch(&out, &[]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "planner"), libc::SIGSTOP);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert!(s["events"].to_string().contains("planner hung"), "{s}");
    assert_link_failsafe_stopped(&out);
    assert_nothing_left(&s);
}

/// A launcher stuck waiting for a process that does not exit (here a frozen
/// planner, which cannot act on its SIGTERM) used to ignore further signals. A second SIGTERM
/// during the stop now kills what is left at once, the summary says so, and the launcher
/// exits 130 with nothing left behind.
#[test]
fn a_second_sigterm_cuts_the_stop_short() {
    let out = temp_dir("second-term");
    // Real time: the planner's hang would be declared only after about 2 s, long after both
    // signals have come.
    let child = launch(&out, &["--set", "sim.time_scale=1"]);
    let status = wait_running(&out, 2);
    let planner = pid_of(&status, "planner");
    signal(planner, libc::SIGSTOP);
    signal(child.id() as i32, libc::SIGTERM);
    // The frozen planner holds the stop for its whole grace (3 s) unless cut short.
    std::thread::sleep(Duration::from_millis(300));
    signal(child.id() as i32, libc::SIGTERM);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "interrupted", "{s}");
    assert!(
        s["events"].to_string().contains("cut the stop short"),
        "{s}"
    );
    let exit = s["processes"]["planner"]["exit"].as_str().unwrap_or("");
    assert!(exit.contains("signal: 9"), "the planner was killed: {exit}");
    assert_nothing_left(&s);
}

#[test]
fn killing_the_launcher_takes_every_child_with_it() {
    let out = temp_dir("kill-launcher");
    let locks = temp_dir("kill-launcher-locks");
    let mut child = launch_with_locks(&out, &[], Some(&locks));
    let status = wait_running(&out, 5);
    let ns = status["namespace"].as_str().expect("namespace").to_string();
    assert!(processes_of(&ns).len() >= 4, "children running");
    signal(child.id() as i32, libc::SIGKILL);
    let _ = child.wait();
    let deadline = Instant::now() + Duration::from_secs(1);
    while !processes_of(&ns).is_empty() {
        assert!(
            Instant::now() < deadline,
            "children outlived the launcher by 1 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // SIGKILLed processes leave their shared memory; the next node in the namespace (as a
    // launcher does at start) cleans every dead node's resources.
    let bus = runtime::Bus::open(&ns, "cleaner").expect("join");
    drop(bus);
    let _ = runtime::Bus::remove_namespace_segment(&ns);
    let left = shm_files_of(&ns);
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_nan_pose_is_refused_and_the_robot_stopped() {
    let out = temp_dir("nan");
    let ns = format!("nan{}", std::process::id());
    let child = launch(&out, &["--namespace", &ns]);
    wait_running(&out, 5);
    let bus = runtime::Bus::open(&ns, "nan-injector").expect("join the run");
    let mut pose = bus
        .output::<shared_types::PoseEstimate>()
        .expect("pose publisher");
    let mut bad = shared_types::PoseEstimate::default();
    bad.pose.x_m = f64::NAN;
    bad.header.cycle = 1_000_000;
    pose.publish(bad).expect("publish");
    // Keep the publisher until the run is over: iceoryx2 drops a closed publisher's unread
    // samples.
    let s = finish(child, &out);
    drop(pose);
    drop(bus);
    let _ = runtime::Bus::remove_namespace_segment(&ns);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert_eq!(s["robot_stopped"], true);
    let log = std::fs::read_to_string(out.join("logs/planner.log")).expect("planner log");
    assert!(log.contains("pose sample rejected: pose = NaN"), "{log}");
    assert!(processes_of(&ns).is_empty(), "processes of {ns} left");
    // The injector was the last one in the namespace: once it is gone, nothing may remain.
    let left = shm_files_of(&ns);
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_second_launch_on_the_same_namespace_is_refused() {
    let (a, b) = (temp_dir("lock-a"), temp_dir("lock-b"));
    let ns = format!("lock{}", std::process::id());
    let first = launch(&a, &["--namespace", &ns]);
    wait_running(&a, 2);
    let second = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .args(["--namespace", &ns, "--quiet", "--out"])
        .arg(&b)
        .output()
        .expect("second launcher runs");
    assert_eq!(second.status.code(), Some(1));
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(err.contains("in use by another launch"), "{err}");
    signal(first.id() as i32, libc::SIGINT);
    let s = finish(first, &a);
    assert_eq!(s["end_reason"], "interrupted");
    assert_nothing_left(&s);
}

#[test]
fn a_missing_serial_port_is_a_clear_fault() {
    let out = temp_dir("no-port");
    let child = launch(
        &out,
        &[
            "--swap",
            "link=serial",
            "--set",
            "serial.port=\"/dev/apfnav-no-such-port\"",
        ],
    );
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    let log = std::fs::read_to_string(out.join("logs/link.log")).expect("link log");
    assert!(log.contains("/dev/apfnav-no-such-port"), "{log}");
    assert_nothing_left(&s);
}

#[test]
fn a_port_already_in_use_is_refused_and_the_running_launch_undisturbed() {
    let dir = temp_dir("port-in-use");
    let pty = dir.join("mcu.pty");
    // The "robot": a virtual microcontroller on a pseudo-terminal, at 10x.
    let mut mcu = Command::new(EXE)
        .args([
            "__process",
            "virtual-mcu",
            "--set",
            "time_scale=10",
            "--scenario",
        ])
        .arg(repo().join("scenarios/paper.toml"))
        .arg("--pty-link")
        .arg(&pty)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("virtual-mcu");
    let deadline = Instant::now() + Duration::from_secs(10);
    while !pty.exists() {
        assert!(Instant::now() < deadline, "no pty");
        std::thread::sleep(Duration::from_millis(10));
    }
    let port = format!("serial.port=\"{}\"", pty.display());
    let (a, b) = (dir.join("a"), dir.join("b"));
    let first = launch(&a, &["--swap", "link=serial", "--set", &port]);
    wait_running(&a, 3);
    let second = launch(&b, &["--swap", "link=serial", "--set", &port]);
    let sb = finish(second, &b);
    assert_eq!(sb["end_reason"], "fault", "{sb}");
    let log = std::fs::read_to_string(b.join("logs/link.log")).expect("link log");
    assert!(
        log.contains(&pty.display().to_string()) && log.contains("exclusive"),
        "{log}"
    );
    // The first launch kept its port and its robot.
    let sa = finish(first, &a);
    assert_eq!(sa["reached"], true, "{sa}");
    let _ = mcu.kill();
    let _ = mcu.wait();
    assert_nothing_left(&sa);
    assert_nothing_left(&sb);
}

#[test]
fn a_restarted_odometry_resumes_from_its_last_pose() {
    let out = temp_dir("restart-odometry");
    let child = launch(&out, &["--set", "odometry.restart=\"on-failure\""]);
    let status = wait_running(&out, 12);
    signal(pid_of(&status, "odometry"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["processes"]["odometry"]["restarts"], 1, "{s}");
    // It resumed with the counts behind its last pose, so the travel while it was down is
    // bridged (from the pose alone the robot's belief lost that travel, and this test failed
    // under load, when the restart took longer).
    let command = s["processes"]["odometry"]["command"].as_str().unwrap_or("");
    assert!(command.contains("--resume="), "{command}");
    // Resumed, not restarted from (0, 0): the robot really ends near the goal (a restart from
    // the start pose would shift its whole belief by the distance already driven, ~1 m).
    assert_eq!(s["reached"], true, "{s}");
    let error = s["goal_error_m"].as_f64().unwrap_or(9.0);
    assert!(error < 0.4, "true pose {error} m from the goal: {s}");
    let log = std::fs::read_to_string(out.join("logs/odometry.log")).unwrap_or_default();
    assert!(!log.contains("error"), "{log}");
    assert_nothing_left(&s);
}

/// A frozen logger (SIGSTOP) used to go unnoticed: the summary said nothing and the logs
/// stopped. The launcher watches the logger's log as it watches the stages' output: it is
/// declared hung, killed and restarted by its policy, the gap is counted, and the events say
/// the log is incomplete.
#[test]
fn a_frozen_logger_is_declared_hung_restarted_and_the_gap_counted() {
    let out = temp_dir("freeze-logger");
    let child = launch(&out, &[]);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "logger"), libc::SIGSTOP);
    let s = finish(child, &out);
    assert_eq!(
        s["reached"], true,
        "the robot does not depend on the log: {s}"
    );
    let events = s["events"].to_string();
    assert!(events.contains("logger hung"), "{s}");
    assert!(events.contains("incomplete"), "{s}");
    assert_eq!(s["processes"]["logger"]["restarts"], 1, "{s}");
    assert!(
        s["log_dropped"].as_u64().unwrap_or(0) > 0,
        "the frozen stretch is counted: {s}"
    );
    assert_nothing_left(&s);
}

/// Unmounts the test's small filesystem however the test ends.
struct Mounted(std::path::PathBuf);

impl Drop for Mounted {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// On a full disk the only output used to be "cannot write summary.json", with an
/// empty summary, no outcome line, and a logger that crashed saying nothing. Now the logger
/// exits with EX_IOERR (74) at its first failed write, the launcher says so in its events and
/// runs on (the robot does not depend on the log), the samples the log misses are counted in
/// `log_dropped`, and the space reserved at start takes the summary. Needs root for the mount
/// (CI runs as root); elsewhere it says it did not run.
#[test]
fn a_full_disk_loses_the_log_but_not_the_run_nor_its_summary() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("a_full_disk_...: NOT RUN: mounting a small tmpfs needs root");
        return;
    }
    let out = temp_dir("full-disk");
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=256k,mode=0755", "tmpfs"])
        .arg(&out)
        .status()
        .expect("mount runs");
    assert!(
        mounted.success(),
        "mount a 256 KiB tmpfs on {}",
        out.display()
    );
    let _unmount = Mounted(out.clone());
    let o = Command::new(EXE)
        .arg("--config")
        .arg(repo().join("launch.toml"))
        .arg("--out")
        .arg(&out)
        .args(["--quiet", "--max-duration", "60s"])
        .args(["--set", "sim.time_scale=10"])
        .output()
        .expect("launcher runs");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stdout.contains("end: goal_reached"), "{stdout}\n{stderr}");
    let s = read_json(&out.join("summary.json")).expect("a complete summary.json");
    assert_eq!(o.status.code(), Some(0), "{s}");
    assert_eq!(s["end_reason"], "goal_reached", "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    assert_eq!(s["processes"]["logger"]["exit"], "exit status: 74", "{s}");
    assert!(
        s["events"].to_string().contains("logger cannot write"),
        "{s}"
    );
    assert!(s["log_dropped"].as_u64().unwrap_or(0) > 0, "{s}");
    assert!(!out.join(".reserve").exists(), "the reserve was given back");
    // A picture is there whole or not at all (the disk is full when they are drawn).
    let parts: Vec<String> = std::fs::read_dir(&out)
        .expect("run dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".part."))
        .collect();
    assert!(parts.is_empty(), "half-drawn pictures left: {parts:?}");
    assert_nothing_left(&s);
}

/// A frozen range sensor (SIGSTOP) in a sensed corridor. The planner stops planning on its last
/// scan once that is older than the hang bound (`watchdog_cycles + 2` cycles) and commands
/// stops; the launcher sees no scan for as long (and 0.5 s), declares the sensor hung and kills
/// it; with its default policy (`never`) the run ends as a fault, the robot stopped, no
/// collision.
#[test]
fn a_frozen_range_sensor_is_declared_hung_and_the_planner_stops_on_its_stale_scan() {
    let out = temp_dir("freeze-sensor");
    let child = launch(
        &out,
        &["--set", "scenario=\"scenarios/corridor_bend_sensed.toml\""],
    );
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "sensor"), libc::SIGSTOP);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert!(s["events"].to_string().contains("sensor hung"), "{s}");
    assert_eq!(s["robot_stopped"], true, "{s}");
    assert!(s.get("collision").is_none_or(Value::is_null), "{s}");
    // The planner refused the stale scan by itself, before the launcher acted.
    let refused = s["processes"]["planner"]["facts"]["counters"]["refused"].as_u64();
    assert!(refused.unwrap_or(0) > 0, "{s}");
    // And never planned past the bound: every setpoint more than 4 cycles after the last scan
    // (the default watchdog of 2 cycles, plus 2) commands a stop.
    let last_scan = jsonl(&out, "scan")
        .iter()
        .filter_map(|x| x["header"]["cycle"].as_u64())
        .max()
        .expect("some scans");
    let late: Vec<Value> = jsonl(&out, "setpoint")
        .into_iter()
        .filter(|x| {
            x["header"]["cycle"]
                .as_u64()
                .is_some_and(|c| c > last_scan + 4)
        })
        .collect();
    assert!(!late.is_empty(), "no setpoint after the sensor froze");
    for x in &late {
        assert_eq!(x["wheels"]["right_rad_s"], 0.0, "{x}");
        assert_eq!(x["wheels"]["left_rad_s"], 0.0, "{x}");
    }
    assert_nothing_left(&s);
}

/// A frozen bridge (SIGSTOP) is reported and restarted by its policy; the mission, which does
/// not depend on it, goes on. `extra` starts the bridge of `slot`.
fn a_frozen_bridge_is_restarted(slot: &str, extra: &[&str]) {
    let out = temp_dir(&format!("freeze-{slot}"));
    let child = launch(&out, extra);
    let status = wait_running(&out, 8);
    signal(pid_of(&status, slot), libc::SIGSTOP);
    let s = finish(child, &out);
    assert_eq!(
        s["reached"], true,
        "the robot does not depend on the bridge: {s}"
    );
    assert!(
        s["events"].to_string().contains(&format!("{slot} hung")),
        "{s}"
    );
    assert!(
        s["processes"][slot]["restarts"].as_u64().unwrap_or(0) >= 1,
        "{s}"
    );
    assert_nothing_left(&s);
}

#[test]
fn a_frozen_foxglove_bridge_is_reported_and_restarted() {
    a_frozen_bridge_is_restarted(
        "foxglove",
        &[
            "--swap",
            "foxglove=builtin",
            "--set",
            "foxglove.bind=\"127.0.0.1:0\"",
        ],
    );
}

/// Without a remote slot the Zenoh bridge only publishes, and restarts on failure by default.
#[test]
fn a_frozen_zenoh_bridge_is_reported_and_restarted() {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let tag = format!("apfnav/t{}_freeze", std::process::id());
    a_frozen_bridge_is_restarted(
        "zenoh",
        &[
            "--swap",
            "zenoh=builtin",
            "--set",
            &format!("zenoh.listen=[\"tcp/127.0.0.1:{port}\"]"),
            "--set",
            &format!("zenoh.key_prefix=\"{tag}/robot\""),
            "--set",
            &format!("zenoh.peer_prefix=\"{tag}/remote\""),
        ],
    );
}

/// A run over the virtual serial link at 2x (a 480 ms cycle in 240 ms: slow enough that no
/// setpoint is late on a loaded machine) with the virtual microcontroller's scheduled faults
/// of `mcu` (the `[mcu]` table, cycles counted from the first host setpoint).
fn board_fault_run(tag: &str, mcu: &[&str]) -> Value {
    let out = temp_dir(tag);
    let mut args = vec![
        "--set",
        "link.impl=\"virtual-serial\"",
        "--set",
        "sim.time_scale=2",
    ];
    for m in mcu {
        args.extend(["--set", m]);
    }
    let s = finish(launch(&out, &args), &out);
    assert_eq!(s["config"]["link"], "virtual-serial", "{s}");
    assert_eq!(
        s["pose_source"], "truth",
        "{tag}: scored on the true pose: {s}"
    );
    assert_nothing_left(&s);
    s
}

fn events_with<'a>(s: &'a Value, text: &str) -> Vec<&'a str> {
    s["events"]
        .as_array()
        .expect("events")
        .iter()
        .filter_map(Value::as_str)
        .filter(|e| e.contains(text))
        .collect()
}

/// A firmware stall of 3 cycles 20 cycles into the mission, the motors holding their last
/// command, with the cycle counter standing or counting the stalled slots: the run goes on to
/// the goal, the stall's travel measured from the counts, the reported error within 5 cm of
/// the true one, and every pose odometry marked degraded is an event in summary.json.
#[test]
fn a_firmware_stall_is_measured_and_every_flagged_cycle_is_an_event() {
    for counted in [false, true] {
        let tag = if counted {
            "stall-counted"
        } else {
            "stall-still"
        };
        let mut mcu = vec!["mcu.stall_after=20", "mcu.stall_cycles=3"];
        if counted {
            mcu.push("mcu.stall_counts_cycles=true");
        }
        let s = board_fault_run(tag, &mcu);
        assert_eq!(s["end_reason"], "goal_reached", "{tag}: {s}");
        let degraded = s["odometry_degraded_cycles"].as_u64().expect("a count");
        assert!(degraded >= 1, "{tag}: the stall was not flagged: {s}");
        assert_eq!(
            events_with(&s, "odometry degraded").len() as u64,
            degraded,
            "{tag}: {s}"
        );
        let reported = s["estimate"]["goal_error_m"].as_f64().expect("estimate");
        let truth = s["truth"]["goal_error_m"].as_f64().expect("truth");
        eprintln!("{tag}: true final error {truth:.4} m, reported {reported:.4} m");
        assert!((reported - truth).abs() < 0.05, "{tag}: {s}");
        assert_eq!(s["robot_stopped"], true, "{tag}: {s}");
        // Counted, the stall is no cycle of the board: the Setpoint that waited in its UART
        // through it reaches a cycle start 4 cycles after the Telemetry it answers, and is
        // refused (a stale Setpoint). (Standing, the counter keeps its age at 1.)
        if counted {
            let mcu = &s["processes"]["mcu"]["facts"]["counters"];
            assert!(mcu["aged_setpoints"].as_u64() >= Some(1), "{tag}: {mcu}");
        }
    }
}

/// A reset of the board 20 cycles into the mission, at a cycle start, mid-cycle and while a
/// Telemetry is on the wire: the run ends as a fault (exit 3) with the robot stopped and the
/// reset in the events; the Telemetry cut on the wire is counted as lost and named there.
#[test]
fn a_reset_mid_run_is_a_fault_with_the_robot_stopped_and_in_the_events() {
    for at in ["cycle-start", "mid-cycle", "telemetry"] {
        let reset_at = format!("mcu.reset_at=\"{at}\"");
        let s = board_fault_run(&format!("reset-{at}"), &["mcu.reset_after=20", &reset_at]);
        assert_eq!(s["end_reason"], "fault", "{at}: {s}");
        assert_eq!(s["reached"], false, "{at}: {s}");
        assert_eq!(s["robot_stopped"], true, "{at}: {s}");
        let resets = events_with(&s, "the microcontroller reset mid-run (link exit 75)");
        assert_eq!(resets.len(), 1, "{at}: {s}");
        let cut = at == "telemetry";
        assert_eq!(
            resets[0].contains("cut or corrupted, counted as lost"),
            cut,
            "{at}: {}",
            resets[0]
        );
        let link = &s["processes"]["link"]["facts"]["counters"];
        assert_eq!(link["mcu_resets"], 1, "{at}: {link}");
        assert_eq!(link["lost_frames"], u64::from(cut), "{at}: {link}");
    }
}

/// The route process (`--swap route=builtin`) killed mid-run: the planner has nothing to step
/// on, the link's watchdog stops the robot, and the run ends as a fault (its restart policy is
/// "never" by default, as the planner's).
#[test]
fn killing_the_route_process_stops_the_robot_by_the_links_watchdog() {
    let out = temp_dir("kill-route");
    let child = launch(
        &out,
        &[
            "--swap",
            "route=builtin",
            "--set",
            "scenario=\"scenarios/u_trap.toml\"",
        ],
    );
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "route"), libc::SIGKILL);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert!(
        s["events"]
            .to_string()
            .contains("route exited unexpectedly"),
        "{s}"
    );
    assert_link_failsafe_stopped(&out);
    assert_eq!(s["robot_stopped"], true);
    assert_nothing_left(&s);
}

/// A frozen route process is found by its own silence (upstream of the planner's), killed,
/// and the robot stopped.
#[test]
fn a_hung_route_process_is_detected_and_the_robot_stopped() {
    let out = temp_dir("stop-route");
    let child = launch(
        &out,
        &[
            "--swap",
            "route=builtin",
            "--set",
            "scenario=\"scenarios/u_trap.toml\"",
        ],
    );
    let status = wait_running(&out, 8);
    signal(pid_of(&status, "route"), libc::SIGSTOP);
    let s = finish(child, &out);
    assert_eq!(s["end_reason"], "fault", "{s}");
    assert!(s["events"].to_string().contains("route hung"), "{s}");
    assert!(!s["events"].to_string().contains("planner hung"), "{s}");
    assert_link_failsafe_stopped(&out);
    assert_nothing_left(&s);
}
