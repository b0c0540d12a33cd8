//! Typed scene errors: each names the key, the value and what is allowed.

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {reason}")]
    Read { path: String, reason: String },
    #[error("cannot read grains CSV {path}: {reason}")]
    ReadCsv { path: String, reason: String },
    #[error("scene file is not valid: {0}")]
    Parse(String),
    #[error("scene key `{key}` = {value}: {allowed}")]
    Invalid { key: String, value: String, allowed: String },
    #[error("scene key `{key}` is required: {allowed}")]
    Missing { key: String, allowed: String },
    #[error("`--set {arg}`: {allowed}")]
    BadOverride { arg: String, allowed: String },
    #[error("grains CSV {path}, line {line}: {reason}")]
    Csv { path: String, line: usize, reason: String },
    #[error("scene key `{key}` = {value}: {reason}")]
    Init { key: String, value: String, reason: String },
}

impl SceneError {
    pub fn invalid(key: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        SceneError::Invalid { key: key.into(), value: value.to_string(), allowed: allowed.into() }
    }
    pub fn missing(key: &str, allowed: impl Into<String>) -> Self {
        SceneError::Missing { key: key.into(), allowed: allowed.into() }
    }
}
