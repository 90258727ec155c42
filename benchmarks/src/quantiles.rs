//! The quantiles every measurement reports: count, median, p99 and largest, ms, nearest
//! rank as the bench's own link statistics define them
//! ([`bench::report::series::latency_summary`]).

use serde::{Deserialize, Serialize};

/// Count, median, p99 and largest of some values, ms.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Values.
    pub count: u64,
    /// Median, ms.
    pub p50_ms: f64,
    /// 99th percentile, ms.
    pub p99_ms: f64,
    /// Largest, ms.
    pub max_ms: f64,
}

impl Quantiles {
    /// The quantiles of `values_ms`; `None` when there are none.
    pub fn of_ms(mut values_ms: Vec<f64>) -> Option<Self> {
        let s = bench::report::series::latency_summary(&mut values_ms)?;
        Some(Self {
            count: s.count,
            p50_ms: s.p50_ms,
            p99_ms: s.p99_ms,
            max_ms: s.max_ms,
        })
    }
}
