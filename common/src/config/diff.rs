//! The first setting in which two show configs differ, for a refused handshake's message.

use super::ShowConfig;

/// The dotted key of the first value in which `a` (this process's config) and `b` (the
/// navigator's) differ, with both values; `unknown` when none differs.
pub fn first_difference(a: &ShowConfig, b: &ShowConfig) -> String {
    let (ja, jb) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    fn walk(prefix: &str, a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
        match (a, b) {
            (serde_json::Value::Object(ma), serde_json::Value::Object(mb)) => {
                for (k, va) in ma {
                    let path = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    let vb = mb.get(k).unwrap_or(&serde_json::Value::Null);
                    if let Some(d) = walk(&path, va, vb) {
                        return Some(d);
                    }
                }
                None
            }
            _ if a != b => Some(format!("{prefix}: navigator {b}, here {a}")),
            _ => None,
        }
    }
    walk("", &ja, &jb).unwrap_or_else(|| "unknown".into())
}
