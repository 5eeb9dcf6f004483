use crate::{ResumePoint, Stage, StepOutcome};
use kinematics::{Pose2, RobotGeometry, WheelSpeeds};
use shared_types::Stamp;
use shared_types::{
    PoseEstimate, SampleError, Telemetry, MAX_PI_PERIODS, POSE_FROM_COUNTS, POSE_UNCOUNTED,
    STATUS_STALL,
};
use wheel_odometry::{
    bridge_gap, count_delta, counts_of_period, counts_to_rad, cycle_gap, integrate_pi_periods,
    lag_update, predict_one_cycle, CycleTiming, Gap, WheelTravel,
};

/// Gaps longer than this many missed cycles (about 80 minutes at 480 ms) are not bridged.
pub const MAX_BRIDGED_CYCLES: u32 = 10_000;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryConfig {
    pub geometry: RobotGeometry,
    pub start: Pose2,
    /// Section 5.1's lag update; experiment 3 switches it off.
    pub lag_compensation: bool,
    /// Section 5.1's one-cycle prediction as the planner's input; experiment 3 switches it off.
    pub predict: bool,
    /// Measure each cycle's travel beyond its PI periods (the previous lag, missed cycles, a
    /// firmware stall) with the encoder counts (`wheel_odometry`'s model); off, the lag is
    /// the setpoints' estimate and a lost frame's displacement is lost, as before protocol v3.
    pub bridge_gaps: bool,
}

/// What odometry keeps of the last telemetry it integrated, to bridge a gap after it.
#[derive(Debug, Clone, Copy)]
struct LastFrame {
    mcu_cycle: u32,
    count_right: i32,
    count_left: i32,
    counts_per_wheel_rev: u32,
    /// The pose after the frame's periods, before its lag update.
    pose_after_periods: Pose2,
    setpoint_in_force: WheelSpeeds,
    setpoint_next: WheelSpeeds,
    /// The speeds of the frame's last PI period: how fast the wheels turned as its lag began.
    last_measured: WheelSpeeds,
    lag_s: f64,
    cycle_s: f64,
    /// `pose_after_periods` is in fact the lag-updated pose, moved by this wheel travel (a
    /// resumed odometry knows only the pose it published): bridge with [`Gap::after_lag`].
    lag_in_pose: Option<WheelTravel>,
}

/// What the counts say of a cycle's travel beyond its periods. A stack value made and used
/// once per cycle: boxing the large variant would allocate on the per-cycle path.
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
enum Counted {
    /// Nothing to measure with: the first frame, a link without counts, the cycle counter
    /// stepping back (a reboot) or jumping too far.
    Unavailable,
    /// Measured; `explained` when the periods, the lag and the missed cycles account for it
    /// within `Gap::is_explained`'s bound.
    Measured {
        prev: LastFrame,
        gap: Gap,
        explained: bool,
    },
    /// Counts that no wheel could have turned in the time: not used.
    Implausible,
}

/// The odometry state: the pose so far.
#[derive(Debug, Clone)]
pub struct OdometryStage {
    config: OdometryConfig,
    pose: Pose2,
    last: Option<LastFrame>,
}

impl OdometryStage {
    pub fn new(config: OdometryConfig) -> Self {
        Self {
            pose: config.start,
            config,
            last: None,
        }
    }

    /// A restarted odometry: from the last pose it published, and with what it kept of the
    /// telemetry behind that pose, so that the travel while it was down is bridged from the
    /// counts when the next telemetry comes. The lag of that telemetry is already in the pose
    /// (its lag update), so the bridge takes the lag update's travel off the counts
    /// ([`Gap::after_lag`]) and gives the rest to the missed cycles.
    pub fn resume(config: OdometryConfig, at: ResumePoint) -> Self {
        Self {
            pose: at.pose,
            config,
            last: Some(LastFrame {
                mcu_cycle: at.mcu_cycle,
                count_right: at.count_right,
                count_left: at.count_left,
                counts_per_wheel_rev: at.counts_per_wheel_rev,
                pose_after_periods: at.pose,
                setpoint_in_force: WheelSpeeds::ZERO,
                setpoint_next: at.setpoint_next,
                last_measured: WheelSpeeds::ZERO,
                lag_s: 0.0,
                cycle_s: at.cycle_s,
                lag_in_pose: Some(at.lag_travel),
            }),
        }
    }

    /// What the counts say of the travel between the last integrated telemetry and `t` beyond
    /// `t`'s own periods: the previous frame's lag and any missed cycles (and whatever a stall
    /// added). Measured when both frames carry counts of the same resolution and the cycle
    /// counter moved on by 1 ..= `MAX_BRIDGED_CYCLES + 1`.
    fn counted_before(&self, t: &Telemetry, n: usize) -> Counted {
        let Some(prev) = self.last else {
            return Counted::Unavailable;
        };
        let cpr = t.counts_per_wheel_rev;
        if !self.config.bridge_gaps || cpr == 0 || prev.counts_per_wheel_rev != cpr {
            return Counted::Unavailable;
        }
        let k = cycle_gap(prev.mcu_cycle, t.mcu_cycle);
        if !(1..=MAX_BRIDGED_CYCLES.saturating_add(1)).contains(&k) {
            return Counted::Unavailable;
        }
        let (mut periods_r, mut periods_l) = (0i64, 0i64);
        for w in &t.measured[..n] {
            periods_r += counts_of_period(w.right_rad_s, t.pi_period_s, cpr);
            periods_l += counts_of_period(w.left_rad_s, t.pi_period_s, cpr);
        }
        // The link saw the microcontroller stall: how long the wheels turned is not known, so
        // no speed bound applies.
        let stalled = t.status & STATUS_STALL != 0;
        let d_r = i64::from(count_delta(prev.count_right, t.count_right)) - periods_r;
        let d_l = i64::from(count_delta(prev.count_left, t.count_left)) - periods_l;
        let gap = Gap {
            travel: WheelTravel {
                right_rad: counts_to_rad(d_r, cpr),
                left_rad: counts_to_rad(d_l, cpr),
            },
            lag_s: prev.lag_s,
            lag_setpoints: prev.setpoint_in_force,
            missed_cycles: k - 1,
            cycle_s: prev.cycle_s,
            // Lost frames: the microcontroller latched the next setpoint at the first missed
            // cycle start. A stall: no cycle started, the motors held the last command.
            missed_setpoints: if stalled {
                prev.setpoint_in_force
            } else {
                prev.setpoint_next
            },
        };
        let finite = gap.travel.right_rad.is_finite() && gap.travel.left_rad.is_finite();
        if !finite || !(stalled || gap.is_plausible()) {
            return Counted::Implausible;
        }
        Counted::Measured {
            prev,
            gap,
            explained: !stalled && gap.is_explained(prev.last_measured, cpr),
        }
    }

    pub fn pose(&self) -> Pose2 {
        self.pose
    }

    /// One cycle: telemetry in, pose estimate out. Telemetry with non-finite values is refused
    /// and leaves the pose untouched.
    pub fn step(&mut self, t: &Telemetry) -> Result<PoseEstimate, SampleError> {
        t.check()?;
        let g = &self.config.geometry;
        let n = (t.n_periods as usize).min(MAX_PI_PERIODS);
        let mut measured = [WheelSpeeds::ZERO; MAX_PI_PERIODS];
        for (m, w) in measured.iter_mut().zip(&t.measured[..n]) {
            *m = (*w).into();
        }
        // Missed cycles, or travel the periods and lag do not explain (a stall): restart from
        // the pose after the previous frame's periods and integrate its lag and the rest from
        // the counts (replacing the lag update's estimate).
        let (start, bridged_cycles, marks) = match self.counted_before(t, n) {
            // A consecutive cycle whose counts its periods and lag explain: the lag update's
            // estimate stands (measuring that lag from the counts instead moves the paper's
            // paths, and would give experiment 3, run without the lag update, the lag anyway).
            Counted::Measured {
                gap,
                explained: true,
                ..
            } if gap.missed_cycles == 0 => (self.pose, 0, 0),
            Counted::Measured {
                prev,
                gap,
                explained,
            } => (
                bridge_gap(
                    g,
                    prev.pose_after_periods,
                    &prev.lag_in_pose.map_or(gap, |lag| gap.after_lag(lag)),
                ),
                gap.missed_cycles,
                if explained { 0 } else { POSE_FROM_COUNTS },
            ),
            Counted::Implausible => (self.pose, 0, POSE_UNCOUNTED),
            Counted::Unavailable => (self.pose, 0, 0),
        };
        let mut pose = integrate_pi_periods(g, start, &measured[..n], t.pi_period_s);
        let pose_after_periods = pose;
        if self.config.lag_compensation {
            let last = n.checked_sub(1).map(|i| measured[i]);
            pose = lag_update(g, pose, t.setpoint_in_force.into(), last, t.lag_s);
        }
        self.pose = pose;
        self.last = Some(LastFrame {
            mcu_cycle: t.mcu_cycle,
            count_right: t.count_right,
            count_left: t.count_left,
            counts_per_wheel_rev: t.counts_per_wheel_rev,
            pose_after_periods,
            setpoint_in_force: t.setpoint_in_force.into(),
            setpoint_next: t.setpoint_next.into(),
            last_measured: n.checked_sub(1).map_or(WheelSpeeds::ZERO, |i| measured[i]),
            lag_s: t.lag_s,
            cycle_s: t.pi_period_s * n as f64 + t.lag_s,
            lag_in_pose: None,
        });
        let timing = CycleTiming {
            pi_period_s: t.pi_period_s,
            pi_periods: t.n_periods,
            lag_s: t.lag_s,
        };
        let predicted = predict_one_cycle(g, pose, t.setpoint_next.into(), &timing);
        Ok(PoseEstimate {
            header: t.header,
            pose: pose.into(),
            predicted: predicted.into(),
            use_predicted: self.config.predict as u32,
            link_status: t.status | marks,
            bridged_cycles,
        })
    }
}

impl Stage for OdometryStage {
    type Input = Telemetry;
    type Output = PoseEstimate;
    const RECEIVED: Option<Stamp> = Some(Stamp::OdometryReceived);
    const PUBLISHED: Option<Stamp> = Some(Stamp::OdometryPublished);

    fn step(&mut self, input: &Telemetry) -> StepOutcome<PoseEstimate> {
        match OdometryStage::step(self, input) {
            Ok(e) => StepOutcome::Publish(e),
            // Nothing is published: the planner gets no input, and the link's watchdog stops
            // the robot if bad telemetry goes on.
            Err(error) => StepOutcome::Refused {
                error,
                fallback: None,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::WheelPair;

    fn stage(lag: bool) -> OdometryStage {
        OdometryStage::new(OdometryConfig {
            geometry: RobotGeometry::PAPER,
            start: Pose2::default(),
            lag_compensation: lag,
            predict: true,
            bridge_gaps: true,
        })
    }

    fn telemetry(speed: f64) -> Telemetry {
        let mut t = Telemetry {
            n_periods: 13,
            pi_period_s: 0.033,
            lag_s: 0.051,
            setpoint_in_force: WheelPair {
                right_rad_s: speed,
                left_rad_s: speed,
            },
            setpoint_next: WheelPair {
                right_rad_s: speed,
                left_rad_s: speed,
            },
            ..Default::default()
        };
        for m in &mut t.measured[..13] {
            *m = WheelPair {
                right_rad_s: speed,
                left_rad_s: speed,
            };
        }
        t
    }

    #[test]
    fn a_full_cycle_at_constant_speed_covers_the_whole_cycle_only_with_the_lag_update() {
        // 5 rad/s for 0.480 s = 0.0816 m; without the lag update only 13 * 0.033 s = 0.0729 m.
        let mut with = stage(true);
        let e = with.step(&telemetry(5.0)).expect("valid");
        assert!((e.pose.x_m - 0.0816).abs() < 1e-12, "{e:?}");
        assert!((e.predicted.x_m - 0.1632).abs() < 1e-12, "{e:?}");
        let mut without = stage(false);
        let e = without.step(&telemetry(5.0)).expect("valid");
        assert!((e.pose.x_m - 0.07293).abs() < 1e-12, "{e:?}");
    }

    /// Cycle `i` of a robot whose wheels turn `per_period` counts in each PI period and
    /// `per_lag` counts in each lag, with counters starting at `start` and the cycle counter at
    /// `first_cycle` (both wrap). The setpoints are the lag's speeds, so that the lag update
    /// of a complete run estimates the lag's counts exactly.
    fn counted(
        i: u32,
        per_period: (i32, i32),
        per_lag: (i32, i32),
        start: (i32, i32),
        first_cycle: u32,
    ) -> Telemetry {
        let speed = |c: i32, dt: f64| f64::from(c) * std::f64::consts::TAU / 576.0 / dt;
        let w = WheelPair {
            right_rad_s: speed(per_period.0, 0.033),
            left_rad_s: speed(per_period.1, 0.033),
        };
        let sp = WheelPair {
            right_rad_s: speed(per_lag.0, 0.051),
            left_rad_s: speed(per_lag.1, 0.051),
        };
        let mut t = telemetry(0.0);
        t.setpoint_in_force = sp;
        t.setpoint_next = sp;
        for m in &mut t.measured[..13] {
            *m = w;
        }
        let i32_i = i as i32;
        let count = |s: i32, p: i32, l: i32| {
            s.wrapping_add((i32_i + 1).wrapping_mul(13 * p))
                .wrapping_add(i32_i.wrapping_mul(l))
        };
        t.count_right = count(start.0, per_period.0, per_lag.0);
        t.count_left = count(start.1, per_period.1, per_lag.1);
        t.mcu_cycle = first_cycle.wrapping_add(i);
        t.counts_per_wheel_rev = 576;
        t.header.cycle = u64::from(i);
        t
    }

    /// Runs cycles 0..n, skipping `lost`; returns the last estimate.
    fn run(
        s: &mut OdometryStage,
        n: u32,
        lost: std::ops::Range<u32>,
        make: impl Fn(u32) -> Telemetry,
    ) -> PoseEstimate {
        let mut last = None;
        for i in (0..n).filter(|i| !lost.contains(i)) {
            last = Some(s.step(&make(i)).expect("valid"));
        }
        last.expect("ran")
    }

    #[test]
    fn lost_frames_are_bridged_from_the_counts() {
        // A gentle left turn: the run with frames 4..4+k lost ends where the complete run does
        // (the heading exactly: each wheel's travel is measured; the position to the
        // difference between Eq. 2's Euler steps and the exact arcs, under 2 mm).
        for k in [1, 3, 10] {
            let make = |i| counted(i, (15, 14), (23, 21), (0, 0), 0);
            let full = run(&mut stage(true), 20, 0..0, make);
            let mut gappy = stage(true);
            let e = run(&mut gappy, 20, 4..4 + k, make);
            let d = (e.pose.x_m - full.pose.x_m).hypot(e.pose.y_m - full.pose.y_m);
            assert!(d < 2e-3, "{k} lost: {d} m off\n{e:?}\n{full:?}");
            assert!(
                (e.pose.theta_rad - full.pose.theta_rad).abs() < 1e-9,
                "{e:?}\n{full:?}"
            );
            assert_eq!(full.bridged_cycles, 0);
            // The frame right after the gap says how many cycles it bridged.
            let mut s = stage(true);
            let after = run(&mut s, 5 + k, 4..4 + k, make);
            assert_eq!(after.bridged_cycles, k);
            // Without the counts the gap's displacement is lost.
            let mut off = OdometryStage::new(OdometryConfig {
                bridge_gaps: false,
                ..gappy.config
            });
            let lost = run(&mut off, 20, 4..4 + k, make);
            let d = (lost.pose.x_m - full.pose.x_m).hypot(lost.pose.y_m - full.pose.y_m);
            assert!(
                d > 0.02 * f64::from(k),
                "{k} lost, no bridging: only {d} m off"
            );
            assert_eq!(lost.bridged_cycles, 0);
        }
    }

    /// A restarted odometry (the restart test that once failed under load): from the last published pose and
    /// the counts behind it, the cycles it missed are bridged, and it ends where an odometry
    /// that never stopped ends. From the pose alone, the missed travel is lost.
    #[test]
    fn a_resumed_odometry_bridges_the_cycles_it_was_down() {
        let make = |i| counted(i, (15, 14), (23, 21), (0, 0), 0);
        let full = run(&mut stage(true), 20, 0..0, make);
        let mut first = stage(true);
        let last = run(&mut first, 5, 0..0, make);
        let at = ResumePoint::new(last.pose.into(), &make(4), true);
        let mut resumed = OdometryStage::resume(first.config, at);
        let e = run(&mut resumed, 20, 0..9, make);
        let d = (e.pose.x_m - full.pose.x_m).hypot(e.pose.y_m - full.pose.y_m);
        assert!(d < 2e-3, "resumed {d} m off\n{e:?}\n{full:?}");
        assert!((e.pose.theta_rad - full.pose.theta_rad).abs() < 1e-9);
        let mut pose_only = OdometryStage::new(OdometryConfig {
            start: last.pose.into(),
            ..first.config
        });
        let lost = run(&mut pose_only, 20, 0..9, make);
        let d = (lost.pose.x_m - full.pose.x_m).hypot(lost.pose.y_m - full.pose.y_m);
        assert!(d > 0.05, "from the pose alone only {d} m off");
    }

    #[test]
    fn bridging_is_the_same_across_the_counter_wrap() {
        let near_wrap = (i32::MAX - 300, i32::MIN + 5);
        let plain = run(&mut stage(true), 20, 6..9, |i| {
            counted(i, (12, 14), (18, 21), (0, 0), 0)
        });
        let wrapped = run(&mut stage(true), 20, 6..9, |i| {
            counted(i, (12, 14), (18, 21), near_wrap, u32::MAX - 7)
        });
        assert_eq!(plain.pose, wrapped.pose);
        assert_eq!(wrapped.bridged_cycles, 0, "the last frame is consecutive");
    }

    #[test]
    fn without_counts_or_across_a_reboot_nothing_is_bridged() {
        // A link without counts (0 counts per revolution): today's behaviour.
        let make = |i| {
            let mut t = counted(i, (15, 15), (23, 23), (0, 0), 0);
            t.counts_per_wheel_rev = 0;
            t
        };
        let mut s = stage(true);
        let e = run(&mut s, 8, 3..5, make);
        assert_eq!(e.bridged_cycles, 0);
        // The cycle counter stepping back (a reboot) is no gap.
        let mut s = stage(true);
        s.step(&counted(9, (15, 15), (23, 23), (0, 0), 0))
            .expect("valid");
        let e = s
            .step(&counted(2, (15, 15), (23, 23), (0, 0), 0))
            .expect("valid");
        assert_eq!(e.bridged_cycles, 0);
        // Counts that no wheel could have turned in the gap (a reboot in between) neither.
        let mut s = stage(true);
        s.step(&counted(3, (15, 15), (23, 23), (0, 0), 0))
            .expect("valid");
        let mut far = counted(6, (15, 15), (23, 23), (0, 0), 0);
        far.count_right = far.count_right.wrapping_add(1 << 24);
        assert_eq!(s.step(&far).expect("valid").bridged_cycles, 0);
    }

    /// A firmware stall between frames 4 and 5 (no cycle ran, the cycle counter did not move,
    /// the wheels turned on): frame 5's counts hold the stall's travel, which its periods and
    /// lag cannot explain. The pose integrates it (the heading is exactly the counts') and
    /// frame 5's pose alone is marked. A short stall needs nothing else; a long one is more
    /// than a wheel turns in one lag, and is measured because the link saw the clock jump.
    #[test]
    fn a_stall_that_ran_no_cycle_is_measured_from_the_counts_and_marked() {
        use shared_types::{POSE_DEGRADED, POSE_FROM_COUNTS};
        for (stall, clock_jump) in [((30, 28), 0), ((300, 280), STATUS_STALL)] {
            let make = |i: u32| {
                let mut t = counted(i, (15, 14), (23, 21), (0, 0), 0);
                if i >= 5 {
                    t.count_right += stall.0;
                    t.count_left += stall.1;
                }
                if i == 5 {
                    t.status |= clock_jump;
                }
                t
            };
            let mut s = stage(true);
            let mut last = None;
            for i in 0..10 {
                let e = s.step(&make(i)).expect("valid");
                let marked = e.link_status & POSE_DEGRADED;
                assert_eq!(marked, if i == 5 { POSE_FROM_COUNTS } else { 0 }, "{i}");
                last = Some((e, make(i)));
            }
            let (e, t) = last.expect("ran");
            // The last lag is still the setpoints' estimate (23 and 21 counts, exact here).
            let counts = f64::from((t.count_right + 23) - (t.count_left + 21));
            let expected = 0.034 / 0.147 * counts * std::f64::consts::TAU / 576.0;
            assert!(
                (e.pose.theta_rad - expected).abs() < 1e-9,
                "{stall:?}: {} vs {expected}",
                e.pose.theta_rad
            );
        }
        let make = |i: u32| counted(i, (15, 14), (23, 21), (0, 0), 0);
        // A clock step the cycles do not explain marks the cycle even with ordinary counts.
        let mut s = stage(true);
        s.step(&make(0)).expect("valid");
        let mut jumped = make(1);
        jumped.status |= STATUS_STALL;
        let e = s.step(&jumped).expect("valid");
        assert_eq!(e.link_status & POSE_DEGRADED, POSE_FROM_COUNTS);
    }

    #[test]
    fn nan_telemetry_is_refused_and_the_pose_kept() {
        let mut s = stage(true);
        s.step(&telemetry(5.0)).expect("valid");
        let before = s.pose();
        let mut bad = telemetry(5.0);
        bad.measured[3].right_rad_s = f64::NAN;
        assert!(s.step(&bad).is_err());
        assert_eq!(s.pose(), before);
    }
}
