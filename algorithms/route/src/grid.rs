//! The clearance grid: each cell holds the clearance of its centre (distance to the nearest
//! obstacle, negative inside one), capped at an interest distance beyond which more clearance
//! changes nothing the search decides.

use world::{Point2, World};

/// The most cells a grid may have (a 20 m x 20 m room at 1 cm, 32 MiB of clearances): more is
/// refused rather than allocated, so a world's extent cannot exhaust memory.
pub const MAX_CELLS: usize = 8_000_000;

/// Why a grid cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GridError {
    #[error("route grid: resolution_m must be finite and in [0.001, 1] m, got {0}")]
    Resolution(f64),
    #[error("route grid: the area to cover is not finite")]
    NotFinite,
    #[error(
        "route grid: {width} x {height} cells at {resolution_m} m exceed the limit of {MAX_CELLS} \
         cells; use a coarser `route.resolution_m`"
    )]
    TooLarge {
        width: usize,
        height: usize,
        resolution_m: f64,
    },
}

/// A cell by its column and row (row 0 at the bottom, `origin`'s side).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Cell {
    pub ix: u32,
    pub iy: u32,
}

/// Where the grid lies: its lower-left corner, its cell size and its size in cells.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridSpec {
    pub origin: Point2,
    pub resolution_m: f64,
    pub width: usize,
    pub height: usize,
}

impl GridSpec {
    /// The smallest grid at `resolution_m` that covers `points` and every shape of `world`,
    /// with `border_m` more on each side (so a route may pass around the outermost obstacle).
    pub fn covering(
        world: &World,
        points: &[Point2],
        border_m: f64,
        resolution_m: f64,
    ) -> Result<GridSpec, GridError> {
        if !(0.001..=1.0).contains(&resolution_m) {
            return Err(GridError::Resolution(resolution_m));
        }
        let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
        let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut take = |(min, max): (Point2, Point2)| {
            lo = Point2::new(lo.x_m.min(min.x_m), lo.y_m.min(min.y_m));
            hi = Point2::new(hi.x_m.max(max.x_m), hi.y_m.max(max.y_m));
        };
        points.iter().for_each(|p| take((*p, *p)));
        shape_boxes(world).for_each(&mut take);
        let (lo, hi) = (
            Point2::new(lo.x_m - border_m, lo.y_m - border_m),
            Point2::new(hi.x_m + border_m, hi.y_m + border_m),
        );
        if !(lo.is_finite() && hi.is_finite()) {
            return Err(GridError::NotFinite);
        }
        let cells = |len_m: f64| (len_m / resolution_m).ceil().max(1.0);
        let (w, h) = (cells(hi.x_m - lo.x_m), cells(hi.y_m - lo.y_m));
        if w * h > MAX_CELLS as f64 {
            return Err(GridError::TooLarge {
                width: w as usize,
                height: h as usize,
                resolution_m,
            });
        }
        Ok(GridSpec {
            origin: lo,
            resolution_m,
            width: w as usize,
            height: h as usize,
        })
    }

    pub fn cells(&self) -> usize {
        self.width * self.height
    }

    /// The cell holding `p`, or `None` outside the grid.
    pub fn cell_of(&self, p: Point2) -> Option<Cell> {
        let fx = ((p.x_m - self.origin.x_m) / self.resolution_m).floor();
        let fy = ((p.y_m - self.origin.y_m) / self.resolution_m).floor();
        let inside = fx >= 0.0 && fy >= 0.0 && fx < self.width as f64 && fy < self.height as f64;
        inside.then_some(Cell {
            ix: fx as u32,
            iy: fy as u32,
        })
    }

    pub fn centre_of(&self, c: Cell) -> Point2 {
        Point2::new(
            self.origin.x_m + (f64::from(c.ix) + 0.5) * self.resolution_m,
            self.origin.y_m + (f64::from(c.iy) + 0.5) * self.resolution_m,
        )
    }

    pub fn index(&self, c: Cell) -> usize {
        c.iy as usize * self.width + c.ix as usize
    }

    pub fn cell_at(&self, index: usize) -> Cell {
        Cell {
            ix: (index % self.width) as u32,
            iy: (index / self.width) as u32,
        }
    }

    /// The cell `(dx, dy)` away from `c`, or `None` off the grid.
    pub fn neighbour(&self, c: Cell, dx: i32, dy: i32) -> Option<Cell> {
        let ix = c.ix.checked_add_signed(dx)?;
        let iy = c.iy.checked_add_signed(dy)?;
        ((ix as usize) < self.width && (iy as usize) < self.height).then_some(Cell { ix, iy })
    }
}

/// Each cell's clearance in metres, capped at `interest_m`.
#[derive(Debug, Clone, PartialEq)]
pub struct ClearanceGrid {
    spec: GridSpec,
    interest_m: f32,
    clearance_m: Vec<f32>,
}

impl ClearanceGrid {
    /// An empty world's grid: every cell `interest_m` clear.
    pub fn open(spec: GridSpec, interest_m: f64) -> Self {
        let interest_m = interest_m as f32;
        Self {
            spec,
            interest_m,
            clearance_m: vec![interest_m; spec.cells()],
        }
    }

    /// Rasterise `world`: each cell's centre clearance, exact to float precision, computed only
    /// within `interest_m` of each shape's bounding box (cost proportional to the area the
    /// shapes touch, not to the grid).
    pub fn from_world(spec: GridSpec, world: &World, interest_m: f64) -> Self {
        let mut grid = Self::open(spec, interest_m);
        for (shape, (lo, hi)) in world.shapes().zip(shape_boxes(world)) {
            let (Some(a), Some(b)) = (
                grid.clamped_cell(Point2::new(lo.x_m - interest_m, lo.y_m - interest_m)),
                grid.clamped_cell(Point2::new(hi.x_m + interest_m, hi.y_m + interest_m)),
            ) else {
                continue;
            };
            for iy in a.iy..=b.iy {
                for ix in a.ix..=b.ix {
                    let c = Cell { ix, iy };
                    let d = shape.signed_distance_m(spec.centre_of(c)) as f32;
                    let slot = &mut grid.clearance_m[spec.index(c)];
                    *slot = slot.min(d);
                }
            }
        }
        grid
    }

    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    pub fn interest_m(&self) -> f64 {
        f64::from(self.interest_m)
    }

    /// The clearance of a cell's centre (at most `interest_m`).
    pub fn clearance_m(&self, c: Cell) -> f64 {
        f64::from(self.clearance_m[self.spec.index(c)])
    }

    /// Lower a cell's clearance (a map built from scans marks what it sees).
    pub fn lower_clearance(&mut self, c: Cell, clearance_m: f64) {
        let slot = &mut self.clearance_m[self.spec.index(c)];
        *slot = slot.min(clearance_m as f32);
    }

    /// Set a cell's clearance (capped at the interest distance): a map built from scans
    /// recomputes what a freed cell no longer lowers.
    pub(crate) fn set_clearance(&mut self, c: Cell, clearance_m: f64) {
        let i = self.spec.index(c);
        self.clearance_m[i] = (clearance_m as f32).min(self.interest_m);
    }

    /// The cell of `p`, or the nearest cell on the grid's edge when `p` is outside; `None` only
    /// when `p` is not finite.
    fn clamped_cell(&self, p: Point2) -> Option<Cell> {
        if !p.is_finite() {
            return None;
        }
        let s = &self.spec;
        let clamp = |v: f64, n: usize| (v / s.resolution_m).floor().clamp(0.0, (n - 1) as f64);
        Some(Cell {
            ix: clamp(p.x_m - s.origin.x_m, s.width) as u32,
            iy: clamp(p.y_m - s.origin.y_m, s.height) as u32,
        })
    }
}

/// Every shape's axis-aligned bounding box, in the order of [`World::shapes`].
fn shape_boxes(world: &World) -> impl Iterator<Item = (Point2, Point2)> + '_ {
    let walls = world.walls.iter().map(|w| {
        let h = w.half_thickness_m();
        (
            Point2::new(w.from.x_m.min(w.to.x_m) - h, w.from.y_m.min(w.to.y_m) - h),
            Point2::new(w.from.x_m.max(w.to.x_m) + h, w.from.y_m.max(w.to.y_m) + h),
        )
    });
    let circles = world.circles.iter().map(|c| {
        let r = c.radius_m;
        (
            Point2::new(c.centre.x_m - r, c.centre.y_m - r),
            Point2::new(c.centre.x_m + r, c.centre.y_m + r),
        )
    });
    let polygons = world.polygons.iter().map(|p| {
        p.points.iter().fold(
            (
                Point2::new(f64::INFINITY, f64::INFINITY),
                Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
            ),
            |(lo, hi), q| {
                (
                    Point2::new(lo.x_m.min(q.x_m), lo.y_m.min(q.y_m)),
                    Point2::new(hi.x_m.max(q.x_m), hi.y_m.max(q.y_m)),
                )
            },
        )
    });
    walls.chain(circles).chain(polygons)
}
