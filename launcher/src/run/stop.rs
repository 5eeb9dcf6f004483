//! Stopping: the robot first, then the processes upstream to downstream, the Foxglove bridge and the logger last;
//! then the launcher's own ports and whatever is left of the namespace.

use super::start::Started;
use crate::monitor::Monitor;
use crate::supervisor::Managed;
use runtime::Bus;
use std::time::{Duration, Instant};

/// How long a process may take to exit after its SIGTERM before it is killed.
pub const GRACE: Duration = Duration::from_secs(3);

/// How the stop went.
pub struct Stopped {
    pub robot_stopped: bool,
    pub robot_stop_ms: f64,
    /// From start-up to the last process stopped.
    pub wall_s: f64,
    /// A second SIGTERM/SIGINT cut the stop short.
    pub escalated: bool,
}

/// Commands the stop, waits (two cycles and half a second at most) for the link to report
/// the wheels stopped, then stops the processes, each given [`GRACE`] after its SIGTERM.
/// The whole stop is bounded: at most 2 cycles + 0.5 s + one grace per process (with the
/// cycle at most 10 s and eight processes, 44.5 s). A second SIGTERM/SIGINT cuts every wait short: the
/// processes left are killed at once (the link's own watchdog still stops the wheels).
pub fn stop(s: &mut Started) -> Stopped {
    let stop_started = Instant::now();
    let _ = s.monitor.command_stop();
    let stop_deadline =
        Instant::now() + Duration::from_secs_f64(2.0 * s.budget_ns as f64 / 1e9 + 0.5);
    while !s.monitor.link_stopped && Instant::now() < stop_deadline && !s.termination.escalated() {
        let _ = s.monitor.wait_and_drain(Duration::from_millis(20));
    }
    let robot_stop_ms = stop_started.elapsed().as_secs_f64() * 1e3;
    // Stopped as the link reported it, or never driven at all (a refused handshake, a failed start).
    let robot_stopped = s.monitor.tracker.robot_stopped(s.monitor.link_stopped);
    for slot in [
        "link", "mcu", "sensor", "odometry", "route", "planner", "zenoh",
    ] {
        if let Some(p) = s.procs.iter_mut().find(|p| p.spec.slot == slot) {
            p.stop(GRACE, &s.termination);
        }
    }
    let _ = s.monitor.drain();
    // The readers last: the Foxglove bridge, then the logger.
    for slot in ["foxglove", "logger"] {
        if let Some(p) = s.procs.iter_mut().find(|p| p.spec.slot == slot) {
            p.stop(GRACE, &s.termination);
        }
    }
    let _ = s.monitor.drain();
    Stopped {
        robot_stopped,
        robot_stop_ms,
        wall_s: s.started.elapsed().as_secs_f64(),
        escalated: s.termination.escalated(),
    }
}

/// Closes the launcher's ports, cleans the namespace, and returns what is still left of it.
/// Once every process of the run is gone, the namespace is the launcher's alone (it holds its
/// lock): what iceoryx2's dead-node cleanup did not take (the files of a process killed
/// mid-run, whose death it may not see yet) is removed as `apf-nav clean` removes it.
pub fn release(monitor: Monitor, bus: Bus, procs: &[Managed], namespace: &str) -> Vec<String> {
    drop(monitor);
    bus.cleanup_dead_nodes();
    drop(bus);
    if procs.iter().all(|p| !p.is_running()) {
        let _ = Bus::remove_namespace_segment(namespace);
        crate::clean::remove_files_of(namespace);
    }
    super::leftover_resources(namespace)
}
