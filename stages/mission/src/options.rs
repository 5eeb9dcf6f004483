use apf::PlannerSettings;
use kinematics::Pose2;
use plant::{SimRobotConfig, SimSettings};
use scenario::Scenario;
use stages::OdometryConfig;
use stages::PlannerConfig;
use wheel_odometry::OdometrySettings;

/// The switches that make the paper's three experiments: the nodes' own settings (the same
/// structs the processes read from launch.toml), composed, plus the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionOptions {
    /// Robot time of one control cycle (the paper's 480 ms).
    pub cycle_s: f64,
    pub planner: PlannerSettings,
    pub odometry: OdometrySettings,
    /// The simulated robot (its pacing settings, `time_scale` and `lockstep`, do not apply
    /// in process: the closed loop runs as fast as it computes).
    pub sim: SimSettings,
}

impl MissionOptions {
    /// Experiment 2: everything the paper proposes.
    pub const EXPERIMENT_2: MissionOptions = MissionOptions {
        cycle_s: 0.480,
        planner: PlannerSettings::DEFAULT,
        odometry: OdometrySettings::DEFAULT,
        sim: SimSettings::DEFAULT,
    };

    /// Experiment 1: no vortex field.
    pub const EXPERIMENT_1: MissionOptions = MissionOptions {
        planner: PlannerSettings {
            vortex: false,
            ..PlannerSettings::DEFAULT
        },
        ..Self::EXPERIMENT_2
    };

    /// Experiment 3: no prediction and no lag compensation.
    pub const EXPERIMENT_3: MissionOptions = MissionOptions {
        odometry: OdometrySettings {
            predict: false,
            lag_compensation: false,
        },
        ..Self::EXPERIMENT_2
    };

    pub fn planner_config(&self, scenario: &Scenario) -> PlannerConfig {
        let base = PlannerConfig::from_scenario(scenario, self.planner.vortex, self.cycle_s);
        PlannerConfig {
            variant: self.planner.variant,
            route: self.planner.route,
            sensed: base.sensed.map(|_| self.planner.aggregation),
            ..base
        }
    }

    pub fn odometry_config(&self, scenario: &Scenario) -> OdometryConfig {
        OdometryConfig {
            geometry: scenario.robot.geometry(),
            start: scenario.start_pose(),
            lag_compensation: self.odometry.lag_compensation,
            predict: self.odometry.predict,
            bridge_gaps: true,
        }
    }

    pub fn sim_config(&self, scenario: &Scenario) -> SimRobotConfig {
        self.sim.config(scenario, self.cycle_s)
    }

    pub fn start(&self, scenario: &Scenario) -> Pose2 {
        scenario.start_pose()
    }
}
