//! Stopping: the robot first, then the processes upstream to downstream, the logger last;
//! then the launcher's own ports and whatever is left of the namespace.

use super::start::Started;
use crate::monitor::Monitor;
use crate::supervisor::Managed;
use runtime::Bus;
use std::time::{Duration, Instant};

/// How the stop went.
pub struct Stopped {
    pub robot_stopped: bool,
    pub robot_stop_ms: f64,
    /// From start-up to the last process stopped.
    pub wall_s: f64,
}

/// Commands the stop, waits (two cycles and half a second at most) for the link to report
/// the wheels stopped, then stops the processes.
pub fn stop(s: &mut Started) -> Stopped {
    let stop_started = Instant::now();
    let _ = s.monitor.command_stop();
    let stop_deadline =
        Instant::now() + Duration::from_secs_f64(2.0 * s.budget_ns as f64 / 1e9 + 0.5);
    while !s.monitor.link_stopped && Instant::now() < stop_deadline {
        let _ = s.monitor.wait_and_drain(Duration::from_millis(20));
    }
    let robot_stop_ms = stop_started.elapsed().as_secs_f64() * 1e3;
    // Stopped as the link reported it, or never driven at all (a refused handshake, a failed start).
    let robot_stopped = s.monitor.tracker.robot_stopped(s.monitor.link_stopped);
    let grace = Duration::from_secs(3);
    for slot in ["link", "mcu", "odometry", "planner", "zenoh"] {
        if let Some(p) = s.procs.iter_mut().find(|p| p.spec.slot == slot) {
            p.stop(grace);
        }
    }
    let _ = s.monitor.drain();
    if let Some(p) = s.procs.iter_mut().find(|p| p.spec.slot == "logger") {
        p.stop(grace);
    }
    let _ = s.monitor.drain();
    Stopped {
        robot_stopped,
        robot_stop_ms,
        wall_s: s.started.elapsed().as_secs_f64(),
    }
}

/// Closes the launcher's ports, cleans the namespace, and returns what is still left of it.
pub fn release(monitor: Monitor, bus: Bus, procs: &[Managed], namespace: &str) -> Vec<String> {
    drop(monitor);
    bus.cleanup_dead_nodes();
    drop(bus);
    if procs.iter().all(|p| !p.is_running()) {
        let _ = Bus::remove_namespace_segment(namespace);
    }
    super::leftover_resources(namespace)
}
