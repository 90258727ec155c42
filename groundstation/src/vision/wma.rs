//! The weighted moving average of eq. 21–22, the reference the avoidance alarms compare
//! the forward camera's flow with.
//!
//! Eq. 21 as printed is
//!
//!   WMA_k = (m V_{k−m+1} + … + V_k) / (m (m+1) / 2):
//!
//! over the last m samples, the weight m goes to the OLDEST sample V_{k−m+1} and 1 to the
//! newest V_k, the reverse of the usual weighted moving average (newest weighted m). That
//! is the default, [`WmaWeighting::OldestHeaviest`], a reference that lags more; the usual
//! one is [`WmaWeighting::NewestHeaviest`]. Before m samples have come (k < m), the n
//! samples there are get the weights n … 1 over n (n+1) / 2.
//!
//! Each sample costs O(1): a running plain sum S and weighted sum W over a ring of the
//! last m values. Oldest heaviest: a new sample v has weight 1 and every older one gains
//! 1, so W ← W + S + v (less m o + o for the sample o that falls out); newest heaviest:
//! v has weight n and every older one loses 1, so W ← W − S + m v once full.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::{ConfigError, SampleError, at_least};

const SECTION: &str = "vision.wma";

/// Which end of the window eq. 21's weight m goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WmaWeighting {
    /// Eq. 21 as printed: the oldest sample weighted m, the newest 1.
    #[default]
    OldestHeaviest,
    /// The usual WMA: the newest sample weighted m, the oldest 1.
    NewestHeaviest,
}

/// The `[vision.wma]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WmaConfig {
    /// m, the samples averaged.
    pub window_samples: usize,
    /// Which end gets the weight m.
    pub weighting: WmaWeighting,
}

impl Default for WmaConfig {
    fn default() -> Self {
        Self {
            window_samples: 30,
            weighting: WmaWeighting::default(),
        }
    }
}

impl WmaConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        at_least(SECTION, "window_samples", self.window_samples, 1)
    }
}

/// Eq. 21 (or 22) over a stream of samples.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightedMovingAverage {
    config: WmaConfig,
    window: VecDeque<f64>,
    sum: f64,
    weighted_sum: f64,
}

impl WeightedMovingAverage {
    /// An empty average.
    pub fn new(config: WmaConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            window: VecDeque::with_capacity(config.window_samples),
            sum: 0.0,
            weighted_sum: 0.0,
        })
    }

    /// Adds `value` and gives the new average; a non-finite value is refused.
    pub fn push(&mut self, value: f64) -> Result<f64, SampleError> {
        if !value.is_finite() {
            return Err(SampleError::NonFinite);
        }
        let m = self.config.window_samples;
        let dropped = if self.window.len() == m {
            self.window.pop_front()
        } else {
            None
        };
        let n = self.window.len() + 1;
        match (self.config.weighting, dropped) {
            (WmaWeighting::OldestHeaviest, None) => self.weighted_sum += self.sum + value,
            (WmaWeighting::OldestHeaviest, Some(o)) => {
                self.weighted_sum += self.sum - (m as f64 + 1.0) * o + value;
            }
            (WmaWeighting::NewestHeaviest, None) => self.weighted_sum += n as f64 * value,
            (WmaWeighting::NewestHeaviest, Some(_)) => {
                self.weighted_sum += m as f64 * value - self.sum;
            }
        }
        self.sum += value - dropped.unwrap_or(0.0);
        self.window.push_back(value);
        Ok(self.weighted_sum / weight_total(n))
    }

    /// The average, or `None` before the first sample.
    pub fn value(&self) -> Option<f64> {
        let n = self.window.len();
        (n > 0).then(|| self.weighted_sum / weight_total(n))
    }

    /// Forgets every sample.
    pub fn reset(&mut self) {
        self.window.clear();
        self.sum = 0.0;
        self.weighted_sum = 0.0;
    }
}

/// n (n+1) / 2, the denominator of eq. 21.
fn weight_total(n: usize) -> f64 {
    (n * (n + 1)) as f64 / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::Noise;

    /// Eq. 21 written out over `history` (oldest first).
    fn brute_force(history: &[f64], m: usize, weighting: WmaWeighting) -> f64 {
        let window = &history[history.len().saturating_sub(m)..];
        let n = window.len();
        let (mut num, mut den) = (0.0, 0.0);
        for (j, v) in window.iter().enumerate() {
            let weight = match weighting {
                WmaWeighting::OldestHeaviest => (n - j) as f64,
                WmaWeighting::NewestHeaviest => (j + 1) as f64,
            };
            num += weight * v;
            den += weight;
        }
        assert_eq!(den, weight_total(n));
        num / den
    }

    #[test]
    fn matches_the_formula_by_brute_force() {
        for weighting in [WmaWeighting::OldestHeaviest, WmaWeighting::NewestHeaviest] {
            for m in [1, 2, 3, 7, 30] {
                let config = WmaConfig {
                    window_samples: m,
                    weighting,
                };
                let mut wma = WeightedMovingAverage::new(config).unwrap();
                let mut noise = Noise::new(m as u64);
                let mut history = Vec::new();
                for k in 0..500 {
                    let v = 10.0 * (k as f64 / 40.0).sin() + noise.gauss(2.0);
                    history.push(v);
                    let got = wma.push(v).unwrap();
                    let want = brute_force(&history, m, weighting);
                    assert!((got - want).abs() < 1e-9, "{weighting:?} m={m} k={k}");
                    assert_eq!(wma.value(), Some(got));
                }
            }
        }
    }

    #[test]
    fn eq_21_weights_the_oldest_sample_m() {
        let mut wma = WeightedMovingAverage::new(WmaConfig {
            window_samples: 3,
            weighting: WmaWeighting::OldestHeaviest,
        })
        .unwrap();
        for v in [100.0, 1.0, 2.0] {
            wma.push(v).unwrap();
        }
        // (3·1 + 2·2 + 1·4) / 6 once 100 has left the window.
        assert_eq!(wma.push(4.0).unwrap(), 11.0 / 6.0);
        let mut usual = WeightedMovingAverage::new(WmaConfig {
            window_samples: 3,
            weighting: WmaWeighting::NewestHeaviest,
        })
        .unwrap();
        for v in [100.0, 1.0, 2.0] {
            usual.push(v).unwrap();
        }
        assert_eq!(usual.push(4.0).unwrap(), 17.0 / 6.0);
    }

    #[test]
    fn refuses_nan_and_resets() {
        let mut wma = WeightedMovingAverage::new(WmaConfig::default()).unwrap();
        assert_eq!(wma.value(), None);
        wma.push(3.0).unwrap();
        assert_eq!(wma.push(f64::NAN), Err(SampleError::NonFinite));
        assert_eq!(wma.value(), Some(3.0));
        wma.reset();
        assert_eq!(wma.value(), None);
        assert!(
            WeightedMovingAverage::new(WmaConfig {
                window_samples: 0,
                ..WmaConfig::default()
            })
            .is_err()
        );
    }
}
