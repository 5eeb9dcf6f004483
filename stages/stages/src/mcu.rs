use kinematics::WheelSpeeds;
use link_protocol::{setpoint_age, setpoint_is_fresh};
use plant::{SetpointLatch, SimRobot, SimRobotConfig};
use shared_types::{
    Header, SampleError, SetpointSample, Telemetry, WheelPair, NO_CLEARANCE_M, STATUS_COLLISION,
    STATUS_SIMULATED, STATUS_STOPPED, STATUS_WATCHDOG,
};

/// What became of a setpoint the simulated microcontroller received.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// Taken: it acts from a following cycle start (after the actuation delay).
    Latched,
    /// Refused for its age, as the board refuses a Setpoint (docs/protocol.md section 8): it
    /// answers the telemetry of `answers_cycle`, `age_cycles` before the cycle it would start
    /// in, outside 1..=`link_protocol::MAX_SETPOINT_AGE_CYCLES`. Not latched: the watchdog
    /// counts the cycle as one without a setpoint.
    Aged { answers_cycle: u64, age_cycles: u32 },
}

/// The simulated microcontroller as the host sees it: one call per cycle produces the cycle's
/// telemetry; setpoints and stops come in between. The same type drives the sim-robot process
/// and the in-process closed loop, so both behave alike.
#[derive(Debug, Clone)]
pub struct SimMicrocontroller {
    robot: SimRobot,
    latch: SetpointLatch,
    cycle: u64,
    rejected_setpoints: u64,
    aged_setpoints: u64,
}

impl SimMicrocontroller {
    pub fn new(config: SimRobotConfig) -> Self {
        Self {
            latch: SetpointLatch::new(config.actuation_delay_cycles, config.watchdog_cycles),
            robot: SimRobot::new(config),
            cycle: 0,
            rejected_setpoints: 0,
            aged_setpoints: 0,
        }
    }

    pub fn robot(&self) -> &SimRobot {
        &self.robot
    }

    pub fn latch(&self) -> &SetpointLatch {
        &self.latch
    }

    pub fn rejected_setpoints(&self) -> u64 {
        self.rejected_setpoints
    }

    /// Setpoints refused for their age ([`Received::Aged`]).
    pub fn aged_setpoints(&self) -> u64 {
        self.aged_setpoints
    }

    /// Runs one cycle and returns its telemetry (header stamps and seq are the caller's).
    pub fn run_cycle(&mut self) -> Telemetry {
        let in_force = self.latch.begin_cycle();
        let result = self.robot.run_cycle(in_force);
        let config = self.robot.config();
        let mut t = Telemetry {
            header: Header {
                cycle: self.cycle,
                ..Default::default()
            },
            n_periods: result.n_periods as u32,
            status: STATUS_SIMULATED,
            pi_period_s: config.robot.pi_period_s(config.cycle_s),
            lag_s: config.robot.lag_s(config.cycle_s),
            setpoint_in_force: in_force.into(),
            setpoint_next: self.latch.next().into(),
            true_pose: result.true_pose.into(),
            true_min_clearance_m: if result.min_clearance_m.is_finite() {
                result.min_clearance_m
            } else {
                NO_CLEARANCE_M
            },
            // The encoder model's counters, as the microcontroller sends them: the low 32 bits,
            // wrapping; its cycle counter likewise (docs/protocol.md section 5.5).
            count_right: self.robot.period_end_counts().0 as i32,
            count_left: self.robot.period_end_counts().1 as i32,
            mcu_cycle: self.cycle as u32,
            counts_per_wheel_rev: config.robot.motor.counts_per_wheel_rev(),
            ..Default::default()
        };
        for (dst, src) in t
            .measured
            .iter_mut()
            .zip(&result.measured[..result.n_periods])
        {
            *dst = WheelPair::from(*src);
        }
        if self.latch.watchdog_tripped() {
            t.status |= STATUS_WATCHDOG;
        }
        if self.latch.stopped() {
            t.status |= STATUS_STOPPED;
        }
        if result.collision.is_some() {
            // From the cycle of the collision on: the robot is held where it touched.
            t.status |= STATUS_COLLISION;
        }
        self.cycle += 1;
        t
    }

    /// The cycle the next [`run_cycle`](Self::run_cycle) runs (0 first).
    pub fn cycle(&self) -> u64 {
        self.cycle
    }

    /// One cycle's worth of robot time in which the firmware runs no cycle (its loop hung, or
    /// it is rebooting): the wheels are driven at `setpoints` (a hung loop's motors hold
    /// their last command), nothing is latched or reported, the watchdog does not run.
    /// `counted`: the cycle counter counts the slot as a cycle. Returns the true pose after it.
    pub fn run_silent_slot(&mut self, setpoints: WheelSpeeds, counted: bool) -> kinematics::Pose2 {
        let result = self.robot.run_cycle(setpoints);
        if counted {
            self.cycle += 1;
        }
        result.true_pose
    }

    /// A setpoint from the host, computed from the telemetry of its `header.cycle`. The board's
    /// age rule first (docs/protocol.md section 8, in the board's wrapping u32 cycle numbers):
    /// the next cycle to start must be 1 to `MAX_SETPOINT_AGE_CYCLES` cycles after the one it
    /// answers, else it is refused and counted ([`Received::Aged`]). One with non-finite
    /// speeds is refused and the wheels are commanded to zero instead.
    pub fn receive(&mut self, s: &SetpointSample) -> Result<Received, SampleError> {
        let (next, answers) = (self.cycle as u32, s.header.cycle as u32);
        if !setpoint_is_fresh(next, answers) {
            self.aged_setpoints += 1;
            return Ok(Received::Aged {
                answers_cycle: s.header.cycle,
                age_cycles: setpoint_age(next, answers),
            });
        }
        match s.check() {
            Ok(()) => {
                self.latch.receive(s.wheels.into());
                Ok(Received::Latched)
            }
            Err(e) => {
                self.rejected_setpoints += 1;
                self.latch.receive(WheelSpeeds::ZERO);
                Err(e)
            }
        }
    }

    /// A Stop frame from the host (docs/protocol.md section 8): the wheels are commanded to
    /// zero at once and any pending setpoint is discarded; the next setpoint resumes motion at
    /// a following cycle start. Telemetry reports `STATUS_STOPPED` meanwhile.
    pub fn receive_stop(&mut self) {
        self.latch.stop_until_setpoint();
    }

    /// The final stop at the end of a run: zero at once, setpoints ignored from then on.
    pub fn shutdown(&mut self) {
        self.latch.shutdown();
    }

    /// Final, the same as [`shutdown`](Self::shutdown) (the sim-robot process's stop on a Stop
    /// command and at exit). A Stop *frame* on the serial link is
    /// [`receive_stop`](Self::receive_stop).
    pub fn stop(&mut self) {
        self.shutdown();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kinematics::Pose2;
    use shared_types::STATUS_WATCHDOG;

    fn mcu() -> SimMicrocontroller {
        SimMicrocontroller::new(SimRobotConfig::paper(Pose2::new(0.0, 0.0, 0.0)))
    }

    /// A setpoint of 3 rad/s on both wheels, computed from the telemetry of `cycle`.
    fn answering(cycle: u64) -> SetpointSample {
        let mut s = SetpointSample::default();
        s.header.cycle = cycle;
        s.wheels = WheelPair {
            right_rad_s: 3.0,
            left_rad_s: 3.0,
        };
        s
    }

    #[test]
    fn a_setpoint_one_or_two_cycles_old_is_latched() {
        let mut m = mcu();
        let t = m.run_cycle();
        assert_eq!(m.receive(&answering(t.header.cycle)), Ok(Received::Latched));
        m.run_cycle();
        // Answering cycle 0 at the start of cycle 2: two cycles old, still fresh.
        assert_eq!(m.receive(&answering(0)), Ok(Received::Latched));
        assert_eq!(m.aged_setpoints(), 0);
        assert_eq!(m.latch().next(), WheelSpeeds::new(3.0, 3.0));
    }

    /// The board's rule (docs/protocol.md section 8) on the simulated link: a setpoint more
    /// than `MAX_SETPOINT_AGE_CYCLES` old, or answering a cycle not yet run, is refused and
    /// counted, and the watchdog stops the wheels as if no setpoint had come.
    #[test]
    fn a_setpoint_older_than_the_age_limit_is_refused_and_the_watchdog_stops_the_wheels() {
        let mut m = mcu();
        let mut last = m.run_cycle();
        for _ in 0..6 {
            assert_eq!(
                m.receive(&answering(last.header.cycle)),
                Ok(Received::Latched)
            );
            last = m.run_cycle();
        }
        let moving = last.measured[last.n_periods as usize - 1];
        assert!(moving.right_rad_s > 2.0, "driving: {moving:?}");
        // From here on every setpoint answers a telemetry three cycles before the next cycle.
        for k in 0..4u32 {
            let answers = m.cycle() - 3;
            assert_eq!(
                m.receive(&answering(answers)),
                Ok(Received::Aged {
                    answers_cycle: answers,
                    age_cycles: 3
                }),
                "aged setpoint {k}"
            );
            last = m.run_cycle();
        }
        assert_eq!(m.aged_setpoints(), 4);
        assert_eq!(m.rejected_setpoints(), 0);
        assert_ne!(last.status & STATUS_WATCHDOG, 0, "{last:?}");
        assert_eq!(WheelSpeeds::from(last.setpoint_in_force), WheelSpeeds::ZERO);
        // Answers to the cycle about to run, or to a later one, are refused too.
        for ahead in [0, 1, 1000] {
            let answers = m.cycle() + ahead;
            assert!(
                matches!(m.receive(&answering(answers)), Ok(Received::Aged { .. })),
                "answering cycle {answers} before cycle {}",
                m.cycle()
            );
        }
        // A fresh one resumes.
        assert_eq!(m.receive(&answering(m.cycle() - 1)), Ok(Received::Latched));
        let t = m.run_cycle();
        assert_eq!(t.status & STATUS_WATCHDOG, 0, "{t:?}");
    }
}
