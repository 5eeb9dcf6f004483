use super::*;

#[test]
fn paper_scenario_has_the_papers_values() {
    let (s, warnings) = Scenario::parse(PAPER_TOML, "paper").expect("valid");
    assert!(warnings.is_empty(), "{warnings:?}");
    assert_eq!(s.obstacles.len(), 3);
    assert_eq!((s.goal.x_m, s.goal.y_m), (2.5, 2.5));
    assert_eq!(s.apf, ApfParams::default());
    assert_eq!(s.controller, ControllerParams::default());
    assert_eq!(s.robot, RobotParams::default());
    assert!((s.robot.pi_period_s(0.480) - 0.033).abs() < 1e-12);
    assert!((s.robot.lag_s(0.480) - 0.051).abs() < 1e-12);
}

const MINIMAL: &str = "[start]\nx_m = 0.0\ny_m = 0.0\n[goal]\nx_m = 1.0\ny_m = 1.0\n";

/// Each bad input is refused, and the message names the key (or the problem) it is about.
#[test]
fn bad_scenarios_are_refused_with_the_key_named() {
    let cases: &[(&str, String, &str)] = &[
        ("empty file", String::new(), "is empty"),
        ("whitespace only", "  \n\n".into(), "is empty"),
        ("unknown key", format!("{MINIMAL}colour = 3\n"), "colour"),
        ("unknown nested key", format!("{MINIMAL}[apf]\nxii = 2\n"), "xii"),
        ("missing goal", "[start]\nx_m = 0\ny_m = 0\n".into(), "goal"),
        ("wrong type", format!("{MINIMAL}[apf]\nxi = \"two\"\n"), "xi"),
        ("NaN", format!("{MINIMAL}[apf]\neta = nan\n"), "apf.eta"),
        ("infinite", "[start]\nx_m = inf\ny_m = 0\n[goal]\nx_m = 1\ny_m = 1\n".into(), "start.x_m"),
        (
            "negative radius",
            format!("{MINIMAL}[[obstacles]]\nx_m = 3\ny_m = 3\nradius_m = -0.2\n"),
            "obstacles[0].radius_m",
        ),
        (
            "start inside obstacle",
            format!("{MINIMAL}[[obstacles]]\nx_m = 0.1\ny_m = 0.0\nradius_m = 0.2\n"),
            "covers the start",
        ),
        (
            "goal inside obstacle",
            format!("{MINIMAL}[[obstacles]]\nx_m = 5\ny_m = 5\n[[obstacles]]\nx_m = 1.05\ny_m = 1.0\nradius_m = 0.1\n"),
            "obstacles[1]",
        ),
        ("gamma not above 1", format!("{MINIMAL}[apf]\ngamma = 1.0\n"), "apf.gamma"),
        ("zero precision", "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 1\ny_m = 1\nprecision_radius_m = 0\n".into(), "precision_radius_m"),
        ("too many PI periods", format!("{MINIMAL}[robot]\npi_periods_per_cycle = 20\n"), "pi_periods_per_cycle"),
        ("PI periods overflow the cycle", format!("{MINIMAL}[robot]\npi_period_fraction = 0.1\n"), "pi_period_fraction"),
        ("dead zone above pwm", format!("{MINIMAL}[robot.motor]\ndead_zone_pwm = 300\n"), "dead_zone_pwm"),
        // Values that once passed validation and overflowed in the planner or the plots.
        ("an overflowing gain", format!("{MINIMAL}[apf]\nxi = 1e308\n"), "`apf.xi` is 1e308: it must be greater than 0 and at most 1000000"),
        ("an overflowing repulsion", format!("{MINIMAL}[apf]\neta = 1e7\n"), "apf.eta"),
        ("a decay rate beyond 10", format!("{MINIMAL}[apf]\ngamma = 400\n"), "at most 10"),
        ("an influence radius beyond the world", format!("{MINIMAL}[apf]\nrho0_m = 1e308\n"), "apf.rho0_m"),
        ("a precision radius beyond the world", "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 1\ny_m = 1\nprecision_radius_m = 1e308\n".into(), "goal.precision_radius_m"),
        ("a start beyond the world", "[start]\nx_m = 1e308\ny_m = 0\n[goal]\nx_m = 1\ny_m = 1\n".into(), "`start.x_m` is 1e308: it must lie within ±10000 m"),
        ("a goal beyond the world", "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 1\ny_m = -2e4\n".into(), "goal.y_m"),
        ("a wall beyond the world", format!("{MINIMAL}[[walls]]\nfrom = [3, 3]\nto = [3, 1e9]\n"), "walls[0].to"),
        ("a circle bigger than the world", format!("{MINIMAL}[[circles]]\ncentre = [3, 3]\nradius_m = 1e5\n"), "circles[0].radius_m"),
        ("a body of 1e-300 m", format!("{MINIMAL}[robot]\nbody_radius_m = 1e-300\n"), "robot.body_radius_m"),
        ("a wheel speed limit of 1e300", format!("{MINIMAL}[controller]\nwheel_speed_max_rad_s = 1e300\n"), "wheel_speed_max_rad_s"),
        ("a controller gain of 1e308", format!("{MINIMAL}[controller]\nk_right = 1e308\n"), "controller.k_right"),
    ];
    for (what, text, needle) in cases {
        match Scenario::parse(text, "case.toml") {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(needle),
                    "{what}: {msg:?} does not name {needle:?}"
                );
                assert!(
                    msg.contains("case.toml"),
                    "{what}: {msg:?} does not name the file"
                );
            }
        }
    }
}

#[test]
fn syntax_errors_carry_the_line() {
    let err = Scenario::parse(&format!("{MINIMAL}[apf]\nxi = = 2\n"), "x.toml").unwrap_err();
    assert!(err.to_string().contains("line 8"), "{err}");
}

#[test]
fn goal_inside_influence_radius_warns() {
    let text = format!("{MINIMAL}[[obstacles]]\nx_m = 1.5\ny_m = 1.0\n");
    let (_, warnings) = Scenario::parse(&text, "w.toml").expect("valid");
    assert_eq!(warnings.len(), 1);
    assert!(warnings[0].contains("obstacles[0]") && warnings[0].contains("influence"));
}

#[test]
fn clearance_uses_the_body_radius() {
    let text = format!("{MINIMAL}[[obstacles]]\nx_m = 3.0\ny_m = 0.0\nradius_m = 0.5\n");
    let (s, _) = Scenario::parse(&text, "c.toml").expect("valid");
    assert!((s.clearance_m(0.0, 0.0) - 2.5).abs() < 1e-12);
}

const ROOM: &str = "[start]\nx_m = 0.0\ny_m = 0.0\n[goal]\nx_m = 2.0\ny_m = 0.0\n";

#[test]
fn the_world_holds_walls_circles_polygons_and_the_obstacles() {
    let text = format!(
        "perception = \"sensed\"\n{ROOM}\
         [[obstacles]]\nx_m = 1.0\ny_m = 1.0\n\
         [[walls]]\nfrom = [-1, -1]\nto = [3, -1]\nthickness_m = 0.1\n\
         [[circles]]\ncentre = [1, -0.5]\nradius_m = 0.2\n\
         [[polygons]]\npoints = [[3, 1], [4, 1], [3.5, 2]]\n\
         [robot]\nbody_radius_m = 0.12\n[sensor]\nbeams = 90\n"
    );
    let (s, _) = Scenario::parse(&text, "w.toml").expect("valid");
    assert_eq!(s.perception, Perception::Sensed);
    assert_eq!(s.robot.body_radius_m, 0.12);
    assert_eq!(s.sensor.beams, 90);
    assert!(s.has_shapes());
    let w = s.world();
    assert_eq!(
        (w.walls.len(), w.circles.len(), w.polygons.len()),
        (1, 2, 1)
    );
    // The point obstacle is a circle of radius 0.
    assert_eq!(w.circles[0], Circle::new(Point2::new(1.0, 1.0), 0.0));
    // Clearance: from the start the circle's surface (1.118 - 0.2 m) is nearer than the
    // wall's face (0.95 m); from (1, 0) the circle is 0.3 m away.
    assert!((s.clearance_m(0.0, 0.0) - (1.25f64.sqrt() - 0.2)).abs() < 1e-12);
    assert!((s.clearance_m(-0.9, -0.5) - 0.45).abs() < 1e-12);
    assert!((s.clearance_m(1.0, 0.0) - 0.3).abs() < 1e-12);
    // The paper's file: known obstacles, its points only, the default body radius.
    let paper = Scenario::paper();
    assert_eq!(paper.perception, Perception::Known);
    assert!(!paper.has_shapes());
    assert_eq!(paper.robot.body_radius_m, 0.10);
    assert_eq!(paper.world().circles.len(), 3);
}

/// The new keys are refused as the old ones are: the key named, and why.
#[test]
fn bad_shapes_and_sensor_settings_are_refused_with_the_key_named() {
    let cases: &[(&str, String, &str)] = &[
        (
            "zero-length wall",
            format!("{ROOM}[[walls]]\nfrom = [1, 1]\nto = [1, 1]\n"),
            "walls[0].to",
        ),
        (
            "negative thickness",
            format!("{ROOM}[[walls]]\nfrom = [1, 1]\nto = [2, 1]\nthickness_m = -1\n"),
            "walls[0].thickness_m",
        ),
        (
            "nan wall",
            format!("{ROOM}[[walls]]\nfrom = [nan, 1]\nto = [2, 1]\n"),
            "walls[0].from",
        ),
        (
            "unknown wall key",
            format!("{ROOM}[[walls]]\nfrom = [0, 1]\nto = [2, 1]\nheight_m = 1\n"),
            "height_m",
        ),
        (
            "wall with 3 coordinates",
            format!("{ROOM}[[walls]]\nfrom = [0, 1, 2]\nto = [2, 1]\n"),
            "two numbers",
        ),
        (
            "zero circle",
            format!("{ROOM}[[circles]]\ncentre = [1, 1]\nradius_m = 0\n"),
            "circles[0].radius_m",
        ),
        (
            "infinite circle",
            format!("{ROOM}[[circles]]\ncentre = [1, inf]\nradius_m = 1\n"),
            "circles[0].centre",
        ),
        (
            "two-point polygon",
            format!("{ROOM}[[polygons]]\npoints = [[0, 1], [1, 1]]\n"),
            "polygons[0].points",
        ),
        (
            "flat polygon",
            format!("{ROOM}[[polygons]]\npoints = [[0, 1], [1, 1], [2, 1]]\n"),
            "polygons[0].points",
        ),
        (
            "nan polygon corner",
            format!("{ROOM}[[polygons]]\npoints = [[0, 1], [1, 1], [2, nan]]\n"),
            "polygons[0].points[2]",
        ),
        (
            "start in a wall",
            format!("{ROOM}[[walls]]\nfrom = [0, -1]\nto = [0, 1]\n"),
            "walls[0]` covers the start",
        ),
        (
            "goal in a polygon",
            format!("{ROOM}[[polygons]]\npoints = [[1.5, -1], [2.5, -1], [2, 1]]\n"),
            "polygons[0]` covers the goal",
        ),
        (
            "start touching a circle",
            format!("{ROOM}[[circles]]\ncentre = [0, 0.3]\nradius_m = 0.25\n"),
            "circles[0]` is 0.050 m from the start",
        ),
        (
            "goal touching a wall",
            format!("{ROOM}[[walls]]\nfrom = [2.05, -1]\nto = [2.05, 1]\nthickness_m = 0.02\n"),
            "body radius",
        ),
        (
            "point obstacle beside the start",
            format!("{ROOM}[[obstacles]]\nx_m = 0.05\ny_m = 0.05\n"),
            "obstacles[0]",
        ),
        (
            "zero body radius",
            format!("{ROOM}[robot]\nbody_radius_m = 0\n"),
            "robot.body_radius_m",
        ),
        (
            "bad perception",
            format!("perception = \"guessed\"\n{ROOM}"),
            "guessed",
        ),
        (
            "no beams",
            format!("{ROOM}[sensor]\nbeams = 0\n"),
            "sensor.beams",
        ),
        (
            "too many beams",
            format!("{ROOM}[sensor]\nbeams = 5000\n"),
            "sensor.beams",
        ),
        (
            "wide fov",
            format!("{ROOM}[sensor]\nfov_rad = 7\n"),
            "sensor.fov_rad",
        ),
        (
            "no range",
            format!("{ROOM}[sensor]\nrange_max_m = 0\n"),
            "sensor.range_max_m",
        ),
        (
            "negative noise",
            format!("{ROOM}[sensor]\nnoise_std_m = -1\n"),
            "sensor.noise_std_m",
        ),
        (
            "unknown sensor key",
            format!("{ROOM}[sensor]\nrate = 5\n"),
            "rate",
        ),
    ];
    for (what, text, needle) in cases {
        match Scenario::parse(text, "case.toml") {
            Ok(_) => panic!("{what}: accepted"),
            Err(e) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(needle),
                    "{what}: {msg:?} does not name {needle:?}"
                );
                assert!(
                    msg.contains("case.toml"),
                    "{what}: {msg:?} does not name the file"
                );
            }
        }
    }
}

/// Every file shipped in scenarios/ loads and validates.
#[test]
fn every_shipped_scenario_is_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).expect("scenarios/") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "toml") {
            let (s, warnings) = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
            assert!(s.name != "unnamed", "{}: give it a name", path.display());
            println!(
                "{}: {} warning(s) {warnings:?}",
                path.display(),
                warnings.len()
            );
            n += 1;
        }
    }
    assert!(n >= 5, "only {n} scenario files");
}

/// A world past its size limits is refused naming the list and the limit; a file past
/// MAX_SCENARIO_BYTES is refused from its size, before it is read or parsed.
#[test]
fn worlds_past_the_size_limits_are_refused() {
    let far = |i: usize| 10.0 + i as f64;
    let walls: String = (0..=MAX_WALLS)
        .map(|i| format!("[[walls]]\nfrom = [{0}, 5]\nto = [{0}, 6]\n", far(i)))
        .collect();
    let circles: String = (0..=MAX_CIRCLES)
        .map(|i| format!("[[circles]]\ncentre = [{}, 5]\nradius_m = 0.1\n", far(i)))
        .collect();
    let points: String = (0..=MAX_POINTS)
        .map(|i| format!("[[obstacles]]\nx_m = {}\ny_m = 5\n", far(i)))
        .collect();
    let corners: Vec<String> = (0..=MAX_POLYGON_POINTS)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / (MAX_POLYGON_POINTS + 1) as f64;
            format!("[{}, {}]", 20.0 + a.cos(), 20.0 + a.sin())
        })
        .collect();
    let polygon = format!("[[polygons]]\npoints = [{}]\n", corners.join(", "));
    let small = "[[polygons]]\npoints = [[30, 30], [31, 30], [30, 31]]\n";
    let polygons = small.repeat(MAX_POLYGONS + 1);
    let cases = [
        (walls, "`walls` has 1001 entries: at most 1000"),
        (circles, "`circles` has 1001 entries: at most 1000"),
        (points, "`obstacles` has 1001 entries: at most 1000"),
        (polygon, "`polygons[0].points` has 257 corners: at most 256"),
        (polygons, "`polygons` has 257 entries: at most 256"),
    ];
    for (world, words) in cases {
        let e = Scenario::parse(&format!("{MINIMAL}{world}"), "t").expect_err(words);
        assert!(e.to_string().contains(words), "{words:?} not in {e}");
    }
    let at_the_limit: String = (0..MAX_WALLS)
        .map(|i| format!("[[walls]]\nfrom = [{0}, 5]\nto = [{0}, 6]\n", far(i)))
        .collect();
    assert!(Scenario::parse(&format!("{MINIMAL}{at_the_limit}"), "t").is_ok());

    let dir = std::env::temp_dir().join(format!("apfnav-scenario-size-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let huge = dir.join("huge.toml");
    let file = std::fs::File::create(&huge).expect("create");
    file.set_len(MAX_SCENARIO_BYTES + 1).expect("a sparse file");
    let e = Scenario::load(&huge).expect_err("too big");
    assert!(
        e.to_string()
            .contains("1048577 bytes: a scenario has at most 1048576"),
        "{e}"
    );
    let text = " ".repeat(MAX_SCENARIO_BYTES as usize + 1);
    let e = Scenario::parse(&text, "t").expect_err("too big");
    assert!(e.to_string().contains("at most 1048576"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Waypoints are validated as the goal is: finite, within the world's bound, a positive
/// precision radius, clear of every obstacle by the body radius; each failure names its key.
#[test]
fn bad_waypoints_are_refused_with_the_key_named() {
    let wp = |body: &str| format!("{MINIMAL}[[waypoints]]\nx_m = 0.5\ny_m = 0.0\n{body}");
    let cases: &[(&str, String, &str)] = &[
        (
            "NaN",
            format!("{MINIMAL}[[waypoints]]\nx_m = nan\ny_m = 0\n"),
            "`waypoints[0].x_m` is NaN",
        ),
        (
            "beyond the world",
            format!("{MINIMAL}[[waypoints]]\nx_m = 0\ny_m = 3e4\n"),
            "`waypoints[0].y_m` is 30000",
        ),
        (
            "zero precision",
            wp("precision_radius_m = 0\n"),
            "waypoints[0].precision_radius_m",
        ),
        (
            "inside a point obstacle's circle",
            wp("[[obstacles]]\nx_m = 0.55\ny_m = 0\nradius_m = 0.1\n"),
            "`obstacles[0]` at (0.55, 0) with radius 0.1 m covers waypoints[0] (0.5, 0)",
        ),
        (
            "inside a wall",
            wp("[[walls]]\nfrom = [0.5, -1]\nto = [0.5, -0.05]\nthickness_m = 0.05\n"),
            "`walls[0]` is 0.025 m from waypoints[0] (0.5, 0), closer than the robot's body",
        ),
        ("an unknown key", wp("heading = 1\n"), "heading"),
    ];
    for (what, text, needle) in cases {
        let e = Scenario::parse(text, "t").expect_err(what).to_string();
        assert!(e.contains(needle), "{what}: {e}");
    }
    let many: String = (0..=MAX_WAYPOINTS)
        .map(|i| format!("[[waypoints]]\nx_m = {}\ny_m = 0.5\n", i as f64 * 0.01))
        .collect();
    let e = Scenario::parse(&format!("{MINIMAL}{many}"), "t").expect_err("too many");
    assert!(
        e.to_string()
            .contains("`waypoints` has 63 entries: at most 62"),
        "{e}"
    );
}

#[test]
fn the_goals_are_the_waypoints_in_order_then_the_goal() {
    let text = format!(
        "{MINIMAL}[[waypoints]]\nx_m = 0.5\ny_m = 0\n\
         [[waypoints]]\nx_m = 0.5\ny_m = 0.5\nprecision_radius_m = 0.3\n"
    );
    let (s, _) = Scenario::parse(&text, "t").expect("valid");
    let goals: Vec<(f64, f64, f64)> = s
        .goals()
        .iter()
        .map(|g| (g.x_m, g.y_m, g.precision_radius_m))
        .collect();
    assert_eq!(goals, [(0.5, 0.0, 0.1), (0.5, 0.5, 0.3), (1.0, 1.0, 0.1)]);
    assert_eq!(Scenario::paper().goals(), [Scenario::paper().goal]);
}
