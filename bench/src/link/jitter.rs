//! The random part of a message's delay: a distribution added to the fixed latency.
//!
//! With `latency_ms = L` the delay of a message, in ms, is
//! - `none`: `L`;
//! - `normal { sigma_ms = σ }`: `L + σ·z`, z standard normal, truncated to ≥ 0 by drawing
//!   again (so when `L ≥ 3σ` it is effectively normal with mean `L` and deviation `σ`);
//! - `lognormal { median_ms = m, sigma = s }`: `L + m·exp(s·z)`: a lognormal tail of median
//!   `m` and log-deviation `s` (mean `m·exp(s²/2)`, deviation
//!   `m·exp(s²/2)·√(exp(s²) − 1)`), so `L` is the smallest delay;
//! - `pareto { scale_ms = λ, shape = α }`: `L + λ·(u^(−1/α) − 1)`, u uniform in (0, 1]: a
//!   Pareto of type II (Lomax) starting at 0, `P(extra > x) = (1 + x/λ)^(−α)`, median
//!   `λ·(2^(1/α) − 1)`, mean `λ/(α − 1)` if α > 1 (infinite otherwise), variance finite only
//!   for α > 2.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::config::{LinkConfigError, non_negative, positive};

/// The distribution of the delay added to the fixed latency; see the module for each shape.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum Jitter {
    /// No random delay.
    #[default]
    None,
    /// Normal around the latency, truncated so the delay is ≥ 0.
    Normal {
        /// Standard deviation before truncation, ms, ≥ 0.
        sigma_ms: f64,
    },
    /// Lognormal, added to the latency.
    LogNormal {
        /// Median of the added delay, ms, ≥ 0.
        median_ms: f64,
        /// Standard deviation of its logarithm, dimensionless, ≥ 0.
        sigma: f64,
    },
    /// Pareto type II (Lomax), added to the latency.
    Pareto {
        /// Scale λ, ms, ≥ 0.
        scale_ms: f64,
        /// Shape α (tail index), > 0.
        shape: f64,
    },
}

impl Jitter {
    /// Checks the parameters; the error names the field.
    pub fn validate(&self) -> Result<(), LinkConfigError> {
        match *self {
            Jitter::None => Ok(()),
            Jitter::Normal { sigma_ms } => non_negative("sigma_ms", sigma_ms),
            Jitter::LogNormal { median_ms, sigma } => {
                non_negative("median_ms", median_ms)?;
                non_negative("sigma", sigma)
            }
            Jitter::Pareto { scale_ms, shape } => {
                non_negative("scale_ms", scale_ms)?;
                positive("shape", shape)
            }
        }
    }

    /// One delay, ms, ≥ 0: `latency_ms` (≥ 0, validated) plus a draw from `rng`.
    /// The least delay a draw of this jitter gives over `latency_ms`.
    pub fn least_delay_ms(&self, latency_ms: f64) -> f64 {
        match *self {
            Jitter::Normal { sigma_ms } if sigma_ms > 0.0 => 0.0,
            _ => latency_ms,
        }
    }

    pub(super) fn delay_ms(&self, latency_ms: f64, rng: &mut ChaCha8Rng) -> f64 {
        match *self {
            Jitter::None => latency_ms,
            Jitter::Normal { sigma_ms } => loop {
                // With latency_ms ≥ 0 at least half the draws are kept.
                let z: f64 = rng.sample(StandardNormal);
                let delay_ms = latency_ms + sigma_ms * z;
                if delay_ms >= 0.0 {
                    break delay_ms;
                }
            },
            Jitter::LogNormal { median_ms, sigma } => {
                let z: f64 = rng.sample(StandardNormal);
                latency_ms + median_ms * (sigma * z).exp()
            }
            Jitter::Pareto { scale_ms, shape } => {
                // 1 − [0, 1) is (0, 1]: the power stays finite.
                let u = 1.0 - rng.random::<f64>();
                latency_ms + scale_ms * (u.powf(-1.0 / shape) - 1.0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn delays_are_never_negative() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let shapes = [
            Jitter::None,
            Jitter::Normal { sigma_ms: 10.0 },
            Jitter::LogNormal {
                median_ms: 1.0,
                sigma: 2.0,
            },
            Jitter::Pareto {
                scale_ms: 1.0,
                shape: 0.5,
            },
        ];
        for jitter in shapes {
            for _ in 0..10_000 {
                let d = jitter.delay_ms(0.0, &mut rng);
                assert!(d >= 0.0 && !d.is_nan(), "{jitter:?}: {d}");
            }
        }
    }

    #[test]
    fn zero_spread_is_the_latency() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        assert_eq!(
            Jitter::Normal { sigma_ms: 0.0 }.delay_ms(7.5, &mut rng),
            7.5
        );
        let lognormal = Jitter::LogNormal {
            median_ms: 2.0,
            sigma: 0.0,
        };
        assert_eq!(lognormal.delay_ms(7.5, &mut rng), 9.5);
    }
}
