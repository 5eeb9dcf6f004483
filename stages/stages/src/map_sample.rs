//! The route's map as a fixed-size sample (`apfnav/map`): the grid decimated by a whole number
//! of cells per side, so that at most `MAX_MAP_SIDE` cells cover each side, each sample cell
//! the *maximum* occupancy of the grid cells it covers (an obstacle is never lost).
//!
//! A grid cell's occupancy: [`MAP_OCCUPIED`] when the route treats it as an obstacle (a known
//! shape comes within half a cell's diagonal of its centre, so touches it; or the scans made it
//! occupied), else the scans' probability in percent (a known world's other cells are 0).
//! A grid cell of log-odds 0 holds no evidence: unknown, ignored by the maximum, and a sample
//! cell all of whose grid cells are unknown is [`MAP_UNKNOWN`].

use crate::RouteMemory;
use shared_types::{
    MapSample, MAP_KNOWN, MAP_OCCUPIED, MAP_SENSED, MAP_UNKNOWN, MAX_MAP_CELLS, MAX_MAP_SIDE,
};

/// The occupancy in percent of a cell of log-odds `l` (never 100: that is an obstacle's).
fn occupancy_percent(log_odds: f32) -> i8 {
    let p = 1.0 / (1.0 + (-f64::from(log_odds)).exp());
    (p * 100.0).round().min(99.0) as i8
}

/// Fill `out` with `memory`'s map as of `cycle` (everything but the header's `seq` and
/// `maps`). Returns `false`, leaving `out` as it was, when the route has no map. Allocates
/// nothing; its cost is one pass over the grid's cells.
pub fn fill_map_sample(memory: &RouteMemory, cycle: u64, out: &mut MapSample) -> bool {
    let Some(grid) = memory.grid() else {
        return false;
    };
    let spec = *grid.spec();
    let decimation = spec.width.max(spec.height).div_ceil(MAX_MAP_SIDE).max(1);
    let (width, height) = (
        spec.width.div_ceil(decimation),
        spec.height.div_ceil(decimation),
    );
    debug_assert!(width * height <= MAX_MAP_CELLS);
    let scans = memory.scan_map();
    // A known shape within half a diagonal of a cell's centre touches the cell.
    let touches_m = spec.resolution_m * std::f64::consts::FRAC_1_SQRT_2;
    out.cells[..width * height].fill(MAP_UNKNOWN);
    for gy in 0..spec.height {
        let row = (gy / decimation) * width;
        for gx in 0..spec.width {
            let c = route::Cell {
                ix: gx as u32,
                iy: gy as u32,
            };
            let value = match scans {
                Some(m) if m.is_occupied(c) => MAP_OCCUPIED,
                Some(m) => {
                    let l = m.log_odds(c);
                    if l == 0.0 {
                        continue;
                    }
                    occupancy_percent(l)
                }
                None if grid.clearance_m(c) < touches_m => MAP_OCCUPIED,
                None => 0,
            };
            let slot = &mut out.cells[row + gx / decimation];
            *slot = (*slot).max(value);
        }
    }
    out.header.cycle = cycle;
    out.source = if scans.is_some() {
        MAP_SENSED
    } else {
        MAP_KNOWN
    };
    (out.width, out.height) = (width as u32, height as u32);
    out.decimation = decimation as u32;
    (out.origin_x_m, out.origin_y_m) = (spec.origin.x_m, spec.origin.y_m);
    out.cell_m = spec.resolution_m * decimation as f64;
    out.occupied_cells = out.cells[..width * height]
        .iter()
        .filter(|&&c| c == MAP_OCCUPIED)
        .count() as u32;
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{PlannerConfig, SensorStage};
    use kinematics::Pose2;
    use scenario::Scenario;

    fn memory(text: &str) -> (Scenario, RouteMemory) {
        let s = Scenario::parse(text, "t").expect("valid").0;
        let config = PlannerConfig {
            variant: apf::PlannerVariant::Route,
            ..PlannerConfig::from_scenario(&s, true, 0.48)
        };
        let m = RouteMemory::plan(&config, &s);
        (s, m)
    }

    /// A 1 cm post in the first grid cell of a decimated cell (the others of the block are
    /// free, and come after it): the sample cell holding it is occupied all the same, and the
    /// cells around it are free.
    #[test]
    fn a_small_obstacle_survives_the_decimation() {
        // A circle far out fixes the grid's extent, so the post can move without moving it.
        let world = |post: (f64, f64)| {
            format!(
                "[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 9\ny_m = 0\n\
                 [[circles]]\ncentre = [8, 2]\nradius_m = 0.05\n\
                 [[circles]]\ncentre = [{}, {}]\nradius_m = 0.005\n",
                post.0, post.1
            )
        };
        let spec = *memory(&world((4.0, 0.5))).1.grid().expect("grid").spec();
        let k = spec.width.max(spec.height).div_ceil(MAX_MAP_SIDE);
        assert!(k > 1, "{spec:?} is decimated");
        let first = route::Cell {
            ix: (k * (4.0 / (k as f64 * spec.resolution_m)) as usize) as u32,
            iy: (k * (2.0 / (k as f64 * spec.resolution_m)) as usize) as u32,
        };
        let at = spec.centre_of(first);
        let (_, m) = memory(&world((at.x_m, at.y_m)));
        assert_eq!(m.grid().expect("grid").spec(), &spec);
        let mut out = Box::<MapSample>::default();
        assert!(fill_map_sample(&m, 3, &mut out));
        assert_eq!(out.decimation as usize, k);
        assert!(out.width as usize <= MAX_MAP_SIDE && out.height as usize <= MAX_MAP_SIDE);
        assert_eq!(out.source, MAP_KNOWN);
        assert_eq!(out.header.cycle, 3);
        assert!((out.cell_m - spec.resolution_m * k as f64).abs() < 1e-12);
        let (ix, iy) = (first.ix as usize / k, first.iy as usize / k);
        let cell = |ix: usize, iy: usize| out.cells()[iy * out.width as usize + ix];
        assert_eq!(cell(ix, iy), MAP_OCCUPIED);
        assert_eq!(cell(ix + 1, iy + 1), 0);
        assert_eq!(out.check(), Ok(()));
    }

    /// Before any scan a sensed map is all unknown; a scan of a wall makes cells occupied where
    /// the wall is, free along the beams, and leaves unseen cells unknown.
    #[test]
    fn a_sensed_map_is_unknown_until_scanned_then_shows_what_the_scan_saw() {
        let (s, mut m) = memory(
            "perception = \"sensed\"\n[start]\nx_m = 0\ny_m = 0\n[goal]\nx_m = 2\ny_m = 0\n\
             [[walls]]\nfrom = [1, -0.6]\nto = [1, 0.6]\nthickness_m = 0.05\n",
        );
        let mut out = Box::<MapSample>::default();
        assert!(fill_map_sample(&m, 0, &mut out));
        assert_eq!(out.source, MAP_SENSED);
        assert!(out.cells().iter().all(|&c| c == MAP_UNKNOWN));
        assert_eq!(out.occupied_cells, 0);
        let mut sensor = SensorStage::new(s.sensor, s.world());
        let pose = Pose2::new(0.0, 0.0, 0.0);
        m.take_scan(&sensor.scan_from(pose), pose);
        assert!(fill_map_sample(&m, 1, &mut out));
        let cell = |x: f64, y: f64| {
            let ix = ((x - out.origin_x_m) / out.cell_m) as usize;
            let iy = ((y - out.origin_y_m) / out.cell_m) as usize;
            out.cells()[iy * out.width as usize + ix]
        };
        assert_eq!(cell(0.99, 0.0), MAP_OCCUPIED, "the wall's face");
        let free = cell(0.5, 0.0);
        assert!((0..50).contains(&free), "seen free: {free}");
        assert_eq!(cell(1.5, 0.0), MAP_UNKNOWN, "behind the wall");
        assert!(out.occupied_cells > 10, "{}", out.occupied_cells);
        assert_eq!(out.check(), Ok(()));
    }
}
