use crate::Vec2;

/// Force limit (Eq. 13): F scaled to magnitude F_max when |F| > F_max, else F unchanged.
/// (The paper's second case reads "F_a"; unchanged F is what the text describes.)
pub fn limit_force(force: Vec2, force_max: f64) -> Vec2 {
    let norm = force.norm();
    if norm > force_max {
        force * (force_max / norm)
    } else {
        force
    }
}

/// Beyond the paper (the route variant): the largest force whose wheel speeds carry the robot no
/// further in one cycle than `free_m`, the room between its body and the nearest obstacle.
/// The controller (Eq. 12) drives at `v = R K / 2 |F|` when the force is along the heading, so a
/// force of `2 free_m / (R K T)` covers `free_m` in a cycle of `T` seconds; the result is kept
/// between `floor_fraction * force_max` (so the robot still moves when it is close) and
/// `force_max` (Eq. 13's own limit).
pub fn clearance_force_max(
    force_max: f64,
    free_m: f64,
    wheel_radius_m: f64,
    gain: f64,
    cycle_s: f64,
    floor_fraction: f64,
) -> f64 {
    let per_force_m = wheel_radius_m * gain / 2.0 * cycle_s;
    if !(per_force_m > 0.0) {
        return force_max;
    }
    (free_m.max(0.0) / per_force_m).clamp(floor_fraction * force_max, force_max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_clearance_limit_keeps_one_cycle_of_travel_within_the_free_room() {
        // R = 0.034 m, K = 6, T = 0.48 s: 0.048960 m per unit of force.
        let f = clearance_force_max(2.5, 0.05, 0.034, 6.0, 0.48, 0.2);
        assert!((f - 0.05 / 0.04896).abs() < 1e-9, "{f}");
        assert_eq!(clearance_force_max(2.5, 1.0, 0.034, 6.0, 0.48, 0.2), 2.5);
        assert_eq!(clearance_force_max(2.5, 0.0, 0.034, 6.0, 0.48, 0.2), 0.5);
    }

    #[test]
    fn worked_examples() {
        // |(3, 4)| = 5 > 2.5: halved to (1.5, 2).
        assert_eq!(limit_force(Vec2::new(3.0, 4.0), 2.5), Vec2::new(1.5, 2.0));
        assert_eq!(limit_force(Vec2::new(1.0, -1.0), 2.5), Vec2::new(1.0, -1.0));
    }

    proptest! {
        #[test]
        fn never_exceeds_the_limit_and_keeps_direction(
            x in -1e6f64..1e6, y in -1e6f64..1e6, fmax in 0.01f64..100.0
        ) {
            let f = Vec2::new(x, y);
            let l = limit_force(f, fmax);
            prop_assert!(l.norm() <= fmax * (1.0 + 1e-12));
            // Same direction: the cross product vanishes and the dot product is non-negative.
            prop_assert!((f.x * l.y - f.y * l.x).abs() <= 1e-9 * f.norm().max(1.0) * fmax);
            prop_assert!(f.dot(&l) >= 0.0);
        }
    }
}
