//! Answered setpoints against recorded ones. Equality is bitwise on the f64 wheel speeds (so
//! NaN equals the same NaN and 0.0 differs from -0.0) and exact on the mission state: the planner
//! and odometry are deterministic, so an unchanged pipeline reproduces them exactly.

use serde::Serialize;
use shared_types::SetpointSample;

/// How many mismatches are kept with their values.
pub const KEPT_MISMATCHES: usize = 10;

/// The compared part of a setpoint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SetpointSummary {
    pub right_rad_s: f64,
    pub left_rad_s: f64,
    pub state: u32,
}

impl From<&SetpointSample> for SetpointSummary {
    fn from(s: &SetpointSample) -> Self {
        Self {
            right_rad_s: s.wheels.right_rad_s,
            left_rad_s: s.wheels.left_rad_s,
            state: s.state,
        }
    }
}

impl SetpointSummary {
    pub fn same_bits(&self, other: &Self) -> bool {
        self.right_rad_s.to_bits() == other.right_rad_s.to_bits()
            && self.left_rad_s.to_bits() == other.left_rad_s.to_bits()
            && self.state == other.state
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mismatch {
    pub cycle: u64,
    pub recorded: SetpointSummary,
    pub replayed: SetpointSummary,
}

/// The running comparison. `observe` allocates nothing: the kept mismatches have their room
/// from the start.
#[derive(Debug, Clone)]
pub struct Comparison {
    pub compared: u64,
    pub matches: u64,
    pub mismatches: u64,
    /// Answers for a cycle the recording has no setpoint for.
    pub not_recorded: u64,
    first_mismatches: Vec<Mismatch>,
}

impl Default for Comparison {
    fn default() -> Self {
        Self::new()
    }
}

impl Comparison {
    pub fn new() -> Self {
        Self {
            compared: 0,
            matches: 0,
            mismatches: 0,
            not_recorded: 0,
            first_mismatches: Vec::with_capacity(KEPT_MISMATCHES),
        }
    }

    /// Compares one answer with the setpoint recorded for its cycle; returns whether they match
    /// (`None` when nothing was recorded for the cycle).
    pub fn observe(
        &mut self,
        replayed: &SetpointSample,
        recorded: Option<&SetpointSample>,
    ) -> Option<bool> {
        let Some(recorded) = recorded else {
            self.not_recorded += 1;
            return None;
        };
        self.compared += 1;
        let (a, b) = (
            SetpointSummary::from(recorded),
            SetpointSummary::from(replayed),
        );
        if a.same_bits(&b) {
            self.matches += 1;
            Some(true)
        } else {
            self.mismatches += 1;
            if self.first_mismatches.len() < KEPT_MISMATCHES {
                self.first_mismatches.push(Mismatch {
                    cycle: replayed.header.cycle,
                    recorded: a,
                    replayed: b,
                });
            }
            Some(false)
        }
    }

    pub fn first_mismatches(&self) -> &[Mismatch] {
        &self.first_mismatches
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sp(cycle: u64, right: f64, left: f64, state: u32) -> SetpointSample {
        let mut s = SetpointSample {
            state,
            ..Default::default()
        };
        s.header.cycle = cycle;
        s.wheels.right_rad_s = right;
        s.wheels.left_rad_s = left;
        s
    }

    #[test]
    fn equality_is_bitwise_and_the_first_mismatches_are_kept() {
        let mut c = Comparison::new();
        let a = sp(1, 0.1 + 0.2, 2.0, 0);
        assert_eq!(c.observe(&a, Some(&a)), Some(true));
        // One ulp off, the sign of zero, the state: each is a mismatch.
        let ulp = sp(2, f64::from_bits((0.1f64 + 0.2).to_bits() + 1), 2.0, 0);
        assert_eq!(
            c.observe(&ulp, Some(&sp(2, 0.1 + 0.2, 2.0, 0))),
            Some(false)
        );
        assert_eq!(
            c.observe(&sp(3, 0.0, -0.0, 0), Some(&sp(3, 0.0, 0.0, 0))),
            Some(false)
        );
        assert_eq!(
            c.observe(&sp(4, 1.0, 1.0, 1), Some(&sp(4, 1.0, 1.0, 0))),
            Some(false)
        );
        let nan = sp(5, f64::NAN, 0.0, 4);
        assert_eq!(c.observe(&nan, Some(&nan)), Some(true));
        assert_eq!(c.observe(&a, None), None);
        assert_eq!(
            (c.compared, c.matches, c.mismatches, c.not_recorded),
            (5, 2, 3, 1)
        );
        let cycles: Vec<u64> = c.first_mismatches().iter().map(|m| m.cycle).collect();
        assert_eq!(cycles, [2, 3, 4]);
        assert_eq!(c.first_mismatches()[2].recorded.state, 0);
        assert_eq!(c.first_mismatches()[2].replayed.state, 1);

        for i in 0..20 {
            c.observe(&sp(10 + i, 1.0, 0.0, 0), Some(&sp(10 + i, 2.0, 0.0, 0)));
        }
        assert_eq!(c.mismatches, 23);
        assert_eq!(c.first_mismatches().len(), KEPT_MISMATCHES);
        assert_eq!(c.first_mismatches()[3].cycle, 10);
    }
}
