//! The sweep's numbers, pure: one row per scored run, the aggregates of each cell (a
//! scenario's variant at one link point, over the seeds) and the safe envelope.
//!
//! Definitions.
//! - A run succeeds when its score misses none of its scenario's expectations.
//! - A run collides when it had a collision or crashed.
//! - The spread of the stop distance is the sample standard deviation over the runs that
//!   stopped (none with fewer than two).
//! - The safe latency at a loss rate (for one scenario, variant, jitter and burst loss): the
//!   largest latency measured such that every seed succeeded there and at every smaller
//!   latency measured.

use protocol::link::gcs_to_vehicle::NavState;
use serde::{Deserialize, Serialize};

use super::generalization::WorldTag;
use super::grid::{LinkPoint, Run};
use crate::scenario::score::RunScore;

/// One run of one variant: its cell, its seed and its score's figures (a CSV line).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The scenario.
    pub scenario: String,
    /// Its variant.
    pub variant: String,
    /// Link latency, ms.
    pub latency_ms: f64,
    /// σ of the link's jitter, ms.
    pub jitter_ms: f64,
    /// Independent loss probability.
    pub loss: f64,
    /// Bursty loss probability.
    pub burst_loss: f64,
    /// The seed.
    pub seed: u64,
    /// No expectation missed.
    pub success: bool,
    /// Collisions with boxes.
    pub collisions: u64,
    /// A crash on the floor.
    pub crashed: bool,
    /// The least distance to any box, m.
    pub min_obstacle_distance_m: Option<f64>,
    /// The distance to the obstacle ahead at the first stop after S_o, m.
    pub stop_distance_m: Option<f64>,
    /// When S_o was first raised, s.
    pub obstacle_alarm_s: Option<f64>,
    /// The frontal flow's settling time, s.
    pub speed_settle_time_s: Option<f64>,
    /// The frontal flow's RMS tracking error, %.
    pub speed_error_rms_pct: Option<f64>,
    /// The mission's script finished.
    pub completed: bool,
    /// When it finished, s of simulation time.
    pub time_to_complete_s: Option<f64>,
    /// Failsafes the vehicle reported.
    pub failsafes: u64,
    /// Simulation time run, s.
    pub sim_time_s: f64,
    /// Wall time the bench took, s.
    pub wall_time_s: f64,
    /// The expectations missed, `; ` between them.
    pub failures: String,
    /// A generated world's family; empty for a scenario file.
    #[serde(default)]
    pub family: String,
    /// The world's obstacle kinds along the way, ` ` between them.
    #[serde(default)]
    pub world_kinds: String,
    /// A full-height wall closes the world's way.
    #[serde(default)]
    pub closed: bool,
    /// The run declared a dead end.
    #[serde(default)]
    pub dead_end: bool,
}

impl Row {
    /// The row of `score` (one variant of `run`, in the generated world `world` if it is
    /// one) that took `wall_time_s`.
    pub fn new(
        scenario: &str,
        run: &Run,
        score: &RunScore,
        wall_time_s: f64,
        world: Option<&WorldTag>,
    ) -> Self {
        Self {
            scenario: scenario.to_owned(),
            variant: score.variant.clone(),
            latency_ms: run.link.latency_ms,
            jitter_ms: run.link.jitter_ms,
            loss: run.link.loss,
            burst_loss: run.link.burst_loss,
            seed: score.seed,
            success: score.failures.is_empty(),
            collisions: score.collisions,
            crashed: score.crashed,
            min_obstacle_distance_m: score.min_obstacle_distance_m,
            stop_distance_m: score.stop_distance_m,
            obstacle_alarm_s: score.obstacle_alarm_s,
            speed_settle_time_s: score.speed.as_ref().and_then(|s| s.settle_time_s),
            speed_error_rms_pct: score.speed.as_ref().map(|s| s.tracking_error_rms_pct),
            completed: score.completed,
            time_to_complete_s: score.time_to_complete_s,
            failsafes: score.failsafes,
            sim_time_s: score.sim_time_s,
            wall_time_s,
            failures: score.failures.join("; "),
            family: world.map(|w| w.family.clone()).unwrap_or_default(),
            world_kinds: world.map(|w| w.kinds.join(" ")).unwrap_or_default(),
            closed: world.is_some_and(|w| w.closed),
            dead_end: score.states.contains(&NavState::DeadEnd),
        }
    }

    /// Its link point.
    pub fn link(&self) -> LinkPoint {
        LinkPoint {
            latency_ms: self.latency_ms,
            jitter_ms: self.jitter_ms,
            loss: self.loss,
            burst_loss: self.burst_loss,
        }
    }
}

/// What all seeds of one cell did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cell {
    /// The scenario.
    pub scenario: String,
    /// Its variant.
    pub variant: String,
    /// The link.
    pub link: LinkPoint,
    /// Runs (seeds).
    pub runs: usize,
    /// Runs that succeeded.
    pub successes: usize,
    /// Runs with a collision or a crash.
    pub collided: usize,
    /// Runs that stopped after S_o.
    pub stops: usize,
    /// Their mean stop distance, m.
    pub stop_distance_mean_m: Option<f64>,
    /// Its sample standard deviation, m.
    pub stop_distance_sd_m: Option<f64>,
    /// The mean RMS speed tracking error of the runs with a frontal displacement, %.
    pub speed_error_mean_pct: Option<f64>,
    /// Runs whose script finished.
    pub completions: usize,
    /// Their mean time to complete, s.
    pub time_to_complete_mean_s: Option<f64>,
    /// Failsafes over all runs.
    pub failsafes: u64,
}

impl Cell {
    /// The share of runs that succeeded.
    pub fn success_rate(&self) -> f64 {
        self.successes as f64 / self.runs.max(1) as f64
    }

    /// The share of runs that collided.
    pub fn collision_rate(&self) -> f64 {
        self.collided as f64 / self.runs.max(1) as f64
    }

    /// Whether every seed succeeded.
    pub fn all_succeeded(&self) -> bool {
        self.runs > 0 && self.successes == self.runs
    }
}

/// The mean of `values`; `None` when empty.
pub fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// The sample standard deviation of `values`; `None` with fewer than two.
pub fn sample_sd(values: &[f64]) -> Option<f64> {
    let m = mean(values)?;
    (values.len() > 1).then(|| {
        let squares: f64 = values.iter().map(|v| (v - m).powi(2)).sum();
        (squares / (values.len() - 1) as f64).sqrt()
    })
}

/// The cells of `rows`, in the order they first appear.
pub fn cells(rows: &[Row]) -> Vec<Cell> {
    let mut groups: Vec<Vec<&Row>> = Vec::new();
    for row in rows {
        let same = |g: &&mut Vec<&Row>| {
            g[0].scenario == row.scenario
                && g[0].variant == row.variant
                && g[0].link() == row.link()
        };
        match groups.iter_mut().find(same) {
            Some(group) => group.push(row),
            None => groups.push(vec![row]),
        }
    }
    groups.iter().map(|g| cell(g)).collect()
}

fn cell(rows: &[&Row]) -> Cell {
    let values = |f: fn(&Row) -> Option<f64>| rows.iter().filter_map(|r| f(r)).collect::<Vec<_>>();
    let stops = values(|r| r.stop_distance_m);
    let times = values(|r| r.time_to_complete_s);
    Cell {
        scenario: rows[0].scenario.clone(),
        variant: rows[0].variant.clone(),
        link: rows[0].link(),
        runs: rows.len(),
        successes: rows.iter().filter(|r| r.success).count(),
        collided: rows
            .iter()
            .filter(|r| r.collisions > 0 || r.crashed)
            .count(),
        stops: stops.len(),
        stop_distance_mean_m: mean(&stops),
        stop_distance_sd_m: sample_sd(&stops),
        speed_error_mean_pct: mean(&values(|r| r.speed_error_rms_pct)),
        completions: times.len(),
        time_to_complete_mean_s: mean(&times),
        failsafes: rows.iter().map(|r| r.failsafes).sum(),
    }
}

/// A line of cells drawn or bounded together: one scenario's variant at one jitter and
/// burst loss.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Series {
    /// The scenario.
    pub scenario: String,
    /// Its variant.
    pub variant: String,
    /// σ of the jitter, ms.
    pub jitter_ms: f64,
    /// Bursty loss.
    pub burst_loss: f64,
}

impl Series {
    /// The series of `cell`.
    pub fn of(cell: &Cell) -> Self {
        Self {
            scenario: cell.scenario.clone(),
            variant: cell.variant.clone(),
            jitter_ms: cell.link.jitter_ms,
            burst_loss: cell.link.burst_loss,
        }
    }
}

/// The series of `cells`, in the order they first appear, each with its cells.
pub fn series(cells: &[Cell]) -> Vec<(Series, Vec<&Cell>)> {
    let mut out: Vec<(Series, Vec<&Cell>)> = Vec::new();
    for cell in cells {
        let key = Series::of(cell);
        match out.iter_mut().find(|(s, _)| *s == key) {
            Some((_, group)) => group.push(cell),
            None => out.push((key, vec![cell])),
        }
    }
    out
}

/// The values of `f` over `cells`, ascending, each once.
pub fn distinct(cells: &[&Cell], f: fn(&Cell) -> f64) -> Vec<f64> {
    let mut values: Vec<f64> = cells.iter().map(|c| f(c)).collect();
    values.sort_by(f64::total_cmp);
    values.dedup();
    values
}

/// The safe latency of one series at one loss rate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SafeLatency {
    /// The series.
    #[serde(flatten)]
    pub series: Series,
    /// The loss rate.
    pub loss: f64,
    /// The largest latency up to which every seed succeeded, ms; `None`: not even at the
    /// smallest measured.
    pub safe_latency_ms: Option<f64>,
    /// The smallest latency where a seed failed, ms; `None`: none did.
    pub first_failure_ms: Option<f64>,
    /// The latencies measured, ms.
    pub latencies_ms: Vec<f64>,
}

/// The safe envelope of `cells`: per series, per loss rate (ascending).
pub fn envelope(cells: &[Cell]) -> Vec<SafeLatency> {
    let mut out = Vec::new();
    for (series, group) in series(cells) {
        for loss in distinct(&group, |c| c.link.loss) {
            let mut at_loss: Vec<&Cell> = group
                .iter()
                .copied()
                .filter(|c| c.link.loss == loss)
                .collect();
            at_loss.sort_by(|a, b| a.link.latency_ms.total_cmp(&b.link.latency_ms));
            let first_failure = at_loss.iter().position(|c| !c.all_succeeded());
            let safe = match first_failure {
                Some(0) => None,
                Some(i) => Some(at_loss[i - 1].link.latency_ms),
                None => at_loss.last().map(|c| c.link.latency_ms),
            };
            out.push(SafeLatency {
                series: series.clone(),
                loss,
                safe_latency_ms: safe,
                first_failure_ms: first_failure.map(|i| at_loss[i].link.latency_ms),
                latencies_ms: at_loss.iter().map(|c| c.link.latency_ms).collect(),
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::score::SpeedScore;

    fn score(seed: u64, stop: Option<f64>, failures: &[&str]) -> RunScore {
        RunScore {
            variant: "default".into(),
            seed,
            sim_time_s: 30.0,
            collisions: 0,
            crashed: false,
            min_obstacle_distance_m: Some(1.0),
            stop_distance_m: stop,
            obstacle_alarm_s: stop.map(|_| 12.0),
            states: Vec::new(),
            modes: Vec::new(),
            speed: Some(SpeedScore {
                reference_px_s: 60.0,
                settle_time_s: Some(3.0),
                tracking_error_rms_pct: 2.0 * seed as f64,
                duration_s: 10.0,
            }),
            hover_drift_m: Some(0.1),
            final_position_m: Some([1.0, 0.0, -1.0]),
            sides: Vec::new(),
            completed: failures.is_empty(),
            time_to_complete_s: failures.is_empty().then_some(28.0),
            failsafes: failures.len() as u64,
            failures: failures.iter().map(|f| f.to_string()).collect(),
        }
    }

    fn run(latency_ms: f64, loss: f64, seed: u64) -> Run {
        Run {
            scenario: "s".into(),
            link: LinkPoint {
                latency_ms,
                jitter_ms: 0.0,
                loss,
                burst_loss: 0.0,
            },
            seed,
        }
    }

    /// Two seeds per (latency, loss); `fails` lists the (latency, loss, seed) that fail.
    fn rows(latencies: &[f64], losses: &[f64], fails: &[(f64, f64, u64)]) -> Vec<Row> {
        let mut rows = Vec::new();
        for &loss in losses {
            for &latency in latencies {
                for seed in [1, 2] {
                    let failed = fails.contains(&(latency, loss, seed));
                    let failures: &[&str] = if failed { &["no S_o"] } else { &[] };
                    let stop = Some(1.0 + seed as f64 * 0.1);
                    rows.push(Row::new(
                        "s",
                        &run(latency, loss, seed),
                        &score(seed, stop, failures),
                        5.0,
                        None,
                    ));
                }
            }
        }
        rows
    }

    #[test]
    fn a_row_carries_the_cell_and_the_score() {
        let row = Row::new(
            "s",
            &run(100.0, 0.1, 2),
            &score(2, None, &["a", "b"]),
            7.5,
            None,
        );
        assert_eq!((row.latency_ms, row.loss, row.seed), (100.0, 0.1, 2));
        assert!(!row.success);
        assert_eq!(row.failures, "a; b");
        assert_eq!(row.speed_error_rms_pct, Some(4.0));
        assert_eq!(row.stop_distance_m, None);
        assert_eq!(row.wall_time_s, 7.5);
        assert_eq!((row.family.as_str(), row.closed), ("", false));
        let world = WorldTag {
            family: "corridors".into(),
            kinds: vec!["box", "full_wall"],
            closed: true,
        };
        let mut dead_end = score(2, None, &[]);
        dead_end.states.push(NavState::DeadEnd);
        let row = Row::new(
            "corridors-3",
            &run(0.0, 0.0, 2),
            &dead_end,
            7.5,
            Some(&world),
        );
        assert_eq!(row.world_kinds, "box full_wall");
        assert!(row.closed && row.dead_end && row.success);
    }

    #[test]
    fn cells_aggregate_their_seeds() {
        let rows = rows(&[0.0, 100.0], &[0.0], &[(100.0, 0.0, 2)]);
        let cells = cells(&rows);
        assert_eq!(cells.len(), 2);
        let c = &cells[0];
        assert_eq!((c.runs, c.successes, c.collided, c.stops), (2, 2, 0, 2));
        assert!((c.stop_distance_mean_m.unwrap() - 1.15).abs() < 1e-12);
        assert!((c.stop_distance_sd_m.unwrap() - 0.1 / 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(c.speed_error_mean_pct, Some(3.0));
        assert_eq!(c.time_to_complete_mean_s, Some(28.0));
        let c = &cells[1];
        assert_eq!((c.successes, c.completions, c.failsafes), (1, 1, 1));
        assert_eq!(c.success_rate(), 0.5);
        assert!(!c.all_succeeded());
    }

    #[test]
    fn statistics_of_few_values() {
        assert_eq!(mean(&[]), None);
        assert_eq!(sample_sd(&[1.0]), None);
        assert_eq!(sample_sd(&[1.0, 3.0]), Some(2f64.sqrt()));
    }

    #[test]
    fn collisions_and_crashes_count_once_per_run() {
        let mut rows = rows(&[0.0], &[0.0], &[]);
        rows[0].collisions = 3;
        rows[1].crashed = true;
        let cells = cells(&rows);
        assert_eq!(cells[0].collided, 2);
        assert_eq!(cells[0].collision_rate(), 1.0);
    }

    #[test]
    fn the_envelope_stops_at_the_first_failure() {
        let latencies = [0.0, 100.0, 200.0, 300.0];
        let fails = [
            // At no loss: 200 fails, 300 passes again; safe up to 100.
            (200.0, 0.0, 1),
            // At 10 %: every latency fails.
            (0.0, 0.1, 2),
            (100.0, 0.1, 1),
            (200.0, 0.1, 1),
            (300.0, 0.1, 2),
        ];
        // Cells in grid order, the latencies shuffled within a loss.
        let mut rows = rows(&latencies, &[0.0, 0.1, 0.2], &fails);
        rows.swap(0, 6);
        rows.swap(1, 7);
        let envelope = envelope(&cells(&rows));
        let found: Vec<(f64, Option<f64>, Option<f64>)> = envelope
            .iter()
            .map(|e| (e.loss, e.safe_latency_ms, e.first_failure_ms))
            .collect();
        assert_eq!(
            found,
            [
                (0.0, Some(100.0), Some(200.0)),
                (0.1, None, Some(0.0)),
                (0.2, Some(300.0), None),
            ]
        );
        assert_eq!(envelope[0].latencies_ms, latencies);
        assert_eq!(envelope[0].series.scenario, "s");
    }

    #[test]
    fn series_split_by_variant_jitter_and_burst() {
        let mut rows = rows(&[0.0], &[0.0], &[]);
        let mut other = rows.clone();
        for r in &mut other {
            r.jitter_ms = 20.0;
        }
        rows.extend(other);
        let cells = cells(&rows);
        assert_eq!(cells.len(), 2);
        let series = series(&cells);
        assert_eq!(series.len(), 2);
        assert_eq!(series[1].0.jitter_ms, 20.0);
        assert_eq!(envelope(&cells).len(), 2);
    }
}
