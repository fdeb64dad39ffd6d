//! `--set KEY=VALUE`: any config key from the command line, by its dotted TOML path
//! (`orca.radius=0.05`, `transition.enabled=true`, `field.source=category`). The typed flags
//! (`--drones`, `--category` …) are shortcuts for the most used keys; this reaches the rest.
//!
//! VALUE is read as a TOML value (`0.05`, `true`, `"text"`, `[1, 2]`), and as a string when it
//! is not one (`field.category=airplane`). Overrides apply in order to the config's TOML
//! table, which is then read back with the same checks as a file: an unknown key or a value of
//! the wrong type is an error naming the key. Setting `field.source` starts that section
//! afresh, so the keys that follow it are the new source's.

use crate::error::{Error, Result};

use super::ShowConfig;

/// One `KEY=VALUE` of `--set`.
#[derive(Debug, Clone, PartialEq)]
pub struct Override {
    /// The dotted key (`orca.radius`).
    pub key: String,
    /// The value, as written.
    pub value: String,
}

impl std::str::FromStr for Override {
    type Err = String;

    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (key, value) = s
            .split_once('=')
            .ok_or_else(|| format!("{s:?} is not KEY=VALUE (e.g. orca.radius=0.05)"))?;
        let key = key.trim();
        let ok = !key.is_empty()
            && key.split('.').all(|part| {
                !part.is_empty()
                    && part
                        .chars()
                        .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            });
        if !ok {
            return Err(format!(
                "{key:?} is not a config key (dotted names such as orca.radius)"
            ));
        }
        Ok(Self {
            key: key.to_string(),
            value: value.trim().to_string(),
        })
    }
}

fn parse_value(text: &str) -> toml::Value {
    match toml::from_str::<toml::Table>(&format!("v = {text}")) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.into())),
        Err(_) => toml::Value::String(text.into()),
    }
}

fn failed(key: &str, message: impl Into<String>) -> Error {
    Error::Override {
        key: key.to_string(),
        message: message.into(),
    }
}

/// `config` with `overrides` applied in order (not validated: call
/// [`ShowConfig::validate`]).
pub fn apply(config: &ShowConfig, overrides: &[Override]) -> Result<ShowConfig> {
    if overrides.is_empty() {
        return Ok(config.clone());
    }
    let mut table = toml::Table::try_from(config).expect("every ShowConfig serialises to TOML");
    for o in overrides {
        let parts: Vec<&str> = o.key.split('.').collect();
        let (leaf, sections) = parts.split_last().expect("a key has one part at least");
        if o.key == "field.source" {
            table.insert("field".into(), toml::Value::Table(toml::Table::new()));
        }
        let mut at = &mut table;
        for (depth, section) in sections.iter().enumerate() {
            let entry = at
                .entry(section.to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            at = entry.as_table_mut().ok_or_else(|| {
                failed(
                    &o.key,
                    format!("{} is a value, not a section", parts[..=depth].join(".")),
                )
            })?;
        }
        at.insert(leaf.to_string(), parse_value(&o.value));
    }
    let key_list = overrides
        .iter()
        .map(|o| o.key.as_str())
        .collect::<Vec<_>>()
        .join(", ");
    table
        .try_into::<ShowConfig>()
        .map_err(|e| failed(&key_list, e.message().to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{FieldSource, Objective};

    fn set(list: &[&str]) -> Result<ShowConfig> {
        let o: Vec<Override> = list.iter().map(|s| s.parse().unwrap()).collect();
        apply(&ShowConfig::default(), &o)
    }

    #[test]
    fn any_key_can_be_set_by_its_dotted_path() {
        let c = set(&["orca.radius=0.05", "drones=64", "transition.enabled=true"]).unwrap();
        assert_eq!((c.orca.radius, c.drones), (0.05, 64));
        assert!(c.transition.enabled);
        let c = set(&["field.source=category", "field.category=chair,guitar"]).unwrap();
        match &c.field {
            FieldSource::Category(f) => {
                assert_eq!(f.categories(), ["chair", "guitar"]);
                assert_eq!(f.objective, Objective::Cfm);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unknown_keys_and_wrong_types_are_errors_naming_the_key() {
        let e = set(&["orca.radiuss=0.05"]).unwrap_err().to_string();
        assert!(
            e.contains("orca.radiuss") && e.contains("unknown field"),
            "{e}"
        );
        let e = set(&["orca.radius=big"]).unwrap_err().to_string();
        assert!(e.starts_with("--set orca.radius"), "{e}");
        let e = set(&["drones.x=1"]).unwrap_err().to_string();
        assert!(e.contains("drones is a value"), "{e}");
        assert!("radius".parse::<Override>().is_err());
        assert!("a..b=1".parse::<Override>().is_err());
    }
}
