//! Goal handling: the precision circle (paper, Fig. 8), stall detection (the local minimum of
//! experiment 1) and the run's time limit, so every run ends with a reason.

use scenario::MissionState;
use scenario::{Goal, MissionLimits};

/// What the monitor concluded this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MissionVerdict {
    pub state: MissionState,
    pub distance_to_goal_m: f64,
}

/// Watches the distance to the goal over robot time. Once a final state is reached it stays.
#[derive(Debug, Clone)]
pub struct MissionMonitor {
    goal: Goal,
    limits: MissionLimits,
    best_distance_m: f64,
    best_time_s: f64,
    state: MissionState,
}

impl MissionMonitor {
    pub fn new(goal: Goal, limits: MissionLimits) -> Self {
        Self {
            goal,
            limits,
            best_distance_m: f64::INFINITY,
            best_time_s: 0.0,
            state: MissionState::Driving,
        }
    }

    /// Feeds the pose the planner acts on at robot time `time_s`.
    pub fn update(&mut self, x_m: f64, y_m: f64, time_s: f64) -> MissionVerdict {
        let d = (x_m - self.goal.x_m).hypot(y_m - self.goal.y_m);
        self.update_with_progress(x_m, y_m, d, time_s)
    }

    /// [`Self::update`] with progress measured as `remaining_m` (the length of route left, for
    /// a robot that must first go away from the goal to reach it) instead of the straight
    /// distance; the precision circle is still the straight distance.
    pub fn update_with_progress(
        &mut self,
        x_m: f64,
        y_m: f64,
        remaining_m: f64,
        time_s: f64,
    ) -> MissionVerdict {
        let d = (x_m - self.goal.x_m).hypot(y_m - self.goal.y_m);
        if self.state == MissionState::Driving {
            if d <= self.goal.precision_radius_m {
                self.state = MissionState::GoalReached;
            } else {
                if remaining_m < self.best_distance_m - self.limits.stall_progress_m {
                    self.best_distance_m = remaining_m;
                    self.best_time_s = time_s;
                }
                if time_s - self.best_time_s > self.limits.stall_window_s {
                    self.state = MissionState::Stalled;
                } else if time_s > self.limits.timeout_s {
                    self.state = MissionState::Timeout;
                }
            }
        }
        MissionVerdict {
            state: self.state,
            distance_to_goal_m: d,
        }
    }

    /// [`Self::update`] without the stall: only the precision circle and the timeout (a host
    /// that cannot measure a route planner's progress along its route).
    pub fn update_without_stall(&mut self, x_m: f64, y_m: f64, time_s: f64) -> MissionVerdict {
        self.best_time_s = time_s;
        self.update_with_progress(x_m, y_m, f64::INFINITY, time_s)
    }

    /// Forget the progress made so far: the next update's progress is the new reference, and
    /// the stall window starts again (a new route changes what progress along it means; the
    /// mission's timeout still bounds a robot that keeps replanning).
    pub fn restart_progress(&mut self) {
        self.best_distance_m = f64::INFINITY;
    }

    pub fn state(&self) -> MissionState {
        self.state
    }

    /// Latches a fault (bad input): the robot is told to stop for the rest of the run.
    pub fn fault(&mut self) {
        self.state = MissionState::Fault;
    }

    /// Latches that no route leads to the goal: the robot stops, and the run ends at once.
    pub fn unreachable(&mut self) {
        if self.state == MissionState::Driving {
            self.state = MissionState::Unreachable;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn monitor() -> MissionMonitor {
        MissionMonitor::new(
            Goal {
                x_m: 1.0,
                y_m: 0.0,
                precision_radius_m: 0.1,
            },
            MissionLimits {
                stall_window_s: 5.0,
                stall_progress_m: 0.05,
                timeout_s: 100.0,
            },
        )
    }

    #[test]
    fn inside_the_precision_circle_is_reached_and_stays_reached() {
        let mut m = monitor();
        assert_eq!(m.update(0.0, 0.0, 0.0).state, MissionState::Driving);
        assert_eq!(m.update(0.95, 0.05, 1.0).state, MissionState::GoalReached);
        assert_eq!(m.update(0.0, 0.0, 2.0).state, MissionState::GoalReached);
    }

    #[test]
    fn no_progress_for_the_window_is_a_stall() {
        let mut m = monitor();
        m.update(0.0, 0.0, 0.0);
        // Wobbling by less than the progress threshold is not progress.
        for i in 1..=10 {
            let v = m.update(0.02 * (i % 2) as f64, 0.0, i as f64 * 0.5);
            assert_eq!(v.state, MissionState::Driving, "at {i}");
        }
        assert_eq!(m.update(0.0, 0.0, 5.5).state, MissionState::Stalled);
    }

    #[test]
    fn steady_progress_is_not_a_stall_but_time_runs_out() {
        let mut m = monitor();
        let mut t = 0.0;
        let mut x = -50.0;
        while t < 100.0 {
            assert_eq!(m.update(x, 0.0, t).state, MissionState::Driving);
            t += 1.0;
            x += 0.1;
        }
        assert_eq!(m.update(x, 0.0, 100.5).state, MissionState::Timeout);
    }
}
