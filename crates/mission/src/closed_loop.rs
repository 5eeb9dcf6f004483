use crate::{EndReason, MissionOptions, Outcome, OutcomeTracker};
use kinematics::Pose2;
use odometry::OdometryStage;
use planner::PlannerStage;
use scenario::Scenario;
use shared_types::{PoseEstimate, SetpointSample, Telemetry};
use sim_robot::SimMicrocontroller;

/// One cycle of a closed-loop run, for pictures and analysis.
#[derive(Debug, Clone, Copy)]
pub struct CycleRecord {
    pub telemetry: Telemetry,
    pub pose: PoseEstimate,
    pub setpoint: SetpointSample,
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
    tracker: OutcomeTracker,
}

impl Simulation {
    pub fn new(scenario: &Scenario, options: &MissionOptions) -> Self {
        Self {
            mcu: SimMicrocontroller::new(options.sim_config(scenario)),
            odometry: OdometryStage::new(options.odometry_config(scenario)),
            planner: PlannerStage::new(options.planner_config(scenario), scenario),
            tracker: OutcomeTracker::new(scenario, options.cycle_s),
        }
    }

    /// One cycle: the robot drives, odometry integrates, the planner answers.
    pub fn step(&mut self) -> CycleRecord {
        let telemetry = self.mcu.run_cycle();
        self.tracker.on_telemetry(&telemetry);
        // The simulated link produces finite values, so the stages cannot refuse them; a refusal
        // would still be handled as on the real pipeline (the robot is stopped).
        let pose = self.odometry.step(&telemetry).unwrap_or_default();
        self.tracker.on_pose(&pose);
        let setpoint = match self.planner.step(&pose) {
            Ok(s) => s,
            Err(_) => self.planner.stop_sample(&pose),
        };
        self.tracker.on_setpoint(&setpoint);
        if self.mcu.receive(&setpoint).is_err() {
            self.mcu.stop();
        }
        CycleRecord {
            telemetry,
            pose,
            setpoint,
        }
    }

    pub fn tracker(&self) -> &OutcomeTracker {
        &self.tracker
    }
}

/// Runs a mission until the planner reaches a final state (goal, stall, timeout, fault), then a
/// few more cycles so the robot comes to rest before the outcome is taken.
pub fn simulate(scenario: &Scenario, options: &MissionOptions) -> (Outcome, Vec<CycleRecord>) {
    let mut sim = Simulation::new(scenario, options);
    let mut records = Vec::new();
    let limit = (scenario.limits.timeout_s / options.cycle_s).ceil() as usize + 10;
    while records.len() < limit && !sim.tracker.state().is_final() {
        records.push(sim.step());
    }
    let settle = options.actuation_delay_cycles as usize + 2;
    for _ in 0..settle {
        records.push(sim.step());
    }
    (sim.tracker.outcome(EndReason::Timeout), records)
}
