//! The launcher's own view of the run: it subscribes to the pipeline's services to show the
//! status line, follow the mission, account latency, and to command the stop.

use crate::latency::LatencyBook;
use mission::OutcomeTracker;
use runtime::Unnotified;
use runtime::{Bus, Input, MonotonicClock, Output, RuntimeError, WaitStrategy, Waker};
use scenario::Scenario;
use shared_types::{
    Command, CommandKind, CycleReport, GoalStatusSample, Header, PoseEstimate, RouteSample,
    RoutedPose, ScanSample, SetpointSample, Telemetry, POSE_FROM_COUNTS, POSE_UNCOUNTED,
    STATUS_STOPPED, STATUS_WATCHDOG,
};
use std::time::{Duration, Instant};

pub struct Monitor {
    /// The cycle's samples are read after the cycle's report, without listeners: a listener on
    /// a service of the cycle's path is one more wake-up (a syscall) in every publish there,
    /// paid by the link, odometry and the planner before the next stage runs.
    telemetry: Unnotified<Telemetry>,
    pose: Unnotified<PoseEstimate>,
    setpoint: Unnotified<SetpointSample>,
    /// What wakes the monitor: the link's report at the end of each cycle.
    report: Input<CycleReport>,
    /// The range sensor's scans, for its latency rows (none arrive when it is off).
    scan: Unnotified<ScanSample>,
    /// The route process's samples, for its liveness (read without a listener: nothing here
    /// wakes on them; none arrive when the route slot is off).
    routed: Unnotified<RoutedPose>,
    /// The routes (the planner's or the route process's), read without a listener: a route
    /// with no path puts its cycle and goal in the events.
    routes: Unnotified<RouteSample>,
    /// The planner's goal statuses: the host's own goal queue takes each run-time request
    /// when the planner did (read without a listener: a status wakes nobody).
    goal_status: Unnotified<GoalStatusSample>,
    command: Output<Command>,
    link_waker: Waker<SetpointSample>,
    pub tracker: OutcomeTracker,
    pub latency: LatencyBook,
    pub last_telemetry_cycle: Option<u64>,
    /// Whether each stage answers the link's cycles: odometry, the planner, the range sensor.
    pose_alive: Liveness,
    setpoint_alive: Liveness,
    scan_alive: Liveness,
    route_alive: Liveness,
    /// Whether a range sensor runs, so its scans are watched.
    pub watch_scans: bool,
    /// Whether a route process runs, so its samples are watched.
    pub watch_route: bool,
    pub link_stopped: bool,
    pub watchdog_seen: u64,
    pub telemetry_count: u64,
    /// Poses odometry marked degraded: the cycle's counts (or clock step) were more than its
    /// periods and lag explain, or could not be used.
    pub degraded_poses: u64,
    /// Events seen in the samples since the supervisor last took them (degraded poses).
    pub new_events: Vec<String>,
    /// Every sample taken, of every service: what the log should hold.
    pub samples_seen: u64,
    /// The last valid pose estimate, and the telemetry of the last cycles (by cycle modulo
    /// the length): what a restarted odometry resumes from.
    last_pose: Option<PoseEstimate>,
    recent_telemetry: [Option<Telemetry>; RECENT_TELEMETRY],
}

/// The link's cycle a stage last answered, and since when it owes an answer. Silence is
/// measured on this host, by arrival, not by the cycles a sample claims: a sample claiming a
/// cycle the link has not run (a remote peer's, stamped ahead) answers nothing, and one
/// answers at most the link's cycle when it arrived. A stage owes an answer from the arrival
/// of the first telemetry it has not answered: while the link sends nothing (lost frames, a
/// firmware stall) no stage is silent, however many cycles the next telemetry jumps.
struct Liveness {
    answered: Option<u64>,
    owed_since: Option<Instant>,
    /// After a restart: silence is forgiven until this instant or the first answer, whichever
    /// comes first (a process starting on a loaded machine takes far longer than a cycle).
    starting_until: Option<Instant>,
}

impl Liveness {
    fn new() -> Self {
        Self {
            answered: None,
            owed_since: None,
            starting_until: None,
        }
    }

    /// Whether a silence this long, and this many cycles behind, is a hang.
    fn hung(&self, lag: u64, cycles: u64, silence: Duration) -> bool {
        let starting = self.starting_until.is_some_and(|t| Instant::now() < t);
        let owed_long = self.owed_since.is_some_and(|t| t.elapsed() >= silence);
        lag > cycles && owed_long && !starting
    }

    /// A telemetry of `cycle` arrived: from now on the stage owes its answer, unless it owes
    /// one already or has answered that cycle.
    fn on_telemetry(&mut self, cycle: u64) {
        if self.owed_since.is_none() && self.answered.is_none_or(|a| cycle > a) {
            self.owed_since = Some(Instant::now());
        }
    }

    /// `link` is the newest telemetry's cycle taken so far; a stage's sample of a cycle may
    /// arrive before that cycle's telemetry is taken, so one cycle ahead still answers.
    fn on_sample(&mut self, claimed: u64, link: Option<u64>) {
        let Some(link) = link else {
            return;
        };
        if claimed > link.saturating_add(1) {
            return;
        }
        let answered = claimed.min(link);
        if self.answered.is_none_or(|a| answered >= a) {
            self.answered = Some(answered);
            // Behind the newest telemetry it still owes, from about now.
            self.owed_since = (answered < link).then(Instant::now);
            self.starting_until = None;
        }
    }

    /// How many cycles the link is ahead of the last answer (one more than it ran if none).
    fn lag(&self, link: u64) -> u64 {
        self.answered.map_or(link + 1, |a| link.saturating_sub(a))
    }
}

/// How many cycles of telemetry the monitor keeps for a resume point.
const RECENT_TELEMETRY: usize = 8;

impl Monitor {
    pub fn open(
        bus: &Bus,
        scenario: &Scenario,
        cycle_s: f64,
        budget_ns: u64,
        route_progress: bool,
    ) -> Result<Self, RuntimeError> {
        let tracker = OutcomeTracker::new(scenario, cycle_s);
        Ok(Self {
            telemetry: bus.unnotified(256)?,
            pose: bus.unnotified(256)?,
            setpoint: bus.unnotified(256)?,
            report: bus.input(256)?,
            scan: bus.unnotified(16)?,
            routed: bus.unnotified(16)?,
            routes: bus.unnotified(16)?,
            goal_status: bus.unnotified(256)?,
            command: bus.output()?,
            link_waker: bus.waker()?,
            tracker: if route_progress {
                tracker.with_route_progress()
            } else {
                tracker
            },
            latency: LatencyBook::new(budget_ns),
            last_telemetry_cycle: None,
            pose_alive: Liveness::new(),
            setpoint_alive: Liveness::new(),
            scan_alive: Liveness::new(),
            route_alive: Liveness::new(),
            watch_scans: false,
            watch_route: false,
            link_stopped: false,
            watchdog_seen: 0,
            telemetry_count: 0,
            degraded_poses: 0,
            new_events: Vec::new(),
            samples_seen: 0,
            last_pose: None,
            recent_telemetry: [None; RECENT_TELEMETRY],
        })
    }

    /// Blocks until a cycle report arrives or `timeout` passes, then takes everything pending.
    pub fn wait_and_drain(&mut self, timeout: Duration) -> Result<(), RuntimeError> {
        self.report
            .wait(WaitStrategy::Event, timeout, &MonotonicClock)?;
        self.drain()
    }

    pub fn drain(&mut self) -> Result<(), RuntimeError> {
        while let Some(t) = self.telemetry.try_take()? {
            self.telemetry_count += 1;
            self.samples_seen += 1;
            self.tracker.on_telemetry(&t);
            self.last_telemetry_cycle = Some(t.header.cycle);
            for alive in [
                &mut self.pose_alive,
                &mut self.setpoint_alive,
                &mut self.scan_alive,
                &mut self.route_alive,
            ] {
                alive.on_telemetry(t.header.cycle);
            }
            self.recent_telemetry[t.header.cycle as usize % RECENT_TELEMETRY] = Some(t);
            self.link_stopped = t.status & STATUS_STOPPED != 0;
            if t.status & STATUS_WATCHDOG != 0 {
                self.watchdog_seen += 1;
            }
        }
        while let Some(p) = self.pose.try_take()? {
            self.pose_alive
                .on_sample(p.header.cycle, self.last_telemetry_cycle);
            self.samples_seen += 1;
            self.note_degraded(&p);
            if self.tracker.on_pose(&p) {
                self.last_pose = Some(p);
            }
        }
        while let Some(r) = self.routed.try_take()? {
            self.route_alive
                .on_sample(r.header.cycle, self.last_telemetry_cycle);
        }
        while let Some(r) = self.routes.try_take()? {
            self.samples_seen += 1;
            if r.reason == shared_types::ROUTE_NONE {
                let goal = self.tracker.goal();
                self.new_events.push(format!(
                    "cycle {}: no path to the goal ({:.3}, {:.3}) clears the body on the map \
                     (route #{} of the run): the mission ends unreachable",
                    r.header.cycle, goal.x_m, goal.y_m, r.replans
                ));
            }
        }
        while let Some(s) = self.setpoint.try_take()? {
            self.setpoint_alive
                .on_sample(s.header.cycle, self.last_telemetry_cycle);
            self.samples_seen += 1;
            self.tracker.on_setpoint(&s);
        }
        // After the poses: a request is judged from the next pose on.
        while let Some(c) = self.goal_status.try_take()? {
            self.samples_seen += 1;
            self.tracker.on_planner_status(&c);
        }
        self.new_events.extend(self.tracker.take_goal_events());
        while let Some(r) = self.report.try_take()? {
            self.samples_seen += 1;
            self.latency.record(&r);
        }
        // Up to 16 scans wait between drains (the launcher drains every few ms); older ones
        // are overwritten and missing from the sensor's rows, not from the run.
        while let Some(s) = self.scan.try_take()? {
            self.scan_alive
                .on_sample(s.header.cycle, self.last_telemetry_cycle);
            self.latency.record_scan(&s);
        }
        Ok(())
    }

    fn note_degraded(&mut self, p: &PoseEstimate) {
        let what = if p.link_status & POSE_FROM_COUNTS != 0 {
            "integrated from the encoder counts: its count deltas or clock step were more than \
             its PI periods and lag explain (a firmware stall?)"
        } else if p.link_status & POSE_UNCOUNTED != 0 {
            "not measured: its counts were more than a wheel can turn, the travel is the \
             setpoints' estimate"
        } else {
            return;
        };
        self.degraded_poses += 1;
        self.new_events.push(format!(
            "cycle {}: odometry degraded, {what}",
            p.header.cycle
        ));
    }

    /// Where a restarted odometry picks up: the last pose it published and the telemetry that
    /// pose came from, if the monitor still has it.
    pub fn resume_point(&self, lag_compensation: bool) -> Option<stages::ResumePoint> {
        let pose = self.last_pose?;
        let slot = self.recent_telemetry[pose.header.cycle as usize % RECENT_TELEMETRY];
        let t = slot.filter(|t| t.header.cycle == pose.header.cycle)?;
        Some(stages::ResumePoint::new(
            pose.pose.into(),
            &t,
            lag_compensation,
        ))
    }

    /// Tells the link to stop the wheels now, and wakes it.
    pub fn command_stop(&mut self) -> Result<(), RuntimeError> {
        self.command.publish(Command {
            header: Header::default(),
            kind: CommandKind::Stop as u32,
        })?;
        self.link_waker.wake()
    }

    /// A stage that stopped answering: the telemetry moved on by more than `cycles` while the
    /// stage answered none of them for at least `silence`. Returns the slot and its lag in
    /// cycles. Upstream first: a silent odometry silences the planner, a silent sensor slows
    /// it (it waits for each cycle's scan), and a silent route process silences it.
    pub fn hung_stage(&self, cycles: u64, silence: Duration) -> Option<(&'static str, u64)> {
        let t = self.last_telemetry_cycle?;
        let watched = [
            ("odometry", &self.pose_alive, true),
            ("sensor", &self.scan_alive, self.watch_scans),
            ("route", &self.route_alive, self.watch_route),
            ("planner", &self.setpoint_alive, true),
        ];
        watched
            .into_iter()
            .filter(|(_, _, on)| *on)
            .map(|(slot, alive, _)| (slot, alive.lag(t), alive))
            .find(|(_, lag, alive)| alive.hung(*lag, cycles, silence))
            .map(|(slot, lag, _)| (slot, lag))
    }

    /// Forgives the stages' silence so far (after a restart), and their silence from now on
    /// until their first answer or `starting` has passed.
    pub fn reset_liveness(&mut self, starting: Duration) {
        for alive in [
            &mut self.pose_alive,
            &mut self.setpoint_alive,
            &mut self.scan_alive,
            &mut self.route_alive,
        ] {
            *alive = Liveness {
                answered: self.last_telemetry_cycle,
                owed_since: None,
                starting_until: Some(Instant::now() + starting),
            };
        }
    }

    pub fn status_line(&self) -> String {
        let p = self.tracker.pose();
        // Which pose this is, so the line never passes the truth off as the estimate.
        let which = if self.tracker.pose_is_true() {
            "true pose"
        } else {
            "estimate"
        };
        format!(
            "cycle {:>5}  {which} ({:+.3}, {:+.3}, {:+.2} rad)  to goal {:.3} m  e2e {:.0} us (worst {:.0})  misses {}  {}",
            self.last_telemetry_cycle.map_or(0, |c| c + 1),
            p.x_m,
            p.y_m,
            p.theta_rad,
            self.tracker.distance_to_goal_m(),
            self.latency.last_e2e_us(),
            self.latency.worst_e2e_us(),
            self.latency.misses(),
            self.tracker.state().name(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn owing(answered: u64, starting_until: Option<Instant>) -> Liveness {
        Liveness {
            answered: Some(answered),
            owed_since: Some(Instant::now()),
            starting_until,
        }
    }

    /// A restarted stage that needs longer than the silence limit to start (a loaded machine)
    /// is not judged hung before its first answer; after it, or once the start-up time is
    /// over, silence counts again.
    #[test]
    fn a_restarted_stage_is_not_hung_while_it_starts() {
        let silence = Duration::ZERO;
        let mut alive = owing(10, Some(Instant::now() + Duration::from_secs(3600)));
        assert!(!alive.hung(50, 4, silence), "judged hung while starting");
        alive.on_sample(60, Some(60));
        alive.on_telemetry(61);
        assert!(
            alive.hung(5, 4, silence),
            "silence after the first answer not counted"
        );
        let over = owing(10, Some(Instant::now()));
        assert!(over.hung(50, 4, silence), "start-up time never ends");
        assert!(owing(10, None).hung(5, 4, silence));
        assert!(
            !owing(10, None).hung(4, 4, silence),
            "within the cycles allowed"
        );
    }

    /// Lost frames: the next telemetry jumps many cycles after a long quiet, and a stage that
    /// answered every telemetry it got owes only from that one's arrival.
    #[test]
    fn a_gap_in_the_telemetry_is_no_stage_silence() {
        let silence = Duration::from_secs(3600);
        let mut alive = Liveness::new();
        alive.on_telemetry(9);
        alive.on_sample(9, Some(9));
        assert!(
            alive.owed_since.is_none(),
            "owes after answering everything"
        );
        alive.on_telemetry(20);
        assert!(!alive.hung(11, 4, silence), "a gap taken for silence");
        assert!(
            alive.hung(11, 4, Duration::ZERO),
            "the owed answer is not watched"
        );
        // An answer behind the newest telemetry still owes the rest.
        alive.on_sample(19, Some(20));
        assert!(alive.hung(5, 4, Duration::ZERO));
        alive.on_sample(20, Some(20));
        assert!(!alive.hung(5, 4, Duration::ZERO), "answered everything");
    }
}
