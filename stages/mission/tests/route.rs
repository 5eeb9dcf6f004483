//! The route variant: the paper's field following a route planned on the known world, or on
//! the map it builds from the scans in a sensed one.

mod common;

use apf::{PlannerSettings, PlannerVariant};
use common::load;
use mission::{simulate, EndReason, MissionOptions};

fn route_options() -> MissionOptions {
    MissionOptions {
        planner: PlannerSettings {
            variant: PlannerVariant::Route,
            ..PlannerSettings::DEFAULT
        },
        ..MissionOptions::EXPERIMENT_2
    }
}

/// Where the paper's planner stalls (the U) or collides (the cluttered field), the route variant
/// reaches the goal, untouched; so it does in every other shipped world, known or sensed (the
/// sensed ones on the map it builds from the scans, replanning as it sees more), the tour of
/// waypoints included: every file under scenarios/, so a new one is held to it too.
#[test]
fn every_shipped_world_is_reached_along_the_route() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .expect("scenarios/")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 10, "{names:?}");
    for name in &names {
        let (o, _) = simulate(&load(name), &route_options());
        println!(
            "{name}: {} after {} cycles, goal error {:.3} m, min clearance {:.3} m",
            o.end_reason.name(),
            o.cycles,
            o.goal_error_m,
            o.min_clearance_m
        );
        assert_eq!(o.end_reason, EndReason::GoalReached, "{name}: {o:?}");
        assert!(o.collision.is_none(), "{name}: {o:?}");
    }
}

/// A goal walled in on every side: no route exists, so the run ends `unreachable` at its first
/// cycle with the robot never moving, where the paper's planner would drive into the walls or
/// stall.
#[test]
fn a_walled_in_goal_is_unreachable_at_once_and_the_robot_never_moves() {
    let mut scenario = load("paper.toml");
    let (gx, gy) = (scenario.goal.x_m, scenario.goal.y_m);
    let corners = [
        [gx - 0.4, gy - 0.4],
        [gx + 0.4, gy - 0.4],
        [gx + 0.4, gy + 0.4],
        [gx - 0.4, gy + 0.4],
    ];
    for i in 0..4 {
        scenario.walls.push(world::Wall::new(
            corners[i].into(),
            corners[(i + 1) % 4].into(),
            0.05,
        ));
    }
    let (o, _) = simulate(&scenario, &route_options());
    assert_eq!(o.end_reason, EndReason::Unreachable, "{o:?}");
    assert!(o.cycles <= 1, "ended after {} cycles", o.cycles);
    let start = scenario.start_pose();
    let moved_m = (o.final_pose.x_m - start.x_m).hypot(o.final_pose.y_m - start.y_m);
    assert!(moved_m < 1e-9, "moved {moved_m} m");
}

/// A sensed world whose start is a closed room and whose goal is outside it: the first scan
/// shows every wall, so the first cycle's plan on the map finds no path and the run ends
/// `unreachable` there, the robot never moving.
#[test]
fn a_sensed_closed_room_is_unreachable_at_its_first_scan_and_the_robot_never_moves() {
    let text = "perception = \"sensed\"\n[start]\nx_m = 1\ny_m = 1\n[goal]\nx_m = 3.5\ny_m = 1\n\
        [[walls]]\nfrom = [0, 0]\nto = [2, 0]\nthickness_m = 0.05\n\
        [[walls]]\nfrom = [2, 0]\nto = [2, 2]\nthickness_m = 0.05\n\
        [[walls]]\nfrom = [2, 2]\nto = [0, 2]\nthickness_m = 0.05\n\
        [[walls]]\nfrom = [0, 2]\nto = [0, 0]\nthickness_m = 0.05\n";
    let (scenario, _) = scenario::Scenario::parse(text, "closed_room").expect("valid");
    let (o, records) = simulate(&scenario, &route_options());
    assert_eq!(o.end_reason, EndReason::Unreachable, "{o:?}");
    assert!(o.cycles <= 1, "ended after {} cycles", o.cycles);
    assert!(records[0].scan.is_some(), "a sensed run");
    let start = scenario.start_pose();
    let moved_m = (o.final_pose.x_m - start.x_m).hypot(o.final_pose.y_m - start.y_m);
    assert!(moved_m < 1e-9, "moved {moved_m} m");
}
