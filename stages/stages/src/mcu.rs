use kinematics::WheelSpeeds;
use plant::{SetpointLatch, SimRobot, SimRobotConfig};
use shared_types::{
    Header, SampleError, SetpointSample, Telemetry, WheelPair, NO_CLEARANCE_M, STATUS_COLLISION,
    STATUS_SIMULATED, STATUS_STOPPED, STATUS_WATCHDOG,
};

/// The simulated microcontroller as the host sees it: one call per cycle produces the cycle's
/// telemetry; setpoints and stops come in between. The same type drives the sim-robot process
/// and the in-process closed loop, so both behave alike.
#[derive(Debug, Clone)]
pub struct SimMicrocontroller {
    robot: SimRobot,
    latch: SetpointLatch,
    cycle: u64,
    rejected_setpoints: u64,
}

impl SimMicrocontroller {
    pub fn new(config: SimRobotConfig) -> Self {
        Self {
            latch: SetpointLatch::new(config.actuation_delay_cycles, config.watchdog_cycles),
            robot: SimRobot::new(config),
            cycle: 0,
            rejected_setpoints: 0,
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

    /// A setpoint from the host. One with non-finite speeds is refused and the wheels are
    /// commanded to zero instead.
    pub fn receive(&mut self, s: &SetpointSample) -> Result<(), SampleError> {
        match s.check() {
            Ok(()) => {
                self.latch.receive(s.wheels.into());
                Ok(())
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
