//! One run: start the processes in dependency order, watch them and the mission, stop them
//! safely (the robot first), and write the run directory.

use crate::config::{Implementation, Launch, RestartPolicy};
use crate::monitor::Monitor;
use crate::supervisor::{Managed, ProcessSpec};
use mission::EndReason;
use runtime::{Bus, Termination, NAMESPACE_ENV};
use scenario::Scenario;
use serde_json::{json, Value};
use shared_types::{PoseEstimate, Telemetry};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What the caller asked for beyond the launch file.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    pub out: Option<PathBuf>,
    pub max_duration: Option<Duration>,
    pub quiet: bool,
}

/// The result of a run, as written to summary.json.
pub struct RunResult {
    pub summary: Value,
    pub run_dir: PathBuf,
}

fn unique_namespace() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("run{}x{:08x}", std::process::id(), nanos)
}

fn default_run_dir(launch: &Launch) -> PathBuf {
    let stamp = humantime::format_rfc3339_seconds(std::time::SystemTime::now())
        .to_string()
        .replace(':', "-");
    launch
        .base_dir
        .join(&launch.config.runs_dir)
        .join(format!("{stamp}-{}", std::process::id()))
}

/// The virtual microcontroller's pseudo-terminal (a symlink in the run directory).
const MCU_PTY: &str = "mcu.pty";
/// The virtual microcontroller's true pose, one `cycle x y theta` line per cycle.
const TRUTH_FILE: &str = "truth.txt";

struct Plan {
    specs: Vec<ProcessSpec>,
}

fn builtin(
    slot: &'static str,
    exe: &Path,
    common: &[String],
    extra: Vec<String>,
    restart: RestartPolicy,
    max_restarts: u32,
    env: &[(String, String)],
) -> ProcessSpec {
    let mut args = vec!["__process".to_string(), slot.to_string()];
    args.extend_from_slice(common);
    args.extend(extra);
    ProcessSpec {
        slot,
        program: exe.to_path_buf(),
        args,
        env: env.to_vec(),
        restart,
        max_restarts,
    }
}

#[allow(clippy::too_many_arguments)]
fn slot_spec(
    slot: &'static str,
    implementation: Implementation,
    command: &[String],
    core: Option<usize>,
    priority: Option<i32>,
    wait: crate::config::WaitKind,
    restart: RestartPolicy,
    max_restarts: u32,
    extra: Vec<String>,
    ctx: &SpecContext,
) -> Option<ProcessSpec> {
    match implementation {
        Implementation::Off => None,
        Implementation::External => Some(ProcessSpec {
            slot,
            program: PathBuf::from(&command[0]),
            args: command[1..].to_vec(),
            env: ctx.env.clone(),
            restart,
            max_restarts,
        }),
        _ => {
            let mut common = ctx.common.clone();
            if let Some(c) = core {
                common.extend(["--core".into(), c.to_string()]);
            }
            if let Some(p) = priority {
                common.extend(["--fifo-priority".into(), p.to_string()]);
            }
            common.extend([
                "--wait".into(),
                wait.strategy().name().into(),
                "--facts".into(),
                ctx.facts_dir
                    .join(format!("{slot}.json"))
                    .display()
                    .to_string(),
            ]);
            Some(builtin(
                slot,
                &ctx.exe,
                &common,
                extra,
                restart,
                max_restarts,
                &ctx.env,
            ))
        }
    }
}

struct SpecContext {
    exe: PathBuf,
    common: Vec<String>,
    env: Vec<(String, String)>,
    facts_dir: PathBuf,
}

fn plan(
    launch: &Launch,
    namespace: &str,
    run_dir: &Path,
    telemetry_subscribers: usize,
) -> Result<Plan, String> {
    let c = &launch.config;
    let exe = std::env::current_exe().map_err(|e| format!("cannot find my own executable: {e}"))?;
    let scenario = launch.scenario_path();
    let cycle = humantime::format_duration(c.cycle)
        .to_string()
        .replace(' ', "");
    let ctx = SpecContext {
        exe,
        common: vec![
            "--namespace".into(),
            namespace.into(),
            "--scenario".into(),
            scenario.display().to_string(),
            "--cycle".into(),
            cycle.clone(),
        ],
        env: vec![
            (NAMESPACE_ENV.into(), namespace.into()),
            ("APFNAV_SCENARIO".into(), scenario.display().to_string()),
            ("APFNAV_CYCLE".into(), cycle),
            ("APFNAV_RUN_DIR".into(), run_dir.display().to_string()),
        ],
        facts_dir: run_dir.join("facts"),
    };
    let mut specs = Vec::new();
    let l = &c.logger;
    specs.extend(slot_spec(
        "logger",
        l.implementation,
        &l.command,
        l.core,
        l.priority,
        l.wait,
        l.restart,
        l.max_restarts,
        vec!["--out".into(), run_dir.display().to_string()],
        &ctx,
    ));
    let p = &c.planner;
    specs.extend(slot_spec(
        "planner",
        p.implementation,
        &p.command,
        p.core,
        p.priority,
        p.wait,
        p.restart,
        p.max_restarts,
        vec![format!("--vortex={}", p.vortex)],
        &ctx,
    ));
    let o = &c.odometry;
    specs.extend(slot_spec(
        "odometry",
        o.implementation,
        &o.command,
        o.core,
        o.priority,
        o.wait,
        o.restart,
        o.max_restarts,
        vec![
            format!("--predict={}", o.predict),
            format!("--lag-compensation={}", o.lag_compensation),
        ],
        &ctx,
    ));
    let k = &c.link;
    let s = &c.sim;
    let sim_args = vec![
        format!("--time-scale={}", s.time_scale),
        format!("--noise={}", s.noise),
        format!("--seed={}", s.seed),
        format!("--actuation-delay-cycles={}", s.actuation_delay_cycles),
        format!("--watchdog-cycles={}", s.watchdog_cycles),
    ];
    let serial = &c.serial;
    let serial_args = |port: String| {
        vec![
            "--port".to_string(),
            port,
            format!("--baud={}", serial.baud),
            format!(
                "--hello-timeout={}",
                humantime::format_duration(serial.hello_timeout)
            )
            .replace(' ', ""),
            format!("--stale-setpoint-cycles={}", serial.stale_setpoint_cycles),
            format!("--wait-subscribers={telemetry_subscribers}"),
        ]
    };
    let link = |process: &str, args: Vec<String>| {
        slot_spec(
            "link",
            Implementation::Builtin,
            &k.command,
            k.core,
            k.priority,
            k.wait,
            k.restart,
            k.max_restarts,
            args,
            &ctx,
        )
        .map(|mut spec| {
            spec.args[1] = process.to_string();
            spec
        })
    };
    match k.implementation {
        Implementation::Sim => {
            let mut args = sim_args;
            args.push(format!("--lockstep={}", s.lockstep));
            args.push(format!("--wait-subscribers={telemetry_subscribers}"));
            specs.extend(link("sim-robot", args));
        }
        Implementation::VirtualSerial => {
            // The "hardware": a simulated microcontroller behind a pseudo-terminal.
            let mut args = vec![
                "__process".to_string(),
                "virtual-mcu".to_string(),
                "--pty-link".into(),
                run_dir.join(MCU_PTY).display().to_string(),
                "--truth".into(),
                run_dir.join(TRUTH_FILE).display().to_string(),
                format!("--baud={}", serial.baud),
            ];
            args.extend(ctx.common.iter().cloned());
            args.extend([
                "--facts".into(),
                ctx.facts_dir.join("mcu.json").display().to_string(),
            ]);
            args.extend(sim_args);
            specs.push(ProcessSpec {
                slot: "mcu",
                program: ctx.exe.clone(),
                args,
                env: ctx.env.clone(),
                restart: RestartPolicy::Never,
                max_restarts: 0,
            });
            specs.extend(link(
                "serial-io",
                serial_args(run_dir.join(MCU_PTY).display().to_string()),
            ));
        }
        Implementation::Serial => {
            specs.extend(link("serial-io", serial_args(serial.port.clone())));
        }
        _ => {
            specs.extend(slot_spec(
                "link",
                k.implementation,
                &k.command,
                k.core,
                k.priority,
                k.wait,
                k.restart,
                k.max_restarts,
                Vec::new(),
                &ctx,
            ));
        }
    }
    Ok(Plan { specs })
}

/// Waits until `count()` exceeds `before` (the new process subscribed), or fails naming why.
fn wait_ready(
    proc: &mut Managed,
    before: usize,
    count: impl Fn() -> usize,
    timeout: Duration,
) -> Result<(), String> {
    let start = Instant::now();
    while count() <= before {
        if let Some(status) = proc.poll_exit() {
            return Err(format!(
                "{} exited during start-up ({status}); its log {}:\n{}",
                proc.spec.slot,
                proc.log_path.display(),
                proc.log_tail(15)
            ));
        }
        if start.elapsed() > timeout {
            return Err(format!(
                "{} did not subscribe to its input within {:?}; its log {}:\n{}",
                proc.spec.slot,
                timeout,
                proc.log_path.display(),
                proc.log_tail(15)
            ));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

fn read_facts(path: &Path) -> Value {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(Value::Null)
}

/// The true poses a virtual microcontroller wrote, if any.
fn read_truth(path: &Path) -> Option<Vec<(f64, f64, f64)>> {
    let text = std::fs::read_to_string(path).ok()?;
    let poses: Vec<(f64, f64, f64)> = text
        .lines()
        .filter_map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .skip(1)
                .filter_map(|x| x.parse().ok())
                .collect();
            (v.len() == 3 && v.iter().all(|x| x.is_finite())).then(|| (v[0], v[1], v[2]))
        })
        .collect();
    (!poses.is_empty()).then_some(poses)
}

/// Scores the run on the true poses instead of odometry.
fn apply_truth(outcome: &mut mission::Outcome, truth: &[(f64, f64, f64)], scenario: &Scenario) {
    if let Some(&(x, y, th)) = truth.last() {
        outcome.final_pose = mission::PoseJson {
            x_m: x,
            y_m: y,
            theta_rad: th,
        };
        outcome.goal_error_m = (x - scenario.goal.x_m).hypot(y - scenario.goal.y_m);
    }
    let start = scenario.start_pose();
    let points =
        std::iter::once((start.x_m, start.y_m)).chain(truth.iter().map(|&(x, y, _)| (x, y)));
    let (mut clearance, mut centre) = (f64::INFINITY, f64::INFINITY);
    for (x, y) in points {
        clearance = clearance.min(scenario.clearance_m(x, y));
        centre = centre.min(scenario.centre_distance_m(x, y));
    }
    outcome.min_clearance_m = clearance;
    outcome.min_centre_distance_m = centre;
}

/// Shared-memory files of this namespace still present (should be none after a run).
pub fn leftover_resources(namespace: &str) -> Vec<String> {
    let prefix = format!("apfnav_{namespace}_");
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        let mut stack = vec![PathBuf::from(dir)];
        while let Some(d) = stack.pop() {
            let Ok(entries) = std::fs::read_dir(&d) else {
                continue;
            };
            for e in entries.flatten() {
                let path = e.path();
                if path.is_dir() {
                    stack.push(path.clone());
                }
                if e.file_name().to_string_lossy().contains(&prefix) {
                    found.push(path.display().to_string());
                }
            }
        }
    }
    found
}

pub fn run(launch: &Launch, options: &RunOptions) -> Result<RunResult, String> {
    let c = &launch.config;
    let (scenario, warnings) =
        Scenario::load(&launch.scenario_path()).map_err(|e| e.to_string())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    let run_dir = options
        .out
        .clone()
        .unwrap_or_else(|| default_run_dir(launch));
    for d in [run_dir.clone(), run_dir.join("facts"), run_dir.join("logs")] {
        std::fs::create_dir_all(&d).map_err(|e| format!("cannot create {}: {e}", d.display()))?;
    }
    let _ = std::fs::write(run_dir.join("launch.toml"), &launch.text);
    let _ = std::fs::copy(launch.scenario_path(), run_dir.join("scenario.toml"));

    let namespace = unique_namespace();
    let termination = Termination::install().map_err(|e| format!("signal handlers: {e}"))?;
    let bus = Bus::open(&namespace, "launcher").map_err(|e| e.to_string())?;
    let cycle_s = c.cycle.as_secs_f64();
    let time_scale = match c.link.implementation {
        Implementation::Sim | Implementation::VirtualSerial => c.sim.time_scale,
        _ => 1.0,
    };
    let budget_ns = (cycle_s / time_scale * 1e9) as u64;
    let mut monitor =
        Monitor::open(&bus, &scenario, cycle_s, budget_ns).map_err(|e| e.to_string())?;

    let logger_on = c.logger.implementation != Implementation::Off;
    // Telemetry readers: the launcher, odometry, and the logger.
    let telemetry_subscribers = 2 + logger_on as usize;
    let plan = plan(launch, &namespace, &run_dir, telemetry_subscribers)?;
    let log_dir = run_dir.join("logs");
    let started = Instant::now();
    let mut procs: Vec<Managed> = Vec::new();
    let startup = (|| -> Result<(), String> {
        for spec in plan.specs.clone() {
            let slot = spec.slot;
            let before_t = bus
                .subscriber_count::<Telemetry>()
                .map_err(|e| e.to_string())?;
            let before_p = bus
                .subscriber_count::<PoseEstimate>()
                .map_err(|e| e.to_string())?;
            let mut m = Managed::start(spec, &log_dir)?;
            let timeout = Duration::from_secs(20);
            match slot {
                "logger" | "odometry" => wait_ready(
                    &mut m,
                    before_t,
                    || bus.subscriber_count::<Telemetry>().unwrap_or(0),
                    timeout,
                )?,
                "planner" => wait_ready(
                    &mut m,
                    before_p,
                    || bus.subscriber_count::<PoseEstimate>().unwrap_or(0),
                    timeout,
                )?,
                _ => {}
            }
            procs.push(m);
        }
        Ok(())
    })();
    if let Err(e) = startup {
        for p in procs.iter_mut().rev() {
            p.stop(Duration::from_secs(2));
        }
        return Err(e);
    }

    let max_duration = options.max_duration.or(c.max_duration);
    let interactive = !options.quiet && std::io::stderr().is_terminal();
    let settle_cycles = c.sim.actuation_delay_cycles as u64 + 2;
    let mut final_at: Option<(u64, Instant)> = None;
    let mut end: Option<EndReason> = None;
    let mut events: Vec<String> = Vec::new();
    let mut last_status = Instant::now();
    let mut last_cycle_seen = Instant::now();
    let mut last_cycle_value = None;
    while end.is_none() {
        monitor
            .wait_and_drain(Duration::from_millis(100))
            .map_err(|e| e.to_string())?;
        if monitor.last_telemetry_cycle != last_cycle_value {
            last_cycle_value = monitor.last_telemetry_cycle;
            last_cycle_seen = Instant::now();
        }
        if termination.requested() {
            end = Some(EndReason::Interrupted);
            break;
        }
        // Children that ended on their own.
        for p in procs.iter_mut() {
            let Some(status) = p.poll_exit() else {
                continue;
            };
            let msg = format!("{} exited unexpectedly ({status})", p.spec.slot);
            eprintln!(
                "\n{msg}; last lines of {}:\n{}",
                p.log_path.display(),
                p.log_tail(10)
            );
            events.push(msg);
            match p.restart(&log_dir) {
                Ok(true) => events.push(format!(
                    "{} restarted ({} of {})",
                    p.spec.slot, p.restarts, p.spec.max_restarts
                )),
                Ok(false) => end = Some(EndReason::Fault),
                Err(e) => {
                    events.push(e);
                    end = Some(EndReason::Fault);
                }
            }
        }
        let state = monitor.tracker.state();
        if state.is_final() && final_at.is_none() {
            final_at = Some((monitor.last_telemetry_cycle.unwrap_or(0), Instant::now()));
        }
        if let Some((cycle, at)) = final_at {
            let settled = monitor.last_telemetry_cycle.unwrap_or(0) >= cycle + settle_cycles;
            if settled || at.elapsed() > Duration::from_secs(3) {
                end = EndReason::from_state(state);
            }
        }
        if max_duration.is_some_and(|d| started.elapsed() > d) {
            events.push(format!("max duration {:?} reached", max_duration));
            end = Some(EndReason::Timeout);
        }
        if started.elapsed() > Duration::from_secs(5)
            && last_cycle_seen.elapsed()
                > Duration::from_secs_f64((10.0 * budget_ns as f64 / 1e9).max(5.0))
        {
            events.push("no telemetry for 10 cycles: the link is silent".into());
            end = Some(EndReason::Fault);
        }
        if interactive && last_status.elapsed() > Duration::from_millis(200) {
            eprint!("\r{}\x1b[K", monitor.status_line());
            let _ = std::io::stderr().flush();
            last_status = Instant::now();
        }
    }
    if interactive {
        eprintln!("\r{}\x1b[K", monitor.status_line());
    }
    let end = end.unwrap_or(EndReason::Interrupted);

    // Stop: the robot first, then the processes upstream to downstream, the logger last.
    let stop_started = Instant::now();
    let _ = monitor.command_stop();
    let stop_deadline =
        Instant::now() + Duration::from_secs_f64(2.0 * budget_ns as f64 / 1e9 + 0.5);
    while !monitor.link_stopped && Instant::now() < stop_deadline {
        let _ = monitor.wait_and_drain(Duration::from_millis(20));
    }
    let robot_stop_ms = stop_started.elapsed().as_secs_f64() * 1e3;
    let robot_stopped = monitor.link_stopped;
    let grace = Duration::from_secs(3);
    for slot in ["link", "mcu", "odometry", "planner"] {
        if let Some(p) = procs.iter_mut().find(|p| p.spec.slot == slot) {
            p.stop(grace);
        }
    }
    let _ = monitor.drain();
    if let Some(p) = procs.iter_mut().find(|p| p.spec.slot == "logger") {
        p.stop(grace);
    }
    let _ = monitor.drain();
    let wall_s = started.elapsed().as_secs_f64();

    let mut outcome = monitor.tracker.outcome(end);
    if let Some(truth) = read_truth(&run_dir.join(TRUTH_FILE)) {
        apply_truth(&mut outcome, &truth, &scenario);
    }
    let mut processes = serde_json::Map::new();
    for p in &procs {
        processes.insert(
            p.spec.slot.to_string(),
            json!({
                "command": p.spec.command_line(),
                "exit": p.exit.map(|s| s.to_string()),
                "restarts": p.restarts,
                "facts": read_facts(&run_dir.join("facts").join(format!("{}.json", p.spec.slot))),
            }),
        );
    }
    let logger_facts = read_facts(&run_dir.join("facts").join("logger.json"));
    let log_dropped: u64 = ["telemetry", "pose", "setpoint", "cycle_report"]
        .iter()
        .map(|k| logger_facts["counters"][k]["missing"].as_u64().unwrap_or(0))
        .sum();
    let mut summary = serde_json::to_value(&outcome).map_err(|e| e.to_string())?;
    let extra = json!({
        "end_reason": outcome.end_reason.name(),
        "wall_duration_s": wall_s,
        "budget_us": monitor.latency.budget_us(),
        "deadline_misses": monitor.latency.misses(),
        "deadline_miss_log": monitor.latency.miss_log(),
        "latency_us": monitor.latency.json(),
        "robot_stopped": robot_stopped,
        "robot_stop_ms": robot_stop_ms,
        "watchdog_cycles_seen": monitor.watchdog_seen,
        "log_dropped": log_dropped,
        "events": events,
        "processes": processes,
        "namespace": namespace,
        "run_dir": run_dir.display().to_string(),
        "config": {
            "cycle_ms": cycle_s * 1e3,
            "time_scale": time_scale,
            "lockstep": c.sim.lockstep,
            "link": c.link.implementation.name(),
            "vortex": c.planner.vortex,
            "predict": c.odometry.predict,
            "lag_compensation": c.odometry.lag_compensation,
            "scenario": launch.scenario_path().display().to_string(),
        },
    });
    if let (Value::Object(s), Value::Object(e)) = (&mut summary, extra) {
        s.extend(e);
    }
    drop(monitor);
    bus.cleanup_dead_nodes();
    drop(bus);
    if procs.iter().all(|p| !p.is_running()) {
        let _ = Bus::remove_namespace_segment(&namespace);
    }
    summary["leftover_resources"] = json!(leftover_resources(&namespace));
    let path = run_dir.join("summary.json");
    std::fs::write(
        &path,
        serde_json::to_vec_pretty(&summary).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    Ok(RunResult { summary, run_dir })
}
