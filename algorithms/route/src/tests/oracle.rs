//! The flat-array A* against the `pathfinding` crate's A* on random worlds: both are optimal,
//! so their paths must cost the same, and they must agree on whether a path exists.

use crate::astar::{neighbours, GridSearch, StepCosts};
use crate::{ClearanceGrid, GridSpec, RouteSettings};
use proptest::prelude::*;
use world::{Circle, Point2, Wall, World};

fn path_cost(grid: &ClearanceGrid, cells: &[u32], settings: &RouteSettings) -> u32 {
    let spec = grid.spec();
    let costs = StepCosts::new(spec, settings);
    cells
        .windows(2)
        .map(|w| {
            let (a, b) = (spec.cell_at(w[0] as usize), spec.cell_at(w[1] as usize));
            neighbours(grid, a, settings, &costs)
                .into_iter()
                .flatten()
                .find(|(n, _)| *n == b)
                .map(|(_, c)| c)
                .expect("consecutive cells are neighbours")
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn the_search_costs_what_the_reference_a_star_costs(
        circles in prop::collection::vec((0.2f64..2.8, 0.2f64..2.8, 0.05f64..0.4), 0..12),
        wall in prop::option::of((0.0f64..3.0, 0.0f64..3.0, 0.0f64..3.0, 0.0f64..3.0)),
        goal in (0.0f64..3.0, 0.0f64..3.0),
    ) {
        let mut world = World {
            circles: circles.iter().map(|&(x, y, r)| Circle::new(Point2::new(x, y), r)).collect(),
            ..World::default()
        };
        if let Some((x0, y0, x1, y1)) = wall {
            world.walls.push(Wall::new(Point2::new(x0, y0), Point2::new(x1, y1), 0.05));
        }
        let (start, goal) = (Point2::new(0.0, 0.0), Point2::new(goal.0, goal.1));
        let spec = GridSpec::covering(&world, &[start, goal], 0.3, 0.05).unwrap();
        let grid = ClearanceGrid::from_world(spec, &world, 0.5);
        let settings = RouteSettings::default();
        let (s, g) = (spec.cell_of(start).unwrap(), spec.cell_of(goal).unwrap());
        let costs = StepCosts::new(&spec, &settings);
        let ours = GridSearch::new()
            .run(&grid, s, g, &settings)
            .map(|(cells, _)| path_cost(&grid, cells, &settings));
        let reference = pathfinding::directed::astar::astar(
            &s,
            |&c| neighbours(&grid, c, &settings, &costs).into_iter().flatten(),
            |&c| costs.octile(c, g),
            |&c| c == g,
        )
        .map(|(_, cost)| cost);
        prop_assert_eq!(ours.ok(), reference);
    }
}
