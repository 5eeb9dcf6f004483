//! A* on the grid with flat, reused buffers.
//!
//! The `pathfinding` crate's A* (hash maps keyed by node) was measured first: 46 ms for a
//! 4 m x 4 m room at 2 cm and 1.9 s for a 20 m x 20 m hall (`cargo bench -p route --bench
//! replan`, the machine loaded). Cells are dense integers, so arrays indexed by cell do the same
//! search without hashing, a bucket queue replaces the binary heap (integer costs, consistent
//! heuristic), and kept between replans the buffers allocate nothing once grown. The crate's
//! A* stays as the oracle of the tests: both must find paths of the same cost.

use crate::grid::{Cell, ClearanceGrid, GridSpec};
use crate::search::RouteSettings;

/// Cost units per metre of a step through a clear cell (integer costs keep the heap's order
/// exact).
pub(crate) const COST_PER_M: f64 = 1000.0;

/// The search's buffers, one slot per cell, reused from one replan to the next.
#[derive(Debug, Clone, Default)]
pub struct GridSearch {
    cost: Vec<u32>,
    parent: Vec<u32>,
    /// `seen[i] == generation`: `cost[i]` and `parent[i]` belong to this search.
    seen: Vec<u32>,
    /// `closed[i] == generation`: cell `i` was expanded in this search.
    closed: Vec<u32>,
    class: Vec<u8>,
    generation: u32,
    open: BucketQueue,
    path: Vec<u32>,
}

impl GridSearch {
    pub fn new() -> Self {
        Self::default()
    }

    /// Buffers for a grid of `cells` cells (so the first search allocates nothing either).
    pub fn with_cells(cells: usize) -> Self {
        let mut s = Self::new();
        s.grow(cells);
        s
    }

    fn grow(&mut self, cells: usize) {
        if self.cost.len() < cells {
            self.cost.resize(cells, 0);
            self.parent.resize(cells, 0);
            self.seen.resize(cells, 0);
            self.closed.resize(cells, 0);
            self.class.resize(cells, BLOCKED);
        }
        self.open.grow(cells);
    }

    /// Each cell's class for this search, read once per neighbour instead of its clearance.
    fn classify(&mut self, grid: &ClearanceGrid, settings: &RouteSettings) {
        let spec = *grid.spec();
        for (index, class) in self.class.iter_mut().enumerate().take(spec.cells()) {
            let c = spec.cell_at(index);
            *class = if !passable(grid, c, settings) {
                BLOCKED
            } else if grid.clearance_m(c) <= settings.comfortable_m() {
                TIGHT
            } else {
                CLEAR
            };
        }
    }

    fn next_generation(&mut self) {
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.seen.iter_mut().for_each(|s| *s = 0);
            self.closed.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
    }

    /// The cheapest path from `start` to `goal` as cell indices (start first), and the number
    /// of cells expanded; `Err(expanded)` when none exists.
    pub(crate) fn run(
        &mut self,
        grid: &ClearanceGrid,
        start: Cell,
        goal: Cell,
        settings: &RouteSettings,
    ) -> Result<(&[u32], usize), usize> {
        let spec = *grid.spec();
        self.grow(spec.cells());
        self.next_generation();
        let costs = StepCosts::new(grid.spec(), settings);
        let clear_costs = STEPS.map(|(dx, dy)| {
            if dx != 0 && dy != 0 {
                costs.diagonal
            } else {
                costs.straight
            }
        });
        let width = spec.width as isize;
        if on_edge(&spec, start) {
            return Err(0);
        }
        self.classify(grid, settings);
        self.open
            .reset(costs.max_step(), costs.octile(start, goal), spec.cells());
        let generation = self.generation;
        let (s, g) = (spec.index(start) as u32, spec.index(goal) as u32);
        self.cost[s as usize] = 0;
        self.parent[s as usize] = s;
        self.seen[s as usize] = generation;
        self.open.push(costs.octile(start, goal), s);
        let mut expanded = 0usize;
        while let Some(i) = self.open.pop() {
            if self.closed[i as usize] == generation {
                continue;
            }
            self.closed[i as usize] = generation;
            expanded += 1;
            if i == g {
                self.path.clear();
                let mut at = g;
                self.path.push(at);
                while at != s {
                    at = self.parent[at as usize];
                    self.path.push(at);
                }
                self.path.reverse();
                return Ok((&self.path, expanded));
            }
            let here = spec.cell_at(i as usize);
            let base = self.cost[i as usize];
            for (k, &(dx, dy)) in STEPS.iter().enumerate() {
                // Edge cells are never passable, so a passable cell's neighbours are all on the
                // grid; the start (which may be anything) was checked to be off the edge.
                let j = (i as isize + dx as isize + dy as isize * width) as usize;
                let class = self.class[j];
                if class == BLOCKED || self.closed[j] == generation {
                    continue;
                }
                if k >= 4
                    && (self.class[(i as isize + dx as isize) as usize] == BLOCKED
                        || self.class[(i as isize + dy as isize * width) as usize] == BLOCKED)
                {
                    continue;
                }
                let step = clear_costs[k]
                    * if class == TIGHT {
                        costs.tight_factor
                    } else {
                        1
                    };
                let cost = base.saturating_add(step);
                if self.seen[j] != generation || cost < self.cost[j] {
                    self.seen[j] = generation;
                    self.cost[j] = cost;
                    self.parent[j] = i;
                    let n = Cell {
                        ix: here.ix.wrapping_add_signed(dx),
                        iy: here.iy.wrapping_add_signed(dy),
                    };
                    let f = cost.saturating_add(costs.octile(n, goal));
                    self.open.push(f, j as u32);
                }
            }
        }
        Err(expanded)
    }
}

const BLOCKED: u8 = 0;
const TIGHT: u8 = 1;
const CLEAR: u8 = 2;

/// The eight steps: the four straight ones first, then the diagonals.
const STEPS: [(i32, i32); 8] = [
    (1, 0),
    (-1, 0),
    (0, 1),
    (0, -1),
    (1, 1),
    (1, -1),
    (-1, 1),
    (-1, -1),
];

/// Whether the body's centre may stand anywhere in `c`: its centre's clearance exceeds the
/// body's radius plus half the cell's diagonal (so every point of the cell, and of a segment
/// through it, clears the body), and it is not on the grid's edge (a route keeps one cell
/// inside, so every step from a passable cell stays on the grid).
pub(crate) fn passable(grid: &ClearanceGrid, c: Cell, settings: &RouteSettings) -> bool {
    !on_edge(grid.spec(), c) && grid.clearance_m(c) > blocked_below_m(grid.spec(), settings)
}

/// The clearance at or below which a cell centre is blocked.
pub(crate) fn blocked_below_m(spec: &GridSpec, settings: &RouteSettings) -> f64 {
    settings.body_radius_m + spec.resolution_m * std::f64::consts::FRAC_1_SQRT_2
}

fn on_edge(spec: &GridSpec, c: Cell) -> bool {
    c.ix == 0 || c.iy == 0 || c.ix as usize + 1 >= spec.width || c.iy as usize + 1 >= spec.height
}

/// The steps' integer costs. With `diagonal <= 2 * straight` and every step costing at least
/// its clear cost, the octile heuristic in the same units is consistent, so the keys A* pops
/// never decrease and a bucket queue orders them exactly.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepCosts {
    straight: u32,
    diagonal: u32,
    tight_factor: u32,
}

impl StepCosts {
    pub(crate) fn new(spec: &GridSpec, settings: &RouteSettings) -> Self {
        let straight = (spec.resolution_m * COST_PER_M).round().max(1.0) as u32;
        Self {
            straight,
            diagonal: (f64::from(straight) * std::f64::consts::SQRT_2).round() as u32,
            tight_factor: settings.tight_cost_factor.max(1),
        }
    }

    /// The dearest single step (a diagonal into a tight cell).
    pub(crate) fn max_step(&self) -> u32 {
        self.diagonal * self.tight_factor
    }

    /// The octile distance from `a` to `b`: the cost of the cheapest steps over open floor.
    pub(crate) fn octile(&self, a: Cell, b: Cell) -> u32 {
        let dx = a.ix.abs_diff(b.ix);
        let dy = a.iy.abs_diff(b.iy);
        let (long, short) = (dx.max(dy), dx.min(dy));
        self.diagonal
            .saturating_mul(short)
            .saturating_add(self.straight.saturating_mul(long - short))
    }
}

/// The eight neighbours of `c` that are passable, with what the step costs (the search's rule
/// written plainly, for the tests' reference A*) (its clear cost,
/// times the tight factor into a tight cell). A diagonal step needs both cells beside it
/// passable, so a route never cuts an obstacle's corner.
#[cfg(test)]
pub(crate) fn neighbours(
    grid: &ClearanceGrid,
    c: Cell,
    settings: &RouteSettings,
    costs: &StepCosts,
) -> [Option<(Cell, u32)>; 8] {
    let spec = grid.spec();
    let open = |dx, dy| {
        spec.neighbour(c, dx, dy)
            .filter(|&n| passable(grid, n, settings))
    };
    STEPS.map(|(dx, dy)| {
        let n = open(dx, dy)?;
        let clear_cost = if dx != 0 && dy != 0 {
            open(dx, 0)?;
            open(0, dy)?;
            costs.diagonal
        } else {
            costs.straight
        };
        let tight = grid.clearance_m(n) <= settings.comfortable_m();
        Some((n, clear_cost * if tight { costs.tight_factor } else { 1 }))
    })
}

/// A priority queue of cells keyed by integer costs that, popped, never decrease (Dial's
/// buckets in a ring): O(1) per push and pop where a binary heap pays a logarithm and its cache
/// misses. Keys in the queue span at most twice the dearest step, so the ring needs no more.
/// Each bucket is a doubly linked list threaded through per-cell arrays, and a cell pushed again
/// with a lower key moves buckets (decrease-key): a cell is queued at most once, so every
/// buffer is sized by the grid and a search allocates nothing once they are.
#[derive(Debug, Clone, Default)]
struct BucketQueue {
    /// First cell of each bucket (`NONE`: empty).
    head: Vec<u32>,
    next: Vec<u32>,
    prev: Vec<u32>,
    /// The key a queued cell is filed under.
    key: Vec<u32>,
    queued: Vec<bool>,
    cursor: u32,
    len: usize,
}

const NONE: u32 = u32::MAX;

impl BucketQueue {
    /// Room for a grid of `cells` cells.
    fn grow(&mut self, cells: usize) {
        if self.next.len() < cells {
            self.next.resize(cells, NONE);
            self.prev.resize(cells, NONE);
            self.key.resize(cells, 0);
            self.queued.resize(cells, false);
        }
    }

    /// Empty the queue for keys from `first_key` on, at most `2 * max_step` apart, over a grid
    /// of `cells` cells.
    fn reset(&mut self, max_step: u32, first_key: u32, cells: usize) {
        self.grow(cells);
        let n = 2 * max_step as usize + 2;
        self.head.clear();
        self.head.resize(n, NONE);
        self.queued.iter_mut().for_each(|q| *q = false);
        self.cursor = first_key;
        self.len = 0;
    }

    fn unlink(&mut self, cell: u32) {
        let c = cell as usize;
        let (p, n) = (self.prev[c], self.next[c]);
        if p == NONE {
            let b = self.key[c] as usize % self.head.len();
            self.head[b] = n;
        } else {
            self.next[p as usize] = n;
        }
        if n != NONE {
            self.prev[n as usize] = p;
        }
        self.queued[c] = false;
        self.len -= 1;
    }

    /// File `cell` under `key`, moving it if it was queued already.
    fn push(&mut self, key: u32, cell: u32) {
        debug_assert!(
            key >= self.cursor,
            "keys never decrease: {key} < {}",
            self.cursor
        );
        if self.queued[cell as usize] {
            self.unlink(cell);
        }
        let c = cell as usize;
        let b = key as usize % self.head.len();
        let first = self.head[b];
        self.next[c] = first;
        self.prev[c] = NONE;
        if first != NONE {
            self.prev[first as usize] = cell;
        }
        self.head[b] = cell;
        self.key[c] = key;
        self.queued[c] = true;
        self.len += 1;
    }

    fn pop(&mut self) -> Option<u32> {
        if self.len == 0 {
            return None;
        }
        let n = self.head.len();
        loop {
            let first = self.head[self.cursor as usize % n];
            if first != NONE {
                self.unlink(first);
                return Some(first);
            }
            self.cursor = self.cursor.wrapping_add(1);
        }
    }
}
