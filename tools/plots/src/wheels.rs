//! Setpoint and measured speed of each wheel over robot time. However long the run, each
//! panel draws at most a few points per pixel column: the setpoint line reduced to each
//! column's first, lowest, highest and last value, and the measured speeds, when they are more
//! than the columns, as one bar per column from its lowest to its highest value. No peak is
//! lost, and the picture stays well under 2 MB.

use crate::data::RunLog;
use crate::thin::{column_ranges, envelope};
use crate::trajectory::PALETTE;
use crate::{draw, ensure_font, PlotError};
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (1100, 800);

/// (time s, right, left) series of one run.
pub(crate) struct Series {
    /// Setpoints as steps: the telemetry's `setpoint_in_force` of cycle c over [c·T, (c+1)·T).
    pub(crate) setpoint: Vec<(f64, f64, f64)>,
    /// One point per PI period: time c·T + i·pi_period.
    pub(crate) measured: Vec<(f64, f64, f64)>,
}

pub(crate) fn series(log: &RunLog) -> Series {
    let cycle_s = log.cycle_s().unwrap_or(0.48);
    let mut measured = Vec::new();
    for t in &log.telemetry {
        let n = (t.n_periods as usize).min(t.measured.len());
        let start = t.header.cycle as f64 * cycle_s;
        for (i, m) in t.measured[..n].iter().enumerate() {
            measured.push((
                start + i as f64 * t.pi_period_s,
                m.right_rad_s,
                m.left_rad_s,
            ));
        }
    }
    // What the link reports was in force during each cycle, held over the cycle: exact for any
    // actuation delay, and for real hardware too.
    let mut setpoint = Vec::new();
    for t in &log.telemetry {
        let from = t.header.cycle as f64 * cycle_s;
        let (r, l) = (
            t.setpoint_in_force.right_rad_s,
            t.setpoint_in_force.left_rad_s,
        );
        setpoint.push((from, r, l));
        setpoint.push((from + cycle_s, r, l));
    }
    let ok = |p: &(f64, f64, f64)| p.0.is_finite() && p.1.is_finite() && p.2.is_finite();
    measured.retain(ok);
    setpoint.retain(ok);
    Series { setpoint, measured }
}

/// How a panel draws the measured speeds.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Measured {
    /// Every point (no more than the panel's pixel columns).
    Points(Vec<(f64, f64)>),
    /// Per pixel column: its middle time, lowest and highest value.
    Columns(Vec<(f64, f64, f64)>),
}

/// One panel's setpoint line and measured speeds, reduced to `columns` pixel columns over
/// `0..t1` (see the module's comment).
pub(crate) fn panel_series(
    s: &Series,
    pick: fn(&(f64, f64, f64)) -> (f64, f64),
    t1: f64,
    columns: usize,
) -> (Vec<(f64, f64)>, Measured) {
    let setpoint: Vec<(f64, f64)> = s.setpoint.iter().map(pick).collect();
    let measured: Vec<(f64, f64)> = s.measured.iter().map(pick).collect();
    let measured = if measured.len() <= columns {
        Measured::Points(measured)
    } else {
        Measured::Columns(column_ranges(&measured, 0.0, t1, columns))
    };
    (envelope(&setpoint, 0.0, t1, columns), measured)
}

pub(crate) fn wheel_speeds_svg_log(log: &RunLog, out: &Path) -> Result<(), PlotError> {
    ensure_font()?;
    let s = series(log);
    let all = s.setpoint.iter().chain(&s.measured);
    let (mut t1, mut v0, mut v1) = (0.0f64, 0.0f64, 0.0f64);
    for p in all {
        t1 = t1.max(p.0);
        v0 = v0.min(p.1.min(p.2));
        v1 = v1.max(p.1.max(p.2));
    }
    let pad = 0.05 * (v1 - v0).max(1.0);
    let (v0, v1, t1) = (v0 - pad, v1 + pad, t1.max(1.0) * 1.02);

    let root = SVGBackend::new(out, SIZE).into_drawing_area();
    draw!(out, root.fill(&WHITE))?;
    let root = draw!(out, root.titled("Wheel speeds", ("sans-serif", 24)))?;
    let panels = root.split_evenly((2, 1));
    for (panel, (name, pick)) in panels.iter().zip([
        (
            "right wheel",
            (|p: &(f64, f64, f64)| (p.0, p.1)) as fn(&_) -> _,
        ),
        ("left wheel", |p: &(f64, f64, f64)| (p.0, p.2)),
    ]) {
        let mut chart = draw!(
            out,
            ChartBuilder::on(panel)
                .caption(name, ("sans-serif", 18))
                .margin(15)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..t1, v0..v1)
        )?;
        draw!(
            out,
            chart
                .configure_mesh()
                .x_desc("robot time (s)")
                .y_desc("speed (rad/s)")
                .draw()
        )?;
        let set_c = PALETTE[0];
        let meas_c = PALETTE[1];
        let columns = chart.plotting_area().dim_in_pixel().0 as usize;
        let (setpoint, measured) = panel_series(&s, pick, t1, columns);
        draw!(
            out,
            chart.draw_series(LineSeries::new(setpoint, set_c.stroke_width(2)))
        )?
        .label("setpoint")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], set_c.stroke_width(2)));
        match measured {
            Measured::Points(points) => {
                draw!(
                    out,
                    chart.draw_series(points.into_iter().map(|p| Circle::new(
                        p,
                        2,
                        meas_c.filled()
                    )))
                )?
                .label("measured (per PI period)")
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, meas_c.filled()));
            }
            Measured::Columns(bars) => {
                // A bar at least a pixel high: a column of equal values is still seen.
                let min_h = (v1 - v0) / chart.plotting_area().dim_in_pixel().1.max(1) as f64;
                draw!(
                    out,
                    chart.draw_series(bars.into_iter().map(|(t, lo, hi)| {
                        let mid = (lo + hi) / 2.0;
                        let (lo, hi) = (lo.min(mid - min_h), hi.max(mid + min_h));
                        PathElement::new(vec![(t, lo), (t, hi)], meas_c.stroke_width(1))
                    }))
                )?
                .label("measured (per PI period; lowest to highest per pixel column)")
                .legend(move |(x, y)| {
                    PathElement::new(
                        vec![(x + 10, y - 5), (x + 10, y + 5)],
                        meas_c.stroke_width(2),
                    )
                });
            }
        }
        draw!(
            out,
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
        )?;
    }
    draw!(out, root.present())
}

/// Setpoint and measured speed of each wheel over robot time: two panels (right, left).
pub fn wheel_speeds_svg(run_dir: &Path, out: &Path) -> Result<(), PlotError> {
    wheel_speeds_svg_log(&RunLog::read(run_dir)?, out)
}
