//! The run's loop: drain the monitor, and each round look at interruption, hung stages,
//! children that ended (restart by policy), the mission's end, the time limits, and the
//! status outputs. Ends with the reason the run ended.

use super::progress::main_thread;
use super::resources::ResourceWatch;
use super::start::Started;
use super::status_file;
use super::RunOptions;
use crate::config::{Implementation, Launch};
use crate::error::RunError;
use mission::EndReason;
use scenario::MissionState;
use std::time::{Duration, Instant};

/// What supervision found.
pub struct Supervised {
    pub end: EndReason,
    pub events: Vec<String>,
    pub resources: ResourceWatch,
    /// The launcher's sample count when the logger stopped for a write failure: every sample
    /// after it is missing from the log.
    pub log_lost_since: Option<u64>,
}

/// The loop's own state between rounds.
struct Watch {
    end: Option<EndReason>,
    events: Vec<String>,
    final_at: Option<(u64, Instant)>,
    last_cycle_seen: Instant,
    last_cycle_value: Option<u64>,
    /// A stage is hung when its output lags the telemetry by more than this many cycles...
    hang_cycles: u64,
    /// ... and has been silent this long (so a host stall at a 10 ms cycle is not a hang).
    hang_silence: Duration,
    settle_cycles: u64,
    max_duration: Option<Duration>,
    link_ends_by_itself: bool,
    until_link_exits: bool,
    /// The logger's progress: its telemetry log's size, and the telemetry cycle and time at
    /// which that size last changed.
    logger_log: (u64, Option<u64>, Instant),
    /// A restarted logger's silence is forgiven until this instant or its log grows.
    logger_starting_until: Option<Instant>,
    /// Slots on the other host (`impl = "remote"`): nothing here to kill or restart.
    remote_slots: Vec<&'static str>,
    /// With a remote link: how long its first telemetry may take beyond the silence limit (the
    /// other host's launcher may still be starting its processes).
    first_telemetry_grace: Duration,
    /// The launcher's sample count when the logger stopped for a write failure.
    log_lost_since: Option<u64>,
    /// Odometry's lag update on or off: a restarted odometry's resume point depends on it.
    odometry_lag_compensation: bool,
    /// Whether the planner's unconfirmed claim is in the events yet.
    disagreement_reported: bool,
    /// Each bridge's progress: its main thread's voluntary switches, and the telemetry cycle
    /// and time at which they last changed.
    bridges: Vec<(&'static str, u64, u64, Instant)>,
    /// `mission.hold`: the run outlives its last goal.
    hold: bool,
}

/// Runs until the mission ends, the link finishes, a fault, a limit or an interruption.
pub fn supervise(
    s: &mut Started,
    launch: &Launch,
    options: &RunOptions,
) -> Result<Supervised, RunError> {
    let c = &launch.config;
    let hang_cycles = c.hang_cycles();
    let mut w = Watch {
        end: None,
        events: Vec::new(),
        final_at: None,
        last_cycle_seen: Instant::now(),
        last_cycle_value: None,
        hang_cycles,
        hang_silence: Duration::from_secs_f64(
            (hang_cycles as f64 * s.budget_ns as f64 / 1e9).max(0.5),
        ),
        settle_cycles: c.sim.actuation_delay_cycles as u64 + 2,
        max_duration: options.max_duration(launch),
        link_ends_by_itself: options.until_link_exits
            || c.link.implementation == Implementation::Replay,
        until_link_exits: options.until_link_exits,
        logger_log: (0, None, Instant::now()),
        logger_starting_until: None,
        remote_slots: c.remote_slots(),
        first_telemetry_grace: if c.link.implementation == Implementation::Remote {
            c.zenoh.peer_timeout
        } else {
            Duration::ZERO
        },
        odometry_lag_compensation: c.odometry.lag_compensation,
        log_lost_since: None,
        disagreement_reported: false,
        bridges: Vec::new(),
        hold: c.mission.hold,
    };
    let mut progress = crate::console::Progress::new(options.quiet);
    let mut last_status_file = Instant::now() - Duration::from_secs(1);
    let mut resources = ResourceWatch::default();
    while w.end.is_none() {
        s.monitor.wait_and_drain(Duration::from_millis(100))?;
        for e in s.monitor.new_events.drain(..) {
            eprintln!("\n{e}");
            w.events.push(e);
        }
        if s.monitor.last_telemetry_cycle != w.last_cycle_value {
            w.last_cycle_value = s.monitor.last_telemetry_cycle;
            w.last_cycle_seen = Instant::now();
        }
        if s.termination.requested() {
            w.end = Some(EndReason::Interrupted);
            eprintln!("stopping (a second SIGINT/SIGTERM kills the processes at once)");
            break;
        }
        report_disagreement(s, &mut w);
        kill_hung_stage(s, &mut w);
        kill_hung_logger(s, &mut w);
        kill_hung_bridges(s, &mut w);
        handle_exits(s, &mut w);
        check_end(s, &mut w);
        if last_status_file.elapsed() > Duration::from_millis(500) {
            resources.sample(&s.procs, &s.namespace);
            status_file::write_live(&s.run_dir, &s.monitor, &s.procs, &s.namespace, &w.events);
            last_status_file = Instant::now();
        }
        progress.update(|| s.monitor.status_line());
    }
    progress.finish(s.monitor.status_line());
    Ok(Supervised {
        end: w.end.unwrap_or(EndReason::Interrupted),
        events: w.events,
        resources,
        log_lost_since: w.log_lost_since,
    })
}

/// The planner's final state is a claim this host judges on its own pose estimate: one it did
/// not confirm goes into the events (once), and the run goes on on the host's verdict.
fn report_disagreement(s: &Started, w: &mut Watch) {
    if w.disagreement_reported {
        return;
    }
    if let Some(d) = s.monitor.tracker.disagreement() {
        let msg = format!("verdict disagreement: {}", d.describe());
        eprintln!("\n{msg}");
        w.events.push(msg);
        w.disagreement_reported = true;
    }
}

/// A stage that stopped answering (e.g. SIGSTOPped) is treated as failed: killed, and its
/// restart policy applies when its exit is seen.
fn kill_hung_stage(s: &mut Started, w: &mut Watch) {
    let Some((slot, lag)) = s.monitor.hung_stage(w.hang_cycles, w.hang_silence) else {
        return;
    };
    if w.remote_slots.contains(&slot) {
        // Nothing to kill here: the other host, its stage or the network is gone. The link's
        // watchdog has stopped the robot; the run ends as a fault. After the mission's verdict
        // the other host may end first: that is its normal end, not a fault.
        if w.final_at.is_none() && w.end.is_none() {
            let msg = format!(
                "{slot} (remote) silent: no output for {lag} cycles while telemetry went on; \
                 the other host or the network is gone"
            );
            eprintln!("\n{msg}");
            w.events.push(msg);
            w.end = Some(EndReason::Fault);
        }
        return;
    }
    if let Some(p) = s
        .procs
        .iter_mut()
        .find(|p| p.spec.slot == slot && p.is_running())
    {
        let msg =
            format!("{slot} hung: no output for {lag} cycles while telemetry went on; killed");
        eprintln!("\n{msg}");
        w.events.push(msg);
        p.kill_now();
        // Give the replacement (if the policy restarts it) time to catch up.
        s.monitor.reset_liveness(super::start::START_TIMEOUT);
    }
}

/// The logger publishes nothing, so its progress is its telemetry log (flushed at least every
/// 100 ms): a log that stops growing for as many cycles, and as long, as a hung stage's output
/// while telemetry goes on means a frozen logger (a SIGSTOP, a full disk). It is killed, and its
/// restart policy applies; the restarted logger counts the gap it left (`log_dropped`,
/// `/log_gaps`), and the events say the log is incomplete.
fn kill_hung_logger(s: &mut Started, w: &mut Watch) {
    let Some(cycle) = s.monitor.last_telemetry_cycle else {
        return;
    };
    let size = std::fs::metadata(s.run_dir.join("log/telemetry.jsonl")).map_or(0, |m| m.len());
    let (last_size, since_cycle, since) = w.logger_log;
    if size != last_size || since_cycle.is_none() {
        w.logger_log = (size, Some(cycle), Instant::now());
        w.logger_starting_until = None;
        return;
    }
    if w.logger_starting_until.is_some_and(|t| Instant::now() < t) {
        return;
    }
    let lag = cycle.saturating_sub(since_cycle.unwrap_or(cycle));
    if lag <= w.hang_cycles || since.elapsed() < w.hang_silence {
        return;
    }
    if let Some(p) = s
        .procs
        .iter_mut()
        // Only our own logger writes log/ in the run directory; an external one may not.
        .find(|p| {
            p.spec.slot == "logger"
                && p.is_running()
                && p.spec.args.first().is_some_and(|a| a == "__process")
        })
    {
        let msg = format!(
            "logger hung: its log did not grow for {lag} cycles while telemetry went on; \
             killed (the log of this run is incomplete)"
        );
        eprintln!("\n{msg}");
        w.events.push(msg);
        p.kill_now();
    }
    w.logger_log = (size, Some(cycle), Instant::now());
}

/// The bridges (Foxglove, Zenoh) are watched as the logger is, on their main thread's progress
/// (`progress`): none for as many cycles, and as long, as a hung stage's output while
/// telemetry goes on is a hang. The bridge is killed, and its restart policy applies.
fn kill_hung_bridges(s: &mut Started, w: &mut Watch) {
    let Some(cycle) = s.monitor.last_telemetry_cycle else {
        return;
    };
    for p in s.procs.iter_mut() {
        let slot = p.spec.slot;
        // Only our own bridges' loops are known to wake every tick.
        let ours = p.spec.args.first().is_some_and(|a| a == "__process");
        if !matches!(slot, "foxglove" | "zenoh") || !ours || !p.is_running() {
            continue;
        }
        let Some(now) = p.pid().and_then(main_thread) else {
            continue;
        };
        let entry = match w.bridges.iter_mut().find(|b| b.0 == slot) {
            Some(e) => e,
            None => {
                w.bridges
                    .push((slot, now.voluntary_switches, cycle, Instant::now()));
                continue;
            }
        };
        if now.runnable || now.voluntary_switches != entry.1 {
            *entry = (slot, now.voluntary_switches, cycle, Instant::now());
            continue;
        }
        let lag = cycle.saturating_sub(entry.2);
        if lag <= w.hang_cycles || entry.3.elapsed() < w.hang_silence {
            continue;
        }
        let msg = format!(
            "{slot} hung: its loop made no progress for {lag} cycles while telemetry went on; \
             killed"
        );
        eprintln!("\n{msg}");
        w.events.push(msg);
        p.kill_now();
        *entry = (slot, now.voluntary_switches, cycle, Instant::now());
    }
}

/// The logger's own reason, when its log file could still take it (a full disk may have
/// refused even that line).
fn last_error_line(tail: &str) -> String {
    tail.lines()
        .rev()
        .find(|l| l.contains("error"))
        .map_or_else(
            || "its log holds no reason".into(),
            |l| l.trim().to_string(),
        )
}

/// The link's FAULT line, when its log has it.
fn last_fault_line(tail: &str) -> String {
    tail.lines()
        .rev()
        .find(|l| l.contains("FAULT"))
        .map_or_else(
            || "its log holds no reason".into(),
            |l| l.trim().to_string(),
        )
}

/// Children that ended on their own: the link's normal end, or a failure (restart by policy).
fn handle_exits(s: &mut Started, w: &mut Watch) {
    for p in s.procs.iter_mut() {
        let Some(status) = p.poll_exit() else {
            continue;
        };
        if w.link_ends_by_itself && p.spec.slot == "link" && status.success() {
            w.events.push("the link finished its cycles".into());
            w.end = Some(
                EndReason::from_state(s.monitor.tracker.state()).unwrap_or(EndReason::Timeout),
            );
            continue;
        }
        if p.spec.slot == "link" && status.code() == Some(runtime::EXIT_MCU_RESET) {
            // The link stopped the wheels; its last line says why. Not restarted: the pose
            // the run would go on from is no longer measured.
            let msg = format!(
                "the microcontroller reset mid-run (link exit {}): {}",
                runtime::EXIT_MCU_RESET,
                last_fault_line(&p.log_tail(5)),
            );
            eprintln!("\n{msg}");
            w.events.push(msg);
            w.end = Some(EndReason::Fault);
            continue;
        }
        if p.spec.slot == "logger" && status.code() == Some(runtime::EXIT_CANNOT_WRITE) {
            // The robot does not depend on the log: the run goes on, and what the logger
            // would have written from here is counted as lost.
            let msg = format!(
                "logger cannot write the run's log (exit {}; {}): the run goes on without a \
                 log, which is incomplete from cycle {}",
                runtime::EXIT_CANNOT_WRITE,
                last_error_line(&p.log_tail(5)),
                s.monitor.last_telemetry_cycle.unwrap_or(0)
            );
            eprintln!("\n{msg}");
            w.events.push(msg);
            w.log_lost_since = Some(s.monitor.samples_seen);
            continue;
        }
        let msg = format!("{} exited unexpectedly ({status})", p.spec.slot);
        eprintln!(
            "\n{msg}; last lines of {}:\n{}",
            p.log_path.display(),
            p.log_tail(10)
        );
        w.events.push(msg);
        // A restarted odometry resumes from the last pose it published, not from the start,
        // and with the counts behind it, so the travel while it was down is bridged.
        let resume: Vec<String> =
            if p.spec.slot == "odometry" && p.spec.args.first().is_some_and(|a| a == "__process") {
                match s.monitor.resume_point(w.odometry_lag_compensation) {
                    Some(at) => vec![format!("--resume={at}")],
                    None => {
                        let q = s.monitor.tracker.odometry_pose();
                        vec![format!("--start-pose={},{},{}", q.x_m, q.y_m, q.theta_rad)]
                    }
                }
            } else {
                Vec::new()
            };
        match p.restart(&resume) {
            Ok(true) => {
                w.events.push(format!(
                    "{} restarted ({} of {})",
                    p.spec.slot, p.restarts, p.spec.max_restarts
                ));
                // It has as long to give its first output as a process has to become ready
                // at start-up (on a loaded machine that is far more than a few cycles); the
                // link's watchdog holds the robot meanwhile.
                s.monitor.reset_liveness(super::start::START_TIMEOUT);
                if p.spec.slot == "logger" {
                    w.logger_starting_until = Some(Instant::now() + super::start::START_TIMEOUT);
                }
            }
            Ok(false) => w.end = Some(EndReason::Fault),
            Err(e) => {
                w.events.push(e.to_string());
                w.end = Some(EndReason::Fault);
            }
        }
    }
}

/// The mission's verdict (once the robot settled), the wall-clock limit, a silent link.
fn check_end(s: &Started, w: &mut Watch) {
    let state = s.monitor.tracker.state();
    let last_cycle = s.monitor.last_telemetry_cycle.unwrap_or(0);
    // A collision ends the mission as the planner's verdict does: the robot is stopped there.
    let collided = s.monitor.tracker.collision().is_some();
    // Held: the last goal's end (the robot stopped by the planner) waits for a new goal; a
    // fault or a collision still ends the run.
    let held = w.hold && !collided && state.is_final() && state != MissionState::Fault;
    if held || !(state.is_final() || collided) {
        w.final_at = None;
    }
    if (state.is_final() || collided) && !held && w.final_at.is_none() && !w.until_link_exits {
        w.final_at = Some((last_cycle, Instant::now()));
    }
    if let Some((cycle, at)) = w.final_at {
        let settled = last_cycle >= cycle + w.settle_cycles;
        if settled || at.elapsed() > Duration::from_secs(3) {
            w.end = if collided {
                Some(EndReason::Collision)
            } else {
                EndReason::from_state(state)
            };
        }
    }
    if w.max_duration.is_some_and(|d| s.started.elapsed() > d) {
        w.events
            .push(format!("max duration {:?} reached", w.max_duration));
        w.end = Some(EndReason::Timeout);
    }
    let grace = if s.monitor.last_telemetry_cycle.is_none() {
        w.first_telemetry_grace
    } else {
        Duration::ZERO
    };
    if s.started.elapsed() > Duration::from_secs(5)
        && w.last_cycle_seen.elapsed()
            > Duration::from_secs_f64((10.0 * s.budget_ns as f64 / 1e9).max(5.0)) + grace
    {
        w.events
            .push("no telemetry for 10 cycles: the link is silent".into());
        w.end = Some(EndReason::Fault);
    }
}
