//! The route as a stage of its own (the route process, `[route]` slot): each cycle's pose (and,
//! in sensed worlds, the cycle's scan) in, the same pose with the route in force out
//! ([`RoutedPose`]), for a planner that follows it ([`FollowingPlanner`]).
//!
//! It keeps the [`RouteMemory`] the in-planner route variant keeps, and calls it in the same
//! order with the same inputs: the scan into the map, the replan check, then the robot's place
//! on the route moved on as the planner's carrot moves it. So the routes, and the cycles they
//! are planned at, are the in-planner variant's, and the planner that follows them steps as
//! that variant does (the pipeline matches `simulate --variant route`).

use crate::planner::{PlannerConfig, PlannerStage};
use crate::route::RouteMemory;
use crate::{SideStage, Stage, StepOutcome};
use apf::Vec2;
use scenario::Scenario;
use shared_types::{PoseEstimate, RouteSample, RoutedPose, ScanSample, SetpointSample, Stamp};
use world::Point2;

/// What the route stage counted, for the route process's facts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RouteCounters {
    /// Routes planned, the first included.
    pub replans: u32,
    /// Routes longer than a sample carries ([`shared_types::MAX_ROUTE_POINTS`]): the planner follows their
    /// first points and the goal.
    pub routes_truncated: u32,
}

/// The route process's state: the route variant's memory, and the route in force as a sample.
#[derive(Debug, Clone)]
pub struct RouteStage {
    max_scan_age_cycles: u64,
    sensed: bool,
    memory: RouteMemory,
    /// The cycle of the last scan taken (sensed worlds).
    scan_cycle: Option<u64>,
    /// Where the robot was at the last cycle (the start before the first): a new goal's route
    /// starts here, as the in-planner variant's does.
    last_position: Point2,
    current: RouteSample,
    /// The cycle of the last pose taken (0 before the first).
    last_cycle: u64,
    /// A route planned since the last [`Self::take_new_route`].
    fresh: Option<RouteSample>,
    counters: RouteCounters,
}

impl RouteStage {
    /// The map (known, or from the scans) and the first route, as the in-planner variant
    /// plans them when it is built (`config.variant` is not looked at: this stage is the route).
    pub fn new(config: &PlannerConfig, scenario: &Scenario) -> Self {
        let mut stage = Self {
            max_scan_age_cycles: config.max_scan_age_cycles,
            sensed: config.sensed.is_some(),
            memory: RouteMemory::plan(config, scenario),
            scan_cycle: None,
            last_position: {
                let p = scenario.start_pose();
                Point2::new(p.x_m, p.y_m)
            },
            current: RouteSample::default(),
            last_cycle: 0,
            fresh: None,
            counters: RouteCounters::default(),
        };
        stage.take_planned();
        stage
    }

    pub fn memory(&self) -> &RouteMemory {
        &self.memory
    }

    pub fn counters(&self) -> RouteCounters {
        self.counters
    }

    /// The cycle of the last pose taken (0 before the first).
    pub fn last_cycle(&self) -> u64 {
        self.last_cycle
    }

    /// The route planned since the last call, if any (the process publishes it on `route`).
    pub fn take_new_route(&mut self) -> Option<RouteSample> {
        self.fresh.take()
    }

    /// The planner made `goal` its active goal at `cycle` (its goal status says so): a route
    /// to it from where the robot was then, as the in-planner variant plans in that cycle.
    /// This stage learns of it from the status, so the route comes with the next cycle's
    /// sample; the planner pulls straight at the new goal in between. The goal it already
    /// routes to changes nothing. Returns whether a route was planned.
    pub fn new_goal(&mut self, cycle: u64, goal: Point2) -> bool {
        if goal == self.memory.goal() {
            return false;
        }
        let planned = self.memory.replan_for_goal(cycle, self.last_position, goal);
        self.take_planned();
        planned
    }

    fn take_planned(&mut self) {
        if let Some(sample) = self.memory.take_sample() {
            self.counters.replans = sample.replans;
            if sample.points_left_out > 0 {
                self.counters.routes_truncated += 1;
            }
            self.current = sample;
            self.fresh = Some(sample);
        }
    }

    /// One cycle (see the module's documentation). A refused pose or scan leaves the map and
    /// the route as they were; the sample still goes on, so the planner refuses it too and
    /// stops.
    pub fn route_cycle(
        &mut self,
        input: &PoseEstimate,
        scan: Option<&ScanSample>,
    ) -> StepOutcome<RoutedPose> {
        let out = RoutedPose {
            header: input.header,
            estimate: *input,
            has_scan: u32::from(scan.is_some()),
            reserved: 0,
            scan: scan.copied().unwrap_or_default(),
            route: self.current,
        };
        if let Err(e) = input
            .check()
            .and_then(|()| scan.map_or(Ok(()), ScanSample::check))
        {
            return StepOutcome::Refused {
                error: e,
                fallback: Some(out),
            };
        }
        let cycle = input.header.cycle;
        self.last_cycle = cycle;
        if let Some(scan) = scan {
            self.scan_cycle = Some(scan.header.cycle);
            self.memory.take_scan(scan, input.pose.into());
        } else if self.sensed {
            // The planner refuses to plan on a scan this old: it does not look at the route
            // either, so the route's memory does not move on (as in the in-planner variant).
            let age = self
                .scan_cycle
                .map_or(cycle.saturating_add(1), |c| cycle.saturating_sub(c));
            if age > self.max_scan_age_cycles {
                return StepOutcome::Publish(out);
            }
        }
        let pose = if input.use_predicted != 0 {
            input.predicted
        } else {
            input.pose
        };
        let position = Vec2::new(pose.x_m, pose.y_m);
        self.last_position = Point2::new(pose.x_m, pose.y_m);
        self.memory.update(cycle, position);
        self.memory.follow(position);
        self.take_planned();
        StepOutcome::Publish(RoutedPose {
            route: self.current,
            ..out
        })
    }
}

impl Stage for RouteStage {
    type Input = PoseEstimate;
    type Output = RoutedPose;
    const RECEIVED: Option<Stamp> = None;
    const PUBLISHED: Option<Stamp> = None;

    fn step(&mut self, input: &PoseEstimate) -> StepOutcome<RoutedPose> {
        self.route_cycle(input, None)
    }
}

impl SideStage for RouteStage {
    type Side = ScanSample;

    fn step_with_side(
        &mut self,
        input: &PoseEstimate,
        scan: &ScanSample,
    ) -> StepOutcome<RoutedPose> {
        self.route_cycle(input, Some(scan))
    }
}

/// A route-variant planner that follows the route process's routes: it steps on
/// [`RoutedPose`] (the pose, the scan, the route in force) and plans nothing itself.
#[derive(Debug, Clone)]
pub struct FollowingPlanner {
    planner: PlannerStage,
}

impl FollowingPlanner {
    /// `config.variant` must be the route variant (the launcher sees to it).
    pub fn new(config: PlannerConfig, scenario: &Scenario) -> Self {
        Self {
            planner: PlannerStage::following(config, scenario),
        }
    }

    pub fn planner(&self) -> &PlannerStage {
        &self.planner
    }
}

impl std::borrow::Borrow<PlannerStage> for FollowingPlanner {
    fn borrow(&self) -> &PlannerStage {
        &self.planner
    }
}

impl std::borrow::BorrowMut<PlannerStage> for FollowingPlanner {
    fn borrow_mut(&mut self) -> &mut PlannerStage {
        &mut self.planner
    }
}

impl Stage for FollowingPlanner {
    type Input = RoutedPose;
    type Output = SetpointSample;
    const RECEIVED: Option<Stamp> = Some(Stamp::PlannerReceived);
    const PUBLISHED: Option<Stamp> = Some(Stamp::PlannerPublished);

    fn step(&mut self, input: &RoutedPose) -> StepOutcome<SetpointSample> {
        match self.planner.step_routed(input) {
            Ok(s) => StepOutcome::Publish(s),
            Err(error) => StepOutcome::Refused {
                error,
                fallback: Some(self.planner.fallback(&error, &input.estimate)),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SensorStage;
    use kinematics::Pose2;
    use shared_types::{Header, MissionState, PoseSample};

    fn published(outcome: StepOutcome<RoutedPose>) -> RoutedPose {
        match outcome {
            StepOutcome::Publish(r) => r,
            StepOutcome::Refused { error, .. } => panic!("refused: {error}"),
        }
    }

    /// A wall across the straight line from the start to the goal.
    fn walled(perception: &str) -> Scenario {
        let text = format!(
            "perception = \"{perception}\"\n[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 2\ny_m = 0\n\
             [[walls]]\nfrom = [1, -0.6]\nto = [1, 0.6]\nthickness_m = 0.05\n"
        );
        Scenario::parse(&text, "t").expect("valid").0
    }

    fn route_config(s: &Scenario) -> PlannerConfig {
        PlannerConfig {
            variant: apf::PlannerVariant::Route,
            ..PlannerConfig::from_scenario(s, true, 0.48)
        }
    }

    /// The in-planner route variant and the route stage with a planner following it, on the
    /// same poses (moved each cycle along the in-planner's force) and scans: every setpoint is
    /// the same to the bit, and so are the routes and the cycles they were planned at.
    fn split_matches_in_planner(perception: &str) {
        let s = walled(perception);
        let config = route_config(&s);
        let mut whole = PlannerStage::new(config.clone(), &s);
        let mut route = RouteStage::new(&config, &s);
        let mut follower = FollowingPlanner::new(config, &s);
        let mut sensor = SensorStage::new(s.sensor, s.world());
        let mut at = PoseSample::default();
        let mut replans = Vec::new();
        for cycle in 0..120 {
            let input = PoseEstimate {
                header: Header {
                    cycle,
                    ..Default::default()
                },
                pose: at,
                predicted: at,
                ..Default::default()
            };
            let mut scan = sensor.scan_from(Pose2::new(at.x_m, at.y_m, at.theta_rad));
            scan.header.cycle = cycle;
            let scan = (perception == "sensed").then_some(&scan);
            let expected = match scan {
                Some(scan) => whole.step_sensed(&input, scan),
                None => whole.step(&input),
            }
            .expect("planned");
            let routed = published(route.route_cycle(&input, scan));
            let got = follower.planner.step_routed(&routed).expect("planned");
            assert_eq!(got, expected, "cycle {cycle}");
            assert_eq!(
                follower.planner().route_waypoints(),
                whole.route_waypoints(),
                "cycle {cycle}"
            );
            if let Some(new) = route.take_new_route() {
                replans.push((new.header.cycle, new.reason));
            }
            if expected.mission_state() != Some(MissionState::Driving) {
                assert_eq!(expected.mission_state(), Some(MissionState::GoalReached));
                break;
            }
            let f = (expected.force_x, expected.force_y);
            let n = f.0.hypot(f.1).max(1e-9);
            at = PoseSample {
                x_m: at.x_m + 0.05 * f.0 / n,
                y_m: at.y_m + 0.05 * f.1 / n,
                theta_rad: f.1.atan2(f.0),
            };
        }
        let memory = whole.route().expect("route variant");
        assert_eq!(route.counters().replans, memory.replans());
        assert_eq!(
            replans.last().map(|r| r.0),
            memory.last_replan().map(|r| r.cycle)
        );
        if perception == "sensed" {
            assert!(replans.len() >= 2, "the wall seen replans: {replans:?}");
        }
    }

    #[test]
    fn a_planner_following_the_route_stage_steps_as_the_in_planner_route_variant_known() {
        split_matches_in_planner("known");
    }

    #[test]
    fn a_planner_following_the_route_stage_steps_as_the_in_planner_route_variant_sensed() {
        split_matches_in_planner("sensed");
    }

    /// No path: the route stage's first sample has no route, and the following planner ends
    /// the mission `unreachable` on it, as the in-planner variant does when it is built.
    #[test]
    fn no_path_through_the_route_stage_ends_unreachable_in_the_first_cycle() {
        let text = "perception = \"known\"\n[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 2\ny_m = 0\n\
            [[walls]]\nfrom = [1.6, -0.4]\nto = [2.4, -0.4]\nthickness_m = 0.05\n\
            [[walls]]\nfrom = [2.4, -0.4]\nto = [2.4, 0.4]\nthickness_m = 0.05\n\
            [[walls]]\nfrom = [2.4, 0.4]\nto = [1.6, 0.4]\nthickness_m = 0.05\n\
            [[walls]]\nfrom = [1.6, 0.4]\nto = [1.6, -0.4]\nthickness_m = 0.05\n";
        let s = Scenario::parse(text, "t").expect("valid").0;
        let config = route_config(&s);
        let mut route = RouteStage::new(&config, &s);
        let mut follower = FollowingPlanner::new(config, &s);
        let routed = published(route.route_cycle(&PoseEstimate::default(), None));
        assert_eq!(routed.route.reason, shared_types::ROUTE_NONE);
        let out = follower.planner.step_routed(&routed).expect("a stop");
        assert_eq!(out.mission_state(), Some(MissionState::Unreachable));
        assert_eq!((out.wheels.right_rad_s, out.wheels.left_rad_s), (0.0, 0.0));
    }
}
