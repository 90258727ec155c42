//! The sweep's grid, pure: its runs in a fixed order, their directories (stable names made
//! of the link's settings and the seed, e.g. `hover/lat100-jit0-loss0.1-burst0/seed1`) and
//! the flags that give each run its settings explicitly; and the time left.

use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;

use super::LinkGrid;

/// One point of the link's grid, both directions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinkPoint {
    /// Latency, ms.
    pub latency_ms: f64,
    /// σ of a normal jitter, ms.
    pub jitter_ms: f64,
    /// Independent loss probability.
    pub loss: f64,
    /// Long-run loss of the Gilbert-Elliott chain.
    pub burst_loss: f64,
}

/// `v` as the shortest text that reads back to it (`100`, `0.1`), never `-0`.
pub fn number(v: f64) -> String {
    format!("{}", v + 0.0)
}

impl LinkPoint {
    /// The directory name: `lat100-jit0-loss0.1-burst0`.
    pub fn dir_name(&self) -> String {
        format!(
            "lat{}-jit{}-loss{}-burst{}",
            number(self.latency_ms),
            number(self.jitter_ms),
            number(self.loss),
            number(self.burst_loss)
        )
    }

    /// The `bench run` flags that set it.
    pub fn args(&self) -> Vec<String> {
        [
            ("--latency-ms", self.latency_ms),
            ("--jitter-ms", self.jitter_ms),
            ("--loss", self.loss),
            ("--burst-loss", self.burst_loss),
        ]
        .into_iter()
        .flat_map(|(flag, v)| [flag.to_owned(), number(v)])
        .collect()
    }
}

/// One `bench run` of the sweep: a scenario (all its variants), a link point, a seed.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    /// The scenario's name.
    pub scenario: String,
    /// The link.
    pub link: LinkPoint,
    /// The seed.
    pub seed: u64,
}

impl Run {
    /// Its directory, relative to the sweep's runs.
    pub fn dir(&self) -> PathBuf {
        PathBuf::from(&self.scenario)
            .join(self.link.dir_name())
            .join(format!("seed{}", self.seed))
    }
}

/// Every run: by scenario, burst loss, jitter, loss, latency and seed, in the files' order.
pub fn runs(scenarios: &[String], link: &LinkGrid, seeds: &[u64]) -> Vec<Run> {
    let mut runs = Vec::new();
    for scenario in scenarios {
        for &burst_loss in &link.burst_loss {
            for &jitter_ms in &link.jitter_ms {
                for &loss in &link.loss {
                    for &latency_ms in &link.latency_ms {
                        for &seed in seeds {
                            runs.push(Run {
                                scenario: scenario.clone(),
                                link: LinkPoint {
                                    latency_ms,
                                    jitter_ms,
                                    loss,
                                    burst_loss,
                                },
                                seed,
                            });
                        }
                    }
                }
            }
        }
    }
    runs
}

/// The time left for `remaining` runs after `finished` took `elapsed` (with the pool's
/// parallelism in it); `None` before the first.
pub fn time_left(elapsed: Duration, finished: usize, remaining: usize) -> Option<Duration> {
    (finished > 0).then(|| elapsed.mul_f64(remaining as f64 / finished as f64))
}

/// `d` as `1h02m03s`, `4m05s` or `12s`.
pub fn duration_text(d: Duration) -> String {
    let s = d.as_secs_f64().round() as u64;
    match (s / 3600, s / 60 % 60, s % 60) {
        (0, 0, s) => format!("{s}s"),
        (0, m, s) => format!("{m}m{s:02}s"),
        (h, m, s) => format!("{h}h{m:02}m{s:02}s"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> LinkGrid {
        LinkGrid {
            latency_ms: vec![0.0, 100.0],
            jitter_ms: vec![0.0],
            loss: vec![0.0, 0.1],
            burst_loss: vec![0.0],
        }
    }

    #[test]
    fn every_combination_once_in_order() {
        let runs = runs(&["hover".into(), "speed".into()], &grid(), &[1, 2]);
        assert_eq!(runs.len(), 2 * 2 * 2 * 2);
        let dirs: Vec<String> = runs.iter().map(|r| r.dir().display().to_string()).collect();
        assert_eq!(dirs[0], "hover/lat0-jit0-loss0-burst0/seed1");
        assert_eq!(dirs[1], "hover/lat0-jit0-loss0-burst0/seed2");
        assert_eq!(dirs[2], "hover/lat100-jit0-loss0-burst0/seed1");
        assert_eq!(dirs[4], "hover/lat0-jit0-loss0.1-burst0/seed1");
        assert_eq!(dirs[8], "speed/lat0-jit0-loss0-burst0/seed1");
        let mut unique = dirs.clone();
        unique.sort();
        unique.dedup();
        assert_eq!(unique.len(), dirs.len());
    }

    #[test]
    fn names_and_flags_read_back_exactly() {
        let point = LinkPoint {
            latency_ms: 12.5,
            jitter_ms: -0.0,
            loss: 0.1,
            burst_loss: 0.05,
        };
        assert_eq!(point.dir_name(), "lat12.5-jit0-loss0.1-burst0.05");
        let args = point.args();
        assert_eq!(
            args,
            [
                "--latency-ms",
                "12.5",
                "--jitter-ms",
                "0",
                "--loss",
                "0.1",
                "--burst-loss",
                "0.05"
            ]
        );
        assert_eq!(args[5].parse::<f64>().unwrap(), 0.1);
        assert_eq!(number(1.0 / 3.0).parse::<f64>().unwrap(), 1.0 / 3.0);
    }

    #[test]
    fn time_left_scales_the_pace_so_far() {
        assert_eq!(time_left(Duration::from_secs(10), 0, 5), None);
        assert_eq!(
            time_left(Duration::from_secs(60), 3, 6),
            Some(Duration::from_secs(120))
        );
        assert_eq!(duration_text(Duration::from_secs(12)), "12s");
        assert_eq!(duration_text(Duration::from_secs(245)), "4m05s");
        assert_eq!(duration_text(Duration::from_secs(3723)), "1h02m03s");
    }
}
