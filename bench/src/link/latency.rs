//! Applied latencies (delivery time − send time) summarised in bounded memory: exact count,
//! mean, deviation, min and max, and quantiles from a log-linear histogram.
//!
//! Latencies are whole µs. Below 256 µs each value has its own bucket; above, every power of
//! two is split into 256 buckets, so a bucket is at most 1/256 of its value wide and a
//! quantile, reported as its bucket's midpoint, is within 0.2 % of the exact one. There are
//! at most 57 × 256 buckets, stored sparsely.

use std::collections::BTreeMap;

use serde::Serialize;

/// log2 of the number of buckets per power of two.
const SUB_BITS: u32 = 8;
const SUB_BUCKETS: u64 = 1 << SUB_BITS;

/// A summary of applied latencies, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, schemars::JsonSchema)]
pub struct LatencySummary {
    /// Messages counted.
    pub count: u64,
    /// Mean, ms.
    pub mean_ms: f64,
    /// Sample standard deviation, ms (0 for a single message).
    pub std_ms: f64,
    /// Smallest, ms.
    pub min_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
    /// Median, ms, within 0.2 %.
    pub p50_ms: f64,
    /// 99th percentile, ms, within 0.2 %.
    pub p99_ms: f64,
}

/// The accumulator behind a [`LatencySummary`].
#[derive(Debug, Clone, PartialEq, Default)]
pub(super) struct LatencyHistogram {
    count: u64,
    mean_us: f64,
    /// Sum of squared deviations from the mean (Welford), µs².
    m2_us2: f64,
    min_us: u64,
    max_us: u64,
    buckets: BTreeMap<u32, u64>,
}

impl LatencyHistogram {
    /// Counts one latency, µs.
    pub(super) fn record(&mut self, latency_us: u64) {
        if self.count == 0 {
            self.min_us = latency_us;
            self.max_us = latency_us;
        }
        self.count += 1;
        self.min_us = self.min_us.min(latency_us);
        self.max_us = self.max_us.max(latency_us);
        let x = latency_us as f64;
        let delta = x - self.mean_us;
        self.mean_us += delta / self.count as f64;
        self.m2_us2 += delta * (x - self.mean_us);
        *self.buckets.entry(bucket(latency_us)).or_insert(0) += 1;
    }

    /// The summary, `None` before the first latency.
    pub(super) fn summary(&self) -> Option<LatencySummary> {
        if self.count == 0 {
            return None;
        }
        let std_us = if self.count > 1 {
            (self.m2_us2 / (self.count - 1) as f64).sqrt()
        } else {
            0.0
        };
        Some(LatencySummary {
            count: self.count,
            mean_ms: self.mean_us * 1e-3,
            std_ms: std_us * 1e-3,
            min_ms: self.min_us as f64 * 1e-3,
            max_ms: self.max_us as f64 * 1e-3,
            p50_ms: self.quantile_us(0.50) * 1e-3,
            p99_ms: self.quantile_us(0.99) * 1e-3,
        })
    }

    /// The smallest latency with at least a fraction `q` of the counts at or below it, as
    /// its bucket's midpoint clamped to [min, max].
    fn quantile_us(&self, q: f64) -> f64 {
        let rank = ((q * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        let mut value = self.max_us as f64;
        for (&index, &n) in &self.buckets {
            seen += n;
            if seen >= rank {
                value = midpoint(index);
                break;
            }
        }
        value.clamp(self.min_us as f64, self.max_us as f64)
    }
}

/// The bucket of `value_us`.
fn bucket(value_us: u64) -> u32 {
    if value_us < SUB_BUCKETS {
        return value_us as u32;
    }
    let exponent = 63 - value_us.leading_zeros();
    let shift = exponent - SUB_BITS;
    let mantissa = value_us >> shift;
    ((shift + 1) << SUB_BITS) + (mantissa - SUB_BUCKETS) as u32
}

/// The centre of bucket `index`, µs.
fn midpoint(index: u32) -> f64 {
    let (octave, offset) = (index >> SUB_BITS, u64::from(index) % SUB_BUCKETS);
    if octave == 0 {
        return offset as f64;
    }
    let shift = octave - 1;
    let lower = ((SUB_BUCKETS + offset) << shift) as f64;
    let width = (1u64 << shift) as f64;
    lower + (width - 1.0) / 2.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_contiguous_and_narrow() {
        let mut previous = bucket(0);
        for v in 1..200_000u64 {
            let b = bucket(v);
            assert!(b == previous || b == previous + 1, "{v}");
            let mid = midpoint(b);
            assert!(
                (mid - v as f64).abs() <= v as f64 / 512.0 + 0.5,
                "{v}: {mid}"
            );
            previous = b;
        }
        let top = bucket(u64::MAX);
        assert!(top < 57 << SUB_BITS);
        assert!(midpoint(top) > 1.8e19);
    }

    #[test]
    fn summary_of_known_values() {
        let mut h = LatencyHistogram::default();
        assert_eq!(h.summary(), None);
        for v in 1..=1000u64 {
            h.record(v * 1000);
        }
        let s = h.summary().unwrap();
        assert_eq!(s.count, 1000);
        assert!((s.mean_ms - 500.5).abs() < 1e-9);
        assert!((s.std_ms - 288.819_436).abs() < 1e-5);
        assert_eq!((s.min_ms, s.max_ms), (1.0, 1000.0));
        assert!((s.p50_ms / 500.0 - 1.0).abs() < 2e-3, "{}", s.p50_ms);
        assert!((s.p99_ms / 990.0 - 1.0).abs() < 2e-3, "{}", s.p99_ms);
        let mut one = LatencyHistogram::default();
        one.record(42);
        let s = one.summary().unwrap();
        assert_eq!((s.std_ms, s.p50_ms, s.p99_ms), (0.0, 0.042, 0.042));
    }
}
