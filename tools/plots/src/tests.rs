use super::*;
use shared_types::{
    CycleReport, PoseEstimate, PoseSample, SetpointSample, Stamp, Telemetry, WheelPair,
    STATUS_SIMULATED,
};
use std::io::Write;

const CYCLES: u64 = 40;
const PERIODS: u32 = 13;
const VORTEX: std::ops::Range<u64> = 15..25;

fn write_jsonl<T: serde::Serialize>(path: &Path, samples: &[T]) {
    let mut f = std::fs::File::create(path).expect("create jsonl");
    for (i, s) in samples.iter().enumerate() {
        let line = serde_json::json!({ "log_ns": 1000 * i as u64, "sample": s });
        writeln!(f, "{line}").expect("write jsonl");
    }
}

/// A run from the start (0,0) towards the goal (2.5,2.5) on a bend, with odometry drifting,
/// the vortex field active in cycles 15-24 and every stamp set.
fn synthetic_run(dir: &Path) {
    let log = dir.join("log");
    std::fs::create_dir_all(&log).expect("mkdir");
    let (mut tel, mut pose, mut set, mut rep) = (vec![], vec![], vec![], vec![]);
    for c in 1..=CYCLES {
        let f = c as f64 / CYCLES as f64;
        let (x, y) = (
            2.5 * f + 0.4 * (f * std::f64::consts::PI).sin(),
            2.5 * f - 0.4 * (f * std::f64::consts::PI).sin(),
        );
        let mut stamps = shared_types::Stamps::default();
        for (i, s) in Stamp::ALL.iter().enumerate() {
            // 10 us, 20 us, ... apart, growing with the cycle.
            stamps.set(*s, 1_000_000_000 * c + (i as u64) * (10_000 + 100 * c));
        }
        let header = shared_types::Header {
            cycle: c,
            seq: c,
            stamps,
        };
        let mut t = Telemetry {
            header,
            n_periods: PERIODS,
            status: STATUS_SIMULATED,
            pi_period_s: 0.033,
            lag_s: 0.051,
            true_pose: PoseSample {
                x_m: x,
                y_m: y,
                theta_rad: 0.0,
            },
            ..Default::default()
        };
        for i in 0..PERIODS as usize {
            t.measured[i] = WheelPair {
                right_rad_s: 5.0 + 0.1 * i as f64,
                left_rad_s: 4.0 - 0.1 * i as f64,
            };
        }
        tel.push(t);
        let drifted = PoseSample {
            x_m: x * 1.03,
            y_m: y * 0.98,
            theta_rad: 0.0,
        };
        pose.push(PoseEstimate {
            header,
            pose: drifted,
            ..Default::default()
        });
        set.push(SetpointSample {
            header,
            wheels: WheelPair {
                right_rad_s: 5.5,
                left_rad_s: 3.5 + 0.02 * c as f64,
            },
            input_pose: drifted,
            vortex_active: VORTEX.contains(&c) as u32,
            ..Default::default()
        });
        rep.push(CycleReport {
            header,
            ..Default::default()
        });
    }
    write_jsonl(&log.join("telemetry.jsonl"), &tel);
    write_jsonl(&log.join("pose.jsonl"), &pose);
    write_jsonl(&log.join("setpoint.jsonl"), &set);
    write_jsonl(&log.join("cycle_report.jsonl"), &rep);
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Occurrences of `<tag` whose element text contains `needle`.
fn count_elements(svg: &str, tag: &str, needle: &str) -> usize {
    svg.split(&format!("<{tag}"))
        .skip(1)
        .filter(|e| {
            e.split('>')
                .next()
                .is_some_and(|attrs| attrs.contains(needle))
        })
        .count()
}

fn assert_svg(svg: &str) {
    assert!(svg.trim_start().starts_with("<svg"), "not an SVG");
    assert!(svg.trim_end().ends_with("</svg>"), "SVG not closed");
}

#[test]
fn plot_run_writes_the_four_pictures() {
    let tmp = tempfile::tempdir().expect("temp dir");
    // PLOTS_KEEP=DIR keeps the pictures there to look at.
    let keep = std::env::var_os("PLOTS_KEEP").map(std::path::PathBuf::from);
    let run = keep
        .unwrap_or_else(|| tmp.path().to_path_buf())
        .join("run-a");
    synthetic_run(&run);
    let files = plot_run(&run, &Scenario::paper()).expect("plots");
    let names: Vec<String> = files
        .iter()
        .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    assert_eq!(
        names,
        [
            "trajectory.svg",
            "trajectory.png",
            "wheel_speeds.svg",
            "latency.svg"
        ]
    );
    for f in &files {
        let len = std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
        assert!(len > 1000, "{} is {len} bytes", f.display());
    }

    // Trajectory: legend labels, influence circles as data-unit polylines, vortex markers.
    let svg = read(&run.join("trajectory.svg"));
    assert_svg(&svg);
    for label in [
        "run-a: true path",
        "run-a: odometry",
        "run-a: vortex field active",
        "obstacle",
        "start",
        "goal, precision radius 0.1 m",
        "influence radius rho0 = 1 m",
    ] {
        assert!(
            svg.contains(&format!(">{label}<")) || svg.contains(&format!(">\n{label}\n<")),
            "legend label {label:?} missing"
        );
    }
    // 3 influence circles + their legend line, all in the influence grey.
    assert_eq!(count_elements(&svg, "polyline", "#969696"), 4);
    // One marker per vortex cycle + the legend's.
    assert_eq!(
        count_elements(&svg, "circle", "#FF7F0E"),
        VORTEX.count() + 1
    );
    // Obstacles: 3 + legend.
    assert_eq!(count_elements(&svg, "circle", "#000000"), 4);

    // The PNG: signature, and not blank.
    let png = std::fs::read(run.join("trajectory.png")).expect("png");
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "PNG signature");

    // Wheel speeds: two panels, one point per PI period per panel (+ legend markers).
    let svg = read(&run.join("wheel_speeds.svg"));
    assert_svg(&svg);
    assert!(svg.contains("right wheel") && svg.contains("left wheel"));
    let measured = count_elements(&svg, "circle", "#D62728");
    assert_eq!(measured, 2 * (CYCLES as usize * PERIODS as usize + 1));
    assert_eq!(
        svg.matches(">setpoint<").count() + svg.matches(">\nsetpoint\n<").count(),
        2
    );

    // Latency: one panel per span, each with every cycle, and a budget line per panel.
    let svg = read(&run.join("latency.svg"));
    assert_svg(&svg);
    for (name, _, _) in SPANS {
        assert!(
            svg.contains(&format!("{name}: n={CYCLES} ")),
            "panel {name} missing or without {CYCLES} samples"
        );
    }
    // 8 budget lines + 8 legend lines.
    assert_eq!(count_elements(&svg, "polyline", "#FF0000"), 16);
}

#[test]
fn two_runs_share_one_trajectory_picture() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    synthetic_run(&a);
    synthetic_run(&b);
    // Run b has no simulated telemetry: only its odometry is drawn.
    std::fs::remove_file(b.join("log/telemetry.jsonl")).expect("rm");
    let out = tmp.path().join("both.svg");
    trajectory_svg(&[("first", &a), ("second", &b)], &Scenario::paper(), &out).expect("plot");
    let svg = read(&out);
    assert!(svg.contains("first: true path") && svg.contains("first: odometry"));
    assert!(svg.contains("second: odometry"));
    assert!(!svg.contains("second: true path"));
    let png = tmp.path().join("both.png");
    trajectory_png(&[("first", &a), ("second", &b)], &Scenario::paper(), &png).expect("png");
    assert!(std::fs::read(&png).expect("png").starts_with(b"\x89PNG"));
}

#[test]
fn equal_ranges_give_both_axes_the_same_scale() {
    let pts = [(0.0, 0.0), (4.0, 1.0)];
    let (x, y) = trajectory::equal_ranges(pts.into_iter(), (800, 600));
    let (mx, my) = ((x.end - x.start) / 800.0, (y.end - y.start) / 600.0);
    assert!((mx - my).abs() < 1e-12, "{mx} vs {my} m/px");
    assert!(x.start < 0.0 && x.end > 4.0 && y.start < 0.0 && y.end > 1.0);
    let ring = trajectory::circle_points(1.0, 2.0, 0.5, 100);
    assert!(ring
        .iter()
        .all(|(px, py)| ((px - 1.0).hypot(py - 2.0) - 0.5).abs() < 1e-12));
}

#[test]
fn a_bad_line_is_an_error_naming_file_and_line_but_a_cut_last_line_is_not() {
    let tmp = tempfile::tempdir().expect("temp dir");
    synthetic_run(tmp.path());
    let pose = tmp.path().join("log/pose.jsonl");
    let text = read(&pose);
    // A cut last line (a killed logger) is skipped.
    std::fs::write(&pose, format!("{text}{{\"log_ns\":5,\"sam")).expect("write");
    let log = RunLog::read(tmp.path()).expect("a cut last line is fine");
    assert_eq!(log.pose.len(), CYCLES as usize);
    // A broken line in the middle is not.
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "{\"log_ns\": 1, \"sample\": 7}";
    std::fs::write(&pose, lines.join("\n") + "\n").expect("write");
    let err = plot_run(tmp.path(), &Scenario::paper()).expect_err("must fail");
    let msg = err.to_string();
    assert!(
        msg.contains("pose.jsonl") && msg.contains("line 3"),
        "{msg}"
    );
    // Not a run directory.
    let err = plot_run(&tmp.path().join("nope"), &Scenario::paper()).expect_err("must fail");
    assert!(err.to_string().contains("nope"), "{err}");
}

#[test]
fn spans_match_the_stamp_order() {
    let tmp = tempfile::tempdir().expect("temp dir");
    synthetic_run(tmp.path());
    let log = RunLog::read(tmp.path()).expect("read");
    // Cycle 1: consecutive stamps 10.1 us apart, e2e 7 of them.
    let hop = latency::span_us(&log, Stamp::TelemetryArrived, Stamp::TelemetryPublished);
    assert!((hop[0] - 10.1).abs() < 1e-9, "{}", hop[0]);
    let e2e = latency::span_us(&log, Stamp::TelemetryArrived, Stamp::SetpointApplied);
    assert!((e2e[0] - 70.7).abs() < 1e-9, "{}", e2e[0]);
    assert!((budget_us(tmp.path(), &log) - 480_000.0).abs() < 1e-6);
    std::fs::write(tmp.path().join("summary.json"), r#"{"budget_us": 1000.0}"#).expect("write");
    assert_eq!(budget_us(tmp.path(), &log), 1000.0);
}

/// latency.svg states the figures of summary.json (the launcher's hdrhistogram), not quantiles
/// of its own, and its tick labels read as numbers ("100 k"), not "100000.0".
#[test]
fn latency_captions_state_the_summary_figures() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let run = std::env::var_os("PLOTS_KEEP")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| tmp.path().to_path_buf())
        .join("run-s");
    synthetic_run(&run);
    let mut latency = serde_json::Map::new();
    for (i, (name, _, _)) in SPANS.iter().enumerate() {
        let i = i as f64;
        latency.insert(
            name.to_string(),
            serde_json::json!({"count": CYCLES, "p50": 11.1 + i, "p90": 20.0, "p99": 222.2 + i,
                               "p999": 300.0, "max": 3333.3 + i}),
        );
    }
    let summary = serde_json::json!({"budget_us": 480000.0, "latency_us": latency});
    std::fs::write(run.join("summary.json"), summary.to_string()).expect("summary");
    plot_run(&run, &Scenario::paper()).expect("plots");
    let svg = read(&run.join("latency.svg"));
    for (i, (name, _, _)) in SPANS.iter().enumerate() {
        let i = i as f64;
        let caption = format!(
            "{name}: n={CYCLES} p50={:.1} p99={:.1} max={:.1}",
            11.1 + i,
            222.2 + i,
            3333.3 + i
        );
        assert!(svg.contains(&caption), "caption {caption:?} missing");
    }
    let texts: Vec<&str> = svg.lines().map(str::trim).collect();
    assert!(
        !texts.iter().any(|t| t.ends_with("000.0")),
        "a tick label reads like 100000.0"
    );
    assert!(texts.contains(&"100 k"), "readable tick labels");
}

#[test]
fn tick_labels_read_as_numbers() {
    use crate::latency::tick_label;
    assert_eq!(tick_label(100_000.0), "100 k");
    assert_eq!(tick_label(1_500.0), "1.5 k");
    assert_eq!(tick_label(480_000.0), "480 k");
    assert_eq!(tick_label(2_000_000.0), "2 M");
    assert_eq!(tick_label(350.0), "350");
    assert_eq!(tick_label(0.5), "0.50");
    assert_eq!(tick_label(20.0), "20");
}

/// A scenario value that passes validation but is absurd (rho0 or the precision radius at
/// 1e308) once made the trajectory picture spin forever: the work is bounded whatever the data.
#[test]
fn absurd_scenario_values_do_not_hang_the_pictures() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let run = tmp.path().join("run-absurd");
    synthetic_run(&run);
    let mut scenario = Scenario::paper();
    scenario.apf.rho0_m = 1e308;
    scenario.goal.precision_radius_m = 1e308;
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(plot_run(&run, &scenario).map(|f| f.len()));
    });
    let done = rx
        .recv_timeout(std::time::Duration::from_secs(60))
        .expect("the pictures finish (they spun forever before)");
    assert_eq!(done.expect("plots"), 4);
}

/// Cycles of the long synthetic run: an hour at 10 ms is 360,000; a 100,000-cycle soak.
const LONG_CYCLES: u64 = 200_000;
const LONG_PERIODS: usize = 3;
/// The one cycle whose right setpoint jumps to 50 rad/s, and whose left measured speed dips
/// to -40 rad/s in one PI period (everything else stays within 3-7 rad/s).
const PEAK_CYCLE: u64 = 123_457;

/// A long run held in memory: a robot driving back and forth across the room, with a
/// setpoint peak and a measured dip of a single sample each.
fn long_log() -> RunLog {
    use crate::data::{HeaderRow, PoseEstimateRow, PoseRow, SetpointRow, TelemetryRow, WheelRow};
    let mut log = RunLog::default();
    for c in 0..LONG_CYCLES {
        let s = c as f64 / LONG_CYCLES as f64;
        let pose = PoseRow {
            x_m: 2.5 * (s * 40.0 * std::f64::consts::PI).sin().abs(),
            y_m: 2.5 * s,
            theta_rad: 0.0,
        };
        let header = HeaderRow { cycle: c };
        let wave = (c as f64 * 0.01).sin();
        let mut measured = vec![
            WheelRow {
                right_rad_s: 5.0 + wave,
                left_rad_s: 5.0 - wave,
            };
            LONG_PERIODS
        ];
        let mut set = WheelRow {
            right_rad_s: 5.0 + 2.0 * wave,
            left_rad_s: 5.0 - 2.0 * wave,
        };
        if c == PEAK_CYCLE {
            set.right_rad_s = 50.0;
            measured[1].left_rad_s = -40.0;
        }
        log.telemetry.push(TelemetryRow {
            header,
            n_periods: LONG_PERIODS as u32,
            status: STATUS_SIMULATED,
            pi_period_s: 0.003,
            lag_s: 0.001,
            measured,
            setpoint_in_force: set,
            true_pose: pose,
        });
        log.pose.push(PoseEstimateRow { header, pose });
        log.setpoint.push(SetpointRow {
            header,
            wheels: set,
            input_pose: pose,
            vortex_active: (c % 3 == 0) as u32,
        });
    }
    log
}

/// The points of every `<polyline>` with `stroke` in `svg`, one list per element.
fn polylines(svg: &str, stroke: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline")
        .skip(1)
        .filter_map(|e| e.split('>').next())
        .filter(|attrs| attrs.contains(&format!("stroke=\"{stroke}\"")))
        .filter_map(|attrs| attrs.split("points=\"").nth(1)?.split('"').next())
        .map(|pts| {
            pts.split_whitespace()
                .filter_map(|xy| {
                    let (x, y) = xy.split_once(',')?;
                    Some((x.parse().ok()?, y.parse().ok()?))
                })
                .collect()
        })
        .collect()
}

/// The pictures of a run of any length stay small, and a peak of one sample is still drawn.
#[test]
fn the_pictures_of_a_long_run_are_bounded_and_keep_their_peaks() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let log = long_log();
    let runs = [("long", &log)];
    let (traj, png, wheels) = (
        tmp.path().join("trajectory.svg"),
        tmp.path().join("trajectory.png"),
        tmp.path().join("wheel_speeds.svg"),
    );
    trajectory::trajectory_svg_logs(&runs, &Scenario::paper(), &traj).expect("trajectory");
    trajectory::trajectory_png_logs(&runs, &Scenario::paper(), &png).expect("png");
    wheels::wheel_speeds_svg_log(&log, &wheels).expect("wheels");
    for f in [&traj, &png, &wheels] {
        let len = std::fs::metadata(f).map(|m| m.len()).unwrap_or(0);
        assert!(
            (1000..2_000_000).contains(&len),
            "{} is {len} bytes",
            f.display()
        );
    }

    let svg = read(&wheels);
    // The right panel is the upper half, the left panel the lower half (800 px high). The
    // setpoint line has many points (its legend two); the measured bars are two-point lines.
    let upper = |p: &&(f64, f64)| p.1 < 400.0;
    let lower = |p: &&(f64, f64)| p.1 > 400.0;
    let line: Vec<(f64, f64)> = polylines(&svg, "#1F77B4")
        .into_iter()
        .filter(|l| l.len() > 2)
        .flatten()
        .collect();
    let bars: Vec<(f64, f64)> = polylines(&svg, "#D62728").into_iter().flatten().collect();
    // The right setpoint's 50 rad/s: its topmost point stands far above all the others
    // (3-7 rad/s), away from its own pixel columns.
    let top = line
        .iter()
        .filter(upper)
        .copied()
        .fold((0.0, f64::MAX), |a, p| if p.1 < a.1 { p } else { a });
    let rest_top = line
        .iter()
        .filter(upper)
        .filter(|p| (p.0 - top.0).abs() > 5.0)
        .map(|p| p.1)
        .fold(f64::MAX, f64::min);
    assert!(
        top.1 + 100.0 < rest_top,
        "the setpoint peak was lost: top {top:?}, the rest from {rest_top} px"
    );
    // The left measured speed's dip to -40 rad/s, likewise below all the other bars.
    let bottom = bars
        .iter()
        .filter(lower)
        .copied()
        .fold((0.0, f64::MIN), |a, p| if p.1 > a.1 { p } else { a });
    let rest_bottom = bars
        .iter()
        .filter(lower)
        .filter(|p| (p.0 - bottom.0).abs() > 5.0)
        .map(|p| p.1)
        .fold(f64::MIN, f64::max);
    assert!(
        bottom.1 > rest_bottom + 100.0,
        "the measured dip was lost: bottom {bottom:?}, the rest down to {rest_bottom} px"
    );
    // Both at the same moment of the run.
    assert!((top.0 - bottom.0).abs() < 3.0, "{top:?} vs {bottom:?}");

    // Each panel's series, as drawn: a few points per pixel column, the peaks among them.
    let s = wheels::series(&log);
    let t1 = s.setpoint.last().map_or(1.0, |p| p.0);
    let (line, measured) = wheels::panel_series(&s, |p: &(f64, f64, f64)| (p.0, p.1), t1, 1000);
    assert!(line.len() <= 4000, "{} setpoint points", line.len());
    assert!(line.iter().any(|p| p.1 == 50.0));
    match measured {
        wheels::Measured::Columns(c) => assert!(c.len() <= 1000),
        wheels::Measured::Points(p) => panic!("{} measured points drawn one by one", p.len()),
    }
}

/// Every goal of the log is marked at its place with its number and last outcome: a reached
/// one, a preempted one, a refused one (inside the picture), and neither a NaN goal nor one
/// refused for lying far outside the world widens or breaks the picture.
#[test]
fn the_trajectory_marks_every_goal_with_its_outcome() {
    use shared_types::{GoalSource, GoalState, GoalStatusSample};
    let tmp = tempfile::tempdir().expect("temp dir");
    let run = tmp.path().join("run");
    synthetic_run(&run);
    let status = |cycle: u64, id: u64, source: GoalSource, state: GoalState, x_m: f64| {
        let mut s = GoalStatusSample {
            id,
            source: source as u32,
            state: state as u32,
            x_m,
            y_m: 1.0,
            precision_m: 0.1,
            ..GoalStatusSample::default()
        };
        s.header.cycle = cycle;
        s
    };
    use GoalSource::{CommandLine, Scenario as FromScenario};
    use GoalState::*;
    write_jsonl(
        &run.join("log/goal_status.jsonl"),
        &[
            status(0, 1, FromScenario, Active, 1.0),
            status(5, 1, FromScenario, Reached, 1.0),
            status(5, 2, FromScenario, Active, 2.0),
            status(9, 7, CommandLine, Refused, f64::NAN),
            status(9, 8, CommandLine, Refused, 1.0e5),
            status(10, 9, CommandLine, Refused, 0.5),
            status(12, 2, FromScenario, Preempted, 2.0),
            status(12, 10, CommandLine, Active, 2.2),
        ],
    );
    let log = RunLog::read(&run).expect("read");
    let marks = goal_marks(&log);
    let labels: Vec<String> = marks.iter().map(GoalMark::label).collect();
    assert_eq!(
        labels,
        [
            "1 reached",
            "2 preempted",
            "4 refused",
            "5 refused",
            "6 active"
        ]
    );
    let out = tmp.path().join("t.svg");
    trajectory_svg(&[("run", &run)], &Scenario::paper(), &out).expect("plot");
    let svg = read(&out);
    assert_svg(&svg);
    for text in [
        "1 reached",
        "2 preempted",
        "5 refused",
        "6 active",
        "goal reached",
    ] {
        assert!(svg.contains(text), "{text}");
    }
    // The goal refused 100 km away is not drawn, nor does it move the axes.
    assert!(!svg.contains("4 refused"));
    assert!(!svg.contains("100000"), "the axes stay on the run");
}

/// The route variant's routes: the last one drawn in full colour, each earlier one (a replan)
/// thinly, at most `REPLANS_SHOWN` of them however many the run planned.
#[test]
fn the_trajectory_draws_the_route_followed_and_its_replans_thinly() {
    use crate::data::{HeaderRow, RoutePointRow, RouteRow};
    let tmp = tempfile::tempdir().expect("temp dir");
    let route = |k: usize| RouteRow {
        header: HeaderRow { cycle: k as u64 },
        reason: if k == 0 { 1 } else { 2 },
        points: vec![
            RoutePointRow { x_m: 0.0, y_m: 0.0 },
            RoutePointRow {
                x_m: 1.0,
                y_m: 0.2 + 0.001 * k as f64,
            },
            RoutePointRow { x_m: 2.5, y_m: 2.5 },
        ],
    };
    let svg_of = |routes: usize| {
        let log = RunLog {
            route: (0..routes).map(route).collect(),
            ..RunLog::default()
        };
        let file = tmp.path().join(format!("trajectory{routes}.svg"));
        trajectory::trajectory_svg_logs(&[("route", &log)], &Scenario::paper(), &file)
            .expect("trajectory");
        read(&file)
    };
    let one = svg_of(1);
    // The last route: opacity 0.9, width 2; a replan: 0.35, width 1 (each style's legend
    // sample is one more two-point line).
    let lines = |svg: &str, opacity: &str| {
        svg.lines()
            .filter(|l| l.starts_with("<polyline"))
            .filter(|l| l.contains("stroke=\"#9467BD\""))
            .filter(|l| l.contains(&format!("opacity=\"{opacity}\"")))
            .count()
    };
    assert_eq!((lines(&one, "0.9"), lines(&one, "0.35")), (2, 0));
    assert!(one.contains("route followed last"));
    let many = svg_of(100);
    assert_eq!(lines(&many, "0.9"), 2);
    assert_eq!(lines(&many, "0.35"), trajectory::REPLANS_SHOWN + 1);
    assert!(many.contains("earlier routes (replans)"));
}
