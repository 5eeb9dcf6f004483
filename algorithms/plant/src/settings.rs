use crate::SimRobotConfig;
use scenario::Scenario;

/// The simulated robot's settings: the `[sim]` table of launch.toml, read by every process that
/// runs the model (sim-robot on iceoryx2, virtual-mcu behind a pseudo-terminal) and by the
/// in-process experiments.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Robot time per wall-clock time: 1 is real time, 20 runs a 480 ms cycle in 24 ms.
    pub time_scale: f64,
    /// Start the next cycle as soon as the setpoint for this one arrived (deterministic, as fast
    /// as the pipeline goes) instead of on the clock.
    pub lockstep: bool,
    /// Wheel-speed noise (standard deviation, rad/s).
    pub noise: f64,
    pub seed: u64,
    /// Extra cycles before a setpoint acts (1: the paper's loop, 0: an instant host).
    pub actuation_delay_cycles: u32,
    /// Cycles without a fresh setpoint before the watchdog stops the motors.
    pub watchdog_cycles: u32,
    /// Stop after this many cycles (profiling, soak).
    pub max_cycles: Option<u64>,
}

impl SimSettings {
    pub const DEFAULT: Self = Self {
        time_scale: 1.0,
        lockstep: false,
        noise: 0.0,
        seed: 1,
        actuation_delay_cycles: 1,
        watchdog_cycles: 2,
        max_cycles: None,
    };

    /// The first setting that cannot be used: its key and why (each bound named in the text).
    pub fn problem(&self) -> Option<(&'static str, String)> {
        if !(self.time_scale.is_finite() && self.time_scale > 0.0) {
            return Some((
                "time_scale",
                format!("is {}: it must be a positive number", self.time_scale),
            ));
        }
        // At most the fastest wheel a scenario allows: noise past it only makes NaN speeds.
        let max_noise = scenario::WHEEL_SPEED_MAX_RAD_S;
        if !(self.noise.is_finite() && (0.0..=max_noise).contains(&self.noise)) {
            return Some((
                "noise",
                format!(
                    "is {}: it must be 0 or more and at most {max_noise}",
                    self.noise
                ),
            ));
        }
        if self.actuation_delay_cycles > 1 {
            return Some((
                "actuation_delay_cycles",
                format!("is {}: 0 or 1", self.actuation_delay_cycles),
            ));
        }
        // 0 would trip the watchdog at every cycle start: the robot would never move.
        if self.watchdog_cycles == 0 {
            return Some((
                "watchdog_cycles",
                "is 0: at least 1 (cycles without a fresh setpoint before the motors stop)".into(),
            ));
        }
        // A time scale at which a cycle is shorter than a millisecond of wall time cannot be
        // paced by this machine's timers.
        if self.time_scale > MAX_TIME_SCALE {
            return Some((
                "time_scale",
                format!("is {}: at most {MAX_TIME_SCALE}", self.time_scale),
            ));
        }
        None
    }

    /// [`problem`](Self::problem) as an error naming the key.
    pub fn check(&self) -> Result<(), String> {
        match self.problem() {
            None => Ok(()),
            Some((key, why)) => Err(format!("sim `{key}` {why}")),
        }
    }

    /// The simulated robot these settings describe, for a scenario and a cycle.
    pub fn config(&self, scenario: &Scenario, cycle_s: f64) -> SimRobotConfig {
        SimRobotConfig {
            world: scenario.world(),
            ..SimRobotConfig::new(scenario.robot, scenario.start_pose(), cycle_s, self)
        }
    }

    /// Wall-clock nanoseconds of one cycle of robot time.
    pub fn wall_cycle_ns(&self, cycle_s: f64) -> u64 {
        (cycle_s / self.time_scale * 1e9) as u64
    }
}

impl Default for SimSettings {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// The fastest a simulated robot runs against wall time (a 480 ms cycle in 0.48 ms).
pub const MAX_TIME_SCALE: f64 = 1000.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_that_cannot_work_are_refused_with_the_bound_named() {
        let bad = |f: fn(&mut SimSettings)| {
            let mut s = SimSettings::DEFAULT;
            f(&mut s);
            s.problem().expect("refused")
        };
        assert_eq!(bad(|s| s.watchdog_cycles = 0).0, "watchdog_cycles");
        assert!(bad(|s| s.watchdog_cycles = 0).1.contains("at least 1"));
        assert_eq!(bad(|s| s.time_scale = 1e9).0, "time_scale");
        assert!(bad(|s| s.time_scale = 1e9).1.contains("at most 1000"));
        assert_eq!(bad(|s| s.time_scale = f64::NAN).0, "time_scale");
        assert_eq!(bad(|s| s.noise = 1e308).0, "noise");
        assert!(bad(|s| s.noise = 1e308).1.contains("at most 10000"));
        assert_eq!(bad(|s| s.noise = -0.1).0, "noise");
        assert!(SimSettings::DEFAULT.problem().is_none());
    }
}
