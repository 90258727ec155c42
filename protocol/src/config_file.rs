//! Reading a TOML configuration file, the same way for every binary: an unreadable file, a
//! field that does not parse (toml names the key and its line) and a value out of its range
//! (the validator names the field) are errors that also name the file.

use std::path::Path;

use serde::de::DeserializeOwned;
use thiserror::Error;

/// A configuration file that cannot be used.
#[derive(Debug, Error)]
pub enum ConfigFileError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse into the expected fields.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// toml's description, which names the key and its line.
        message: String,
    },
    /// A value is out of its range.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// Which field and why.
        message: String,
    },
}

impl ConfigFileError {
    /// A field of the file `path` that cannot be used, and why.
    pub fn invalid(path: &str, message: impl Into<String>) -> Self {
        Self::Invalid {
            path: path.to_owned(),
            message: message.into(),
        }
    }
}

/// Reads `path` as text; the error names the file.
pub fn read(path: &Path) -> Result<String, ConfigFileError> {
    std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.display().to_string(),
        source,
    })
}

/// Reads `path` as a `T` and checks it with `validate`.
pub fn load<T: DeserializeOwned>(
    path: &Path,
    validate: impl FnOnce(&T) -> Result<(), String>,
) -> Result<T, ConfigFileError> {
    let name = path.display().to_string();
    let text = read(path)?;
    let value: T = toml::from_str(&text).map_err(|e| ConfigFileError::Parse {
        path: name.clone(),
        message: e.to_string(),
    })?;
    validate(&value).map_err(|message| ConfigFileError::Invalid {
        path: name,
        message,
    })?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    struct Sample {
        rate_hz: f64,
    }

    #[test]
    fn every_failure_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        let positive = |s: &Sample| {
            if s.rate_hz > 0.0 {
                Ok(())
            } else {
                Err(format!("rate_hz must be positive, not {}", s.rate_hz))
            }
        };
        std::fs::write(&path, "rate_hz = 5.0").unwrap();
        assert_eq!(load(&path, positive).unwrap().rate_hz, 5.0);
        std::fs::write(&path, "rate_hz = -1.0").unwrap();
        let err = load(&path, positive).unwrap_err().to_string();
        assert!(
            err.contains("c.toml") && err.contains("rate_hz must be positive"),
            "{err}"
        );
        std::fs::write(&path, "rate = 1.0").unwrap();
        let err = load(&path, positive).unwrap_err().to_string();
        assert!(err.contains("c.toml") && err.contains("rate"), "{err}");
        let err = load(&dir.path().join("none.toml"), positive).unwrap_err();
        assert!(matches!(err, ConfigFileError::Read { .. }));
    }
}
