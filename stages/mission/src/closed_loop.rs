use crate::{EndReason, MissionOptions, Outcome, OutcomeTracker};
use kinematics::Pose2;
use scenario::{Perception, Scenario};
use shared_types::{
    GoalSample, GoalStatusSample, PoseEstimate, ScanSample, SetpointSample, Telemetry,
};
use stages::OdometryStage;
use stages::PlannerStage;
use stages::SensorStage;
use stages::{SimMicrocontroller, Stage, StepOutcome};

/// One cycle of a closed-loop run, for pictures and analysis.
#[derive(Debug, Clone, Copy)]
pub struct CycleRecord {
    pub telemetry: Telemetry,
    /// None when odometry refused the telemetry (as in the pipeline, nothing was published).
    pub pose: Option<PoseEstimate>,
    /// None when the planner had no pose to answer.
    pub setpoint: Option<SetpointSample>,
    /// The range sensor's scan of the cycle (with `perception = "sensed"`; None otherwise).
    pub scan: Option<ScanSample>,
}

impl CycleRecord {
    pub fn true_pose(&self) -> Pose2 {
        self.telemetry.true_pose.into()
    }
}

/// Planner, odometry and simulated microcontroller wired together in one process, in lockstep.
pub struct Simulation {
    mcu: SimMicrocontroller,
    odometry: OdometryStage,
    planner: PlannerStage,
    /// The simulated range sensor, with `perception = "sensed"`.
    sensor: Option<SensorStage>,
    tracker: OutcomeTracker,
    /// The planner's goal statuses not yet taken ([`Self::take_goal_status`]).
    goal_status: Vec<GoalStatusSample>,
}

/// What a stage step hands on, exactly as the runtime's runner does across processes: the
/// output, or the fallback (an explicit stop) of a refused input, or nothing.
fn handed_on<O>(outcome: StepOutcome<O>) -> Option<O> {
    match outcome {
        StepOutcome::Publish(o) => Some(o),
        StepOutcome::Refused { fallback, .. } => fallback,
    }
}

/// The host's outcome tracker for `options`' planner (a route planner's progress is along its
/// route: [`OutcomeTracker::with_route_progress`]).
pub fn tracker_for(scenario: &Scenario, options: &MissionOptions) -> OutcomeTracker {
    let tracker = OutcomeTracker::new(scenario, options.cycle_s);
    if options.planner.variant == apf::PlannerVariant::Route {
        tracker.with_route_progress()
    } else {
        tracker
    }
}

impl Simulation {
    pub fn new(scenario: &Scenario, options: &MissionOptions) -> Self {
        Self {
            mcu: SimMicrocontroller::new(options.sim_config(scenario)),
            odometry: OdometryStage::new(options.odometry_config(scenario)),
            planner: PlannerStage::new(options.planner_config(scenario), scenario),
            sensor: (scenario.perception == Perception::Sensed)
                .then(|| SensorStage::new(scenario.sensor, scenario.world())),
            tracker: tracker_for(scenario, options),
            goal_status: Vec::new(),
        }
    }

    /// The planner's new goal statuses go to the host's verdict, as the launcher takes them
    /// from `goal_status`, and are kept for [`Self::take_goal_status`].
    fn pass_goal_status(&mut self) {
        let (tracker, kept) = (&mut self.tracker, &mut self.goal_status);
        self.planner.take_goal_changes(|c| {
            tracker.on_planner_status(c);
            kept.push(*c);
        });
    }

    /// One cycle: the robot drives, odometry integrates, the planner answers.
    pub fn step(&mut self) -> CycleRecord {
        self.step_with(|_| {})
    }

    /// One cycle whose telemetry passes through `link` on its way to odometry, as a faulty
    /// serial link would alter it (tests inject corrupt values this way).
    pub fn step_with(&mut self, link: impl FnOnce(&mut Telemetry)) -> CycleRecord {
        let mut telemetry = self.mcu.run_cycle();
        self.tracker.on_telemetry(&telemetry);
        // The scan is taken at the cycle's sample time from the true pose, before the link can
        // alter the telemetry (the sensor is not behind the robot's link).
        let scan = self
            .sensor
            .as_mut()
            .and_then(|s| handed_on(Stage::step(s, &telemetry)));
        link(&mut telemetry);
        // A refused telemetry yields no pose and so no setpoint this cycle: the simulated
        // microcontroller's watchdog stops the robot if that goes on, as it does in the pipeline.
        let pose = handed_on(Stage::step(&mut self.odometry, &telemetry));
        if let Some(p) = &pose {
            self.tracker.on_pose(p);
        }
        let setpoint = pose.and_then(|p| match &scan {
            Some(scan) => handed_on(self.planner.step_sensed_outcome(&p, scan)),
            None => handed_on(Stage::step(&mut self.planner, &p)),
        });
        self.pass_goal_status();
        if let Some(s) = &setpoint {
            self.tracker.on_setpoint(s);
            if self.mcu.receive(s).is_err() {
                self.mcu.stop();
            }
        }
        CycleRecord {
            telemetry,
            pose,
            setpoint,
            scan,
        }
    }

    /// One cycle whose telemetry is lost on the way (a dropped or corrupted frame): the robot
    /// drives, the outcome tracker sees the true pose, odometry and the planner see nothing, so
    /// no setpoint answers it.
    pub fn step_lost(&mut self) -> Telemetry {
        let telemetry = self.mcu.run_cycle();
        self.tracker.on_telemetry(&telemetry);
        telemetry
    }

    pub fn tracker(&self) -> &OutcomeTracker {
        &self.tracker
    }

    /// A goal asked for at run time, taken before the next cycle by the planner and by the
    /// host's verdict, as the pipeline's planner and launcher take one from service `goal`.
    pub fn request_goal(&mut self, goal: &GoalSample) {
        self.planner.request_goal(goal);
        self.pass_goal_status();
    }

    /// The planner's goal status changes since the last call (what it publishes on
    /// `goal_status`).
    pub fn take_goal_status(&mut self, mut f: impl FnMut(&GoalStatusSample)) {
        self.goal_status.drain(..).for_each(|c| f(&c));
    }
}

/// The most cycles a mission of `scenario` can run: each goal's timeout, and a margin.
pub fn cycle_limit(scenario: &Scenario, cycle_s: f64) -> usize {
    (scenario.limits.timeout_s / cycle_s).ceil() as usize * scenario.goals().len() + 10
}

/// Runs a mission until the planner reaches a final state (goal, stall, timeout, fault) or the
/// robot collides, then a few more cycles so the robot comes to rest before the outcome is
/// taken.
pub fn simulate(scenario: &Scenario, options: &MissionOptions) -> (Outcome, Vec<CycleRecord>) {
    let mut sim = Simulation::new(scenario, options);
    let mut records = Vec::new();
    let limit = cycle_limit(scenario, options.cycle_s);
    while records.len() < limit && !sim.tracker.ended() {
        records.push(sim.step());
    }
    let settle = options.sim.actuation_delay_cycles as usize + 2;
    for _ in 0..settle {
        records.push(sim.step());
    }
    (sim.tracker.outcome(EndReason::Timeout), records)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::STATUS_WATCHDOG;
    use stages::OdometryConfig;

    /// Experiment 2 with the telemetry of cycles `lost` lost on the way, odometry bridging the
    /// gap or not; run as [`simulate`] does.
    fn experiment_2_losing(lost: std::ops::Range<usize>, bridge_gaps: bool) -> Outcome {
        let scenario = Scenario::paper();
        let options = MissionOptions::EXPERIMENT_2;
        let mut sim = Simulation::new(&scenario, &options);
        sim.odometry = OdometryStage::new(OdometryConfig {
            bridge_gaps,
            ..options.odometry_config(&scenario)
        });
        let limit = (scenario.limits.timeout_s / options.cycle_s).ceil() as usize + 10;
        let mut cycle = 0;
        while cycle < limit && !sim.tracker.state().is_final() {
            if lost.contains(&cycle) {
                sim.step_lost();
            } else {
                sim.step();
            }
            cycle += 1;
        }
        for _ in 0..options.sim.actuation_delay_cycles + 2 {
            sim.step();
        }
        sim.tracker.outcome(EndReason::Timeout)
    }

    /// In process: losing 1, 3 or 10 consecutive telemetry frames 40
    /// cycles into the mission (of 60) ends with a true final error within 2 cm of the
    /// fault-free run's, because odometry bridges the gap from the encoder counts; without the
    /// bridging the errors grow. (Earlier losses change the path after them, and with it
    /// odometry's own drift: see `processes/serial-io/tests/link.rs`.)
    #[test]
    fn lost_telemetry_frames_cost_no_accuracy() {
        let clean = experiment_2_losing(0..0, true);
        assert!(clean.reached, "{clean:?}");
        let mut unbridged_worst: f64 = 0.0;
        for k in [1, 3, 10] {
            let lost = 40..40 + k;
            let o = experiment_2_losing(lost.clone(), true);
            let off = experiment_2_losing(lost, false);
            eprintln!(
                "{k} lost: true final error {:.4} m bridged, {:.4} m unbridged (fault-free {:.4} m)",
                o.goal_error_m, off.goal_error_m, clean.goal_error_m
            );
            assert!(o.reached, "{k} lost: {o:?}");
            assert!(
                (o.goal_error_m - clean.goal_error_m).abs() < 0.02,
                "{k} lost: {} m vs {} m fault-free",
                o.goal_error_m,
                clean.goal_error_m
            );
            unbridged_worst = unbridged_worst.max((off.goal_error_m - clean.goal_error_m).abs());
        }
        assert!(
            unbridged_worst > 0.02,
            "without bridging the test must fail: worst {unbridged_worst} m"
        );
    }

    /// Telemetry that odometry refuses (a NaN wheel speed) must stop the robot, as the pipeline
    /// does: no pose and no setpoint are handed on, and the watchdog zeroes the wheels. Before
    /// this was fixed the planner was handed a default pose at (0, 0) and kept the robot driving.
    #[test]
    fn refused_telemetry_stops_the_robot() {
        let scenario = Scenario::paper();
        let options = MissionOptions::EXPERIMENT_2;
        let mut sim = Simulation::new(&scenario, &options);
        for _ in 0..10 {
            let r = sim.step();
            assert!(r.setpoint.is_some());
        }
        let moving = sim.step().telemetry.measured[0];
        assert!(
            moving.left_rad_s.abs() > 0.5,
            "the robot drives before the fault: {moving:?}"
        );
        let bad_cycles =
            options.sim.watchdog_cycles as usize + options.sim.actuation_delay_cycles as usize + 3;
        let mut last = None;
        for _ in 0..bad_cycles {
            let r = sim.step_with(|t| t.measured[0].left_rad_s = f64::NAN);
            assert!(r.pose.is_none(), "a refused telemetry yields no pose");
            assert!(r.setpoint.is_none(), "and so no setpoint: {:?}", r.setpoint);
            last = Some(r.telemetry);
        }
        let t = last.expect("cycles ran");
        assert_ne!(t.status & STATUS_WATCHDOG, 0, "the watchdog tripped: {t:?}");
        let n = t.n_periods as usize;
        let speed = t.measured[n - 1];
        assert!(
            speed.left_rad_s.abs() < 1e-9 && speed.right_rad_s.abs() < 1e-9,
            "the wheels stopped: {speed:?}"
        );
    }
}
