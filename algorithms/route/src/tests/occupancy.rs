//! The map built from scans: the inverse sensor model, its hysteresis, and the clearances kept
//! up to date incrementally equal to clearances computed from scratch.

use crate::{Beam, Cell, GridSpec, OccupancyModel, ScanMap};
use world::{Point2, Ray, Wall, World};

const RES_M: f64 = 0.02;
const INTEREST_M: f64 = 0.22;

fn p(x: f64, y: f64) -> Point2 {
    Point2::new(x, y)
}

fn spec() -> GridSpec {
    GridSpec {
        origin: p(0.0, 0.0),
        resolution_m: RES_M,
        width: 100,
        height: 100,
    }
}

/// A noiseless 360-beam scan of `world` from `from`, 4 m range.
fn scan(world: &World, from: Point2) -> Vec<Beam> {
    (0..360)
        .map(|i| {
            let ray = Ray::new(from, f64::from(i).to_radians());
            match world.ray_cast_m(&ray, 4.0) {
                Some(r) => Beam {
                    from,
                    to: ray.at(r),
                    hit: true,
                },
                None => Beam {
                    from,
                    to: ray.at(4.0),
                    hit: false,
                },
            }
        })
        .collect()
}

/// Each cell's clearance from the map's occupied cells, computed from scratch.
fn clearances_from_scratch(map: &ScanMap) -> Vec<f32> {
    let s = *map.spec();
    let half_diagonal_m = RES_M * std::f64::consts::FRAC_1_SQRT_2;
    let occupied: Vec<Cell> = (0..s.cells())
        .map(|i| s.cell_at(i))
        .filter(|&c| map.is_occupied(c))
        .collect();
    (0..s.cells())
        .map(|i| {
            let c = s.cell_at(i);
            let mut best = INTEREST_M;
            for o in &occupied {
                let d = f64::from(c.ix as i32 - o.ix as i32)
                    .hypot(f64::from(c.iy as i32 - o.iy as i32))
                    * RES_M
                    - half_diagonal_m;
                if d < INTEREST_M {
                    best = best.min(d);
                }
            }
            best as f32
        })
        .collect()
}

fn clearances(map: &ScanMap) -> Vec<f32> {
    let s = *map.spec();
    (0..s.cells())
        .map(|i| map.clearance().clearance_m(s.cell_at(i)) as f32)
        .collect()
}

#[test]
fn a_scanned_wall_is_occupied_the_space_before_it_free_and_behind_it_unknown() {
    let world = World {
        walls: vec![Wall::new(p(1.0, 0.2), p(1.0, 1.8), 0.0)],
        ..World::default()
    };
    let mut map = ScanMap::new(spec(), INTEREST_M, OccupancyModel::DEFAULT);
    let update = map.integrate(scan(&world, p(0.5, 1.0)));
    assert!(update.occupied > 20, "{update:?}");
    let cell = |x, y| spec().cell_of(p(x, y)).unwrap();
    // The wall's face straight ahead and beside the robot: occupied (the wall at x = 1.0 is the
    // boundary of two cells: its hits land in one or the other).
    for y in [0.6, 1.0, 1.4] {
        assert!(
            map.is_occupied(cell(0.99, y)) || map.is_occupied(cell(1.01, y)),
            "wall at y = {y}"
        );
    }
    assert!(map.log_odds(cell(0.7, 1.0)) < 0.0, "seen free");
    assert_eq!(
        map.log_odds(cell(1.5, 1.0)),
        0.0,
        "behind the wall: unknown"
    );
    // Unknown is free to the route: behind the wall the clearance is what the wall leaves.
    assert_eq!(
        map.clearance().clearance_m(cell(1.5, 1.0)),
        INTEREST_M as f32 as f64
    );
    // Never more room than there is in front of the wall (up to the cell the hit lies in).
    for x in [0.8, 0.9, 0.95] {
        let c = cell(x, 1.0);
        let true_m = 1.0 - spec().centre_of(c).x_m;
        assert!(
            map.clearance().clearance_m(c) <= true_m + 1e-6,
            "x = {x}: {} m against {true_m} m",
            map.clearance().clearance_m(c)
        );
    }
    assert_eq!(clearances(&map), clearances_from_scratch(&map));
}

#[test]
fn one_stray_miss_does_not_free_a_cell_and_a_well_seen_cell_still_changes_its_mind() {
    let model = OccupancyModel::DEFAULT;
    let mut map = ScanMap::new(spec(), INTEREST_M, model);
    let target = p(1.01, 1.01);
    let c = spec().cell_of(target).unwrap();
    let hit = Beam {
        from: p(0.51, 1.01),
        to: target,
        hit: true,
    };
    // Through the cell to a return beyond it: a miss for the cell.
    let miss = Beam {
        from: p(0.51, 1.01),
        to: p(1.51, 1.01),
        hit: true,
    };
    map.integrate([hit]);
    assert!(map.is_occupied(c), "one return from unknown");
    map.integrate([miss]);
    assert!(map.is_occupied(c), "one miss does not free it");
    for _ in 0..100 {
        map.integrate([hit]);
    }
    assert_eq!(map.log_odds(c), model.max_log_odds, "clamped");
    let needed =
        ((model.max_log_odds - model.free_below) / -model.miss_log_odds).floor() as usize + 1;
    for k in 1..=needed {
        map.integrate([miss]);
        assert_eq!(map.is_occupied(c), k < needed, "after {k} misses");
    }
    assert_eq!(clearances(&map), clearances_from_scratch(&map));
}

/// An obstacle seen, then gone (a door opened, or drift moved it): the clearances the map keeps
/// incrementally are those computed from scratch at every step.
#[test]
fn the_clearances_kept_scan_by_scan_equal_the_ones_computed_from_scratch() {
    let wall = World {
        walls: vec![
            Wall::new(p(1.0, 0.3), p(1.0, 1.7), 0.0),
            Wall::new(p(0.3, 1.5), p(0.9, 1.5), 0.0),
        ],
        ..World::default()
    };
    let open = World {
        walls: vec![Wall::new(p(0.3, 1.5), p(0.9, 1.5), 0.0)],
        ..World::default()
    };
    let mut map = ScanMap::new(spec(), INTEREST_M, OccupancyModel::DEFAULT);
    for (k, from) in [p(0.5, 1.0), p(0.6, 0.9), p(0.55, 1.1)]
        .into_iter()
        .enumerate()
    {
        map.integrate(scan(&wall, from));
        assert_eq!(clearances(&map), clearances_from_scratch(&map), "scan {k}");
    }
    let mut freed = 0;
    for k in 0..12 {
        freed += map
            .integrate(scan(&open, p(0.5 + 0.01 * k as f64, 1.0)))
            .freed;
        assert_eq!(
            clearances(&map),
            clearances_from_scratch(&map),
            "open scan {k}"
        );
    }
    assert!(freed > 10, "the gone wall was cleared: {freed} cells");
    let c = spec().cell_of(p(1.0, 1.0)).unwrap();
    assert!(!map.is_occupied(c));
}
