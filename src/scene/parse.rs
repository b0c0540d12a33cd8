//! Scene text → [`SceneSpec`]: TOML parsed into a table, `--set key=value` overrides applied
//! to the table (dotted keys, arrays of tables by index), then deserialized (every table
//! rejects unknown keys).

use super::{SceneError, SceneSpec};

/// Parse scene text with overrides `key=value` (dotted keys, TOML values; bare words are
/// strings).
pub fn parse(text: &str, overrides: &[String]) -> Result<SceneSpec, SceneError> {
    let mut table: toml::Table = text.parse().map_err(|e: toml::de::Error| SceneError::Parse(e.to_string()))?;
    for arg in overrides {
        apply_override(&mut table, arg)?;
    }
    let spec: SceneSpec =
        toml::Value::Table(table).try_into().map_err(|e: toml::de::Error| SceneError::Parse(e.to_string()))?;
    Ok(spec)
}

/// Read a scene file and parse it.
pub fn load(path: &str, overrides: &[String]) -> Result<SceneSpec, SceneError> {
    let text =
        std::fs::read_to_string(path).map_err(|e| SceneError::Read { path: path.into(), reason: e.to_string() })?;
    parse(&text, overrides)
}

fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), SceneError> {
    let (key, value) = arg.split_once('=').ok_or_else(|| SceneError::BadOverride {
        arg: arg.into(),
        allowed: "expected key=value, e.g. --set collisions.restitution=0.5".into(),
    })?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(|p| p.is_empty()) {
        return Err(SceneError::BadOverride {
            arg: arg.into(),
            allowed: "the key must be a dotted path such as run.duration".into(),
        });
    }
    let value = value.trim();
    let parsed: toml::Value = format!("v = {value}")
        .parse::<toml::Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(value.to_string()));
    let parts: Vec<&str> = key.split('.').collect();
    let bad = |allowed: String| SceneError::BadOverride { arg: arg.into(), allowed };
    // walk tables by name and arrays of tables (`[[gas.injection]]`) by index
    let mut cur = table;
    let mut i = 0;
    while i + 1 < parts.len() {
        let p = parts[i];
        let entry = cur.entry(p.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let entry = match entry {
            toml::Value::Array(a) => {
                let n = a.len();
                let idx = parts[i + 1];
                let k: usize = idx.parse().map_err(|_| {
                    bad(format!("`{p}` is a list of {n}: address an entry by its index, e.g. {p}.0.rate"))
                })?;
                i += 1;
                if i + 1 == parts.len() {
                    return Err(bad(format!("`{p}.{k}` is a whole entry: name a key in it, e.g. {p}.{k}.rate")));
                }
                a.get_mut(k).ok_or_else(|| {
                    bad(format!("`{p}` has {n} entries (indices 0 to {}); {k} is not one", n.saturating_sub(1)))
                })?
            }
            e => e,
        };
        cur = entry.as_table_mut().ok_or_else(|| bad(format!("`{}` is a value, not a table", parts[i])))?;
        i += 1;
    }
    cur.insert(parts[parts.len() - 1].to_string(), parsed);
    Ok(())
}
