//! Series reduced to what a picture can show, so its size and drawing time stay bounded
//! whatever the run's length: a time series to its pixel columns (no peak lost), a path to a
//! tolerance below a pixel, markers to one per pixel.

use std::collections::HashSet;

/// The pixel column of `x` among `columns` columns over `x0..x1` (clamped to the picture).
fn column(x: f64, x0: f64, x1: f64, columns: usize) -> usize {
    let w = (x1 - x0).max(f64::MIN_POSITIVE);
    let c = ((x - x0) / w * columns as f64).floor();
    c.clamp(0.0, (columns.max(1) - 1) as f64) as usize
}

/// A line through time-ordered `points` reduced to its pixel columns over `x0..x1`: per
/// column the first, lowest, highest and last point, in their order (the M4 reduction). A
/// line through them lights the same pixels as the whole series, so every peak stays. At most
/// `4 * columns` points, and `points` as they are when they are no more than that.
pub fn envelope(points: &[(f64, f64)], x0: f64, x1: f64, columns: usize) -> Vec<(f64, f64)> {
    let columns = columns.max(1);
    if points.len() <= 4 * columns {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(4 * columns);
    let mut i = 0;
    while i < points.len() {
        let c = column(points[i].0, x0, x1, columns);
        let (first, mut lo, mut hi, mut last) = (i, i, i, i);
        i += 1;
        while i < points.len() && column(points[i].0, x0, x1, columns) == c {
            if points[i].1 < points[lo].1 {
                lo = i;
            }
            if points[i].1 > points[hi].1 {
                hi = i;
            }
            last = i;
            i += 1;
        }
        let mut picks = [first, lo, hi, last];
        picks.sort_unstable();
        let mut prev = None;
        for k in picks {
            if prev != Some(k) {
                out.push(points[k]);
                prev = Some(k);
            }
        }
    }
    out
}

/// Per pixel column over `x0..x1` that holds points: its middle x and the lowest and highest
/// value (a scatter drawn as one bar per column keeps its whole spread, peaks included).
/// Ordered by column; at most `columns` entries.
pub fn column_ranges(
    points: &[(f64, f64)],
    x0: f64,
    x1: f64,
    columns: usize,
) -> Vec<(f64, f64, f64)> {
    let columns = columns.max(1);
    let mut ranges: Vec<Option<(f64, f64)>> = vec![None; columns];
    for &(x, y) in points {
        let slot = &mut ranges[column(x, x0, x1, columns)];
        *slot = Some(match *slot {
            Some((lo, hi)) => (lo.min(y), hi.max(y)),
            None => (y, y),
        });
    }
    let w = (x1 - x0) / columns as f64;
    ranges
        .into_iter()
        .enumerate()
        .filter_map(|(c, r)| r.map(|(lo, hi)| (x0 + (c as f64 + 0.5) * w, lo, hi)))
        .collect()
}

/// The distance from `p` to the segment `a`-`b`.
fn distance_to_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p.0 - a.0 - t * dx).hypot(p.1 - a.1 - t * dy)
}

/// A path thinned so that no point of it is farther than `tolerance` from the thinned line:
/// points within half of it from the last one kept are dropped (a robot standing still gives
/// one point), then Douglas-Peucker to the other half. The first and last points stay.
pub fn thin_path(points: &[(f64, f64)], tolerance: f64) -> Vec<(f64, f64)> {
    if points.len() <= 2 || tolerance.is_nan() || tolerance <= 0.0 {
        return points.to_vec();
    }
    let tolerance = tolerance / 2.0;
    let mut near: Vec<(f64, f64)> = Vec::with_capacity(points.len().min(1 << 16));
    for &p in points {
        match near.last() {
            Some(&q) if (p.0 - q.0).hypot(p.1 - q.1) < tolerance => {}
            _ => near.push(p),
        }
    }
    if let (Some(&last), Some(&kept)) = (points.last(), near.last()) {
        if kept != last {
            near.push(last);
        }
    }
    if near.len() <= 2 {
        return near;
    }
    let mut keep = vec![false; near.len()];
    keep[0] = true;
    keep[near.len() - 1] = true;
    // An explicit stack: a path of a million points must not recurse a million deep.
    let mut stack = vec![(0usize, near.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        if b <= a + 1 {
            continue;
        }
        let (mut worst, mut at) = (0.0f64, a);
        for (i, &p) in near.iter().enumerate().take(b).skip(a + 1) {
            let d = distance_to_segment(p, near[a], near[b]);
            if d > worst {
                (worst, at) = (d, i);
            }
        }
        if worst > tolerance {
            keep[at] = true;
            stack.push((a, at));
            stack.push((at, b));
        }
    }
    near.into_iter()
        .zip(keep)
        .filter_map(|(p, k)| k.then_some(p))
        .collect()
}

/// Markers one per square cell of side `cell`: the first of each cell, in order.
pub fn one_per_cell(points: &[(f64, f64)], cell: f64) -> Vec<(f64, f64)> {
    if cell.is_nan() || cell <= 0.0 {
        return points.to_vec();
    }
    let mut seen = HashSet::new();
    points
        .iter()
        .copied()
        .filter(|p| seen.insert(((p.0 / cell).floor() as i64, (p.1 / cell).floor() as i64)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 200,000 samples of a wavy signal with one spike of a single sample.
    fn long_series() -> (Vec<(f64, f64)>, usize) {
        let spike = 123_457;
        let v = (0..200_000)
            .map(|i| {
                let t = i as f64 * 0.01;
                let y = if i == spike {
                    50.0
                } else {
                    5.0 + (t * 0.7).sin()
                };
                (t, y)
            })
            .collect();
        (v, spike)
    }

    #[test]
    fn the_envelope_is_bounded_and_keeps_a_one_sample_peak() {
        let (v, spike) = long_series();
        let (x0, x1) = (0.0, 2000.0);
        let e = envelope(&v, x0, x1, 1000);
        assert!(e.len() <= 4000, "{} points", e.len());
        assert!(e.contains(&v[spike]), "the peak was lost");
        // Every column's extremes are there: the lowest and highest values overall too.
        let lowest = v.iter().map(|p| p.1).fold(f64::MAX, f64::min);
        assert!(e.iter().any(|p| p.1 == lowest));
        // Still in time order.
        assert!(e.windows(2).all(|w| w[0].0 <= w[1].0));
        // A short series is left as it is.
        assert_eq!(envelope(&v[..100], x0, x1, 1000), v[..100].to_vec());
    }

    #[test]
    fn column_ranges_keep_the_spread_of_each_column() {
        let (v, spike) = long_series();
        let r = column_ranges(&v, 0.0, 2000.0, 1000);
        assert!(r.len() <= 1000);
        assert!(r.iter().any(|c| c.2 == 50.0), "the peak was lost");
        let col = r
            .iter()
            .find(|c| (c.0 - v[spike].0).abs() <= 1.0)
            .expect("the spike's column");
        assert_eq!(col.2, 50.0);
    }

    #[test]
    fn a_thinned_path_stays_within_the_tolerance_and_keeps_a_detour() {
        // A long back-and-forth drive with a one-sample detour of 10 cm across it.
        let mut path: Vec<(f64, f64)> = (0..200_000)
            .map(|i| {
                let s = i as f64 / 200_000.0;
                (4.0 * (s * 20.0 * std::f64::consts::PI).sin().abs(), s)
            })
            .collect();
        path[102_500].1 += 0.1;
        let tip = path[102_500];
        let tol = 0.0025;
        let thin = thin_path(&path, tol);
        assert!(thin.len() < 20_000, "{} points", thin.len());
        assert!(thin.contains(&tip), "the detour was cut");
        assert_eq!(thin.first(), path.first());
        assert_eq!(thin.last(), path.last());
        // Every point of the path is within the tolerance of the thinned line (both are in
        // order, so each point is near one of the segments around its place).
        let mut seg = 0;
        for &p in &path {
            while seg + 1 < thin.len() - 1 && distance_to_segment(p, thin[seg], thin[seg + 1]) > tol
            {
                seg += 1;
            }
            let d = distance_to_segment(p, thin[seg], thin[seg + 1]);
            assert!(d <= tol, "point {p:?} is {d} m off the thinned path");
        }
        // A robot standing still is one point.
        assert_eq!(thin_path(&vec![(1.0, 1.0); 10_000], tol).len(), 1);
    }

    #[test]
    fn one_marker_per_cell() {
        let pts: Vec<(f64, f64)> = (0..100_000).map(|i| (i as f64 * 1e-5, 0.0)).collect();
        let kept = one_per_cell(&pts, 0.01);
        assert_eq!(kept.len(), 100);
        assert_eq!(kept[0], pts[0]);
    }
}
