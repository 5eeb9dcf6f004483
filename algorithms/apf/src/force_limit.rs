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

/// Beyond the paper (the route variant): the largest force whose wheel speeds carry the robot
/// no more than half of `free_m` (the room between its body and the nearest obstacle) towards
/// that obstacle in one cycle, so it may approach a surface but never reach it.
///
/// The controller (Eq. 12) drives along the heading at `v = R K / 2 (F . h) <= R K / 2 |F|`;
/// over a cycle of `T` seconds that is at most `per_force_m = R K T / 2` metres per unit of
/// force, of which the fraction `approach` (the cosine between the heading and the direction to
/// the obstacle) goes towards it. Heading away or alongside (`approach <= 0`): no limit beyond
/// Eq. 13's `force_max`.
pub fn approach_force_max(force_max: f64, free_m: f64, approach: f64, per_force_m: f64) -> f64 {
    if approach <= 0.0 || per_force_m <= 0.0 {
        return force_max;
    }
    // Never quite zero: the controller turns towards the force's direction whatever its size
    // (Eq. 12's heading term), and a zero force has none.
    (0.5 * free_m.max(0.0) / (per_force_m * approach)).clamp(MIN_FORCE, force_max)
}

/// The smallest limit [`approach_force_max`] gives: small enough to move no measurable distance,
/// large enough to keep a direction.
pub const MIN_FORCE: f64 = 1e-6;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn the_approach_limit_keeps_half_the_free_room_towards_the_obstacle() {
        // 0.05 m free, heading straight at it, 0.04896 m per unit of force (R = 0.034 m, K = 6,
        // T = 0.48 s): at most 0.025 m towards it, a force of 0.025 / 0.04896.
        let f = approach_force_max(2.5, 0.05, 1.0, 0.04896);
        assert!((f - 0.025 / 0.04896).abs() < 1e-9, "{f}");
        // Obliquely, at 60 degrees: twice that.
        let g = approach_force_max(2.5, 0.05, 0.5, 0.04896);
        assert!((g - 2.0 * f).abs() < 1e-9, "{g}");
        // Heading away or alongside, or far: Eq. 13's limit.
        assert_eq!(approach_force_max(2.5, 0.05, -0.3, 0.04896), 2.5);
        assert_eq!(approach_force_max(2.5, 0.05, 0.0, 0.04896), 2.5);
        assert_eq!(approach_force_max(2.5, 1.0, 1.0, 0.04896), 2.5);
        // Touching and heading in: no force to speak of, but still a direction to turn to.
        assert_eq!(approach_force_max(2.5, 0.0, 1.0, 0.04896), MIN_FORCE);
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
