//! The path of each run over the scenario: true (simulated) and odometry paths, obstacles with
//! their influence circles, start, goal and precision circle, and where the vortex field acted.
//! However long the run, the paths are thinned to half a pixel and the vortex markers to one
//! per marker-sized cell before drawing, so the picture's size follows the path's shape, not
//! the run's length.

use crate::data::RunLog;
use crate::goals::{goal_marks, GoalMark};
use crate::thin::{one_per_cell, thin_path};
use crate::{draw, ensure_font, PlotError};
use plotters::coord::Shift;
use plotters::prelude::*;
use scenario::Scenario;
use shared_types::{GoalState, STATUS_SIMULATED};
use std::path::Path;

const SIZE: (u32, u32) = (900, 900);
const MARGIN: u32 = 20;
const X_LABEL_AREA: u32 = 45;
const Y_LABEL_AREA: u32 = 60;
const CAPTION_PX: u32 = 24;

/// Colours of the runs, in order.
pub(crate) const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(23, 190, 207),
];
const VORTEX: RGBColor = RGBColor(255, 127, 14);
/// The radius of a vortex marker, px.
const VORTEX_MARKER_PX: u32 = 3;
const INFLUENCE: RGBColor = RGBColor(150, 150, 150);
/// Walls, circles and polygons.
const SHAPE: RGBColor = RGBColor(90, 90, 90);
/// Scan returns.
const SCAN: RGBColor = RGBColor(214, 39, 40);
/// The route the planner followed (the route variant).
const ROUTE: RGBColor = RGBColor(148, 103, 189);
/// The most earlier routes (replans) drawn; more are evenly picked among them.
pub const REPLANS_SHOWN: usize = 32;

/// A circle of `r` metres around (x, y) as a closed polyline (plotters' `Circle` is in pixels).
/// Points of a circle, each coordinate kept within [`MAX_EXTENT_M`] (a radius of 1e308 would
/// overflow the pixel mapping).
pub fn circle_points(x: f64, y: f64, r: f64, n: usize) -> Vec<(f64, f64)> {
    let bound = |v: f64| v.clamp(-MAX_EXTENT_M, MAX_EXTENT_M);
    let r = bound(r);
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            (bound(x + r * a.cos()), bound(y + r * a.sin()))
        })
        .collect()
}

struct RunPaths {
    label: String,
    truth: Vec<(f64, f64)>,
    odometry: Vec<(f64, f64)>,
    vortex: Vec<(f64, f64)>,
    /// The returns of a few scans (first, two between, last), in the world.
    scans: Vec<(f64, f64)>,
    /// Every goal of the run with its outcome (none in logs without goal statuses).
    goals: Vec<GoalMark>,
    /// The routes the planner followed, in order (the last one last); empty without a route.
    routes: Vec<Vec<(f64, f64)>>,
}

impl RunPaths {
    /// What the picture can show at `m_per_px`: paths within half a pixel, and a vortex marker
    /// per cell of its diameter (closer markers only cover each other), so that even a picture
    /// painted over with markers holds at most (900 / 6)^2 of them.
    fn thinned(&self, m_per_px: f64) -> RunPaths {
        RunPaths {
            label: self.label.clone(),
            truth: thin_path(&self.truth, m_per_px / 2.0),
            odometry: thin_path(&self.odometry, m_per_px / 2.0),
            vortex: one_per_cell(&self.vortex, 2.0 * VORTEX_MARKER_PX as f64 * m_per_px),
            scans: self.scans.clone(),
            goals: self.goals.clone(),
            routes: self
                .routes
                .iter()
                .map(|r| thin_path(r, m_per_px / 2.0))
                .collect(),
        }
    }
}

/// How many scans of a run the picture shows.
pub const SCANS_SHOWN: usize = 4;

/// The indices of `SCANS_SHOWN` scans spread over `n` (all when fewer).
fn scan_moments(n: usize) -> Vec<usize> {
    if n <= SCANS_SHOWN {
        return (0..n).collect();
    }
    let mut v: Vec<usize> = (0..SCANS_SHOWN)
        .map(|k| k * (n - 1) / (SCANS_SHOWN - 1))
        .collect();
    v.dedup();
    v
}

/// The outline of a wall: its segment widened by the thickness (a line when it has none).
fn wall_outline(w: &world::Wall) -> Vec<(f64, f64)> {
    let (a, b) = ((w.from.x_m, w.from.y_m), (w.to.x_m, w.to.y_m));
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len = (dx * dx + dy * dy).sqrt();
    if len == 0.0 || w.thickness_m <= 0.0 {
        return vec![a, b];
    }
    let (nx, ny) = (
        -dy / len * w.thickness_m / 2.0,
        dx / len * w.thickness_m / 2.0,
    );
    vec![
        (a.0 + nx, a.1 + ny),
        (b.0 + nx, b.1 + ny),
        (b.0 - nx, b.1 - ny),
        (a.0 - nx, a.1 - ny),
        (a.0 + nx, a.1 + ny),
    ]
}

fn finite(p: &(f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite()
}

fn paths(label: &str, log: &RunLog) -> RunPaths {
    RunPaths {
        label: label.to_string(),
        truth: log
            .telemetry
            .iter()
            .filter(|t| t.status & STATUS_SIMULATED != 0)
            .map(|t| (t.true_pose.x_m, t.true_pose.y_m))
            .filter(finite)
            .collect(),
        odometry: log
            .pose
            .iter()
            .map(|p| (p.pose.x_m, p.pose.y_m))
            .filter(finite)
            .collect(),
        vortex: log
            .setpoint
            .iter()
            .filter(|s| s.vortex_active == 1)
            .map(|s| (s.input_pose.x_m, s.input_pose.y_m))
            .filter(finite)
            .collect(),
        scans: scan_moments(log.scan.len())
            .into_iter()
            .flat_map(|i| log.scan[i].world_points().collect::<Vec<_>>())
            .filter(finite)
            .collect(),
        goals: goal_marks(log),
        routes: route_moments(log.route.len())
            .into_iter()
            .map(|i| {
                log.route[i]
                    .points
                    .iter()
                    .map(|p| (p.x_m, p.y_m))
                    .filter(finite)
                    .collect()
            })
            .collect(),
    }
}

/// Which of `n` routes the picture draws: every one up to [`REPLANS_SHOWN`] earlier ones and
/// the last; beyond, that many evenly picked, and the last.
fn route_moments(n: usize) -> Vec<usize> {
    if n <= REPLANS_SHOWN + 1 {
        return (0..n).collect();
    }
    let mut picked: Vec<usize> = (0..REPLANS_SHOWN)
        .map(|k| k * (n - 1) / REPLANS_SHOWN)
        .collect();
    picked.push(n - 1);
    picked.dedup();
    picked
}

/// How a goal's outcome is drawn: its colour, and whether it is a failure (drawn as a cross).
fn goal_style(state: GoalState) -> (RGBColor, &'static str) {
    match state {
        GoalState::Reached => (RGBColor(0, 128, 0), "reached"),
        GoalState::Preempted | GoalState::Cancelled => {
            (RGBColor(120, 120, 120), "preempted or cancelled")
        }
        GoalState::Refused => (RGBColor(200, 0, 0), "refused"),
        GoalState::Stalled | GoalState::Timeout | GoalState::Unreachable => {
            (RGBColor(230, 120, 0), "stalled, timeout or unreachable")
        }
        GoalState::Queued | GoalState::Active => {
            (RGBColor(31, 119, 180), "not finished when the run ended")
        }
    }
}

/// The goals' marks: each precision circle and a marker in its outcome's colour, its number and
/// outcome beside it; one legend entry per kind of outcome. Marks outside the picture (a goal
/// refused for lying far outside the world) are left out.
fn draw_goal_marks<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    goals: &[GoalMark],
    (xr, yr): (&std::ops::Range<f64>, &std::ops::Range<f64>),
    path: &Path,
) -> Result<(), PlotError> {
    let mut legend: Vec<&'static str> = Vec::new();
    for g in goals {
        if !(xr.contains(&g.x_m) && yr.contains(&g.y_m)) {
            continue;
        }
        let (colour, kind) = goal_style(g.state);
        if g.precision_m > 0.0 && g.state != GoalState::Refused {
            draw!(
                path,
                chart.draw_series(LineSeries::new(
                    circle_points(g.x_m, g.y_m, g.precision_m, 48),
                    colour.stroke_width(1),
                ))
            )?;
        }
        let series = draw!(
            path,
            chart.draw_series([EmptyElement::at((g.x_m, g.y_m))
                + Circle::new((0, 0), 5, colour.filled())
                + Text::new(
                    g.label(),
                    (7, -14),
                    ("sans-serif", 13).into_font().color(&colour)
                )])
        )?;
        if !legend.contains(&kind) {
            legend.push(kind);
            series
                .label(format!("goal {kind}"))
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        }
    }
    Ok(())
}

/// The largest coordinate a picture shows, m: far beyond any room or field the robot drives in,
/// and small enough that every range computed from it is finite.
pub const MAX_EXTENT_M: f64 = 1.0e6;

/// Ranges that hold every point with a margin and have the same metres per pixel on both
/// axes for a plotting area of `px` pixels.
pub fn equal_ranges(
    points: impl Iterator<Item = (f64, f64)>,
    px: (u32, u32),
) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in points.filter(finite) {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Bounded whatever the data: a scenario value at 1e308 must not give infinite axes (the
    // mesh would then never finish laying out its ticks).
    x0 = x0.max(-MAX_EXTENT_M);
    y0 = y0.max(-MAX_EXTENT_M);
    x1 = x1.min(MAX_EXTENT_M);
    y1 = y1.min(MAX_EXTENT_M);
    let pad = 0.05 * (x1 - x0).max(y1 - y0).max(0.2);
    let (w, h) = (x1 - x0 + 2.0 * pad, y1 - y0 + 2.0 * pad);
    let (pw, ph) = (px.0.max(1) as f64, px.1.max(1) as f64);
    let m_per_px = (w / pw).max(h / ph);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let (hw, hh) = (m_per_px * pw / 2.0, m_per_px * ph / 2.0);
    (cx - hw..cx + hw, cy - hh..cy + hh)
}

fn builder<'a, 'b, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &'b str,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(root);
    b.caption(title, ("sans-serif", CAPTION_PX))
        .margin(MARGIN)
        .x_label_area_size(X_LABEL_AREA)
        .y_label_area_size(Y_LABEL_AREA);
    b
}

/// The plotting area's size in pixels, found by laying the chart out on a scratch canvas.
fn plotting_px(title: &str, path: &Path) -> Result<(u32, u32), PlotError> {
    let mut scratch = String::new();
    let root = SVGBackend::with_string(&mut scratch, SIZE).into_drawing_area();
    let chart = draw!(
        path,
        builder(&root, title).build_cartesian_2d(0.0..1.0, 0.0..1.0)
    )?;
    Ok(chart.plotting_area().dim_in_pixel())
}

fn draw_on<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    runs: &[RunPaths],
    s: &Scenario,
    path: &Path,
) -> Result<(), PlotError> {
    let title = format!("Trajectory - scenario {}", s.name);
    let px = plotting_px(&title, path)?;
    let rho0 = s.apf.rho0_m;
    let scene = s
        .obstacles
        .iter()
        .flat_map(|o| {
            let r = o.radius_m + rho0;
            [(o.x_m - r, o.y_m - r), (o.x_m + r, o.y_m + r)]
        })
        .chain(s.walls.iter().flat_map(wall_outline))
        .chain(s.circles.iter().flat_map(|c| {
            let (x, y, r) = (c.centre.x_m, c.centre.y_m, c.radius_m);
            [(x - r, y - r), (x + r, y + r)]
        }))
        .chain(
            s.polygons
                .iter()
                .flat_map(|g| g.points.iter().map(|p| (p.x_m, p.y_m))),
        )
        .chain([(s.start.x_m, s.start.y_m)])
        .chain(runs.iter().flat_map(|r| {
            r.goals
                .iter()
                .filter(|g| g.state != GoalState::Refused)
                .flat_map(|g| {
                    let p = g.precision_m;
                    [(g.x_m - p, g.y_m - p), (g.x_m + p, g.y_m + p)]
                })
        }))
        .chain([
            (
                s.goal.x_m - s.goal.precision_radius_m,
                s.goal.y_m - s.goal.precision_radius_m,
            ),
            (
                s.goal.x_m + s.goal.precision_radius_m,
                s.goal.y_m + s.goal.precision_radius_m,
            ),
        ]);
    let all = scene
        .chain(
            runs.iter()
                .flat_map(|r| r.truth.iter().chain(&r.odometry).copied()),
        )
        .collect::<Vec<_>>();
    let (xr, yr) = equal_ranges(all.into_iter(), px);
    let ranges = (xr.clone(), yr.clone());
    let m_per_px = (xr.end - xr.start) / px.0.max(1) as f64;
    let runs: Vec<RunPaths> = runs.iter().map(|r| r.thinned(m_per_px)).collect();

    draw!(path, root.fill(&WHITE))?;
    let mut chart = draw!(path, builder(&root, &title).build_cartesian_2d(xr, yr))?;
    draw!(
        path,
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
    )?;

    // The scene.
    for (i, o) in s.obstacles.iter().enumerate() {
        let ring = draw!(
            path,
            chart.draw_series(LineSeries::new(
                circle_points(o.x_m, o.y_m, o.radius_m + rho0, 120),
                INFLUENCE.stroke_width(1),
            ))
        )?;
        if i == 0 {
            ring.label(format!("influence radius rho0 = {rho0} m"))
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], INFLUENCE));
        }
        if o.radius_m > 0.0 {
            draw!(
                path,
                chart.draw_series(LineSeries::new(
                    circle_points(o.x_m, o.y_m, o.radius_m, 60),
                    BLACK.stroke_width(2),
                ))
            )?;
        }
    }
    // Walls, circles and polygons: the world the robot drives in (and a sensor scans).
    let shapes: Vec<Vec<(f64, f64)>> = s
        .walls
        .iter()
        .map(wall_outline)
        .chain(
            s.circles
                .iter()
                .map(|c| circle_points(c.centre.x_m, c.centre.y_m, c.radius_m, 60)),
        )
        .chain(s.polygons.iter().map(|g| {
            let mut v: Vec<(f64, f64)> = g.points.iter().map(|p| (p.x_m, p.y_m)).collect();
            v.extend(v.first().copied());
            v
        }))
        .collect();
    for (i, outline) in shapes.into_iter().enumerate() {
        let series = draw!(
            path,
            chart.draw_series([Polygon::new(outline.clone(), SHAPE.mix(0.35).filled())])
        )?;
        if i == 0 {
            series
                .label("wall, circle, polygon")
                .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 20, y + 4)], SHAPE.filled()));
        }
        draw!(
            path,
            chart.draw_series(LineSeries::new(outline, SHAPE.stroke_width(1)))
        )?;
    }
    if !s.obstacles.is_empty() {
        draw!(
            path,
            chart.draw_series(s.obstacles.iter().map(|o| Circle::new(
                (o.x_m, o.y_m),
                5,
                BLACK.filled()
            )),)
        )?
        .label("obstacle")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
    }
    let g = &s.goal;
    draw!(
        path,
        chart.draw_series(LineSeries::new(
            circle_points(g.x_m, g.y_m, g.precision_radius_m, 60),
            RED.stroke_width(1),
        ))
    )?
    .label(format!("goal, precision radius {} m", g.precision_radius_m))
    .legend(|(x, y)| Cross::new((x + 10, y), 5, RED.stroke_width(2)));
    draw!(
        path,
        chart.draw_series([Cross::new((g.x_m, g.y_m), 6, RED.stroke_width(2))])
    )?;
    draw!(
        path,
        chart.draw_series([TriangleMarker::new(
            (s.start.x_m, s.start.y_m),
            7,
            GREEN.filled()
        )])
    )?
    .label("start")
    .legend(|(x, y)| TriangleMarker::new((x + 10, y), 6, GREEN.filled()));

    // The runs.
    for r in &runs {
        draw_goal_marks(&mut chart, &r.goals, (&ranges.0, &ranges.1), path)?;
    }
    for (i, r) in runs.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        if let Some((last, earlier)) = r.routes.split_last() {
            if !earlier.is_empty() {
                let thin = ROUTE.mix(0.35).stroke_width(1);
                for (k, route) in earlier.iter().enumerate() {
                    let series = draw!(
                        path,
                        chart.draw_series(LineSeries::new(route.iter().copied(), thin))
                    )?;
                    if k == 0 {
                        series
                            .label(format!("{}: earlier routes (replans)", r.label))
                            .legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], thin)
                            });
                    }
                }
            }
            let style = ROUTE.mix(0.9).stroke_width(2);
            draw!(
                path,
                chart.draw_series(LineSeries::new(last.iter().copied(), style))
            )?
            .label(format!("{}: route followed last", r.label))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        if !r.truth.is_empty() {
            draw!(
                path,
                chart.draw_series(LineSeries::new(r.truth.iter().copied(), c.stroke_width(2)))
            )?
            .label(format!("{}: true path", r.label))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        }
        if !r.odometry.is_empty() {
            let style = c.mix(0.55).stroke_width(1);
            draw!(
                path,
                chart.draw_series(LineSeries::new(r.odometry.iter().copied(), style))
            )?
            .label(format!("{}: odometry", r.label))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        if !r.scans.is_empty() {
            draw!(
                path,
                chart.draw_series(r.scans.iter().map(|&p| Circle::new(
                    p,
                    1,
                    SCAN.mix(0.7).filled()
                )))
            )?
            .label(format!(
                "{}: scan returns at {SCANS_SHOWN} moments",
                r.label
            ))
            .legend(|(x, y)| Circle::new((x + 10, y), 2, SCAN.filled()));
        }
        if !r.vortex.is_empty() {
            draw!(
                path,
                chart.draw_series(r.vortex.iter().map(|&p| Circle::new(
                    p,
                    VORTEX_MARKER_PX,
                    VORTEX.mix(0.8).filled()
                )))
            )?
            .label(format!("{}: vortex field active", r.label))
            .legend(|(x, y)| Circle::new((x + 10, y), 3, VORTEX.filled()));
        }
    }
    draw!(
        path,
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
    )?;
    draw!(path, root.present())
}

pub(crate) fn trajectory_svg_logs(
    runs: &[(&str, &RunLog)],
    scenario: &Scenario,
    out: &Path,
) -> Result<(), PlotError> {
    ensure_font()?;
    let runs: Vec<RunPaths> = runs.iter().map(|(l, log)| paths(l, log)).collect();
    draw_on(
        SVGBackend::new(out, SIZE).into_drawing_area(),
        &runs,
        scenario,
        out,
    )
}

pub(crate) fn trajectory_png_logs(
    runs: &[(&str, &RunLog)],
    scenario: &Scenario,
    out: &Path,
) -> Result<(), PlotError> {
    ensure_font()?;
    let runs: Vec<RunPaths> = runs.iter().map(|(l, log)| paths(l, log)).collect();
    draw_on(
        BitMapBackend::new(out, SIZE).into_drawing_area(),
        &runs,
        scenario,
        out,
    )
}

fn read_runs(runs: &[(&str, &Path)]) -> Result<Vec<(String, RunLog)>, PlotError> {
    runs.iter()
        .map(|(label, dir)| Ok((label.to_string(), RunLog::read(dir)?)))
        .collect()
}

/// The trajectories of one or more runs (label, run directory) over the scenario, as SVG.
pub fn trajectory_svg(
    runs: &[(&str, &Path)],
    scenario: &Scenario,
    out: &Path,
) -> Result<(), PlotError> {
    let logs = read_runs(runs)?;
    let refs: Vec<(&str, &RunLog)> = logs.iter().map(|(l, g)| (l.as_str(), g)).collect();
    crate::whole(out, |f| trajectory_svg_logs(&refs, scenario, f))
}

/// The same picture as [`trajectory_svg`], as PNG (text in the vendored DejaVu Sans).
pub fn trajectory_png(
    runs: &[(&str, &Path)],
    scenario: &Scenario,
    out: &Path,
) -> Result<(), PlotError> {
    let logs = read_runs(runs)?;
    let refs: Vec<(&str, &RunLog)> = logs.iter().map(|(l, g)| (l.as_str(), g)).collect();
    crate::whole(out, |f| trajectory_png_logs(&refs, scenario, f))
}
