//! What became of a goal, as a viewer sees it: the `/goal_status` channel (JSON, schema
//! `apfnav.GoalStatus.v1`), one message per change of a goal's state, so a person who clicked a
//! goal in Foxglove sees it queued, active, reached, or refused and why.

use serde_json::{json, Value};
use shared_types::{GoalRefusal, GoalSource, GoalState, GoalStatusSample};

/// The channel of goal states.
pub const GOAL_STATUS_TOPIC: &str = "/goal_status";
pub const GOAL_STATUS_SCHEMA_NAME: &str = "apfnav.GoalStatus.v1";

/// Why a goal with this refusal code was refused, in words.
pub fn refusal_reason(refusal: GoalRefusal) -> &'static str {
    match refusal {
        GoalRefusal::None => "",
        GoalRefusal::NotFinite => "a coordinate, the heading or the precision is not finite",
        GoalRefusal::OutOfBounds => "the goal is outside the world's bounds",
        GoalRefusal::InsideObstacle => {
            "the goal is inside a known obstacle, or closer to one than the robot's body radius"
        }
        GoalRefusal::BadPrecision => {
            "the precision radius is negative or larger than the world allows"
        }
        GoalRefusal::NotAccepted => {
            "this run takes no goals from here: start it with --goals (or accept_goals = true)"
        }
        GoalRefusal::QueueFull => "the goal queue is full",
        GoalRefusal::RunEnding => "the run is ending",
        GoalRefusal::Malformed => "the request is malformed",
    }
}

/// JSON Schema of a `/goal_status` message.
pub fn goal_status_schema() -> Value {
    let states: Vec<&str> = (0..)
        .map_while(GoalState::from_u32)
        .map(GoalState::name)
        .collect();
    let refusals: Vec<&str> = (0..)
        .map_while(GoalRefusal::from_u32)
        .map(GoalRefusal::name)
        .collect();
    let sources: Vec<&str> = (0..)
        .map_while(GoalSource::from_u32)
        .map(GoalSource::name)
        .collect();
    // Strings, not enums: a code this version does not know is shown as "code N".
    let named = |description: &str, names: &[&str]| {
        json!({
            "type": "string",
            "description": format!("{description}: {}, or \"code N\" for a code not listed", names.join(", ")),
        })
    };
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "GoalStatus",
        "description": "one change in a goal's life: queued, active, then a final state",
        "type": "object",
        "properties": {
            "id": { "type": "integer", "minimum": 0, "description": "the goal's id, unique per source (0: a request refused before it had one)" },
            "source": named("who asked for the goal", &sources),
            "state": named("the goal's state from this change on", &states),
            "final": { "type": "boolean", "description": "nothing more will happen to the goal" },
            "refusal": named("why it was refused (none unless state is refused)", &refusals),
            "reason": { "type": "string", "description": "the refusal in words, empty unless refused" },
            "x_m": { "type": "number", "description": "the goal's x in the world frame, m" },
            "y_m": { "type": "number", "description": "the goal's y in the world frame, m" },
            "estimated_error_m": { "type": "number", "description": "the robot's estimated distance to the goal at the change, m (negative: unknown)" },
            "cycle": { "type": "integer", "minimum": 0, "description": "the control cycle of the change" },
        },
        "required": ["id", "source", "state", "final", "refusal", "reason", "x_m", "y_m", "estimated_error_m", "cycle"],
    })
}

/// The `/goal_status` message of a status sample. `reason` overrides the refusal code's own
/// words (a bridge names exactly what it refused). Unknown codes read as they are, by number,
/// so a newer publisher's code is shown rather than hidden.
pub fn goal_status_message(s: &GoalStatusSample, reason: Option<&str>) -> Value {
    let name = |known: Option<&'static str>, code: u32| -> Value {
        known.map_or_else(|| json!(format!("code {code}")), |n| json!(n))
    };
    let state = GoalState::from_u32(s.state);
    let refusal = GoalRefusal::from_u32(s.refusal);
    let reason = reason
        .map(str::to_string)
        .or_else(|| refusal.map(|r| refusal_reason(r).to_string()))
        .unwrap_or_default();
    // JSON has no NaN: an unknown number is written as the "unknown" the schema documents.
    let finite_or = |v: f64, unknown: f64| if v.is_finite() { v } else { unknown };
    json!({
        "id": s.id,
        "source": name(GoalSource::from_u32(s.source).map(GoalSource::name), s.source),
        "state": name(state.map(GoalState::name), s.state),
        "final": state.is_some_and(GoalState::is_final),
        "refusal": name(refusal.map(GoalRefusal::name), s.refusal),
        "reason": reason,
        "x_m": finite_or(s.x_m, 0.0),
        "y_m": finite_or(s.y_m, 0.0),
        "estimated_error_m": finite_or(s.estimated_error_m, -1.0),
        "cycle": s.header.cycle,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused() -> GoalStatusSample {
        GoalStatusSample {
            id: 12,
            source: GoalSource::Foxglove as u32,
            state: GoalState::Refused as u32,
            refusal: GoalRefusal::InsideObstacle as u32,
            x_m: 1.5,
            y_m: f64::NAN,
            estimated_error_m: -1.0,
            ..GoalStatusSample::default()
        }
    }

    #[test]
    fn a_refusal_reads_with_its_reason_and_every_key_of_the_schema() {
        let m = goal_status_message(&refused(), None);
        assert_eq!(m["state"], "refused");
        assert_eq!(m["refusal"], "inside_obstacle");
        assert_eq!(m["source"], "foxglove");
        assert_eq!(m["final"], true);
        assert!(
            m["reason"].as_str().is_some_and(|r| r.contains("obstacle")),
            "{m}"
        );
        // JSON cannot carry the NaN; the number is still a number.
        assert_eq!(m["y_m"], 0.0);
        let schema = goal_status_schema();
        let keys: Vec<&String> = m
            .as_object()
            .map(|o| o.keys().collect())
            .unwrap_or_default();
        let required: Vec<&str> = schema["required"]
            .as_array()
            .map(|r| r.iter().filter_map(Value::as_str).collect())
            .unwrap_or_default();
        assert_eq!(keys.len(), required.len());
        for k in keys {
            assert!(required.contains(&k.as_str()), "{k} not in the schema");
        }
        for key in ["state", "refusal", "source"] {
            let listed = schema["properties"][key]["description"]
                .as_str()
                .unwrap_or("");
            let name = m[key].as_str().unwrap_or("?");
            assert!(
                listed.contains(name),
                "{key} {name} not listed in {listed:?}"
            );
        }
    }

    #[test]
    fn a_bridge_names_its_own_reason_and_unknown_codes_show_as_numbers() {
        let m = goal_status_message(&refused(), Some("frame_id \"map\" is not \"world\""));
        assert_eq!(m["reason"], "frame_id \"map\" is not \"world\"");
        let odd = GoalStatusSample {
            state: 40,
            refusal: 41,
            source: 42,
            ..refused()
        };
        let m = goal_status_message(&odd, None);
        assert_eq!(m["state"], "code 40");
        assert_eq!(m["refusal"], "code 41");
        assert_eq!(m["source"], "code 42");
        assert_eq!(m["final"], false);
    }
}
