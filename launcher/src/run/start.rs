//! Start-up: the namespace (locked, cleaned), the launcher's own monitor, then every process
//! of the plan in dependency order, each waited for until it subscribed to its input.

use super::RunOptions;
use crate::config::{Implementation, Launch};
use crate::error::{RunError, StartupError};
use crate::lock::NamespaceLock;
use crate::monitor::Monitor;
use crate::plan::{plan, MCU_PTY};
use crate::supervisor::Managed;
use runtime::{Bus, Termination};
use scenario::Scenario;
use shared_types::{PoseEstimate, RoutedPose, SetpointSample, Telemetry};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// A started run: what the later phases work with.
pub struct Started {
    pub namespace: String,
    pub run_dir: PathBuf,
    pub bus: Bus,
    pub monitor: Monitor,
    pub procs: Vec<Managed>,
    pub termination: Termination,
    /// Robot time of one cycle.
    pub cycle_s: f64,
    pub time_scale: f64,
    /// Wall time of one cycle.
    pub budget_ns: u64,
    pub started: Instant,
    /// Held until the run directory is complete.
    pub lock: NamespaceLock,
}

fn unique_namespace() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("run{}x{:08x}", std::process::id(), nanos)
}

/// Waits until `count()` exceeds `before` (the new process subscribed), or fails naming why.
/// Start-up counts against the run's `max_duration`: the instant it runs out, and the limit.
#[derive(Clone, Copy)]
struct Deadline(Option<(Instant, Duration)>);

fn wait_ready(
    proc: &mut Managed,
    before: usize,
    count: impl Fn() -> usize,
    timeout: Duration,
    deadline: Deadline,
    termination: &Termination,
) -> Result<(), StartupError> {
    let start = Instant::now();
    while count() <= before {
        if let Deadline(Some((at, max_duration))) = deadline {
            if Instant::now() > at {
                return Err(StartupError::OutOfTime {
                    slot: proc.spec.slot,
                    max_duration,
                    log: proc.log_path.clone(),
                    tail: proc.log_tail(15),
                });
            }
        }
        if termination.requested() {
            return Err(StartupError::Interrupted {
                slot: proc.spec.slot,
            });
        }
        if let Some(status) = proc.poll_exit() {
            return Err(StartupError::Exited {
                slot: proc.spec.slot,
                status,
                log: proc.log_path.clone(),
                tail: proc.log_tail(15),
            });
        }
        if start.elapsed() > timeout {
            return Err(StartupError::NotSubscribed {
                slot: proc.spec.slot,
                timeout,
                log: proc.log_path.clone(),
                tail: proc.log_tail(15),
            });
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

/// Takes the namespace, opens the monitor and starts the processes; on failure stops what
/// was started.
pub fn start(
    launch: &Launch,
    options: &RunOptions,
    scenario: &Scenario,
    run_dir: &Path,
) -> Result<Started, RunError> {
    let c = &launch.config;
    let namespace = options.namespace.clone().unwrap_or_else(unique_namespace);
    let lock = NamespaceLock::acquire(&namespace, run_dir)?;
    let termination = Termination::install().map_err(RunError::Signals)?;
    let bus = Bus::open(&namespace, "launcher")?;
    // A reused namespace may hold what a killed run left; clean it before anything starts.
    let cleaned = bus.cleanup_dead_nodes();
    if cleaned > 0 {
        runtime::say!("cleaned {cleaned} dead node(s) left in namespace {namespace}");
    }
    let cycle_s = c.cycle.as_secs_f64();
    let time_scale = match c.link.implementation {
        // A remote link is the other host's simulated robot, run with the same [sim].
        Implementation::Sim | Implementation::VirtualSerial | Implementation::Remote => {
            c.sim.time_scale
        }
        Implementation::Replay if !c.replay.lockstep => c.replay.time_scale,
        _ => 1.0,
    };
    let budget_ns = (cycle_s / time_scale * 1e9) as u64;
    // A route planner's progress is along its route, which the host cannot measure.
    let route_progress = c.planner.settings.variant == apf::PlannerVariant::Route;
    let mut monitor = Monitor::open(&bus, scenario, cycle_s, budget_ns, route_progress)?;

    let logger_on = c.logger.implementation != Implementation::Off;
    let foxglove_on = c.foxglove.implementation != Implementation::Off;
    let sensor = launch
        .sensor_implementation(scenario)
        .map_err(|e| RunError::Plan(e.to_string()));
    // The builtin sensor reads telemetry (its true pose); an external one (a real scanner's
    // driver) need not.
    let sensor_reads_telemetry = matches!(sensor, Ok(Implementation::Builtin));
    // A running sensor is watched as the stages are: its scans answer the link's cycles.
    monitor.watch_scans = matches!(sensor, Ok(i) if i != Implementation::Off);
    // So is a route process: its samples answer the link's cycles before the planner's.
    monitor.watch_route = c.route_on();
    // Telemetry readers: the launcher, odometry, the logger, the Foxglove bridge, the builtin
    // range sensor and the Zenoh bridge.
    let telemetry_subscribers = 2
        + logger_on as usize
        + foxglove_on as usize
        + sensor_reads_telemetry as usize
        + c.zenoh_on() as usize;
    let planned = sensor.and_then(|sensor| {
        plan(launch, &namespace, run_dir, telemetry_subscribers, sensor).map_err(RunError::Plan)
    });
    let started = Instant::now();
    let deadline = Deadline(options.max_duration(launch).map(|d| (started + d, d)));
    let mut procs: Vec<Managed> = Vec::new();
    let bridge_ready = BridgeReady::of(launch);
    let launched = planned.and_then(|plan| {
        start_processes(
            &plan.specs,
            &bus,
            run_dir,
            &bridge_ready,
            deadline,
            &mut procs,
            &termination,
        )
    });
    if let Err(e) = launched {
        for p in procs.iter_mut().rev() {
            p.stop(super::stop::GRACE, &termination);
        }
        // A failed start leaves nothing behind: the namespace's shared memory and iceoryx2
        // files go with it (they used to stay, one set per failed attempt).
        let left = super::stop::release(monitor, bus, &procs, &namespace);
        if !left.is_empty() {
            runtime::say!(
                "warning: a failed start left {} files of namespace {namespace}: {left:?}",
                left.len()
            );
        }
        return Err(e);
    }
    Ok(Started {
        namespace,
        run_dir: run_dir.to_path_buf(),
        bus,
        monitor,
        procs,
        termination,
        cycle_s,
        time_scale,
        budget_ns,
        started,
        lock,
    })
}

/// When the Zenoh bridge is ready: with a remote slot, once it publishes that slot's first
/// service here (it opens it when the other host's bridge is up, within `peer_timeout`);
/// otherwise once it subscribed to the telemetry.
struct BridgeReady {
    inbound: Option<&'static str>,
    timeout: Duration,
}

impl BridgeReady {
    fn of(launch: &Launch) -> Self {
        let c = &launch.config;
        Self {
            inbound: c.remote_slots().first().copied(),
            timeout: c.zenoh.peer_timeout + Duration::from_secs(20),
        }
    }

    fn count(&self, bus: &Bus) -> usize {
        let n = match self.inbound {
            None => bus.subscriber_count::<Telemetry>(),
            Some("link") => bus.publisher_count::<Telemetry>(),
            Some("odometry") => bus.publisher_count::<PoseEstimate>(),
            Some(_) => bus.publisher_count::<SetpointSample>(),
        };
        n.unwrap_or(0)
    }
}

/// How long a process has to become ready at start-up, and a restarted one to give its first
/// output before it is judged hung.
pub const START_TIMEOUT: Duration = Duration::from_secs(20);

/// Starts each process in order, waiting for each to be ready before the next.
fn start_processes(
    specs: &[crate::supervisor::ProcessSpec],
    bus: &Bus,
    run_dir: &Path,
    bridge: &BridgeReady,
    deadline: Deadline,
    procs: &mut Vec<Managed>,
    termination: &Termination,
) -> Result<(), RunError> {
    let log_dir = run_dir.join("logs");
    for spec in specs.iter().cloned() {
        if termination.requested() {
            return Err(StartupError::Interrupted { slot: spec.slot }.into());
        }
        // The builtin sensor is ready once it reads telemetry; an external one is not waited for.
        let slot = match spec.slot {
            "sensor" if spec.args.get(1).is_some_and(|a| a == "range-sensor") => "sensor",
            "sensor" => "external-sensor",
            // An external route program is not waited for, as an external sensor is not.
            "route" if spec.args.first().is_some_and(|a| a == "__process") => "route",
            "route" => "external-route",
            other => other,
        };
        let before_t = bus.subscriber_count::<Telemetry>()?;
        let before_p = bus.subscriber_count::<PoseEstimate>()?;
        let before_r = bus.subscriber_count::<RoutedPose>()?;
        let before_z = bridge.count(bus);
        procs.push(Managed::start(spec, &log_dir)?);
        let Some(m) = procs.last_mut() else { break };
        let timeout = START_TIMEOUT;
        match slot {
            "logger" | "foxglove" | "odometry" | "sensor" => wait_ready(
                m,
                before_t,
                || bus.subscriber_count::<Telemetry>().unwrap_or(0),
                timeout,
                deadline,
                termination,
            )?,
            // A planner that follows the route process reads its samples, not the poses.
            "planner" if m.spec.args.iter().any(|a| a == "--route-from-bus") => wait_ready(
                m,
                before_r,
                || bus.subscriber_count::<RoutedPose>().unwrap_or(0),
                timeout,
                deadline,
                termination,
            )?,
            "planner" | "route" => wait_ready(
                m,
                before_p,
                || bus.subscriber_count::<PoseEstimate>().unwrap_or(0),
                timeout,
                deadline,
                termination,
            )?,
            "mcu" => wait_ready(
                m,
                0,
                || run_dir.join(MCU_PTY).exists() as usize,
                timeout,
                deadline,
                termination,
            )?,
            "zenoh" => wait_ready(
                m,
                before_z,
                || bridge.count(bus),
                bridge.timeout,
                deadline,
                termination,
            )?,
            _ => {}
        }
    }
    Ok(())
}
