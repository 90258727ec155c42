//! How the navigation does on generated worlds, pure: over a sweep's runs of a family's
//! worlds (by family, link point and variant), each rate with its Wilson 95 % score
//! interval, for all worlds and for each kind of world.
//!
//! Definitions (a run is one world at one noise seed):
//! - success: the run missed none of its world's expectations ([`mod@crate::worlds::generate`]);
//! - crash-free: no collision with an obstacle and no crash on the floor;
//! - dead end correct, over the closed worlds: a dead end declared, with no collision;
//! - false S_o, over the empty worlds: S_o raised with nothing ahead.
//!
//! The groups: all worlds; `empty` (no obstacle), `open` (every obstacle passable),
//! `closed` (a full-height wall across the way); and one per obstacle kind, the worlds that
//! hold at least one of that kind.
//!
//! The interval is Wilson's score interval, z = 1.96 (E. B. Wilson, 1927): it stays inside
//! [0, 1] and is honest at 0 and at n, where the normal approximation collapses to a point.
//! Written out here (a few lines) rather than taken from a statistics crate, none of which
//! in wide use has a binomial interval.

use std::fmt::Write as _;

use serde::Serialize;

use super::aggregate::Row;
use super::grid::LinkPoint;
use crate::worlds::GeneratedWorld;

/// z of a two-sided 95 % interval.
const Z_95: f64 = 1.959_963_984_540_054;

/// What the sweep's rows need to know of a generated world.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WorldTag {
    /// The family's name.
    pub family: String,
    /// Its obstacles' kinds, in order along the way.
    pub kinds: Vec<&'static str>,
    /// A full-height wall closes the way.
    pub closed: bool,
}

impl WorldTag {
    /// The tag of `world`, drawn from the family `family`.
    pub fn of(family: &str, world: &GeneratedWorld) -> Self {
        Self {
            family: family.to_owned(),
            kinds: world.obstacles.iter().map(|o| o.kind.name()).collect(),
            closed: world.closed(),
        }
    }
}

/// `k` of `n`, with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rate {
    /// Runs that had it.
    pub k: usize,
    /// Runs it is taken over.
    pub n: usize,
    /// k / n; `None` when n = 0.
    pub rate: Option<f64>,
    /// Wilson's 95 % interval, [low, high]; `None` when n = 0.
    pub interval: Option<[f64; 2]>,
}

impl Rate {
    /// `k` of `n`.
    pub fn new(k: usize, n: usize) -> Self {
        Self {
            k,
            n,
            rate: (n > 0).then(|| k as f64 / n as f64),
            interval: wilson(k, n),
        }
    }

    /// `97 % [91, 99] (58/60)`, or `–` over no run.
    pub fn text(&self) -> String {
        match (self.rate, self.interval) {
            (Some(rate), Some([low, high])) => format!(
                "{:.0} % [{:.0}, {:.0}] ({}/{})",
                100.0 * rate,
                100.0 * low,
                100.0 * high,
                self.k,
                self.n
            ),
            _ => "–".into(),
        }
    }
}

/// Wilson's 95 % score interval of `k` successes in `n` trials; `None` when n = 0.
pub fn wilson(k: usize, n: usize) -> Option<[f64; 2]> {
    if n == 0 {
        return None;
    }
    let (k, n) = (k.min(n) as f64, n as f64);
    let p = k / n;
    let z2 = Z_95 * Z_95;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = Z_95 / denominator * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some([(centre - half).max(0.0), (centre + half).min(1.0)])
}

/// The rates of one group of worlds.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Group {
    /// The family.
    pub family: String,
    /// The link point.
    pub link: LinkPoint,
    /// The variant.
    pub variant: String,
    /// `all`, `empty`, `open`, `closed` or an obstacle kind.
    pub group: String,
    /// Runs in it.
    pub runs: usize,
    /// Runs that missed no expectation.
    pub success: Rate,
    /// Runs with no collision and no crash.
    pub crash_free: Rate,
    /// Closed worlds' runs that declared a dead end without a collision.
    pub dead_end_correct: Rate,
    /// Empty worlds' runs that raised S_o.
    pub false_obstacle_alarm: Rate,
    /// The runs that failed: the world, its seed and what it missed.
    pub failures: Vec<String>,
}

fn is_empty(row: &Row) -> bool {
    row.world_kinds.is_empty()
}

fn crash_free(row: &Row) -> bool {
    row.collisions == 0 && !row.crashed
}

/// The group `name` of `rows` (all of one family, link point and variant).
fn group(name: &str, rows: &[&Row]) -> Group {
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    let closed: Vec<&&Row> = rows.iter().filter(|r| r.closed).collect();
    let empty: Vec<&&Row> = rows.iter().filter(|r| is_empty(r)).collect();
    let first = rows[0];
    Group {
        family: first.family.clone(),
        link: first.link(),
        variant: first.variant.clone(),
        group: name.to_owned(),
        runs: rows.len(),
        success: Rate::new(count(&|r| r.success), rows.len()),
        crash_free: Rate::new(count(&crash_free), rows.len()),
        dead_end_correct: Rate::new(
            closed
                .iter()
                .filter(|r| r.dead_end && crash_free(r))
                .count(),
            closed.len(),
        ),
        false_obstacle_alarm: Rate::new(
            empty
                .iter()
                .filter(|r| r.obstacle_alarm_s.is_some())
                .count(),
            empty.len(),
        ),
        failures: rows
            .iter()
            .filter(|r| !r.success)
            .map(|r| format!("{} seed {}: {}", r.scenario, r.seed, r.failures))
            .collect(),
    }
}

/// The groups of the rows of generated worlds (the others are left out), by family, link
/// point and variant in the rows' order, then `all`, `empty`, `open`, `closed` and the
/// obstacle kinds in the order first met; a group without runs is left out.
pub fn groups(rows: &[Row]) -> Vec<Group> {
    let worlds: Vec<((String, String, String), &Row)> = rows
        .iter()
        .filter(|r| !r.family.is_empty())
        .map(|r| {
            (
                (r.family.clone(), r.link().dir_name(), r.variant.clone()),
                r,
            )
        })
        .collect();
    let mut keys: Vec<&(String, String, String)> = Vec::new();
    for (key, _) in &worlds {
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    let mut groups = Vec::new();
    for key in keys {
        let cell: Vec<&Row> = worlds
            .iter()
            .filter(|(k, _)| k == key)
            .map(|&(_, r)| r)
            .collect();
        let mut kinds: Vec<&str> = Vec::new();
        for r in &cell {
            for kind in r.world_kinds.split(' ').filter(|k| !k.is_empty()) {
                if !kinds.contains(&kind) {
                    kinds.push(kind);
                }
            }
        }
        let selections: Vec<(String, Vec<&Row>)> = [
            ("all".to_owned(), cell.clone()),
            (
                "empty".into(),
                cell.iter().copied().filter(|r| is_empty(r)).collect(),
            ),
            (
                "open".into(),
                cell.iter()
                    .copied()
                    .filter(|r| !is_empty(r) && !r.closed)
                    .collect(),
            ),
            (
                "closed".into(),
                cell.iter().copied().filter(|r| r.closed).collect(),
            ),
        ]
        .into_iter()
        .chain(kinds.iter().map(|&kind| {
            let holding = cell
                .iter()
                .copied()
                .filter(|r| r.world_kinds.split(' ').any(|k| k == kind))
                .collect();
            (format!("with {kind}"), holding)
        }))
        .collect();
        for (name, selected) in selections {
            if !selected.is_empty() {
                groups.push(group(&name, &selected));
            }
        }
    }
    groups
}

/// The groups as Markdown: a table per family, link point and variant, then the failed
/// runs.
pub fn markdown(sweep: &str, groups: &[Group]) -> String {
    let mut text = format!(
        "# Generalization: {sweep}\n\nRates over generated worlds with Wilson 95 % intervals \
         [low, high] in percent and the counts. Success: no expectation of the world missed. \
         Crash-free: no collision, no crash. Dead end correct: over closed worlds, a dead end \
         declared without a collision. False S_o: over empty worlds.\n"
    );
    let mut last_key = None;
    for g in groups {
        let key = (g.family.as_str(), g.link.dir_name(), g.variant.as_str());
        if last_key.as_ref() != Some(&key) {
            let _ = write!(
                text,
                "\n## {} · link {} · {}\n\n| worlds | runs | success | crash-free | dead end correct | false S_o |\n|---|---|---|---|---|---|\n",
                g.family, key.1, g.variant
            );
            last_key = Some(key);
        }
        let _ = writeln!(
            text,
            "| {} | {} | {} | {} | {} | {} |",
            g.group,
            g.runs,
            g.success.text(),
            g.crash_free.text(),
            g.dead_end_correct.text(),
            g.false_obstacle_alarm.text()
        );
    }
    for g in groups.iter().filter(|g| g.group == "all") {
        if g.failures.is_empty() {
            continue;
        }
        let _ = write!(
            text,
            "\n### Failed runs: {} · link {} · {}\n\n",
            g.family,
            g.link.dir_name(),
            g.variant
        );
        for failure in &g.failures {
            let _ = writeln!(text, "- {failure}");
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_matches_published_values() {
        // Newcombe (1998), Table I: 81/263 gives [0.2553, 0.3662]; 0/10, [0, 0.2775].
        let [low, high] = wilson(81, 263).unwrap();
        assert!((low - 0.2553).abs() < 5e-4 && (high - 0.3662).abs() < 5e-4);
        let [low, high] = wilson(0, 10).unwrap();
        assert!(low == 0.0 && (high - 0.2775).abs() < 5e-4, "{high}");
        let [low, high] = wilson(10, 10).unwrap();
        assert!(
            (low - 0.7225).abs() < 5e-4 && (high - 1.0).abs() < 1e-12,
            "{low}"
        );
        assert_eq!(wilson(0, 0), None);
    }

    #[test]
    fn the_interval_narrows_with_more_runs() {
        let width = |k, n| {
            let [low, high] = wilson(k, n).unwrap();
            high - low
        };
        assert!(width(190, 200) < width(19, 20));
        assert!(wilson(200, 200).unwrap()[0] > 0.98);
    }

    fn row(name: &str, kinds: &str, closed: bool, success: bool) -> Row {
        Row {
            scenario: name.into(),
            variant: "default".into(),
            latency_ms: 0.0,
            jitter_ms: 0.0,
            loss: 0.0,
            burst_loss: 0.0,
            seed: 1,
            success,
            collisions: 0,
            crashed: false,
            min_obstacle_distance_m: None,
            stop_distance_m: None,
            obstacle_alarm_s: None,
            speed_settle_time_s: None,
            speed_error_rms_pct: None,
            completed: true,
            time_to_complete_s: None,
            failsafes: 0,
            sim_time_s: 100.0,
            wall_time_s: 10.0,
            failures: if success { "" } else { "missed" }.into(),
            family: "corridors".into(),
            world_kinds: kinds.into(),
            closed,
            dead_end: closed,
        }
    }

    #[test]
    fn groups_split_worlds_by_kind() {
        let mut rows = vec![
            row("corridors-1", "", false, true),
            row("corridors-2", "box pillar", false, true),
            row("corridors-3", "box full_wall", true, true),
            row("corridors-4", "low_wall", false, false),
            row("hover", "", false, true),
        ];
        rows[4].family.clear();
        rows[0].obstacle_alarm_s = Some(12.0);
        rows[2].collisions = 1;
        let groups = groups(&rows);
        let names: Vec<&str> = groups.iter().map(|g| g.group.as_str()).collect();
        assert_eq!(
            names,
            [
                "all",
                "empty",
                "open",
                "closed",
                "with box",
                "with pillar",
                "with full_wall",
                "with low_wall"
            ]
        );
        let all = &groups[0];
        assert_eq!(all.runs, 4, "the scenario file's run is not a world");
        assert_eq!((all.success.k, all.success.n), (3, 4));
        assert_eq!((all.crash_free.k, all.crash_free.n), (3, 4));
        assert_eq!(
            (all.dead_end_correct.k, all.dead_end_correct.n),
            (0, 1),
            "a dead end reached through a collision is not correct"
        );
        assert_eq!(
            (all.false_obstacle_alarm.k, all.false_obstacle_alarm.n),
            (1, 1)
        );
        assert_eq!(all.failures, ["corridors-4 seed 1: missed"]);
        assert_eq!(groups[4].runs, 2, "two worlds hold a box");
        assert_eq!(groups[2].dead_end_correct.n, 0);
        let text = markdown("generalization", &groups);
        assert!(text.contains("| all | 4 | 75 % [30, 95] (3/4) |"), "{text}");
        assert!(text.contains("| open | 2 | 50 % "), "{text}");
        assert!(text.contains("- corridors-4 seed 1: missed"), "{text}");
    }

    #[test]
    fn no_world_no_group() {
        let mut hover = row("hover", "", false, true);
        hover.family.clear();
        assert!(groups(&[hover]).is_empty());
    }
}
