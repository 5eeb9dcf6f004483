//! A goal request from a Zenoh peer: its bytes (the `GoalSample` wire format of docs/zenoh.md)
//! decoded and checked before anything enters the run. Pure: no session, no bus.

use crate::codec::decode;
use shared_types::{GoalRefusal, GoalSample, GoalSource, GoalState, GoalStatusSample};

/// Why a request did not enter the run, for the counters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refused {
    /// Wrong schema or size: not a `GoalSample` at all.
    Format,
    /// `zenoh.accept_goals` is off.
    NotAccepted,
    /// The request's own checks failed, or it claims another source than Zenoh.
    Invalid,
}

/// A request refused: why, and what of it the answer echoes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refusal {
    pub why: Refused,
    pub code: GoalRefusal,
    /// The request's id, source and position (0 for a request that is not one).
    pub id: u64,
    pub source: u32,
    pub x_m: f64,
    pub y_m: f64,
}

impl Refusal {
    /// The state that answers the request on `<key_prefix>/goal_status`.
    pub fn status(&self) -> GoalStatusSample {
        GoalStatusSample {
            id: self.id,
            source: self.source,
            state: GoalState::Refused as u32,
            refusal: self.code as u32,
            x_m: self.x_m,
            y_m: self.y_m,
            estimated_error_m: -1.0,
            ..GoalStatusSample::default()
        }
    }
}

fn refusal(why: Refused, code: GoalRefusal, goal: Option<&GoalSample>) -> Refusal {
    Refusal {
        why,
        code,
        id: goal.map_or(0, |g| g.id),
        // The request's, echoed (a request that is not one is answered as Zenoh's).
        source: goal.map_or(GoalSource::Zenoh as u32, |g| g.source),
        x_m: goal.map_or(0.0, |g| g.x_m),
        y_m: goal.map_or(0.0, |g| g.y_m),
    }
}

/// The answer to a payload with the wrong schema (its bytes are not read).
pub fn wrong_schema() -> Refusal {
    refusal(Refused::Format, GoalRefusal::Malformed, None)
}

/// Decodes and checks a request: the exact size, then whether goals are taken, then the
/// source (Zenoh's, 3) and the request's own checks ([`GoalSample::refusal`]). The bounds and
/// the obstacles are the mission's to check.
pub fn check_goal(bytes: &[u8], accept: bool) -> Result<GoalSample, Refusal> {
    let Ok(goal) = decode::<GoalSample>(bytes) else {
        return Err(refusal(Refused::Format, GoalRefusal::Malformed, None));
    };
    if !accept {
        return Err(refusal(
            Refused::NotAccepted,
            GoalRefusal::NotAccepted,
            Some(&goal),
        ));
    }
    if goal.source != GoalSource::Zenoh as u32 {
        return Err(refusal(
            Refused::Invalid,
            GoalRefusal::Malformed,
            Some(&goal),
        ));
    }
    match goal.refusal() {
        GoalRefusal::None => Ok(goal),
        code => Err(refusal(Refused::Invalid, code, Some(&goal))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{encode, MAX_WIRE_BYTES};
    use shared_types::GoalMode;

    fn goal() -> GoalSample {
        GoalSample {
            id: 41,
            source: GoalSource::Zenoh as u32,
            mode: GoalMode::Replace as u32,
            x_m: 2.5,
            y_m: 2.4,
            ..GoalSample::default()
        }
    }

    fn wire(g: &GoalSample) -> Vec<u8> {
        let mut buf = [0u8; MAX_WIRE_BYTES];
        encode(g, &mut buf).expect("encodes").to_vec()
    }

    #[test]
    fn a_valid_request_passes_whole() {
        assert_eq!(check_goal(&wire(&goal()), true), Ok(goal()));
    }

    #[test]
    fn every_bad_request_is_refused_with_its_reason_and_echoed() {
        let bytes = wire(&goal());
        let r = check_goal(&bytes[..100], true).expect_err("short");
        assert_eq!(r.why, Refused::Format);
        assert_eq!(r.status().refusal, GoalRefusal::Malformed as u32);
        assert_eq!(r.status().id, 0);
        let r = check_goal(&bytes, false).expect_err("goals off");
        assert_eq!(r.why, Refused::NotAccepted);
        assert_eq!(r.status().refusal, GoalRefusal::NotAccepted as u32);
        assert_eq!((r.status().id, r.status().x_m), (41, 2.5), "echoed");
        assert_eq!(r.status().state, GoalState::Refused as u32);
        let cases = [
            (
                GoalSample {
                    x_m: f64::NAN,
                    ..goal()
                },
                GoalRefusal::NotFinite,
            ),
            (
                GoalSample {
                    precision_m: -1.0,
                    ..goal()
                },
                GoalRefusal::BadPrecision,
            ),
            (GoalSample { mode: 7, ..goal() }, GoalRefusal::Malformed),
            (
                GoalSample {
                    source: GoalSource::CommandLine as u32,
                    ..goal()
                },
                GoalRefusal::Malformed,
            ),
        ];
        for (g, code) in cases {
            let r = check_goal(&wire(&g), true).expect_err("refused");
            assert_eq!((r.why, r.code), (Refused::Invalid, code), "{g:?}");
        }
    }
}
