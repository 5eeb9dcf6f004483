use crate::goals::{GoalEntry, GoalQueue};
use crate::route::{ReplanReason, RouteFailure, RouteMemory};
use crate::{SideStage, Stage, StepOutcome};
use apf::controller::wheel_speeds_from_force;
use apf::escape::{
    commit_direction, commitment_over, escape_force, progress_stopped, Commitment, EscapeParams,
};
use apf::field::{resultant_force, ResultantForce};
use apf::force_limit::limit_force;
use apf::sensed::{sensed_resultant_force, SensedObstacles};
use apf::AggregationChoice;
use apf::PlannerVariant;
use apf::RouteParams;
use apf::Vec2;
use kinematics::{Pose2, RobotGeometry, WheelSpeeds};
use scenario::{ApfParams, ControllerParams, Obstacle, Perception, Scenario};
use shared_types::Stamp;
use shared_types::{
    GoalSample, GoalStatusSample, MissionState, PoseEstimate, RouteSample, RoutedPose, SampleError,
    ScanSample, SetpointSample, MAX_SCAN_BEAMS,
};
use world::{Point2, Polygon, Shape, Wall};

/// Everything the planner needs, built once from the scenario and the launch options.
#[derive(Debug, Clone)]
pub struct PlannerConfig {
    pub apf: ApfParams,
    pub controller: ControllerParams,
    pub geometry: RobotGeometry,
    /// The goal driven to: the first of the scenario's goals (its first waypoint, else its
    /// goal); the planner moves it as its goal queue moves on.
    pub goal: Vec2,
    /// The point and circle obstacles the planner is told (with `perception = "known"`: the
    /// file's `obstacles`, then its `circles`; with "sensed": none).
    pub obstacles: Vec<Obstacle>,
    /// Walls and polygons the planner is told; each cycle each one is handed to the field as
    /// a point obstacle at its point nearest to the robot (empty with "sensed").
    pub walls: Vec<Wall>,
    pub polygons: Vec<Polygon>,
    /// Experiment 1 switches the vortex field off.
    pub vortex: bool,
    /// Robot time of one control cycle, to turn cycle numbers into time.
    pub cycle_s: f64,
    /// The paper's planner (default), the one with the escape (`apf::escape`), or the one that
    /// follows a route (`route`).
    pub variant: PlannerVariant,
    /// How the route variant plans and follows its route.
    pub route: RouteParams,
    /// The radius of the circle that holds the robot (the route variant keeps it clear).
    pub body_radius_m: f64,
    /// With `perception = "sensed"`: how the scan's points are aggregated (None with "known":
    /// the planner then takes no scan).
    pub sensed: Option<AggregationChoice>,
    /// A sensed planner plans on a scan at most this many cycles older than the pose; past
    /// that it commands a stop each cycle until a fresh scan comes (a frozen or dead sensor).
    pub max_scan_age_cycles: u64,
}

/// The default of [`PlannerConfig::max_scan_age_cycles`]: the launcher's hang bound
/// (`watchdog_cycles + 2`) with the default link watchdog of 2 cycles.
pub const DEFAULT_MAX_SCAN_AGE_CYCLES: u64 = 4;

/// The field a refused stale scan names (see [`PlannerConfig::max_scan_age_cycles`]).
const STALE_SCAN_FIELD: &str = "age_cycles (older than the planner's max_scan_age_cycles)";

/// Side of the cells the scan points are binned in: the robot's width (2L = 0.147 m) plus a
/// margin, a gap it could not drive through anyway (docs/sensed-obstacles.md).
pub const SENSED_CELL_M: f64 = 0.2;
/// Most aggregated obstacles the field sees per cycle (the nearest are kept).
pub const SENSED_MAX_OBSTACLES: usize = 64;

impl PlannerConfig {
    /// The planner's configuration from its launch-file settings, as a process builds it: the
    /// scenario's obstacles and goal, the settings' variant, route and aggregation (sensed
    /// worlds), and the bound on a scan's age the launcher gives.
    pub fn from_settings(
        scenario: &Scenario,
        settings: &apf::PlannerSettings,
        cycle_s: f64,
        max_scan_age_cycles: u64,
    ) -> Self {
        let base = Self::from_scenario(scenario, settings.vortex, cycle_s);
        Self {
            variant: settings.variant,
            route: settings.route,
            sensed: base.sensed.map(|_| settings.aggregation),
            max_scan_age_cycles,
            ..base
        }
    }

    pub fn from_scenario(scenario: &Scenario, vortex: bool, cycle_s: f64) -> Self {
        let known = scenario.perception == Perception::Known;
        let obstacles = if known {
            let circles = scenario.circles.iter().map(|c| Obstacle {
                x_m: c.centre.x_m,
                y_m: c.centre.y_m,
                radius_m: c.radius_m,
            });
            scenario.obstacles.iter().copied().chain(circles).collect()
        } else {
            Vec::new()
        };
        let (walls, polygons) = if known {
            (scenario.walls.clone(), scenario.polygons.clone())
        } else {
            (Vec::new(), Vec::new())
        };
        Self {
            apf: scenario.apf,
            controller: scenario.controller,
            geometry: scenario.robot.geometry(),
            goal: scenario
                .goals()
                .first()
                .map_or(Vec2::new(scenario.goal.x_m, scenario.goal.y_m), |g| {
                    Vec2::new(g.x_m, g.y_m)
                }),
            obstacles,
            walls,
            polygons,
            vortex,
            cycle_s,
            variant: PlannerVariant::Paper,
            route: RouteParams::DEFAULT,
            body_radius_m: scenario.robot.body_radius_m,
            sensed: (!known).then_some(AggregationChoice::Clusters),
            max_scan_age_cycles: DEFAULT_MAX_SCAN_AGE_CYCLES,
        }
    }
}

/// The escape variant's memory (`apf::escape`): when the robot last made progress towards the
/// goal, and the committed vortex direction if any. Unused by the paper's variant.
#[derive(Debug, Clone, Default)]
struct EscapeMemory {
    best_distance_m: f64,
    last_progress_s: f64,
    commitment: Option<Commitment>,
    last_delta: Option<f64>,
    started: bool,
}

impl EscapeMemory {
    /// Updates the memory with this cycle's distance and returns the force to apply.
    fn force(
        &mut self,
        config: &PlannerConfig,
        obstacles: &[Obstacle],
        position: Vec2,
        distance_m: f64,
        time_s: f64,
    ) -> ResultantForce {
        let e = EscapeParams::default();
        let c = config;
        if !self.started {
            self.started = true;
            self.best_distance_m = distance_m;
            self.last_progress_s = time_s;
        }
        if distance_m < self.best_distance_m - e.progress_m {
            self.best_distance_m = distance_m;
            self.last_progress_s = time_s;
        }
        if let Some(commitment) = &self.commitment {
            let out_of_range = apf::field::total_repulsive_force(&c.apf, position, obstacles)
                .closest_in_range
                .is_none();
            if commitment_over(&e, commitment, distance_m) || out_of_range {
                self.commitment = None;
                self.best_distance_m = distance_m;
                self.last_progress_s = time_s;
            }
        }
        if progress_stopped(&e, self.last_progress_s, time_s) {
            let delta = commit_direction(&c.apf, position, c.goal, obstacles, self.last_delta);
            let start_distance_m = self
                .commitment
                .map_or(distance_m, |k| k.start_distance_m.max(distance_m));
            self.commitment = Some(Commitment {
                delta,
                start_distance_m,
            });
            self.last_delta = Some(delta);
            self.last_progress_s = time_s;
        }
        escape_force(
            &c.apf,
            self.commitment.as_ref(),
            position,
            c.goal,
            obstacles,
        )
    }
}

/// The planner's state: its configuration and its goals (each with its mission monitor).
#[derive(Debug, Clone)]
pub struct PlannerStage {
    config: PlannerConfig,
    goals: GoalQueue,
    /// The goal queue's generation `config.goal` was last set from.
    aimed_generation: u64,
    /// Where the planner last acted (the start before the first pose): a new goal's route
    /// starts here.
    last_position: Vec2,
    cycle_obstacles: Vec<Obstacle>,
    escape: EscapeMemory,
    sensed: Option<SensedMemory>,
    route: Option<RouteMemory>,
    /// The force limit of this cycle: Eq. 13's `force_max`, or the route variant's lower one
    /// near obstacles.
    route_force_max: f64,
}

/// The sensed planner's storage, all sized at construction: the scan's points in the world
/// frame, their grid, and the buffer of aggregated obstacles.
#[derive(Debug, Clone)]
struct SensedMemory {
    /// The cycle of the last scan taken.
    scan_cycle: Option<u64>,
    points: Vec<Vec2>,
    grid: SensedObstacles,
    buffer: Vec<Obstacle>,
}

impl SensedMemory {
    fn new(choice: AggregationChoice) -> Self {
        Self {
            scan_cycle: None,
            points: Vec::with_capacity(MAX_SCAN_BEAMS),
            grid: SensedObstacles::with_capacity(
                MAX_SCAN_BEAMS,
                SENSED_CELL_M,
                choice.aggregation(),
            ),
            buffer: vec![
                Obstacle {
                    x_m: 0.0,
                    y_m: 0.0,
                    radius_m: 0.0
                };
                SENSED_MAX_OBSTACLES
            ],
        }
    }

    /// The scan's returns into the world frame with `from` (the odometry pose of the scan's
    /// sample time), and the grid rebuilt from them. Allocates nothing (`points` keeps its
    /// capacity of MAX_SCAN_BEAMS, the most a valid scan has).
    fn take_scan(&mut self, scan: &ScanSample, from: Pose2) {
        self.scan_cycle = Some(scan.header.cycle);
        self.points.clear();
        for (i, r) in scan.ranges().iter().enumerate() {
            if !scan.is_return(*r) {
                continue;
            }
            let a = from.theta_rad + scan.beam_angle_rad(i);
            let r = f64::from(*r);
            self.points
                .push(Vec2::new(from.x_m + r * a.cos(), from.y_m + r * a.sin()));
        }
        // Every point is finite and there are at most capacity of them: nothing is dropped.
        let _ = self.grid.rebuild(&self.points);
    }
}

impl PlannerStage {
    pub fn new(config: PlannerConfig, scenario: &Scenario) -> Self {
        let route =
            (config.variant == PlannerVariant::Route).then(|| RouteMemory::plan(&config, scenario));
        Self::with_route(config, scenario, route)
    }

    /// A route-variant planner that plans no route of its own: it follows the routes that come
    /// with its input ([`Self::step_routed`], the route process's).
    pub fn following(config: PlannerConfig, scenario: &Scenario) -> Self {
        let route = Some(RouteMemory::following(&config, scenario));
        Self::with_route(config, scenario, route)
    }

    fn with_route(config: PlannerConfig, scenario: &Scenario, route: Option<RouteMemory>) -> Self {
        let mut cycle_obstacles = Vec::with_capacity(
            config.obstacles.len()
                + config.walls.len()
                + config.polygons.len()
                + SENSED_MAX_OBSTACLES,
        );
        cycle_obstacles.extend_from_slice(&config.obstacles);
        let mut goals = GoalQueue::from_scenario(scenario);
        match route.as_ref().map(RouteMemory::failure) {
            Some(Some(RouteFailure::Unreachable(_))) => goals.unreachable(),
            Some(Some(RouteFailure::Grid(_))) => goals.fault(),
            _ => {}
        }
        let start = scenario.start_pose();
        Self {
            aimed_generation: goals.generation(),
            goals,
            last_position: Vec2::new(start.x_m, start.y_m),
            sensed: config.sensed.map(SensedMemory::new),
            config,
            cycle_obstacles,
            escape: EscapeMemory::default(),
            route,
            route_force_max: f64::INFINITY,
        }
    }

    /// The route the route variant follows (empty for the other variants and when there is
    /// none).
    pub fn route_waypoints(&self) -> &[Point2] {
        self.route.as_ref().map_or(&[], RouteMemory::waypoints)
    }

    /// The route variant's route as a sample, when it changed since the last one taken (the
    /// planner process publishes it after the cycle's setpoint); `None` for the other variants.
    pub fn take_route_sample(&mut self) -> Option<shared_types::RouteSample> {
        self.route.as_mut().and_then(RouteMemory::take_sample)
    }

    /// The cycle of the last step.
    pub fn last_cycle(&self) -> u64 {
        self.goals.last_cycle()
    }

    /// The route variant's memory (its map, route and replans); `None` for the other variants.
    pub fn route(&self) -> Option<&RouteMemory> {
        self.route.as_ref()
    }

    /// Why the route variant has no route (no path, or a grid it could not make), if so.
    pub fn route_failure(&self) -> Option<&RouteFailure> {
        self.route.as_ref().and_then(RouteMemory::failure)
    }

    /// Whether this planner senses its obstacles (and so wants a scan each cycle).
    pub fn is_sensed(&self) -> bool {
        self.sensed.is_some()
    }

    /// A goal asked for at run time: checked and queued or made active at once (see
    /// [`GoalQueue::request`]); a new active goal is driven to from the next cycle. What became
    /// of it is in [`Self::take_goal_changes`].
    pub fn request_goal(&mut self, goal: &GoalSample) {
        self.goals.request(goal);
        self.aim_at_current_goal();
    }

    /// Hands every goal status change since the last call to `f` (see
    /// [`GoalQueue::take_changes`]).
    pub fn take_goal_changes(&mut self, f: impl FnMut(&GoalStatusSample)) -> u64 {
        self.goals.take_changes(f)
    }

    /// The goal being driven to, if any.
    pub fn current_goal(&self) -> Option<&GoalEntry> {
        self.goals.current()
    }

    /// When the active goal changed: the field pulls towards the new one, the escape variant
    /// forgets its commitment, and the route variant plans a route from where the robot is. A
    /// goal no route reaches ends `unreachable`. Returns whether the goal changed.
    fn aim_at_current_goal(&mut self) -> bool {
        if self.goals.generation() == self.aimed_generation {
            return false;
        }
        self.aimed_generation = self.goals.generation();
        let Some(goal) = self.goals.current().copied() else {
            return true;
        };
        self.config.goal = Vec2::new(goal.x_m, goal.y_m);
        self.escape = EscapeMemory::default();
        if let Some(route) = self.route.as_mut() {
            let from = Point2::new(self.last_position.x, self.last_position.y);
            let to = Point2::new(goal.x_m, goal.y_m);
            route.replan_for_goal(self.goals.last_cycle(), from, to);
            match route.failure() {
                Some(RouteFailure::Unreachable(_)) => self.goals.unreachable(),
                Some(RouteFailure::Grid(_)) => self.goals.fault(),
                // The new goal's monitor starts its progress afresh.
                None => {}
            }
        }
        true
    }
}

/// The room between the body and the nearest of `obstacles` (which carry the body's radius), and
/// the unit direction from `position` towards that obstacle; `None` without obstacles.
fn nearest_surface(obstacles: &[Obstacle], position: Vec2) -> Option<(f64, Vec2)> {
    let (o, free_m) = obstacles
        .iter()
        .map(|o| (o, apf::field::obstacle_distance_m(position, o)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let towards = Vec2::new(o.x_m, o.y_m) - position;
    let n = towards.norm();
    Some((free_m, if n > 0.0 { towards / n } else { Vec2::zeros() }))
}

/// The obstacles of this cycle as the field sees them: the fixed points and circles, then each
/// wall's and polygon's point nearest to `position` as a point obstacle there. Fills the room
/// reserved at construction (`out` keeps its capacity): no allocation.
fn refresh_cycle_obstacles(c: &PlannerConfig, out: &mut Vec<Obstacle>, position: Vec2) {
    let p = Point2::new(position.x, position.y);
    out.clear();
    out.extend_from_slice(&c.obstacles);
    let nearest = c
        .walls
        .iter()
        .map(|w| w.closest_point(p))
        .chain(c.polygons.iter().map(|g| g.closest_point(p)));
    out.extend(nearest.map(|q| Obstacle {
        x_m: q.x_m,
        y_m: q.y_m,
        radius_m: 0.0,
    }));
}

impl PlannerStage {
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// One cycle: pose estimate in, setpoints out. A sample with non-finite values is refused:
    /// the planner latches a fault and commands a stop from then on.
    pub fn step(&mut self, input: &PoseEstimate) -> Result<SetpointSample, SampleError> {
        self.plan(input, None, None)
    }

    /// One cycle of a planner built [`Self::following`]: the pose, the scan if one came with
    /// it, and the route in force, all from the route process. A new route is taken in the
    /// cycle it comes with (and ends the mission `unreachable` if it has no path); the cycle
    /// is then the in-planner route variant's. A refused sample latches a fault and stops.
    pub fn step_routed(&mut self, input: &RoutedPose) -> Result<SetpointSample, SampleError> {
        if let Err(e) = input.check() {
            self.goals.fault();
            return Err(e);
        }
        self.plan(&input.estimate, input.scan(), Some(&input.route))
    }

    /// One cycle of the sensed planner: the pose estimate and the scan of the same sample
    /// time in, setpoints out. The scan's robot-frame ranges go into the world frame with the
    /// estimate's `pose` (the odometry pose at the sample time t_k the scan was taken at); the
    /// field is then evaluated where [`Self::step`] evaluates it (the predicted pose when
    /// prediction is on), so the one-cycle prediction moves the robot, not the points. A
    /// refused scan latches a fault and stops, as a refused pose does. Without a scan for a
    /// cycle ([`Self::step`]) a sensed planner keeps the last scan's points: they are in the
    /// world frame, so they stay where they were seen, for at most `max_scan_age_cycles`;
    /// with an older scan (or none) it refuses to plan and commands a stop
    /// ([`Self::fallback`]), not latched, so a fresh scan resumes it. Allocates nothing.
    pub fn step_sensed(
        &mut self,
        input: &PoseEstimate,
        scan: &ScanSample,
    ) -> Result<SetpointSample, SampleError> {
        self.plan(input, Some(scan), None)
    }

    /// `routed`: the route in force from the route process (a planner built
    /// [`Self::following`]); `None`: the planner's own route memory replans when due.
    fn plan(
        &mut self,
        input: &PoseEstimate,
        scan: Option<&ScanSample>,
        routed: Option<&RouteSample>,
    ) -> Result<SetpointSample, SampleError> {
        if let Err(e) = input
            .check()
            .and_then(|()| scan.map_or(Ok(()), |s| s.check()))
        {
            self.goals.fault();
            return Err(e);
        }
        if scan.is_none() {
            self.refuse_a_stale_scan(input)?;
        }
        let pose: Pose2 = if input.use_predicted != 0 {
            input.predicted.into()
        } else {
            input.pose.into()
        };
        let cycle = input.header.cycle;
        let time_s = cycle as f64 * self.config.cycle_s;
        let position = Vec2::new(pose.x_m, pose.y_m);
        self.last_position = position;
        if self.route.is_some() {
            return self.plan_route_cycle(input, scan, routed, pose, time_s);
        }
        let mut verdict = self.goals.update(pose.x_m, pose.y_m, time_s, cycle);
        if self.aim_at_current_goal() {
            verdict.state = self.goals.state();
        }
        let (apf, vortex, goal) = (self.config.apf, self.config.vortex, self.config.goal);
        if let (Some(sensed), Some(scan)) = (self.sensed.as_mut(), scan) {
            sensed.take_scan(scan, input.pose.into());
        }
        let resultant = if let Some(sensed) = self.sensed.as_mut() {
            if self.config.variant == PlannerVariant::Escape && vortex {
                // The escape variant takes plain obstacles: the aggregated ones' nearest points.
                let found = sensed.grid.query(position, apf.rho0_m, &mut sensed.buffer);
                self.escape.force(
                    &self.config,
                    &sensed.buffer[..found.len],
                    position,
                    verdict.distance_to_goal_m,
                    time_s,
                )
            } else {
                sensed_resultant_force(
                    &apf,
                    vortex,
                    position,
                    goal,
                    &mut sensed.grid,
                    &mut sensed.buffer,
                )
            }
        } else {
            self.known_force(position, verdict.distance_to_goal_m, time_s)
        };
        self.finish(input, pose, verdict, resultant)
    }

    /// One cycle of the route variant: the scan into the map (sensed worlds), a replan when
    /// one is due ([`RouteMemory::update`]), then the field towards the route's carrot.
    fn plan_route_cycle(
        &mut self,
        input: &PoseEstimate,
        scan: Option<&ScanSample>,
        routed: Option<&RouteSample>,
        pose: Pose2,
        time_s: f64,
    ) -> Result<SetpointSample, SampleError> {
        let Some(route) = self.route.as_mut() else {
            return Err(SampleError {
                sample: "pose",
                field: "route (the route variant has no route memory)",
                value: 0.0,
            });
        };
        let position = Vec2::new(pose.x_m, pose.y_m);
        let body_m = self.config.body_radius_m;
        if let Some(sensed) = self.sensed.as_mut() {
            if let Some(scan) = scan {
                sensed.take_scan(scan, input.pose.into());
                route.take_scan(scan, input.pose.into());
            }
            // The obstacles the scan shows within the repulsion range of the body's surface.
            let range_m = self
                .config
                .apf
                .rho0_m
                .min(self.config.route.repulsion_range_m)
                + body_m;
            let found = sensed.grid.query(position, range_m, &mut sensed.buffer);
            self.cycle_obstacles.clear();
            self.cycle_obstacles
                .extend_from_slice(&sensed.buffer[..found.len]);
        } else {
            refresh_cycle_obstacles(&self.config, &mut self.cycle_obstacles, position);
        }
        for o in &mut self.cycle_obstacles {
            o.radius_m += body_m;
        }
        let replanned = match routed {
            Some(r) => route.adopt(r),
            None => route.update(input.header.cycle, position),
        };
        if let Some(reason) = replanned {
            match route.failure() {
                Some(RouteFailure::Unreachable(_)) => self.goals.unreachable(),
                Some(RouteFailure::Grid(_)) => self.goals.fault(),
                // The first route is the one an in-planner memory plans when it is built:
                // the stall window starts with the mission, as there.
                None if reason == ReplanReason::Start => {}
                // A new goal's monitor starts its progress afresh (see `aim_at_current_goal`).
                None if reason == ReplanReason::NewGoal => {}
                // Progress is measured along the route: a new one restarts the stall window.
                None => self.goals.restart_progress(),
            }
        }
        let nearest = nearest_surface(&self.cycle_obstacles, position);
        let free_m = nearest.map_or(f64::INFINITY, |(d, _)| d);
        let (mut virtual_goal, remaining_m) = route.target(&self.config, position, free_m);
        let cycle = input.header.cycle;
        let mut verdict =
            self.goals
                .update_with_progress(pose.x_m, pose.y_m, remaining_m, time_s, cycle);
        // A waypoint reached makes the next goal active in the same cycle: aim at it now.
        if self.aim_at_current_goal() {
            if let Some(route) = self.route.as_mut() {
                virtual_goal = route.target(&self.config, position, free_m).0;
            }
            verdict.state = self.goals.state();
        }
        let resultant = self.route_force(position, pose.theta_rad, virtual_goal, nearest);
        self.finish(input, pose, verdict, resultant)
    }

    /// The route variant's force: the paper's field (Eq. 3-11) with the attraction towards the
    /// route's carrot, and every obstacle's repulsion measured from the body's surface (the
    /// cycle's obstacles carry the body's radius added to theirs) within
    /// `route.repulsion_range_m` of it, so a route through a gap does not graze its sides and
    /// far obstacles do not pull it off the route; the force limited so that one cycle's travel
    /// towards the nearest obstacle stays within half the room left between it and the body
    /// (`apf::force_limit::approach_force_max`).
    fn route_force(
        &mut self,
        position: Vec2,
        heading_rad: f64,
        virtual_goal: Vec2,
        nearest: Option<(f64, Vec2)>,
    ) -> ResultantForce {
        let c = &self.config;
        let per_force_m = c.geometry.wheel_radius_m * c.controller.k_right.max(c.controller.k_left)
            / 2.0
            * c.cycle_s;
        let force_max = nearest.map_or(c.apf.force_max, |(free_m, towards)| {
            let approach = heading_rad.cos() * towards.x + heading_rad.sin() * towards.y;
            apf::force_limit::approach_force_max(c.apf.force_max, free_m, approach, per_force_m)
        });
        let apf = ApfParams {
            rho0_m: c.apf.rho0_m.min(c.route.repulsion_range_m),
            force_max,
            ..c.apf
        };
        let resultant = resultant_force(
            &apf,
            c.vortex,
            position,
            virtual_goal,
            &self.cycle_obstacles,
        );
        self.route_force_max = apf.force_max;
        resultant
    }

    /// A sensed planner's last scan, older than the bound, is refused (not latched).
    fn refuse_a_stale_scan(&self, input: &PoseEstimate) -> Result<(), SampleError> {
        let Some(sensed) = &self.sensed else {
            return Ok(());
        };
        let cycle = input.header.cycle;
        let age = sensed
            .scan_cycle
            .map_or(cycle.saturating_add(1), |c| cycle.saturating_sub(c));
        if age > self.config.max_scan_age_cycles {
            return Err(SampleError {
                sample: "scan",
                field: STALE_SCAN_FIELD,
                value: age as f64,
            });
        }
        Ok(())
    }

    /// The force from the obstacles the planner was told (the paper's setting).
    fn known_force(&mut self, position: Vec2, distance_m: f64, time_s: f64) -> ResultantForce {
        let (apf, vortex, goal) = (self.config.apf, self.config.vortex, self.config.goal);
        let obstacles: &[Obstacle] =
            if self.config.walls.is_empty() && self.config.polygons.is_empty() {
                &self.config.obstacles
            } else {
                refresh_cycle_obstacles(&self.config, &mut self.cycle_obstacles, position);
                &self.cycle_obstacles
            };
        // The escape variant only changes the vortex field, so without one it is the paper's.
        if self.config.variant == PlannerVariant::Escape && vortex {
            self.escape
                .force(&self.config, obstacles, position, distance_m, time_s)
        } else {
            resultant_force(&apf, vortex, position, goal, obstacles)
        }
    }

    /// The limited force, the wheel speeds and the output sample of a cycle.
    fn finish(
        &mut self,
        input: &PoseEstimate,
        pose: Pose2,
        verdict: apf::MissionVerdict,
        resultant: ResultantForce,
    ) -> Result<SetpointSample, SampleError> {
        let c = &self.config;
        let force = limit_force(resultant.force, c.apf.force_max.min(self.route_force_max));
        let wheels = if verdict.state == MissionState::Driving {
            wheel_speeds_from_force(&c.controller, &c.geometry, force, pose.theta_rad)
        } else {
            WheelSpeeds::ZERO
        };
        let out = SetpointSample {
            header: input.header,
            wheels: wheels.into(),
            force_x: force.x,
            force_y: force.y,
            input_pose: pose.into(),
            distance_to_goal_m: verdict.distance_to_goal_m,
            state: verdict.state as u32,
            vortex_active: resultant.vortex_active as u32,
        };
        // Parameters that pass validation can still overflow (a gain of 1e308): the planner
        // never publishes a non-finite speed. It latches a fault, and its runner publishes the
        // explicit stop in place of this output.
        if let Err(e) = out.check() {
            self.goals.fault();
            return Err(e);
        }
        Ok(out)
    }

    /// What is sent in place of a refused input: a stop. A stale scan's stop keeps the
    /// mission's state (the planner plans again on a fresh scan); any other refusal is the
    /// latched fault's [`Self::stop_sample`].
    pub fn fallback(&self, error: &SampleError, input: &PoseEstimate) -> SetpointSample {
        if error.sample == "scan" && error.field == STALE_SCAN_FIELD {
            SetpointSample {
                state: self.goals.state() as u32,
                ..self.stop_sample(input)
            }
        } else {
            self.stop_sample(input)
        }
    }

    /// The explicit stop sent in place of a refused input.
    pub fn stop_sample(&self, input: &PoseEstimate) -> SetpointSample {
        SetpointSample {
            header: input.header,
            state: MissionState::Fault as u32,
            distance_to_goal_m: -1.0,
            ..Default::default()
        }
    }
}

impl PlannerStage {
    /// [`Self::step_sensed`] as a stage outcome: a refused pose or scan still produces an
    /// explicit stop, as [`Stage::step`] does.
    pub fn step_sensed_outcome(
        &mut self,
        input: &PoseEstimate,
        scan: &ScanSample,
    ) -> StepOutcome<SetpointSample> {
        match self.step_sensed(input, scan) {
            Ok(s) => StepOutcome::Publish(s),
            Err(error) => StepOutcome::Refused {
                error,
                fallback: Some(self.fallback(&error, input)),
            },
        }
    }
}

impl Stage for PlannerStage {
    type Input = PoseEstimate;
    type Output = SetpointSample;
    const RECEIVED: Option<Stamp> = Some(Stamp::PlannerReceived);
    const PUBLISHED: Option<Stamp> = Some(Stamp::PlannerPublished);

    fn step(&mut self, input: &PoseEstimate) -> StepOutcome<SetpointSample> {
        match PlannerStage::step(self, input) {
            Ok(s) => StepOutcome::Publish(s),
            // A refused pose still produces an explicit stop for the link.
            Err(error) => StepOutcome::Refused {
                error,
                fallback: Some(self.fallback(&error, input)),
            },
        }
    }
}

impl SideStage for PlannerStage {
    type Side = ScanSample;

    fn step_with_side(
        &mut self,
        input: &PoseEstimate,
        scan: &ScanSample,
    ) -> StepOutcome<SetpointSample> {
        self.step_sensed_outcome(input, scan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::Header;
    use shared_types::PoseSample;

    fn pose_at(cycle: u64, x_m: f64, y_m: f64) -> PoseEstimate {
        let pose = shared_types::PoseSample {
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

    /// With a gain at 1e308 the force overflows: the planner refuses its own output (naming the
    /// field and value), latches a fault and stops, instead of publishing NaN wheel speeds.
    #[test]
    fn an_overflowing_force_becomes_a_fault_and_a_stop() {
        let mut scenario = Scenario::paper();
        scenario.apf.xi = 1e308;
        let config = PlannerConfig::from_scenario(&scenario, true, 0.48);
        let mut planner = PlannerStage::new(config, &scenario);
        let e = planner
            .step(&pose_at(1, 0.0, 0.0))
            .expect_err("non-finite speeds are refused");
        assert_eq!(e.sample, "setpoint");
        assert!(e.field.starts_with("wheels."), "{e}");
        assert!(!e.value.is_finite());
        let stop = planner.stop_sample(&pose_at(1, 0.0, 0.0));
        assert_eq!(stop.mission_state(), Some(MissionState::Fault));
        assert_eq!(stop.wheels.right_rad_s, 0.0);
        // The fault is latched: later cycles command a stop, never a drive.
        let later = planner.step(&pose_at(2, 0.1, 0.0)).expect("a stop");
        assert_eq!(later.mission_state(), Some(MissionState::Fault));
        assert_eq!(later.wheels.right_rad_s, 0.0);
        assert_eq!(later.wheels.left_rad_s, 0.0);
    }

    /// A wall 0.3 m to the robot's left (y = 0.3), goal straight ahead.
    fn scenario(perception: &str) -> Scenario {
        let text = format!(
            "perception = \"{perception}\"\n[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 2\ny_m = 0\n\
             [[walls]]\nfrom = [-1, 0.3]\nto = [3, 0.3]\nthickness_m = 0\n\
             [[circles]]\ncentre = [1, -0.5]\nradius_m = 0.1\n[apf]\nrho0_m = 0.5\n"
        );
        Scenario::parse(&text, "t").expect("valid").0
    }

    fn force_at(s: &Scenario, x_m: f64) -> (Vec2, SetpointSample) {
        let config = PlannerConfig::from_scenario(s, false, 0.48);
        let mut planner = PlannerStage::new(config, s);
        let input = PoseEstimate {
            pose: PoseSample {
                x_m,
                y_m: 0.0,
                theta_rad: 0.0,
            },
            ..Default::default()
        };
        let out = planner.step(&input).expect("valid input");
        (Vec2::new(out.force_x, out.force_y), out)
    }

    #[test]
    fn known_walls_repel_from_their_nearest_point_and_circles_are_obstacles() {
        let s = scenario("known");
        let config = PlannerConfig::from_scenario(&s, true, 0.48);
        assert_eq!(config.obstacles.len(), 1, "the circle");
        assert_eq!(config.walls.len(), 1);
        // At x = 0 only the wall is within rho0: the force points away from it (down), and
        // equals the field of a point obstacle at (0, 0.3).
        let (f, _) = force_at(&s, 0.0);
        assert!(f.y < 0.0, "{f:?}");
        let point = [Obstacle {
            x_m: 0.0,
            y_m: 0.3,
            radius_m: 0.0,
        }];
        let expected = resultant_force(&s.apf, false, Vec2::zeros(), Vec2::new(2.0, 0.0), &point);
        let expected = limit_force(expected.force, s.apf.force_max);
        assert!((f - expected).norm() < 1e-12, "{f:?} vs {expected:?}");
        // The nearest point follows the robot along the wall: the same push at x = 1.5.
        let (g, _) = force_at(&s, 1.5);
        assert!(g.y < 0.0, "{g:?}");
    }

    #[test]
    fn a_sensed_world_is_not_told_to_the_planner() {
        let s = scenario("sensed");
        let config = PlannerConfig::from_scenario(&s, true, 0.48);
        assert!(config.obstacles.is_empty() && config.walls.is_empty());
        let (f, out) = force_at(&s, 0.0);
        assert!(f.y.abs() < 1e-12 && f.x > 0.0, "pure attraction: {f:?}");
        assert_eq!(out.vortex_active, 0);
    }

    /// The sensed planner on a noiseless scan of the wall at y = 0.3: the points go into the
    /// world with the odometry pose of the scan's time, the field is evaluated at the predicted
    /// pose, and the push matches the known planner's (the wall's nearest point as the obstacle)
    /// there, up to the beams' spacing.
    #[test]
    fn a_scanned_wall_pushes_as_the_known_wall_at_the_predicted_pose() {
        let s = scenario("sensed");
        let mut sensor = crate::SensorStage::new(
            world::SensorSettings {
                beams: 1024,
                noise_std_m: 0.0,
                ..Default::default()
            },
            s.world(),
        );
        let scan = sensor.scan_from(Pose2::new(0.0, 0.0, 0.0));
        let at = |x_m: f64| PoseSample {
            x_m,
            y_m: 0.0,
            theta_rad: 0.0,
        };
        let input = PoseEstimate {
            pose: at(0.0),
            predicted: at(0.2),
            use_predicted: 1,
            ..Default::default()
        };
        let config = PlannerConfig::from_scenario(&s, false, 0.48);
        let mut planner = PlannerStage::new(config, &s);
        assert!(planner.is_sensed());
        let out = planner.step_sensed(&input, &scan).expect("valid");
        assert_eq!(out.input_pose, at(0.2));
        let sensed = Vec2::new(out.force_x, out.force_y);
        let (known, _) = force_at(&scenario("known"), 0.2);
        assert!(sensed.y < 0.0, "pushed away from the wall: {sensed:?}");
        assert!(
            (sensed - known).norm() < 0.02 * known.norm(),
            "{sensed:?} vs {known:?}"
        );
        // Without a new scan the points stay where they were seen (world frame).
        let again = planner.step(&input).expect("valid");
        assert_eq!((again.force_x, again.force_y), (out.force_x, out.force_y));
        // A scan with a NaN range latches a fault and stops.
        let mut bad = scan;
        bad.ranges_m[3] = f32::NAN;
        let e = planner.step_sensed(&input, &bad).expect_err("refused");
        assert_eq!((e.sample, e.field), ("scan", "ranges_m"));
        let later = planner.step_sensed(&input, &scan).expect("a stop");
        assert_eq!(later.mission_state(), Some(MissionState::Fault));
        assert_eq!(later.wheels.left_rad_s, 0.0);
    }

    /// A frozen sensor: the last scan serves the bound's cycles, then each cycle is refused
    /// with a stop that keeps the mission driving, until a fresh scan resumes the planning.
    #[test]
    fn a_scan_older_than_the_bound_is_refused_with_a_stop_until_a_fresh_one() {
        let s = scenario("sensed");
        let mut sensor = crate::SensorStage::new(world::SensorSettings::default(), s.world());
        let scan_at = |sensor: &mut crate::SensorStage, cycle: u64| {
            let mut scan = sensor.scan_from(Pose2::new(0.0, 0.0, 0.0));
            scan.header.cycle = cycle;
            scan
        };
        let config = PlannerConfig::from_scenario(&s, true, 0.48);
        assert_eq!(config.max_scan_age_cycles, DEFAULT_MAX_SCAN_AGE_CYCLES);
        let mut planner = PlannerStage::new(config, &s);
        let first = scan_at(&mut sensor, 0);
        let out = planner.step_sensed(&pose_at(0, 0.0, 0.0), &first);
        assert!(out.expect("planned").wheels.right_rad_s != 0.0);
        for cycle in 1..=DEFAULT_MAX_SCAN_AGE_CYCLES {
            let out = Stage::step(&mut planner, &pose_at(cycle, 0.0, 0.0));
            assert!(matches!(out, StepOutcome::Publish(_)), "cycle {cycle}");
        }
        let stale = DEFAULT_MAX_SCAN_AGE_CYCLES + 1;
        match Stage::step(&mut planner, &pose_at(stale, 0.0, 0.0)) {
            StepOutcome::Refused {
                error,
                fallback: Some(stop),
            } => {
                assert_eq!((error.sample, error.value), ("scan", stale as f64));
                assert!(error.to_string().contains("max_scan_age_cycles"), "{error}");
                assert_eq!(stop.wheels.right_rad_s, 0.0);
                assert_eq!(stop.wheels.left_rad_s, 0.0);
                assert_eq!(stop.mission_state(), Some(MissionState::Driving));
            }
            _ => panic!("a stale scan is planned on"),
        }
        let fresh = scan_at(&mut sensor, stale + 1);
        let out = planner.step_sensed(&pose_at(stale + 1, 0.0, 0.0), &fresh);
        let out = out.expect("planned again");
        assert_eq!(out.mission_state(), Some(MissionState::Driving));
        assert!(out.wheels.right_rad_s != 0.0);
    }

    #[test]
    fn a_known_planner_needs_no_scan() {
        let s = scenario("known");
        let mut planner = PlannerStage::new(PlannerConfig::from_scenario(&s, true, 0.48), &s);
        let out = Stage::step(&mut planner, &pose_at(100, 0.0, 0.0));
        assert!(matches!(out, StepOutcome::Publish(_)));
    }
}
