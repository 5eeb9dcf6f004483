mod occupancy;
mod oracle;

use crate::*;
use world::{Circle, Point2, Polygon, Wall, World};

const RES_M: f64 = 0.02;

fn p(x: f64, y: f64) -> Point2 {
    Point2::new(x, y)
}

fn grid_for(world: &World, start: Point2, goal: Point2) -> ClearanceGrid {
    let spec = GridSpec::covering(world, &[start, goal], 0.5, RES_M).unwrap();
    ClearanceGrid::from_world(spec, world, 0.5)
}

/// The least true clearance along the route's segments, sampled every millimetre.
fn true_min_clearance_m(world: &World, route: &Route) -> f64 {
    route
        .waypoints
        .windows(2)
        .flat_map(|w| {
            let n = (w[0].distance_m(w[1]) / 0.001).ceil().max(1.0) as usize;
            (0..=n).map(move |i| {
                let k = i as f64 / n as f64;
                p(
                    w[0].x_m + (w[1].x_m - w[0].x_m) * k,
                    w[0].y_m + (w[1].y_m - w[0].y_m) * k,
                )
            })
        })
        .map(|q| world.distance_m(q))
        .fold(f64::INFINITY, f64::min)
}

/// A U open towards the start, the goal behind its closed side: the paper's field stalls in it.
fn u_trap() -> World {
    World {
        polygons: vec![Polygon::new(vec![
            p(1.0, 0.4),
            p(1.6, 0.4),
            p(1.6, 2.6),
            p(1.0, 2.6),
            p(1.0, 2.4),
            p(1.4, 2.4),
            p(1.4, 0.6),
            p(1.0, 0.6),
        ])],
        ..World::default()
    }
}

#[test]
fn the_grid_holds_each_cell_centres_clearance_capped_at_the_interest_distance() {
    let world = World {
        circles: vec![Circle::new(p(1.0, 1.0), 0.2)],
        ..World::default()
    };
    let spec = GridSpec::covering(&world, &[p(0.0, 0.0)], 0.5, RES_M).unwrap();
    let grid = ClearanceGrid::from_world(spec, &world, 0.5);
    for q in [p(1.0, 1.0), p(1.3, 1.0), p(0.5, 0.5), p(0.9, 1.25)] {
        let c = spec.cell_of(q).unwrap();
        let exact = world.signed_distance_m(spec.centre_of(c)).min(0.5);
        assert!((grid.clearance_m(c) - exact).abs() < 1e-6, "at {q:?}");
    }
    let far = spec.cell_of(p(-0.4, -0.4)).unwrap();
    assert_eq!(grid.clearance_m(far), 0.5);
}

#[test]
fn a_grid_beyond_the_cell_limit_is_refused_not_allocated() {
    let world = World {
        walls: vec![Wall::new(p(0.0, 0.0), p(9000.0, 9000.0), 0.05)],
        ..World::default()
    };
    let err = GridSpec::covering(&world, &[], 0.5, 0.01).unwrap_err();
    assert!(matches!(err, GridError::TooLarge { .. }), "{err}");
    assert!(err.to_string().contains("route.resolution_m"));
}

#[test]
fn in_an_empty_world_the_route_is_the_straight_line() {
    let world = World::default();
    let (start, goal) = (p(0.0, 0.0), p(2.5, 2.5));
    let route = plan_route(
        &grid_for(&world, start, goal),
        start,
        goal,
        &Default::default(),
    )
    .unwrap();
    assert_eq!(route.waypoints, vec![start, goal]);
    assert!((route.length_m - start.distance_m(goal)).abs() < 1e-9);
}

#[test]
fn the_route_goes_round_a_u_trap_and_clears_the_body_and_the_margin() {
    let world = u_trap();
    let (start, goal) = (p(0.2, 1.5), p(2.4, 1.5));
    let settings = RouteSettings::default();
    let route = plan_route(&grid_for(&world, start, goal), start, goal, &settings).unwrap();
    assert_eq!(route.waypoints.first(), Some(&start));
    assert_eq!(route.waypoints.last(), Some(&goal));
    // Round the outside of the U: the straight line is 2.2 m, the way round about 3.5 m.
    assert!(route.length_m > 2.8 && route.length_m < 4.5, "{route:?}");
    let half_diagonal_m = RES_M * std::f64::consts::FRAC_1_SQRT_2;
    let clearance_m = true_min_clearance_m(&world, &route);
    assert!(
        clearance_m >= settings.comfortable_m() - half_diagonal_m,
        "true clearance {clearance_m} m"
    );
}

#[test]
fn a_gap_narrower_than_the_body_is_unreachable_and_a_tight_one_is_used_when_it_is_the_only_way() {
    // A room closed on every side but for a door in its right wall.
    let room = |door_m: f64| {
        let (x0, x1, y0, y1) = (0.0, 2.0, 0.0, 2.0);
        let half = door_m / 2.0;
        World {
            walls: vec![
                Wall::new(p(x0, y0), p(x1, y0), 0.05),
                Wall::new(p(x0, y1), p(x1, y1), 0.05),
                Wall::new(p(x0, y0), p(x0, y1), 0.05),
                Wall::new(p(x1, y0), p(x1, 1.0 - half), 0.05),
                Wall::new(p(x1, 1.0 + half), p(x1, y1), 0.05),
            ],
            ..World::default()
        }
    };
    let (start, goal) = (p(1.0, 1.0), p(3.0, 1.0));
    let settings = RouteSettings::default();
    // Door 0.20 m between wall surfaces (0.25 m between centre lines): the 0.10 m body touches.
    let shut = room(0.25);
    let err = plan_route(&grid_for(&shut, start, goal), start, goal, &settings).unwrap_err();
    assert!(matches!(err, RouteError::NoPath { .. }), "{err}");
    // Door 0.30 m between surfaces: body fits, margin does not; still the only way.
    let tight = room(0.35);
    let route = plan_route(&grid_for(&tight, start, goal), start, goal, &settings).unwrap();
    let clearance_m = true_min_clearance_m(&tight, &route);
    assert!(
        clearance_m > settings.body_radius_m - RES_M,
        "{clearance_m}"
    );
}

#[test]
fn a_goal_the_body_cannot_stand_on_is_refused_with_its_clearance() {
    let world = World {
        circles: vec![Circle::new(p(2.0, 2.0), 0.3)],
        ..World::default()
    };
    let (start, goal) = (p(0.0, 0.0), p(2.0, 2.35));
    let err = plan_route(
        &grid_for(&world, start, goal),
        start,
        goal,
        &Default::default(),
    )
    .unwrap_err();
    assert!(matches!(err, RouteError::GoalBlocked { .. }), "{err}");
}

#[test]
fn smoothing_shortens_the_staircase_without_going_closer_to_anything() {
    let world = World {
        circles: vec![
            Circle::new(p(0.73, 2.14), 0.05),
            Circle::new(p(1.48, 1.44), 0.05),
            Circle::new(p(2.14, 0.73), 0.05),
        ],
        walls: vec![Wall::new(p(1.0, 0.3), p(1.0, 1.2), 0.05)],
        ..World::default()
    };
    let (start, goal) = (p(0.0, 0.0), p(2.5, 2.5));
    let grid = grid_for(&world, start, goal);
    let settings = RouteSettings::default();
    let (raw, _) =
        crate::search::grid_path(&mut GridSearch::new(), &grid, start, goal, &settings).unwrap();
    let smoothed = smooth(&grid, &raw, &settings);
    assert!(
        smoothed.len() < raw.len() / 4,
        "{} of {}",
        smoothed.len(),
        raw.len()
    );
    assert_eq!(
        (smoothed.first(), smoothed.last()),
        (raw.first(), raw.last())
    );
    let raw_min_m = raw
        .iter()
        .map(|&q| world.distance_m(q))
        .fold(f64::INFINITY, f64::min)
        .min(settings.comfortable_m());
    let route = Route {
        waypoints: smoothed,
        length_m: 0.0,
        min_clearance_m: 0.0,
        expanded_cells: 0,
    };
    let half_diagonal_m = RES_M * std::f64::consts::FRAC_1_SQRT_2;
    let smoothed_min_m = true_min_clearance_m(&world, &route);
    assert!(
        smoothed_min_m >= raw_min_m - half_diagonal_m,
        "smoothed {smoothed_min_m} m against the staircase's {raw_min_m} m"
    );
}

#[test]
fn a_segment_visits_every_cell_it_crosses_and_no_other() {
    let spec = GridSpec {
        origin: p(0.0, 0.0),
        resolution_m: 1.0,
        width: 10,
        height: 10,
    };
    let cells: Vec<(u32, u32)> = crate::smooth::cells_on_segment(&spec, p(0.5, 0.5), p(3.5, 1.5))
        .map(|c| (c.ix, c.iy))
        .collect();
    assert_eq!(cells, vec![(0, 0), (1, 0), (1, 1), (2, 1), (3, 1)]);
    let one: Vec<_> = crate::smooth::cells_on_segment(&spec, p(2.2, 2.2), p(2.8, 2.9)).collect();
    assert_eq!(one.len(), 1);
}

#[test]
fn the_carrot_runs_ahead_along_the_route_and_stops_at_its_end() {
    let mut follower = RouteFollower::with_capacity(8);
    assert_eq!(follower.carrot(p(0.0, 0.0), 0.3), None);
    follower.set_route(&[p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)]);
    let c = follower.carrot(p(0.5, 0.1), 0.3).unwrap();
    assert!((c.x_m - 0.8).abs() < 1e-9 && c.y_m.abs() < 1e-9, "{c:?}");
    // Round the corner: 0.1 m left on the first segment, 0.2 m up the second.
    let c = follower.carrot(p(0.9, 0.0), 0.3).unwrap();
    assert!(
        (c.x_m - 1.0).abs() < 1e-9 && (c.y_m - 0.2).abs() < 1e-9,
        "{c:?}"
    );
    // Past the end: the last point.
    assert_eq!(follower.carrot(p(1.0, 0.95), 0.3), Some(p(1.0, 1.0)));
    // Progress never goes back to the first segment, even from a point nearer to it.
    let c = follower.carrot(p(0.2, 0.0), 0.1).unwrap();
    assert!((c.x_m - 1.0).abs() < 1e-9, "{c:?}");
    assert!((follower.distance_from_route_m(p(1.3, 0.5)).unwrap() - 0.3).abs() < 1e-9);
    // From (1.0, 0.5) on the second segment: 0.5 m of route left.
    let (_, remaining_m) = follower.carrot_and_remaining(p(1.1, 0.5), 0.1).unwrap();
    assert!((remaining_m - 0.5).abs() < 1e-9, "{remaining_m}");
}

#[test]
fn following_allocates_no_more_once_the_route_fits() {
    let mut follower = RouteFollower::with_capacity(4);
    let route = [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)];
    follower.set_route(&route);
    let before = follower.waypoints().as_ptr();
    for i in 0..100 {
        follower.set_route(&route);
        let _ = follower.carrot(p(i as f64 * 0.01, 0.0), 0.2);
    }
    assert_eq!(before, follower.waypoints().as_ptr());
}
