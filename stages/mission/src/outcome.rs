use crate::goal_log::{GoalLog, GoalRecord};
use crate::verdict::{Disagreement, HostVerdict};
use kinematics::Pose2;
use scenario::Scenario;
use serde::Serialize;
use shared_types::{
    GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample, MissionState, PoseEstimate,
    SetpointSample, Telemetry, WheelPair, NO_CLEARANCE_M, STATUS_COLLISION, STATUS_SIMULATED,
};
use stages::GoalEntry;

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    GoalReached,
    Stalled,
    Timeout,
    Interrupted,
    Fault,
    /// The robot touched an obstacle (telemetry `STATUS_COLLISION`); see [`Outcome::collision`].
    Collision,
    /// The planner found no route to the goal (the route variant) and stopped the robot.
    Unreachable,
}

impl EndReason {
    pub fn from_state(state: MissionState) -> Option<Self> {
        match state {
            MissionState::Driving => None,
            MissionState::GoalReached => Some(Self::GoalReached),
            MissionState::Stalled => Some(Self::Stalled),
            MissionState::Timeout => Some(Self::Timeout),
            MissionState::Fault => Some(Self::Fault),
            MissionState::Unreachable => Some(Self::Unreachable),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::GoalReached => "goal_reached",
            Self::Stalled => "stalled",
            Self::Timeout => "timeout",
            Self::Interrupted => "interrupted",
            Self::Fault => "fault",
            Self::Collision => "collision",
            Self::Unreachable => "unreachable",
        }
    }
}

/// Where a run's `reached`, `final_pose` and `goal_error_m` come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSource {
    /// The simulated robot's true pose (telemetry with `STATUS_SIMULATED`, or a virtual
    /// microcontroller's truth file).
    Truth,
    /// Odometry's estimate: the link has no true pose (the real robot, the emulated firmware
    /// without a truth file, an external link). `reached` is then the verdict on odometry's
    /// estimate, not a measurement.
    Odometry,
}

impl PoseSource {
    /// The note for a summary's `pose_source` value (as written to `summary.json`).
    pub fn note_for_summary(pose_source: Option<&str>) -> &'static str {
        if pose_source == Some("odometry") {
            Self::Odometry.note()
        } else {
            Self::Truth.note()
        }
    }

    /// The console's note on the result line: empty for the truth, else what the figures are.
    pub fn note(self) -> &'static str {
        match self {
            Self::Truth => "",
            Self::Odometry => {
                "  (reached, final pose and goal error are odometry estimates: this link has no true pose)"
            }
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PoseJson {
    pub x_m: f64,
    pub y_m: f64,
    pub theta_rad: f64,
}

impl From<Pose2> for PoseJson {
    fn from(p: Pose2) -> Self {
        Self {
            x_m: p.x_m,
            y_m: p.y_m,
            theta_rad: p.theta_rad,
        }
    }
}

/// Where and when the robot collided: `collision` in the outcome's JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CollisionJson {
    /// The robot's position when it touched (the true one when simulated, else odometry's).
    pub x_m: f64,
    pub y_m: f64,
    /// The cycle whose telemetry first reported it.
    pub cycle: u64,
}

/// Where one account of the robot's pose ended, against the goal: `estimate` and `truth` in
/// the outcome's JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EndPose {
    pub pose: PoseJson,
    /// Distance from `pose` to the goal.
    pub goal_error_m: f64,
    /// `goal_error_m` is within the goal's precision radius.
    pub inside_precision_circle: bool,
}

impl EndPose {
    /// `pose` against `goal` (the run's last goal: [`Outcome::goal`]).
    pub fn new(pose: Pose2, goal: &GoalJson) -> Self {
        let goal_error_m = pose.distance_to_m(goal.x_m, goal.y_m);
        Self {
            pose: pose.into(),
            goal_error_m,
            inside_precision_circle: goal_error_m <= goal.precision_radius_m,
        }
    }
}

/// The goal a run's end is measured against: the last one driven to (the scenario's `[goal]`
/// unless a run-time goal took its place): `goal` in the outcome's JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GoalJson {
    pub x_m: f64,
    pub y_m: f64,
    pub precision_radius_m: f64,
}

impl From<&GoalEntry> for GoalJson {
    fn from(g: &GoalEntry) -> Self {
        Self {
            x_m: g.x_m,
            y_m: g.y_m,
            precision_radius_m: g.precision_m,
        }
    }
}

/// What every run reports (the mission part of `summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Outcome {
    /// The verdict: `end_reason` is `goal_reached`. The robot's own, taken by the planner on
    /// odometry's estimate, as on a real robot (the true pose may be elsewhere: see `truth`).
    pub reached: bool,
    pub end_reason: EndReason,
    /// Odometry's last pose and its goal error: what the robot believed at the end.
    pub estimate: EndPose,
    /// The simulated robot's true last pose and its goal error; absent on links that have no
    /// true pose (then only the estimate is known).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub truth: Option<EndPose>,
    /// The best known pose: `truth.pose` when there is one, else `estimate.pose`
    /// (`pose_source` says which).
    pub final_pose: PoseJson,
    /// Odometry's last pose (`estimate.pose`).
    pub odometry_pose: PoseJson,
    /// Distance from `final_pose` to the goal.
    pub goal_error_m: f64,
    /// Whether `reached`, `final_pose` and `goal_error_m` are measured on the true pose or are
    /// odometry's estimate.
    pub pose_source: PoseSource,
    /// Smallest distance from the robot's centre to an obstacle's surface over the run: over
    /// the whole path when the simulated robot measured it (every integration step), else at
    /// the poses the run reported (once a cycle). A point obstacle's surface is its centre.
    pub min_clearance_m: f64,
    /// Robot time until the planner's final verdict (or the end of the run).
    pub duration_s: f64,
    /// Cycles until the planner's final verdict (or the end of the run).
    pub cycles: u64,
    /// Cycles in which the vortex field shaped the force.
    pub vortex_cycles: u64,
    /// Where the robot collided; only present when `end_reason` is `collision`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub collision: Option<CollisionJson>,
    /// The goal `reached`, `estimate`, `truth` and `goal_error_m` are about: the last one.
    pub goal: GoalJson,
    /// Every goal of the run (the scenario's waypoints and goal, and those asked for at run
    /// time), in the order they were first seen, each with its outcome.
    pub goals: Vec<GoalRecord>,
}

impl Outcome {
    /// The truth disagrees with the verdict: the robot reports the goal reached while its true
    /// pose is outside the precision circle, or the other way round.
    pub fn truth_disagrees(&self) -> bool {
        self.truth
            .is_some_and(|t| t.inside_precision_circle != self.reached)
    }

    /// Estimate and truth side by side, for a console line: `estimate: goal error 0.091 m
    /// (inside the circle); truth: goal error 0.202 m (outside)`; only the estimate on a link
    /// without a true pose.
    pub fn estimate_and_truth(&self) -> String {
        let side = |e: &EndPose| {
            if e.inside_precision_circle {
                "inside"
            } else {
                "outside"
            }
        };
        let mut s = format!(
            "estimate: goal error {:.3} m ({} the precision circle",
            self.estimate.goal_error_m,
            side(&self.estimate)
        );
        // Reached, yet the last estimate is outside: the verdict was taken on an earlier pose
        // (odometry's prediction, when it predicts), and the wheels turned on after the Stop.
        // Say on what, so the line does not contradict itself.
        if self.reached && !self.estimate.inside_precision_circle {
            if let Some(at) = self
                .goals
                .iter()
                .rev()
                .find(|g| g.outcome == "reached")
                .and_then(|g| g.estimated_error_m)
            {
                s += &format!("; {at:.3} m on the pose the verdict was taken on");
            }
        }
        s += ")";
        if let Some(t) = &self.truth {
            s += &format!("; truth: goal error {:.3} m ({})", t.goal_error_m, side(t));
        }
        s
    }

    /// What to say when the truth disagrees with the verdict (empty when it agrees or is
    /// unknown).
    pub fn disagreement_note(&self) -> &'static str {
        match (self.truth_disagrees(), self.reached) {
            (false, _) => "",
            (true, true) => "the true pose ended outside the precision circle: the verdict is the robot's own, from its estimate",
            (true, false) => "the true pose ended inside the precision circle: the verdict is the robot's own, from its estimate",
        }
    }
}

/// A line for the run's events about a goal change, for a refusal and for any change of a goal
/// asked for at run time (the scenario's own goals are in `goals` alone).
fn goal_event(c: &GoalStatusSample) -> Option<String> {
    let state = GoalState::from_u32(c.state)?;
    let source = GoalSource::from_u32(c.source)?;
    if state != GoalState::Refused && source == GoalSource::Scenario {
        return None;
    }
    let mut line = format!(
        "cycle {}: goal {} ({}) at ({:.3}, {:.3}) {}",
        c.header.cycle,
        c.id,
        source.name(),
        c.x_m,
        c.y_m,
        state.name()
    );
    if state == GoalState::Refused {
        let why = GoalRefusal::from_u32(c.refusal).unwrap_or(GoalRefusal::Malformed);
        line += &format!(" because {}", refusal_reason(why));
    }
    Some(line)
}

/// Why a goal was refused, in words.
pub fn refusal_reason(why: GoalRefusal) -> &'static str {
    match why {
        GoalRefusal::None => "not refused",
        GoalRefusal::NotFinite => {
            "a coordinate, the heading or the precision is not a finite number"
        }
        GoalRefusal::OutOfBounds => "outside the world's bound (±10000 m)",
        GoalRefusal::InsideObstacle => {
            "inside a known obstacle, or closer to one than the robot's body radius"
        }
        GoalRefusal::BadPrecision => "the precision radius is negative or beyond the world",
        GoalRefusal::NotAccepted => "run-time goals are off where it came in",
        GoalRefusal::QueueFull => "the goal queue is full",
        GoalRefusal::RunEnding => "the run is ending (a fault stopped the robot)",
        GoalRefusal::Malformed => "an unknown source or mode, a bad heading flag, or id 0",
    }
}

/// Follows a run from its samples, in-process or across processes alike.
#[derive(Debug, Clone)]
pub struct OutcomeTracker {
    scenario: Scenario,
    cycle_s: f64,
    true_pose: Option<Pose2>,
    odometry_pose: Pose2,
    min_clearance_m: f64,
    cycles: u64,
    vortex_cycles: u64,
    state: MissionState,
    /// Cycles up to the one where the planner reached its final state.
    mission_cycles: Option<u64>,
    /// The host queue's generation when the mission concluded: a goal activated since (a
    /// held run's new goal) reopens it, unless it ended in a fault.
    concluded_generation: u64,
    /// The first collision the telemetry reported.
    collision: Option<CollisionJson>,
    /// Whether any telemetry showed the wheels commanded or turning.
    driven: bool,
    /// The verdict of this host's own mission monitor, which the planner's state only claims.
    verdict: HostVerdict,
    goal_log: GoalLog,
    /// Lines for the run's events not yet taken: refusals, and what became of run-time goals.
    goal_events: Vec<String>,
    /// The run-time requests (source, id) the planner answered so far.
    requests_seen: Vec<(u32, u64)>,
}

impl OutcomeTracker {
    pub fn new(scenario: &Scenario, cycle_s: f64) -> Self {
        let start = scenario.start_pose();
        Self {
            scenario: scenario.clone(),
            cycle_s,
            true_pose: None,
            odometry_pose: start,
            min_clearance_m: scenario.clearance_m(start.x_m, start.y_m),
            cycles: 0,
            vortex_cycles: 0,
            state: MissionState::Driving,
            mission_cycles: None,
            concluded_generation: 0,
            collision: None,
            driven: false,
            verdict: HostVerdict::new(scenario, cycle_s),
            goal_log: GoalLog::default(),
            goal_events: Vec::new(),
            requests_seen: Vec::new(),
        }
        .with_first_changes()
    }

    /// The host queue's changes at construction (the first goal active, the rest queued).
    fn with_first_changes(mut self) -> Self {
        self.log_goal_changes();
        self
    }

    /// Takes the host's goal status changes into the goal log.
    fn log_goal_changes(&mut self) {
        let (log, events) = (&mut self.goal_log, &mut self.goal_events);
        let (estimate, cycle_s) = (self.odometry_pose, self.cycle_s);
        self.verdict.take_changes(|c| {
            log.on_change(c, estimate, cycle_s);
            if let Some(line) = goal_event(c) {
                events.push(line);
            }
        });
    }

    /// The goal events since the last call (refusals, and run-time goals' changes).
    pub fn take_goal_events(&mut self) -> Vec<String> {
        std::mem::take(&mut self.goal_events)
    }

    /// A goal asked for at run time: the host's own queue takes it as the planner does (its
    /// own checks), and logs what became of it.
    pub fn on_goal_request(&mut self, g: &GoalSample) {
        self.verdict.on_request(g);
        self.log_goal_changes();
    }

    /// A goal status the planner published (service `goal_status`). The first one of each
    /// run-time request is where the host learns of it: its own queue takes the request the
    /// status echoes, when the planner took it. (Read from the requester's sample instead, a
    /// request could be lost: a requester that exits once answered takes its publisher, and
    /// with it the unread sample, away.) The scenario's goals the host has itself.
    pub fn on_planner_status(&mut self, c: &GoalStatusSample) {
        if c.source == GoalSource::Scenario as u32 {
            return;
        }
        let key = (c.source, c.id);
        if self.requests_seen.contains(&key) {
            return;
        }
        self.requests_seen.push(key);
        self.on_goal_request(&c.request());
    }

    /// For a planner that follows a route: the host judges no stall itself and takes the
    /// planner's (`HostVerdict::with_route_progress`).
    pub fn with_route_progress(mut self) -> Self {
        self.verdict = self.verdict.with_route_progress();
        self
    }

    pub fn on_telemetry(&mut self, t: &Telemetry) {
        self.cycles = self.cycles.max(t.header.cycle + 1);
        let n = (t.n_periods as usize).min(t.measured.len());
        self.driven |= t.setpoint_in_force != WheelPair::default()
            || t.measured[..n].iter().any(|m| *m != WheelPair::default());
        if t.status & STATUS_SIMULATED != 0
            && t.true_pose.x_m.is_finite()
            && t.true_pose.y_m.is_finite()
        {
            let p: Pose2 = t.true_pose.into();
            self.observe_position(p);
            self.goal_log.on_true_pose(t.header.cycle, p);
            // The path between the cycles' end points, as the simulated robot measured it.
            if t.true_min_clearance_m < NO_CLEARANCE_M {
                self.min_clearance_m = self.min_clearance_m.min(t.true_min_clearance_m);
            }
            self.true_pose = Some(p);
        }
        if t.status & STATUS_COLLISION != 0 && self.collision.is_none() && !self.state.is_final() {
            // The simulated robot is held where it touched, so the cycle's end pose is the place.
            let p = self.pose();
            self.collision = Some(CollisionJson {
                x_m: p.x_m,
                y_m: p.y_m,
                cycle: t.header.cycle,
            });
        }
    }

    /// Follows odometry's estimate, and decides the mission on it as the planner does (the
    /// predicted pose when the estimate says the planner uses it); returns whether it was valid
    /// (an invalid one is ignored).
    pub fn on_pose(&mut self, e: &PoseEstimate) -> bool {
        if e.check().is_err() {
            return false;
        }
        self.odometry_pose = e.pose.into();
        if self.true_pose.is_none() {
            self.observe_position(self.odometry_pose);
        }
        let acted: Pose2 = if e.use_predicted != 0 {
            e.predicted.into()
        } else {
            self.odometry_pose
        };
        let state = self.verdict.on_pose(acted, e.header.cycle, self.cycles);
        self.log_goal_changes();
        if state.is_final() {
            self.conclude(state, e.header.cycle);
        } else {
            self.reopen();
        }
        true
    }

    /// The planner's state is a claim ([`HostVerdict`]): only the states that stop the robot
    /// without claiming success are taken as they are, its fault and its `unreachable` (the
    /// host has no route layer to judge it by, and taking it can never make a run a success).
    pub fn on_setpoint(&mut self, s: &SetpointSample) {
        if s.vortex_active != 0 {
            self.vortex_cycles += 1;
        }
        if let Some(state) = s.mission_state() {
            self.verdict.on_claim(state, s.header.cycle, self.cycles);
            if self.verdict.takes_as_is(state) {
                self.conclude(state, s.header.cycle);
            }
        }
    }

    /// The mission's final state, from the sample of `cycle`, unless it already has one.
    fn conclude(&mut self, state: MissionState, cycle: u64) {
        if !self.state.is_final() {
            self.state = state;
            self.concluded_generation = self.verdict.generation();
            // A sample's cycle comes from outside: never count past what the link ran.
            self.mission_cycles = Some((cycle + 1).min(self.cycles.max(1)));
        }
    }

    /// A concluded mission (not a fault) goes on when a new goal became active since.
    fn reopen(&mut self) {
        if self.state.is_final()
            && self.state != MissionState::Fault
            && self.verdict.generation() != self.concluded_generation
        {
            self.state = MissionState::Driving;
            self.mission_cycles = None;
        }
    }

    /// The first final state the planner claimed that this host's own verdict did not confirm.
    pub fn disagreement(&self) -> Option<Disagreement> {
        self.verdict.disagreement()
    }

    fn observe_position(&mut self, p: Pose2) {
        self.min_clearance_m = self
            .min_clearance_m
            .min(self.scenario.clearance_m(p.x_m, p.y_m));
    }

    /// The mission's verdict: this host's own, or the planner's fault (a collision is not one:
    /// see [`ended`](Self::ended)).
    pub fn state(&self) -> MissionState {
        self.state
    }

    /// The collision the telemetry reported, if any.
    pub fn collision(&self) -> Option<CollisionJson> {
        self.collision
    }

    /// The mission is over: it reached a final state, or the robot collided.
    pub fn ended(&self) -> bool {
        self.state.is_final() || self.collision.is_some()
    }

    pub fn cycles(&self) -> u64 {
        self.cycles
    }

    /// The last pose odometry published.
    pub fn odometry_pose(&self) -> Pose2 {
        self.odometry_pose
    }

    /// The best known pose of the robot (true when simulated).
    pub fn pose(&self) -> Pose2 {
        self.true_pose.unwrap_or(self.odometry_pose)
    }

    /// Whether [`Self::pose`] is the simulator's true pose (else odometry's estimate).
    pub fn pose_is_true(&self) -> bool {
        self.true_pose.is_some()
    }

    /// Whether the wheels were ever commanded or seen turning in this run's telemetry.
    pub fn driven(&self) -> bool {
        self.driven
    }

    /// Whether the robot ends the run at rest: the link reported it stopped
    /// (`link_reported_stopped`), or it was never driven at all (a refused handshake, a failed
    /// start: no telemetry, or telemetry with the wheels never commanded nor turning).
    pub fn robot_stopped(&self, link_reported_stopped: bool) -> bool {
        link_reported_stopped || !self.driven
    }

    /// Where [`pose`](Self::pose) comes from.
    pub fn pose_source(&self) -> PoseSource {
        if self.true_pose.is_some() {
            PoseSource::Truth
        } else {
            PoseSource::Odometry
        }
    }

    /// Distance from [`Self::pose`] to the goal being driven to (or the last one).
    pub fn distance_to_goal_m(&self) -> f64 {
        let g = self.verdict.goal();
        self.pose().distance_to_m(g.x_m, g.y_m)
    }

    /// The goal being driven to, or the last one that was.
    pub fn goal(&self) -> &GoalEntry {
        self.verdict.goal()
    }

    /// The outcome; `fallback` stands in when the planner never reached a final state. A
    /// collision before the planner's final verdict ends the mission as `collision`, and its
    /// cycle counts as the mission's last.
    pub fn outcome(&self, fallback: EndReason) -> Outcome {
        let (end_reason, mission_cycles) = match self.collision {
            Some(c) => (EndReason::Collision, Some(c.cycle + 1)),
            None => (
                EndReason::from_state(self.state).unwrap_or(fallback),
                self.mission_cycles,
            ),
        };
        let final_pose = self.pose();
        let goal = GoalJson::from(self.verdict.goal());
        let cycles = mission_cycles.unwrap_or(self.cycles);
        Outcome {
            reached: end_reason == EndReason::GoalReached,
            end_reason,
            estimate: EndPose::new(self.odometry_pose, &goal),
            truth: self.true_pose.map(|p| EndPose::new(p, &goal)),
            final_pose: final_pose.into(),
            odometry_pose: self.odometry_pose.into(),
            goal_error_m: self.distance_to_goal_m(),
            pose_source: self.pose_source(),
            min_clearance_m: self.min_clearance_m,
            duration_s: mission_cycles.unwrap_or(self.cycles) as f64 * self.cycle_s,
            cycles: mission_cycles.unwrap_or(self.cycles),
            vortex_cycles: self.vortex_cycles,
            collision: self.collision,
            goal,
            goals: self.goal_log.finished(
                end_reason.name(),
                cycles,
                self.cycle_s,
                self.odometry_pose,
                self.true_pose,
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{Header, PoseSample};

    fn telemetry(cycle: u64, status: u32, x_m: f64) -> Telemetry {
        Telemetry {
            header: Header {
                cycle,
                ..Default::default()
            },
            status,
            true_pose: PoseSample {
                x_m,
                y_m: 0.5,
                theta_rad: 0.0,
            },
            ..Default::default()
        }
    }

    #[test]
    fn the_first_collision_ends_the_mission_with_its_place_and_cycle() {
        let s = Scenario::paper();
        let mut t = OutcomeTracker::new(&s, 0.48);
        t.on_telemetry(&telemetry(0, STATUS_SIMULATED, 0.1));
        assert!(!t.ended());
        t.on_telemetry(&telemetry(1, STATUS_SIMULATED | STATUS_COLLISION, 0.2));
        t.on_telemetry(&telemetry(2, STATUS_SIMULATED | STATUS_COLLISION, 0.2));
        assert!(t.ended());
        assert_eq!(
            t.state(),
            MissionState::Driving,
            "the planner's verdict is its own"
        );
        let o = t.outcome(EndReason::Interrupted);
        assert_eq!(o.end_reason, EndReason::Collision);
        assert_eq!(o.end_reason.name(), "collision");
        assert_eq!(
            o.collision,
            Some(CollisionJson {
                x_m: 0.2,
                y_m: 0.5,
                cycle: 1
            })
        );
        assert_eq!(o.cycles, 2);
        assert!((o.duration_s - 0.96).abs() < 1e-12);
    }

    #[test]
    fn a_real_robot_reports_the_odometry_pose_as_the_place() {
        let s = Scenario::paper();
        let mut t = OutcomeTracker::new(&s, 0.48);
        t.on_pose(&PoseEstimate {
            pose: PoseSample {
                x_m: 0.7,
                y_m: 0.8,
                theta_rad: 0.0,
            },
            ..Default::default()
        });
        t.on_telemetry(&telemetry(5, STATUS_COLLISION, f64::NAN));
        let c = t.collision().expect("collision");
        assert_eq!((c.x_m, c.y_m, c.cycle), (0.7, 0.8, 5));
    }

    #[test]
    fn the_pose_source_says_whether_the_figures_are_measured() {
        let scenario = Scenario::paper();
        let mut odometry_only = OutcomeTracker::new(&scenario, 0.48);
        let mut t = Telemetry::default();
        odometry_only.on_telemetry(&t);
        assert_eq!(
            odometry_only.outcome(EndReason::Fault).pose_source,
            PoseSource::Odometry
        );
        let mut simulated = OutcomeTracker::new(&scenario, 0.48);
        t.status = STATUS_SIMULATED;
        simulated.on_telemetry(&t);
        let o = simulated.outcome(EndReason::Fault);
        assert_eq!(o.pose_source, PoseSource::Truth);
        assert_eq!(PoseSource::Truth.note(), "");
        assert!(PoseSource::note_for_summary(Some("odometry")).contains("odometry estimates"));
        assert_eq!(PoseSource::note_for_summary(Some("truth")), "");
    }

    fn estimate(cycle: u64, x_m: f64, y_m: f64) -> PoseEstimate {
        let pose = PoseSample {
            x_m,
            y_m,
            theta_rad: 0.0,
        };
        PoseEstimate {
            header: Header {
                cycle,
                ..Default::default()
            },
            pose,
            predicted: pose,
            use_predicted: 1,
            ..Default::default()
        }
    }

    fn claim(cycle: u64, state: MissionState) -> SetpointSample {
        SetpointSample {
            header: Header {
                cycle,
                ..Default::default()
            },
            state: state as u32,
            ..Default::default()
        }
    }

    #[test]
    fn a_goal_claimed_far_from_the_goal_is_not_taken_and_is_a_disagreement() {
        let s = Scenario::paper();
        let mut t = OutcomeTracker::new(&s, 0.48);
        for cycle in 0..3 {
            t.on_telemetry(&telemetry(cycle, 0, f64::NAN));
            assert!(t.on_pose(&estimate(cycle, 0.0, 0.0)));
        }
        t.on_setpoint(&claim(2, MissionState::GoalReached));
        assert_eq!(t.state(), MissionState::Driving, "a claim, not the verdict");
        assert!(!t.ended());
        let d = t.disagreement().expect("a disagreement");
        assert_eq!(
            (d.claimed, d.claimed_cycle, d.host),
            (MissionState::GoalReached, 2, MissionState::Driving)
        );
        assert!(d.distance_to_goal_m > 3.0, "{d:?}");
        assert!(
            d.describe().contains("goal_reached at cycle 2"),
            "{}",
            d.describe()
        );
        assert_eq!(t.outcome(EndReason::Timeout).end_reason, EndReason::Timeout);
    }

    #[test]
    fn the_hosts_own_pose_in_the_precision_circle_reaches_the_goal() {
        let s = Scenario::paper();
        let mut t = OutcomeTracker::new(&s, 0.48);
        t.on_telemetry(&telemetry(0, 0, f64::NAN));
        t.on_pose(&estimate(0, 0.0, 0.0));
        t.on_telemetry(&telemetry(1, 0, f64::NAN));
        // The planner's claim of cycle 1 comes before the host took that cycle's pose: judged
        // once it has, and it agrees.
        t.on_setpoint(&claim(1, MissionState::GoalReached));
        t.on_pose(&estimate(1, s.goal.x_m, s.goal.y_m + 0.01));
        assert_eq!(t.state(), MissionState::GoalReached);
        assert_eq!(t.disagreement(), None);
        let o = t.outcome(EndReason::Timeout);
        assert_eq!((o.end_reason, o.cycles), (EndReason::GoalReached, 2));
    }

    #[test]
    fn a_claim_for_a_cycle_the_link_never_ran_is_judged_at_once() {
        let s = Scenario::paper();
        let mut t = OutcomeTracker::new(&s, 0.48);
        t.on_telemetry(&telemetry(0, 0, f64::NAN));
        t.on_pose(&estimate(0, 0.0, 0.0));
        t.on_setpoint(&claim(1_000_000, MissionState::Stalled));
        assert_eq!(t.state(), MissionState::Driving);
        assert_eq!(
            t.disagreement().map(|d| (d.claimed, d.link_cycle)),
            Some((MissionState::Stalled, 0))
        );
        // A planner's fault is taken: it commands stops from then on.
        t.on_setpoint(&claim(1, MissionState::Fault));
        assert_eq!(t.state(), MissionState::Fault);
    }

    #[test]
    fn a_robot_never_driven_is_stopped() {
        let scenario = Scenario::paper();
        let mut tracker = OutcomeTracker::new(&scenario, 0.48);
        assert!(tracker.robot_stopped(false), "no telemetry at all");
        tracker.on_telemetry(&Telemetry {
            n_periods: 13,
            ..Default::default()
        });
        assert!(
            tracker.robot_stopped(false),
            "telemetry, wheels never commanded"
        );
        tracker.on_setpoint(&SetpointSample::default());
        let mut driven = Telemetry {
            n_periods: 13,
            ..Default::default()
        };
        driven.measured[4].left_rad_s = 0.3;
        tracker.on_telemetry(&driven);
        assert!(tracker.driven());
        assert!(!tracker.robot_stopped(false), "driven, no stop reported");
        assert!(tracker.robot_stopped(true));
    }
}
