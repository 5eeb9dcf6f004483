//! The run's summary.json, typed: the mission outcome (scored on the true poses when a
//! virtual microcontroller wrote them), latency, the stop, and each process's facts.

use super::resources::ResourceWatch;
use super::start::Started;
use super::stop::Stopped;
use super::supervise::Supervised;
use crate::config::Launch;
use crate::latency::{DeadlineMiss, LatencyTable};
use crate::plan::TRUTH_FILE;
use runtime::{LoggerCounters, ResourceUsage};
use scenario::Scenario;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// summary.json. Key names and nesting are a contract (tests, README, `apf-nav plot`).
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// `reached`, `end_reason`, `final_pose`, `goal_error_m`, ... at the top level.
    #[serde(flatten)]
    pub outcome: mission::Outcome,
    pub wall_duration_s: f64,
    pub budget_us: f64,
    pub deadline_misses: u64,
    pub deadline_misses_stage_compute: u64,
    pub deadline_misses_host_stall: u64,
    pub deadline_miss_log: Vec<DeadlineMiss>,
    pub latency_us: LatencyTable,
    pub robot_stopped: bool,
    pub robot_stop_ms: f64,
    pub watchdog_cycles_seen: u64,
    /// Poses odometry marked degraded (each is an event too).
    pub odometry_degraded_cycles: u64,
    /// Samples of the pipeline's services the logger missed.
    pub log_dropped: u64,
    pub events: Vec<String>,
    pub processes: BTreeMap<String, ProcessSummary>,
    pub resources: ResourceWatch,
    pub namespace: String,
    pub run_dir: String,
    pub config: RunConfigSummary,
    /// Shared-memory files of the namespace left after the run (should be none).
    pub leftover_resources: Vec<String>,
}

/// One slot's process.
#[derive(Debug, Clone, Serialize)]
pub struct ProcessSummary {
    pub command: String,
    pub exit: Option<String>,
    pub restarts: u32,
    /// The process's facts file as written (`null` when it wrote none). Kept whole: each
    /// implementation of a slot has its own counters; read them typed with [`Self::counters`].
    pub facts: serde_json::Value,
}

impl ProcessSummary {
    /// The facts' `counters` as `C` (e.g. [`runtime::LinkCounters`]), if they are that.
    pub fn counters<C: DeserializeOwned>(&self) -> Option<C> {
        C::deserialize(self.facts.get("counters")?).ok()
    }

    /// The facts' getrusage figures.
    pub fn usage(&self) -> Option<ResourceUsage> {
        ResourceUsage::deserialize(self.facts.get("usage")?).ok()
    }
}

/// The settings the run went with (`config` in summary.json).
#[derive(Debug, Clone, Serialize)]
pub struct RunConfigSummary {
    pub cycle_ms: f64,
    pub time_scale: f64,
    pub lockstep: bool,
    pub link: &'static str,
    pub vortex: bool,
    pub predict: bool,
    pub lag_compensation: bool,
    pub scenario: String,
}

fn read_facts(path: &Path) -> serde_json::Value {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null)
}

/// One line of a virtual microcontroller's truth file: the true pose at the end of a cycle and
/// the cycle's smallest clearance over its path (infinity when none was written).
#[derive(Debug, Clone, Copy, PartialEq)]
struct TruthLine {
    x_m: f64,
    y_m: f64,
    theta_rad: f64,
    min_clearance_m: f64,
}

/// The true poses a virtual microcontroller wrote, if any: `cycle x y theta [clearance]` per
/// line (files written before the clearance column end at theta).
fn read_truth(path: &Path) -> Option<Vec<TruthLine>> {
    let text = std::fs::read_to_string(path).ok()?;
    let lines: Vec<TruthLine> = text
        .lines()
        .filter_map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .skip(1)
                .filter_map(|x| x.parse().ok())
                .collect();
            let pose_ok = v.len() >= 3 && v[..3].iter().all(|x| x.is_finite());
            (pose_ok && v.len() <= 4).then(|| TruthLine {
                x_m: v[0],
                y_m: v[1],
                theta_rad: v[2],
                min_clearance_m: v.get(3).copied().unwrap_or(f64::INFINITY),
            })
        })
        .collect();
    (!lines.is_empty()).then_some(lines)
}

/// Scores the run on the true poses instead of odometry.
fn apply_truth(outcome: &mut mission::Outcome, truth: &[TruthLine], scenario: &Scenario) {
    if let Some(last) = truth.last() {
        outcome.final_pose = mission::PoseJson {
            x_m: last.x_m,
            y_m: last.y_m,
            theta_rad: last.theta_rad,
        };
        let goal = outcome.goal;
        outcome.goal_error_m = (last.x_m - goal.x_m).hypot(last.y_m - goal.y_m);
        outcome.pose_source = mission::PoseSource::Truth;
        outcome.truth = Some(mission::EndPose::new(
            kinematics::Pose2::new(last.x_m, last.y_m, last.theta_rad),
            &goal,
        ));
    }
    let start = scenario.start_pose();
    let mut clearance = scenario.clearance_m(start.x_m, start.y_m);
    for l in truth {
        clearance = clearance
            .min(scenario.clearance_m(l.x_m, l.y_m))
            .min(l.min_clearance_m);
    }
    outcome.min_clearance_m = clearance;
}

/// The summary of a stopped run (`leftover_resources` is filled once the namespace is
/// released).
pub fn summarize(
    launch: &Launch,
    scenario: &Scenario,
    s: &Started,
    supervised: Supervised,
    stopped: Stopped,
) -> Summary {
    let c = &launch.config;
    let mut outcome = s.monitor.tracker.outcome(supervised.end);
    if let Some(truth) = read_truth(&s.run_dir.join(TRUTH_FILE)) {
        apply_truth(&mut outcome, &truth, scenario);
    }
    let facts_dir = s.run_dir.join("facts");
    let processes = s
        .procs
        .iter()
        .map(|p| {
            let summary = ProcessSummary {
                command: p.command_line(),
                exit: p.exit.map(|s| s.to_string()),
                restarts: p.restarts,
                facts: read_facts(&facts_dir.join(format!("{}.json", p.spec.slot))),
            };
            (p.spec.slot.to_string(), summary)
        })
        .collect();
    let log_lost = supervised
        .log_lost_since
        .map_or(0, |since| s.monitor.samples_seen.saturating_sub(since));
    let log_dropped = runtime::read_counters::<LoggerCounters>(&facts_dir.join("logger.json"))
        .map_or(0, |f| f.counters.pipeline_missing())
        + log_lost;
    let latency = &s.monitor.latency;
    Summary {
        outcome,
        wall_duration_s: stopped.wall_s,
        budget_us: latency.budget_us(),
        deadline_misses: latency.misses(),
        deadline_misses_stage_compute: latency.misses_by_compute(),
        deadline_misses_host_stall: latency.misses() - latency.misses_by_compute(),
        deadline_miss_log: latency.miss_log().to_vec(),
        latency_us: latency.table(),
        robot_stopped: stopped.robot_stopped,
        robot_stop_ms: stopped.robot_stop_ms,
        watchdog_cycles_seen: s.monitor.watchdog_seen,
        odometry_degraded_cycles: s.monitor.degraded_poses,
        log_dropped,
        events: supervised.events,
        processes,
        resources: supervised.resources,
        namespace: s.namespace.clone(),
        run_dir: s.run_dir.display().to_string(),
        config: RunConfigSummary {
            cycle_ms: s.cycle_s * 1e3,
            time_scale: s.time_scale,
            lockstep: c.sim.lockstep,
            link: c.link.implementation.name(),
            vortex: c.planner.vortex,
            predict: c.odometry.predict,
            lag_compensation: c.odometry.lag_compensation,
            scenario: launch.scenario_path().display().to_string(),
        },
        leftover_resources: Vec::new(),
    }
}
