//! The escape variant against the local minima of the paper's vortex field.

use apf::PlannerVariant;
use mission::{simulate, EndReason, MissionOptions};
use scenario::{Goal, Obstacle, Scenario, StartPose};

/// Three point posts 0.25 m apart across the straight path from (0, 0) to (3, 0).
fn three_post_wall() -> Scenario {
    let post = |y_m: f64| Obstacle {
        x_m: 1.5,
        y_m,
        radius_m: 0.0,
    };
    Scenario {
        name: "three-post wall".into(),
        start: StartPose {
            x_m: 0.0,
            y_m: 0.0,
            theta_rad: 0.0,
        },
        goal: Goal {
            x_m: 3.0,
            y_m: 0.0,
            precision_radius_m: 0.1,
        },
        obstacles: vec![post(-0.25), post(0.0), post(0.25)],
        // The planners treat the robot as a point (as the paper does); the escape rounds the
        // end post at about 0.1 m, which the default 0.10 m body would touch. A 0.05 m body
        // keeps this test about the local minimum, not about the body size.
        robot: scenario::RobotParams {
            body_radius_m: 0.05,
            ..Scenario::paper().robot
        },
        ..Scenario::paper()
    }
}

fn run(scenario: &Scenario, variant: PlannerVariant) -> mission::Outcome {
    let base = MissionOptions::EXPERIMENT_2;
    let options = MissionOptions {
        planner: apf::PlannerSettings {
            variant,
            ..base.planner
        },
        ..base
    };
    simulate(scenario, &options).0
}

#[test]
fn escape_reaches_the_goal_behind_a_three_post_wall_where_the_paper_stalls() {
    let wall = three_post_wall();
    let paper = run(&wall, PlannerVariant::Paper);
    let escape = run(&wall, PlannerVariant::Escape);
    eprintln!("paper {paper:?}\nescape {escape:?}");
    assert_eq!(paper.end_reason, EndReason::Stalled, "{paper:?}");
    assert_eq!(escape.end_reason, EndReason::GoalReached, "{escape:?}");
    assert!(escape.goal_error_m <= 0.2, "{escape:?}");
}

/// On the paper's own scenario no stall occurs, so the escape variant is the paper's exactly.
#[test]
fn escape_is_the_paper_on_the_papers_scenario() {
    let paper = Scenario::paper();
    for base in [MissionOptions::EXPERIMENT_2, MissionOptions::EXPERIMENT_3] {
        let a = simulate(&paper, &base).0;
        let b = simulate(
            &paper,
            &MissionOptions {
                planner: apf::PlannerSettings {
                    variant: PlannerVariant::Escape,
                    ..base.planner
                },
                ..base
            },
        )
        .0;
        assert_eq!(a, b);
    }
}
