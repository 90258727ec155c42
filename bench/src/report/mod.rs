//! `bench report RUN.mcap`: a run's report from its recording (issue 7): `report.md`, the
//! SVG plots it shows (the trajectory, the flow as in Fig. 5, η as in Fig. 6, the navigation
//! states, the link) and `report.json`, the header's figures.
//!
//! - [`series`]: the figures and the plots' time series, pure.
//! - [`plots`]: the plots (plotters, SVG).
//!
//! This module does the I/O: it reads the recording's channels (below) and writes the
//! files. A channel that is missing leaves its plot out, with the reason in the report;
//! channels it does not use are skipped.

pub mod plots;
pub mod series;
#[cfg(test)]
mod tests;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use protocol::link::codec::{LinkDecodeError, decode_json};
use protocol::link::recording::{RecordingError, RecordingReader, Sample};
use serde::Serialize;
use serde::de::DeserializeOwned;
use thiserror::Error;

use self::plots::PlotError;
use self::series::{DirectionFigures, Fit, Projection, RunData, RunFigures};

/// The channels of a run's recording that the report reads (protocol/README.md, section 8).
pub mod channel {
    /// The true state at every IMU sample (`VehicleTruth`).
    pub const TRUTH_STATE: &str = "bench/truth/state";
    /// The truth of every capture (`FrameTruth`).
    pub const TRUTH_FRAME: &str = "bench/truth/frame";
    /// The bench's world (`World`), once at the start.
    pub const WORLD: &str = "bench/world";
    /// The guidance as the ground station sent it (`Guidance`).
    pub const GUIDANCE: &str = "gcs/tx/guidance";
    /// The ground station's diagnostics of `cam_f`'s frames (`FrameDiagnostics`).
    pub const DIAG_FRONT: &str = "gcs/diag/frame/front";
    /// The same of `cam_d`'s frames.
    pub const DIAG_DOWN: &str = "gcs/diag/frame/down";
    /// The navigation state's transitions (`NavTransition`).
    pub const TRANSITION: &str = "gcs/diag/transition";
    /// What the link emulator did with each message (`LinkFate`).
    pub const LINK_FATE: &str = "bench/link/fate";
    /// The simulated CAN bus's load each second.
    pub const CAN_LOAD: &str = "bench/can/load";
}

/// A report that cannot be made.
#[derive(Debug, Error)]
pub enum ReportError {
    /// The recording cannot be opened or read.
    #[error("{}", recording_message(path, source))]
    Recording {
        /// The recording.
        path: PathBuf,
        /// Why.
        #[source]
        source: RecordingError,
    },
    /// A message of a channel the report uses is not what the channel carries.
    #[error("the recording {}: channel `{key}` at {log_time_s:.6} s: {source}", path.display())]
    Decode {
        /// The recording.
        path: PathBuf,
        /// The channel.
        key: String,
        /// The message's log time, s.
        log_time_s: f64,
        /// Why.
        #[source]
        source: LinkDecodeError,
    },
    /// A plot cannot be drawn.
    #[error("drawing {}: {source}", path.display())]
    Plot {
        /// The plot's file.
        path: PathBuf,
        /// Why.
        #[source]
        source: PlotError,
    },
    /// `report.json` cannot be encoded.
    #[error("encoding {}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// A file or the output directory cannot be written.
    #[error("writing {}: {source}", path.display())]
    Write {
        /// The file or directory.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// The message of [`ReportError::Recording`]: the path, unless the source names it already.
fn recording_message(path: &Path, source: &RecordingError) -> String {
    match source {
        RecordingError::File { .. } => source.to_string(),
        _ => format!("the recording {}: {source}", path.display()),
    }
}

/// The files a report wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportPaths {
    /// `report.md`.
    pub markdown: PathBuf,
    /// `report.json`.
    pub json: PathBuf,
    /// The SVG plots, in the report's order.
    pub plots: Vec<PathBuf>,
}

/// Where the report of `recording` goes by default: the recording's directory.
pub fn default_out_dir(recording: &Path) -> PathBuf {
    match recording.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Reads the run's recording at `recording` and writes its report into `out_dir` (created
/// if missing): the SVG plots, then `report.md` and `report.json`.
pub fn write_report(recording: &Path, out_dir: &Path) -> Result<ReportPaths, ReportError> {
    let data = read_run(recording)?;
    let figures = series::run_figures(&data);
    std::fs::create_dir_all(out_dir).map_err(|source| ReportError::Write {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut shown = Vec::new();
    let mut left_out = Vec::new();
    for plot in plots(&data) {
        match plot.svg {
            Ok(svg) => {
                let path = out_dir.join(plot.file);
                let svg = svg.map_err(|source| ReportError::Plot {
                    path: path.clone(),
                    source,
                })?;
                write_file(&path, svg.as_bytes())?;
                shown.push(Shown {
                    file: plot.file,
                    caption: plot.caption,
                    notes: plot.notes,
                    path,
                });
            }
            Err(reason) => left_out.push(format!("`{}`: {reason}", plot.file)),
        }
    }
    let markdown = out_dir.join("report.md");
    write_file(
        &markdown,
        markdown_report(recording, &figures, &shown, &left_out).as_bytes(),
    )?;
    let json = out_dir.join("report.json");
    let report = JsonReport {
        recording: recording.display().to_string(),
        figures: &figures,
        plots: shown.iter().map(|s| s.file).collect(),
        left_out: &left_out,
    };
    let bytes = serde_json::to_vec_pretty(&report).map_err(|source| ReportError::Json {
        path: json.clone(),
        source,
    })?;
    write_file(&json, &bytes)?;
    Ok(ReportPaths {
        markdown,
        json,
        plots: shown.into_iter().map(|s| s.path).collect(),
    })
}

/// `report.json`.
#[derive(Serialize)]
struct JsonReport<'a> {
    /// The recording read.
    recording: String,
    #[serde(flatten)]
    figures: &'a RunFigures,
    /// The plots written.
    plots: Vec<&'static str>,
    /// The plots left out, and why.
    left_out: &'a [String],
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), ReportError> {
    std::fs::write(path, bytes).map_err(|source| ReportError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// The decoded channels of the recording at `path`.
fn read_run(path: &Path) -> Result<RunData, ReportError> {
    let recording = |source| ReportError::Recording {
        path: path.to_path_buf(),
        source,
    };
    let mut data = RunData::default();
    for sample in RecordingReader::open(path).map_err(recording)? {
        let sample = sample.map_err(recording)?;
        data.end_s = data.end_s.max(sample.log_time_ns as f64 * 1e-9);
        match sample.key.as_str() {
            channel::TRUTH_STATE => data.truth.push(decode(path, &sample)?),
            channel::TRUTH_FRAME => data.frames.push(decode(path, &sample)?),
            channel::WORLD => data.world = Some(decode(path, &sample)?),
            channel::GUIDANCE => data.guidance.push(decode(path, &sample)?),
            channel::DIAG_FRONT | channel::DIAG_DOWN => {
                data.diagnostics.push(decode(path, &sample)?)
            }
            channel::TRANSITION => data.transitions.push(decode(path, &sample)?),
            channel::LINK_FATE => data.fates.push(decode(path, &sample)?),
            channel::CAN_LOAD => data.can_load.push(decode(path, &sample)?),
            _ => {}
        }
    }
    Ok(data)
}

fn decode<T: DeserializeOwned>(path: &Path, sample: &Sample) -> Result<T, ReportError> {
    decode_json(&sample.data).map_err(|source| ReportError::Decode {
        path: path.to_path_buf(),
        key: sample.key.clone(),
        log_time_s: sample.log_time_ns as f64 * 1e-9,
        source,
    })
}

/// A plot of the report.
struct Plot {
    file: &'static str,
    caption: &'static str,
    /// The SVG, or why the plot is left out.
    svg: Result<Result<String, PlotError>, &'static str>,
    /// What the plot lacks.
    notes: Vec<&'static str>,
}

/// A plot written.
struct Shown {
    file: &'static str,
    caption: &'static str,
    notes: Vec<&'static str>,
    path: PathBuf,
}

/// The report's plots, in order.
fn plots(data: &RunData) -> Vec<Plot> {
    let time = series::time_range(data);
    let spans = series::state_spans(&data.guidance);
    let track = series::track_pieces(&data.truth, &spans);
    let world = data.world.as_ref();
    let top = series::map_view(
        &track,
        world,
        Projection::Top,
        Fit::Aspect(plots::TOP_VIEW_ASPECT),
    );
    let views = top.and_then(|top| {
        let across = Fit::Across(top.bounds.x.clone());
        series::map_view(&track, world, Projection::Side, across).map(|side| (top, side))
    });
    let no_truth_frames = data
        .frames
        .is_empty()
        .then_some("no `bench/truth/frame` in the recording: the truth is not drawn.");
    vec![
        Plot {
            file: "trajectory.svg",
            caption: "The true trajectory from above (x forward, y right, down the page) and \
                      from the side, coloured by navigation state; the world's boxes in grey.",
            svg: views
                .map(|(top, side)| plots::trajectory_svg(&top, &side))
                .ok_or("no true state (`bench/truth/state`) in the recording."),
            notes: world
                .is_none()
                .then_some("no world (`bench/world`) in the recording: no boxes drawn.")
                .into_iter()
                .collect(),
        },
        Plot {
            file: "flow.svg",
            caption: "As Fig. 5: the forward flow Ṽ_OFx that the ground station measured on \
                      `cam_d`, its set point (eq. 40) and the true flow; the lateral flow \
                      below. The axes leave out brief excursions (taking off, landing).",
            svg: series::flow_series(data)
                .map(|flow| plots::flow_svg(&flow, time.clone()))
                .ok_or(
                    "no flow from `cam_d` in the guidance (`gcs/tx/guidance`): a run without \
                     cameras or without a ground station.",
                ),
            notes: no_truth_frames.into_iter().collect(),
        },
        Plot {
            file: "eta.svg",
            caption: "As Fig. 6: the inverse time-to-contact η that the ground station \
                      measured on `cam_f`, the true η, and the threshold ε_obs of S_o. The \
                      axis leaves out brief excursions (taking off, landing).",
            svg: series::eta_series(data)
                .map(|eta| plots::eta_svg(&eta, time.clone()))
                .ok_or(
                    "no η from `cam_f` in the guidance (`gcs/tx/guidance`): a run without \
                     cameras or without a ground station.",
                ),
            notes: no_truth_frames
                .into_iter()
                .chain(data.diagnostics.is_empty().then_some(
                    "no ground-station diagnostics (`gcs/diag/frame/*`): ε_obs is not drawn.",
                ))
                .collect(),
        },
        Plot {
            file: "states.svg",
            caption: "The navigation state (Fig. 3) of the guidance over time, and when the \
                      alarms S_o and S1–S4 were raised.",
            svg: (!spans.is_empty())
                .then(|| {
                    let alarms = series::alarm_spans(&data.guidance);
                    plots::states_svg(&spans, &alarms, time.clone())
                })
                .ok_or("no guidance (`gcs/tx/guidance`) in the recording."),
            notes: Vec::new(),
        },
        Plot {
            file: "link.svg",
            caption: "The latency the link applied to each delivered message against its \
                      send time, per direction; below, the share of the messages sent in each \
                      second that were lost.",
            svg: series::link_series(&data.fates)
                .map(|link| plots::link_svg(&link, time.clone()))
                .ok_or("no link fates (`bench/link/fate`): a run with the link off."),
            notes: Vec::new(),
        },
        Plot {
            file: "can.svg",
            caption: "The simulated CAN bus's load in each second, stuff bits and \
                      intermissions included: all frames, and the IMU with the commands that \
                      answer it, against the bitrate.",
            svg: series::can_series(&data.can_load)
                .map(|can| plots::can_svg(&can, time.clone()))
                .ok_or("no CAN load (`bench/can/load`): a run on the ideal bus."),
            notes: Vec::new(),
        },
    ]
}

/// `report.md`.
fn markdown_report(
    recording: &Path,
    figures: &RunFigures,
    shown: &[Shown],
    left_out: &[String],
) -> String {
    let mut md = String::new();
    write_markdown(&mut md, recording, figures, shown, left_out)
        .expect("formatting into a String does not fail");
    md
}

fn write_markdown(
    md: &mut String,
    recording: &Path,
    figures: &RunFigures,
    shown: &[Shown],
    left_out: &[String],
) -> std::fmt::Result {
    writeln!(md, "# Run report\n")?;
    writeln!(
        md,
        "Recording `{}`: {:.3} s of simulation time.\n",
        recording.display(),
        figures.duration_s
    )?;
    writeln!(md, "## Navigation\n")?;
    if figures.states.is_empty() {
        writeln!(md, "No guidance in the recording: no navigation states.\n")?;
    } else {
        let path: Vec<String> = figures
            .states
            .iter()
            .map(|s| format!("{:?}", s.state))
            .collect();
        writeln!(md, "States visited: {}.\n", path.join(" → "))?;
        writeln!(
            md,
            "| state | from (s) | to (s) | for (s) |\n|---|---:|---:|---:|"
        )?;
        for s in &figures.states {
            writeln!(
                md,
                "| {:?} | {:.3} | {:.3} | {:.3} |",
                s.state,
                s.start_s,
                s.end_s,
                s.end_s - s.start_s
            )?;
        }
        writeln!(md)?;
    }
    if figures.transitions.is_empty() {
        writeln!(md, "No transitions on `gcs/diag/transition`.\n")?;
    } else {
        writeln!(md, "| time (s) | from | to | cause |\n|---:|---|---|---|")?;
        for t in &figures.transitions {
            writeln!(
                md,
                "| {:.3} | {:?} | {:?} | {} |",
                t.t_s, t.from, t.to, t.cause
            )?;
        }
        writeln!(md)?;
    }
    match figures.eta_threshold_per_s {
        Some(eta) => writeln!(md, "ε_obs, the threshold of S_o (eq. 20): {eta:.3} 1/s.\n")?,
        None => writeln!(md, "ε_obs unknown: no ground-station diagnostics.\n")?,
    }
    writeln!(md, "## Obstacles\n")?;
    match &figures.closest_obstacle {
        Some(c) => writeln!(
            md,
            "Closest approach (true position against the world's boxes): **{:.3} m** from \
             box {} at {:.3} s, at x = {:.2} m, y = {:.2} m, altitude {:.2} m.\n",
            c.distance_m, c.box_index, c.t_s, c.position_m[0], c.position_m[1], -c.position_m[2]
        )?,
        None => writeln!(
            md,
            "No distance to obstacles: the recording has no world (`bench/world`), no box in \
             it, or no true state.\n"
        )?,
    }
    writeln!(md, "## Link\n")?;
    let link = &figures.link;
    if link.downlink.sent + link.uplink.sent == 0 {
        writeln!(
            md,
            "No link fates (`bench/link/fate`): a run with the link off."
        )?;
    } else {
        writeln!(
            md,
            "| direction | sent | delivered | lost | lost by cause | latency mean (ms) | \
             p50 (ms) | p99 (ms) | max (ms) |\n|---|---:|---:|---:|---|---:|---:|---:|---:|"
        )?;
        for (name, d) in [
            ("downlink (vehicle → ground station)", &link.downlink),
            ("uplink (ground station → vehicle)", &link.uplink),
        ] {
            writeln!(md, "| {name} | {} |", direction_row(d))?;
        }
    }
    writeln!(md, "\n## CAN bus\n")?;
    match &figures.can_bus {
        None => writeln!(md, "The ideal bus (`[can_bus] ideal`): no load counted.")?,
        Some(can) => {
            writeln!(
                md,
                "Load {:.1} % on average, {:.1} % in the busiest second.\n",
                100.0 * can.mean_load,
                100.0 * can.peak_load
            )?;
            writeln!(md, "| data type | load (%) |\n|---|---:|")?;
            for (name, load) in &can.by_type {
                writeln!(md, "| {name} | {:.2} |", 100.0 * load)?;
            }
        }
    }
    writeln!(md, "\n## Plots\n")?;
    for s in shown {
        writeln!(md, "![{}]({})\n\n{}\n", s.file, s.file, s.caption)?;
        for note in &s.notes {
            writeln!(md, "Note: {note}\n")?;
        }
    }
    if !left_out.is_empty() {
        writeln!(md, "Left out:\n")?;
        for reason in left_out {
            writeln!(md, "- {reason}")?;
        }
    }
    Ok(())
}

/// The cells of one direction in the link table, after its name.
fn direction_row(d: &DirectionFigures) -> String {
    let lost = if d.sent > 0 {
        format!(
            "{} ({:.1} %)",
            d.lost,
            100.0 * d.lost as f64 / d.sent as f64
        )
    } else {
        "0".into()
    };
    let causes: Vec<String> = d
        .lost_by_cause
        .iter()
        .map(|(cause, n)| format!("{cause} {n}"))
        .collect();
    let latency = d.latency.map_or_else(
        || "– | – | – | –".into(),
        |l| {
            format!(
                "{:.1} | {:.1} | {:.1} | {:.1}",
                l.mean_ms, l.p50_ms, l.p99_ms, l.max_ms
            )
        },
    );
    format!(
        "{} | {} | {lost} | {} | {latency}",
        d.sent,
        d.delivered,
        if causes.is_empty() {
            "–".into()
        } else {
            causes.join(", ")
        }
    )
}
