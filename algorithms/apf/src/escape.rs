//! Beyond the paper: an escape from the local minima that the vortex field of
//! Eq. 8-11 cannot leave, selected by [`PlannerVariant::Escape`]; the paper's method
//! ([`PlannerVariant::Paper`]) stays the default.
//!
//! Why the paper's field stalls: Eq. 9 picks the vortex direction from the *closest* obstacle
//! alone. In front of a wall of posts, the closest post changes as the robot slides along the
//! wall, and with it the sign of delta, so the vortex pushes the robot one way around one post
//! and back the other way around the next: it chatters in place and the monitor calls a stall.
//!
//! The strategy commits the vortex to one direction when progress stops, with a Bug2-like leave
//! rule:
//!
//! 1. While the robot makes progress the planner is the paper's, bit for bit ([`resultant_force`]).
//! 2. When the distance to the goal has not shrunk by [`EscapeParams::progress_m`] for
//!    [`EscapeParams::window_s`] (shorter than the monitor's stall window), the planner *commits*
//!    to one vortex direction: the one Eq. 9 gives at that moment, flipped if the previous
//!    commitment already used it. It remembers the distance to the goal at that point.
//! 3. While committed, Eq. 8, 10 and 11 apply unchanged (the vortex still acts only while
//!    beta <= 0) but delta is the committed one instead of Eq. 9's, so the robot goes round the
//!    whole cluster one way instead of round each post in turn.
//! 4. The commitment ends when the robot is closer to the goal than where it committed, by
//!    [`EscapeParams::leave_margin_m`] (the Bug2 leave rule), or when it is out of every obstacle's
//!    range. If a commitment itself makes no progress for a window, the direction flips.
//!
//! (Tried and dropped, on a 500-field sweep: following the boundary with F_a + F_v whatever beta
//! says reached fewer goals and collided more; adding F_r to it stalled more. See docs/studies.md, "The escape variant".)
//!
//! The state (when progress was last made, the commitment) lives in the planner stage; this module
//! holds the pure rules. Eq. 7-9 are reused from [`crate::field`], never copied.

use crate::field::{
    resultant_force, resultant_force_with_direction, total_repulsive_force, vortex_direction,
    ResultantForce,
};
use crate::Vec2;
use scenario::{ApfParams, Obstacle};

/// Which planner runs: the paper's method (the default), the paper's with the escape, or the
/// paper's following a global route (the `route` crate: attraction towards a carrot on the
/// route, repulsion measured from the body's surface).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlannerVariant {
    #[default]
    Paper,
    Escape,
    Route,
}

impl PlannerVariant {
    pub const ALL: [PlannerVariant; 3] = [
        PlannerVariant::Paper,
        PlannerVariant::Escape,
        PlannerVariant::Route,
    ];

    /// The name used in launch files, the CLI and the sweep's tables: `paper`, `escape` or
    /// `route`.
    pub fn name(self) -> &'static str {
        match self {
            PlannerVariant::Paper => "paper",
            PlannerVariant::Escape => "escape",
            PlannerVariant::Route => "route",
        }
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(PlannerVariant::Paper),
            "escape" => Ok(PlannerVariant::Escape),
            "route" => Ok(PlannerVariant::Route),
            other => Err(format!(
                "unknown planner variant {other:?} (paper, escape or route)"
            )),
        }
    }
}

/// When to commit and when to let go.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EscapeParams {
    /// No progress for this long starts (or flips) a commitment.
    pub window_s: f64,
    /// Progress is the distance to the goal shrinking by at least this.
    pub progress_m: f64,
    /// A commitment ends once the robot is this much closer to the goal than where it began.
    pub leave_margin_m: f64,
}

impl Default for EscapeParams {
    fn default() -> Self {
        Self {
            window_s: 4.0,
            progress_m: 0.05,
            leave_margin_m: 0.05,
        }
    }
}

/// A committed vortex direction and where the commitment began.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Commitment {
    /// +1 counter-clockwise, -1 clockwise (the sign convention of Eq. 9).
    pub delta: f64,
    /// Distance to the goal when the commitment began.
    pub start_distance_m: f64,
}

/// True when the last progress is more than `window_s` old.
pub fn progress_stopped(params: &EscapeParams, last_progress_s: f64, time_s: f64) -> bool {
    time_s - last_progress_s > params.window_s
}

/// The direction to commit to at a stall: Eq. 9 for the closest obstacle in range, flipped when
/// the previous commitment (if any) already turned that way; counter-clockwise with nothing in
/// range.
pub fn commit_direction(
    params: &ApfParams,
    position: Vec2,
    goal: Vec2,
    obstacles: &[Obstacle],
    previous: Option<f64>,
) -> f64 {
    let repulsion = total_repulsive_force(params, position, obstacles);
    let delta = repulsion.closest_in_range.map_or(1.0, |i| {
        let o = &obstacles[i];
        vortex_direction(position, goal, Vec2::new(o.x_m, o.y_m))
    });
    match previous {
        Some(p) if p == delta => -delta,
        _ => delta,
    }
}

/// The Bug2 leave rule: the commitment ends once the robot is closer to the goal than where it
/// began by `leave_margin_m`.
pub fn commitment_over(params: &EscapeParams, commitment: &Commitment, distance_m: f64) -> bool {
    distance_m < commitment.start_distance_m - params.leave_margin_m
}

/// The force: the paper's [`resultant_force`] (Eq. 10-11), with the committed delta in place of
/// Eq. 9's while committed, and exactly the paper's without a commitment.
pub fn escape_force(
    params: &ApfParams,
    commitment: Option<&Commitment>,
    position: Vec2,
    goal: Vec2,
    obstacles: &[Obstacle],
) -> ResultantForce {
    let Some(c) = commitment else {
        return resultant_force(params, true, position, goal, obstacles);
    };
    resultant_force_with_direction(params, true, position, goal, obstacles, Some(c.delta))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn post(x_m: f64, y_m: f64) -> Obstacle {
        Obstacle {
            x_m,
            y_m,
            radius_m: 0.0,
        }
    }

    #[test]
    fn names_round_trip() {
        for v in PlannerVariant::ALL {
            assert_eq!(PlannerVariant::parse(v.name()), Ok(v));
        }
        assert!(PlannerVariant::parse("bug2").is_err());
        assert_eq!(PlannerVariant::default(), PlannerVariant::Paper);
    }

    #[test]
    fn without_a_commitment_the_force_is_the_papers() {
        let p = ApfParams::default();
        let obstacles = [post(1.0, 0.1), post(1.0, -0.3)];
        let goal = Vec2::new(3.0, 0.0);
        for x in [0.0, 0.5, 0.8, 1.2] {
            let pos = Vec2::new(x, 0.05);
            assert_eq!(
                escape_force(&p, None, pos, goal, &obstacles),
                resultant_force(&p, true, pos, goal, &obstacles)
            );
        }
    }

    #[test]
    fn a_commitment_overrides_only_the_direction() {
        let p = ApfParams::default();
        let obstacles = [post(1.0, 0.1)];
        let goal = Vec2::new(3.0, 0.0);
        let pos = Vec2::new(0.7, 0.0);
        let paper = resultant_force(&p, true, pos, goal, &obstacles);
        assert!(paper.vortex_active);
        let delta = commit_direction(&p, pos, goal, &obstacles, None);
        let same = Commitment {
            delta,
            start_distance_m: 2.3,
        };
        assert_eq!(escape_force(&p, Some(&same), pos, goal, &obstacles), paper);
        let other = Commitment {
            delta: -delta,
            ..same
        };
        let f = escape_force(&p, Some(&other), pos, goal, &obstacles);
        assert!(f.vortex_active);
        let expected = paper.attractive + crate::field::vortex_force(-delta, paper.repulsive);
        assert_eq!(f.force, expected);
        // Past the obstacle (beta > 0) Eq. 11 still switches the vortex off.
        let past = Vec2::new(1.3, 0.3);
        assert_eq!(
            escape_force(&p, Some(&other), past, goal, &obstacles),
            resultant_force(&p, true, past, goal, &obstacles)
        );
    }

    #[test]
    fn the_direction_flips_when_the_last_commitment_failed() {
        let p = ApfParams::default();
        let obstacles = [post(1.0, 0.1)];
        let goal = Vec2::new(3.0, 0.0);
        let pos = Vec2::new(0.7, 0.0);
        let first = commit_direction(&p, pos, goal, &obstacles, None);
        assert_eq!(
            commit_direction(&p, pos, goal, &obstacles, Some(first)),
            -first
        );
        assert_eq!(
            commit_direction(&p, pos, goal, &obstacles, Some(-first)),
            first
        );
    }

    #[test]
    fn leave_rule_and_window() {
        let e = EscapeParams::default();
        let c = Commitment {
            delta: 1.0,
            start_distance_m: 1.0,
        };
        assert!(!commitment_over(&e, &c, 0.96));
        assert!(commitment_over(&e, &c, 0.94));
        assert!(!progress_stopped(&e, 1.0, 5.0));
        assert!(progress_stopped(&e, 1.0, 5.1));
    }
}
