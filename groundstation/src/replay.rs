//! Offline replay (`groundstation replay`): a recording (`bench render`,
//! [`protocol::link::recording`]) fed through [`Perception`] as the live node feeds it, and
//! each frame's guidance scored against the truth of that capture.
//!
//! Feeding ([`replay`]): the samples come in log-time order; those of one log time are one
//! delivery batch, handled as `node.rs` handles a batch (by their own stamp, then topic, then
//! bytes), telemetry to [`Perception::on_telemetry`], frames to [`Perception::on_frame`] with
//! the log time as their arrival, then [`Perception::tick`] at the batch's time. The truths
//! (`bench/truth/frame`) are kept aside for the scoring.
//!
//! Scoring ([`score`], pure):
//!
//! - `cam_d`: the flow of a frame pair is the mean over the interval between the two frames,
//!   so Ṽ_OFx, Ṽ_OFy (eq. 10) and Ṽ_OFz (eq. 15) of frame `seq` are compared with the mean of
//!   the truths of frames `seq − 1` and `seq`: the RMS of the 2-D flow error, in px/s and as
//!   a percentage of the mean true flow, for the guidance's flow and for the uncompensated
//!   mean flow, and the RMS error of the divergence.
//! - `cam_f`: η (eq. 19) is carried to the frame's own time by the pipeline, so it is compared
//!   with the truth of its own capture: the relative error (η − η_true)/η_true per band of the
//!   true depth along `cam_f`'s axis.
//! - The alarms: the capture time (and true frontal distance) of the first frame whose
//!   guidance raises S_o, and the first times of S1–S4.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use protocol::SimTime;
use protocol::link::bench::FrameTruth;
use protocol::link::codec::{decode_json, message_time};
use protocol::link::gcs_to_vehicle::{Alarms, Guidance};
use protocol::link::recording::{RecordingError, RecordingReader, Sample, relative_key};
use protocol::link::vehicle_to_gcs::Telemetry;
use protocol::link::{BenchTopic, CameraFrame, CameraId, KeyError, Keys, LinkTopic, Side};
use serde::Serialize;
use thiserror::Error;

use crate::config::GcsConfig;
use crate::perception::Perception;
use crate::vision::pipeline::PipelineError;

/// A replay that cannot run.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// The recording cannot be read.
    #[error(transparent)]
    Recording(#[from] RecordingError),
    /// The configuration is refused by the pipeline.
    #[error(transparent)]
    Perception(#[from] PipelineError),
    /// The keys of the default vehicle (never fails).
    #[error(transparent)]
    Key(#[from] KeyError),
}

/// What the perception made of one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// The guidance it produced.
    pub guidance: Guidance,
    /// Whether the frame gave a measurement (the guidance otherwise repeats older values).
    pub measured: bool,
    /// `cam_d`'s mean flow without rotation compensation, px/s, when it gave one.
    pub raw_flow_px_s: Option<[f64; 2]>,
}

/// Everything a replay produced, in processing order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Replayed {
    /// One per frame that gave guidance.
    pub frames: Vec<FrameResult>,
    /// The truth of every capture.
    pub truths: Vec<FrameTruth>,
    /// Frames handled.
    pub frame_count: u64,
    /// Frames that gave a measurement.
    pub measured: u64,
    /// Frames the perception refused.
    pub errors: u64,
    /// Samples that did not decode.
    pub malformed: u64,
    /// Samples on channels the replay does not use.
    pub ignored: u64,
    /// Whether the guidance's flow was rotation-compensated.
    pub rotation_compensation: bool,
}

/// Where a recorded channel goes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Route {
    /// A topic the ground station receives.
    Link(LinkTopic),
    /// The bench's truth of each capture.
    Truth,
}

/// The channels the replay reads: the ground station's `rx` keys and the frame truth.
fn routes() -> Result<HashMap<String, Route>, ReplayError> {
    let keys = Keys::new(Keys::DEFAULT_VEHICLE)?;
    let mut routes = HashMap::new();
    for topic in LinkTopic::ALL
        .into_iter()
        .filter(|t| t.sender() == Side::Vehicle)
    {
        routes.insert(
            relative_key(&keys.rx(topic))?.to_owned(),
            Route::Link(topic),
        );
    }
    let truth = keys.bench(BenchTopic::FrameTruth);
    routes.insert(relative_key(&truth)?.to_owned(), Route::Truth);
    Ok(routes)
}

/// Feeds `samples` (in log-time order) to a perception configured by `config`, as the live
/// node would.
pub fn replay<E>(
    samples: impl IntoIterator<Item = Result<Sample, E>>,
    config: &GcsConfig,
) -> Result<Replayed, E>
where
    E: From<ReplayError>,
{
    let routes = routes()?;
    let mut perception =
        Perception::new(config.perception, config.vision.clone(), config.navigation)
            .map_err(|e| E::from(ReplayError::from(e)))?;
    let mut out = Replayed {
        rotation_compensation: config.perception.rotation_compensation,
        ..Replayed::default()
    };
    let mut batch: Vec<(LinkTopic, Vec<u8>)> = Vec::new();
    let mut batch_time: Option<SimTime> = None;
    for sample in samples {
        let sample = sample?;
        let t = sample.log_time();
        if batch_time.is_some_and(|b| b != t) {
            handle_batch(&mut perception, &mut batch, batch_time, &mut out);
        }
        batch_time = Some(t);
        match routes.get(&sample.key) {
            Some(Route::Link(topic)) => batch.push((*topic, sample.data)),
            Some(Route::Truth) => match decode_json::<FrameTruth>(&sample.data) {
                Ok(truth) => out.truths.push(truth),
                Err(e) => {
                    out.malformed += 1;
                    tracing::warn!(error = %e, "malformed frame truth");
                }
            },
            None => out.ignored += 1,
        }
    }
    handle_batch(&mut perception, &mut batch, batch_time, &mut out);
    let stats = perception.stats();
    (out.frame_count, out.measured, out.errors) = (stats.frames, stats.measured, stats.errors);
    Ok(out)
}

/// One delivery batch, in the live node's order; then the staleness check at its time.
fn handle_batch(
    perception: &mut Perception,
    batch: &mut Vec<(LinkTopic, Vec<u8>)>,
    time: Option<SimTime>,
    out: &mut Replayed,
) {
    let Some(arrival) = time else { return };
    let order = |topic: &LinkTopic| LinkTopic::ALL.iter().position(|t| t == topic);
    batch.sort_by_cached_key(|(topic, bytes)| {
        (
            message_time(*topic, bytes).ok(),
            order(topic),
            bytes.clone(),
        )
    });
    for (topic, bytes) in batch.drain(..) {
        match topic {
            LinkTopic::Telemetry => match decode_json::<Telemetry>(&bytes) {
                Ok(t) => perception.on_telemetry(&t),
                Err(e) => {
                    out.malformed += 1;
                    tracing::warn!(error = %e, "malformed telemetry");
                }
            },
            LinkTopic::Camera(_) => match CameraFrame::decode(&bytes) {
                Ok(frame) => handle_frame(perception, &frame, arrival, out),
                Err(e) => {
                    out.malformed += 1;
                    tracing::warn!(error = %e, "malformed camera frame");
                }
            },
            _ => out.ignored += 1,
        }
    }
    // Staleness reports: none over a perfect link, but run as live.
    perception.tick(arrival);
}

/// One frame: its guidance, whether it measured, and `cam_d`'s uncompensated flow.
fn handle_frame(
    perception: &mut Perception,
    frame: &CameraFrame,
    arrival: SimTime,
    out: &mut Replayed,
) {
    let before = perception.stats().measured;
    match perception.on_frame(frame, arrival) {
        Ok(guidance) => {
            let measured = perception.stats().measured > before;
            let raw_flow_px_s = match (measured, frame.camera) {
                (true, CameraId::Down) => perception.down().map(|m| m.raw_flow_px_s),
                _ => None,
            };
            out.frames.push(FrameResult {
                guidance,
                measured,
                raw_flow_px_s,
            });
        }
        Err(e) => {
            tracing::warn!(error = %e, camera = ?frame.camera, seq = frame.seq, "frame not used")
        }
    }
}

/// Replays the recording at `path` with `config` and scores it.
pub fn replay_file(path: &Path, config: &GcsConfig) -> Result<Report, ReplayError> {
    let reader = RecordingReader::open(path)?;
    let replayed = replay(reader.map(|s| s.map_err(ReplayError::from)), config)?;
    Ok(score(&replayed))
}

/// The bands of true depth ahead in which η is scored, m.
pub const ETA_BANDS_M: [(f64, f64); 4] = [(0.5, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0)];

/// An RMS flow error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FlowScore {
    /// The RMS of the 2-D error vector, px/s.
    pub rms_error_px_s: f64,
    /// The same as a percentage of the mean true flow (`None` when that is zero).
    pub rms_error_percent: Option<f64>,
}

/// `cam_d`'s scores.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DownScore {
    /// Frames scored (measured, with the truths of both ends of their interval).
    pub scored: usize,
    /// The mean magnitude of the true flow at the intervals' middles, px/s.
    pub mean_true_flow_px_s: Option<f64>,
    /// The guidance's Ṽ_OFx, Ṽ_OFy (compensated unless `rotation_compensation` is off).
    pub flow: Option<FlowScore>,
    /// The mean flow without compensation.
    pub raw_flow: Option<FlowScore>,
    /// The RMS error of Ṽ_OFz, 1/s.
    pub divergence_rms_error_per_s: Option<f64>,
}

/// η's relative error in one band of true depth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EtaBand {
    /// The band's near end (included), m.
    pub min_m: f64,
    /// Its far end (excluded), m.
    pub max_m: f64,
    /// Frames scored in it.
    pub count: usize,
    /// The mean of |η − η_true| / η_true.
    pub mean_relative_error: Option<f64>,
    /// The largest.
    pub max_relative_error: Option<f64>,
    /// The mean of (η − η_true) / η_true: positive when η reads high.
    pub bias: Option<f64>,
}

/// The first frame whose guidance raised S_o.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ObstacleRaised {
    /// Its capture time, s.
    pub capture_s: f64,
    /// The true distance along body X to the obstacle then, m.
    pub frontal_distance_m: Option<f64>,
}

/// When the alarms first rose (capture times of the first frames raising them, s).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FirstAlarms {
    /// S_o (eq. 20).
    pub s_o: Option<ObstacleRaised>,
    /// S1 (eq. 23).
    pub s1_s: Option<f64>,
    /// S2 (eq. 24).
    pub s2_s: Option<f64>,
    /// S3 (eq. 25).
    pub s3_s: Option<f64>,
    /// S4 (eq. 26).
    pub s4_s: Option<f64>,
}

/// The error figures of a replay.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Frames handled.
    pub frames: u64,
    /// Frames that gave a measurement.
    pub measured: u64,
    /// Frames the perception refused.
    pub errors: u64,
    /// Samples that did not decode.
    pub malformed: u64,
    /// Samples on channels the replay does not use (events, other keys).
    pub ignored: u64,
    /// Whether the guidance's flow was rotation-compensated.
    pub rotation_compensation: bool,
    /// `cam_d`.
    pub down: DownScore,
    /// `cam_f`'s η by band of true depth.
    pub eta_bands: Vec<EtaBand>,
    /// The alarms.
    pub alarms: FirstAlarms,
}

fn mean(values: impl IntoIterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values
        .into_iter()
        .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

fn rms(squares: &[f64]) -> Option<f64> {
    mean(squares.iter().copied()).map(f64::sqrt)
}

/// Scores a replay against its truths.
pub fn score(replayed: &Replayed) -> Report {
    let truths: HashMap<u32, &FrameTruth> = replayed.truths.iter().map(|t| (t.seq, t)).collect();
    Report {
        frames: replayed.frame_count,
        measured: replayed.measured,
        errors: replayed.errors,
        malformed: replayed.malformed,
        ignored: replayed.ignored,
        rotation_compensation: replayed.rotation_compensation,
        down: score_down(&replayed.frames, &truths),
        eta_bands: score_eta(&replayed.frames, &truths),
        alarms: first_alarms(&replayed.frames, &truths),
    }
}

fn measured(frames: &[FrameResult], camera: CameraId) -> impl Iterator<Item = &FrameResult> {
    frames
        .iter()
        .filter(move |f| f.measured && f.guidance.camera == camera)
}

fn score_down(frames: &[FrameResult], truths: &HashMap<u32, &FrameTruth>) -> DownScore {
    let (mut flow, mut raw, mut divergence, mut speed) = (vec![], vec![], vec![], vec![]);
    let squared = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2);
    for f in measured(frames, CameraId::Down) {
        let g = &f.guidance;
        let Some(seq) = g.frame_seq.checked_sub(1) else {
            continue;
        };
        let (Some(a), Some(b)) = (truths.get(&seq), truths.get(&g.frame_seq)) else {
            continue;
        };
        let (Some(fa), Some(fb), Some(x), Some(y)) = (
            a.flow_down_px_s,
            b.flow_down_px_s,
            g.flow_x_px_s,
            g.flow_y_px_s,
        ) else {
            continue;
        };
        let truth = [(fa[0] + fb[0]) / 2.0, (fa[1] + fb[1]) / 2.0];
        speed.push(truth[0].hypot(truth[1]));
        flow.push(squared([x, y], truth));
        if let Some(r) = f.raw_flow_px_s {
            raw.push(squared(r, truth));
        }
        if let (Some(da), Some(db), Some(d)) = (
            a.divergence_down_per_s,
            b.divergence_down_per_s,
            g.divergence_per_s,
        ) {
            divergence.push((d - (da + db) / 2.0).powi(2));
        }
    }
    let mean_true_flow_px_s = mean(speed.iter().copied());
    let flow_score = |squares: &[f64]| {
        rms(squares).map(|e| FlowScore {
            rms_error_px_s: e,
            rms_error_percent: mean_true_flow_px_s
                .filter(|m| *m > 0.0)
                .map(|m| 100.0 * e / m),
        })
    };
    DownScore {
        scored: speed.len(),
        mean_true_flow_px_s,
        flow: flow_score(&flow),
        raw_flow: flow_score(&raw),
        divergence_rms_error_per_s: rms(&divergence),
    }
}

fn score_eta(frames: &[FrameResult], truths: &HashMap<u32, &FrameTruth>) -> Vec<EtaBand> {
    let errors: Vec<(f64, f64)> = measured(frames, CameraId::Front)
        .filter_map(|f| {
            let truth = truths.get(&f.guidance.frame_seq)?;
            let (depth, eta_true) = (truth.depth_front_m?, truth.eta_per_s?);
            let eta = f.guidance.eta_per_s?;
            (eta_true > 0.0).then(|| (depth, (eta - eta_true) / eta_true))
        })
        .collect();
    ETA_BANDS_M
        .iter()
        .map(|&(min_m, max_m)| {
            let band: Vec<f64> = errors
                .iter()
                .filter(|(d, _)| (min_m..max_m).contains(d))
                .map(|(_, e)| *e)
                .collect();
            EtaBand {
                min_m,
                max_m,
                count: band.len(),
                mean_relative_error: mean(band.iter().map(|e| e.abs())),
                max_relative_error: band.iter().map(|e| e.abs()).reduce(f64::max),
                bias: mean(band.iter().copied()),
            }
        })
        .collect()
}

fn first_alarms(frames: &[FrameResult], truths: &HashMap<u32, &FrameTruth>) -> FirstAlarms {
    let first = |raised: fn(&Alarms) -> bool| {
        frames
            .iter()
            .map(|f| &f.guidance)
            .filter(|g| raised(&g.alarms))
            .min_by_key(|g| g.capture_us)
    };
    let time = |raised| first(raised).map(|g| g.capture_us.as_secs_f64());
    FirstAlarms {
        s_o: first(|a| a.s_o).map(|g| ObstacleRaised {
            capture_s: g.capture_us.as_secs_f64(),
            frontal_distance_m: truths.get(&g.frame_seq).and_then(|t| t.frontal_distance_m),
        }),
        s1_s: time(|a| a.s1),
        s2_s: time(|a| a.s2),
        s3_s: time(|a| a.s3),
        s4_s: time(|a| a.s4),
    }
}

/// `12.34` with `digits` decimals, or `-` when absent.
fn or_dash(value: Option<f64>, digits: usize) -> String {
    value.map_or("-".into(), |v| format!("{v:.digits$}"))
}

fn percent(value: Option<f64>) -> String {
    value.map_or("-".into(), |v| format!("{:.1} %", 100.0 * v))
}

impl fmt::Display for Report {
    /// The figures as a table.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "frames {}, measured {}, errors {}; samples malformed {}, ignored {}",
            self.frames, self.measured, self.errors, self.malformed, self.ignored
        )?;
        let d = &self.down;
        writeln!(
            f,
            "\ncam_d flow: {} frame pairs, mean true flow {} px/s",
            d.scored,
            or_dash(d.mean_true_flow_px_s, 1)
        )?;
        writeln!(f, "  {:<28}{:>16}{:>14}", "", "RMS error px/s", "% of flow")?;
        let guidance = if self.rotation_compensation {
            "guidance (compensated)"
        } else {
            "guidance (not compensated)"
        };
        for (name, score) in [(guidance, d.flow), ("raw mean flow", d.raw_flow)] {
            writeln!(
                f,
                "  {name:<28}{:>16}{:>14}",
                or_dash(score.map(|s| s.rms_error_px_s), 2),
                score
                    .and_then(|s| s.rms_error_percent)
                    .map_or("-".into(), |p| format!("{p:.1} %"))
            )?;
        }
        writeln!(
            f,
            "  divergence RMS error {} /s",
            or_dash(d.divergence_rms_error_per_s, 4)
        )?;
        writeln!(f, "\ncam_f eta relative error by true depth")?;
        writeln!(
            f,
            "  {:<10}{:>8}{:>10}{:>10}{:>10}",
            "depth", "frames", "mean", "max", "bias"
        )?;
        for b in &self.eta_bands {
            writeln!(
                f,
                "  {:<10}{:>8}{:>10}{:>10}{:>10}",
                format!("{}-{} m", b.min_m, b.max_m),
                b.count,
                percent(b.mean_relative_error),
                percent(b.max_relative_error),
                b.bias
                    .map_or("-".into(), |v| format!("{:+.1} %", 100.0 * v))
            )?;
        }
        writeln!(f, "\nalarms, first raised (capture time)")?;
        let a = &self.alarms;
        match a.s_o {
            Some(s) => writeln!(
                f,
                "  S_o  {:.3} s at a frontal distance of {} m",
                s.capture_s,
                or_dash(s.frontal_distance_m, 2)
            )?,
            None => writeln!(f, "  S_o  never")?,
        }
        for (name, t) in [
            ("S1", a.s1_s),
            ("S2", a.s2_s),
            ("S3", a.s3_s),
            ("S4", a.s4_s),
        ] {
            writeln!(
                f,
                "  {name}   {}",
                t.map_or("never".into(), |t| format!("{t:.3} s"))
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use protocol::link::gcs_to_vehicle::NavState;

    use super::*;

    fn guidance(camera: CameraId, seq: u32) -> Guidance {
        Guidance {
            t_us: SimTime::from_micros(u64::from(seq) * 33_333 + 4000),
            camera,
            frame_seq: seq,
            capture_us: SimTime::from_micros(u64::from(seq) * 33_333),
            staleness_us: 0,
            state: NavState::Hover,
            flow_x_px_s: None,
            flow_y_px_s: None,
            flow_ref_x_px_s: 0.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: None,
            eta_per_s: None,
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: Alarms::default(),
        }
    }

    /// Truth of capture `seq`: flying at 0.5 m/s (−80 px/s on `cam_d`, growing by 2 px/s per
    /// frame to make the mid-interval matter), towards a wall `4.5 − seq/10` m ahead.
    fn truth(seq: u32) -> FrameTruth {
        let depth = 4.5 - f64::from(seq) / 10.0;
        FrameTruth {
            seq,
            capture_us: SimTime::from_micros(u64::from(seq) * 33_333),
            body_velocity_m_s: [0.5, 0.0, 0.0],
            body_rates_rad_s: [0.0; 3],
            depth_down_m: Some(1.0),
            depth_front_m: Some(depth),
            frontal_distance_m: Some(depth - 0.01),
            nearest_obstacle_m: Some(depth),
            flow_down_px_s: Some([-80.0 - 2.0 * f64::from(seq), 0.0]),
            divergence_down_per_s: Some(0.01 * f64::from(seq)),
            eta_per_s: Some(0.5 / depth),
        }
    }

    /// 40 captures; `cam_d` measured from frame 1 with an error of (3, 4) px/s (5 px/s) on
    /// the guidance and (0, 20) on the raw flow, a divergence 0.1/s off; `cam_f` η 10 % high
    /// on even frames, exact on odd ones; S_o from frame 30, S2 from frame 35.
    fn replayed() -> Replayed {
        let mut frames = Vec::new();
        for seq in 0..40u32 {
            let mut front = guidance(CameraId::Front, seq);
            let mut down = guidance(CameraId::Down, seq);
            let measured = seq > 0;
            let eta_true = truth(seq).eta_per_s.unwrap();
            front.eta_per_s = Some(eta_true * if seq % 2 == 0 { 1.1 } else { 1.0 });
            front.alarms.s_o = seq >= 30;
            front.alarms.s2 = seq >= 35;
            down.alarms = front.alarms;
            // Mid-interval truth: −80 − 2·seq + 1.
            let mid_x = -80.0 - 2.0 * f64::from(seq) + 1.0;
            down.flow_x_px_s = Some(mid_x + 3.0);
            down.flow_y_px_s = Some(4.0);
            down.divergence_per_s = Some(0.01 * f64::from(seq) - 0.005 + 0.1);
            frames.push(FrameResult {
                guidance: front,
                measured,
                raw_flow_px_s: None,
            });
            frames.push(FrameResult {
                guidance: down,
                measured,
                raw_flow_px_s: measured.then_some([mid_x, 20.0]),
            });
        }
        Replayed {
            frames,
            truths: (0..40).map(truth).collect(),
            frame_count: 80,
            measured: 78,
            rotation_compensation: true,
            ..Replayed::default()
        }
    }

    #[test]
    fn the_figures_are_the_known_errors() {
        let report = score(&replayed());
        let d = report.down;
        assert_eq!(d.scored, 39);
        let mean_flow = (1..40).map(|s| 79.0 + 2.0 * f64::from(s)).sum::<f64>() / 39.0;
        assert!((d.mean_true_flow_px_s.unwrap() - mean_flow).abs() < 1e-9);
        let flow = d.flow.unwrap();
        assert!((flow.rms_error_px_s - 5.0).abs() < 1e-9, "{flow:?}");
        assert!((flow.rms_error_percent.unwrap() - 500.0 / mean_flow).abs() < 1e-9);
        assert!((d.raw_flow.unwrap().rms_error_px_s - 20.0).abs() < 1e-9);
        assert!((d.divergence_rms_error_per_s.unwrap() - 0.1).abs() < 1e-9);
        // Depths 4.5 − seq/10: 3–4 m for seq 6..=15, 2–3 m for 16..=25, 1–2 m for 26..=35,
        // 0.5–1 m for 36..=39 (seq 0..=5 beyond 4 m are not scored).
        let counts: Vec<usize> = report.eta_bands.iter().map(|b| b.count).collect();
        assert_eq!(counts, [4, 10, 10, 10]);
        for b in &report.eta_bands {
            assert!((b.max_relative_error.unwrap() - 0.1).abs() < 1e-9);
            assert!((b.mean_relative_error.unwrap() - 0.05).abs() < 1e-9);
            assert!((b.bias.unwrap() - 0.05).abs() < 1e-9);
        }
        let s_o = report.alarms.s_o.unwrap();
        assert!((s_o.capture_s - 30.0 * 0.033_333).abs() < 1e-9);
        assert!((s_o.frontal_distance_m.unwrap() - 1.49).abs() < 1e-9);
        assert!((report.alarms.s2_s.unwrap() - 35.0 * 0.033_333).abs() < 1e-9);
        assert_eq!(
            (report.alarms.s1_s, report.alarms.s3_s, report.alarms.s4_s),
            (None, None, None)
        );
        assert_eq!((report.frames, report.measured, report.errors), (80, 78, 0));
    }

    #[test]
    fn unmeasured_frames_and_missing_truths_are_not_scored() {
        let mut r = replayed();
        for f in &mut r.frames {
            f.measured = false;
        }
        let report = score(&r);
        assert_eq!(report.down.scored, 0);
        assert_eq!(report.down.flow, None);
        assert_eq!(report.down.mean_true_flow_px_s, None);
        assert!(
            report
                .eta_bands
                .iter()
                .all(|b| b.count == 0 && b.bias.is_none())
        );
        // The alarms are the guidance's, measured or not.
        assert!(report.alarms.s_o.is_some());
        let mut r = replayed();
        r.truths.clear();
        let report = score(&r);
        assert_eq!(report.down.scored, 0);
        assert_eq!(report.alarms.s_o.unwrap().frontal_distance_m, None);
    }

    /// A textured `cam_d` frame shifted by `shift_px` columns.
    fn frame(seq: u32, shift_px: usize) -> CameraFrame {
        let (w, h) = (160usize, 120usize);
        let pixels = (0..w * h)
            .map(|k| {
                let (x, y) = (((k % w) + shift_px) as f64, (k / w) as f64);
                (128.0
                    + 60.0 * (x * 0.31).sin() * (y * 0.17).cos()
                    + 40.0 * (x * 0.07 + y * 0.11).sin()) as u8
            })
            .collect();
        CameraFrame {
            camera: CameraId::Down,
            seq,
            capture: SimTime::from_micros(u64::from(seq) * 33_333),
            width: w as u16,
            height: h as u16,
            intrinsics: protocol::link::Intrinsics {
                fx_px: 80.0,
                fy_px: 80.0,
                cx_px: 79.5,
                cy_px: 59.5,
            },
            pixels,
        }
    }

    fn sample(key: &str, t_us: u64, data: Vec<u8>) -> Result<Sample, ReplayError> {
        Ok(Sample {
            key: key.into(),
            log_time_ns: t_us * 1000,
            publish_time_ns: t_us * 1000,
            data,
        })
    }

    #[test]
    fn samples_are_fed_by_batch_and_the_rest_counted() {
        let mut telemetry =
            crate::testing::telemetry(0, protocol::link::vehicle_to_gcs::FlightMode::Hovering);
        let mut samples = Vec::new();
        for seq in 0..4u32 {
            let f = frame(seq, 2 * seq as usize);
            let t = f.capture.as_micros();
            telemetry.t_us = f.capture;
            samples.push(sample("gcs/rx/camera/down", t, f.encode()));
            samples.push(sample(
                "gcs/rx/telemetry",
                t,
                serde_json::to_vec(&telemetry).unwrap(),
            ));
            samples.push(sample(
                "bench/truth/frame",
                t,
                serde_json::to_vec(&truth(seq)).unwrap(),
            ));
        }
        samples.push(sample("gcs/rx/telemetry", 200_000, b"{not json".to_vec()));
        samples.push(sample("gcs/tx/guidance", 200_000, b"{}".to_vec()));
        let replayed = replay(samples, &GcsConfig::default()).unwrap();
        assert_eq!(
            (replayed.frame_count, replayed.measured, replayed.errors),
            (4, 3, 0)
        );
        assert_eq!((replayed.malformed, replayed.ignored), (1, 1));
        assert_eq!(replayed.truths.len(), 4);
        let measured: Vec<bool> = replayed.frames.iter().map(|f| f.measured).collect();
        assert_eq!(measured, [false, true, true, true]);
        // Two columns to the left per frame at 30 Hz: −60 px/s, raw and compensated (no
        // rotation).
        let last = replayed.frames.last().unwrap();
        let raw = last.raw_flow_px_s.unwrap();
        assert!((raw[0] + 60.0).abs() < 6.0, "{raw:?}");
        assert!((last.guidance.flow_x_px_s.unwrap() + 60.0).abs() < 6.0);
        // The source's errors stop the replay.
        let failing = vec![
            sample("gcs/rx/telemetry", 0, vec![]),
            Err(ReplayError::Recording(RecordingError::NoSummary)),
        ];
        assert!(replay(failing, &GcsConfig::default()).is_err());
    }

    #[test]
    fn the_table_and_the_json_carry_the_figures() {
        let report = score(&replayed());
        let table = report.to_string();
        assert!(table.contains("guidance (compensated)"), "{table}");
        assert!(table.contains("      5.00"), "{table}");
        assert!(table.contains("0.5-1 m"), "{table}");
        assert!(table.contains("+5.0 %"), "{table}");
        assert!(table.contains("S4   never"), "{table}");
        let json: serde_json::Value = serde_json::to_value(&report).unwrap();
        assert_eq!(json["down"]["scored"], 39);
        assert_eq!(json["eta_bands"][0]["count"], 4);
        assert!(json["alarms"]["s1_s"].is_null());
        assert_eq!(json["rotation_compensation"], true);
    }
}
