//! A sweep's picture: success rate against obstacle density, one curve per planner
//! variant. Takes plain rows, so this crate needs nothing of the sweep engine.

use crate::trajectory::PALETTE;
use crate::{draw, ensure_font, PlotError};
use plotters::prelude::*;
use std::path::Path;

const SIZE: (u32, u32) = (900, 600);

/// One point of a curve: a variant's success rate (0 to 1) at a density (obstacles per m^2).
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessPoint {
    pub variant: String,
    pub density: f64,
    pub success_rate: f64,
    pub runs: usize,
}

/// Success rate against density, one curve per variant (in order of first appearance), as SVG.
/// Non-finite points are left out.
pub fn success_rate_svg(points: &[SuccessPoint], out: &Path) -> Result<(), PlotError> {
    ensure_font()?;
    let points: Vec<&SuccessPoint> = points
        .iter()
        .filter(|p| p.density.is_finite() && p.success_rate.is_finite())
        .collect();
    let mut variants: Vec<&str> = Vec::new();
    for p in &points {
        if !variants.contains(&p.variant.as_str()) {
            variants.push(&p.variant);
        }
    }
    let d_max = points
        .iter()
        .map(|p| p.density)
        .fold(0.0f64, f64::max)
        .clamp(0.1, 1e6)
        * 1.05;
    let root = SVGBackend::new(out, SIZE).into_drawing_area();
    draw!(out, root.fill(&WHITE))?;
    let mut chart = draw!(
        out,
        ChartBuilder::on(&root)
            .caption(
                "Success rate against obstacle density (random fields)",
                ("sans-serif", 22)
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..d_max, 0.0..100.0)
    )?;
    draw!(
        out,
        chart
            .configure_mesh()
            .x_desc("density (obstacles per m²)")
            .y_desc("goal reached (% of runs)")
            .draw()
    )?;
    for (i, v) in variants.iter().enumerate() {
        let c = PALETTE[i % PALETTE.len()];
        let mut curve: Vec<(f64, f64)> = points
            .iter()
            .filter(|p| p.variant == *v)
            .map(|p| (p.density, 100.0 * p.success_rate))
            .collect();
        curve.sort_by(|a, b| a.0.total_cmp(&b.0));
        draw!(
            out,
            chart.draw_series(LineSeries::new(curve.iter().copied(), c.stroke_width(2)))
        )?
        .label(*v)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        draw!(
            out,
            chart.draw_series(curve.iter().map(|&p| Circle::new(p, 4, c.filled())))
        )?;
    }
    draw!(
        out,
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
    )?;
    draw!(out, root.present())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_one_curve_per_variant() {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = dir.path().join("success.svg");
        let p = |variant: &str, density: f64, success_rate: f64| SuccessPoint {
            variant: variant.into(),
            density,
            success_rate,
            runs: 10,
        };
        let points = [
            p("paper", 0.5, 0.9),
            p("paper", 1.0, 0.6),
            p("escape", 0.5, 0.95),
            p("escape", 1.0, 0.8),
            p("escape", f64::NAN, 0.8),
        ];
        success_rate_svg(&points, &out).expect("drawn");
        let svg = std::fs::read_to_string(&out).expect("written");
        assert!(svg.contains("paper") && svg.contains("escape"));
        // Two markers per curve; the NaN point is left out.
        assert_eq!(svg.matches("<circle").count(), 4, "{svg}");
    }
}
