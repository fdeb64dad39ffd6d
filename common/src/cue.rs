//! Live cues: the operator changes what a running realtime show forms next.
//!
//! A sender (`generator cue`, or the monitor for a Foxglove client) publishes a [`CueRequest`]
//! on the `cue` service. The generator, which knows what its model serves, checks it (the
//! same check as a show's config) and publishes a [`CueReply`] on `cued`, accepted or refused
//! with the reason. The navigator flies the accepted ones: the formation under way ends where
//! the drones are, they fly to the next episode's X_T (transition mode's flight, ORCA on), the
//! cued shape forms and holds, and the show ends there unless cued again. The monitor records
//! every reply on `/swarm/cue`, and each sender waits for the reply to its own id.

use serde::{Deserialize, Serialize};

use crate::config::FieldSource;

/// Largest JSON text of a cue or its reply (bytes).
pub const MAX_CUE_BYTES: usize = 16 * 1024;

/// What a sender asks for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CueRequest {
    /// The sender's id for it (its replies carry it back).
    pub id: String,
    /// Who sent it (`generator cue`, `foxglove client 3`), for the record.
    pub sender: String,
    /// The next formation's field, as a show's `[field]` section.
    pub field: FieldSource,
}

/// The generator's answer to a cue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CueReply {
    /// The request's id.
    pub id: String,
    /// Its sender.
    pub sender: String,
    /// Whether the show flies it.
    pub accepted: bool,
    /// What happens, or why not, in words.
    pub message: String,
    /// The field asked for.
    pub field: FieldSource,
}

/// A short description of a field, for messages (`category chair`, `shape sphere`, `target
/// points.npy`).
pub fn describe(field: &FieldSource) -> String {
    match field {
        FieldSource::Category(c) => format!("category {}", c.category),
        FieldSource::Shape(s) => format!("shape {}", s.shape.name()),
        FieldSource::Target(t) => format!("target {}", t.path.display()),
    }
}

/// Reads a cue's field from JSON, as a Foxglove client publishes it on `/swarm/cue`: a
/// shorthand (`{"category": "chair"}`, `{"shape": "torus"}`, `{"target": "points.npy"}`) or a
/// whole `[field]` section (`{"source": "category", "category": "chair"}`).
pub fn field_from_json(text: &[u8]) -> Result<FieldSource, String> {
    let value: serde_json::Value =
        serde_json::from_slice(text).map_err(|e| format!("a cue is a JSON object ({e})"))?;
    let obj = value
        .as_object()
        .ok_or_else(|| "a cue is a JSON object, like {\"category\": \"chair\"}".to_string())?;
    let whole = if obj.contains_key("source") {
        value.clone()
    } else {
        let kind = ["category", "shape", "target"]
            .into_iter()
            .find(|k| obj.contains_key(*k))
            .ok_or_else(|| {
                "a cue names a category, a shape or a target: {\"category\": \"chair\"}".to_string()
            })?;
        let mut v = value.clone();
        v["source"] = kind.into();
        if kind == "target" {
            v["path"] = v["target"].take();
            v.as_object_mut().expect("an object").remove("target");
        }
        v
    };
    serde_json::from_value(whole).map_err(|e| format!("not a field this version knows ({e})"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CategoryField;

    #[test]
    fn a_cue_travels_as_json_and_reads_back_the_same() {
        let cue = CueRequest {
            id: "42-1".into(),
            sender: "test".into(),
            field: FieldSource::Category(CategoryField::named("chair")),
        };
        let text = serde_json::to_string(&cue).unwrap();
        assert!(text.contains(r#""source":"category""#), "{text}");
        let back: CueRequest = serde_json::from_str(&text).unwrap();
        assert_eq!(back, cue);
        assert_eq!(describe(&back.field), "category chair");
    }

    #[test]
    fn a_client_cue_reads_as_shorthand_or_a_whole_field() {
        let chair = field_from_json(br#"{"category": "chair"}"#).unwrap();
        assert_eq!(chair, FieldSource::Category(CategoryField::named("chair")));
        let same = field_from_json(br#"{"source": "category", "category": "chair"}"#).unwrap();
        assert_eq!(same, chair);
        let torus = field_from_json(br#"{"shape": "torus"}"#).unwrap();
        assert_eq!(describe(&torus), "shape torus");
        let file = field_from_json(br#"{"target": "a.npy"}"#).unwrap();
        assert_eq!(describe(&file), "target a.npy");
        for bad in [&b"[1]"[..], b"{}", b"{\"shape\": \"unicorn\"}", b"not json"] {
            assert!(
                field_from_json(bad).is_err(),
                "{}",
                String::from_utf8_lossy(bad)
            );
        }
    }
}
