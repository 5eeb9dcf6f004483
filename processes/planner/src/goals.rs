//! The planner's goal ports: requests on `goal`, taken between cycles (a request wakes the
//! planner, which takes every one waiting and publishes their statuses at once, so the next
//! pose's step plans to the new goal and nothing is looked for on the cycle's path), and
//! every status change published on `goal_status` after each step. Nothing here allocates or
//! blocks: the requests are copied out of shared memory and the statuses loaned into it.
//! The route variant's route goes out the same way, after the step and only when it changed
//! (`apfnav/route`), off the setpoint's path, and its map (`apfnav/map`, [`MapPort`]); the
//! other variants open neither port.

use runtime::{Bus, Input, MapPort, Output, RuntimeError, StepHook};
use shared_types::{GoalSample, GoalState, GoalStatusSample, RouteSample};
use stages::PlannerStage;
use std::borrow::BorrowMut;

/// Requests waiting for the planner to take them: older ones are overwritten (and counted as
/// lost by the requester's statuses never coming).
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
    /// most every [`runtime::MAP_EVERY_CYCLES`]).
    pub maps_published: u64,
}

pub struct GoalPorts {
    requests: Input<GoalSample>,
    status: Output<GoalStatusSample>,
    route: Option<Output<RouteSample>>,
    map: Option<MapPort>,
    counters: GoalCounters,
}

impl GoalPorts {
    /// `with_route`: the planner follows a route, published when it changes, with its map.
    pub fn open(bus: &Bus, with_route: bool) -> Result<Self, RuntimeError> {
        Ok(Self {
            requests: bus.input(REQUEST_BUFFER)?,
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

// The planner as it is (it plans its own route, if any) or following the route process's
// routes (`stages::FollowingPlanner`): the goal ports are the same.
impl<S: runtime::Stage + BorrowMut<PlannerStage>> StepHook<S> for GoalPorts {
    type Counters = GoalCounters;

    fn beside(&self) -> Option<&runtime::Listener> {
        Some(self.requests.listener())
    }

    fn between_cycles(&mut self, stage: &mut S) -> Result<(), RuntimeError> {
        let stage: &mut PlannerStage = stage.borrow_mut();
        while let Some(g) = self.requests.try_take()? {
            self.counters.goal_requests += 1;
            stage.request_goal(&g);
            // After each request: one request's changes always fit the queue's buffer.
            self.publish(stage)?;
        }
        Ok(())
    }

    fn after_step(&mut self, stage: &mut S) -> Result<(), RuntimeError> {
        let stage: &mut PlannerStage = stage.borrow_mut();
        self.publish(stage)?;
        if let Some(out) = self.route.as_mut() {
            if let Some(route) = stage.take_route_sample() {
                out.publish(route)?;
                self.counters.routes_published += 1;
            }
        }
        if let Some(map) = self.map.as_mut() {
            map.after_step(stage.route(), stage.last_cycle())?;
            self.counters.maps_published = map.published();
        }
        Ok(())
    }

    fn counters(&self) -> GoalCounters {
        self.counters
    }
}
