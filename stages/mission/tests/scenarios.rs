//! Every shipped scenario runs in the closed loop (experiment 2's settings) to an end.

mod common;

use common::load;
use mission::{simulate, EndReason, MissionOptions};

fn run(name: &str) -> mission::Outcome {
    let (o, _) = simulate(&load(name), &MissionOptions::EXPERIMENT_2);
    println!(
        "{name}: {} after {} cycles; final ({:.3}, {:.3}); goal error {:.3} m; min clearance {:.3} m; collision {:?}",
        o.end_reason.name(),
        o.cycles,
        o.final_pose.x_m,
        o.final_pose.y_m,
        o.goal_error_m,
        o.min_clearance_m,
        o.collision
    );
    assert_eq!(o.collision.is_some(), o.end_reason == EndReason::Collision);
    o
}

/// What each shipped world does to the paper's planner (docs/worlds.md, "The shipped worlds, measured").
#[test]
fn the_shipped_worlds_end_as_described() {
    assert_eq!(run("corridor_bend.toml").end_reason, EndReason::GoalReached);
    assert_eq!(run("room_door.toml").end_reason, EndReason::GoalReached);
    // The U's local minimum: the robot stops inside it, short of the goal, untouched.
    let trap = run("u_trap.toml");
    assert_eq!(trap.end_reason, EndReason::Stalled, "{trap:?}");
    assert!(
        trap.final_pose.x_m > 0.9 && trap.final_pose.x_m < 1.6,
        "{trap:?}"
    );
}

#[test]
fn every_shipped_scenario_runs_to_an_end() {
    for name in [
        "paper.toml",
        "corridor_bend.toml",
        "room_door.toml",
        "u_trap.toml",
        "cluttered.toml",
        "corridor_bend_sensed.toml",
        "room_door_sensed.toml",
        "u_trap_sensed.toml",
        "cluttered_sensed.toml",
    ] {
        let o = run(name);
        assert_ne!(o.end_reason, EndReason::Interrupted, "{name}: {o:?}");
    }
}

/// The sensed variants: the planner is told nothing and drives on the range sensor's scans.
/// The corridor and the door are driven through, the U traps the robot (honestly a stall, not
/// an unnoticed collision); what the dense field does is recorded as it is (docs/worlds.md,
/// "Sensed worlds").
#[test]
fn the_sensed_worlds_end_as_described() {
    assert_eq!(
        run("corridor_bend_sensed.toml").end_reason,
        EndReason::GoalReached
    );
    assert_eq!(
        run("room_door_sensed.toml").end_reason,
        EndReason::GoalReached
    );
    let trap = run("u_trap_sensed.toml");
    assert_eq!(trap.end_reason, EndReason::Stalled, "{trap:?}");
    let field = run("cluttered_sensed.toml");
    assert_ne!(field.end_reason, EndReason::Interrupted, "{field:?}");
}

/// In the closed loop every cycle of a sensed run carries a scan taken from the cycle's true
/// pose; without returns the robot drives into a wall: the sensor is what keeps it off.
#[test]
fn a_sensed_run_scans_every_cycle_and_without_the_sensor_it_collides() {
    let sensed = load("room_door_sensed.toml");
    let (o, records) = simulate(&sensed, &MissionOptions::EXPERIMENT_2);
    assert_eq!(o.end_reason, EndReason::GoalReached, "{o:?}");
    for r in &records {
        let scan = r.scan.expect("a scan per cycle");
        assert_eq!(scan.header.cycle, r.telemetry.header.cycle);
        assert_eq!(scan.pose, r.telemetry.true_pose);
        assert_eq!(scan.n_beams, sensed.sensor.beams);
        assert!(
            scan.ranges().iter().any(|&d| scan.is_return(d)),
            "walls all round"
        );
    }
    // The corridor (its goal up the second leg, behind a wall from the start) with a sensor
    // that sees nothing (1 cm of range, inside the body): the planner gets no points and drives
    // into the wall; with its sensor it reaches the goal (the test above).
    let mut blind = load("corridor_bend_sensed.toml");
    blind.sensor.range_max_m = 0.01;
    let (o, records) = simulate(&blind, &MissionOptions::EXPERIMENT_2);
    assert!(records.iter().all(|r| r
        .scan
        .is_some_and(|s| !s.ranges().iter().any(|&d| s.is_return(d)))));
    assert_eq!(o.end_reason, EndReason::Collision, "{o:?}");
}
