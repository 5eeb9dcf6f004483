//! Shortcuts over a grid path that never lose clearance.
//!
//! A* on a grid gives a staircase of cell centres. Each run of it is replaced by one straight
//! segment when every cell that segment passes through keeps at least the clearance the
//! staircase kept there (capped at body + margin: more than that is not needed). So smoothing
//! shortens the route without taking it closer to anything than A* chose to go.

use crate::grid::{Cell, ClearanceGrid, GridSpec};
use crate::search::RouteSettings;
use world::Point2;

/// The smoothed polyline: the first and last points of `path` kept, inner points dropped where
/// a straight segment keeps the clearance.
pub fn smooth(grid: &ClearanceGrid, path: &[Point2], settings: &RouteSettings) -> Vec<Point2> {
    let mut out = Vec::new();
    smooth_into(grid, path, settings, &mut out);
    out
}

/// [`smooth`] into `out` (cleared first; no allocation once it holds `path.len()` points).
pub fn smooth_into(
    grid: &ClearanceGrid,
    path: &[Point2],
    settings: &RouteSettings,
    out: &mut Vec<Point2>,
) {
    out.clear();
    let spec = grid.spec();
    let cap_m = settings.comfortable_m();
    let kept_m = |p: Point2| {
        spec.cell_of(p)
            .map_or(f64::NEG_INFINITY, |c| grid.clearance_m(c))
            .min(cap_m)
    };
    let Some(&first) = path.first() else {
        return;
    };
    out.push(first);
    let mut anchor = 0usize;
    while anchor + 1 < path.len() {
        // The farthest point reachable from the anchor by one segment that keeps, in every cell
        // it crosses, the least clearance the path kept between them.
        let mut best = anchor + 1;
        let mut required_m = kept_m(path[anchor]).min(kept_m(path[best]));
        for j in anchor + 2..path.len() {
            required_m = required_m.min(kept_m(path[j]));
            let clear = cells_on_segment(spec, path[anchor], path[j])
                .all(|c| grid.clearance_m(c).min(cap_m) >= required_m);
            if !clear {
                break;
            }
            best = j;
        }
        out.push(path[best]);
        anchor = best;
    }
}

/// Every cell the segment `a`-`b` passes through (Amanatides and Woo's traversal), `a`'s first;
/// only cells on the grid.
pub(crate) fn cells_on_segment(spec: &GridSpec, a: Point2, b: Point2) -> SegmentCells {
    let res = spec.resolution_m;
    let to_grid = |p: Point2| {
        (
            (p.x_m - spec.origin.x_m) / res,
            (p.y_m - spec.origin.y_m) / res,
        )
    };
    let (ax, ay) = to_grid(a);
    let (bx, by) = to_grid(b);
    let (dx, dy) = (bx - ax, by - ay);
    let axis = |a: f64, d: f64| -> (i64, f64, f64) {
        let step = if d > 0.0 { 1 } else { -1 };
        if d == 0.0 {
            return (step, f64::INFINITY, f64::INFINITY);
        }
        let cell = a.floor();
        let next = if d > 0.0 { cell + 1.0 - a } else { a - cell };
        (step, next / d.abs(), 1.0 / d.abs())
    };
    let (step_x, t_max_x, t_delta_x) = axis(ax, dx);
    let (step_y, t_max_y, t_delta_y) = axis(ay, dy);
    let end = (bx.floor() as i64, by.floor() as i64);
    SegmentCells {
        spec: *spec,
        x: ax.floor() as i64,
        y: ay.floor() as i64,
        end,
        step_x,
        step_y,
        t_max_x,
        t_max_y,
        t_delta_x,
        t_delta_y,
        remaining: (end.0 - ax.floor() as i64).unsigned_abs()
            + (end.1 - ay.floor() as i64).unsigned_abs()
            + 1,
    }
}

/// The traversal's state: an iterator, so a check over a segment allocates nothing.
pub(crate) struct SegmentCells {
    spec: GridSpec,
    x: i64,
    y: i64,
    end: (i64, i64),
    step_x: i64,
    step_y: i64,
    t_max_x: f64,
    t_max_y: f64,
    t_delta_x: f64,
    t_delta_y: f64,
    /// Cells left to visit (the Manhattan count bounds the walk even with rounding).
    remaining: u64,
}

impl Iterator for SegmentCells {
    type Item = Cell;

    fn next(&mut self) -> Option<Cell> {
        loop {
            if self.remaining == 0 {
                return None;
            }
            self.remaining -= 1;
            let here = (self.x, self.y);
            if here == self.end {
                self.remaining = 0;
            } else if self.t_max_x < self.t_max_y {
                self.x += self.step_x;
                self.t_max_x += self.t_delta_x;
            } else {
                self.y += self.step_y;
                self.t_max_y += self.t_delta_y;
            }
            let on_grid = here.0 >= 0
                && here.1 >= 0
                && (here.0 as usize) < self.spec.width
                && (here.1 as usize) < self.spec.height;
            if on_grid {
                return Some(Cell {
                    ix: here.0 as u32,
                    iy: here.1 as u32,
                });
            }
        }
    }
}
