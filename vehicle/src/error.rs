//! The error a configuration section gives when a value is not physical, naming the field.

use thiserror::Error;

/// A gain or bound that the laws cannot work with.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// A value that must be greater than zero (and finite) is not.
    #[error("{section}.{field} must be a positive number, not {value}")]
    NotPositive {
        /// The TOML section, e.g. `attitude`.
        section: &'static str,
        /// The field, e.g. `roll.angle_gain_nm_per_rad`.
        field: String,
        /// What it was set to.
        value: f64,
    },
    /// A value outside the range the law assumes.
    #[error("{section}.{field} must be between {min} and {max}, not {value}")]
    OutOfRange {
        /// The TOML section.
        section: &'static str,
        /// The field.
        field: String,
        /// What it was set to.
        value: f64,
        /// The smallest accepted value.
        min: f64,
        /// The largest accepted value.
        max: f64,
    },
}

/// Checks that `value` is finite and greater than zero.
pub(crate) fn positive(section: &'static str, field: &str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::NotPositive {
            section,
            field: field.to_owned(),
            value,
        })
    }
}

/// Checks that `value` lies in `min..=max`.
pub(crate) fn within(
    section: &'static str,
    field: &str,
    value: f64,
    min: f64,
    max: f64,
) -> Result<(), ConfigError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            section,
            field: field.to_owned(),
            value,
            min,
            max,
        })
    }
}
