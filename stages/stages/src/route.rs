//! The route variant's memory: the map it plans on (the known world rasterised, or a log-odds
//! map built from the scans), the route it follows, and when it plans again.
//!
//! It replans, inside the cycle and without allocating once its buffers have grown:
//! - when a scan puts an obstacle on the route ahead: `blocked` when a cell the route crosses
//!   no longer clears the body, `map_changed` when the route's least clearance ahead fell below
//!   what it had when planned (by more than a cell);
//! - when the robot has left the route (`left_route`: farther from it than
//!   `route.off_route_m`);
//! - when it is given a new goal ([`RouteMemory::replan_for_goal`], `new_goal`).
//!
//! A replan that finds no path ends the mission `unreachable` in the cycle that found it.

use crate::planner::PlannerConfig;
use apf::Vec2;
use kinematics::Pose2;
use scenario::Scenario;
use shared_types::ScanSample;
use world::{Point2, World};

/// The shortest lookahead, however tight the place.
const ROUTE_MIN_LOOKAHEAD_M: f64 = 0.1;

/// Why the route variant has no route.
#[derive(Debug, Clone, PartialEq)]
pub enum RouteFailure {
    /// No path clears the body: the mission ends `unreachable`.
    Unreachable(String),
    /// The grid could not be made (the world too large for the resolution): a fault.
    Grid(String),
}

impl std::fmt::Display for RouteFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RouteFailure::Unreachable(why) | RouteFailure::Grid(why) => f.write_str(why),
        }
    }
}

/// Why a route was planned (the codes are those of the route sample on the bus).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ReplanReason {
    /// The first route, when the planner is built.
    Start = 1,
    /// The route's least clearance ahead fell: the map changed on it.
    MapChanged = 2,
    /// A cell on the route ahead no longer clears the body.
    Blocked = 3,
    /// The robot is farther from the route than `route.off_route_m`.
    LeftRoute = 4,
    /// The mission was given another goal.
    NewGoal = 5,
}

impl ReplanReason {
    pub fn name(self) -> &'static str {
        match self {
            ReplanReason::Start => "start",
            ReplanReason::MapChanged => "map_changed",
            ReplanReason::Blocked => "blocked",
            ReplanReason::LeftRoute => "left_route",
            ReplanReason::NewGoal => "new_goal",
        }
    }
}

/// The last plan: the cycle it was made at and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Replan {
    pub cycle: u64,
    pub reason: ReplanReason,
}

/// What the route is planned on.
#[derive(Debug, Clone)]
enum RouteMap {
    /// The scenario's known shapes, rasterised once.
    Known(route::ClearanceGrid),
    /// Built from the scans, placed with odometry's pose.
    Sensed(route::ScanMap),
}

impl RouteMap {
    fn grid(&self) -> &route::ClearanceGrid {
        match self {
            RouteMap::Known(g) => g,
            RouteMap::Sensed(m) => m.clearance(),
        }
    }
}

/// The route settings of a planner: its body and the margin it keeps.
fn route_settings(config: &PlannerConfig) -> route::RouteSettings {
    route::RouteSettings {
        body_radius_m: config.body_radius_m,
        margin_m: config.route.margin_m,
        ..route::RouteSettings::default()
    }
}

/// Clearances are kept up to a cell beyond body + margin (more changes nothing the search
/// decides).
fn interest_m(config: &PlannerConfig) -> f64 {
    route_settings(config).comfortable_m() + config.route.resolution_m
}

/// The known world's grid: every shape, with room around the outermost ones for a route round
/// them.
fn known_grid(
    config: &PlannerConfig,
    world: &World,
    points: &[Point2],
) -> Result<route::ClearanceGrid, RouteFailure> {
    let border_m = route_settings(config).comfortable_m() + 0.3;
    let spec = route::GridSpec::covering(world, points, border_m, config.route.resolution_m)
        .map_err(|e| RouteFailure::Grid(e.to_string()))?;
    Ok(route::ClearanceGrid::from_world(
        spec,
        world,
        interest_m(config),
    ))
}

/// What the map must cover: the start, the goal the planner starts with, and every goal of the
/// scenario's tour (its waypoints and its goal), so that each leg is planned on the same map.
fn covered_points(config: &PlannerConfig, scenario: &Scenario) -> Vec<Point2> {
    let (start, goal) = start_and_goal(config, scenario);
    [start, goal]
        .into_iter()
        .chain(scenario.goals().iter().map(|g| Point2::new(g.x_m, g.y_m)))
        .collect()
}

fn start_and_goal(config: &PlannerConfig, scenario: &Scenario) -> (Point2, Point2) {
    let start = scenario.start_pose();
    (
        Point2::new(start.x_m, start.y_m),
        Point2::new(config.goal.x, config.goal.y),
    )
}

/// The route the route variant follows on `scenario`'s known world, from its start to its goal
/// (also what a sweep calls a field's solvability: whether any path clears the body). A
/// planner configured for a sensed world is told no shapes: this refuses it (see
/// [`RouteMemory`] for the map it builds from the scans instead).
pub fn plan_known_route(
    config: &PlannerConfig,
    scenario: &Scenario,
) -> Result<route::Route, RouteFailure> {
    if config.sensed.is_some() {
        return Err(RouteFailure::Grid(
            "plan_known_route: a sensed planner is told no shapes; it maps them from the scans"
                .to_string(),
        ));
    }
    let (start, goal) = start_and_goal(config, scenario);
    let grid = known_grid(config, &scenario.world(), &covered_points(config, scenario))?;
    route::plan_route(&grid, start, goal, &route_settings(config))
        .map_err(|e| RouteFailure::Unreachable(e.to_string()))
}

/// The route variant's memory (see the module's documentation). Following, mapping and
/// replanning allocate nothing once the buffers hold the grid and the longest route.
#[derive(Debug, Clone)]
pub struct RouteMemory {
    settings: route::RouteSettings,
    off_route_m: f64,
    goal: Point2,
    map: Option<RouteMap>,
    replanner: route::Replanner,
    follower: route::RouteFollower,
    /// The least clearance of the route when it was planned.
    planned_min_clearance_m: f64,
    failure: Option<RouteFailure>,
    last: Option<Replan>,
    replans: u32,
    /// `replans` when the route was last handed out as a sample.
    published: u32,
    /// Scans that turned a cell of the map occupied or free (a known map never changes).
    map_changes: u64,
}

impl RouteMemory {
    /// The map (known: the scenario's shapes; sensed: an unknown map around the start and the
    /// tour's goals, `route.map_border_m` on each side) and the first route on it, from the
    /// start.
    pub fn plan(config: &PlannerConfig, scenario: &Scenario) -> Self {
        let settings = route_settings(config);
        let (start, goal) = start_and_goal(config, scenario);
        let map = if config.sensed.is_some() {
            route::GridSpec::covering(
                &World::default(),
                &covered_points(config, scenario),
                config.route.map_border_m,
                config.route.resolution_m,
            )
            .map(|spec| {
                RouteMap::Sensed(route::ScanMap::new(
                    spec,
                    interest_m(config),
                    route::OccupancyModel::DEFAULT,
                ))
            })
            .map_err(|e| RouteFailure::Grid(e.to_string()))
        } else {
            known_grid(config, &scenario.world(), &covered_points(config, scenario))
                .map(RouteMap::Known)
        };
        let cells = map.as_ref().map_or(0, |m| m.grid().spec().cells());
        let spec = map.as_ref().ok().map(|m| *m.grid().spec());
        // Room for a route as long as a walk round the grid's edge, in cells.
        let steps = spec.map_or(0, |s| 2 * (s.width + s.height));
        let mut memory = Self {
            settings,
            off_route_m: config.route.off_route_m,
            goal,
            map: None,
            replanner: route::Replanner::with_capacity(cells, steps),
            follower: route::RouteFollower::with_capacity(steps),
            planned_min_clearance_m: 0.0,
            failure: None,
            last: None,
            replans: 0,
            published: 0,
            map_changes: 0,
        };
        match map {
            Ok(map) => {
                memory.map = Some(map);
                memory.replan(0, start, ReplanReason::Start);
            }
            Err(e) => memory.failure = Some(e),
        }
        memory
    }

    /// A memory with no map of its own, for a planner that follows the routes another process
    /// plans ([`Self::adopt`]); it never replans itself. Room for the longest route a sample
    /// carries, so adopting allocates nothing.
    pub fn following(config: &PlannerConfig, scenario: &Scenario) -> Self {
        let (_, goal) = start_and_goal(config, scenario);
        Self {
            settings: route_settings(config),
            off_route_m: config.route.off_route_m,
            goal,
            map: None,
            replanner: route::Replanner::with_capacity(0, 0),
            follower: route::RouteFollower::with_capacity(shared_types::MAX_ROUTE_POINTS),
            planned_min_clearance_m: 0.0,
            failure: None,
            last: None,
            replans: 0,
            published: 0,
            map_changes: 0,
        }
    }

    /// The route in force as another process planned it: taken when its count of routes
    /// changed. Returns why it was planned when it is new (`Start` for the first: the one the
    /// in-planner memory plans when it is built). A count of 0 means that process could not
    /// make its map: a `Grid` failure, returned once. Allocates nothing.
    pub fn adopt(&mut self, route: &shared_types::RouteSample) -> Option<ReplanReason> {
        if route.replans == 0 {
            if self.failure.is_some() {
                return None;
            }
            self.failure = Some(RouteFailure::Grid(
                "the route process could not make its map (its log says why)".to_string(),
            ));
            return Some(ReplanReason::Start);
        }
        if route.replans == self.replans {
            return None;
        }
        let first = self.replans == 0 || route.replans == 1;
        self.replans = route.replans;
        self.published = route.replans;
        self.follower
            .set_route_points(route.points().iter().map(|p| Point2::new(p.x_m, p.y_m)));
        let reason = match route.reason {
            _ if first => ReplanReason::Start,
            shared_types::ROUTE_MAP_CHANGED => ReplanReason::MapChanged,
            shared_types::ROUTE_LEFT_ROUTE => ReplanReason::LeftRoute,
            shared_types::ROUTE_NEW_GOAL => ReplanReason::NewGoal,
            _ => ReplanReason::Blocked,
        };
        self.failure = (route.reason == shared_types::ROUTE_NONE).then(|| {
            RouteFailure::Unreachable(format!(
                "no path clears the body (the route process's replan at cycle {})",
                route.header.cycle
            ))
        });
        self.last = Some(Replan {
            cycle: route.header.cycle,
            reason,
        });
        Some(reason)
    }

    /// Moves the robot's place on the route on to its projection from `position`, as
    /// [`Self::target`] does (a route process that replans as the planner's memory would keeps
    /// its follower where the planner's is).
    pub fn follow(&mut self, position: Vec2) {
        let _ = self
            .follower
            .carrot(Point2::new(position.x, position.y), 0.0);
    }

    /// Plan from `position` to the goal now; a failure is kept (and ends the mission). Returns
    /// whether the route changed.
    fn replan(&mut self, cycle: u64, position: Point2, reason: ReplanReason) -> bool {
        let Some(map) = &self.map else {
            return false;
        };
        let planned = self
            .replanner
            .plan(map.grid(), position, self.goal, &self.settings);
        match planned {
            // Off the grid (the field swung the robot out round the outermost shape): the
            // route it had still leads back and on; nothing is known to be unreachable.
            Err(route::RouteError::OutsideGrid { what: "start", .. }) if self.replans > 0 => {
                return false;
            }
            Ok(facts) => {
                self.follower.set_route(self.replanner.waypoints());
                self.planned_min_clearance_m = facts.min_clearance_m;
                self.failure = None;
            }
            Err(e) => {
                self.follower.set_route(&[]);
                self.failure = Some(RouteFailure::Unreachable(e.to_string()));
            }
        }
        self.last = Some(Replan { cycle, reason });
        self.replans += 1;
        true
    }

    /// Plan again for a new goal, from `position` (a mission that takes goals at run time).
    /// Returns whether the route changed.
    pub fn replan_for_goal(&mut self, cycle: u64, position: Point2, goal: Point2) -> bool {
        self.goal = goal;
        if self.map.is_none() {
            // A follower has no map to plan on: the old route leads to the old goal, so the
            // field pulls straight at the new one until a route for it comes.
            self.follower.set_route(&[]);
        }
        self.replan(cycle, position, ReplanReason::NewGoal)
    }

    /// A scan into the map (sensed worlds; a known map ignores it), placed with `from`, the
    /// odometry pose of the scan's sample time.
    pub fn take_scan(&mut self, scan: &ScanSample, from: Pose2) {
        let Some(RouteMap::Sensed(map)) = &mut self.map else {
            return;
        };
        let origin = Point2::new(from.x_m, from.y_m);
        let range_max_m = f64::from(scan.range_max_m);
        let beams = scan.ranges().iter().enumerate().map(|(i, &r)| {
            let hit = scan.is_return(r);
            let r = if hit { f64::from(r) } else { range_max_m };
            let a = from.theta_rad + scan.beam_angle_rad(i);
            route::Beam {
                from: origin,
                to: Point2::new(origin.x_m + r * a.cos(), origin.y_m + r * a.sin()),
                hit,
            }
        });
        if map.integrate(beams).changed() {
            self.map_changes += 1;
        }
    }

    /// How many scans changed the map so far: a map sample is due when this moved.
    pub fn map_changes(&self) -> u64 {
        self.map_changes
    }

    /// Whether the route must be planned again with the robot at `position`, and why.
    fn replan_due(&self, position: Point2) -> Option<ReplanReason> {
        let map = self.map.as_ref()?;
        if self.failure.is_some() {
            return None;
        }
        let grid = map.grid();
        let away_m = self.follower.distance_from_route_m(position)?;
        if away_m > self.off_route_m {
            return Some(ReplanReason::LeftRoute);
        }
        let ahead_m =
            self.follower
                .clearance_ahead_m(grid, position, self.settings.comfortable_m())?;
        let spec = grid.spec();
        let blocked_m =
            self.settings.body_radius_m + spec.resolution_m * std::f64::consts::FRAC_1_SQRT_2;
        if ahead_m <= blocked_m {
            Some(ReplanReason::Blocked)
        } else if ahead_m < self.planned_min_clearance_m - spec.resolution_m {
            Some(ReplanReason::MapChanged)
        } else {
            None
        }
    }

    /// The cycle's check: replan if due. Returns the reason when it replanned.
    pub fn update(&mut self, cycle: u64, position: Vec2) -> Option<ReplanReason> {
        let p = Point2::new(position.x, position.y);
        let reason = self.replan_due(p)?;
        self.replan(cycle, p, reason).then_some(reason)
    }

    /// The point the attraction pulls towards and the length of route left. The attraction
    /// points at the carrot with the magnitude the paper's would have over the route left
    /// (Eq. 3 with the goal that far ahead along the carrot's bearing), so the robot keeps the
    /// paper's speed profile: saturated (Eq. 13) far out, the paper's own final approach near
    /// the goal, where the carrot is the goal. Without a route: the goal itself.
    pub fn target(&mut self, config: &PlannerConfig, position: Vec2, free_m: f64) -> (Vec2, f64) {
        let p = Point2::new(position.x, position.y);
        let goal = Vec2::new(self.goal.x_m, self.goal.y_m);
        // Pursuit cuts the route's corners by up to the lookahead: in tight places the carrot
        // runs closer, at most twice the room between the body and the nearest obstacle.
        let lookahead_m = config
            .route
            .lookahead_m
            .min((2.0 * free_m).max(ROUTE_MIN_LOOKAHEAD_M));
        let Some((carrot, remaining_m)) = self.follower.carrot_and_remaining(p, lookahead_m) else {
            return (goal, (goal - position).norm());
        };
        let to_carrot = Vec2::new(carrot.x_m, carrot.y_m) - position;
        let n = to_carrot.norm();
        if n < 1e-9 {
            return (Vec2::new(carrot.x_m, carrot.y_m), remaining_m);
        }
        (position + to_carrot * (remaining_m.max(n) / n), remaining_m)
    }

    pub fn waypoints(&self) -> &[Point2] {
        self.follower.waypoints()
    }

    /// The goal the route leads to.
    pub fn goal(&self) -> Point2 {
        self.goal
    }

    /// The route as a sample, if it changed since the last one taken: stamped with the cycle it
    /// was planned at, its reason (`ROUTE_NONE` and no points when no path was found), and up
    /// to [`shared_types::MAX_ROUTE_POINTS`] waypoints (a longer route keeps its goal and says
    /// how many it left out). Allocates nothing.
    pub fn take_sample(&mut self) -> Option<shared_types::RouteSample> {
        let last = self.last?;
        if self.published == self.replans {
            return None;
        }
        self.published = self.replans;
        let mut sample = shared_types::RouteSample {
            reason: if self.failure.is_some() {
                shared_types::ROUTE_NONE
            } else {
                last.reason as u32
            },
            replans: self.replans,
            ..Default::default()
        };
        sample.header.cycle = last.cycle;
        let wps = self.follower.waypoints();
        let max = shared_types::MAX_ROUTE_POINTS;
        let kept = wps.len().min(max);
        for (slot, p) in sample.points.iter_mut().zip(wps.iter().take(kept)) {
            *slot = shared_types::RoutePoint {
                x_m: p.x_m,
                y_m: p.y_m,
            };
        }
        if wps.len() > max {
            if let Some(goal) = wps.last() {
                sample.points[max - 1] = shared_types::RoutePoint {
                    x_m: goal.x_m,
                    y_m: goal.y_m,
                };
            }
            sample.points_left_out = (wps.len() - max) as u32;
        }
        sample.n_points = kept as u32;
        sample.length_m = wps.windows(2).map(|w| w[0].distance_m(w[1])).sum();
        Some(sample)
    }

    pub fn failure(&self) -> Option<&RouteFailure> {
        self.failure.as_ref()
    }

    /// The last plan's cycle and reason (`None` when the map could not be made).
    pub fn last_replan(&self) -> Option<Replan> {
        self.last
    }

    /// How many times the route was planned (the first included).
    pub fn replans(&self) -> u32 {
        self.replans
    }

    /// The grid the route is planned on.
    pub fn grid(&self) -> Option<&route::ClearanceGrid> {
        self.map.as_ref().map(RouteMap::grid)
    }

    /// The map built from the scans (sensed worlds only).
    pub fn scan_map(&self) -> Option<&route::ScanMap> {
        match &self.map {
            Some(RouteMap::Sensed(m)) => Some(m),
            _ => None,
        }
    }
}

// The reasons' codes are the route sample's.
const _: () = {
    assert!(ReplanReason::Start as u32 == shared_types::ROUTE_START);
    assert!(ReplanReason::MapChanged as u32 == shared_types::ROUTE_MAP_CHANGED);
    assert!(ReplanReason::Blocked as u32 == shared_types::ROUTE_BLOCKED);
    assert!(ReplanReason::LeftRoute as u32 == shared_types::ROUTE_LEFT_ROUTE);
    assert!(ReplanReason::NewGoal as u32 == shared_types::ROUTE_NEW_GOAL);
};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PlannerStage, SensorStage};
    use shared_types::{Header, PoseEstimate, PoseSample};

    /// A wall across the straight line from the start to the goal, seen only by the scanner.
    fn walled(perception: &str) -> Scenario {
        let text = format!(
            "perception = \"{perception}\"\n[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 2\ny_m = 0\n\
             [[walls]]\nfrom = [1, -0.6]\nto = [1, 0.6]\nthickness_m = 0.05\n"
        );
        Scenario::parse(&text, "t").expect("valid").0
    }

    fn pose_at(cycle: u64, x_m: f64, y_m: f64) -> PoseEstimate {
        let pose = PoseSample {
            x_m,
            y_m,
            theta_rad: 0.0,
        };
        PoseEstimate {
            header: Header {
                cycle,
                ..Default::default()
            },
            pose,
            predicted: pose,
            ..Default::default()
        }
    }

    fn route_planner(s: &Scenario) -> PlannerStage {
        let config = PlannerConfig {
            variant: apf::PlannerVariant::Route,
            ..PlannerConfig::from_scenario(s, true, 0.48)
        };
        PlannerStage::new(config, s)
    }

    /// The least true clearance of the route's waypoints and of points every centimetre along it.
    fn route_clearance_m(world: &World, waypoints: &[Point2]) -> f64 {
        waypoints
            .windows(2)
            .flat_map(|w| {
                (0..=100).map(move |i| {
                    let k = f64::from(i) / 100.0;
                    Point2::new(
                        w[0].x_m + (w[1].x_m - w[0].x_m) * k,
                        w[0].y_m + (w[1].y_m - w[0].y_m) * k,
                    )
                })
            })
            .map(|q| world.distance_m(q))
            .fold(f64::INFINITY, f64::min)
    }

    /// Before any scan the sensed map is unknown, so free: the first route is the straight line
    /// through the wall. The first scan shows the wall on it: the route is planned again in that
    /// cycle, round the wall, clearing the body.
    #[test]
    fn a_scan_that_shows_an_obstacle_on_the_route_replans_round_it_in_that_cycle() {
        let s = walled("sensed");
        let mut planner = route_planner(&s);
        let memory = planner.route().expect("route variant");
        assert_eq!(memory.waypoints().len(), 2, "the straight line first");
        assert_eq!(
            memory.last_replan(),
            Some(Replan {
                cycle: 0,
                reason: ReplanReason::Start
            })
        );
        let mut sensor = SensorStage::new(s.sensor, s.world());
        let mut scan = sensor.scan_from(Pose2::new(0.0, 0.0, 0.0));
        scan.header.cycle = 1;
        planner
            .step_sensed(&pose_at(1, 0.0, 0.0), &scan)
            .expect("planned");
        let memory = planner.route().expect("route variant");
        let last = memory.last_replan().expect("replanned");
        assert_eq!(last.cycle, 1);
        assert!(
            matches!(
                last.reason,
                ReplanReason::Blocked | ReplanReason::MapChanged
            ),
            "{last:?}"
        );
        let clearance_m = route_clearance_m(&s.world(), memory.waypoints());
        assert!(
            clearance_m > s.robot.body_radius_m,
            "the new route clears the body: {clearance_m} m, {:?}",
            memory.waypoints()
        );
        // The same scan again changes nothing on the route: no replan.
        scan.header.cycle = 2;
        planner
            .step_sensed(&pose_at(2, 0.0, 0.0), &scan)
            .expect("planned");
        assert_eq!(
            planner.route().and_then(RouteMemory::last_replan),
            Some(last)
        );
    }

    /// A robot pushed farther than `off_route_m` from its route gets a new one from where it is.
    #[test]
    fn a_robot_that_left_its_route_gets_a_new_one_from_where_it_is() {
        let s = walled("known");
        let mut planner = route_planner(&s);
        let before = planner.route_waypoints().to_vec();
        assert!(before.len() > 2, "round the wall: {before:?}");
        planner.step(&pose_at(1, 0.0, 0.0)).expect("planned");
        assert_eq!(planner.route_waypoints(), &before[..], "on the route: kept");
        planner.step(&pose_at(2, 0.0, -0.9)).expect("planned");
        let memory = planner.route().expect("route variant");
        assert_eq!(
            memory.last_replan(),
            Some(Replan {
                cycle: 2,
                reason: ReplanReason::LeftRoute
            })
        );
        assert_eq!(memory.waypoints().first(), Some(&Point2::new(0.0, -0.9)));
    }

    /// A new goal is planned for from where the robot is.
    #[test]
    fn a_new_goal_gets_a_route_from_where_the_robot_is() {
        let s = walled("known");
        let config = PlannerConfig {
            variant: apf::PlannerVariant::Route,
            ..PlannerConfig::from_scenario(&s, true, 0.48)
        };
        let mut memory = RouteMemory::plan(&config, &s);
        let (from, goal) = (Point2::new(2.0, 0.0), Point2::new(0.0, 0.1));
        assert!(memory.replan_for_goal(7, from, goal));
        assert_eq!(memory.waypoints().first(), Some(&from));
        assert_eq!(memory.waypoints().last(), Some(&goal));
        assert_eq!(
            memory.last_replan().map(|r| r.reason),
            Some(ReplanReason::NewGoal)
        );
        assert!(route_clearance_m(&s.world(), memory.waypoints()) > s.robot.body_radius_m);
    }
}
