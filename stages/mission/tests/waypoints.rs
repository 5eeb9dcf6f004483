//! Waypoints and run-time goals in the closed loop: the planner and the host's verdict follow
//! the same goal queue.

mod common;

use common::load;
use mission::{simulate, EndReason, MissionOptions, Simulation};
use shared_types::{GoalMode, GoalSample, GoalSource, GoalState};

/// The shipped tour: three waypoints, then the goal, each reached in order, each with its
/// cycle and errors; the run's outcome is the last goal's.
#[test]
fn the_waypoints_are_visited_in_order_then_the_goal() {
    let s = load("waypoints.toml");
    assert_eq!(s.waypoints.len(), 3);
    let (o, records) = simulate(&s, &MissionOptions::EXPERIMENT_2);
    assert_eq!(o.end_reason, EndReason::GoalReached, "{o:?}");
    let goals = s.goals();
    assert_eq!(o.goals.len(), 4, "{:?}", o.goals);
    let mut last_cycles = 0;
    for (i, (r, g)) in o.goals.iter().zip(&goals).enumerate() {
        println!("{r:?}");
        assert_eq!(
            (r.id, r.source, r.outcome),
            (i as u64 + 1, "scenario", "reached")
        );
        assert_eq!((r.x_m, r.y_m), (g.x_m, g.y_m));
        assert!(r.cycles > last_cycles, "in order: {:?}", o.goals);
        last_cycles = r.cycles;
        let e = r.estimated_error_m.expect("estimated");
        assert!(e <= g.precision_radius_m, "{r:?}");
        // The true pose passed near it too (odometry drifts a few centimetres).
        let t = r.true_error_m.expect("simulated");
        assert!(t < g.precision_radius_m + 0.1, "{r:?}");
        // The true path came that close to the waypoint at that cycle.
        let p = records[r.cycles as usize - 1].true_pose();
        assert!((p.distance_to_m(g.x_m, g.y_m) - t).abs() < 1e-9, "{r:?}");
    }
    assert_eq!(o.cycles, last_cycles);
    assert_eq!((o.goal.x_m, o.goal.y_m), (s.goal.x_m, s.goal.y_m));
    // The robot drove on through each waypoint: it never came to rest before the goal.
    let stopped_early = records[..last_cycles as usize - 1].iter().skip(2).any(|r| {
        r.setpoint
            .is_some_and(|sp| sp.wheels.right_rad_s == 0.0 && sp.wheels.left_rad_s == 0.0)
    });
    assert!(!stopped_early);
}

fn goal(id: u64, mode: GoalMode, x_m: f64, y_m: f64) -> GoalSample {
    GoalSample {
        id,
        source: GoalSource::CommandLine as u32,
        mode: mode as u32,
        x_m,
        y_m,
        ..GoalSample::default()
    }
}

/// A run-time goal preempts the scenario's, and the robot reaches it; a goal inside an obstacle
/// and a NaN one are refused with their reasons and change nothing; the planner's statuses and
/// the host's records agree.
#[test]
fn a_run_time_goal_preempts_and_bad_ones_are_refused() {
    let s = scenario::Scenario::paper();
    let options = MissionOptions::EXPERIMENT_2;
    let mut sim = Simulation::new(&s, &options);
    for _ in 0..10 {
        sim.step();
    }
    sim.request_goal(&goal(1, GoalMode::Replace, 1.48, 1.44));
    sim.request_goal(&goal(2, GoalMode::Replace, f64::NAN, 0.0));
    sim.request_goal(&goal(3, GoalMode::Replace, 0.0, 1.5));
    let mut published = Vec::new();
    let mut take = |sim: &mut Simulation| {
        sim.take_goal_status(|c| published.push((c.id, c.state, c.refusal)));
    };
    take(&mut sim);
    let limit = mission::cycle_limit(&s, options.cycle_s);
    let mut n = 10;
    while !sim.tracker().ended() && n < limit {
        sim.step();
        n += 1;
    }
    take(&mut sim);
    let o = sim.tracker().outcome(EndReason::Timeout);
    assert_eq!(o.end_reason, EndReason::GoalReached, "{o:?}");
    assert_eq!((o.goal.x_m, o.goal.y_m), (0.0, 1.5));
    let outcomes: Vec<(u64, &str, &str, Option<&str>)> = o
        .goals
        .iter()
        .map(|g| (g.id, g.source, g.outcome, g.refusal))
        .collect();
    assert_eq!(
        outcomes,
        [
            (1, "scenario", "preempted", None),
            (1, "command_line", "refused", Some("inside_obstacle")),
            (2, "command_line", "refused", Some("not_finite")),
            (3, "command_line", "reached", None),
        ]
    );
    let r = &o.goals[0];
    assert_eq!(r.cycles, 10, "preempted at the last cycle run: {r:?}");
    let reached = &o.goals[3];
    assert!(
        reached.true_error_m.is_some_and(|e| e < 0.25),
        "{reached:?}"
    );
    use GoalState::*;
    let st = |s: GoalState| s as u32;
    assert_eq!(
        published,
        [
            (1, st(Active), 0),
            (
                1,
                st(Refused),
                shared_types::GoalRefusal::InsideObstacle as u32
            ),
            (2, st(Refused), shared_types::GoalRefusal::NotFinite as u32),
            (1, st(Preempted), 0),
            (3, st(Active), 0),
            (3, st(Reached), 0),
        ]
    );
}
