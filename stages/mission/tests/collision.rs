//! Collisions: the true robot touching an obstacle ends the run as `collision`, with the place
//! and the cycle, whatever the planner thinks.

use mission::{simulate, EndReason, MissionOptions};
use scenario::Scenario;
use shared_types::STATUS_COLLISION;

/// A wall straight across the way to the goal, and a planner whose repulsion is negligible
/// (eta tiny, rho0 1 cm): the attraction drives the robot into the wall.
const WALL_ACROSS: &str = r#"
name = "wall-across"
[start]
x_m = 0.0
y_m = 0.0
[goal]
x_m = 2.5
y_m = 0.0
[[walls]]
from = [1.2, -1.0]
to = [1.2, 1.0]
thickness_m = 0.06
[apf]
eta = 1e-9
rho0_m = 0.01
"#;

#[test]
fn driving_into_a_wall_ends_as_a_collision_at_the_wall_face() {
    let (s, _) = Scenario::parse(WALL_ACROSS, "wall-across").expect("valid");
    let (o, records) = simulate(&s, &MissionOptions::EXPERIMENT_2);
    assert_eq!(o.end_reason, EndReason::Collision, "{o:?}");
    assert!(!o.reached);
    let c = o.collision.expect("the place and the cycle");
    // The robot's centre touches when it is one body radius from the wall's face.
    let face_x = 1.2 - 0.03;
    let body = s.robot.body_radius_m;
    let gap = face_x - c.x_m;
    assert!(
        gap <= body + 1e-9 && gap > body - 0.001,
        "centre {gap} m from the face, body radius {body} m: {c:?}"
    );
    assert!(c.y_m.abs() < 0.1, "{c:?}");
    // The cycle: the first telemetry that reported it, and the mission's last.
    let first = records
        .iter()
        .position(|r| r.telemetry.status & STATUS_COLLISION != 0)
        .expect("reported") as u64;
    assert_eq!(c.cycle, first);
    assert_eq!(o.cycles, first + 1);
    // Before it the robot drove, after it it stays where it touched.
    assert!(first > 5, "{first}");
    for r in &records[first as usize..] {
        assert_ne!(r.telemetry.status & STATUS_COLLISION, 0);
        assert_eq!(r.telemetry.true_pose.x_m, c.x_m);
        assert_eq!(r.telemetry.true_pose.y_m, c.y_m);
    }
    // The clearance came down to the body radius (it is measured from the centre), and no
    // further: the run stops at first contact, at most 1 mm deep.
    assert!(
        o.min_clearance_m <= body + 1e-9 && o.min_clearance_m > body - 0.001,
        "{o:?}"
    );

    let json = serde_json::to_value(&o).expect("json");
    assert_eq!(json["end_reason"], "collision");
    assert_eq!(json["collision"]["cycle"], first);
    assert!(json["collision"]["x_m"].as_f64().is_some() && json["collision"]["y_m"].is_f64());
}

/// The paper's point obstacles collide too (a post the body touches), but the paper's runs
/// never come within the body radius: their outcome and JSON carry no collision.
#[test]
fn the_papers_experiments_do_not_collide() {
    let s = Scenario::paper();
    for opts in [
        MissionOptions::EXPERIMENT_1,
        MissionOptions::EXPERIMENT_2,
        MissionOptions::EXPERIMENT_3,
    ] {
        let (o, _) = simulate(&s, &opts);
        assert_ne!(o.end_reason, EndReason::Collision, "{o:?}");
        assert!(o.collision.is_none());
        assert!(o.min_clearance_m > s.robot.body_radius_m, "{o:?}");
        let json = serde_json::to_value(&o).expect("json");
        assert!(json.get("collision").is_none(), "{json}");
    }
}

/// A point obstacle right on the path, with no repulsion: the body hits the post.
#[test]
fn a_point_obstacle_collides_at_the_body_radius() {
    let text = WALL_ACROSS.replace(
        "[[walls]]\nfrom = [1.2, -1.0]\nto = [1.2, 1.0]\nthickness_m = 0.06\n",
        "",
    ) + "[[obstacles]]\nx_m = 1.0\ny_m = 0.0\n";
    let (s, _) = Scenario::parse(&text, "post").expect("valid");
    let (o, _) = simulate(&s, &MissionOptions::EXPERIMENT_2);
    assert_eq!(o.end_reason, EndReason::Collision, "{o:?}");
    let c = o.collision.expect("collision");
    let d = (c.x_m - 1.0).hypot(c.y_m);
    assert!(
        d <= 0.1 + 1e-9 && d > 0.1 - 0.001,
        "{d} m from the post: {c:?}"
    );
}
