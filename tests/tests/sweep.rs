//! `bench sweep`, end to end on a small grid (a short hover, latency 0 and 150 ms × loss 0
//! and 20 %, seeds 1 and 2, two runs at once): the CSV has every run, the table, the plots
//! and the envelope agree with it, a rerun skips every run, and a run deleted and rerun
//! gives the same score byte for byte.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use tests::{binary, package_dir, run_bounded, test_bus};

const LATENCIES_MS: [u32; 2] = [0, 150];
const LOSSES_PCT: [u32; 2] = [0, 20];

/// Runs the sweep `file` into `out`; its standard output.
fn sweep(file: &Path, out: &Path, buses: &str) -> String {
    let output = run_bounded(
        Command::new(binary("bench"))
            .arg("sweep")
            .arg(file)
            .arg("--out")
            .arg(out)
            .args(["--buses", buses]),
        Duration::from_secs(1200),
    );
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    assert!(
        output.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    eprintln!("{stdout}");
    stdout
}

/// Two buses of this test's own (tests take 100..=199).
fn buses() -> String {
    let bus: u32 = test_bus("sweep_small_grid")
        .trim_start_matches("mcast:")
        .parse()
        .unwrap();
    let first = bus.min(198);
    format!("{first}-{}", first + 1)
}

/// The fields of a CSV line (quoted fields may hold commas and doubled quotes).
fn fields(line: &str) -> Vec<String> {
    let mut out = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                chars.next();
                out.last_mut().unwrap().push('"');
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(String::new()),
            _ => out.last_mut().unwrap().push(c),
        }
    }
    out
}

/// The CSV's rows, each a map from its header.
fn read_csv(path: &Path) -> Vec<BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = fields(lines.next().unwrap());
    lines
        .map(|l| header.iter().cloned().zip(fields(l)).collect())
        .collect()
}

fn number(row: &BTreeMap<String, String>, key: &str) -> Option<f64> {
    let text = &row[key];
    (!text.is_empty()).then(|| text.parse().unwrap())
}

/// The rows without their wall time.
fn without_run_times(rows: &[BTreeMap<String, String>]) -> Vec<BTreeMap<String, String>> {
    rows.iter()
        .map(|r| {
            let mut r = r.clone();
            r.remove("wall_time_s");
            r
        })
        .collect()
}

#[test]
fn a_small_sweep_agrees_with_itself_resumes_and_repeats() {
    let dir = tempfile::tempdir().unwrap();
    let scenario: PathBuf = package_dir().join("scenarios/short-hover.toml");
    let file = dir.path().join("small.toml");
    let latencies: Vec<String> = LATENCIES_MS.iter().map(u32::to_string).collect();
    let losses: Vec<String> = LOSSES_PCT
        .iter()
        .map(|p| format!("{}", f64::from(*p) / 100.0))
        .collect();
    std::fs::write(
        &file,
        format!(
            "name = \"small\"\nseeds = [1, 2]\n\n[[scenarios]]\npath = {:?}\n\n[link]\n\
             latency_ms = [{}]\nloss = [{}]\n\n[run]\njobs = 2\ntimeout_s = 600.0\n",
            scenario.display().to_string(),
            latencies.join(", "),
            losses.join(", ")
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let buses = buses();

    let first = sweep(&file, &out, &buses);
    assert!(first.contains("0 done, 8 to run, 2 at once"), "{first}");
    assert!(first.contains("safe envelope"), "{first}");

    // The CSV: every run once, with its cell and seed.
    let rows = read_csv(&out.join("runs.csv"));
    assert_eq!(rows.len(), 8, "{rows:?}");
    let mut cells: BTreeMap<(u32, u32), Vec<&BTreeMap<String, String>>> = BTreeMap::new();
    for row in &rows {
        assert_eq!(row["scenario"], "short-hover");
        assert_eq!(row["variant"], "default");
        let latency = number(row, "latency_ms").unwrap() as u32;
        let loss = (100.0 * number(row, "loss").unwrap()).round() as u32;
        cells.entry((latency, loss)).or_default().push(row);
    }
    assert_eq!(cells.len(), 4, "{cells:?}");
    for (cell, seeds) in &cells {
        let mut got: Vec<&str> = seeds.iter().map(|r| r["seed"].as_str()).collect();
        got.sort();
        assert_eq!(got, ["1", "2"], "{cell:?}");
    }

    // The table: one line per cell, the aggregates of its CSV rows.
    let table = std::fs::read_to_string(out.join("results.md")).unwrap();
    let lines: Vec<Vec<&str>> = table
        .lines()
        .filter(|l| l.starts_with("| short-hover | default | "))
        .map(|l| l.split('|').map(str::trim).collect())
        .collect();
    let cell_lines: Vec<&Vec<&str>> = lines.iter().filter(|l| l.len() == 15).collect();
    assert_eq!(cell_lines.len(), 4, "{table}");
    let mut successes_by_cell = BTreeMap::new();
    for ((latency, loss), seeds) in &cells {
        let line = cell_lines
            .iter()
            .find(|l| l[3] == latency.to_string() && l[5] == format!("{loss} %"))
            .unwrap_or_else(|| panic!("no line for {latency} ms, {loss} % in\n{table}"));
        let n = seeds.len();
        let successes = seeds.iter().filter(|r| r["success"] == "true").count();
        let collided = seeds
            .iter()
            .filter(|r| r["collisions"] != "0" || r["crashed"] == "true")
            .count();
        let share = |k: usize| format!("{:.0} % ({k}/{n})", 100.0 * k as f64 / n as f64);
        assert_eq!(line[7], share(successes), "{line:?}");
        assert_eq!(line[8], share(collided), "{line:?}");
        let times: Vec<f64> = seeds
            .iter()
            .filter_map(|r| number(r, "time_to_complete_s"))
            .collect();
        let mean = times.iter().sum::<f64>() / times.len() as f64;
        let expected = if times.is_empty() {
            "–".to_owned()
        } else {
            format!("{mean:.1}")
        };
        assert_eq!(line[12], expected, "{line:?}");
        let failsafes: u64 = seeds
            .iter()
            .map(|r| r["failsafes"].parse::<u64>().unwrap())
            .sum();
        assert_eq!(line[13], failsafes.to_string(), "{line:?}");
        successes_by_cell.insert((*latency, *loss), (successes, n));
    }

    // The plots: a curve per loss rate, a labelled square per cell.
    for plot in ["success_vs_latency.svg", "stop_distance_vs_latency.svg"] {
        let svg = std::fs::read_to_string(out.join(plot)).unwrap();
        for loss in LOSSES_PCT {
            assert!(
                svg.contains(&format!("loss {loss} %")),
                "{plot}: loss {loss} %"
            );
        }
    }
    let success = std::fs::read_to_string(out.join("success_vs_latency.svg")).unwrap();
    assert!(success.matches("<polyline").count() >= LOSSES_PCT.len());
    let heat = std::fs::read_to_string(out.join("success_heatmap.svg")).unwrap();
    for &(k, n) in successes_by_cell.values() {
        let label = format!("\n{k}/{n}\n</text>");
        let expected = successes_by_cell.values().filter(|&&c| c == (k, n)).count();
        assert_eq!(heat.matches(&label).count(), expected, "{label}");
    }

    // The envelope: per loss rate, the largest latency up to which every seed succeeded.
    let envelope: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("envelope.json")).unwrap()).unwrap();
    let entries = envelope["envelope"].as_array().unwrap();
    assert_eq!(entries.len(), LOSSES_PCT.len(), "{envelope}");
    for (entry, loss) in entries.iter().zip(LOSSES_PCT) {
        assert_eq!(entry["scenario"], "short-hover");
        let all = |latency: u32| {
            let (k, n) = successes_by_cell[&(latency, loss)];
            k == n
        };
        let safe = LATENCIES_MS
            .iter()
            .take_while(|&&l| all(l))
            .last()
            .map(|&l| f64::from(l));
        assert_eq!(entry["safe_latency_ms"].as_f64(), safe, "{entry}");
    }
    assert!(
        table.contains("## Safe envelope"),
        "no envelope in the table"
    );

    // No recordings: the sweep keeps the scores only.
    let run = |latency: u32, loss: &str, seed: u32| {
        out.join(format!(
            "runs/short-hover/lat{latency}-jit0-loss{loss}-burst0/seed{seed}"
        ))
    };
    let last = run(150, "0.2", 2);
    let score_path = last.join("short-hover/default-seed2/score.json");
    let score = std::fs::read(&score_path).unwrap();
    assert!(!last.join("short-hover/default-seed2/run.mcap").exists());

    // A rerun skips every run and writes the same CSV.
    let csv = std::fs::read(out.join("runs.csv")).unwrap();
    let again = sweep(&file, &out, &buses);
    assert!(again.contains("8 done, 0 to run"), "{again}");
    assert_eq!(std::fs::read(out.join("runs.csv")).unwrap(), csv);

    // A run deleted is run again, and scores the same byte for byte (the run ends at the
    // batch the ground station says it leaves after, not when its exit is noticed).
    std::fs::remove_dir_all(&last).unwrap();
    let resumed = sweep(&file, &out, &buses);
    assert!(resumed.contains("7 done, 1 to run"), "{resumed}");
    assert_eq!(
        String::from_utf8_lossy(&std::fs::read(&score_path).unwrap()),
        String::from_utf8_lossy(&score)
    );
    assert_eq!(
        without_run_times(&read_csv(&out.join("runs.csv"))),
        without_run_times(&rows)
    );
}
