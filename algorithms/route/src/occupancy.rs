//! A map built from range scans: a log-odds occupancy grid, and from it the clearance grid the
//! search plans on.
//!
//! The model (the classic inverse sensor model of Moravec and Elfes, in log-odds form):
//!
//! - every cell starts *unknown*, log-odds 0 (p = 0.5), and unknown cells are **free** to the
//!   route: the robot plans through what it has not seen and replans when a scan shows an
//!   obstacle on the way (an optimistic map: a pessimistic one could not plan out of a room
//!   whose far side it has not seen);
//! - each beam is walked cell by cell from the scan's origin (Amanatides and Woo): the cells it
//!   crosses before its return take `miss_log_odds`, the cell of the return `hit_log_odds`; a
//!   beam without a return clears up to the scanner's range;
//! - log-odds are clamped to `[min_log_odds, max_log_odds]`, so a cell seen a thousand times
//!   still changes its mind after a few contrary scans (a moved obstacle, drift);
//! - a cell becomes *occupied* when its log-odds rises above `occupied_above` and free again
//!   only when it falls below `free_below` (hysteresis: one noisy beam does not flicker it);
//! - every occupied cell is an obstacle somewhere inside it: the clearance of a cell centre is
//!   the distance to the nearest occupied cell's centre less half a cell's diagonal, so the
//!   body radius plus half a diagonal that [`crate::plan_route`] keeps is kept from every point
//!   the scan could have hit. The inflation by body + margin is the search's own rule on these
//!   clearances (blocked within the body, tight within body + margin).
//!
//! Nothing here allocates after construction: a cell that turns occupied lowers the clearances
//! around it through a precomputed disc; a cell that turns free marks a box, whose clearances
//! are recomputed from the occupied cells around it once the scan is in.

use crate::grid::{Cell, ClearanceGrid, GridSpec};
use crate::smooth::cells_on_segment;
use world::Point2;

/// The inverse sensor model's numbers (see the module's documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OccupancyModel {
    /// Added to the cell of a beam's return: ln(0.7 / 0.3).
    pub hit_log_odds: f32,
    /// Added to each cell a beam crosses before its return: ln(0.4 / 0.6).
    pub miss_log_odds: f32,
    pub min_log_odds: f32,
    pub max_log_odds: f32,
    /// A free cell turns occupied above this (one return from unknown suffices: an obstacle is
    /// respected the first time it is seen).
    pub occupied_above: f32,
    /// An occupied cell turns free below this (from one return, three misses).
    pub free_below: f32,
}

impl OccupancyModel {
    pub const DEFAULT: Self = Self {
        hit_log_odds: 0.85,
        miss_log_odds: -0.4,
        min_log_odds: -2.0,
        max_log_odds: 3.5,
        occupied_above: 0.5,
        free_below: -0.3,
    };
}

impl Default for OccupancyModel {
    fn default() -> Self {
        Self::DEFAULT
    }
}

/// What one scan changed in the map.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MapUpdate {
    /// Cells that turned occupied.
    pub occupied: u32,
    /// Cells that turned free.
    pub freed: u32,
}

impl MapUpdate {
    pub fn changed(&self) -> bool {
        self.occupied + self.freed > 0
    }
}

/// One beam of a scan in the world frame: where it starts, where it ends, and whether it ended
/// on a return (else it ran out at the scanner's range).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    pub from: Point2,
    pub to: Point2,
    pub hit: bool,
}

/// The log-odds grid and the clearance grid derived from it, on the same cells.
#[derive(Debug, Clone)]
pub struct ScanMap {
    model: OccupancyModel,
    log_odds: Vec<f32>,
    occupied: Vec<bool>,
    clearance: ClearanceGrid,
    /// Cell offsets within the interest distance and each one's clearance contribution.
    disc: Vec<(i32, i32, f32)>,
    /// The box of cells freed by the scan being taken (min ix, min iy, max ix, max iy).
    freed_box: Option<[u32; 4]>,
}

impl ScanMap {
    /// An unknown (so free) map over `spec`, clearances capped at `interest_m`.
    pub fn new(spec: GridSpec, interest_m: f64, model: OccupancyModel) -> Self {
        let reach = (interest_m / spec.resolution_m).ceil() as i32 + 1;
        let half_diagonal_m = spec.resolution_m * std::f64::consts::FRAC_1_SQRT_2;
        let mut disc = Vec::new();
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let d = f64::from(dx).hypot(f64::from(dy)) * spec.resolution_m - half_diagonal_m;
                if d < interest_m {
                    disc.push((dx, dy, d as f32));
                }
            }
        }
        Self {
            model,
            log_odds: vec![0.0; spec.cells()],
            occupied: vec![false; spec.cells()],
            clearance: ClearanceGrid::open(spec, interest_m),
            disc,
            freed_box: None,
        }
    }

    pub fn spec(&self) -> &GridSpec {
        self.clearance.spec()
    }

    /// The clearances the search plans on.
    pub fn clearance(&self) -> &ClearanceGrid {
        &self.clearance
    }

    pub fn is_occupied(&self, c: Cell) -> bool {
        self.occupied[self.spec().index(c)]
    }

    pub fn log_odds(&self, c: Cell) -> f32 {
        self.log_odds[self.spec().index(c)]
    }

    /// Every cell's log-odds, row by row from the bottom (for pictures and the live view).
    pub fn log_odds_cells(&self) -> &[f32] {
        &self.log_odds
    }

    /// Take one scan's beams into the map. Beams and parts of beams off the grid are skipped.
    /// Allocates nothing.
    pub fn integrate(&mut self, beams: impl IntoIterator<Item = Beam>) -> MapUpdate {
        let mut update = MapUpdate::default();
        let spec = *self.spec();
        for beam in beams {
            if !(beam.from.is_finite() && beam.to.is_finite()) {
                continue;
            }
            let end = spec.cell_of(beam.to);
            for c in cells_on_segment(&spec, beam.from, beam.to) {
                let hit = beam.hit && Some(c) == end;
                let delta = if hit {
                    self.model.hit_log_odds
                } else {
                    self.model.miss_log_odds
                };
                self.add(c, delta, &mut update);
            }
        }
        if let Some(b) = self.freed_box.take() {
            self.recompute_box(b);
        }
        update
    }

    fn add(&mut self, c: Cell, delta: f32, update: &mut MapUpdate) {
        let m = self.model;
        let i = self.spec().index(c);
        let l = (self.log_odds[i] + delta).clamp(m.min_log_odds, m.max_log_odds);
        self.log_odds[i] = l;
        if !self.occupied[i] && l > m.occupied_above {
            self.occupied[i] = true;
            update.occupied += 1;
            self.stamp(c, None);
        } else if self.occupied[i] && l < m.free_below {
            self.occupied[i] = false;
            update.freed += 1;
            let b = self.freed_box.get_or_insert([c.ix, c.iy, c.ix, c.iy]);
            *b = [
                b[0].min(c.ix),
                b[1].min(c.iy),
                b[2].max(c.ix),
                b[3].max(c.iy),
            ];
        }
    }

    /// Lower the clearances around occupied cell `c` (only inside `within`, a box, when given).
    fn stamp(&mut self, c: Cell, within: Option<[u32; 4]>) {
        let spec = *self.spec();
        for &(dx, dy, d) in &self.disc {
            let Some(n) = spec.neighbour(c, dx, dy) else {
                continue;
            };
            if let Some(b) = within {
                if n.ix < b[0] || n.iy < b[1] || n.ix > b[2] || n.iy > b[3] {
                    continue;
                }
            }
            self.clearance.lower_clearance(n, f64::from(d));
        }
    }

    /// Recompute the clearances a freed box affects: reset them, then stamp every occupied
    /// cell near enough to reach them.
    fn recompute_box(&mut self, freed: [u32; 4]) {
        let spec = *self.spec();
        let reach = self
            .disc
            .iter()
            .map(|d| d.0.unsigned_abs())
            .max()
            .unwrap_or(0);
        let grow = |b: [u32; 4], r: u32| {
            [
                b[0].saturating_sub(r),
                b[1].saturating_sub(r),
                (b[2] + r).min(spec.width as u32 - 1),
                (b[3] + r).min(spec.height as u32 - 1),
            ]
        };
        let affected = grow(freed, reach);
        let sources = grow(affected, reach);
        let interest_m = self.clearance.interest_m();
        for iy in affected[1]..=affected[3] {
            for ix in affected[0]..=affected[2] {
                self.clearance.set_clearance(Cell { ix, iy }, interest_m);
            }
        }
        for iy in sources[1]..=sources[3] {
            for ix in sources[0]..=sources[2] {
                let c = Cell { ix, iy };
                if self.occupied[spec.index(c)] {
                    self.stamp(c, Some(affected));
                }
            }
        }
    }
}
