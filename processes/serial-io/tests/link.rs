#![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
//! serial-io and virtual-mcu end to end: the virtual MCU runs on a thread of the test (its
//! library entry), serial-io as the real binary, both over a real pseudo-terminal, and the test
//! acts as the planner on a real iceoryx2 bus in a namespace of its own.

use clap::Parser;
use runtime::{Bus, Clock, Input, MonotonicClock, Termination, WaitStrategy};
use shared_types::{
    CycleReport, SetpointSample, Stamp, Telemetry, WheelPair, STATUS_SIMULATED, STATUS_STOPPED,
    STATUS_WATCHDOG,
};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A namespace and a scratch directory no other test (or run) shares.
fn unique() -> (String, PathBuf) {
    let ns = format!(
        "t{}x{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    );
    let dir = std::env::temp_dir().join(format!("serial-io-test-{ns}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    (ns, dir)
}

/// Ends a test's namespace once every process and bus handle of it is gone: removes the 4-byte
/// node-counter segment iceoryx2 keeps per namespace and checks that nothing of the namespace is
/// left in /dev/shm.
fn remove_namespace(ns: &str) {
    runtime::Bus::remove_namespace_segment(ns).unwrap();
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .filter_map(Result::ok)
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| runtime::is_resource_of(name, ns))
        .collect();
    assert!(left.is_empty(), "left behind in /dev/shm: {left:?}");
}

fn scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml")
}

/// The fast cycle of the tests: 480 ms of robot time in 48 ms.
const CYCLE: &str = "480ms";
const TIME_SCALE: &str = "10";
const WALL_CYCLE: Duration = Duration::from_millis(48);

struct Mcu {
    termination: Termination,
    thread: JoinHandle<Result<serde_json::Value, String>>,
    link: PathBuf,
    truth: PathBuf,
}

fn start_mcu(dir: &Path, extra: &[&str]) -> Mcu {
    start_mcu_scaled(dir, extra, TIME_SCALE)
}

fn start_mcu_scaled(dir: &Path, extra: &[&str], time_scale: &str) -> Mcu {
    let link = dir.join("mcu.pty");
    let truth = dir.join("truth.txt");
    let time_scale = format!("time_scale={time_scale}");
    let mut argv: Vec<String> = [
        "virtual-mcu",
        "--pty-link",
        link.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--scenario",
        scenario().to_str().unwrap(),
        "--cycle",
        CYCLE,
        "--set",
        &time_scale,
        "--facts",
        dir.join("virtual-mcu.json").to_str().unwrap(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    argv.extend(extra.iter().map(|s| s.to_string()));
    let args = virtual_mcu::node::Args::try_parse_from(argv).unwrap();
    let termination = Termination::manual();
    let t = termination.clone();
    let thread = std::thread::spawn(move || {
        virtual_mcu::node::run(&args, &t)
            .map(|r| r.counters)
            .map_err(|e| e.to_string())
    });
    // The launcher waits for the symlink the same way.
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(
            Instant::now() < deadline,
            "virtual-mcu never created {link:?}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    Mcu {
        termination,
        thread,
        link,
        truth,
    }
}

impl Mcu {
    fn finish(self) -> serde_json::Value {
        self.termination.request();
        self.thread.join().unwrap().unwrap()
    }
}

/// serial-io as a child process. A test that fails half-way still ends it (SIGTERM, then
/// SIGKILL), so no serial-io outlives its test.
struct SerialIo(Child);

impl std::ops::Deref for SerialIo {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for SerialIo {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for SerialIo {
    fn drop(&mut self) {
        if !matches!(self.0.try_wait(), Ok(None)) {
            return;
        }
        // SAFETY: plain kill(2) on our own, not yet reaped child's pid.
        unsafe { libc::kill(self.0.id() as libc::pid_t, libc::SIGTERM) };
        let deadline = Instant::now() + Duration::from_secs(3);
        while matches!(self.0.try_wait(), Ok(None)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn spawn_serial_io(ns: &str, dir: &Path, port: &Path, extra: &[&str]) -> SerialIo {
    let child = Command::new(env!("CARGO_BIN_EXE_serial-io"))
        .args(["--namespace", ns, "--set"])
        .arg(format!("port=\"{}\"", port.display()))
        // The robot facts of the McuHello are checked against it.
        .args(["--scenario", scenario().to_str().unwrap()])
        .args([
            "--cycle",
            CYCLE,
            "--facts",
            dir.join("serial-io.json").to_str().unwrap(),
        ])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::from(
            std::fs::File::create(dir.join("serial-io.stderr")).unwrap(),
        ))
        .spawn()
        .unwrap();
    SerialIo(child)
}

fn wait_exit(child: &mut Child, within: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + within;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("serial-io did not exit within {within:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// SIGTERM, clean exit, and the facts file it wrote.
fn terminate(mut child: SerialIo, dir: &Path) -> serde_json::Value {
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let status = wait_exit(&mut child, Duration::from_secs(10));
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap_or_default();
    assert!(
        status.success(),
        "serial-io exited with {status}:\n{stderr}"
    );
    let facts: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("serial-io.json")).unwrap()).unwrap();
    facts["counters"].clone()
}

/// The test's stand-in for odometry + planner.
struct Planner {
    telemetry: Input<Telemetry>,
    reports: Input<CycleReport>,
    setpoints: runtime::Output<SetpointSample>,
    _bus: Bus,
}

impl Planner {
    fn new(ns: &str) -> Self {
        let bus = Bus::open(ns, "test-planner").unwrap();
        Self {
            telemetry: bus.input::<Telemetry>(64).unwrap(),
            reports: bus.input::<CycleReport>(64).unwrap(),
            setpoints: bus.output::<SetpointSample>().unwrap(),
            _bus: bus,
        }
    }

    /// The next telemetry sample, waiting on the event; `None` after `timeout`.
    fn next(&self, timeout: Duration) -> Option<Telemetry> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(t) = self.telemetry.try_take().unwrap() {
                return Some(t);
            }
            let left = deadline.checked_duration_since(Instant::now())?;
            self.telemetry
                .wait(WaitStrategy::Event, left, &MonotonicClock)
                .unwrap();
        }
    }

    /// Answers a telemetry sample as the pipeline would: same cycle, stamps carried along.
    fn answer(&mut self, t: &Telemetry, wheels: WheelPair) {
        let clock = MonotonicClock;
        let mut s = SetpointSample {
            wheels,
            ..Default::default()
        };
        s.header.cycle = t.header.cycle;
        s.header.stamps = t.header.stamps;
        for stamp in [
            Stamp::OdometryReceived,
            Stamp::OdometryPublished,
            Stamp::PlannerReceived,
            Stamp::PlannerPublished,
        ] {
            s.header.stamps.set(stamp, clock.now_ns());
        }
        self.setpoints.publish(s).unwrap();
    }

    fn drain_reports(&self) -> Vec<CycleReport> {
        let mut v = Vec::new();
        while let Some(r) = self.reports.try_take().unwrap() {
            v.push(r);
        }
        v
    }
}

fn mean_speeds(t: &Telemetry) -> (f64, f64) {
    let m = &t.measured[..t.n_periods as usize];
    let n = m.len().max(1) as f64;
    (
        m.iter().map(|w| w.right_rad_s).sum::<f64>() / n,
        m.iter().map(|w| w.left_rad_s).sum::<f64>() / n,
    )
}

const THREE: WheelPair = WheelPair {
    right_rad_s: 3.0,
    left_rad_s: 3.0,
};

/// Generous bound for "within a cycle or so": scheduling jitter on a loaded 2-core machine.
const SAMPLE_TIMEOUT: Duration = Duration::from_secs(5);

#[test]
fn closed_loop_through_the_serial_link_then_watchdog() {
    let (ns, dir) = unique();
    let mcu = start_mcu(&dir, &[]);
    let mut planner = Planner::new(&ns);
    let child = spawn_serial_io(&ns, &dir, &mcu.link, &["--set", "stale_setpoint_cycles=2"]);

    // Phase 1: answer every cycle with 3 rad/s on both wheels.
    let mut prev: Option<Telemetry> = None;
    let mut intervals = Vec::new();
    let mut answered = 0u64;
    let mut last = Telemetry::default();
    for _ in 0..40 {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .expect("telemetry stopped arriving while the planner answered every cycle");
        t.check().unwrap();
        assert_eq!(t.n_periods, 13, "{t:?}");
        assert_eq!(
            t.status & STATUS_SIMULATED,
            0,
            "a real link knows no true pose"
        );
        assert!((t.pi_period_s - 0.033).abs() < 1e-6, "{}", t.pi_period_s);
        assert!((t.lag_s - 0.051).abs() < 1e-5, "{}", t.lag_s);
        assert_ne!(t.header.stamps.get(Stamp::TelemetryArrived), 0);
        assert!(
            t.header.stamps.get(Stamp::TelemetryPublished)
                >= t.header.stamps.get(Stamp::TelemetryArrived)
        );
        if let Some(p) = prev {
            assert_eq!(t.header.cycle, p.header.cycle + 1, "a cycle is missing");
            intervals.push(
                t.header.stamps.get(Stamp::TelemetryArrived)
                    - p.header.stamps.get(Stamp::TelemetryArrived),
            );
        }
        planner.answer(&t, THREE);
        answered += 1;
        prev = Some(t);
        last = t;
    }
    let (r, l) = mean_speeds(&last);
    assert!(
        (r - 3.0).abs() < 0.15 && (l - 3.0).abs() < 0.15,
        "measured {r:.3}/{l:.3} rad/s, setpoint 3: {last:?}"
    );
    assert_eq!(last.setpoint_in_force, THREE);
    assert_eq!(last.setpoint_next, THREE);
    assert_eq!(last.status & STATUS_WATCHDOG, 0);
    assert!(last.last_setpoint_seq > 0 && last.last_setpoint_seq <= planner.setpoints.last_seq());
    intervals.sort_unstable();
    eprintln!(
        "telemetry interval at the host: median {:.2} ms, min {:.2}, max {:.2} (wall cycle {:?})",
        intervals[intervals.len() / 2] as f64 / 1e6,
        intervals[0] as f64 / 1e6,
        intervals[intervals.len() - 1] as f64 / 1e6,
        WALL_CYCLE
    );

    // Every setpoint written comes back as a complete cycle report.
    std::thread::sleep(WALL_CYCLE);
    let reports = planner.drain_reports();
    assert!(
        reports.len() as u64 >= answered - 1,
        "{} reports",
        reports.len()
    );
    // 13-period telemetry + setpoint, as sized by the encoder (90 B + 18 B in protocol v4).
    let telemetry_13 = link_protocol::TELEMETRY_FIXED_LEN
        + 13 * link_protocol::TELEMETRY_PERIOD_LEN
        + link_protocol::FRAME_OVERHEAD;
    let setpoint = link_protocol::SETPOINT_PAYLOAD_LEN + link_protocol::FRAME_OVERHEAD;
    assert_eq!((telemetry_13, setpoint), (90, 18));
    let expected_wire = (telemetry_13 + setpoint) as u64 * 10 * 1_000_000_000u64 / 115_200;
    let mut link_ns = Vec::new();
    for rep in &reports {
        let s = rep.header.stamps;
        for stamp in Stamp::ALL {
            assert_ne!(s.get(stamp), 0, "{} missing in {rep:?}", stamp.name());
        }
        for pair in Stamp::ALL.windows(2) {
            assert!(
                s.get(pair[0]) <= s.get(pair[1]),
                "{pair:?} out of order: {s:?}"
            );
        }
        assert_eq!(rep.wire_time_ns, expected_wire);
        assert!(rep.setpoint_seq > 0);
        link_ns.push(
            s.span_ns(Stamp::LinkReceived, Stamp::SetpointApplied)
                .unwrap(),
        );
    }
    link_ns.sort_unstable();
    eprintln!(
        "setpoint received -> written: median {:.1} us, max {:.1} us",
        link_ns[link_ns.len() / 2] as f64 / 1e3,
        link_ns[link_ns.len() - 1] as f64 / 1e3
    );

    // Phase 2: the planner goes quiet. The MCU's watchdog (and serial-io's fail-safe Stop) must
    // show within a few cycles, and the wheels must come to rest.
    let quiet_from = last.header.cycle;
    let mut watchdog_at = None;
    let mut rest_at = None;
    let mut stopped_seen = false;
    for _ in 0..12 {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .expect("telemetry must keep coming after the planner went quiet");
        let (r, l) = mean_speeds(&t);
        let peak = t.measured[..t.n_periods as usize]
            .iter()
            .map(|w| w.right_rad_s.abs().max(w.left_rad_s.abs()))
            .fold(0.0, f64::max);
        if t.status & STATUS_WATCHDOG != 0 && watchdog_at.is_none() {
            watchdog_at = Some(t.header.cycle - quiet_from);
        }
        if peak < 0.05 && rest_at.is_none() {
            rest_at = Some(t.header.cycle - quiet_from);
        }
        stopped_seen |= t.status & STATUS_STOPPED != 0;
        eprintln!(
            "quiet +{}: status {:#x} mean {r:.3}/{l:.3} peak {peak:.3}",
            t.header.cycle - quiet_from,
            t.status
        );
        last = t;
    }
    let watchdog_at = watchdog_at.expect("no STATUS_WATCHDOG after the planner went quiet");
    assert!(
        watchdog_at <= 5,
        "watchdog only {watchdog_at} cycles after the last setpoint"
    );
    let rest_at = rest_at.expect("the wheels never came to rest");
    assert!(
        rest_at <= 8,
        "wheels at rest only {rest_at} cycles after the last setpoint"
    );
    // STATUS_STOPPED comes from the fail-safe's Stop frame (the watchdog alone does not set it).
    assert!(
        stopped_seen,
        "the fail-safe Stop never showed as STATUS_STOPPED"
    );

    // Phase 3: the planner answers again. A Setpoint after a Stop resumes motion (protocol
    // section 8): the stopped state ends and the wheels get back to speed.
    let resume_from = last.header.cycle;
    planner.answer(&last, THREE);
    answered += 1;
    let mut moving_at = None;
    for _ in 0..12 {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .expect("telemetry stopped arriving after the planner resumed");
        let (r, l) = mean_speeds(&t);
        eprintln!(
            "resumed +{}: status {:#x} mean {r:.3}/{l:.3}",
            t.header.cycle - resume_from,
            t.status
        );
        if moving_at.is_none() && r > 2.5 && l > 2.5 {
            moving_at = Some(t.header.cycle - resume_from);
            assert_eq!(t.status & STATUS_STOPPED, 0, "moving but STOPPED: {t:?}");
        }
        planner.answer(&t, THREE);
        answered += 1;
    }
    let moving_at = moving_at.expect("the wheels did not move again after the Stop");
    assert!(
        moving_at <= 8,
        "back at speed only {moving_at} cycles after the planner resumed"
    );

    let c = terminate(child, &dir);
    eprintln!("serial-io counters: {c:#}");
    assert_eq!(c["frames_bad"]["total"], 0, "{c}");
    // Opening the port mid-frame may cost one partial frame before the handshake, no more.
    assert!(
        c["frames_bad_before_handshake"]["total"].as_u64().unwrap() <= 1,
        "{c}"
    );
    assert_eq!(c["duplicates"], 0);
    assert_eq!(c["setpoints_written"], answered);
    assert_eq!(c["stale_setpoint_stops"], 1);
    assert!(
        c["stop_frames_sent"].as_u64().unwrap() >= 6,
        "fail-safe + shutdown"
    );
    assert!(c["telemetry_published"].as_u64().unwrap() >= 64);
    assert!(c["bytes_in"].as_u64().unwrap() >= 64 * 82);

    let truth_path = mcu.truth.clone();
    let m = mcu.finish();
    eprintln!("virtual-mcu counters: {m:#}");
    assert!(m["setpoints_applied"].as_u64().unwrap() >= answered - 1);
    assert!(m["stops"].as_u64().unwrap() >= 1);
    assert_eq!(m["bad_frames"], 0);
    let truth = std::fs::read_to_string(truth_path).unwrap();
    let lines: Vec<Vec<f64>> = truth
        .lines()
        .map(|l| l.split(' ').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(lines.len() as u64, m["cycles"].as_u64().unwrap());
    let (a, b) = (&lines[0], &lines[lines.len() - 1]);
    let moved = ((b[1] - a[1]).powi(2) + (b[2] - a[2]).powi(2)).sqrt();
    assert!(moved > 0.5, "the robot moved only {moved} m");
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn corrupted_bytes_are_counted_and_the_run_goes_on() {
    let (ns, dir) = unique();
    let mcu = start_mcu(&dir, &["--corrupt-rate", "0.003", "--fault-seed", "7"]);
    let mut planner = Planner::new(&ns);
    let child = spawn_serial_io(
        &ns,
        &dir,
        &mcu.link,
        &["--set", "stale_setpoint_cycles=1000"],
    );
    let mut got = 0u64;
    let mut first_cycle = None;
    let mut last_cycle = 0;
    let mut best = 0.0f64;
    while got < 60 {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .expect("telemetry stopped arriving on a noisy link");
        t.check().unwrap();
        first_cycle.get_or_insert(t.header.cycle);
        assert!(
            t.header.cycle > last_cycle || got == 0,
            "cycle numbers went back"
        );
        last_cycle = t.header.cycle;
        best = best.max(mean_speeds(&t).0);
        planner.answer(&t, THREE);
        got += 1;
    }
    let c = terminate(child, &dir);
    let m = mcu.finish();
    eprintln!(
        "serial-io counters: {c:#}\nvirtual-mcu faults: {:#}",
        m["faults"]
    );
    let bad = c["frames_bad"]["total"].as_u64().unwrap();
    assert!(bad > 0, "no bad frame counted: {c}");
    assert!(m["faults"]["corrupted_tx_bytes"].as_u64().unwrap() > 0);
    assert!(c["telemetry_published"].as_u64().unwrap() >= 60);
    let skipped = last_cycle - first_cycle.unwrap() + 1 - got;
    eprintln!(
        "{bad} bad frames, {skipped} cycles missing of {}",
        got + skipped
    );
    assert!(
        best > 2.5,
        "the robot never got going through the noise: best {best}"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The port vanishes mid-run (the board unplugged) and comes back: serial-io reopens it and
/// the board boots. A port reopened after telemetry flowed is a reset (on an Arduino opening
/// the port resets the board): the boot McuHello is answered with a HostHello and Stop, and
/// serial-io ends with `EXIT_MCU_RESET`; the wheels stay stopped.
#[test]
fn a_port_reopened_mid_run_is_a_reset_and_the_wheels_end_stopped() {
    let (ns, dir) = unique();
    let mcu = start_mcu(&dir, &["--vanish-at-cycle", "15", "--vanish-for", "300ms"]);
    let mut planner = Planner::new(&ns);
    let mut child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let deadline = Instant::now() + Duration::from_secs(60);
    let status = loop {
        if let Some(t) = planner.next(Duration::from_millis(100)) {
            planner.answer(&t, THREE);
        }
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "serial-io never ended the run");
    };
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(runtime::EXIT_MCU_RESET), "{stderr}");
    assert!(
        stderr.contains("reset during the run (the port was reopened after the link was lost"),
        "{stderr}"
    );
    // The microcontroller runs on: let it show that the wheels stay stopped.
    std::thread::sleep(Duration::from_millis(500));
    let truth_path = mcu.truth.clone();
    let m = mcu.finish();
    let facts: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("serial-io.json")).unwrap()).unwrap();
    let c = &facts["counters"];
    eprintln!("serial-io counters: {c:#}\nvirtual-mcu counters: {m:#}");
    assert_eq!(m["faults"]["vanishes"], 1);
    assert_eq!(m["reboots"], 1, "{m}");
    assert!(c["link_losses"].as_u64().unwrap() >= 1, "{c}");
    assert_eq!(c["mcu_resets"], 1, "{c}");
    assert_eq!(c["reconnects"], 0, "{c}");
    assert!(
        m["stops"].as_u64().unwrap() >= 1,
        "the Stop reached the MCU: {m}"
    );
    assert_eq!(m["stopped_at_end"], true, "{m}");
    let truth: Vec<Vec<f64>> = std::fs::read_to_string(truth_path)
        .unwrap()
        .lines()
        .map(|l| {
            l.split_whitespace()
                .take(3)
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect();
    assert!(truth.len() > 20, "{} cycles", truth.len());
    let rest = &truth[truth.len() - 4..];
    assert!(
        rest.windows(2)
            .all(|w| (w[1][1] - w[0][1]).hypot(w[1][2] - w[0][2]) < 5e-4),
        "the robot still moves: {rest:?}"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_version_mismatch_is_refused_naming_both_versions() {
    let (ns, dir) = unique();
    let mcu = start_mcu(&dir, &["--announce-version", "2"]);
    let planner = Planner::new(&ns);
    let mut child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let status = wait_exit(&mut child, Duration::from_secs(10));
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("microcontroller speaks protocol v2, host speaks v4"),
        "{stderr}"
    );
    assert!(
        stderr.contains("mcu.pty"),
        "the error names the port: {stderr}"
    );
    let m = mcu.finish();
    assert_eq!(
        m["setpoints_applied"], 0,
        "no setpoint after a refused handshake"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_mismatch_is_refused_naming_the_fact_and_both_values() {
    // The host's scenario has 30 mm wheels; the microcontroller announces the paper's 34 mm.
    let (ns, dir) = unique();
    let other = dir.join("other-robot.toml");
    let text = std::fs::read_to_string(scenario()).unwrap();
    std::fs::write(
        &other,
        text.replace("wheel_radius_m = 0.034", "wheel_radius_m = 0.030"),
    )
    .unwrap();
    let mcu = start_mcu(&dir, &[]);
    let planner = Planner::new(&ns);
    let mut child = SerialIo(
        Command::new(env!("CARGO_BIN_EXE_serial-io"))
            .args(["--namespace", &ns, "--set"])
            .arg(format!("port=\"{}\"", mcu.link.display()))
            .args(["--scenario", other.to_str().unwrap(), "--cycle", CYCLE])
            .stdout(Stdio::null())
            .stderr(Stdio::from(
                std::fs::File::create(dir.join("serial-io.stderr")).unwrap(),
            ))
            .spawn()
            .unwrap(),
    );
    let status = wait_exit(&mut child, Duration::from_secs(10));
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains(
            "robot mismatch: microcontroller reports wheel radius 34000 um, host expects 30000 um"
        ),
        "{stderr}"
    );
    assert!(
        stderr.contains("other-robot.toml"),
        "names the scenario: {stderr}"
    );
    assert!(stderr.contains("link refused"), "{stderr}");
    let m = mcu.finish();
    assert_eq!(
        m["setpoints_applied"], 0,
        "no setpoint after a refused handshake"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_silent_port_fails_the_handshake_with_a_clear_error() {
    let (ns, dir) = unique();
    // A pty nobody answers on.
    let pty = virtual_mcu::Pty::open().unwrap();
    let mut child = spawn_serial_io(
        &ns,
        &dir,
        pty.slave_path(),
        &["--set", "hello_timeout=600ms"],
    );
    let status = wait_exit(&mut child, Duration::from_secs(10));
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no McuHello from"), "{stderr}");
    assert!(
        !stderr.contains("frames rejected"),
        "nothing arrived: {stderr}"
    );
    assert!(
        stderr.contains(pty.slave_path().to_str().unwrap()),
        "{stderr}"
    );
    // It asked: at least the first HostHello and one repeat (every 500 ms) reached the pty.
    let mut buf = [0u8; 256];
    let n = pty.read(&mut buf).unwrap();
    let hellos = link_protocol::Decoder::new()
        .feed(&buf[..n])
        .filter(|f| matches!(f, Ok(f) if matches!(f.message, link_protocol::Message::HostHello(_))))
        .count();
    assert!(
        hellos >= 2,
        "{hellos} HostHello frames in {:02X?}",
        &buf[..n]
    );
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_missing_port_is_a_clear_error() {
    let (ns, dir) = unique();
    let mut child = spawn_serial_io(&ns, &dir, &dir.join("no-such-port"), &[]);
    let status = wait_exit(&mut child, Duration::from_secs(10));
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("opening serial port") && stderr.contains("no-such-port"),
        "{stderr}"
    );
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_stop_command_stops_the_wheels_at_once() {
    let (ns, dir) = unique();
    // At 4x: at 10x a loaded machine's late answers are refused for their age (2 cycles of
    // 48 ms) and the robot may not reach speed within the test's cycles.
    let mcu = start_mcu_scaled(&dir, &[], GAP_TIME_SCALE);
    let mut planner = Planner::new(&ns);
    let bus = Bus::open(&ns, "test-launcher").unwrap();
    let mut commands = bus.output::<shared_types::Command>().unwrap();
    let child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let mut stop_cycle = None;
    let mut stopped_seen = None;
    for _ in 0..30 {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .expect("telemetry stopped arriving");
        if stop_cycle.is_none() && t.header.cycle >= 10 && mean_speeds(&t).0 > 2.5 {
            commands
                .publish(shared_types::Command {
                    kind: shared_types::CommandKind::Stop as u32,
                    ..Default::default()
                })
                .unwrap();
            stop_cycle = Some(t.header.cycle);
        }
        if let Some(s) = stop_cycle {
            if t.status & shared_types::STATUS_STOPPED != 0 && stopped_seen.is_none() {
                stopped_seen = Some(t.header.cycle - s);
                assert_eq!(t.setpoint_in_force, WheelPair::default());
            }
        }
        // The planner keeps answering: serial-io must not forward anything after the Stop.
        planner.answer(&t, THREE);
    }
    // One more cycle, unanswered, before serial-io is stopped: the last answer is then
    // written or withheld, not still waiting in its queue when the signal comes.
    planner
        .next(SAMPLE_TIMEOUT)
        .expect("telemetry stopped arriving");
    let stop_cycle = stop_cycle.expect("the robot never reached speed");
    let after = stopped_seen.expect("STATUS_STOPPED never showed after the Stop command");
    assert!(after <= 2, "stopped only {after} cycles after the command");
    let c = terminate(child, &dir);
    let m = mcu.finish();
    assert_eq!(c["stopped_by_command"], true);
    assert!(c["setpoints_after_stop"].as_u64().unwrap() >= 10, "{c}");
    // Every answer was either written before the Stop or withheld after it.
    assert_eq!(
        c["setpoints_written"].as_u64().unwrap() + c["setpoints_after_stop"].as_u64().unwrap(),
        30,
        "{c}"
    );
    assert!(
        c["setpoints_written"].as_u64().unwrap() >= 3,
        "stopped at cycle {stop_cycle}: {c}"
    );
    assert!(m["stops"].as_u64().unwrap() >= 1);
    drop((planner, commands, bus));
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Largest measured wheel speed of any period of `t`.
fn peak_speed(t: &Telemetry) -> f64 {
    t.measured[..t.n_periods as usize]
        .iter()
        .map(|w| w.right_rad_s.abs().max(w.left_rad_s.abs()))
        .fold(0.0, f64::max)
}

/// Answers `cycles` telemetry samples with 3 rad/s; returns the samples seen.
fn drive(planner: &mut Planner, cycles: usize, what: &str) -> Vec<Telemetry> {
    let mut seen: Vec<Telemetry> = Vec::with_capacity(cycles);
    while seen.len() < cycles {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .unwrap_or_else(|| panic!("{what}: telemetry stopped arriving"));
        t.check().unwrap();
        if let Some(p) = seen.last() {
            assert!(t.header.cycle > p.header.cycle, "{what}: cycle went back");
        }
        planner.answer(&t, THREE);
        seen.push(t);
    }
    seen
}

/// The planner goes quiet: the wheels must come to rest (the MCU's watchdog, the host's
/// fail-safe Stop) within a few cycles. Returns how many cycles it took.
fn quiet_until_rest(planner: &Planner, what: &str) -> u64 {
    let mut from = None;
    for _ in 0..12 {
        let t = planner
            .next(SAMPLE_TIMEOUT)
            .unwrap_or_else(|| panic!("{what}: telemetry stopped after the planner went quiet"));
        let from = *from.get_or_insert(t.header.cycle);
        if peak_speed(&t) < 0.05 && t.setpoint_in_force == WheelPair::default() {
            return t.header.cycle - from;
        }
    }
    panic!("{what}: the wheels never came to rest after the planner went quiet");
}

/// The cycles missing between the first and the last sample seen.
fn missing_cycles(seen: &[Telemetry]) -> Vec<u64> {
    seen.windows(2)
        .flat_map(|w| w[0].header.cycle + 1..w[1].header.cycle)
        .collect()
}

fn count(v: &serde_json::Value, key: &str) -> u64 {
    v[key]
        .as_u64()
        .unwrap_or_else(|| panic!("no counter {key} in {v}"))
}

#[test]
fn dropped_frames_are_lost_whole_and_the_run_goes_on() {
    const SEED: u64 = 11;
    const RATE: f64 = 0.1;
    let (ns, dir) = unique();
    let seed = SEED.to_string();
    let rate = RATE.to_string();
    let mcu = start_mcu(&dir, &["--drop-rate", &rate, "--fault-seed", &seed]);
    let mut planner = Planner::new(&ns);
    let child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let seen = drive(&mut planner, 50, "drops");
    let rest = quiet_until_rest(&planner, "drops");
    let c = terminate(child, &dir);
    let m = mcu.finish();
    let f = &m["faults"];
    eprintln!("serial-io counters: {c:#}\nvirtual-mcu counters: {m:#}");

    // MCU -> host: the transmit side draws once per cycle (nothing else is injected), so the
    // same seed drops the same Telemetry frames in every run: the cycles the planner missed are
    // exactly the dropped ones.
    let mut model = virtual_mcu::FaultInjector::new(virtual_mcu::FaultConfig {
        drop_rate: RATE,
        seed: SEED,
        ..Default::default()
    });
    let dropped: Vec<u64> = (0..count(&m, "cycles"))
        .filter(|_| model.drop_tx_frame())
        .collect();
    assert_eq!(count(f, "dropped_tx_frames"), dropped.len() as u64);
    let (first, last) = (seen[0].header.cycle, seen[seen.len() - 1].header.cycle);
    let expected: Vec<u64> = dropped
        .iter()
        .copied()
        .filter(|&k| k > first && k < last)
        .collect();
    let missing = missing_cycles(&seen);
    assert!(!missing.is_empty(), "no Telemetry lost at {RATE}");
    assert_eq!(missing, expected, "missing cycles vs dropped frames");
    let lost = count(&c, "lost_frames");
    assert!(
        missing.len() as u64 <= lost && lost <= dropped.len() as u64,
        "host lost {lost}, planner missed {}, MCU dropped {}",
        missing.len(),
        dropped.len()
    );
    // Frames vanish whole: nothing arrives damaged, twice or out of order, on either side.
    assert_eq!(c["frames_bad"]["total"], 0, "{c}");
    assert!(
        count(&c["frames_bad_before_handshake"], "total") <= 1,
        "{c}"
    );
    assert_eq!(m["bad_frames"], 0, "{m}");
    assert_eq!(c["duplicates"], 0);
    assert_eq!(c["out_of_order"], 0);
    assert_eq!(m["stale_setpoints"], 0);
    // Host -> MCU: every Setpoint written was applied or dropped.
    let (written, applied) = (
        count(&c, "setpoints_written"),
        count(&m, "setpoints_applied"),
    );
    let dropped_rx = count(f, "dropped_rx_frames");
    assert!(dropped_rx > 0, "no host frame dropped at {RATE}");
    assert!(
        applied <= written && written <= applied + dropped_rx,
        "written {written}, applied {applied}, dropped {dropped_rx}"
    );
    // The robot drove, and stopped when the planner went quiet.
    let best = seen.iter().map(|t| mean_speeds(t).0).fold(0.0, f64::max);
    assert!(best > 2.5, "the robot never got going: best {best}");
    assert!(
        rest <= 8,
        "at rest only {rest} cycles after the planner went quiet"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn delayed_frames_arrive_late_but_all_and_in_order() {
    const SEED: u64 = 5;
    const RATE: f64 = 0.3;
    const DELAY: Duration = Duration::from_millis(20);
    let (ns, dir) = unique();
    let seed = SEED.to_string();
    let rate = RATE.to_string();
    let mcu = start_mcu(
        &dir,
        &[
            "--delay-rate",
            &rate,
            "--delay",
            "20ms",
            "--fault-seed",
            &seed,
        ],
    );
    let mut planner = Planner::new(&ns);
    let child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let seen = drive(&mut planner, 40, "delays");
    let rest = quiet_until_rest(&planner, "delays");
    let c = terminate(child, &dir);
    let m = mcu.finish();
    let f = &m["faults"];
    eprintln!("serial-io counters: {c:#}\nvirtual-mcu counters: {m:#}");

    // The same seed delays the same cycles' Telemetry in every run (one draw per cycle).
    let mut model = virtual_mcu::FaultInjector::new(virtual_mcu::FaultConfig {
        delay_rate: RATE,
        delay: DELAY,
        seed: SEED,
        ..Default::default()
    });
    let delayed: Vec<u64> = (0..count(&m, "cycles"))
        .filter(|_| model.delay_tx_frame().is_some())
        .collect();
    assert_eq!(count(f, "delayed_frames"), delayed.len() as u64);
    // A delay (shorter than a cycle) loses nothing and reorders nothing.
    assert_eq!(missing_cycles(&seen), Vec::<u64>::new());
    assert_eq!(c["lost_frames"], 0, "{c}");
    assert_eq!(c["out_of_order"], 0);
    assert_eq!(c["duplicates"], 0);
    assert_eq!(c["frames_bad"]["total"], 0, "{c}");
    assert_eq!(m["bad_frames"], 0, "{m}");
    // The delays are real: a delayed frame after an undelayed one arrives later than a cycle
    // after it (one-sided: scheduling jitter only makes intervals longer on average).
    let arrived = |t: &Telemetry| t.header.stamps.get(Stamp::TelemetryArrived);
    let late: Vec<u64> = seen
        .windows(2)
        .filter(|w| {
            let k = w[1].header.cycle;
            delayed.contains(&k) && !delayed.contains(&(k - 1))
        })
        .map(|w| arrived(&w[1]).saturating_sub(arrived(&w[0])))
        .collect();
    assert!(!late.is_empty(), "no delayed frame among the samples seen");
    let threshold = (WALL_CYCLE + DELAY / 2).as_nanos() as u64;
    assert!(
        late.iter().any(|&ns| ns > threshold),
        "no delayed frame arrived late: intervals {late:?} ns"
    );
    let best = seen.iter().map(|t| mean_speeds(t).0).fold(0.0, f64::max);
    assert!(best > 2.5, "the robot never got going: best {best}");
    assert!(
        rest <= 8,
        "at rest only {rest} cycles after the planner went quiet"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn noise_bursts_are_rejected_and_cost_at_most_the_next_frame() {
    const SEED: u64 = 3;
    const EVERY: u64 = 5;
    let (ns, dir) = unique();
    let seed = SEED.to_string();
    let every = EVERY.to_string();
    let mcu = start_mcu(
        &dir,
        &["--noise-burst-every", &every, "--fault-seed", &seed],
    );
    let mut planner = Planner::new(&ns);
    let child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let seen = drive(&mut planner, 40, "noise");
    let rest = quiet_until_rest(&planner, "noise");
    let c = terminate(child, &dir);
    let m = mcu.finish();
    let f = &m["faults"];
    eprintln!("serial-io counters: {c:#}\nvirtual-mcu counters: {m:#}");

    // Burst i (i = 1, 2, ...) follows the Telemetry of cycle EVERY * i - 1. Its bytes are the
    // same in every run with this seed: rebuild them and predict what the host sees. The pieces
    // between its zeros are rejected junk frames; the piece after its last zero merges with the
    // next Telemetry (cycle EVERY * i), which is then lost, unless the burst ended in 0x00.
    let bursts = count(f, "noise_bursts");
    assert!(bursts >= 6, "{f}");
    assert_eq!(count(f, "noise_bytes"), 32 * bursts);
    let mut model = virtual_mcu::FaultInjector::new(virtual_mcu::FaultConfig {
        noise_burst_every: EVERY,
        seed: SEED,
        ..Default::default()
    });
    let (first, last) = (seen[0].header.cycle, seen[seen.len() - 1].header.cycle);
    let mut expected_missing = Vec::new();
    let (mut bad_seen, mut bad_all, mut lost_all) = (0u64, 0u64, 0u64);
    for i in 1..=bursts {
        let noise = model.noise_burst(EVERY * i).unwrap();
        let pieces: Vec<&[u8]> = noise.split(|&b| b == 0).collect();
        let (tail, junk) = pieces.split_last().unwrap();
        for p in junk.iter().filter(|p| !p.is_empty()) {
            assert!(link_protocol::decode(p).is_err(), "burst {i}: {p:02X?}");
        }
        let merged = u64::from(!tail.is_empty());
        let bad = junk.iter().filter(|p| !p.is_empty()).count() as u64 + merged;
        bad_all += bad;
        lost_all += merged;
        let next = EVERY * i;
        if next > first && next < last {
            bad_seen += bad;
            if merged == 1 {
                expected_missing.push(next);
            }
        }
    }
    let missing = missing_cycles(&seen);
    assert_eq!(missing, expected_missing, "missing cycles vs noise bursts");
    assert!(!missing.is_empty(), "no burst hit a frame");
    let bad = count(&c["frames_bad"], "total");
    let lost = count(&c, "lost_frames");
    assert!(
        bad_seen <= bad && bad <= bad_all,
        "host rejected {bad}; bursts seen predict {bad_seen}, all bursts {bad_all}"
    );
    assert!(
        missing.len() as u64 <= lost && lost <= lost_all,
        "host lost {lost}; bursts predict {} seen, {lost_all} all",
        missing.len()
    );
    // Nothing of the noise was taken for a frame.
    assert_eq!(c["mcu_hellos"], 1, "{c}");
    assert_eq!(c["duplicates"], 0);
    assert_eq!(c["out_of_order"], 0);
    assert_eq!(c["link_losses"], 0, "{c}");
    let best = seen.iter().map(|t| mean_speeds(t).0).fold(0.0, f64::max);
    assert!(best > 2.5, "the robot never got going: best {best}");
    assert!(
        rest <= 8,
        "at rest only {rest} cycles after the planner went quiet"
    );
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A real protocol v2 microcontroller: its McuHello has the 9-byte v2 payload (no robot facts).
/// The framing is the same since v2, so the Hello decodes and is refused naming both versions.
#[test]
fn a_protocol_v2_mcu_hello_is_refused_naming_both_versions() {
    let (ns, dir) = unique();
    let pty = virtual_mcu::Pty::open().unwrap();
    let mut child = spawn_serial_io(&ns, &dir, pty.slave_path(), &["--set", "hello_timeout=2s"]);
    // The v2 test vector `mcu_hello` (protocol v2, firmware 0x0102, 30 ms, 13 periods, 2).
    let v2_hello = [
        0x00, 0x02, 0x81, 0x01, 0x07, 0x09, 0x02, 0x02, 0x01, 0x30, 0x75, 0x01, 0x03, 0x0D, 0x02,
        0x89, 0xDB, 0x9B, 0x80, 0x00,
    ];
    assert_eq!(
        link_protocol::decode(&v2_hello[1..]).map(|f| f.message),
        Ok(link_protocol::Message::McuHello(link_protocol::McuHello {
            protocol_version: 2,
            firmware_version: 0x0102,
            pi_period_us: 30_000,
            max_periods: 13,
            watchdog_cycles: 2,
            robot: link_protocol::RobotFacts {
                counts_per_wheel_rev: 0,
                wheel_radius_um: 0,
                wheel_separation_um: 0,
                turn_sign: 0,
            },
        }))
    );
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "serial-io did not give up");
        let _ = pty.write(&v2_hello);
        std::thread::sleep(Duration::from_millis(50));
    };
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("microcontroller speaks protocol v2, host speaks v4; link refused"),
        "{stderr}"
    );
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_protocol_v1_peer_is_named_in_the_handshake_error() {
    let (ns, dir) = unique();
    let pty = virtual_mcu::Pty::open().unwrap();
    let mut child = spawn_serial_io(
        &ns,
        &dir,
        pty.slave_path(),
        &["--set", "hello_timeout=600ms"],
    );
    // A protocol v1 McuHello (CRC inside the COBS encoding, no trailer), repeated: whatever
    // arrives before serial-io opened the port is discarded.
    let v1_hello = [
        0x00, 0x02, 0x81, 0x01, 0x07, 0x09, 0x01, 0x02, 0x01, 0x30, 0x75, 0x01, 0x05, 0x0D, 0x02,
        0x66, 0x66, 0x00,
    ];
    let deadline = Instant::now() + Duration::from_secs(10);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "serial-io did not give up");
        let _ = pty.write(&v1_hello);
        std::thread::sleep(Duration::from_millis(50));
    };
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap();
    assert_eq!(status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("no McuHello from"), "{stderr}");
    assert!(
        stderr.contains("with a malformed trailer") && stderr.contains("protocol v1"),
        "{stderr}"
    );
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
}

// Lost telemetry frames cost no accuracy, because odometry bridges the gap from the
// encoder counts (Telemetry.v2). Odometry and the planner are the pipeline's own stages, stepped
// by the test on each telemetry sample as serial-io publishes it (the odometry and planner
// processes run the same steps), so every cycle is answered at once: with the same seed and
// the loss scheduled relative to the first setpoint, every run is the same mission.

/// The missions run at 4x: a 480 ms cycle in 120 ms.
const GAP_TIME_SCALE: &str = "4";

/// What one mission over the serial link ended with.
#[derive(Debug, Clone, Copy)]
struct GapRun {
    /// Distance from the goal of the virtual microcontroller's true pose at the end.
    true_error_m: f64,
    reached: bool,
    /// Cycles odometry bridged, in all.
    bridged_cycles: u64,
    /// How much farther odometry was from the true pose at the first sample after the gap
    /// than at the last one before it (0 without a gap).
    gap_odometry_error_m: f64,
    /// A setpoint took effect a cycle late (a host stall): the run is not the same mission.
    disturbed: bool,
    /// Distance from the goal of odometry's last pose: the error the run reports.
    reported_error_m: f64,
    /// Poses odometry marked degraded.
    degraded: u64,
    /// serial-io ended by itself, with this exit code (a reset mid-run ends the link).
    link_exit: Option<i32>,
    /// The true pose did not move over the last cycles the virtual microcontroller ran.
    robot_stopped_at_end: bool,
    /// Setpoints the virtual microcontroller refused for their age.
    aged_setpoints: u64,
    /// serial-io's `lost_frames`.
    lost_frames: u64,
    /// serial-io's FAULT line says that a frame arrived cut and was counted as lost.
    fault_names_a_cut_frame: bool,
    /// serial-io's FAULT line says that a Telemetry of the board confirmed the stop.
    stop_confirmed: bool,
}

/// Experiment 2 over serial-io and the virtual microcontroller, with `mcu_args` (the loss) and
/// odometry bridging gaps or not.
fn mission_over_the_serial_link(mcu_args: &[&str], bridge_gaps: bool) -> GapRun {
    use stages::{OdometryConfig, OdometryStage, PlannerStage};
    let (sc, _) = scenario::Scenario::load(&scenario()).unwrap();
    let options = mission::MissionOptions::EXPERIMENT_2;
    let (ns, dir) = unique();
    // 120 ms cycles: 110 ms for each answer to arrive, room for a loaded machine's stalls.
    let mcu = start_mcu_scaled(&dir, mcu_args, GAP_TIME_SCALE);
    let mut planner = Planner::new(&ns);
    let child = spawn_serial_io(&ns, &dir, &mcu.link, &[]);
    let mut odometry = OdometryStage::new(OdometryConfig {
        bridge_gaps,
        ..options.odometry_config(&sc)
    });
    let mut plan = PlannerStage::new(options.planner_config(&sc), &sc);
    let settle = u64::from(options.sim.actuation_delay_cycles) + 2;
    let (mut samples, mut bridged_cycles, mut after_final) = (0u64, 0u64, None::<u64>);
    let (mut last_answer, mut disturbed, mut reached) = (0u64, false, false);
    let (mut degraded, mut link_exit) = (0u64, None);
    let mut child = child;
    // (MCU cycle, odometry pose) of every sample.
    let mut poses = Vec::new();
    while after_final.is_none_or(|n| n < settle) {
        let waiting = Instant::now();
        let t = loop {
            if let Some(t) = planner.next(Duration::from_millis(200)) {
                break Some(t);
            }
            if let Some(status) = child.try_wait().unwrap() {
                link_exit = status.code().or(Some(-1));
                break None;
            }
            assert!(
                waiting.elapsed() < SAMPLE_TIMEOUT,
                "telemetry stopped arriving during the mission"
            );
        };
        let Some(t) = t else {
            break;
        };
        samples += 1;
        assert!(samples < 300, "the mission never ended");
        // Every answer must have taken effect at the next cycle start.
        if t.last_setpoint_seq != last_answer && !disturbed {
            eprintln!(
                "late setpoint: MCU cycle {} echoes setpoint {}, the last answer was {}",
                t.mcu_cycle, t.last_setpoint_seq, last_answer
            );
        }
        disturbed |= t.last_setpoint_seq != last_answer;
        let pose = odometry
            .step(&t)
            .expect("serial-io publishes valid telemetry");
        bridged_cycles += u64::from(pose.bridged_cycles);
        degraded += u64::from(pose.link_status & shared_types::POSE_DEGRADED != 0);
        poses.push((t.mcu_cycle, pose.pose));
        let s = plan.step(&pose).expect("odometry publishes valid poses");
        planner.answer(&t, s.wheels);
        last_answer = planner.setpoints.last_seq();
        if let Some(n) = after_final.as_mut() {
            *n += 1;
        } else if s.mission_state().is_some_and(|m| m.is_final()) {
            reached = s.mission_state() == Some(shared_types::MissionState::GoalReached);
            after_final = Some(0);
        }
    }
    let truth_path = mcu.truth.clone();
    let link_counters = if link_exit.is_some() {
        // The microcontroller runs on: let it show whether the wheels stay stopped.
        std::thread::sleep(Duration::from_millis(1000));
        let facts: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("serial-io.json")).unwrap()).unwrap();
        facts["counters"].clone()
    } else {
        terminate(child, &dir)
    };
    let stderr = std::fs::read_to_string(dir.join("serial-io.stderr")).unwrap_or_default();
    let fault_names_a_cut_frame = stderr
        .lines()
        .any(|l| l.contains("FAULT") && l.contains("cut or corrupted, counted as lost"));
    let stop_confirmed = stderr
        .lines()
        .any(|l| l.contains("FAULT") && l.contains("the board reports its wheels stopped"));
    let m = mcu.finish();
    // `cycle x y theta` per cycle: the true pose at the end of each MCU cycle.
    let truth: Vec<Vec<f64>> = std::fs::read_to_string(truth_path)
        .unwrap()
        .lines()
        .map(|l| l.split_whitespace().map(|v| v.parse().unwrap()).collect())
        .collect();
    let last = truth.last().expect("a truth line");
    let true_error_m = (last[1] - sc.goal.x_m).hypot(last[2] - sc.goal.y_m);
    let odometry_error = |(cycle, p): (u32, shared_types::PoseSample)| {
        let v = truth
            .iter()
            .find(|v| v[0] as u32 == cycle)
            .expect("a truth line per cycle");
        (p.x_m - v[1]).hypot(p.y_m - v[2])
    };
    // At rest: the last three cycles moved the robot less than 0.5 mm.
    let robot_stopped_at_end = truth.len() > 3
        && truth[truth.len() - 3..]
            .windows(2)
            .all(|w| (w[1][1] - w[0][1]).hypot(w[1][2] - w[0][2]) < 5e-4);
    let reported_error_m = poses.last().map_or(f64::NAN, |(_, p)| {
        (p.x_m - sc.goal.x_m).hypot(p.y_m - sc.goal.y_m)
    });
    let gap_odometry_error_m = poses
        .windows(2)
        .find(|w| w[1].0.wrapping_sub(w[0].0) > 1)
        .map_or(0.0, |w| odometry_error(w[1]) - odometry_error(w[0]));
    drop(planner);
    remove_namespace(&ns);
    std::fs::remove_dir_all(&dir).unwrap();
    let run = GapRun {
        true_error_m,
        reached,
        bridged_cycles,
        gap_odometry_error_m,
        disturbed,
        reported_error_m,
        degraded,
        link_exit,
        robot_stopped_at_end,
        aged_setpoints: m["aged_setpoints"].as_u64().unwrap_or(0),
        lost_frames: link_counters["lost_frames"].as_u64().unwrap_or(0),
        fault_names_a_cut_frame,
        stop_confirmed,
    };
    eprintln!(
        "{mcu_args:?} bridge_gaps={bridge_gaps}: {run:?}; {samples} samples; faults {}",
        m["faults"]
    );
    run
}

/// The same mission, run again (up to three times) if a host stall made a setpoint late.
fn undisturbed_mission(mcu_args: &[&str], bridge_gaps: bool) -> GapRun {
    for _ in 0..2 {
        let run = mission_over_the_serial_link(mcu_args, bridge_gaps);
        if !run.disturbed {
            return run;
        }
        eprintln!("a setpoint took effect late (host stall): running {mcu_args:?} again");
    }
    let run = mission_over_the_serial_link(mcu_args, bridge_gaps);
    assert!(
        !run.disturbed,
        "three runs of {mcu_args:?} disturbed by late setpoints"
    );
    run
}

/// The loss: `frames` Telemetry frames lost by `kind`, `after` cycles into the mission.
fn loss_args(after: u64, frames: u64, kind: &str) -> Vec<String> {
    [
        "--lose-telemetry-after".to_string(),
        after.to_string(),
        "--lose-telemetry-frames".to_string(),
        frames.to_string(),
        "--lose-telemetry-by".to_string(),
        kind.to_string(),
    ]
    .to_vec()
}

fn as_strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

/// Over the virtual serial link: 1, 3 and 10 consecutive Telemetry frames
/// dropped, or corrupted on the wire (rejected by the CRC), 40 cycles into the mission (of
/// about 62). Odometry is as close to the true pose right after the gap as right before it, and
/// the run ends with a true final error within 2 cm of the fault-free run's (without the
/// bridging, 3.6 cm off here, and 0.19-0.40 m off for losses at 20 cycles; see
/// `losses_anywhere_are_bridged_but_the_path_changes`).
#[test]
fn lost_or_corrupted_telemetry_frames_cost_no_accuracy() {
    let clean = undisturbed_mission(&[], true);
    assert!(clean.reached, "{clean:?}");
    assert_eq!(clean.bridged_cycles, 0, "{clean:?}");
    let mut table = vec![format!(
        "0 lost: true final error {:.4} m",
        clean.true_error_m
    )];
    for kind in ["drop", "corrupt"] {
        for frames in [1, 3, 10] {
            let run = undisturbed_mission(&as_strs(&loss_args(40, frames, kind)), true);
            table.push(format!(
                "{frames} {kind}: true final error {:.4} m (bridged {} cycles, odometry {:+.4} m across the gap)",
                run.true_error_m, run.bridged_cycles, run.gap_odometry_error_m
            ));
            assert!(run.reached, "{frames} {kind}: {run:?}");
            assert_eq!(run.bridged_cycles, frames, "{frames} {kind}: {run:?}");
            assert!(
                run.gap_odometry_error_m.abs() < 0.005,
                "{frames} {kind}: odometry {:.4} m farther from the truth after the gap",
                run.gap_odometry_error_m
            );
            assert!(
                (run.true_error_m - clean.true_error_m).abs() < 0.02,
                "{frames} {kind}: true final error {:.4} m, fault-free {:.4} m",
                run.true_error_m,
                clean.true_error_m
            );
        }
    }
    eprintln!("{}", table.join("\n"));
}

/// Losses earlier in the mission (10, 20 and 30 cycles in): the gap is bridged as closely, but
/// the lost setpoints change the path after it (the microcontroller holds the last setpoint, its
/// watchdog stops the wheels), and odometry's own drift (the lag update's setpoint estimate)
/// differs along another path, so the true final error moves by up to about 0.1 m; without the
/// bridging by up to 0.4 m. Measured, not a pass/fail criterion beyond the gap itself; run with
/// `--ignored` (about 3 minutes).
#[test]
#[ignore]
fn losses_anywhere_are_bridged_but_the_path_changes() {
    let clean = undisturbed_mission(&[], true);
    let mut table = vec![format!("0 lost: {:.4} m", clean.true_error_m)];
    for after in [10, 20, 30, 40] {
        for frames in [1, 3, 10] {
            let args = loss_args(after, frames, "drop");
            let on = undisturbed_mission(&as_strs(&args), true);
            let off = undisturbed_mission(&as_strs(&args), false);
            table.push(format!(
                "{frames} lost at {after}: true final error {:.4} m bridged (odometry {:+.4} m across the gap), {:.4} m unbridged (odometry {:+.4} m)",
                on.true_error_m, on.gap_odometry_error_m, off.true_error_m, off.gap_odometry_error_m
            ));
            // At full speed a 3-cycle gap bridged 5.4 mm from the truth (the split of the
            // travel over the cycles, and the cycles' own drift).
            assert!(on.gap_odometry_error_m.abs() < 0.01, "{args:?}: {on:?}");
        }
    }
    eprintln!("{}", table.join("\n"));
}

/// The done-when test has teeth: without the bridging the same losses move the true final error
/// by more than its 2 cm. Run with `--ignored`.
#[test]
#[ignore]
fn without_bridging_lost_frames_cost_accuracy() {
    let clean = undisturbed_mission(&[], false);
    let mut worst: f64 = 0.0;
    for kind in ["drop", "corrupt"] {
        for frames in [1, 3, 10] {
            let run = undisturbed_mission(&as_strs(&loss_args(40, frames, kind)), false);
            eprintln!(
                "unbridged {frames} {kind}: true final error {:.4} m (fault-free {:.4} m), odometry {:+.4} m across the gap",
                run.true_error_m, clean.true_error_m, run.gap_odometry_error_m
            );
            worst = worst.max((run.true_error_m - clean.true_error_m).abs());
        }
    }
    assert!(worst > 0.02, "worst difference only {worst} m");
}

/// A firmware stall of 3 cycles, 20 cycles into the mission, the motors holding their last
/// command: the cycle counter either did not move (no cycle ran) or counted the stalled slots.
/// Either way the counts measure the stall's travel: the run ends no more than 5 cm further
/// from the goal than the fault-free run and reports an error within 5 cm of the true one. The
/// first reading is the one odometry flags (the counts and the clock step exceed one lag).
#[test]
fn a_firmware_stall_is_measured_from_the_counts() {
    let clean = undisturbed_mission(&[], true);
    assert!(clean.reached, "{clean:?}");
    assert_eq!(clean.degraded, 0, "{clean:?}");
    let mut table = vec![format!(
        "no fault: true final error {:.4} m, reported {:.4} m",
        clean.true_error_m, clean.reported_error_m
    )];
    for counted in [false, true] {
        let mut args = vec!["--stall-after", "20", "--stall-cycles", "3"];
        if counted {
            args.push("--stall-counts-cycles");
        }
        // Not rerun when a setpoint takes effect late: the stall itself makes one late (or,
        // counted, refused for its age).
        let run = mission_over_the_serial_link(&args, true);
        table.push(format!(
            "stall of 3 cycles, counter {}: reached {}, true final error {:.4} m, reported \
             {:.4} m, {} degraded poses, {} bridged cycles",
            if counted { "counting" } else { "still" },
            run.reached,
            run.true_error_m,
            run.reported_error_m,
            run.degraded,
            run.bridged_cycles
        ));
        assert!(run.reached, "{args:?}: {run:?}");
        // Never worse than the fault-free run by 5 cm. It may end nearer the goal: the stall's
        // cycles are measured by the counts, where a clean cycle's lag is the paper's update
        // from the setpoints (measured here: 0.058 m against the fault-free 0.140 m).
        assert!(
            run.true_error_m < clean.true_error_m + 0.05,
            "{args:?}: true final error {:.4} m, fault-free {:.4} m",
            run.true_error_m,
            clean.true_error_m
        );
        assert!(
            (run.reported_error_m - run.true_error_m).abs() < 0.05,
            "{args:?}: reported {:.4} m, true {:.4} m",
            run.reported_error_m,
            run.true_error_m
        );
        if counted {
            assert_eq!(run.bridged_cycles, 3, "{run:?}");
            // The answer to the Telemetry before the stall waited in the UART through it: at
            // the first cycle start after it, it is 4 cycles old, and refused.
            assert_eq!(run.aged_setpoints, 1, "{run:?}");
        } else {
            assert_eq!(run.degraded, 1, "{run:?}");
        }
    }
    eprintln!("{}", table.join("\n"));
}

/// A reset 20 cycles into the mission, at a cycle start, after the cycle's periods (its
/// motion lost with RAM), while its Telemetry is on the wire (the frame cut), and at a cycle
/// start of a board that waits for a HostHello after its boot: serial-io recognises it (the
/// boot McuHello), sends a HostHello and Stop, takes the board's next Telemetry reporting
/// `STOPPED` as the confirmation, and ends with `EXIT_MCU_RESET`; the mission is not reached
/// and the robot ends stopped. The cut frame is counted as lost.
#[test]
fn a_reset_mid_run_ends_the_run_as_a_fault_with_the_robot_stopped() {
    let mut table = Vec::new();
    let cases: [(&str, &[&str]); 4] = [
        ("cycle-start", &["--reset-at", "cycle-start"]),
        ("mid-cycle", &["--reset-at", "mid-cycle"]),
        ("telemetry", &["--reset-at", "telemetry"]),
        (
            "cycle-start, waits for a HostHello",
            &["--reset-at", "cycle-start", "--reset-waits-for-host-hello"],
        ),
    ];
    for (at, reset) in cases {
        let mut args = vec!["--reset-after", "20"];
        args.extend_from_slice(reset);
        let run = mission_over_the_serial_link(&args, true);
        table.push(format!(
            "reset at {at}: link exit {:?}, reached {}, robot stopped {}, true final error {:.4} m",
            run.link_exit, run.reached, run.robot_stopped_at_end, run.true_error_m
        ));
        assert_eq!(
            run.link_exit,
            Some(runtime::EXIT_MCU_RESET),
            "{at}: {run:?}"
        );
        assert!(!run.reached, "{at}: {run:?}");
        assert!(run.robot_stopped_at_end, "{at}: {run:?}");
        assert!(run.stop_confirmed, "{at}: {run:?}");
        // The Telemetry cut on the wire is a lost frame, and the fault says so; the other
        // resets lost no frame on the wire (mid-cycle, the frame was never sent).
        let cut = at == "telemetry";
        assert_eq!(run.lost_frames, u64::from(cut), "{at}: {run:?}");
        assert_eq!(run.fault_names_a_cut_frame, cut, "{at}: {run:?}");
    }
    eprintln!("{}", table.join("\n"));
}
