//! The mission's goals, one active at a time: the scenario's waypoints in order, then its
//! goal, and the goals asked for at run time (`GoalSample`s: a `Replace` preempts everything,
//! an `Append` queues). Each goal has its own mission monitor (precision circle, stall, and the
//! timeout counted from when it became active). Reaching a goal makes the next one active in
//! the same cycle; a goal that ends otherwise (stalled, timeout, unreachable) ends the mission,
//! and the goals queued behind it are cancelled. Every change is a `GoalStatusSample`, kept
//! until the owner takes it ([`GoalQueue::take_changes`]).
//!
//! The planner and the robot host's verdict run the same queue on the same poses, so both
//! follow the same goals. Nothing here allocates after construction.

use apf::{MissionMonitor, MissionVerdict};
use scenario::{Goal, MissionLimits, MissionState, Perception, Scenario};
use shared_types::{
    GoalMode, GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample, Header,
};
use std::collections::VecDeque;
use world::{Point2, World, WORLD_LIMIT_M};

/// The most goals held at once, the active one included: the scenario's waypoints
/// (`scenario::MAX_WAYPOINTS`) and its goal fit with room for one more.
pub const MAX_GOALS: usize = 64;
/// The most status changes kept between two [`GoalQueue::take_changes`]: one request can
/// preempt every goal held and start a new one.
const MAX_CHANGES: usize = 2 * MAX_GOALS + 4;

const _: () = assert!(scenario::MAX_WAYPOINTS + 1 < MAX_GOALS);

/// One goal as the queue holds it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GoalEntry {
    pub id: u64,
    /// [`GoalSource`] as u32.
    pub source: u32,
    /// [`GoalMode`] as u32: how it was asked for (the scenario's goals queue: `Append`).
    pub mode: u32,
    pub x_m: f64,
    pub y_m: f64,
    pub precision_m: f64,
}

impl GoalEntry {
    fn goal(&self) -> Goal {
        Goal {
            x_m: self.x_m,
            y_m: self.y_m,
            precision_radius_m: self.precision_m,
        }
    }

    fn distance_m(&self, x_m: f64, y_m: f64) -> f64 {
        (x_m - self.x_m).hypot(y_m - self.y_m)
    }
}

/// The scenario's goals as entries: ids 1, 2, ... in visiting order, source `scenario`.
pub fn scenario_goals(scenario: &Scenario) -> impl Iterator<Item = GoalEntry> + '_ {
    scenario
        .goals()
        .into_iter()
        .enumerate()
        .map(|(i, g)| GoalEntry {
            id: i as u64 + 1,
            source: GoalSource::Scenario as u32,
            mode: GoalMode::Append as u32,
            x_m: g.x_m,
            y_m: g.y_m,
            precision_m: g.precision_radius_m,
        })
}

#[derive(Debug, Clone)]
struct Active {
    entry: GoalEntry,
    monitor: MissionMonitor,
    /// Robot time when it became active: its stall window and timeout count from here.
    start_s: f64,
}

/// What the goal checks know of the world: the obstacles a goal must keep clear of (the known
/// ones; none with `perception = "sensed"`) and the body that must fit there.
#[derive(Debug, Clone)]
struct Place {
    world: World,
    body_radius_m: f64,
}

impl Place {
    fn refusal(&self, x_m: f64, y_m: f64) -> GoalRefusal {
        if x_m.abs() > WORLD_LIMIT_M || y_m.abs() > WORLD_LIMIT_M {
            return GoalRefusal::OutOfBounds;
        }
        // The same rule as a scenario's goal: the body standing there must not touch anything.
        if !self.world.is_empty()
            && self.world.signed_distance_m(Point2::new(x_m, y_m)) < self.body_radius_m
        {
            return GoalRefusal::InsideObstacle;
        }
        GoalRefusal::None
    }
}

/// The goals of a mission and the monitor of the active one.
#[derive(Debug, Clone)]
pub struct GoalQueue {
    limits: MissionLimits,
    /// A request's precision of 0 means this (the scenario's goal's).
    default_precision_m: f64,
    place: Place,
    active: Option<Active>,
    queued: VecDeque<GoalEntry>,
    /// The last goal that was active (what the distance is measured to when none is).
    last: GoalEntry,
    /// The mission's state while no goal is active: the last goal's end.
    idle: MissionState,
    /// A fault latched for the rest of the run.
    fault: bool,
    /// Bumped whenever the active goal changes, so a planner knows to aim elsewhere.
    generation: u64,
    /// The pose the planner last acted on and its robot time, for the errors of a change.
    last_position: Option<(f64, f64)>,
    last_time_s: f64,
    last_cycle: u64,
    changes: Vec<GoalStatusSample>,
    /// Changes that found no room (none while the owner takes them after each call).
    changes_lost: u64,
}

impl GoalQueue {
    /// The scenario's goals, the first active from cycle 0. Run-time goals are checked against
    /// its bounds and, when the planner is told the obstacles, against them.
    pub fn from_scenario(scenario: &Scenario) -> Self {
        let world = if scenario.perception == Perception::Known {
            scenario.world()
        } else {
            World::default()
        };
        let mut goals = scenario_goals(scenario);
        let first = goals.next().unwrap_or(GoalEntry {
            id: 1,
            source: GoalSource::Scenario as u32,
            mode: GoalMode::Append as u32,
            x_m: scenario.goal.x_m,
            y_m: scenario.goal.y_m,
            precision_m: scenario.goal.precision_radius_m,
        });
        let mut q = Self {
            limits: scenario.limits,
            default_precision_m: scenario.goal.precision_radius_m,
            place: Place {
                world,
                body_radius_m: scenario.robot.body_radius_m,
            },
            active: None,
            queued: VecDeque::with_capacity(MAX_GOALS),
            last: first,
            idle: MissionState::Driving,
            fault: false,
            generation: 0,
            last_position: None,
            last_time_s: 0.0,
            last_cycle: 0,
            changes: Vec::with_capacity(MAX_CHANGES),
            changes_lost: 0,
        };
        q.activate(first, 0.0);
        for g in goals {
            q.queued.push_back(g);
            q.change(&g, GoalState::Queued, GoalRefusal::None);
        }
        q
    }

    /// The goal being driven to, if any.
    pub fn current(&self) -> Option<&GoalEntry> {
        self.active.as_ref().map(|a| &a.entry)
    }

    /// The goal being driven to, or the last one that was.
    pub fn current_or_last(&self) -> &GoalEntry {
        self.current().unwrap_or(&self.last)
    }

    /// Changes whenever the active goal does.
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// How many goals wait behind the active one.
    pub fn queued(&self) -> usize {
        self.queued.len()
    }

    /// The mission's state: a latched fault, else driving while a goal is active, else how the
    /// last goal ended.
    pub fn state(&self) -> MissionState {
        if self.fault {
            MissionState::Fault
        } else if self.active.is_some() {
            MissionState::Driving
        } else {
            self.idle
        }
    }

    /// Latches a fault (bad input): the robot is told to stop for the rest of the run. The
    /// goals keep their states; the run's end decides what became of them.
    pub fn fault(&mut self) {
        self.fault = true;
    }

    /// Forgets the active goal's progress so far (a new route changes what progress along it
    /// means; see `MissionMonitor::restart_progress`).
    pub fn restart_progress(&mut self) {
        if let Some(active) = self.active.as_mut() {
            active.monitor.restart_progress();
        }
    }

    /// The cycle of the last update.
    pub fn last_cycle(&self) -> u64 {
        self.last_cycle
    }

    /// No route leads to the active goal: it ends `unreachable`, and so does the mission.
    pub fn unreachable(&mut self) {
        if !self.fault {
            self.end_active(GoalState::Unreachable, MissionState::Unreachable);
        }
    }

    /// Feeds the pose the planner acts on at robot time `time_s` of `cycle`.
    pub fn update(&mut self, x_m: f64, y_m: f64, time_s: f64, cycle: u64) -> MissionVerdict {
        let d = self.current_or_last().distance_m(x_m, y_m);
        self.update_with_progress(x_m, y_m, d, time_s, cycle)
    }

    /// [`Self::update`] with progress measured as `remaining_m` (a route's length left).
    pub fn update_with_progress(
        &mut self,
        x_m: f64,
        y_m: f64,
        remaining_m: f64,
        time_s: f64,
        cycle: u64,
    ) -> MissionVerdict {
        self.advance(x_m, y_m, time_s, cycle, |monitor, goal_time_s| {
            monitor.update_with_progress(x_m, y_m, remaining_m, goal_time_s)
        })
    }

    /// [`Self::update`] without the stall (`MissionMonitor::update_without_stall`): a host that
    /// cannot measure a route planner's progress along its route.
    pub fn update_without_stall(
        &mut self,
        x_m: f64,
        y_m: f64,
        time_s: f64,
        cycle: u64,
    ) -> MissionVerdict {
        self.advance(x_m, y_m, time_s, cycle, |monitor, goal_time_s| {
            monitor.update_without_stall(x_m, y_m, goal_time_s)
        })
    }

    /// One update of the active goal's monitor (`measure`, given the time since the goal became
    /// active), and what follows from its verdict.
    fn advance(
        &mut self,
        x_m: f64,
        y_m: f64,
        time_s: f64,
        cycle: u64,
        measure: impl FnOnce(&mut MissionMonitor, f64) -> MissionVerdict,
    ) -> MissionVerdict {
        self.last_position = Some((x_m, y_m));
        self.last_time_s = time_s;
        self.last_cycle = cycle;
        if self.fault {
            return MissionVerdict {
                state: MissionState::Fault,
                distance_to_goal_m: self.current_or_last().distance_m(x_m, y_m),
            };
        }
        let Some(active) = self.active.as_mut() else {
            return MissionVerdict {
                state: self.idle,
                distance_to_goal_m: self.last.distance_m(x_m, y_m),
            };
        };
        let v = measure(&mut active.monitor, time_s - active.start_s);
        match v.state {
            MissionState::Driving => v,
            MissionState::GoalReached => {
                self.end_active(GoalState::Reached, MissionState::GoalReached);
                match self.queued.pop_front() {
                    Some(next) => {
                        self.activate(next, time_s);
                        // The next goal's monitor starts with the next pose: its progress is
                        // measured the way its planner measures it (a route's length).
                        MissionVerdict {
                            state: MissionState::Driving,
                            distance_to_goal_m: next.distance_m(x_m, y_m),
                        }
                    }
                    None => v,
                }
            }
            state => {
                let goal_state = match state {
                    MissionState::Stalled => GoalState::Stalled,
                    MissionState::Unreachable => GoalState::Unreachable,
                    _ => GoalState::Timeout,
                };
                self.end_active(goal_state, state);
                v
            }
        }
    }

    /// A goal asked for at run time, taken at once: refused with a reason, or queued, or made
    /// the active goal (a `Replace` preempts the active goal and every queued one).
    pub fn request(&mut self, g: &GoalSample) {
        let precision_m = if g.precision_m == 0.0 {
            self.default_precision_m
        } else {
            g.precision_m
        };
        let entry = GoalEntry {
            id: g.id,
            source: g.source,
            mode: g.mode,
            x_m: g.x_m,
            y_m: g.y_m,
            precision_m,
        };
        let mut refusal = g.refusal();
        if refusal == GoalRefusal::None && precision_m > WORLD_LIMIT_M {
            refusal = GoalRefusal::BadPrecision;
        }
        if refusal == GoalRefusal::None {
            refusal = self.place.refusal(g.x_m, g.y_m);
        }
        if refusal == GoalRefusal::None && self.fault {
            refusal = GoalRefusal::RunEnding;
        }
        let mode = GoalMode::from_u32(g.mode).unwrap_or(GoalMode::Replace);
        let room = self.queued.len() + usize::from(self.active.is_some()) < MAX_GOALS;
        if refusal == GoalRefusal::None && mode == GoalMode::Append && !room {
            refusal = GoalRefusal::QueueFull;
        }
        if refusal != GoalRefusal::None {
            self.change(&entry, GoalState::Refused, refusal);
            return;
        }
        match mode {
            GoalMode::Replace => {
                if let Some(a) = self.active.take() {
                    self.change(&a.entry, GoalState::Preempted, GoalRefusal::None);
                    self.last = a.entry;
                }
                while let Some(q) = self.queued.pop_front() {
                    self.change(&q, GoalState::Preempted, GoalRefusal::None);
                }
                self.activate(entry, self.last_time_s);
            }
            GoalMode::Append if self.active.is_some() => {
                self.queued.push_back(entry);
                self.change(&entry, GoalState::Queued, GoalRefusal::None);
            }
            GoalMode::Append => self.activate(entry, self.last_time_s),
        }
    }

    /// Hands every change since the last call to `f`, oldest first; returns how many changes
    /// found no room so far.
    pub fn take_changes(&mut self, mut f: impl FnMut(&GoalStatusSample)) -> u64 {
        for c in &self.changes {
            f(c);
        }
        self.changes.clear();
        self.changes_lost
    }

    fn activate(&mut self, entry: GoalEntry, time_s: f64) {
        self.active = Some(Active {
            entry,
            monitor: MissionMonitor::new(entry.goal(), self.limits),
            start_s: time_s,
        });
        self.last = entry;
        self.generation += 1;
        self.change(&entry, GoalState::Active, GoalRefusal::None);
    }

    /// Ends the active goal as `state`; the mission's state becomes `mission`, and after a
    /// failure the queued goals are cancelled.
    fn end_active(&mut self, state: GoalState, mission: MissionState) {
        if let Some(a) = self.active.take() {
            self.change(&a.entry, state, GoalRefusal::None);
            self.last = a.entry;
        }
        self.idle = mission;
        if state != GoalState::Reached {
            while let Some(q) = self.queued.pop_front() {
                self.change(&q, GoalState::Cancelled, GoalRefusal::None);
            }
        }
    }

    fn change(&mut self, entry: &GoalEntry, state: GoalState, refusal: GoalRefusal) {
        if self.changes.len() == self.changes.capacity() {
            self.changes_lost += 1;
            return;
        }
        let estimated_error_m = self
            .last_position
            .map_or(-1.0, |(x, y)| entry.distance_m(x, y));
        self.changes.push(GoalStatusSample {
            header: Header {
                cycle: self.last_cycle,
                ..Header::default()
            },
            id: entry.id,
            source: entry.source,
            state: state as u32,
            refusal: refusal as u32,
            mode: entry.mode,
            x_m: entry.x_m,
            y_m: entry.y_m,
            estimated_error_m,
            precision_m: entry.precision_m,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn three_waypoints() -> Scenario {
        let text = "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 3\ny_m = 0\n\
                    [[waypoints]]\nx_m = 1\ny_m = 0\n[[waypoints]]\nx_m = 2\ny_m = 0\n\
                    precision_radius_m = 0.3\n[[circles]]\ncentre = [1.5, 1]\nradius_m = 0.2\n";
        Scenario::parse(text, "t").expect("valid").0
    }

    fn states(q: &mut GoalQueue) -> Vec<(u64, &'static str)> {
        let mut out = Vec::new();
        q.take_changes(|c| {
            let s = GoalState::from_u32(c.state).map_or("?", GoalState::name);
            out.push((c.id, s));
        });
        out
    }

    fn request(id: u64, mode: GoalMode, x_m: f64, y_m: f64) -> GoalSample {
        GoalSample {
            id,
            source: GoalSource::CommandLine as u32,
            mode: mode as u32,
            x_m,
            y_m,
            ..GoalSample::default()
        }
    }

    #[test]
    fn waypoints_are_visited_in_order_and_the_goal_last() {
        let mut q = GoalQueue::from_scenario(&three_waypoints());
        assert_eq!(
            states(&mut q),
            [(1, "active"), (2, "queued"), (3, "queued")]
        );
        assert_eq!(q.update(0.5, 0.0, 0.5, 1).state, MissionState::Driving);
        // Inside the first waypoint's circle: the second becomes active in the same cycle.
        let v = q.update(0.95, 0.0, 1.0, 2);
        assert_eq!(v.state, MissionState::Driving);
        assert!((v.distance_to_goal_m - 1.05).abs() < 1e-12, "{v:?}");
        assert_eq!(states(&mut q), [(1, "reached"), (2, "active")]);
        // Its own precision radius (0.3 m).
        assert_eq!(q.update(1.75, 0.0, 1.5, 3).state, MissionState::Driving);
        assert_eq!(states(&mut q), [(2, "reached"), (3, "active")]);
        assert_eq!(q.update(2.95, 0.0, 2.0, 4).state, MissionState::GoalReached);
        assert_eq!(states(&mut q), [(3, "reached")]);
        assert_eq!(q.state(), MissionState::GoalReached);
        assert!(q.current().is_none());
    }

    #[test]
    fn a_stalled_waypoint_ends_the_mission_and_cancels_the_rest() {
        let s = three_waypoints();
        let mut q = GoalQueue::from_scenario(&s);
        states(&mut q);
        q.update(0.0, 0.0, 0.0, 0);
        let later = s.limits.stall_window_s + 1.0;
        assert_eq!(q.update(0.0, 0.0, later, 10).state, MissionState::Stalled);
        assert_eq!(
            states(&mut q),
            [(1, "stalled"), (2, "cancelled"), (3, "cancelled")]
        );
        assert_eq!(q.state(), MissionState::Stalled);
    }

    /// The stall window and the timeout count from when a goal became active.
    #[test]
    fn each_goal_has_its_own_time() {
        let s = three_waypoints();
        let mut q = GoalQueue::from_scenario(&s);
        let t = s.limits.timeout_s - 1.0;
        q.update(0.0, 0.0, t - 1.0, 1);
        assert_eq!(q.update(0.95, 0.0, t, 2).state, MissionState::Driving);
        let v = q.update(1.1, 0.0, t + 2.0, 3);
        assert_eq!(v.state, MissionState::Driving, "not timed out: {v:?}");
    }

    #[test]
    fn a_replace_preempts_everything_and_an_append_queues() {
        let mut q = GoalQueue::from_scenario(&three_waypoints());
        states(&mut q);
        q.update(0.2, 0.0, 0.5, 1);
        let before = q.generation();
        q.request(&request(7, GoalMode::Replace, 0.0, 2.0));
        assert_eq!(
            states(&mut q),
            [
                (1, "preempted"),
                (2, "preempted"),
                (3, "preempted"),
                (7, "active")
            ]
        );
        assert_ne!(q.generation(), before);
        assert_eq!(q.current().map(|g| g.id), Some(7));
        assert_eq!(
            q.current().map(|g| g.precision_m),
            Some(0.1),
            "the scenario's"
        );
        q.request(&request(8, GoalMode::Append, 0.0, -1.0));
        assert_eq!(states(&mut q), [(8, "queued")]);
        q.update(0.0, 1.95, 1.0, 2);
        assert_eq!(states(&mut q), [(7, "reached"), (8, "active")]);
    }

    #[test]
    fn bad_goals_are_refused_with_a_reason_and_change_nothing() {
        let mut q = GoalQueue::from_scenario(&three_waypoints());
        states(&mut q);
        let generation = q.generation();
        let cases = [
            (
                request(5, GoalMode::Replace, f64::NAN, 0.0),
                GoalRefusal::NotFinite,
            ),
            (
                request(6, GoalMode::Replace, 1.5, 1.0),
                GoalRefusal::InsideObstacle,
            ),
            // Outside the circle, but the body would touch it.
            (
                request(7, GoalMode::Replace, 1.5, 0.75),
                GoalRefusal::InsideObstacle,
            ),
            (
                request(8, GoalMode::Replace, 2e4, 0.0),
                GoalRefusal::OutOfBounds,
            ),
            (
                GoalSample {
                    precision_m: 1e300,
                    ..request(9, GoalMode::Replace, 0.0, 0.0)
                },
                GoalRefusal::BadPrecision,
            ),
            (
                request(0, GoalMode::Replace, 0.0, 0.0),
                GoalRefusal::Malformed,
            ),
        ];
        for (g, why) in cases {
            q.request(&g);
            let mut seen = Vec::new();
            q.take_changes(|c| seen.push((c.id, c.state, c.refusal)));
            assert_eq!(
                seen,
                [(g.id, GoalState::Refused as u32, why as u32)],
                "{g:?}"
            );
        }
        assert_eq!(q.generation(), generation);
        assert_eq!(q.current().map(|g| g.id), Some(1));
        assert_eq!(q.queued(), 2);
    }

    #[test]
    fn a_full_queue_refuses_appends_and_a_fault_refuses_everything() {
        let mut q = GoalQueue::from_scenario(&three_waypoints());
        for id in 10..10 + MAX_GOALS as u64 {
            q.request(&request(id, GoalMode::Append, 0.0, 1.0));
        }
        let mut refused = Vec::new();
        q.take_changes(|c| {
            if c.state == GoalState::Refused as u32 {
                refused.push((c.id, c.refusal));
            }
        });
        assert_eq!(refused.len(), 3, "64 held: {refused:?}");
        assert!(refused.iter().all(|r| r.1 == GoalRefusal::QueueFull as u32));
        q.fault();
        q.request(&request(99, GoalMode::Replace, 0.0, 1.0));
        let mut seen = Vec::new();
        q.take_changes(|c| seen.push(c.refusal));
        assert_eq!(seen, [GoalRefusal::RunEnding as u32]);
        assert_eq!(q.state(), MissionState::Fault);
    }

    /// After the last goal the queue is idle; a new goal makes it drive again.
    #[test]
    fn a_goal_after_the_end_drives_again() {
        let s = Scenario::paper();
        let mut q = GoalQueue::from_scenario(&s);
        assert_eq!(
            q.update(2.5, 2.45, 10.0, 20).state,
            MissionState::GoalReached
        );
        assert_eq!(
            q.update(2.5, 2.45, 10.5, 21).state,
            MissionState::GoalReached
        );
        q.request(&request(3, GoalMode::Append, 1.0, 2.5));
        assert_eq!(q.state(), MissionState::Driving);
        assert_eq!(q.update(2.4, 2.45, 11.0, 22).state, MissionState::Driving);
    }
}
