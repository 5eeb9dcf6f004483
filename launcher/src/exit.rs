//! Exit codes a script can trust. `apf-nav` (run) ends with:
//!
//! | code | meaning |
//! | --- | --- |
//! | 0 | the mission succeeded (goal reached); any other command did what it was asked |
//! | 1 | nothing was run: a configuration or usage error (bad launch file, scenario or flags, a namespace in use) |
//! | 2 | the mission was not accomplished: stalled, timeout, collision or unreachable (no route to the goal) |
//! | 3 | fault: a process failed or exited, the link was refused or lost, a stage refused its input |
//! | 130 | interrupted (SIGINT or SIGTERM), as shells expect of Ctrl-C |
//!
//! `simulate` runs the paper's experiments, one of which is meant to stall: it exits 0 when every
//! experiment ran, whatever their outcomes, and 1 only on an error.

/// The mission succeeded, or the command did what was asked.
pub const SUCCESS: i32 = 0;
/// A configuration or usage error: nothing was run.
pub const CONFIG_OR_USAGE: i32 = 1;
/// The mission ended without reaching the goal (stalled, timeout, collision, unreachable).
pub const NOT_ACCOMPLISHED: i32 = 2;
/// A process failed, the link was refused or lost.
pub const FAULT: i32 = 3;
/// Interrupted by SIGINT or SIGTERM.
pub const INTERRUPTED: i32 = 130;

/// The exit code of a run that ended for `end_reason` (summary.json's `end_reason`).
pub fn of_end_reason(end_reason: &str) -> i32 {
    match end_reason {
        "goal_reached" => SUCCESS,
        "stalled" | "timeout" | "collision" | "unreachable" => NOT_ACCOMPLISHED,
        "interrupted" => INTERRUPTED,
        // "fault", and any reason this binary does not know: never a success.
        _ => FAULT,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_end_reason_has_its_own_code_and_only_success_is_zero() {
        assert_eq!(of_end_reason("goal_reached"), 0);
        assert_eq!(of_end_reason("stalled"), 2);
        assert_eq!(of_end_reason("timeout"), 2);
        assert_eq!(of_end_reason("collision"), 2);
        assert_eq!(of_end_reason("fault"), 3);
        assert_eq!(of_end_reason("interrupted"), 130);
        assert_eq!(of_end_reason("something new"), 3);
        let codes = [
            SUCCESS,
            CONFIG_OR_USAGE,
            NOT_ACCOMPLISHED,
            FAULT,
            INTERRUPTED,
        ];
        for (i, a) in codes.iter().enumerate() {
            for b in &codes[i + 1..] {
                assert_ne!(a, b);
            }
        }
    }
}
