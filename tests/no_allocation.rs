//! Heap allocations per cycle on the odometry, planner, range-sensor and link paths, counted by a global
//! allocator over 1,000 cycles after a warm-up.
//!
//! Our code allocates nothing per cycle: the steps, the simulated link's cycle, the runner's
//! stamping, receive (in place), notify and wait. iceoryx2 0.10's publisher does one small
//! allocation inside each loan/send (measured here: exactly one per publish, none in notify,
//! receive or the listener wait); the second test bounds the total by it, so one allocation of
//! ours per cycle fails it.

use mission::MissionOptions;
use runtime::{run_side_stage, run_stage, Bus, MonotonicClock, Termination, WaitStrategy};
use scenario::Scenario;
use shared_types::{
    GoalMode, GoalSample, GoalSource, GoalState, PoseEstimate, ScanSample, SetpointSample,
    Telemetry,
};
use stages::OdometryStage;
use stages::PlannerStage;
use stages::SimMicrocontroller;
use stages::{SensorStage, Stage, StepOutcome};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::time::Duration;

struct Counting;

// Per thread, so tests running in parallel do not count each other.
thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn counting(on: bool) {
    COUNTING.with(|c| c.set(on));
}

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

fn note_allocation() {
    if COUNTING.with(Cell::get) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_allocation();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_allocation();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations counted over `counted` in-process cycles (link, odometry, planner) of
/// `scenario`, after `warm_up` uncounted ones; `check` sees the planner as built.
fn cycle_allocations(
    scenario: &Scenario,
    opts: &MissionOptions,
    warm_up: usize,
    counted: usize,
    check: impl FnOnce(&PlannerStage),
) -> u64 {
    let mut mcu = SimMicrocontroller::new(opts.sim_config(scenario));
    let mut odometry = OdometryStage::new(opts.odometry_config(scenario));
    let mut planner = PlannerStage::new(opts.planner_config(scenario), scenario);
    check(&planner);
    let mut cycle = |count: bool| {
        counting(count);
        let t = mcu.run_cycle();
        let p = odometry.step(&t).expect("finite telemetry");
        let s = planner.step(&p).expect("finite pose");
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
    };
    for _ in 0..warm_up {
        cycle(false);
    }
    let before = allocations();
    for _ in 0..counted {
        cycle(true);
    }
    allocations() - before
}

#[test]
fn the_steps_allocate_nothing() {
    let scenario = Scenario::paper();
    let allocated = cycle_allocations(&scenario, &MissionOptions::EXPERIMENT_2, 50, 1000, |_| {});
    assert_eq!(allocated, 0);
}

/// The route variant's cycle (carrot, body-aware field, approach limit) on a world of walls:
/// the route is planned when the planner is built; following it allocates nothing.
#[test]
fn the_route_steps_allocate_nothing() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/u_trap.toml");
    let (scenario, _) = Scenario::load(&path).expect("u_trap.toml");
    let opts = MissionOptions {
        planner: apf::PlannerSettings {
            variant: apf::PlannerVariant::Route,
            ..MissionOptions::EXPERIMENT_2.planner
        },
        ..MissionOptions::EXPERIMENT_2
    };
    let allocated = cycle_allocations(&scenario, &opts, 5, 60, |planner| {
        assert!(planner.route_waypoints().len() >= 2, "a route was planned");
    });
    assert_eq!(allocated, 0);
}

/// The goal queue on the planner's path: the tour's waypoints reached one after another, and
/// run-time requests (accepted, preempting, refused) taken between cycles, their statuses
/// handed on: nothing allocates.
#[test]
fn waypoints_and_goal_requests_allocate_nothing() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/waypoints.toml");
    let (scenario, _) = Scenario::load(&path).expect("waypoints.toml");
    let opts = MissionOptions::EXPERIMENT_2;
    let mut mcu = SimMicrocontroller::new(opts.sim_config(&scenario));
    let mut odometry = OdometryStage::new(opts.odometry_config(&scenario));
    let mut planner = PlannerStage::new(opts.planner_config(&scenario), &scenario);
    let mut statuses = 0u64;
    let mut reached = 0u64;
    let mut cycle = |planner: &mut PlannerStage, count: bool, requests: &[GoalSample]| {
        counting(count);
        for g in requests {
            planner.request_goal(g);
        }
        let t = mcu.run_cycle();
        let p = odometry.step(&t).expect("finite telemetry");
        let s = planner.step(&p).expect("finite pose");
        planner.take_goal_changes(|c| {
            statuses += 1;
            reached += u64::from(c.state == GoalState::Reached as u32);
        });
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
    };
    for _ in 0..5 {
        cycle(&mut planner, false, &[]);
    }
    let before = allocations();
    // The tour's first three waypoints (reached by cycle 90 in process).
    for _ in 0..90 {
        cycle(&mut planner, true, &[]);
    }
    let request = |id: u64, mode: GoalMode, x_m: f64| GoalSample {
        id,
        source: GoalSource::CommandLine as u32,
        mode: mode as u32,
        x_m,
        y_m: 1.0,
        ..GoalSample::default()
    };
    let mut id = 100;
    for i in 0..40u64 {
        // Now and then a burst: goals queued behind the active one, all preempted by the
        // last, every change waiting to be handed on; and a refused one.
        let mut burst = [GoalSample::default(); 9];
        for (k, g) in burst.iter_mut().enumerate() {
            id += 1;
            let mode = if k == 8 {
                GoalMode::Replace
            } else {
                GoalMode::Append
            };
            *g = request(id, mode, 0.5 + 0.01 * k as f64);
        }
        let requests: &[GoalSample] = match i % 10 {
            0 => &burst,
            5 => &[request(7, GoalMode::Replace, f64::NAN)],
            _ => &[],
        };
        cycle(&mut planner, true, requests);
    }
    assert_eq!(allocations() - before, 0);
    assert!(reached >= 3, "the waypoints were reached: {reached}");
    assert!(statuses >= 3 + 4 * 2 + 4, "statuses: {statuses}");
}

/// Publishes per cycle through the real services: telemetry, pose, setpoint.
const PUBLISHES_PER_CYCLE: u64 = 3;

#[test]
fn a_pipeline_cycle_allocates_only_inside_iceoryx2_send() {
    let scenario = Scenario::paper();
    let opts = MissionOptions::EXPERIMENT_2;
    let ns = format!("alloc{}", std::process::id());
    let bus = Bus::open(&ns, "alloc-test").expect("bus");
    let mut telemetry_out = bus.output::<Telemetry>().expect("telemetry out");
    let telemetry_in = bus.input::<Telemetry>(16).expect("telemetry in");
    let mut pose_out = bus.output::<PoseEstimate>().expect("pose out");
    let pose_in = bus.input::<PoseEstimate>(16).expect("pose in");
    let mut setpoint_out = bus.output::<SetpointSample>().expect("setpoint out");
    let setpoint_in = bus.input::<SetpointSample>(16).expect("setpoint in");
    let mut mcu = SimMicrocontroller::new(opts.sim_config(&scenario));
    let mut odometry = OdometryStage::new(opts.odometry_config(&scenario));
    let mut planner = PlannerStage::new(opts.planner_config(&scenario), &scenario);
    let termination = Termination::manual();
    let clock = MonotonicClock;

    let mut cycle = |count: bool| {
        counting(count);
        telemetry_out.publish(mcu.run_cycle()).expect("publish");
        run_stage(
            &mut odometry,
            &telemetry_in,
            &mut pose_out,
            WaitStrategy::Event,
            &clock,
            &termination,
            Some(1),
            |_| {},
        )
        .expect("odometry");
        run_stage(
            &mut planner,
            &pose_in,
            &mut setpoint_out,
            WaitStrategy::Event,
            &clock,
            &termination,
            Some(1),
            |_| {},
        )
        .expect("planner");
        let s = setpoint_in
            .try_take()
            .expect("receive")
            .expect("a setpoint came back");
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
    };
    for _ in 0..50 {
        cycle(false);
    }
    let before = allocations();
    for _ in 0..1000 {
        cycle(true);
    }
    let counted = allocations() - before;
    drop((
        telemetry_out,
        telemetry_in,
        pose_out,
        pose_in,
        setpoint_out,
        setpoint_in,
        bus,
    ));
    // Nothing of this test's namespace may stay in /dev/shm.
    let _ = Bus::remove_namespace_segment(&ns);
    eprintln!("{counted} allocations in 1,000 pipeline cycles");
    // At most iceoryx2's one per publish (exactly one per publish was measured each time here);
    // one allocation of ours per cycle would push it past the bound.
    assert!(
        counted <= 1000 * PUBLISHES_PER_CYCLE,
        "{counted} heap allocations in 1,000 cycles"
    );
}

/// The sensed room-door scenario (walls all round, 360 beams).
fn sensed_scenario() -> Scenario {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/room_door_sensed.toml");
    Scenario::load(&path).expect("room_door_sensed.toml").0
}

#[test]
fn the_sensed_steps_allocate_nothing() {
    let scenario = sensed_scenario();
    let opts = MissionOptions::EXPERIMENT_2;
    let mut mcu = SimMicrocontroller::new(opts.sim_config(&scenario));
    let mut sensor = SensorStage::new(scenario.sensor, scenario.world());
    let mut odometry = OdometryStage::new(opts.odometry_config(&scenario));
    let mut planner = PlannerStage::new(opts.planner_config(&scenario), &scenario);
    assert!(planner.is_sensed());
    let mut cycle = |count: bool| {
        counting(count);
        let t = mcu.run_cycle();
        let scan = sensor.step(&t).expect("a simulated robot");
        let p = odometry.step(&t).expect("finite telemetry");
        let s = planner
            .step_sensed(&p, &scan)
            .expect("finite pose and scan");
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
        scan
    };
    for _ in 0..50 {
        cycle(false);
    }
    let before = allocations();
    let mut returns = 0;
    for _ in 0..1000 {
        let scan = cycle(true);
        returns += scan.ranges().iter().filter(|&&r| scan.is_return(r)).count();
    }
    assert_eq!(allocations() - before, 0);
    assert!(
        returns > 100_000,
        "the scans saw the walls: {returns} returns"
    );
}

/// The route variant on a sensed world: each scan into the log-odds map, the checks of the
/// route ahead, and the replans they call for (u_trap_sensed replans several times on the way
/// round), over the whole mission from its first cycle, allocate nothing: the planner sized its
/// map, search and route buffers when it was built. Filling the map sample after each step
/// (what the planner process publishes on `apfnav/map`) allocates nothing either.
#[test]
fn the_sensed_route_steps_and_their_replans_allocate_nothing() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/u_trap_sensed.toml");
    let (scenario, _) = Scenario::load(&path).expect("u_trap_sensed.toml");
    let opts = MissionOptions {
        planner: apf::PlannerSettings {
            variant: apf::PlannerVariant::Route,
            ..MissionOptions::EXPERIMENT_2.planner
        },
        ..MissionOptions::EXPERIMENT_2
    };
    let mut mcu = SimMicrocontroller::new(opts.sim_config(&scenario));
    let mut sensor = SensorStage::new(scenario.sensor, scenario.world());
    let mut odometry = OdometryStage::new(opts.odometry_config(&scenario));
    let mut planner = PlannerStage::new(opts.planner_config(&scenario), &scenario);
    let planner_replans_at_start = planner.route().map_or(0, stages::RouteMemory::replans);
    // The map sample the planner's hook fills after each step, in place.
    let mut map = Box::<shared_types::MapSample>::default();
    let mut cycle = |count: bool| {
        counting(count);
        let t = mcu.run_cycle();
        let scan = sensor.step(&t).expect("a simulated robot");
        let p = odometry.step(&t).expect("finite telemetry");
        let s = planner
            .step_sensed(&p, &scan)
            .expect("finite pose and scan");
        let memory = planner.route().expect("the route variant");
        assert!(stages::fill_map_sample(memory, p.header.cycle, &mut map));
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
        (s, planner.route().map_or(0, stages::RouteMemory::replans))
    };
    let replans_before = planner_replans_at_start;
    let before = allocations();
    let mut last = None;
    for _ in 0..200 {
        let (s, replans) = cycle(true);
        last = Some((s.mission_state(), replans));
        if s.mission_state() != Some(shared_types::MissionState::Driving) {
            break;
        }
    }
    assert_eq!(allocations() - before, 0);
    let (state, replans) = last.expect("cycles ran");
    assert_eq!(state, Some(shared_types::MissionState::GoalReached));
    assert!(
        replans > replans_before,
        "replans while counted: {replans_before} then {replans}"
    );
}

/// The route as a process of its own (the `[route]` slot), in process: the route stage maps
/// each scan, checks the route ahead and replans, then hands the pose, the scan and the route in
/// force to the planner that follows it; over the whole sensed mission from its first cycle,
/// neither step allocates (the route stage sized its buffers when it was built, the follower
/// has room for the longest route a sample carries).
#[test]
fn the_route_stage_and_its_following_planner_allocate_nothing() {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/u_trap_sensed.toml");
    let (scenario, _) = Scenario::load(&path).expect("u_trap_sensed.toml");
    let opts = MissionOptions {
        planner: apf::PlannerSettings {
            variant: apf::PlannerVariant::Route,
            ..MissionOptions::EXPERIMENT_2.planner
        },
        ..MissionOptions::EXPERIMENT_2
    };
    let mut mcu = SimMicrocontroller::new(opts.sim_config(&scenario));
    let mut sensor = SensorStage::new(scenario.sensor, scenario.world());
    let mut odometry = OdometryStage::new(opts.odometry_config(&scenario));
    let config = opts.planner_config(&scenario);
    let mut route = stages::RouteStage::new(&config, &scenario);
    let mut planner = stages::FollowingPlanner::new(config, &scenario);
    let replans_at_start = route.counters().replans;
    let mut cycle = |count: bool| {
        counting(count);
        let t = mcu.run_cycle();
        let scan = sensor.step(&t).expect("a simulated robot");
        let p = odometry.step(&t).expect("finite telemetry");
        let routed = match stages::SideStage::step_with_side(&mut route, &p, &scan) {
            StepOutcome::Publish(r) => r,
            StepOutcome::Refused { error, .. } => panic!("refused: {error}"),
        };
        let _ = route.take_new_route();
        let s = match Stage::step(&mut planner, &routed) {
            StepOutcome::Publish(s) => s,
            StepOutcome::Refused { error, .. } => panic!("refused: {error}"),
        };
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
        (s, route.counters().replans)
    };
    let before = allocations();
    let mut last = None;
    for _ in 0..200 {
        let (s, replans) = cycle(true);
        last = Some((s.mission_state(), replans));
        if s.mission_state() != Some(shared_types::MissionState::Driving) {
            break;
        }
    }
    assert_eq!(allocations() - before, 0);
    let (state, replans) = last.expect("cycles ran");
    assert_eq!(state, Some(shared_types::MissionState::GoalReached));
    assert!(
        replans > replans_at_start,
        "replans while counted: {replans_at_start} then {replans}"
    );
}

/// Publishes per sensed cycle: telemetry, scan, pose, setpoint.
const SENSED_PUBLISHES_PER_CYCLE: u64 = 4;

#[test]
fn a_sensed_pipeline_cycle_allocates_only_inside_iceoryx2_send() {
    let scenario = sensed_scenario();
    let opts = MissionOptions::EXPERIMENT_2;
    let ns = format!("allocsensed{}", std::process::id());
    let bus = Bus::open(&ns, "alloc-test").expect("bus");
    let mut telemetry_out = bus.output::<Telemetry>().expect("telemetry out");
    let telemetry_in_sensor = bus.input::<Telemetry>(16).expect("telemetry in");
    let telemetry_in = bus.input::<Telemetry>(16).expect("telemetry in");
    let mut scan_out = bus.output::<ScanSample>().expect("scan out");
    let scan_in = bus.input::<ScanSample>(16).expect("scan in");
    let mut pose_out = bus.output::<PoseEstimate>().expect("pose out");
    let pose_in = bus.input::<PoseEstimate>(16).expect("pose in");
    let mut setpoint_out = bus.output::<SetpointSample>().expect("setpoint out");
    let setpoint_in = bus.input::<SetpointSample>(16).expect("setpoint in");
    let mut mcu = SimMicrocontroller::new(opts.sim_config(&scenario));
    let mut sensor = SensorStage::new(scenario.sensor, scenario.world());
    let mut odometry = OdometryStage::new(opts.odometry_config(&scenario));
    let mut planner = PlannerStage::new(opts.planner_config(&scenario), &scenario);
    let termination = Termination::manual();
    let clock = MonotonicClock;
    let mut paired = 0;

    let mut cycle = |count: bool| {
        counting(count);
        telemetry_out.publish(mcu.run_cycle()).expect("publish");
        run_stage(
            &mut sensor,
            &telemetry_in_sensor,
            &mut scan_out,
            WaitStrategy::Event,
            &clock,
            &termination,
            Some(1),
            |_| {},
        )
        .expect("sensor");
        run_stage(
            &mut odometry,
            &telemetry_in,
            &mut pose_out,
            WaitStrategy::Event,
            &clock,
            &termination,
            Some(1),
            |_| {},
        )
        .expect("odometry");
        let (_, _, pairing) = run_side_stage(
            &mut planner,
            &pose_in,
            &scan_in,
            &mut setpoint_out,
            WaitStrategy::Event,
            &clock,
            &termination,
            Duration::from_secs(5),
            Some(1),
            |_| {},
        )
        .expect("planner");
        let s = setpoint_in
            .try_take()
            .expect("receive")
            .expect("a setpoint came back");
        mcu.receive(&s).expect("finite setpoint");
        counting(false);
        pairing.paired
    };
    for _ in 0..50 {
        cycle(false);
    }
    let before = allocations();
    for _ in 0..1000 {
        paired += cycle(true);
    }
    let counted = allocations() - before;
    drop((
        telemetry_out,
        telemetry_in_sensor,
        telemetry_in,
        scan_out,
        scan_in,
        pose_out,
        pose_in,
        setpoint_out,
        setpoint_in,
        bus,
    ));
    let _ = Bus::remove_namespace_segment(&ns);
    eprintln!("{counted} allocations in 1,000 sensed pipeline cycles");
    assert_eq!(paired, 1000, "every pose met the scan of its cycle");
    assert!(
        counted <= 1000 * SENSED_PUBLISHES_PER_CYCLE,
        "{counted} heap allocations in 1,000 cycles"
    );
}

/// The sensor stage refuses telemetry with no true pose (a real robot's link) and publishes
/// nothing for it.
#[test]
fn the_sensor_refuses_telemetry_without_a_true_pose() {
    let scenario = sensed_scenario();
    let mut sensor = SensorStage::new(scenario.sensor, scenario.world());
    let real = Telemetry::default();
    match Stage::step(&mut sensor, &real) {
        StepOutcome::Refused { fallback, .. } => assert!(fallback.is_none()),
        StepOutcome::Publish(_) => panic!("a scan without a true pose"),
    }
}
