//! Every iteration's time of a criterion benchmark. Criterion estimates the mean and
//! median of an iteration from samples of many; the p99 of single iterations (a frame pair
//! that takes long) needs each one timed, which a benchmark does inside `iter_custom` and
//! writes here next to criterion's results.

use std::path::PathBuf;
use std::time::Duration;

use crate::quantiles::Quantiles;

/// The iterations of the benchmark `id` (criterion's `group/function`).
#[derive(Debug, Clone)]
pub struct Iterations {
    id: String,
    times_ms: Vec<f64>,
}

/// The file of benchmark `id`'s iterations.
pub fn path(id: &str) -> PathBuf {
    crate::output_dir()
        .join("iterations")
        .join(format!("{}.json", id.replace('/', "__")))
}

impl Iterations {
    /// None timed yet.
    pub fn new(id: &str) -> Self {
        Self {
            id: id.to_owned(),
            times_ms: Vec::new(),
        }
    }

    /// Counts one iteration; returns its time (for `iter_custom`'s total).
    pub fn record(&mut self, time: Duration) -> Duration {
        self.times_ms.push(time.as_secs_f64() * 1e3);
        time
    }

    /// The quantiles so far (criterion's warm-up included); `None` before the first
    /// iteration.
    pub fn summary(&self) -> Option<Quantiles> {
        Quantiles::of_ms(self.times_ms.clone())
    }

    /// Writes the summary to [`path`] (nothing when no iteration ran: criterion was told to
    /// run other benchmarks).
    pub fn write(&self) -> anyhow::Result<()> {
        let Some(summary) = self.summary() else {
            return Ok(());
        };
        let path = path(&self.id);
        std::fs::create_dir_all(path.parent().expect("a file in a directory"))?;
        std::fs::write(&path, serde_json::to_string_pretty(&summary)?)?;
        Ok(())
    }
}

/// The summary a benchmark wrote, if it ran.
pub fn read(id: &str) -> Option<Quantiles> {
    let text = std::fs::read_to_string(path(id)).ok()?;
    serde_json::from_str(&text).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_are_of_single_iterations() {
        let mut it = Iterations::new("test/quantiles");
        assert!(it.summary().is_none());
        for ms in 1..=100 {
            it.record(Duration::from_millis(ms));
        }
        let s = it.summary().unwrap();
        assert_eq!(s.count, 100);
        assert!((s.p50_ms - 50.0).abs() < 1e-9 && (s.p99_ms - 99.0).abs() < 1e-9);
        assert!((s.max_ms - 100.0).abs() < 1e-9);
        assert!(
            path("vision/pipeline 320x240").ends_with("iterations/vision__pipeline 320x240.json")
        );
    }
}
