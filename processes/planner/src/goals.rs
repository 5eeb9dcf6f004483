//! The planner's goal ports: requests on `goal` taken before each step (all that wait, read
//! without a listener, so a request never wakes the planner: it is taken with the next pose),
//! and every status change published on `goal_status` after it. Nothing here allocates or
//! blocks: the requests are copied out of shared memory and the statuses loaned into it.
//! The route variant's route goes out the same way, after the step and only when it changed
//! (`apfnav/route`), off the setpoint's path, and its map (`apfnav/map`, [`MapPort`]); the
//! other variants open neither port.

use runtime::{Bus, Output, RuntimeError, StepHook, Unnotified};
use shared_types::{GoalSample, GoalState, GoalStatusSample, MapSample, RouteSample};
use stages::PlannerStage;

/// The fewest cycles between two map samples: a scan map changes on most cycles while the robot
/// explores, and a map is up to 25 kB and one pass over the route grid to fill (a known map
/// never changes: it goes out once).
pub const MAP_EVERY_CYCLES: u64 = 5;

/// Requests waiting between two poses: older ones are overwritten (and counted as lost by the
/// requester's statuses never coming).
const REQUEST_BUFFER: usize = 16;

/// What the goal ports counted, in the planner's facts.
#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
pub struct GoalCounters {
    pub goal_requests: u64,
    pub goals_refused: u64,
    pub goal_statuses: u64,
    /// Status changes that found no room in the queue's buffer (none expected).
    pub goal_statuses_lost: u64,
    /// Routes published (the route variant: the first, and one per replan).
    pub routes_published: u64,
    /// Maps published (the route variant: the first cycle's, then when the map changed, at
    /// most every [`MAP_EVERY_CYCLES`]).
    pub maps_published: u64,
}

/// The map's port: a sample filled in place (allocated once) and when the last went out.
pub struct MapPort {
    out: Output<MapSample>,
    sample: Box<MapSample>,
    /// Cycles stepped since the last map, and the route memory's map changes then.
    cycles_since: u64,
    changes: Option<u64>,
}

impl MapPort {
    fn open(bus: &Bus) -> Result<Self, RuntimeError> {
        Ok(Self {
            out: bus.output()?,
            sample: Box::default(),
            cycles_since: 0,
            changes: None,
        })
    }

    /// After a step: the map on the first cycle, then when it changed and at least
    /// [`MAP_EVERY_CYCLES`] cycles after the last. Returns whether one went out.
    fn after_step(&mut self, stage: &PlannerStage, maps: u64) -> Result<bool, RuntimeError> {
        self.cycles_since += 1;
        let Some(memory) = stage.route() else {
            return Ok(false);
        };
        let changes = memory.map_changes();
        let due = match self.changes {
            None => true,
            Some(c) => c != changes && self.cycles_since >= MAP_EVERY_CYCLES,
        };
        let cycle = stage.last_cycle();
        if !due || !stages::fill_map_sample(memory, cycle, &mut self.sample) {
            return Ok(false);
        }
        self.sample.maps = (maps + 1) as u32;
        self.out.publish(*self.sample)?;
        (self.cycles_since, self.changes) = (0, Some(changes));
        Ok(true)
    }
}

pub struct GoalPorts {
    requests: Unnotified<GoalSample>,
    status: Output<GoalStatusSample>,
    route: Option<Output<RouteSample>>,
    map: Option<MapPort>,
    counters: GoalCounters,
}

impl GoalPorts {
    /// `with_route`: the planner follows a route, published when it changes, with its map.
    pub fn open(bus: &Bus, with_route: bool) -> Result<Self, RuntimeError> {
        Ok(Self {
            requests: bus.unnotified(REQUEST_BUFFER)?,
            status: bus.output()?,
            route: if with_route {
                Some(bus.output()?)
            } else {
                None
            },
            map: if with_route {
                Some(MapPort::open(bus)?)
            } else {
                None
            },
            counters: GoalCounters::default(),
        })
    }

    fn publish(&mut self, stage: &mut PlannerStage) -> Result<(), RuntimeError> {
        let mut result = Ok(());
        let (status, counters) = (&mut self.status, &mut self.counters);
        counters.goal_statuses_lost = stage.take_goal_changes(|c| {
            if c.state == GoalState::Refused as u32 {
                counters.goals_refused += 1;
            }
            counters.goal_statuses += 1;
            if result.is_ok() {
                result = status.publish(*c).map(|_| ());
            }
        });
        result
    }
}

impl StepHook<PlannerStage> for GoalPorts {
    type Counters = GoalCounters;

    fn before_step(&mut self, stage: &mut PlannerStage) -> Result<(), RuntimeError> {
        while let Some(g) = self.requests.try_take()? {
            self.counters.goal_requests += 1;
            stage.request_goal(&g);
            // After each request: one request's changes always fit the queue's buffer.
            self.publish(stage)?;
        }
        Ok(())
    }

    fn after_step(&mut self, stage: &mut PlannerStage) -> Result<(), RuntimeError> {
        self.publish(stage)?;
        if let Some(out) = self.route.as_mut() {
            if let Some(route) = stage.take_route_sample() {
                out.publish(route)?;
                self.counters.routes_published += 1;
            }
        }
        if let Some(map) = self.map.as_mut() {
            if map.after_step(stage, self.counters.maps_published)? {
                self.counters.maps_published += 1;
            }
        }
        Ok(())
    }

    fn counters(&self) -> GoalCounters {
        self.counters
    }
}
