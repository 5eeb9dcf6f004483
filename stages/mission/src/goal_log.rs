//! What became of every goal of a run (`goals` in summary.json), from the robot host's own
//! goal status changes ([`crate::HostVerdict`]): one record per goal, in the order they were
//! first seen, with the cycle, the robot time and the estimated and true errors of its outcome.

use kinematics::Pose2;
use serde::Serialize;
use shared_types::{GoalRefusal, GoalSource, GoalState, GoalStatusSample};

/// One goal's record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GoalRecord {
    /// The id its source gave it (the scenario's goals: 1, 2, ... in visiting order).
    pub id: u64,
    /// `scenario`, `command_line`, `foxglove` or `zenoh`.
    pub source: &'static str,
    pub x_m: f64,
    pub y_m: f64,
    /// Its precision radius, m.
    pub precision_m: f64,
    /// `reached`, `preempted`, `refused`, `unreachable`, `stalled`, `timeout`, `cancelled`
    /// (queued behind a goal that was not reached, or when the run ended); a goal still being
    /// driven to when the run ended has the run's end reason (`interrupted`, `fault`, ...).
    pub outcome: &'static str,
    /// Why it was refused (only for `refused`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub refusal: Option<&'static str>,
    /// The cycle whose pose became active on it (absent if it never did).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub started_cycle: Option<u64>,
    /// Cycles of the run until its outcome (as the run's `cycles`), and that robot time.
    pub cycles: u64,
    pub time_s: f64,
    /// Distance from the robot's estimate to the goal at its outcome: the pose the verdict was
    /// taken on (odometry's prediction when it predicts), or, for a goal the run's end
    /// decided, odometry's last pose.
    pub estimated_error_m: Option<f64>,
    /// Distance from the simulated robot's true pose to the goal then (absent without one, and
    /// for a refused goal, as is the estimate).
    pub true_error_m: Option<f64>,
}

/// Poses kept by cycle, so a change is scored on the true pose of its own cycle whatever order
/// the samples arrived in.
const RECENT: usize = 16;

/// The records, and the recent true poses they are scored on.
#[derive(Debug, Clone, Default)]
pub struct GoalLog {
    records: Vec<GoalRecord>,
    recent_truth: [Option<(u64, Pose2)>; RECENT],
}

impl GoalLog {
    pub fn on_true_pose(&mut self, cycle: u64, pose: Pose2) {
        self.recent_truth[cycle as usize % RECENT] = Some((cycle, pose));
    }

    fn truth_at(&self, cycle: u64) -> Option<Pose2> {
        self.recent_truth[cycle as usize % RECENT]
            .filter(|(c, _)| *c == cycle)
            .map(|(_, p)| p)
    }

    /// Takes a change; `estimate` is odometry's pose when it happened.
    pub fn on_change(&mut self, c: &GoalStatusSample, estimate: Pose2, cycle_s: f64) {
        let Some(state) = GoalState::from_u32(c.state) else {
            return;
        };
        let source = GoalSource::from_u32(c.source).map_or("unknown", GoalSource::name);
        let cycle = c.header.cycle;
        let index = match self
            .records
            .iter()
            .rposition(|r| r.id == c.id && r.source == source && r.outcome != "refused")
        {
            Some(i) if state != GoalState::Refused => i,
            _ => {
                self.records.push(GoalRecord {
                    id: c.id,
                    source,
                    x_m: c.x_m,
                    y_m: c.y_m,
                    precision_m: c.precision_m,
                    outcome: GoalState::Queued.name(),
                    refusal: None,
                    started_cycle: None,
                    cycles: cycle + 1,
                    time_s: (cycle + 1) as f64 * cycle_s,
                    estimated_error_m: None,
                    true_error_m: None,
                });
                self.records.len() - 1
            }
        };
        let truth = self.truth_at(cycle);
        let r = &mut self.records[index];
        r.outcome = state.name();
        if state == GoalState::Active {
            r.started_cycle = Some(cycle);
        }
        if state == GoalState::Refused {
            r.refusal = GoalRefusal::from_u32(c.refusal).map(GoalRefusal::name);
        }
        r.cycles = cycle + 1;
        r.time_s = (cycle + 1) as f64 * cycle_s;
        if state == GoalState::Refused {
            // Never driven to: no error to speak of.
            return;
        }
        // The verdict's own figure (on the pose it acted on), else odometry's estimate.
        r.estimated_error_m = Some(if c.estimated_error_m >= 0.0 {
            c.estimated_error_m
        } else {
            estimate.distance_to_m(r.x_m, r.y_m)
        });
        r.true_error_m = truth.map(|p| p.distance_to_m(r.x_m, r.y_m));
    }

    /// The records as the run ended as `end_reason` after `cycles` cycles: goals still active
    /// take the end reason, queued ones are cancelled, both scored on the last poses.
    pub fn finished(
        &self,
        end_reason: &'static str,
        cycles: u64,
        cycle_s: f64,
        estimate: Pose2,
        truth: Option<Pose2>,
    ) -> Vec<GoalRecord> {
        let mut out = self.records.clone();
        for r in &mut out {
            let open = match r.outcome {
                "active" => end_reason,
                "queued" => GoalState::Cancelled.name(),
                _ => continue,
            };
            r.outcome = open;
            r.cycles = cycles;
            r.time_s = cycles as f64 * cycle_s;
            r.estimated_error_m = Some(estimate.distance_to_m(r.x_m, r.y_m));
            r.true_error_m = truth.map(|p| p.distance_to_m(r.x_m, r.y_m));
        }
        out
    }
}
