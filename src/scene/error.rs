//! Typed scene errors: each names the key, the value and what is allowed.

/// Why a scene (or a file it names) is refused: bad input, exit status 2 of the program.
/// Every variant names what was read (the key, the path, the `--set` argument) and what is
/// allowed or went wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// The scene file cannot be read.
    #[error("cannot read scene file {path}: {reason}")]
    Read {
        /// The path as given.
        path: String,
        /// The I/O error.
        reason: String,
    },
    /// The grains CSV of `init = "csv"` cannot be read.
    #[error("cannot read grains CSV {path}: {reason}")]
    ReadCsv {
        /// The path, resolved against the scene's directory.
        path: String,
        /// The I/O error.
        reason: String,
    },
    /// Not TOML, an unknown key, a value of the wrong type or a word outside a key's set (the
    /// parser's message, naming the key and the words allowed).
    #[error("scene file is not valid: {0}")]
    Parse(String),
    /// A key's value is not allowed.
    #[error("scene key `{key}` = {value}: {allowed}")]
    Invalid {
        /// The dotted key, e.g. `gas.injection[0].rate`.
        key: String,
        /// The value as read.
        value: String,
        /// What is allowed (and, where one exists, a safe value).
        allowed: String,
    },
    /// A key the scene needs is absent.
    #[error("scene key `{key}` is required: {allowed}")]
    Missing {
        /// The dotted key.
        key: String,
        /// What it must hold.
        allowed: String,
    },
    /// A `--set key=value` argument that cannot be applied.
    #[error("`--set {arg}`: {allowed}")]
    BadOverride {
        /// The argument as given.
        arg: String,
        /// The form expected.
        allowed: String,
    },
    /// A line of a grains CSV is refused (a column, a number, an overlap, outside the box).
    #[error("grains CSV {path}, line {line}: {reason}")]
    Csv {
        /// The CSV's path.
        path: String,
        /// The line number, from 1.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// Making the initial state failed (the packing, the settling) for the value of a key.
    #[error("scene key `{key}` = {value}: {reason}")]
    Init {
        /// The key whose value the failure follows from.
        key: String,
        /// Its value.
        value: String,
        /// What failed, with the numbers reached.
        reason: String,
    },
}

impl SceneError {
    /// A [`SceneError::Invalid`] for `key` = `value`.
    pub fn invalid(key: &str, value: impl std::fmt::Display, allowed: impl Into<String>) -> Self {
        SceneError::Invalid { key: key.into(), value: value.to_string(), allowed: allowed.into() }
    }
    /// A backend `name` (the value of `key`) needs the cargo feature `feature`: refused, naming
    /// it and what is `compiled` in, when it is not among them.
    pub(crate) fn require_compiled(key: &str, name: &str, feature: &str, compiled: &[&str]) -> Result<(), Self> {
        if !compiled.contains(&name) {
            return Err(SceneError::invalid(
                key,
                format!("\"{name}\""),
                format!("this binary was built without the `{feature}` feature; compiled in: {}", compiled.join(", ")),
            ));
        }
        Ok(())
    }

    /// A [`SceneError::Missing`] for `key`.
    pub fn missing(key: &str, allowed: impl Into<String>) -> Self {
        SceneError::Missing { key: key.into(), allowed: allowed.into() }
    }
}
