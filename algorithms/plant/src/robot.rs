use crate::MAX_PI_PERIODS;
use crate::{Encoder, GaussianNoise, Motor, PiController, SimRobotConfig};
use kinematics::{body_velocity_from_wheels, Pose2, RobotGeometry, WheelSpeeds};
use world::Point2;

/// One wheel: its PI loop, motor and encoder.
#[derive(Debug, Clone)]
struct Wheel {
    pi: PiController,
    motor: Motor,
    encoder: Encoder,
    pwm: f64,
    last_measured_rad_s: f64,
    noise: GaussianNoise,
}

impl Wheel {
    fn pi_tick(&mut self, setpoint_rad_s: f64, dt_s: f64) {
        self.pwm = self
            .pi
            .update(setpoint_rad_s, self.last_measured_rad_s, dt_s);
    }

    /// The wheel is blocked: it does not turn, and its encoder sees nothing.
    fn hold(&mut self) {
        self.motor.block();
    }

    /// Advances the motor by `dt_s`; returns the wheel's true speed.
    fn advance(&mut self, dt_s: f64) -> f64 {
        let speed = self.motor.step(self.pwm, dt_s);
        // Noise models uneven ground and slip: it moves the wheel, so encoders see it too.
        let speed = if speed != 0.0 {
            speed + self.noise.sample()
        } else {
            0.0
        };
        self.encoder.advance(speed * dt_s);
        speed
    }
}

/// What one cycle of the simulated microcontroller produced.
#[derive(Debug, Clone, Copy)]
pub struct CycleResult {
    pub n_periods: usize,
    pub measured: [WheelSpeeds; MAX_PI_PERIODS],
    pub true_pose: Pose2,
    pub saturated: bool,
    /// The smallest distance from the robot's centre to the world's nearest surface over the
    /// path it drove in this cycle (the first cycle includes the start), every integration
    /// step's segment measured exactly; +infinity for an empty world.
    pub min_clearance_m: f64,
    /// The robot's collision, if it has collided (in this cycle or before).
    pub collision: Option<Collision>,
}

/// Where the true robot touched an obstacle: the first point of its path at which its body (a
/// disc of the body radius) touched the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// The true pose at first contact (where the robot then stays).
    pub pose: Pose2,
    /// The signed distance from the robot's centre to the nearest obstacle then: the body
    /// radius, to rounding (the body touches, it does not overlap).
    pub distance_m: f64,
    /// Robot time since the start of the run, at contact within the integration step.
    pub time_s: f64,
}

/// The simulated robot: two wheels, and the true pose integrated with a fine step.
#[derive(Debug, Clone)]
pub struct SimRobot {
    config: SimRobotConfig,
    geometry: RobotGeometry,
    right: Wheel,
    left: Wheel,
    pose: Pose2,
    /// Cumulative encoder counts (right, left) read at the end of the last PI period.
    period_end_counts: (i64, i64),
    /// Robot time integrated so far.
    time_s: f64,
    /// Set once the robot touches an obstacle; from then on its wheels are blocked.
    collision: Option<Collision>,
    /// The smallest distance from the robot's centre to the world over the path driven in the
    /// current cycle (every step's segment, not only its end points).
    cycle_clearance_m: f64,
}

impl SimRobot {
    pub fn new(config: SimRobotConfig) -> Self {
        let r = &config.robot;
        let m = r.motor;
        let wheel = |gains, seed| Wheel {
            pi: PiController::new(gains, m.pwm_max),
            motor: Motor::new(m),
            encoder: Encoder::new(m.encoder_counts_per_rev, m.gear_ratio),
            pwm: 0.0,
            last_measured_rad_s: 0.0,
            noise: GaussianNoise::new(seed, config.noise_std_rad_s),
        };
        Self {
            geometry: r.geometry(),
            right: wheel(r.pi_right, config.seed),
            left: wheel(r.pi_left, config.seed ^ 0x5DEE_CE66_D1CE_F00D),
            pose: config.start,
            period_end_counts: (0, 0),
            time_s: 0.0,
            collision: None,
            cycle_clearance_m: config
                .world
                .signed_distance_m(Point2::new(config.start.x_m, config.start.y_m)),
            config,
        }
    }

    /// The robot's collision, once it has touched an obstacle of `config.world`.
    pub fn collision(&self) -> Option<Collision> {
        self.collision
    }

    pub fn true_pose(&self) -> Pose2 {
        self.pose
    }

    pub fn config(&self) -> &SimRobotConfig {
        &self.config
    }

    /// Cumulative encoder counts (right, left) since construction, as read at the end of the
    /// last PI period of the latest cycle (docs/protocol.md section 5.5; 0 before any period).
    pub fn period_end_counts(&self) -> (i64, i64) {
        self.period_end_counts
    }

    /// Integrates the true pose for `dt_s` with the wheels' current PWM (midpoint rule), then
    /// checks the body's sweep over the step against the world: the disc of the body radius
    /// moving along the step's segment, tested exactly (a ray cast against every shape grown
    /// by the radius), so a collision is found at its first contact however long the step and
    /// however thin the obstacle. The robot is put back to the point of contact, at the time
    /// of contact within the step. A collided robot is held where it touched: its wheels are
    /// blocked (no motion, no encoder counts) for the rest of the run, whatever the PWM; the
    /// PI loops keep running against the stalled wheels, as a real firmware's would.
    fn advance(&mut self, dt_s: f64) {
        if self.collision.is_some() {
            self.time_s += dt_s;
            self.right.hold();
            self.left.hold();
            return;
        }
        let wheels = WheelSpeeds::new(self.right.advance(dt_s), self.left.advance(dt_s));
        let v = body_velocity_from_wheels(&self.geometry, wheels);
        let mid = self.pose.theta_rad + 0.5 * v.angular_rad_s * dt_s;
        let from = self.pose;
        let mut to = from;
        to.x_m += v.linear_m_s * dt_s * mid.cos();
        to.y_m += v.linear_m_s * dt_s * mid.sin();
        to.theta_rad = from.theta_rad + v.angular_rad_s * dt_s;
        let fraction = self.first_contact_fraction(from, to);
        let f = fraction.unwrap_or(1.0);
        self.pose = match fraction {
            None => Pose2::new(to.x_m, to.y_m, kinematics::wrap_angle_rad(to.theta_rad)),
            Some(f) => Pose2::new(
                from.x_m + f * (to.x_m - from.x_m),
                from.y_m + f * (to.y_m - from.y_m),
                kinematics::wrap_angle_rad(from.theta_rad + f * (to.theta_rad - from.theta_rad)),
            ),
        };
        self.time_s += f * dt_s;
        self.observe_path(from);
        if fraction.is_some() {
            self.collision = Some(Collision {
                pose: self.pose,
                distance_m: self
                    .config
                    .world
                    .signed_distance_m(Point2::new(self.pose.x_m, self.pose.y_m)),
                time_s: self.time_s,
            });
            self.right.hold();
            self.left.hold();
            // The rest of the step passes with the robot held.
            self.time_s += (1.0 - f) * dt_s;
        }
    }

    /// Takes the step just driven, from `from` to the current pose, into the cycle's clearance.
    fn observe_path(&mut self, from: Pose2) {
        let d = self.config.world.segment_signed_distance_m(
            Point2::new(from.x_m, from.y_m),
            Point2::new(self.pose.x_m, self.pose.y_m),
        );
        self.cycle_clearance_m = self.cycle_clearance_m.min(d);
    }

    /// The fraction of the step `from`-`to` after which the body first touches the world, if
    /// it does within the step.
    fn first_contact_fraction(&self, from: Pose2, to: Pose2) -> Option<f64> {
        let world = &self.config.world;
        if world.is_empty() {
            return None;
        }
        let (a, b) = (Point2::new(from.x_m, from.y_m), Point2::new(to.x_m, to.y_m));
        let t_m = world.first_contact_m(a, b, self.config.robot.body_radius_m)?;
        let len_m = a.distance_m(b);
        Some(if len_m > 0.0 {
            (t_m / len_m).clamp(0.0, 1.0)
        } else {
            0.0
        })
    }

    fn advance_for(&mut self, duration_s: f64) {
        if duration_s <= 0.0 {
            return;
        }
        let steps = (duration_s / self.config.fine_dt_s).ceil().max(1.0) as usize;
        let dt = duration_s / steps as f64;
        for _ in 0..steps {
            self.advance(dt);
        }
    }

    /// One control cycle as the firmware runs it (Section 5.1, Fig. 3): n PI periods, each
    /// measuring the wheel speeds and updating the PWM, then the lag (serial and host time)
    /// during which the motors keep their last PWM and nothing is measured.
    pub fn run_cycle(&mut self, setpoints: WheelSpeeds) -> CycleResult {
        let r = &self.config.robot;
        let n = (r.pi_periods_per_cycle as usize).min(MAX_PI_PERIODS);
        let t_pi = r.pi_period_s(self.config.cycle_s);
        let lag = r.lag_s(self.config.cycle_s);
        let mut measured = [WheelSpeeds::ZERO; MAX_PI_PERIODS];
        let mut saturated = false;
        for m in measured.iter_mut().take(n) {
            self.right.pi_tick(setpoints.right_rad_s, t_pi);
            self.left.pi_tick(setpoints.left_rad_s, t_pi);
            saturated |= self.right.pi.saturated() || self.left.pi.saturated();
            self.advance_for(t_pi);
            self.right.last_measured_rad_s = self.right.encoder.read_speed_rad_s(t_pi);
            self.left.last_measured_rad_s = self.left.encoder.read_speed_rad_s(t_pi);
            self.period_end_counts = (self.right.encoder.counts(), self.left.encoder.counts());
            *m = WheelSpeeds::new(
                self.right.last_measured_rad_s,
                self.left.last_measured_rad_s,
            );
        }
        self.advance_for(lag);
        if n == 0 {
            // No period: the counts as the telemetry is built.
            self.period_end_counts = (self.right.encoder.counts(), self.left.encoder.counts());
        }
        self.right.encoder.discard();
        self.left.encoder.discard();
        let min_clearance_m = self.cycle_clearance_m;
        // The next cycle's path starts where this one ended.
        self.cycle_clearance_m = self
            .config
            .world
            .signed_distance_m(Point2::new(self.pose.x_m, self.pose.y_m));
        CycleResult {
            n_periods: n,
            measured,
            true_pose: self.pose,
            saturated,
            min_clearance_m,
            collision: self.collision,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use scenario::RobotParams;

    fn robot() -> SimRobot {
        SimRobot::new(SimRobotConfig::paper(Pose2::default()))
    }

    #[test]
    fn pi_loop_tracks_a_setpoint_with_the_papers_gains() {
        let mut r = robot();
        let mut last = None;
        for _ in 0..6 {
            last = Some(r.run_cycle(WheelSpeeds::new(5.0, 5.0)));
        }
        let c = last.expect("ran");
        let res = Encoder::new(12, 48.0).resolution_rad_s(0.033);
        for m in &c.measured[..c.n_periods] {
            assert!((m.right_rad_s - 5.0).abs() <= 2.0 * res, "{m:?}");
            assert!((m.left_rad_s - 5.0).abs() <= 2.0 * res, "{m:?}");
        }
    }

    #[test]
    fn straight_line_distance_matches_the_wheel_speed() {
        let mut r = robot();
        for _ in 0..10 {
            r.run_cycle(WheelSpeeds::new(5.0, 5.0));
        }
        let p = r.true_pose();
        // 10 cycles of 0.48 s at up to 5 rad/s: at most 0.034 * 5 * 4.8 = 0.816 m, a little
        // less for the start-up transient.
        assert!(p.x_m > 0.7 && p.x_m < 0.816, "{p:?}");
        // The two wheels have different PI gains (Table 1), so their transients differ and the
        // robot starts with a small turn.
        assert!(p.y_m.abs() < 0.05 && p.theta_rad.abs() < 0.05, "{p:?}");
    }

    /// Driving straight at a wall: the collision is found where the body first touches the
    /// wall's face (not one step later, inside it), and the robot stays there with its wheels
    /// blocked.
    #[test]
    fn a_robot_driving_into_a_wall_stops_where_it_touches() {
        let mut config = SimRobotConfig::paper(Pose2::default());
        config.world.walls.push(world::Wall::new(
            Point2::new(0.5, -1.0),
            Point2::new(0.5, 1.0),
            0.04,
        ));
        let face_x = 0.5 - 0.02 - config.robot.body_radius_m;
        let mut r = SimRobot::new(config);
        let mut hit = None;
        for cycle in 0..10 {
            let c = r.run_cycle(WheelSpeeds::new(8.0, 8.0));
            if c.collision.is_some() && hit.is_none() {
                hit = Some((cycle, c));
            }
        }
        let (cycle, c) = hit.expect("collided");
        let k = c.collision.expect("collision");
        assert!(cycle >= 1, "not at once: cycle {cycle}");
        // At the touching point: the body touches the face, it does not overlap it.
        assert!((k.pose.x_m - face_x).abs() < 1e-9, "{k:?}");
        assert!((k.distance_m - 0.1).abs() < 1e-9, "{k:?}");
        assert!(k.time_s > 0.0 && k.time_s < 10.0 * 0.48);
        // Held there: the true pose no longer moves, the encoders read zero.
        assert_eq!(r.true_pose(), k.pose);
        let later = r.run_cycle(WheelSpeeds::new(8.0, 8.0));
        assert_eq!(later.true_pose, k.pose);
        assert!(later.measured[..later.n_periods]
            .iter()
            .all(|m| *m == WheelSpeeds::ZERO));
        assert_eq!(later.collision, Some(k));
    }

    /// A robot of `wheel_radius_m` wheels and `body_radius_m` body driving at 8 rad/s
    /// straight at a wall of `thickness_m` across its way at x = 2; the collision it reports.
    fn drive_at_thin_wall(wheel_radius_m: f64, body_radius_m: f64, thickness_m: f64) -> Collision {
        let mut config = SimRobotConfig::paper(Pose2::default());
        config.robot.wheel_radius_m = wheel_radius_m;
        config.robot.body_radius_m = body_radius_m;
        // Equal wheels drive straight, so the face is met square.
        config.robot.pi_left = config.robot.pi_right;
        config.world.walls.push(world::Wall::new(
            Point2::new(2.0, -1.0e3),
            Point2::new(2.0, 1.0e3),
            thickness_m,
        ));
        let mut r = SimRobot::new(config);
        for _ in 0..20 {
            if let Some(k) = r.run_cycle(WheelSpeeds::new(8.0, 8.0)).collision {
                return k;
            }
        }
        panic!(
            "no collision: wheels {wheel_radius_m} m, body {body_radius_m} m, wall \
             {thickness_m} m; the robot is at {:?}",
            r.true_pose()
        );
    }

    /// The body's sweep over each step is checked, not its end point: a step of several
    /// centimetres (wheels of metres, a body of millimetres) cannot jump a wall thinner than
    /// the step, and the robot stops at first contact with at most 1 mm of penetration.
    #[test]
    fn a_wall_thinner_than_one_step_is_hit_at_its_face_at_any_speed() {
        for (wheel_radius_m, body_radius_m, thickness_m) in [
            (0.034, 0.10, 0.05),
            (2.0, 0.005, 0.005),
            (5.0, 0.001, 0.0),
            (10.0, 0.002, 0.001),
        ] {
            let k = drive_at_thin_wall(wheel_radius_m, body_radius_m, thickness_m);
            let face_x = 2.0 - 0.5 * thickness_m - body_radius_m;
            assert!(
                k.pose.x_m <= face_x + 1e-3 && k.pose.x_m > face_x - 1e-3,
                "wheels {wheel_radius_m} m: contact at {:?}, the face is at x = {face_x}",
                k.pose
            );
            assert!(
                k.distance_m > body_radius_m - 1e-3,
                "penetration {} m",
                body_radius_m - k.distance_m
            );
        }
    }

    /// The cycle's clearance is the minimum over the path it drove, not at its end: passing a
    /// post within a cycle reports the closest approach.
    #[test]
    fn the_cycle_clearance_is_the_closest_approach_along_the_path() {
        let mut config = SimRobotConfig::paper(Pose2::default());
        config.robot.pi_left = config.robot.pi_right;
        // A post 0.3 m beside the straight path, level with x = 0.3.
        config
            .world
            .circles
            .push(world::Circle::new(Point2::new(0.3, 0.3), 0.0));
        let mut r = SimRobot::new(config);
        let mut path: f64 = f64::INFINITY;
        let mut ends: f64 = f64::INFINITY;
        for _ in 0..10 {
            let c = r.run_cycle(WheelSpeeds::new(5.0, 5.0));
            let end = (c.true_pose.x_m - 0.3).hypot(c.true_pose.y_m - 0.3);
            assert!(c.min_clearance_m <= end, "{} > {end}", c.min_clearance_m);
            path = path.min(c.min_clearance_m);
            ends = ends.min(end);
        }
        assert!(r.true_pose().x_m > 0.6 && r.true_pose().y_m.abs() < 1e-9);
        assert!(
            (path - 0.3).abs() < 1e-9,
            "path {path} m, cycle ends {ends} m"
        );
        assert!(ends > 0.3 + 1e-6, "cycle ends {ends} m");
    }

    #[test]
    fn no_world_no_collision() {
        let mut r = robot();
        for _ in 0..10 {
            assert!(r.run_cycle(WheelSpeeds::new(8.0, 8.0)).collision.is_none());
        }
        assert!(r.collision().is_none());
    }

    #[test]
    fn small_setpoints_fight_the_dead_zone_before_moving() {
        let mut r = robot();
        let c = r.run_cycle(WheelSpeeds::new(0.3, 0.3));
        // The integrator has to wind up past the 40 PWM dead zone: the first period is still.
        assert_eq!(c.measured[0], WheelSpeeds::ZERO);
        let _ = RobotParams::default();
    }
}
