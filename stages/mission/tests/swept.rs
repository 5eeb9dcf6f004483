//! What happened, measured over the whole path: collisions at first contact however fast the
//! robot and however thin the obstacle, and the clearance over every step, not once a cycle.
//! The worlds are in `tests/fixtures/`.

use mission::{simulate, EndReason, MissionOptions, Outcome};
use scenario::Scenario;

fn fixture(name: &str) -> Scenario {
    let path = format!("{}/tests/fixtures/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Scenario::load(std::path::Path::new(&path))
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .0
}

fn run(name: &str) -> (Scenario, Outcome, Vec<mission::CycleRecord>) {
    let s = fixture(name);
    let (o, records) = simulate(&s, &MissionOptions::EXPERIMENT_2);
    eprintln!("{name}: {o:?}");
    (s, o, records)
}

/// The smallest clearance at the cycles' end poses: what a once-a-cycle sample sees.
fn clearance_at_cycle_ends(s: &Scenario, records: &[mission::CycleRecord]) -> f64 {
    records
        .iter()
        .map(|r| r.true_pose())
        .map(|p| s.clearance_m(p.x_m, p.y_m))
        .fold(f64::INFINITY, f64::min)
}

/// A line of a wall (no thickness) and 50 mm steps against a 2 mm body: checked at the steps'
/// end points the robot went through and stalled beyond it; swept, it stops at the wall.
#[test]
fn a_wall_thinner_than_one_step_stops_the_robot_at_its_face() {
    let (s, o, _) = run("line_wall_faster");
    assert_eq!(o.end_reason, EndReason::Collision, "{o:?}");
    let c = o.collision.expect("the place");
    let body = s.robot.body_radius_m;
    let gap = 15.0 - c.x_m;
    assert!(
        gap <= body + 1e-9 && gap > body - 0.001,
        "the centre {gap} m from the line, body radius {body} m"
    );
    assert!(o.min_clearance_m > body - 0.001, "{o:?}");
}

/// A 5 mm wall, a 5 mm polygon sliver and 20 mm steps: the body stops touching the face, not
/// a step later with its centre through the obstacle.
#[test]
fn thin_obstacles_at_high_speed_end_at_first_contact_within_a_millimetre() {
    for (name, face_x) in [("thin_wall_fast", 6.0 - 0.0025), ("sliver_fast", 6.0)] {
        let (s, o, _) = run(name);
        assert_eq!(o.end_reason, EndReason::Collision, "{name}: {o:?}");
        let body = s.robot.body_radius_m;
        let c = o.collision.expect("the place");
        let penetration_m = body - s.clearance_m(c.x_m, c.y_m);
        assert!(
            penetration_m <= 0.001,
            "{name}: {penetration_m} m deep at ({}, {})",
            c.x_m,
            c.y_m
        );
        assert!(
            c.x_m < face_x,
            "{name}: the centre is past the face at {face_x}"
        );
        assert!(o.min_clearance_m > body - 0.001, "{name}: {o:?}");
    }
}

/// Passing a post 0.12 m beside the way, and a fast robot crossing a door and passing a post:
/// the clearance is the closest approach over the path, below what the cycles' end poses show
/// (a once-a-cycle sample reported 0.115 m, 0.711 m and 0.695 m), and nothing collides.
#[test]
fn the_clearance_is_the_closest_approach_between_cycles() {
    for (name, at_least_m) in [
        ("post_between_cycles", 0.005),
        ("post_fast", 0.1),
        ("door_fast", 0.1),
    ] {
        let (s, o, records) = run(name);
        assert!(o.collision.is_none(), "{name}: {o:?}");
        let ends = clearance_at_cycle_ends(&s, &records);
        assert!(
            o.min_clearance_m < ends - at_least_m,
            "{name}: path {} m, cycle ends {ends} m",
            o.min_clearance_m
        );
        assert!(o.min_clearance_m > s.robot.body_radius_m, "{name}: {o:?}");
    }
}
