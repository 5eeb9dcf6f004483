//! The sink runners: subscribe to every service and hand each sample to a [`SampleSink`] (the
//! logger, the bridges). [`run_sink_after_cycle`] reads once per cycle, woken by the cycle
//! report, and adds nothing to the cycle's path; [`run_sink`] is woken by every sample (one
//! `ppoll` over all the listeners), for a sink that something waits on (a bridge feeding a
//! remote stage). Both wake on a tick as well.

use crate::{Bus, Clock, FdWaiter, Input, RuntimeError, Termination, Unnotified};
use shared_types::{
    Command, CycleReport, GoalSample, GoalStatusSample, MapSample, PoseEstimate, RouteSample,
    Sample, ScanSample, SetpointSample, Telemetry,
};
use std::error::Error;
use std::time::Duration;

/// Where a sink runner's samples go.
pub trait SampleSink {
    /// One sample of the service `T::SERVICE`, received at `now_ns`.
    fn record<T: Sample + serde::Serialize>(
        &mut self,
        sample: &T,
        now_ns: u64,
    ) -> Result<(), Box<dyn Error>>;
    /// After every wake-up (samples or the tick), once all pending samples were recorded.
    fn after_wake(&mut self, now_ns: u64) -> Result<(), Box<dyn Error>>;
}

/// An input on every service, in the order the sink sees them.
pub struct AllInputs {
    telemetry: Input<Telemetry>,
    pose: Input<PoseEstimate>,
    setpoint: Input<SetpointSample>,
    report: Input<CycleReport>,
    command: Input<Command>,
    scan: Input<ScanSample>,
    /// Goal requests and statuses, and the route variant's routes and maps: read when
    /// something else woke the sink (nobody waits on them).
    goal: Unnotified<GoalSample>,
    goal_status: Unnotified<GoalStatusSample>,
    route: Unnotified<RouteSample>,
    map: Unnotified<MapSample>,
}

impl AllInputs {
    /// Subscribes to every service, keeping up to `buffer` unread samples each. Telemetry
    /// last: the launcher starts the link once a reader subscribed to telemetry, so every
    /// other input must be there by then.
    pub fn open(bus: &Bus, buffer: usize) -> Result<Self, RuntimeError> {
        let (pose, setpoint) = (bus.input(buffer)?, bus.input(buffer)?);
        let (report, command, scan) = (bus.input(buffer)?, bus.input(buffer)?, bus.input(buffer)?);
        let (goal, goal_status) = (
            Unnotified::open(bus, buffer)?,
            Unnotified::open(bus, buffer)?,
        );
        let (route, map) = (
            Unnotified::open(bus, buffer)?,
            Unnotified::open(bus, buffer)?,
        );
        Ok(Self {
            telemetry: bus.input(buffer)?,
            pose,
            setpoint,
            report,
            command,
            scan,
            goal,
            goal_status,
            route,
            map,
        })
    }
}

fn drain<T: Sample + serde::Serialize>(
    input: &Input<T>,
    sink: &mut impl SampleSink,
    clock: &impl Clock,
) -> Result<(), Box<dyn Error>> {
    input.clear_events();
    drain_with(|| input.try_take(), sink, clock)
}

fn drain_with<T: Sample + serde::Serialize>(
    take: impl Fn() -> Result<Option<T>, RuntimeError>,
    sink: &mut impl SampleSink,
    clock: &impl Clock,
) -> Result<(), Box<dyn Error>> {
    while let Some(s) = take()? {
        sink.record(&s, clock.now_ns())?;
    }
    Ok(())
}

/// The inputs of a sink that must add nothing to the cycle's path: telemetry, pose and
/// setpoint are read without listeners (their publishers notify one listener fewer each; a
/// listener ahead of the next stage's measurably delayed it, docs/live-view.md),
/// and the sink wakes on the cycle report, which the link publishes once the cycle's setpoint
/// is applied, on a command, or on the tick.
pub struct AfterCycleInputs {
    telemetry: Unnotified<Telemetry>,
    pose: Unnotified<PoseEstimate>,
    setpoint: Unnotified<SetpointSample>,
    scan: Unnotified<ScanSample>,
    goal: Unnotified<GoalSample>,
    goal_status: Unnotified<GoalStatusSample>,
    route: Unnotified<RouteSample>,
    map: Unnotified<MapSample>,
    report: Input<CycleReport>,
    command: Input<Command>,
}

impl AfterCycleInputs {
    /// Subscribes to every service, keeping up to `buffer` unread samples each. Telemetry
    /// last: the launcher starts the link once a reader subscribed to telemetry, and a reader
    /// under SCHED_IDLE on a busy machine opened its later inputs cycles after that (the
    /// Foxglove bridge never saw the first 7 poses of a run).
    pub fn open(bus: &Bus, buffer: usize) -> Result<Self, RuntimeError> {
        let (pose, setpoint) = (
            Unnotified::open(bus, buffer)?,
            Unnotified::open(bus, buffer)?,
        );
        let scan = Unnotified::open(bus, buffer)?;
        let (goal, goal_status) = (
            Unnotified::open(bus, buffer)?,
            Unnotified::open(bus, buffer)?,
        );
        let (route, map) = (
            Unnotified::open(bus, buffer)?,
            Unnotified::open(bus, buffer)?,
        );
        let (report, command) = (bus.input(buffer)?, bus.input(buffer)?);
        Ok(Self {
            telemetry: Unnotified::open(bus, buffer)?,
            pose,
            setpoint,
            scan,
            goal,
            goal_status,
            route,
            map,
            report,
            command,
        })
    }
}

/// As [`run_sink`], but woken only by the cycle report, a command or `tick`: every sample of
/// a cycle reaches the sink once the cycle is over (or within `tick` when no report comes),
/// in the same order as `run_sink` gives them.
pub fn run_sink_after_cycle(
    inputs: &AfterCycleInputs,
    sink: &mut impl SampleSink,
    clock: &impl Clock,
    termination: &Termination,
    tick: Duration,
) -> Result<(), Box<dyn Error>> {
    let tick_ns = tick.as_nanos().min(u128::from(u64::MAX)) as u64;
    let mut waiter = FdWaiter::new();
    loop {
        waiter.clear();
        waiter.add_input(&inputs.report);
        waiter.add_input(&inputs.command);
        waiter.wait(tick_ns)?;
        drain_with(|| inputs.telemetry.try_take(), sink, clock)?;
        drain_with(|| inputs.pose.try_take(), sink, clock)?;
        drain_with(|| inputs.setpoint.try_take(), sink, clock)?;
        drain(&inputs.report, sink, clock)?;
        drain(&inputs.command, sink, clock)?;
        drain_with(|| inputs.scan.try_take(), sink, clock)?;
        drain_with(|| inputs.goal.try_take(), sink, clock)?;
        drain_with(|| inputs.goal_status.try_take(), sink, clock)?;
        drain_with(|| inputs.route.try_take(), sink, clock)?;
        drain_with(|| inputs.map.try_take(), sink, clock)?;
        sink.after_wake(clock.now_ns())?;
        if termination.requested() {
            return Ok(());
        }
    }
}

/// Records until `termination` is requested: waits for any service's event or `tick`, then
/// hands every pending sample to the sink (telemetry, pose, setpoint, cycle report, command, scan,
/// goals, route, map) and calls [`SampleSink::after_wake`].
pub fn run_sink(
    inputs: &AllInputs,
    sink: &mut impl SampleSink,
    clock: &impl Clock,
    termination: &Termination,
    tick: Duration,
) -> Result<(), Box<dyn Error>> {
    let tick_ns = tick.as_nanos().min(u128::from(u64::MAX)) as u64;
    let mut waiter = FdWaiter::new();
    loop {
        waiter.clear();
        waiter.add_input(&inputs.telemetry);
        waiter.add_input(&inputs.pose);
        waiter.add_input(&inputs.setpoint);
        waiter.add_input(&inputs.report);
        waiter.add_input(&inputs.command);
        waiter.add_input(&inputs.scan);
        waiter.wait(tick_ns)?;
        drain(&inputs.telemetry, sink, clock)?;
        drain(&inputs.pose, sink, clock)?;
        drain(&inputs.setpoint, sink, clock)?;
        drain(&inputs.report, sink, clock)?;
        drain(&inputs.command, sink, clock)?;
        drain(&inputs.scan, sink, clock)?;
        drain_with(|| inputs.goal.try_take(), sink, clock)?;
        drain_with(|| inputs.goal_status.try_take(), sink, clock)?;
        drain_with(|| inputs.route.try_take(), sink, clock)?;
        drain_with(|| inputs.map.try_take(), sink, clock)?;
        sink.after_wake(clock.now_ns())?;
        if termination.requested() {
            return Ok(());
        }
    }
}
