//! The robot host's own verdict on the mission. The planner's state is a claim: the host runs
//! the same mission monitor (`apf::MissionMonitor`: precision circle, stall, timeout) on the
//! pose estimates it took itself, so a planner elsewhere (or anyone who can publish setpoints)
//! cannot end a run as a success the host's own estimate does not confirm. A claim that differs
//! from the host's verdict is a [`Disagreement`]. The planner's fault is taken as it is: a
//! planner that refused its input commands stops, and the run cannot go on without it. So is
//! its `unreachable` (the route variant found no path and stops the robot): the host has no
//! route layer to judge it by, and it can never make a run a success.
//!
//! The host follows the same goals as the planner: its own [`GoalQueue`] of the scenario's
//! waypoints and goal, fed with the same run-time requests and checked the same way.

use kinematics::Pose2;
use scenario::{MissionState, Scenario};
use shared_types::{GoalSample, GoalStatusSample};
use stages::{GoalEntry, GoalQueue};

/// A planner's final state that the robot host's own verdict did not confirm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disagreement {
    /// What the planner said, and the cycle its setpoint carried.
    pub claimed: MissionState,
    pub claimed_cycle: u64,
    /// The host's verdict when it judged the claim, and the link's last cycle then.
    pub host: MissionState,
    pub link_cycle: u64,
    /// The host's pose estimate's distance to the goal then, and the precision circle.
    pub distance_to_goal_m: f64,
    pub precision_radius_m: f64,
}

impl Disagreement {
    /// One line for the run's events.
    pub fn describe(&self) -> String {
        format!(
            "the planner said {} at cycle {} (the link's cycle: {}), but the robot host's own \
             pose estimate was {:.3} m from the goal (precision circle {:.3} m): the host's \
             verdict ({}) stands",
            self.claimed.name(),
            self.claimed_cycle,
            self.link_cycle,
            self.distance_to_goal_m,
            self.precision_radius_m,
            self.host.name(),
        )
    }
}

/// The host's monitor, and the planner's first final claim until it is judged.
#[derive(Debug, Clone)]
pub struct HostVerdict {
    goals: GoalQueue,
    cycle_s: f64,
    distance_to_goal_m: f64,
    /// The newest pose estimate's cycle taken so far.
    pose_cycle: Option<u64>,
    /// The planner's first final state, and its cycle, not yet judged.
    claim: Option<(MissionState, u64)>,
    disagreement: Option<Disagreement>,
    /// The planner follows a route: progress is along it, which the host cannot measure, so
    /// the host judges no stall of its own and takes the planner's `stalled` as it is.
    route_progress: bool,
}

impl HostVerdict {
    pub fn new(scenario: &Scenario, cycle_s: f64) -> Self {
        Self {
            goals: GoalQueue::from_scenario(scenario),
            cycle_s,
            distance_to_goal_m: f64::INFINITY,
            pose_cycle: None,
            claim: None,
            disagreement: None,
            route_progress: false,
        }
    }

    /// For a planner that follows a route (see [`HostVerdict::route_progress`]): the straight
    /// distance to the goal grows on the way round an obstacle for longer than the stall window,
    /// so the host's own stall judgement would end a run that is making progress along its
    /// route. Success is still confirmed by the host's estimate, and the timeout is its own.
    pub fn with_route_progress(mut self) -> Self {
        self.route_progress = true;
        self
    }

    /// Feeds the pose the planner acts on (`acted`) of a valid estimate of `cycle`; `link_cycles`
    /// is how many cycles the link has run (a pose's cycle comes from outside: the robot time
    /// is never taken past the link's). Returns the host's verdict.
    pub fn on_pose(&mut self, acted: Pose2, cycle: u64, link_cycles: u64) -> MissionState {
        let time_s = cycle.min(link_cycles) as f64 * self.cycle_s;
        let v = if self.route_progress {
            self.goals
                .update_without_stall(acted.x_m, acted.y_m, time_s, cycle)
        } else {
            self.goals.update(acted.x_m, acted.y_m, time_s, cycle)
        };
        self.distance_to_goal_m = v.distance_to_goal_m;
        self.pose_cycle = self.pose_cycle.max(Some(cycle));
        self.judge(link_cycles);
        v.state
    }

    /// Records the planner's state of a setpoint of `cycle`; the first final one is judged once
    /// the host has taken the pose of that cycle (the estimate the planner acted on), or at once
    /// when it claims a cycle the link has not run.
    pub fn on_claim(&mut self, state: MissionState, cycle: u64, link_cycles: u64) {
        if state.is_final() && self.claim.is_none() && self.disagreement.is_none() {
            self.claim = Some((state, cycle));
            self.judge(link_cycles);
        }
    }

    fn judge(&mut self, link_cycles: u64) {
        let Some((claimed, cycle)) = self.claim else {
            return;
        };
        let seen = self.pose_cycle.is_some_and(|c| c >= cycle);
        // `link_cycles` may lag the setpoint's cycle by one (the telemetry of that cycle is
        // not taken yet); further ahead, no pose of it can exist.
        if !(seen || cycle > link_cycles) {
            return;
        }
        let host = self.goals.state();
        if claimed != host && !self.takes_as_is(claimed) {
            self.disagreement = Some(Disagreement {
                claimed,
                claimed_cycle: cycle,
                host,
                link_cycle: link_cycles.saturating_sub(1),
                distance_to_goal_m: self.distance_to_goal_m,
                precision_radius_m: self.goals.current_or_last().precision_m,
            });
        }
        self.claim = None;
    }

    /// A goal asked for at run time, as the planner takes it ([`GoalQueue::request`]).
    pub fn on_request(&mut self, goal: &GoalSample) {
        self.goals.request(goal);
    }

    /// The host's goal status changes since the last call, oldest first.
    pub fn take_changes(&mut self, f: impl FnMut(&GoalStatusSample)) {
        self.goals.take_changes(f);
    }

    /// The goal being driven to, or the last one that was.
    pub fn goal(&self) -> &GoalEntry {
        self.goals.current_or_last()
    }

    /// Changes whenever the host's active goal does.
    pub fn generation(&self) -> u64 {
        self.goals.generation()
    }

    /// The host's own verdict on the mission so far.
    pub fn state(&self) -> MissionState {
        self.goals.state()
    }

    /// Whether the planner's `state` ends the run as it is (see the module's documentation).
    pub fn takes_as_is(&self, state: MissionState) -> bool {
        matches!(state, MissionState::Fault | MissionState::Unreachable)
            || (self.route_progress && state == MissionState::Stalled)
    }

    /// The first claim the host did not confirm, if any.
    pub fn disagreement(&self) -> Option<Disagreement> {
        self.disagreement
    }
}
