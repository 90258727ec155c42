//! The link's configuration: one [`DirectionConfig`] per direction, read from a scenario's
//! TOML, every field optional (the default is no impairment).
//!
//! ```toml
//! [link.downlink]
//! latency_ms = 40.0
//! loss = 0.01
//! bandwidth_bytes_s = 250000.0
//! queue_limit_bytes = 500000
//! reorder = false
//! jitter = { kind = "lognormal", median_ms = 5.0, sigma = 0.5 }
//! burst = { p_good_to_bad = 0.01, p_bad_to_good = 0.25, loss_in_bad = 0.9 }
//!
//! [link.uplink]
//! latency_ms = 40.0
//! jitter = { kind = "normal", sigma_ms = 3.0 }
//! ```

use std::time::Duration;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::Direction;
use super::gilbert_elliott::BurstConfig;
use super::jitter::Jitter;

/// A link configuration that fails validation; `field` is its dotted path.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum LinkConfigError {
    /// A scalar parameter is out of its range.
    #[error("{field} must be {requirement}, not {value}")]
    Parameter {
        /// The field's dotted path, e.g. `downlink.jitter.sigma_ms`.
        field: String,
        /// What it must be.
        requirement: &'static str,
        /// What it was.
        value: f64,
    },
}

impl LinkConfigError {
    /// The same error with `section.` in front of the field.
    fn within(self, section: &str) -> Self {
        match self {
            LinkConfigError::Parameter {
                field,
                requirement,
                value,
            } => LinkConfigError::Parameter {
                field: format!("{section}.{field}"),
                requirement,
                value,
            },
        }
    }
}

/// Checks that a field is finite and not negative.
pub(super) fn non_negative(field: &str, value: f64) -> Result<(), LinkConfigError> {
    check(
        field,
        value,
        value.is_finite() && value >= 0.0,
        "zero or more and finite",
    )
}

/// Checks that a field is finite and strictly positive.
pub(super) fn positive(field: &str, value: f64) -> Result<(), LinkConfigError> {
    check(
        field,
        value,
        value.is_finite() && value > 0.0,
        "positive and finite",
    )
}

/// Checks that a field is a probability, in [0, 1].
pub(super) fn probability(field: &str, value: f64) -> Result<(), LinkConfigError> {
    check(
        field,
        value,
        (0.0..=1.0).contains(&value),
        "a probability in [0, 1]",
    )
}

fn check(
    field: &str,
    value: f64,
    ok: bool,
    requirement: &'static str,
) -> Result<(), LinkConfigError> {
    if ok {
        Ok(())
    } else {
        Err(LinkConfigError::Parameter {
            field: field.into(),
            requirement,
            value,
        })
    }
}

/// The impairments of one direction. The default impairs nothing.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DirectionConfig {
    /// Fixed delay added to every message after it is on the air, ms, ≥ 0. Default 0.
    pub latency_ms: f64,
    /// Random delay added to the fixed latency. Default none.
    pub jitter: Jitter,
    /// Probability that a message is lost, independently of every other, in [0, 1].
    /// Default 0.
    pub loss: f64,
    /// Burst losses on top of `loss`, evaluated per message. Default none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub burst: Option<BurstConfig>,
    /// Air rate, bytes/s: a message of n payload bytes occupies the channel for
    /// n / bandwidth_bytes_s after the previous one finishes. 0 (default) = unlimited, no
    /// transmit queue.
    pub bandwidth_bytes_s: f64,
    /// Most bytes waiting for or on the air (the message being sent counts in full); a
    /// message that would exceed it is dropped. 0 (default) = unlimited. Only with a
    /// bandwidth.
    pub queue_limit_bytes: u64,
    /// Whether a message may overtake an earlier one. When false (default) a message is
    /// delivered no earlier than every message submitted before it in its direction.
    pub reorder: bool,
}

impl DirectionConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), LinkConfigError> {
        non_negative("latency_ms", self.latency_ms)?;
        self.jitter.validate().map_err(|e| e.within("jitter"))?;
        probability("loss", self.loss)?;
        if let Some(burst) = &self.burst {
            burst.validate().map_err(|e| e.within("burst"))?;
        }
        non_negative("bandwidth_bytes_s", self.bandwidth_bytes_s)
    }

    /// The least time from a message's send time to its delivery: the latency and the
    /// jitter's least addition (none for a normal jitter, whose draws are cut at zero
    /// delay). The time on the air is left out, so this bound holds for any size.
    pub fn least_delay(&self) -> Duration {
        Duration::from_secs_f64(self.jitter.least_delay_ms(self.latency_ms).max(0.0) / 1e3)
    }
}

/// Both directions of the link.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LinkConfig {
    /// Messages the vehicle sends (telemetry, events, camera frames).
    pub downlink: DirectionConfig,
    /// Messages the ground station sends (commands, guidance).
    pub uplink: DirectionConfig,
}

impl LinkConfig {
    /// No impairment either way: every message is delivered at the time it was sent.
    pub fn direct() -> Self {
        Self::default()
    }

    /// The configuration of `direction`.
    pub fn direction(&self, direction: Direction) -> &DirectionConfig {
        match direction {
            Direction::Downlink => &self.downlink,
            Direction::Uplink => &self.uplink,
        }
    }

    /// Checks both directions; the error names the field, e.g. `uplink.loss`.
    pub fn validate(&self) -> Result<(), LinkConfigError> {
        self.downlink.validate().map_err(|e| e.within("downlink"))?;
        self.uplink.validate().map_err(|e| e.within("uplink"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn field_of(result: Result<(), LinkConfigError>) -> String {
        match result {
            Err(LinkConfigError::Parameter { field, .. }) => field,
            Ok(()) => "<valid>".into(),
        }
    }

    #[test]
    fn defaults_are_valid_and_direct() {
        assert_eq!(LinkConfig::direct(), LinkConfig::default());
        assert_eq!(LinkConfig::direct().validate(), Ok(()));
    }

    #[test]
    fn bad_values_name_their_field() {
        let with = |d: DirectionConfig| LinkConfig {
            uplink: d,
            ..LinkConfig::default()
        };
        let cases = [
            (
                DirectionConfig {
                    latency_ms: -1.0,
                    ..Default::default()
                },
                "uplink.latency_ms",
            ),
            (
                DirectionConfig {
                    loss: 1.5,
                    ..Default::default()
                },
                "uplink.loss",
            ),
            (
                DirectionConfig {
                    loss: f64::NAN,
                    ..Default::default()
                },
                "uplink.loss",
            ),
            (
                DirectionConfig {
                    latency_ms: f64::INFINITY,
                    ..Default::default()
                },
                "uplink.latency_ms",
            ),
            (
                DirectionConfig {
                    bandwidth_bytes_s: f64::NAN,
                    ..Default::default()
                },
                "uplink.bandwidth_bytes_s",
            ),
            (
                DirectionConfig {
                    jitter: Jitter::Normal { sigma_ms: f64::NAN },
                    ..Default::default()
                },
                "uplink.jitter.sigma_ms",
            ),
            (
                DirectionConfig {
                    jitter: Jitter::Pareto {
                        scale_ms: 1.0,
                        shape: 0.0,
                    },
                    ..Default::default()
                },
                "uplink.jitter.shape",
            ),
            (
                DirectionConfig {
                    burst: Some(BurstConfig {
                        p_bad_to_good: -0.1,
                        ..Default::default()
                    }),
                    ..Default::default()
                },
                "uplink.burst.p_bad_to_good",
            ),
        ];
        for (direction, field) in cases {
            assert_eq!(field_of(with(direction).validate()), field);
        }
        let bad = LinkConfig {
            downlink: DirectionConfig {
                loss: 1.5,
                ..Default::default()
            },
            ..LinkConfig::default()
        };
        let message = bad.validate().unwrap_err().to_string();
        assert_eq!(
            message,
            "downlink.loss must be a probability in [0, 1], not 1.5"
        );
    }

    #[test]
    fn reads_the_documented_toml() {
        let text = r#"
            [downlink]
            latency_ms = 40.0
            loss = 0.01
            bandwidth_bytes_s = 250000
            queue_limit_bytes = 500000
            jitter = { kind = "lognormal", median_ms = 5.0, sigma = 0.5 }
            burst = { p_good_to_bad = 0.01, p_bad_to_good = 0.25, loss_in_bad = 0.9 }

            [uplink]
            latency_ms = 40.0
            reorder = true
            jitter = { kind = "normal", sigma_ms = 3.0 }
        "#;
        let c: LinkConfig = toml::from_str(text).unwrap();
        assert_eq!(c.validate(), Ok(()));
        assert_eq!(c.downlink.bandwidth_bytes_s, 250_000.0);
        assert_eq!(
            c.downlink.jitter,
            Jitter::LogNormal {
                median_ms: 5.0,
                sigma: 0.5
            }
        );
        let burst = c.downlink.burst.unwrap();
        assert_eq!((burst.loss_in_bad, burst.loss_in_good), (0.9, 0.0));
        assert_eq!(c.uplink.jitter, Jitter::Normal { sigma_ms: 3.0 });
        assert!(c.uplink.reorder && !c.downlink.reorder);
        assert_eq!(c.uplink.burst, None);
        let back: LinkConfig = toml::from_str(&toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn unknown_fields_and_kinds_are_rejected() {
        for text in [
            "[downlink]\nlatency = 4.0",
            "[sidelink]\nlatency_ms = 4.0",
            "[uplink]\njitter = { kind = \"normal\", sigma = 3.0 }",
            "[uplink]\njitter = { kind = \"gamma\", sigma_ms = 3.0 }",
            "[uplink]\nburst = { p_good_to_bad = 0.1, p_bad_to_bad = 0.5 }",
        ] {
            assert!(toml::from_str::<LinkConfig>(text).is_err(), "{text}");
        }
        let c: LinkConfig = toml::from_str("[uplink]\njitter = { kind = \"none\" }").unwrap();
        assert_eq!(c, LinkConfig::direct());
    }
}
