use super::*;
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

const TOL: f64 = 1e-9;

fn p(x: f64, y: f64) -> Point2 {
    Point2::new(x, y)
}

fn square() -> Polygon {
    Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)])
}

#[test]
fn wall_distances_measure_from_its_faces_and_rounded_ends() {
    let w = Wall::new(p(0.0, 0.0), p(2.0, 0.0), 0.1);
    assert!((w.signed_distance_m(p(1.0, 1.0)) - 0.95).abs() < TOL);
    assert!((w.signed_distance_m(p(1.0, -0.5)) - 0.45).abs() < TOL);
    // Beyond an end: from the end point, minus half the thickness.
    assert!((w.signed_distance_m(p(3.0, 0.0)) - 0.95).abs() < TOL);
    assert!((w.signed_distance_m(p(2.3, 0.4)) - 0.45).abs() < TOL);
    // Inside: negative, the depth to the face.
    assert!((w.signed_distance_m(p(1.0, 0.01)) + 0.04).abs() < TOL);
    assert_eq!(w.distance_m(p(1.0, 0.01)), 0.0);
    let c = w.closest_point(p(1.0, 1.0));
    assert!(
        (c.x_m - 1.0).abs() < TOL && (c.y_m - 0.05).abs() < TOL,
        "{c:?}"
    );
}

#[test]
fn circle_and_polygon_distances() {
    let c = Circle::new(p(1.0, 1.0), 0.5);
    assert!((c.signed_distance_m(p(4.0, 5.0)) - 4.5).abs() < TOL);
    assert!((c.signed_distance_m(p(1.0, 1.0)) + 0.5).abs() < TOL);
    let q = c.closest_point(p(3.0, 1.0));
    assert!((q.x_m - 1.5).abs() < TOL && (q.y_m - 1.0).abs() < TOL);

    let s = square();
    assert!((s.signed_distance_m(p(2.0, 0.5)) - 1.0).abs() < TOL);
    assert!((s.signed_distance_m(p(2.0, 2.0)) - 2f64.sqrt()).abs() < TOL);
    assert!((s.signed_distance_m(p(0.5, 0.25)) + 0.25).abs() < TOL);
    assert!(s.contains(p(0.5, 0.5)) && !s.contains(p(1.5, 0.5)));
    assert!((s.signed_area_m2() - 1.0).abs() < TOL);
    // Clockwise corners: the same shape.
    let cw = Polygon::new(s.points.iter().rev().copied().collect());
    assert!((cw.signed_distance_m(p(0.5, 0.25)) + 0.25).abs() < TOL);
    let q = s.closest_point(p(0.5, 3.0));
    assert!((q.x_m - 0.5).abs() < TOL && (q.y_m - 1.0).abs() < TOL);
}

#[test]
fn rays_hit_the_first_face() {
    let w = Wall::new(p(2.0, -1.0), p(2.0, 1.0), 0.2);
    let t = w.ray_cast_m(&Ray::new(p(0.0, 0.0), 0.0)).expect("hit");
    assert!((t - 1.9).abs() < TOL, "{t}");
    // The rounded end: a ray along y = 1 meets the cap at x = 2 - 0.1.
    let t = w.ray_cast_m(&Ray::new(p(0.0, 1.0), 0.0)).expect("hit");
    assert!((t - 1.9).abs() < TOL, "{t}");
    assert_eq!(w.ray_cast_m(&Ray::new(p(0.0, 0.0), PI)), None);
    assert_eq!(w.ray_cast_m(&Ray::new(p(0.0, 1.2), 0.0)), None);
    assert_eq!(w.ray_cast_m(&Ray::new(p(2.0, 0.0), 1.0)), Some(0.0));

    let c = Circle::new(p(0.0, 3.0), 1.0);
    let t = c
        .ray_cast_m(&Ray::new(p(0.0, 0.0), FRAC_PI_2))
        .expect("hit");
    assert!((t - 2.0).abs() < TOL, "{t}");
    assert_eq!(c.ray_cast_m(&Ray::new(p(0.0, 0.0), -FRAC_PI_2)), None);
    assert_eq!(c.ray_cast_m(&Ray::new(p(0.0, 3.5), 0.3)), Some(0.0));

    let s = square();
    let t = s.ray_cast_m(&Ray::new(p(-1.0, 0.5), 0.0)).expect("hit");
    assert!((t - 1.0).abs() < TOL, "{t}");
    let t = s.ray_cast_m(&Ray::new(p(3.0, 0.5), PI)).expect("hit");
    assert!((t - 2.0).abs() < TOL, "{t}");
    assert_eq!(s.ray_cast_m(&Ray::new(p(-1.0, 2.0), 0.0)), None);
}

#[test]
fn the_world_answers_for_its_nearest_shape() {
    let world = World {
        walls: vec![Wall::new(p(3.0, -1.0), p(3.0, 1.0), 0.0)],
        circles: vec![Circle::new(p(0.0, 2.0), 0.5)],
        polygons: vec![square()],
    };
    let o = p(0.5, -1.0);
    assert!((world.signed_distance_m(o) - 1.0).abs() < TOL);
    let n = world.nearest(p(0.0, 3.0)).expect("shapes");
    assert!((n.signed_distance_m - 0.5).abs() < TOL && (n.point.y_m - 2.5).abs() < TOL);
    let t = world.ray_cast_m(&Ray::new(p(-1.0, 0.5), 0.0), 10.0);
    assert!((t.expect("hit") - 1.0).abs() < TOL);
    let t = world.ray_cast_m(&Ray::new(p(1.5, 0.0), 0.0), 10.0);
    assert!((t.expect("hit") - 1.5).abs() < TOL);
    assert_eq!(world.ray_cast_m(&Ray::new(p(1.5, 0.0), 0.0), 1.0), None);
    assert_eq!(
        world.ray_cast_m(&Ray::new(p(1.5, 0.0), -FRAC_PI_2), 10.0),
        None
    );

    let empty = World::default();
    assert!(empty.is_empty());
    assert_eq!(empty.signed_distance_m(o), f64::INFINITY);
    assert_eq!(empty.nearest(o), None);
    assert_eq!(empty.ray_cast_m(&Ray::new(o, 0.0), 10.0), None);
}

#[test]
fn degenerate_shapes_are_refused_with_the_field_named() {
    let field = |r: Result<(), ShapeFailure>| r.expect_err("refused").0;
    assert_eq!(
        field(Wall::new(p(1.0, 1.0), p(1.0, 1.0), 0.1).check()),
        "to"
    );
    assert_eq!(
        field(Wall::new(p(0.0, 0.0), p(1.0, 1.0), -0.1).check()),
        "thickness_m"
    );
    assert_eq!(
        field(Wall::new(p(f64::NAN, 0.0), p(1.0, 1.0), 0.1).check()),
        "from"
    );
    assert_eq!(field(Circle::new(p(0.0, 0.0), 0.0).check()), "radius_m");
    assert_eq!(
        field(Circle::new(p(0.0, f64::INFINITY), 1.0).check()),
        "centre"
    );
    assert_eq!(
        field(Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0)]).check()),
        "points"
    );
    let collinear = Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0), p(2.0, 0.0)]);
    assert_eq!(field(collinear.check()), "points");
    let nan = Polygon::new(vec![p(0.0, 0.0), p(1.0, 0.0), p(1.0, f64::NAN)]);
    assert_eq!(field(nan.check()), "points[2]");
    assert!(square().check().is_ok());
    assert!(Wall::new(p(0.0, 0.0), p(1.0, 0.0), 0.0).check().is_ok());
}

#[test]
fn shapes_deserialize_from_toml() {
    #[derive(serde::Deserialize)]
    struct F {
        walls: Vec<Wall>,
        circles: Vec<Circle>,
        polygons: Vec<Polygon>,
    }
    let f: F = toml::from_str(
        "[[walls]]\nfrom = [0, 0]\nto = [1.5, 0]\nthickness_m = 0.1\n\
         [[walls]]\nfrom = [0, 1]\nto = [1, 1]\n\
         [[circles]]\ncentre = [2, 2]\nradius_m = 0.3\n\
         [[polygons]]\npoints = [[0, 0], [1, 0], [0, 1]]\n",
    )
    .expect("parses");
    assert_eq!(f.walls[0], Wall::new(p(0.0, 0.0), p(1.5, 0.0), 0.1));
    assert_eq!(f.walls[1].thickness_m, Wall::DEFAULT_THICKNESS_M);
    assert_eq!(f.circles[0], Circle::new(p(2.0, 2.0), 0.3));
    assert_eq!(f.polygons[0].points.len(), 3);
    let bad = toml::from_str::<F>(
        "walls = []\ncircles = [{ centre = [0, 0], radius_m = 1, colour = 2 }]\npolygons = []\n",
    );
    assert!(bad.err().expect("refused").to_string().contains("colour"));
}

fn shape_strategy() -> impl Strategy<Value = World> {
    (
        (
            -3.0..3.0f64,
            -3.0..3.0f64,
            -3.0..3.0f64,
            -3.0..3.0f64,
            0.0..0.3f64,
        ),
        (-3.0..3.0f64, -3.0..3.0f64, 0.05..1.0f64),
        (-3.0..3.0f64, -3.0..3.0f64, 0.1..1.0f64, 0.1..1.0f64),
    )
        .prop_filter("wall with a length", |((x0, y0, x1, y1, _), _, _)| {
            (x1 - x0).hypot(y1 - y0) > 0.05
        })
        .prop_map(|((x0, y0, x1, y1, t), (cx, cy, r), (px, py, w, h))| World {
            walls: vec![Wall::new(p(x0, y0), p(x1, y1), t)],
            circles: vec![Circle::new(p(cx, cy), r)],
            polygons: vec![Polygon::new(vec![
                p(px, py),
                p(px + w, py),
                p(px + w * 0.5, py + h),
            ])],
        })
}

proptest! {
    /// Where a ray from outside first hits, the world's boundary is; and no shape is nearer
    /// to the origin than the hit along the ray.
    #[test]
    fn a_ray_hit_lies_on_the_boundary(
        world in shape_strategy(),
        ox in -6.0..6.0f64, oy in -6.0..6.0f64, angle in -PI..PI,
    ) {
        let o = p(ox, oy);
        prop_assume!(world.signed_distance_m(o) > 1e-6);
        let ray = Ray::new(o, angle);
        if let Some(t) = world.ray_cast_m(&ray, 100.0) {
            let hit = ray.at(t);
            prop_assert!(world.signed_distance_m(hit).abs() < 1e-7, "hit {hit:?} at {t}");
            // Sphere tracing along the ray cannot have met a shape before t.
            prop_assert!(t >= world.signed_distance_m(o) - 1e-9);
            // Just before the hit the ray is outside every shape.
            let before = ray.at((t - 1e-4).max(0.0));
            prop_assert!(world.signed_distance_m(before) > -1e-9);
        } else {
            // A miss: points along the ray stay outside.
            for k in 0..200 {
                let q = ray.at(k as f64 * 0.05);
                prop_assert!(world.signed_distance_m(q) > -1e-9, "{q:?} inside");
            }
        }
    }

    #[test]
    fn the_closest_point_is_at_the_distance(
        world in shape_strategy(), x in -6.0..6.0f64, y in -6.0..6.0f64,
    ) {
        let q = p(x, y);
        for s in world.shapes() {
            let c = s.closest_point(q);
            prop_assert!((q.distance_m(c) - s.distance_m(q)).abs() < 1e-9);
            prop_assert!(s.signed_distance_m(c) < 1e-9);
        }
    }
}

#[test]
fn sensor_beams_spread_over_the_field_of_view() {
    let full = SensorSettings {
        beams: 4,
        ..SensorSettings::default()
    };
    let angles: Vec<f64> = (0..4).map(|i| full.beam_angle_rad(i)).collect();
    for (a, e) in angles.iter().zip([0.0, FRAC_PI_2, PI, 3.0 * FRAC_PI_2]) {
        assert!((a - e).abs() < TOL, "{angles:?}");
    }
    let front = SensorSettings {
        beams: 3,
        fov_rad: PI,
        ..SensorSettings::default()
    };
    assert!((front.beam_angle_rad(0) + FRAC_PI_2).abs() < TOL);
    assert!(front.beam_angle_rad(1).abs() < TOL);
    assert!((front.beam_angle_rad(2) - FRAC_PI_2).abs() < TOL);
    assert!(SensorSettings::default().check().is_ok());
    let field = |s: SensorSettings| s.check().expect_err("refused").0;
    let d = SensorSettings::default();
    assert_eq!(field(SensorSettings { beams: 0, ..d }), "beams");
    assert_eq!(
        field(SensorSettings {
            beams: MAX_BEAMS as u32 + 1,
            ..d
        }),
        "beams"
    );
    assert_eq!(field(SensorSettings { fov_rad: 7.0, ..d }), "fov_rad");
    assert_eq!(
        field(SensorSettings {
            range_max_m: f64::INFINITY,
            ..d
        }),
        "range_max_m"
    );
    assert_eq!(
        field(SensorSettings {
            noise_std_m: -0.1,
            ..d
        }),
        "noise_std_m"
    );
}

/// A disc moving along a segment is found at its first contact with each kind of shape, a
/// segment longer than the shape is thick included.
#[test]
fn a_moving_disc_touches_each_shape_at_its_first_contact() {
    let r = 0.01;
    let thin = World {
        walls: vec![Wall::new(p(1.0, -1.0), p(1.0, 1.0), 0.001)],
        ..World::default()
    };
    // One move from x = 0 to x = 5: the end point is far beyond the wall.
    let t = thin.first_contact_m(p(0.0, 0.0), p(5.0, 0.0), r);
    assert!(
        (t.expect("touches") - (1.0 - 0.0005 - r)).abs() < TOL,
        "{t:?}"
    );
    assert!(
        thin.signed_distance_m(p(5.0, 0.0)) > r,
        "the end alone sees nothing"
    );
    // Short of the wall, and past its end: no contact.
    assert_eq!(thin.first_contact_m(p(0.0, 0.0), p(0.5, 0.0), r), None);
    assert_eq!(thin.first_contact_m(p(0.0, 1.2), p(5.0, 1.2), r), None);
    // Grazing its rounded end: the disc meets the end cap off its axis.
    let t = thin.first_contact_m(p(0.0, 1.0 + r), p(5.0, 1.0 + r), r);
    let expected = 1.0 - ((0.0005 + r).powi(2) - r * r).sqrt();
    assert!((t.expect("grazes") - expected).abs() < TOL, "{t:?}");

    let post = World {
        circles: vec![Circle::new(p(2.0, 0.0), 0.0)],
        ..World::default()
    };
    let t = post.first_contact_m(p(0.0, 0.0), p(4.0, 0.0), 0.1);
    assert!((t.expect("touches") - 1.9).abs() < TOL, "{t:?}");
    assert_eq!(post.first_contact_m(p(0.0, 0.2), p(4.0, 0.2), 0.1), None);

    let tri = World {
        polygons: vec![Polygon::new(vec![p(1.0, -0.5), p(1.2, 0.5), p(1.4, -0.5)])],
        ..World::default()
    };
    // Straight up through the triangle's base at x = 1.2: the base is at y = -0.5.
    let t = tri.first_contact_m(p(1.2, -2.0), p(1.2, 3.0), r);
    assert!((t.expect("touches") - (1.5 - r)).abs() < TOL, "{t:?}");
    // Just over its apex: the disc meets the corner, rounded by its radius.
    let t = tri.first_contact_m(p(0.0, 0.5 + 0.5 * r), p(3.0, 0.5 + 0.5 * r), r);
    let expected = 1.2 - (r * r - 0.25 * r * r).sqrt();
    assert!((t.expect("grazes") - expected).abs() < TOL, "{t:?}");
    // Starting in contact, and not moving.
    assert_eq!(tri.first_contact_m(p(1.2, 0.0), p(3.0, 0.0), r), Some(0.0));
    assert_eq!(tri.first_contact_m(p(1.2, 0.0), p(1.2, 0.0), r), Some(0.0));
    assert_eq!(tri.first_contact_m(p(0.0, 0.0), p(0.0, 0.0), r), None);
    assert_eq!(
        World::default().first_contact_m(p(0.0, 0.0), p(9.0, 0.0), r),
        None
    );
}

#[test]
fn a_segment_clearance_is_its_closest_approach() {
    let world = World {
        walls: vec![Wall::new(p(3.0, -1.0), p(3.0, 1.0), 0.2)],
        circles: vec![Circle::new(p(1.0, 1.0), 0.0)],
        polygons: vec![square()],
    };
    let post = &world.circles[0];
    // Passing under the post at y = 0.7: 0.3 m, though both ends are farther.
    assert!((post.segment_signed_distance_m(p(0.0, 0.7), p(2.0, 0.7)) - 0.3).abs() < TOL);
    let wall = &world.walls[0];
    assert!((wall.segment_signed_distance_m(p(2.0, 2.0), p(4.0, 2.0)) - 0.9).abs() < TOL);
    assert!((wall.segment_signed_distance_m(p(2.0, 0.0), p(4.0, 0.0)) + 0.1).abs() < TOL);
    let sq = &world.polygons[0];
    assert!((sq.segment_signed_distance_m(p(2.0, 0.5), p(1.5, 0.5)) - 0.5).abs() < TOL);
    assert_eq!(sq.segment_signed_distance_m(p(-1.0, 0.5), p(2.0, 0.5)), 0.0);
    assert!((sq.segment_signed_distance_m(p(0.5, 0.25), p(2.0, 0.5)) + 0.25).abs() < TOL);
    assert_eq!(
        World::default().segment_signed_distance_m(p(0.0, 0.0), p(1.0, 0.0)),
        f64::INFINITY
    );
}

proptest! {
    /// The contact a moving disc reports is where its centre is one radius from the world,
    /// and no sample of the move before it is closer.
    #[test]
    fn the_first_contact_is_at_the_radius_and_nothing_earlier_touches(
        world in shape_strategy(),
        ox in -6.0..6.0f64, oy in -6.0..6.0f64, angle in -PI..PI, len in 0.01..12.0f64,
        r in 0.001..0.3f64,
    ) {
        let a = p(ox, oy);
        prop_assume!(world.signed_distance_m(a) > r + 1e-6);
        let b = Ray::new(a, angle).at(len);
        let (ray, _) = Ray::through(a, b).expect("a move");
        let hit = world.first_contact_m(a, b, r);
        let until = hit.unwrap_or(len);
        for k in 0..400 {
            let q = ray.at(until * k as f64 / 400.0);
            prop_assert!(world.signed_distance_m(q) > r - 1e-9, "{q:?} overlaps before {until}");
        }
        match hit {
            Some(t) => prop_assert!((world.signed_distance_m(ray.at(t)) - r).abs() < 1e-7),
            None => prop_assert!(world.segment_signed_distance_m(a, b) > r - 1e-9),
        }
    }

    /// Outside the shapes the segment clearance is the closest sampled point's distance (to
    /// the sampling's spacing), never above it; a segment that enters a shape has none.
    #[test]
    fn the_segment_clearance_bounds_every_point_of_it(
        world in shape_strategy(),
        ax in -6.0..6.0f64, ay in -6.0..6.0f64, bx in -6.0..6.0f64, by in -6.0..6.0f64,
    ) {
        let (a, b) = (p(ax, ay), p(bx, by));
        let d = world.segment_signed_distance_m(a, b);
        let mut sampled = f64::INFINITY;
        for k in 0..=1000 {
            let s = k as f64 / 1000.0;
            let q = p(ax + s * (bx - ax), ay + s * (by - ay));
            sampled = sampled.min(world.signed_distance_m(q));
        }
        if sampled > 0.0 {
            prop_assert!(d <= sampled + 1e-9, "{d} above sampled {sampled}");
            prop_assert!(sampled - d < 0.02, "{d} vs sampled {sampled}");
        } else {
            prop_assert!(d <= 1e-9, "{d}: the segment enters a shape");
        }
    }
}
