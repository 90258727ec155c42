//! The sweep's results, in the sweep's directory: `runs.csv` (every run), `results.md` (the
//! cells' table, the safe envelope, the plots), `envelope.json`, and the SVG plots (one
//! panel per scenario's variant, jitter and burst loss): `success_vs_latency.svg` and
//! `stop_distance_vs_latency.svg` with one curve per loss rate, `success_heatmap.svg` over
//! latency × loss; and, when the sweep ran generated worlds, `generalization.md` and
//! `generalization.json` (their rates by kind of world, [`super::generalization`]). The text
//! and the plots are made by pure functions; [`write_outputs`] writes them.

use std::fmt::Write as _;
use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use serde::Serialize;

use super::SweepConfig;
use super::SweepError;
use super::aggregate::{Cell, Row, SafeLatency, Series, cells, distinct, envelope, series};
use super::generalization;
use super::grid::number;
use crate::report::plots::PlotError;
use crate::report::plots::tick;

/// Every run, one line each.
pub const CSV: &str = "runs.csv";
/// The cells' table, the envelope and the plots.
pub const MARKDOWN: &str = "results.md";
/// The safe envelope.
pub const ENVELOPE: &str = "envelope.json";
/// Success against latency, one curve per loss rate.
pub const SUCCESS_PLOT: &str = "success_vs_latency.svg";
/// Stop distance against latency, one curve per loss rate.
pub const STOP_PLOT: &str = "stop_distance_vs_latency.svg";
/// Success over latency × loss.
pub const HEATMAP: &str = "success_heatmap.svg";
/// The generated worlds' rates by kind, with their intervals.
pub const GENERALIZATION: &str = "generalization.md";
/// The same, as JSON.
pub const GENERALIZATION_JSON: &str = "generalization.json";

/// The plots' width, px.
const WIDTH_PX: u32 = 1000;
/// One panel's height, px.
const PANEL_HEIGHT_PX: u32 = 450;
/// The curves' colours, by loss rate (the report's palette).
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];
const FAIL: RGBColor = RGBColor(214, 39, 40);
const PASS: RGBColor = RGBColor(44, 160, 44);
const HALF: RGBColor = RGBColor(255, 187, 60);

/// The files written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OutputPaths {
    /// `runs.csv`.
    pub csv: PathBuf,
    /// `results.md`.
    pub markdown: PathBuf,
    /// `envelope.json`.
    pub envelope: PathBuf,
    /// The SVG plots.
    pub plots: Vec<PathBuf>,
    /// `generalization.md`, when the sweep ran generated worlds.
    pub generalization: Option<PathBuf>,
}

/// `envelope.json`.
#[derive(Serialize)]
struct EnvelopeFile<'a> {
    sweep: &'a str,
    rule: &'static str,
    seeds: &'a [u64],
    envelope: &'a [SafeLatency],
}

/// The envelope's rule, in words.
const RULE: &str = "the largest latency measured at which every seed succeeded, and at every \
                    smaller latency measured";

/// Writes every output of `rows` into `dir`; the paths and the envelope.
pub fn write_outputs(
    dir: &Path,
    config: &SweepConfig,
    rows: &[Row],
) -> Result<(OutputPaths, Vec<SafeLatency>), SweepError> {
    let cells = cells(rows);
    let envelope = envelope(&cells);
    let csv = dir.join(CSV);
    write_csv(&csv, rows)?;
    let mut plots = Vec::new();
    for (name, svg) in [
        (SUCCESS_PLOT, success_vs_latency_svg(&cells)),
        (STOP_PLOT, stop_distance_vs_latency_svg(&cells)),
        (HEATMAP, success_heatmap_svg(&cells)),
    ] {
        let path = dir.join(name);
        let svg = svg.map_err(|e| SweepError::Output {
            path: path.clone(),
            message: e.to_string(),
        })?;
        write(&path, svg.as_bytes())?;
        plots.push(path);
    }
    let markdown = dir.join(MARKDOWN);
    write(
        &markdown,
        markdown_text(config, rows.len(), &cells, &envelope).as_bytes(),
    )?;
    let json = dir.join(ENVELOPE);
    let file = EnvelopeFile {
        sweep: &config.name,
        rule: RULE,
        seeds: &config.seeds,
        envelope: &envelope,
    };
    let bytes = serde_json::to_vec_pretty(&file).map_err(|e| SweepError::Output {
        path: json.clone(),
        message: e.to_string(),
    })?;
    write(&json, &bytes)?;
    let groups = generalization::groups(rows);
    let generalization = if groups.is_empty() {
        None
    } else {
        let path = dir.join(GENERALIZATION);
        write(
            &path,
            generalization::markdown(&config.name, &groups).as_bytes(),
        )?;
        let json = dir.join(GENERALIZATION_JSON);
        let bytes = serde_json::to_vec_pretty(&groups).map_err(|e| SweepError::Output {
            path: json.clone(),
            message: e.to_string(),
        })?;
        write(&json, &bytes)?;
        Some(path)
    };
    let paths = OutputPaths {
        csv,
        markdown,
        envelope: json,
        plots,
        generalization,
    };
    Ok((paths, envelope))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    std::fs::write(path, bytes).map_err(|source| SweepError::File {
        path: path.to_path_buf(),
        source,
    })
}

fn write_csv(path: &Path, rows: &[Row]) -> Result<(), SweepError> {
    let csv_error = |source| SweepError::Csv {
        path: path.to_path_buf(),
        source,
    };
    let mut writer = csv::Writer::from_path(path).map_err(csv_error)?;
    for row in rows {
        writer.serialize(row).map_err(csv_error)?;
    }
    writer.flush().map_err(|source| SweepError::File {
        path: path.to_path_buf(),
        source,
    })
}

/// A probability as a percentage: `10 %`, `2.5 %`.
pub fn percent(p: f64) -> String {
    let text = format!("{:.3}", 100.0 * p);
    format!("{} %", text.trim_end_matches('0').trim_end_matches('.'))
}

/// `k/n` as `50 % (1/2)`.
pub fn share(k: usize, n: usize) -> String {
    format!("{:.0} % ({k}/{n})", 100.0 * k as f64 / n.max(1) as f64)
}

fn opt(v: Option<f64>, decimals: usize) -> String {
    v.map_or_else(|| "–".into(), |v| format!("{v:.decimals$}"))
}

/// The name of a series: `frontal-stop (k_prev 0.038), jitter 0 ms, burst loss 0 %`.
pub fn series_name(s: &Series) -> String {
    let variant = if s.variant == "default" {
        String::new()
    } else {
        format!(" ({})", s.variant)
    };
    format!(
        "{}{variant}, jitter {} ms, burst loss {}",
        s.scenario,
        number(s.jitter_ms),
        percent(s.burst_loss)
    )
}

/// The envelope, one line per series and loss rate.
pub fn envelope_text(envelope: &[SafeLatency]) -> String {
    let mut text = format!("safe envelope ({RULE}):\n");
    for e in envelope {
        let safe = e
            .safe_latency_ms
            .map_or_else(|| "none".into(), |l| format!("up to {} ms", number(l)));
        let failure = e.first_failure_ms.map_or_else(
            || "no failure measured".into(),
            |l| format!("a seed fails at {} ms", number(l)),
        );
        let _ = writeln!(
            text,
            "  {}, loss {}: {safe} ({failure})",
            series_name(&e.series),
            percent(e.loss)
        );
    }
    text
}

/// `results.md`.
pub fn markdown_text(
    config: &SweepConfig,
    runs: usize,
    cells: &[Cell],
    envelope: &[SafeLatency],
) -> String {
    let list = |values: &[f64], f: fn(f64) -> String| {
        values.iter().map(|&v| f(v)).collect::<Vec<_>>().join(", ")
    };
    let link = &config.link;
    let seeds: Vec<String> = config.seeds.iter().map(u64::to_string).collect();
    let mut md = format!("# Sweep `{}`\n\n", config.name);
    if !config.description.is_empty() {
        let _ = writeln!(md, "{}\n", config.description);
    }
    let _ = writeln!(
        md,
        "{runs} runs, lockstep: latency {} ms; jitter {} ms; loss {}; burst loss {}; seeds \
         {}; both directions of the link. A run succeeds when it misses none of its \
         scenario's expectations; a collision is a collision with a box or a crash.\n",
        list(&link.latency_ms, number),
        list(&link.jitter_ms, number),
        list(&link.loss, percent),
        list(&link.burst_loss, percent),
        seeds.join(", ")
    );
    let _ = writeln!(md, "## Cells\n");
    let _ = writeln!(
        md,
        "| scenario | variant | latency (ms) | jitter (ms) | loss | burst loss | success | \
         collisions | stop distance mean (m) | stop distance sd (m) | speed error RMS (%) | \
         time to complete (s) | failsafes |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
    );
    for c in cells {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            c.scenario,
            c.variant,
            number(c.link.latency_ms),
            number(c.link.jitter_ms),
            percent(c.link.loss),
            percent(c.link.burst_loss),
            share(c.successes, c.runs),
            share(c.collided, c.runs),
            opt(c.stop_distance_mean_m, 3),
            opt(c.stop_distance_sd_m, 3),
            opt(c.speed_error_mean_pct, 1),
            opt(c.time_to_complete_mean_s, 1),
            c.failsafes
        );
    }
    let _ = writeln!(
        md,
        "\nMeans over the runs that have the figure: the stop distance over those that \
         stopped after S_o (sd: sample standard deviation), the speed error over those with \
         a frontal displacement, the time to complete over those that completed.\n"
    );
    let _ = writeln!(md, "## Safe envelope\n\nThe safe latency: {RULE}.\n");
    let _ = writeln!(
        md,
        "| scenario | variant | jitter (ms) | burst loss | loss | safe up to (ms) | first \
         failure (ms) |\n|---|---|---:|---:|---:|---:|---:|"
    );
    for e in envelope {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            e.series.scenario,
            e.series.variant,
            number(e.series.jitter_ms),
            percent(e.series.burst_loss),
            percent(e.loss),
            e.safe_latency_ms.map_or_else(|| "none".into(), number),
            e.first_failure_ms.map_or_else(|| "–".into(), number)
        );
    }
    let _ = writeln!(md, "\n## Plots\n");
    for (file, caption) in [
        (
            SUCCESS_PLOT,
            "The share of seeds that succeeded against latency, one curve per loss rate.",
        ),
        (
            STOP_PLOT,
            "The mean stop distance against latency, one curve per loss rate; the bars are \
             ± one standard deviation.",
        ),
        (
            HEATMAP,
            "Success over latency × loss: each cell's seeds that succeeded.",
        ),
    ] {
        let _ = writeln!(md, "![{file}]({file})\n\n{caption}\n");
    }
    md
}

/// A plot of one panel per series, drawn by `panel`, as SVG text.
fn panels_svg(
    cells: &[Cell],
    panel: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>, &Series, &[&Cell]) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let groups = series(cells);
    let height = PANEL_HEIGHT_PX * groups.len().max(1) as u32;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, (WIDTH_PX, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((groups.len().max(1), 1));
        for (area, (s, group)) in areas.iter().zip(&groups) {
            panel(area, s, group)?;
        }
        root.present()?;
    }
    Ok(text)
}

/// The x range of `latencies`, with a margin.
fn latency_range(latencies: &[f64]) -> Range<f64> {
    let (min, max) = (
        latencies.first().copied().unwrap_or(0.0),
        latencies.last().copied().unwrap_or(0.0),
    );
    let pad = ((max - min) * 0.05).max(5.0);
    min - pad..max + pad
}

/// What a plot against latency shows.
struct AgainstLatency {
    /// The title, before the series' name.
    title: &'static str,
    /// The y axis.
    y_desc: &'static str,
    /// Where the legend goes (where the curves are least).
    legend: SeriesLabelPosition,
    /// Written on a panel where no cell has the figure.
    missing: &'static str,
    /// A cell's figure and its spread (0: no bar).
    value: fn(&Cell) -> Option<(f64, f64)>,
}

/// One panel of `what` for `series`: a curve against latency per loss rate, with ± spread
/// bars.
fn latency_panel(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    what: &AgainstLatency,
    series: &Series,
    y: Range<f64>,
    cells: &[&Cell],
) -> Result<(), PlotError> {
    let latencies = distinct(cells, |c| c.link.latency_ms);
    let x = latency_range(&latencies);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{}: {}", what.title, series_name(series)),
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(x.clone(), y.clone())?;
    chart
        .configure_mesh()
        .x_desc("link latency, both directions (ms)")
        .y_desc(what.y_desc)
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()?;
    if cells.iter().all(|c| (what.value)(c).is_none()) {
        let style = TextStyle::from(("sans-serif", 18)).pos(Pos::new(HPos::Center, VPos::Center));
        let middle = ((x.start + x.end) / 2.0, (y.start + y.end) / 2.0);
        chart.draw_series([Text::new(what.missing, middle, style)])?;
    }
    let losses = distinct(cells, |c| c.link.loss);
    for (k, &loss) in losses.iter().enumerate() {
        let color = PALETTE[k % PALETTE.len()];
        // The first curves wider, so that the later ones drawn over them leave them seen.
        let wider = 2 * (losses.len() - 1 - k) as u32;
        let mut at_loss: Vec<&Cell> = cells
            .iter()
            .copied()
            .filter(|c| c.link.loss == loss)
            .collect();
        at_loss.sort_by(|a, b| a.link.latency_ms.total_cmp(&b.link.latency_ms));
        let points: Vec<Option<(f64, f64, f64)>> = at_loss
            .iter()
            .map(|c| (what.value)(c).map(|(v, spread)| (c.link.latency_ms, v, spread)))
            .collect();
        // A line through consecutive points; a cell without the figure breaks it.
        for run in points.split(Option::is_none) {
            let line: Vec<(f64, f64)> = run.iter().flatten().map(|&(x, v, _)| (x, v)).collect();
            chart.draw_series(LineSeries::new(line, color.stroke_width(2 + wider)))?;
        }
        let present: Vec<(f64, f64, f64)> = points.iter().flatten().copied().collect();
        chart.draw_series(present.iter().filter(|p| p.2 > 0.0).map(|&(x, v, s)| {
            PathElement::new(vec![(x, v - s), (x, v + s)], color.stroke_width(1))
        }))?;
        chart
            .draw_series(
                present
                    .iter()
                    .map(|&(x, v, _)| Circle::new((x, v), 4 + wider, color.filled())),
            )?
            .label(format!("loss {}", percent(loss)))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .position(what.legend.clone())
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.6))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// `success_vs_latency.svg`: the share of seeds that succeeded, %.
pub fn success_vs_latency_svg(cells: &[Cell]) -> Result<String, PlotError> {
    let what = AgainstLatency {
        title: "Success against latency",
        y_desc: "seeds that succeeded (%)",
        legend: SeriesLabelPosition::LowerLeft,
        missing: "no run",
        value: |c| Some((100.0 * c.success_rate(), 0.0)),
    };
    panels_svg(cells, |area, s, group| {
        latency_panel(area, &what, s, -5.0..105.0, group)
    })
}

/// `stop_distance_vs_latency.svg`: the mean stop distance ± its standard deviation, m.
pub fn stop_distance_vs_latency_svg(cells: &[Cell]) -> Result<String, PlotError> {
    let top = cells
        .iter()
        .filter_map(|c| Some(c.stop_distance_mean_m? + c.stop_distance_sd_m.unwrap_or(0.0)))
        .fold(0.0, f64::max);
    let y = 0.0..if top > 0.0 { 1.15 * top } else { 1.0 };
    let what = AgainstLatency {
        title: "Stop distance against latency",
        y_desc: "stop distance after S_o (m)",
        legend: SeriesLabelPosition::UpperRight,
        missing: "no stop after S_o in these runs",
        value: |c| {
            c.stop_distance_mean_m
                .map(|m| (m, c.stop_distance_sd_m.unwrap_or(0.0)))
        },
    };
    panels_svg(cells, |area, s, group| {
        latency_panel(area, &what, s, y.clone(), group)
    })
}

/// The colour of a success rate: red at none, amber at half, green at all.
fn success_color(rate: f64) -> RGBColor {
    let (from, to, f) = if rate < 0.5 {
        (FAIL, HALF, 2.0 * rate)
    } else {
        (HALF, PASS, 2.0 * rate - 1.0)
    };
    let mix = |a: u8, b: u8| (f64::from(a) + (f64::from(b) - f64::from(a)) * f).round() as u8;
    RGBColor(mix(from.0, to.0), mix(from.1, to.1), mix(from.2, to.2))
}

/// The label at whole numbers of a categorical axis, nothing between.
fn category(names: &[String], v: f64) -> String {
    let k = v.round();
    if (v - k).abs() < 1e-6 && k >= 0.0 {
        names.get(k as usize).cloned().unwrap_or_default()
    } else {
        String::new()
    }
}

/// `success_heatmap.svg`: each cell of latency × loss coloured by its success, labelled with
/// its seeds that succeeded (`k/n`).
pub fn success_heatmap_svg(cells: &[Cell]) -> Result<String, PlotError> {
    panels_svg(cells, |area, s, group| {
        let latencies = distinct(group, |c| c.link.latency_ms);
        let losses = distinct(group, |c| c.link.loss);
        let x_names: Vec<String> = latencies.iter().map(|&l| number(l)).collect();
        let y_names: Vec<String> = losses.iter().map(|&l| percent(l)).collect();
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("Success over latency × loss: {}", series_name(s)),
                ("sans-serif", 20),
            )
            .margin(15)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(
                -0.5..latencies.len() as f64 - 0.5,
                -0.5..losses.len() as f64 - 0.5,
            )?;
        // One more label than categories makes plotters step by 1.
        let x_label = |v: &f64| category(&x_names, *v);
        let y_label = |v: &f64| category(&y_names, *v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("link latency, both directions (ms)")
            .y_desc("independent loss")
            .x_labels(latencies.len() + 1)
            .y_labels(losses.len() + 1)
            .x_label_formatter(&x_label)
            .y_label_formatter(&y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        let index =
            |values: &[f64], v: f64| values.iter().position(|&x| x == v).unwrap_or(0) as f64;
        let placed: Vec<(f64, f64, &Cell)> = group
            .iter()
            .map(|c| {
                (
                    index(&latencies, c.link.latency_ms),
                    index(&losses, c.link.loss),
                    *c,
                )
            })
            .collect();
        chart.draw_series(placed.iter().map(|&(x, y, c)| {
            Rectangle::new(
                [(x - 0.48, y - 0.48), (x + 0.48, y + 0.48)],
                success_color(c.success_rate()).filled(),
            )
        }))?;
        let style = TextStyle::from(("sans-serif", 16)).pos(Pos::new(HPos::Center, VPos::Center));
        chart.draw_series(placed.iter().map(|&(x, y, c)| {
            Text::new(format!("{}/{}", c.successes, c.runs), (x, y), style.clone())
        }))?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::LinkPoint;

    fn cell(latency_ms: f64, loss: f64, successes: usize, stop: Option<f64>) -> Cell {
        Cell {
            scenario: "frontal-stop".into(),
            variant: "k_prev 0.038".into(),
            link: LinkPoint {
                latency_ms,
                jitter_ms: 0.0,
                loss,
                burst_loss: 0.0,
            },
            runs: 2,
            successes,
            collided: 0,
            stops: usize::from(stop.is_some()) * 2,
            stop_distance_mean_m: stop,
            stop_distance_sd_m: stop.map(|_| 0.05),
            speed_error_mean_pct: Some(3.26),
            completions: 2,
            time_to_complete_mean_s: Some(28.04),
            failsafes: 0,
        }
    }

    fn grid() -> Vec<Cell> {
        vec![
            cell(0.0, 0.0, 2, Some(1.2)),
            cell(100.0, 0.0, 1, Some(1.1)),
            cell(0.0, 0.1, 2, None),
            cell(100.0, 0.1, 0, Some(0.9)),
        ]
    }

    fn config() -> SweepConfig {
        SweepConfig::parse(
            "name = \"t\"\nseeds = [1, 2]\n[[scenarios]]\npath = \"a.toml\"\n\
             [link]\nlatency_ms = [0, 100]\nloss = [0, 0.1]\n",
            "t.toml",
        )
        .unwrap()
    }

    #[test]
    fn numbers_read_as_people_write_them() {
        assert_eq!(percent(0.1), "10 %");
        assert_eq!(percent(0.025), "2.5 %");
        assert_eq!(percent(0.0), "0 %");
        assert_eq!(share(1, 2), "50 % (1/2)");
        assert_eq!(share(0, 0), "0 % (0/0)");
        assert_eq!(opt(None, 2), "–");
        assert_eq!(success_color(0.0), FAIL);
        assert_eq!(success_color(1.0), PASS);
        assert_eq!(success_color(0.5), HALF);
    }

    #[test]
    fn the_table_has_a_line_per_cell() {
        let cells = grid();
        let md = markdown_text(&config(), 8, &cells, &envelope(&cells));
        assert!(md.contains(
            "| frontal-stop | k_prev 0.038 | 100 | 0 | 0 % | 0 % | 50 % (1/2) | 0 % (0/2) | \
             1.100 | 0.050 | 3.3 | 28.0 | 0 |"
        ));
        assert!(md.contains("| 10 % | 0 % | 100 % (2/2) | 0 % (0/2) | – | – | 3.3 |"));
        assert!(md.contains("| frontal-stop | k_prev 0.038 | 0 | 0 % | 0 % | 0 | 100 |"));
        assert!(md.contains("| frontal-stop | k_prev 0.038 | 0 | 0 % | 10 % | 0 | 100 |"));
        assert!(md.contains("latency 0, 100 ms; jitter 0 ms; loss 0 %, 10 %"));
        for plot in [SUCCESS_PLOT, STOP_PLOT, HEATMAP] {
            assert!(md.contains(&format!("![{plot}]({plot})")));
        }
    }

    #[test]
    fn the_envelope_text_names_each_loss() {
        let text = envelope_text(&envelope(&grid()));
        assert!(text.contains(
            "frontal-stop (k_prev 0.038), jitter 0 ms, burst loss 0 %, loss 0 %: up to 0 ms \
             (a seed fails at 100 ms)"
        ));
        assert!(text.contains("loss 10 %: up to 0 ms"));
    }

    #[test]
    fn the_plots_draw_a_curve_per_loss_and_a_square_per_cell() {
        let cells = grid();
        for svg in [
            success_vs_latency_svg(&cells).unwrap(),
            stop_distance_vs_latency_svg(&cells).unwrap(),
        ] {
            assert!(svg.contains("loss 0 %"), "{svg}");
            assert!(svg.contains("loss 10 %"));
            assert!(svg.matches("<polyline").count() >= 2);
        }
        let heat = success_heatmap_svg(&cells).unwrap();
        for label in ["2/2", "1/2", "0/2"] {
            assert!(heat.contains(&format!("\n{label}\n</text>")), "{label}");
        }
        assert_eq!(heat.matches("\n2/2\n</text>").count(), 2);
    }
}
