//! The paper's Section 6 on the simulated robot, in-process.

use mission::{simulate, EndReason, MissionOptions};
use scenario::Scenario;

#[test]
fn experiment_1_without_vortex_stalls_far_from_the_goal() {
    let (o, _) = simulate(&Scenario::paper(), &MissionOptions::EXPERIMENT_1);
    assert!(!o.reached, "{o:?}");
    assert!(
        matches!(o.end_reason, EndReason::Stalled | EndReason::Timeout),
        "{o:?}"
    );
    assert!(o.goal_error_m > 1.0, "{o:?}");
    assert_eq!(o.vortex_cycles, 0);
}

#[test]
fn experiment_2_reaches_the_goal_around_the_obstacles() {
    let (o, records) = simulate(&Scenario::paper(), &MissionOptions::EXPERIMENT_2);
    assert!(o.reached, "{o:?}");
    assert_eq!(o.end_reason, EndReason::GoalReached);
    assert!(o.min_clearance_m > 0.3, "{o:?}");
    assert!(o.vortex_cycles > 0, "the vortex field never acted: {o:?}");
    // The odometry pose the planner stopped on is inside the precision circle.
    let s = Scenario::paper();
    let odo = (o.odometry_pose.x_m - s.goal.x_m).hypot(o.odometry_pose.y_m - s.goal.y_m);
    assert!(
        odo <= s.goal.precision_radius_m + 0.02,
        "odometry {odo} m from the goal"
    );
    // The robot is at rest at the end.
    let last = records.last().expect("cycles ran").telemetry;
    assert_eq!(last.setpoint_in_force.right_rad_s, 0.0);
    assert_eq!(last.setpoint_in_force.left_rad_s, 0.0);
}

#[test]
fn experiment_3_without_prediction_reaches_the_goal_with_a_larger_error() {
    let scenario = Scenario::paper();
    let (e2, _) = simulate(&scenario, &MissionOptions::EXPERIMENT_2);
    let (e3, _) = simulate(&scenario, &MissionOptions::EXPERIMENT_3);
    assert!(e3.reached, "{e3:?}");
    // The paper's claim, which this model reproduces (docs/studies.md, "The paper's experiments").
    assert!(
        e2.goal_error_m < e3.goal_error_m,
        "exp2 {e2:?}\nexp3 {e3:?}"
    );
}

#[test]
fn runs_are_deterministic() {
    let opts = MissionOptions {
        sim: plant::SimSettings {
            noise: 0.2,
            seed: 42,
            ..plant::SimSettings::DEFAULT
        },
        ..MissionOptions::EXPERIMENT_2
    };
    let (a, _) = simulate(&Scenario::paper(), &opts);
    let (b, _) = simulate(&Scenario::paper(), &opts);
    assert_eq!(a, b);
}

/// The verdict is the robot's own, from odometry's estimate; the truth is reported beside it
/// under its own name. Experiment 2: the planner reports the goal reached with its estimate
/// 0.091 m from the goal, inside the 0.10 m circle, while the true pose is 0.202 m away.
#[test]
fn truth_and_estimate_are_reported_side_by_side() {
    let s = Scenario::paper();
    let (o, _) = simulate(&s, &MissionOptions::EXPERIMENT_2);
    assert!(o.reached && o.end_reason == EndReason::GoalReached, "{o:?}");
    let truth = o.truth.expect("the simulator knows the truth");
    assert!(o.estimate.inside_precision_circle, "{o:?}");
    assert!(!truth.inside_precision_circle, "{o:?}");
    assert!((truth.goal_error_m - 0.202).abs() < 0.001, "{o:?}");
    assert!((o.estimate.goal_error_m - 0.091).abs() < 0.001, "{o:?}");
    assert!(o.truth_disagrees());
    assert!(o
        .disagreement_note()
        .contains("outside the precision circle"));
    assert!(o
        .estimate_and_truth()
        .contains("truth: goal error 0.202 m (outside)"));
    let verdict_error_m = o.goals.last().and_then(|g| g.estimated_error_m);
    let json = serde_json::to_value(&o).expect("json");
    assert_eq!(json["reached"], true);
    assert_eq!(json["truth"]["inside_precision_circle"], false);
    assert_eq!(json["estimate"]["inside_precision_circle"], true);
    assert!(json["truth"]["goal_error_m"].is_f64() && json["estimate"]["goal_error_m"].is_f64());
    // Reached, but the last estimate outside the circle (a board whose wheels coast on after
    // the Stop): the line says the error on the pose the verdict was taken on, so it does not
    // read as a contradiction.
    let mut coasted = o.clone();
    coasted.estimate.goal_error_m = 0.105;
    coasted.estimate.inside_precision_circle = false;
    let at = verdict_error_m.expect("the reached goal's error at its verdict");
    assert!(at <= 0.10, "{at}");
    assert!(
        coasted.estimate_and_truth().starts_with(&format!(
            "estimate: goal error 0.105 m (outside the precision circle; {at:.3} m on the pose \
             the verdict was taken on)"
        )),
        "{}",
        coasted.estimate_and_truth()
    );
    // Experiment 1 stalls and its truth agrees: nothing to note.
    let (o, _) = simulate(&s, &MissionOptions::EXPERIMENT_1);
    assert!(
        !o.truth_disagrees() && o.disagreement_note().is_empty(),
        "{o:?}"
    );
}

/// The paper's three experiments keep their figures with the goal queue in the loop (one goal:
/// the scenario's).
#[test]
fn the_papers_three_experiments_keep_their_figures() {
    let s = Scenario::paper();
    for (options, end, goal_outcome, cycles, true_error_m) in [
        (
            MissionOptions::EXPERIMENT_1,
            EndReason::Stalled,
            "stalled",
            54,
            2.047,
        ),
        (
            MissionOptions::EXPERIMENT_2,
            EndReason::GoalReached,
            "reached",
            60,
            0.202,
        ),
        (
            MissionOptions::EXPERIMENT_3,
            EndReason::GoalReached,
            "reached",
            68,
            0.449,
        ),
    ] {
        let (o, _) = simulate(&s, &options);
        assert_eq!((o.end_reason, o.cycles), (end, cycles), "{o:?}");
        assert!((o.goal_error_m - true_error_m).abs() < 5e-4, "{o:?}");
        assert_eq!(o.goals.len(), 1, "{o:?}");
        assert_eq!(o.goals[0].outcome, goal_outcome);
        assert_eq!(o.goals[0].cycles, cycles);
    }
}
