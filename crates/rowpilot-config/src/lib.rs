//! # rowpilot-config: typed TOML
//!
//! Every configuration is a Rust struct with `#[serde(deny_unknown_fields)]` and documented defaults; this crate
//! parses it and turns every failure into a [`ConfigError`] that names the file, the line and column, the key path
//! (`vision.hough.threshold`) and what was expected, so a typo in a field never silently becomes a default.
//!
//! ```
//! #[derive(serde::Deserialize, Debug)]
//! #[serde(deny_unknown_fields)]
//! struct Gains { k1: f64 }
//! let err = rowpilot_config::from_str::<Gains>("k1 = \"fast\"", "gains.toml").unwrap_err();
//! let text = err.to_string();
//! assert!(text.starts_with("gains.toml:1:") && text.contains("`k1`"), "{text}");
//! ```

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A configuration that could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read configuration: {source}")]
    Io {
        /// The file.
        file: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML or does not match the expected structure.
    #[error("{file}:{line}:{column}: key `{key}`: {message}")]
    Invalid {
        /// The file (or the name given to an in-memory text).
        file: PathBuf,
        /// 1-based line of the offending text (0 when unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// Dotted key path, `.` for the top level.
        key: String,
        /// What was wrong and what was expected.
        message: String,
    },
    /// The values parse but are not acceptable (a check in [`Validate`]).
    #[error("{file}: key `{key}`: {message}")]
    Rejected {
        /// The file.
        file: PathBuf,
        /// Dotted key path.
        key: String,
        /// Why the value is not acceptable.
        message: String,
    },
}

impl ConfigError {
    /// The key path the error is about.
    pub fn key(&self) -> Option<&str> {
        match self {
            ConfigError::Io { .. } => None,
            ConfigError::Invalid { key, .. } | ConfigError::Rejected { key, .. } => Some(key),
        }
    }
}

/// Semantic checks after parsing (ranges, consistency). Return the key and the reason.
pub trait Validate {
    /// `Err((key, reason))` when a value is not acceptable.
    fn validate(&self) -> Result<(), (String, String)> {
        Ok(())
    }
}

/// Parses `text` (named `origin` in errors) into `T`.
pub fn from_str<T: DeserializeOwned>(
    text: &str,
    origin: impl AsRef<Path>,
) -> Result<T, ConfigError> {
    let file = origin.as_ref().to_path_buf();
    let de = match toml::Deserializer::parse(text) {
        Ok(de) => de,
        Err(e) => return Err(invalid(&file, text, ".".into(), &e)),
    };
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        invalid(&file, text, key, e.inner())
    })
}

/// Parses `text` into `T` and runs its [`Validate`] checks.
pub fn from_str_validated<T: DeserializeOwned + Validate>(
    text: &str,
    origin: impl AsRef<Path>,
) -> Result<T, ConfigError> {
    let v: T = from_str(text, origin.as_ref())?;
    v.validate()
        .map_err(|(key, message)| ConfigError::Rejected {
            file: origin.as_ref().to_path_buf(),
            key,
            message,
        })?;
    Ok(v)
}

/// Reads and parses the file at `path`.
pub fn load<T: DeserializeOwned>(path: impl AsRef<Path>) -> Result<T, ConfigError> {
    let path = path.as_ref();
    from_str(&read(path)?, path)
}

/// Reads, parses and validates the file at `path`.
pub fn load_validated<T: DeserializeOwned + Validate>(
    path: impl AsRef<Path>,
) -> Result<T, ConfigError> {
    let path = path.as_ref();
    from_str_validated(&read(path)?, path)
}

/// Reads the text of the configuration file at `path` (an error names the file).
pub fn read(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        file: path.to_path_buf(),
        source,
    })
}

fn invalid(file: &Path, text: &str, key: String, e: &toml::de::Error) -> ConfigError {
    let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((0, 0));
    // toml's message may span lines with a snippet; the first line is the reason.
    let message = e
        .message()
        .lines()
        .next()
        .unwrap_or("invalid")
        .trim()
        .to_string();
    ConfigError::Invalid {
        file: file.to_path_buf(),
        line,
        column,
        key,
        message,
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..text.floor_char_boundary(offset)];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        #[serde(default = "default_k3")]
        k3: f64,
        name: String,
    }
    fn default_k3() -> f64 {
        5.0
    }

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        speed_mps: f64,
        controller: Inner,
    }

    impl Validate for Outer {
        fn validate(&self) -> Result<(), (String, String)> {
            if self.speed_mps <= 0.0 {
                return Err(("speed_mps".into(), "must be positive".into()));
            }
            Ok(())
        }
    }

    #[test]
    fn good_file_parses_with_defaults() {
        let v: Outer =
            from_str("speed_mps = 0.5\n[controller]\nname = \"tanh\"\n", "a.toml").unwrap();
        assert_eq!(v.controller.k3, 5.0);
    }

    #[test]
    fn wrong_type_names_file_line_and_key() {
        let text = "speed_mps = 0.5\n\n[controller]\nname = \"tanh\"\nk3 = \"five\"\n";
        let e = from_str::<Outer>(text, "robot.toml").unwrap_err();
        match &e {
            ConfigError::Invalid {
                file, line, key, ..
            } => {
                assert_eq!(file, Path::new("robot.toml"));
                assert_eq!(*line, 5);
                assert_eq!(key, "controller.k3");
            }
            other => panic!("{other:?}"),
        }
        let s = e.to_string();
        assert!(s.starts_with("robot.toml:5:"), "{s}");
    }

    #[test]
    fn unknown_key_is_rejected_and_named() {
        let text = "speed_mps = 0.5\n[controller]\nname = \"x\"\nk4 = 1.0\n";
        let e = from_str::<Outer>(text, "robot.toml").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("k4"), "{s}");
        assert!(s.contains("robot.toml:4:"), "{s}");
        assert_eq!(e.key(), Some("controller.k4"));
    }

    #[test]
    fn missing_key_and_syntax_error() {
        let e = from_str::<Outer>("[controller]\nname = \"x\"\n", "m.toml").unwrap_err();
        assert!(e.to_string().contains("speed_mps"), "{e}");
        let e = from_str::<Outer>("speed_mps = = 1\n", "s.toml").unwrap_err();
        assert!(e.to_string().starts_with("s.toml:1:"), "{e}");
    }

    #[test]
    fn validation_and_io_errors_name_the_file() {
        let e =
            from_str_validated::<Outer>("speed_mps = -1\n[controller]\nname = \"x\"\n", "v.toml")
                .unwrap_err();
        assert_eq!(e.to_string(), "v.toml: key `speed_mps`: must be positive");
        let e = load::<Outer>("/nonexistent/dir/x.toml").unwrap_err();
        assert!(e.to_string().contains("/nonexistent/dir/x.toml"));
    }
}
