//! `apf-nav goal X Y`: a goal for a launch running on this machine. It publishes one
//! `GoalSample` (source `command_line`) on the launch's namespace, then prints each status the
//! planner publishes for it until its outcome; with `--no-wait`, until the first (the planner
//! took it: queued, active or refused). It never leaves before that first status: a
//! publisher that goes away takes its unread sample with it.
//!
//! Exit codes: 0 reached (or sent, with `--no-wait`); 1 refused, or no such launch; 2 stalled,
//! timeout, unreachable, preempted or cancelled; 3 the launch ended before the goal's outcome;
//! 130 interrupted.

use crate::exit;
use runtime::{Bus, MonotonicClock, RuntimeError, Termination, WaitStrategy};
use shared_types::{
    GoalMode, GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample, Header,
};
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// What `apf-nav goal` was asked.
#[derive(Debug, Clone, clap::Args)]
pub struct GoalArgs {
    /// The goal's x in the world frame, m.
    #[arg(allow_negative_numbers = true, value_name = "X")]
    pub x_m: f64,
    /// The goal's y in the world frame, m.
    #[arg(allow_negative_numbers = true, value_name = "Y")]
    pub y_m: f64,
    /// Reached this close, m (default: the scenario's precision radius).
    #[arg(long, value_name = "R")]
    pub precision: Option<f64>,
    /// Go there after the goals already queued, instead of now (preempting them).
    #[arg(long)]
    pub append: bool,
    /// The launch's namespace (default: the newest run's under runs/).
    #[arg(long, conflicts_with = "run")]
    pub namespace: Option<String>,
    /// The launch's run directory (its status.json names the namespace).
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// Return once the planner took the goal (queued, active or refused), without waiting
    /// for its outcome.
    #[arg(long)]
    pub no_wait: bool,
}

/// The namespace the goal goes to.
fn namespace_of(a: &GoalArgs) -> Result<String, String> {
    if let Some(ns) = &a.namespace {
        crate::lock::check_namespace(ns)?;
        return Ok(ns.clone());
    }
    let dir = match &a.run {
        Some(d) => d.clone(),
        None => crate::status::newest_run(Path::new("runs")).ok_or(
            "no --namespace or --run given and no run directory with a status.json under runs/",
        )?,
    };
    let path = dir.join(crate::status::STATUS_FILE);
    let text = shared_types::run_files::read_regular(&path, 16 * 1024 * 1024)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let status: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    status["namespace"]
        .as_str()
        .map(String::from)
        .ok_or_else(|| format!("{} names no namespace", path.display()))
}

/// A fresh id: the time in microseconds, unique among this machine's requests of a run, and
/// below 2^53 so that JSON readers (JavaScript, Python's float) keep it exact.
fn fresh_id() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(1, |d| d.as_micros() as u64)
        .max(1)
}

/// One status line: `goal 17 at (1.000, 2.000): refused (inside_obstacle: ...)`.
fn describe(c: &GoalStatusSample) -> String {
    let state = GoalState::from_u32(c.state).map_or("unknown", GoalState::name);
    let mut line = format!(
        "cycle {}: goal {} at ({:.3}, {:.3}): {state}",
        c.header.cycle, c.id, c.x_m, c.y_m
    );
    if c.state == GoalState::Refused as u32 {
        let why = GoalRefusal::from_u32(c.refusal).unwrap_or(GoalRefusal::Malformed);
        line += &format!(" ({}: {})", why.name(), mission::refusal_reason(why));
    } else if c.estimated_error_m >= 0.0 {
        line += &format!(", estimated {:.3} m from it", c.estimated_error_m);
    }
    line
}

/// The exit code of a goal's final state.
pub fn of_goal_state(state: GoalState) -> i32 {
    match state {
        GoalState::Reached => exit::SUCCESS,
        GoalState::Refused => exit::CONFIG_OR_USAGE,
        _ => exit::NOT_ACCOMPLISHED,
    }
}

pub fn goal_command(a: &GoalArgs) -> i32 {
    match send_and_wait(a) {
        Ok(code) => code,
        Err(e) => {
            runtime::say!("error: {e}");
            exit::CONFIG_OR_USAGE
        }
    }
}

fn send_and_wait(a: &GoalArgs) -> Result<i32, String> {
    let namespace = namespace_of(a)?;
    let Some((pid, run_dir)) = crate::lock::holder(&namespace) else {
        return Err(format!(
            "no launch runs on namespace {namespace} on this machine"
        ));
    };
    let termination = Termination::install().map_err(|e| e.to_string())?;
    let bus = Bus::open(&namespace, &format!("goal-{}", std::process::id()))
        .map_err(|e| e.to_string())?;
    // Subscribed before the request goes out, so no status of it can be missed.
    let status = bus
        .input::<GoalStatusSample>(64)
        .map_err(|e| e.to_string())?;
    let mut output = bus.output::<GoalSample>().map_err(|e| e.to_string())?;
    let goal = GoalSample {
        header: Header::default(),
        id: fresh_id(),
        source: GoalSource::CommandLine as u32,
        mode: if a.append {
            GoalMode::Append
        } else {
            GoalMode::Replace
        } as u32,
        x_m: a.x_m,
        y_m: a.y_m,
        precision_m: a.precision.unwrap_or(0.0),
        ..GoalSample::default()
    };
    output.publish(goal).map_err(|e| e.to_string())?;
    outln!(
        "sent goal {} at ({}, {}) to the launch on namespace {namespace} (pid {pid}, run {})",
        goal.id,
        a.x_m,
        a.y_m,
        run_dir.display()
    );
    wait_for_outcome(&status, &goal, &namespace, &termination, a.no_wait).map_err(|e| e.to_string())
}

fn wait_for_outcome(
    status: &runtime::Input<GoalStatusSample>,
    goal: &GoalSample,
    namespace: &str,
    termination: &Termination,
    first_only: bool,
) -> Result<i32, RuntimeError> {
    loop {
        while let Some(c) = status.try_take()? {
            if c.id != goal.id || c.source != goal.source {
                continue;
            }
            outln!("{}", describe(&c));
            let state = GoalState::from_u32(c.state);
            if let Some(state) = state.filter(|s| s.is_final()) {
                return Ok(of_goal_state(state));
            }
            if first_only {
                return Ok(exit::SUCCESS);
            }
        }
        if termination.requested() {
            return Ok(exit::INTERRUPTED);
        }
        if crate::lock::holder(namespace).is_none() {
            outln!("the launch ended before the goal's outcome");
            return Ok(exit::FAULT);
        }
        status.wait(
            WaitStrategy::Event,
            Duration::from_millis(100),
            &MonotonicClock,
        )?;
    }
}
