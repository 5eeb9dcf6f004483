//! The goals of a run as the trajectory picture marks them: each goal (the scenario's
//! waypoints and goal, and those asked for at run time) at its place, numbered in the order it
//! was first seen, with what became of it (its last status in `goal_status.jsonl`).

use crate::data::RunLog;
use shared_types::GoalState;

/// One goal's mark.
#[derive(Debug, Clone, PartialEq)]
pub struct GoalMark {
    /// 1, 2, ... in the order the goals were first seen.
    pub number: usize,
    pub x_m: f64,
    pub y_m: f64,
    pub precision_m: f64,
    pub state: GoalState,
}

impl GoalMark {
    /// `3 reached`.
    pub fn label(&self) -> String {
        format!("{} {}", self.number, self.state.name())
    }
}

/// The goals of `log`, each with its last state; goals without a finite place (a refused NaN)
/// have no mark.
pub fn goal_marks(log: &RunLog) -> Vec<GoalMark> {
    let mut keys: Vec<(u32, u64)> = Vec::new();
    let mut marks: Vec<Option<GoalMark>> = Vec::new();
    for s in &log.goal_status {
        let Some(state) = GoalState::from_u32(s.state) else {
            continue;
        };
        let key = (s.source, s.id);
        let i = match keys
            .iter()
            .position(|k| *k == key && state != GoalState::Refused)
        {
            Some(i) => i,
            None => {
                keys.push(key);
                marks.push(None);
                keys.len() - 1
            }
        };
        let (Some(x_m), Some(y_m)) = (s.x_m, s.y_m) else {
            continue;
        };
        if !(x_m.is_finite() && y_m.is_finite()) {
            continue;
        }
        marks[i] = Some(GoalMark {
            number: i + 1,
            x_m,
            y_m,
            precision_m: s.precision_m.filter(|p| p.is_finite()).unwrap_or(0.0),
            state,
        });
    }
    marks.into_iter().flatten().collect()
}
