//! The run report's figures and time series, pure: from the decoded channels of a run's
//! recording to the header's numbers ([`RunFigures`]) and what each plot draws.
//!
//! Times are seconds of simulation time; positions world frame (x forward, y right, z
//! down), m; latencies ms.

use std::collections::BTreeMap;
use std::ops::Range;
use std::time::Duration;

use nalgebra::Vector3;
use protocol::link::bench::{FrameTruth, LinkFate, VehicleTruth};
use protocol::link::camera_frame::CameraId;
use protocol::link::diagnostics::{FrameDiagnostics, NavTransition};
use protocol::link::gcs_to_vehicle::{Alarms, Guidance, NavState};
use serde::Serialize;

use protocol::dronecan::msg::{DataType, EscRawCommand, RawImu};

use crate::camera::World;
use crate::can_bus::timing::LoadSecond;
use crate::link::LatencySummary;

/// The trajectory is drawn from the truth thinned to one sample per this period.
pub const TRACK_PERIOD: Duration = Duration::from_millis(20);

/// The map views show at most this much beyond the trajectory, m.
const MAP_MARGIN_M: f64 = 3.0;

/// The decoded channels of a run's recording, each in log-time order.
#[derive(Debug, Clone, Default)]
pub struct RunData {
    /// `bench/truth/state`.
    pub truth: Vec<VehicleTruth>,
    /// `bench/truth/frame`.
    pub frames: Vec<FrameTruth>,
    /// `bench/world` (the last one).
    pub world: Option<World>,
    /// `gcs/tx/guidance`.
    pub guidance: Vec<Guidance>,
    /// `gcs/diag/frame/front` and `gcs/diag/frame/down`.
    pub diagnostics: Vec<FrameDiagnostics>,
    /// `gcs/diag/transition`.
    pub transitions: Vec<NavTransition>,
    /// `bench/link/fate`.
    pub fates: Vec<LinkFate>,
    /// `bench/can/load`.
    pub can_load: Vec<LoadSecond>,
    /// The last log time of any sample of the recording, s.
    pub end_s: f64,
}

/// The header of the report, as `report.json` has it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunFigures {
    /// Simulation time recorded, s.
    pub duration_s: f64,
    /// The navigation states of the guidance, in order.
    pub states: Vec<StateSpan>,
    /// The state machine's transitions, with their causes.
    pub transitions: Vec<Transition>,
    /// The closest the vehicle's centre came to a box; `None` without a world or boxes.
    pub closest_obstacle: Option<ClosestApproach>,
    /// ε_obs, the threshold of S_o (eq. 20), 1/s, from the ground station's diagnostics.
    pub eta_threshold_per_s: Option<f64>,
    /// The radio link.
    pub link: LinkFigures,
    /// The simulated CAN bus; `None` on the ideal bus.
    pub can_bus: Option<CanFigures>,
}

/// The simulated CAN bus over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CanFigures {
    /// The mean load over the recorded seconds, 0 to 1.
    pub mean_load: f64,
    /// The largest load of one second.
    pub peak_load: f64,
    /// The mean load of each data type.
    pub by_type: BTreeMap<String, f64>,
}

/// The bus's load over the run's seconds; `None` on the ideal bus.
pub fn can_figures(seconds: &[LoadSecond]) -> Option<CanFigures> {
    if seconds.is_empty() {
        return None;
    }
    let n = seconds.len() as f64;
    let mut by_type: BTreeMap<String, f64> = BTreeMap::new();
    for second in seconds {
        for (name, load) in &second.by_type {
            *by_type.entry(name.clone()).or_default() += load / n;
        }
    }
    Some(CanFigures {
        mean_load: seconds.iter().map(|s| s.load).sum::<f64>() / n,
        peak_load: seconds.iter().map(|s| s.load).fold(0.0, f64::max),
        by_type,
    })
}

/// The bus's load each second, %: in all, and of the IMU with the commands answering it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CanSeries {
    /// `(second's start s, load %)`.
    pub total_pct: Curve,
    /// The same, RawIMU and esc.RawCommand only.
    pub control_pct: Curve,
}

/// The CAN curves; `None` on the ideal bus.
pub fn can_series(seconds: &[LoadSecond]) -> Option<CanSeries> {
    (!seconds.is_empty()).then(|| CanSeries {
        total_pct: seconds
            .iter()
            .map(|s| (s.t_us as f64 * 1e-6, 100.0 * s.load))
            .collect(),
        control_pct: seconds
            .iter()
            .map(|s| {
                let control: f64 = [RawImu::FULL_NAME, EscRawCommand::FULL_NAME]
                    .iter()
                    .filter_map(|name| s.by_type.get(*name))
                    .sum();
                (s.t_us as f64 * 1e-6, 100.0 * control)
            })
            .collect(),
    })
}

/// A stretch of guidance in one navigation state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StateSpan {
    /// The state.
    pub state: NavState,
    /// The time of its first guidance, s.
    pub start_s: f64,
    /// The time of the next state's first guidance (the last guidance's for the last), s.
    pub end_s: f64,
}

/// A transition of the navigation state (Fig. 3).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Transition {
    /// When, s.
    pub t_s: f64,
    /// The state left.
    pub from: NavState,
    /// The state entered.
    pub to: NavState,
    /// Why.
    pub cause: String,
}

/// The closest approach to an obstacle, from the truth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ClosestApproach {
    /// The distance from the vehicle's centre to the nearest box, m.
    pub distance_m: f64,
    /// When, s.
    pub t_s: f64,
    /// Where the vehicle was, world frame, m.
    pub position_m: [f64; 3],
    /// The box, by its index in the world.
    pub box_index: usize,
}

/// Both directions of the radio link.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkFigures {
    /// Vehicle → ground station.
    pub downlink: DirectionFigures,
    /// Ground station → vehicle.
    pub uplink: DirectionFigures,
}

/// One direction of the radio link.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct DirectionFigures {
    /// Messages submitted to the link.
    pub sent: u64,
    /// Messages given a delivery time.
    pub delivered: u64,
    /// Messages dropped.
    pub lost: u64,
    /// Dropped messages by cause (`loss`, `burst`, `queue_full`).
    pub lost_by_cause: BTreeMap<String, u64>,
    /// Applied latency of the delivered messages (exact percentiles); `None` without any.
    pub latency: Option<LatencySummary>,
}

/// The header's figures.
pub fn run_figures(data: &RunData) -> RunFigures {
    RunFigures {
        duration_s: data.end_s,
        states: state_spans(&data.guidance),
        transitions: data
            .transitions
            .iter()
            .map(|t| Transition {
                t_s: t.t_us.as_secs_f64(),
                from: t.from,
                to: t.to,
                cause: t.cause.clone(),
            })
            .collect(),
        closest_obstacle: data
            .world
            .as_ref()
            .and_then(|w| closest_approach(&data.truth, w)),
        eta_threshold_per_s: data.diagnostics.first().map(|d| d.eta_threshold_per_s),
        link: LinkFigures {
            downlink: direction_figures(&data.fates, true),
            uplink: direction_figures(&data.fates, false),
        },
        can_bus: can_figures(&data.can_load),
    }
}

/// The guidance's states, consecutive repeats merged.
pub fn state_spans(guidance: &[Guidance]) -> Vec<StateSpan> {
    let mut spans: Vec<StateSpan> = Vec::new();
    for g in guidance {
        let t_s = g.t_us.as_secs_f64();
        match spans.last_mut() {
            Some(last) if last.state == g.state => last.end_s = t_s,
            Some(last) => {
                last.end_s = t_s;
                spans.push(StateSpan {
                    state: g.state,
                    start_s: t_s,
                    end_s: t_s,
                });
            }
            None => spans.push(StateSpan {
                state: g.state,
                start_s: t_s,
                end_s: t_s,
            }),
        }
    }
    spans
}

/// The least distance from the true position to any box of `world`.
pub fn closest_approach(truth: &[VehicleTruth], world: &World) -> Option<ClosestApproach> {
    truth
        .iter()
        .flat_map(|t| {
            world
                .boxes
                .iter()
                .enumerate()
                .map(|(i, b)| ClosestApproach {
                    distance_m: b.distance_m(Vector3::from(t.position_m)),
                    t_s: t.t_us.as_secs_f64(),
                    position_m: t.position_m,
                    box_index: i,
                })
        })
        .min_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
}

/// The figures of one direction (`downlink` true: vehicle → ground station).
pub fn direction_figures(fates: &[LinkFate], downlink: bool) -> DirectionFigures {
    let mut figures = DirectionFigures::default();
    let mut latencies_ms = Vec::new();
    for fate in fates.iter().filter(|f| f.downlink == downlink) {
        figures.sent += 1;
        match fate.latency_s() {
            Some(latency_s) => {
                figures.delivered += 1;
                latencies_ms.push(latency_s * 1e3);
            }
            None => {
                figures.lost += 1;
                let cause = fate.dropped.clone().unwrap_or_else(|| "unknown".into());
                *figures.lost_by_cause.entry(cause).or_insert(0) += 1;
            }
        }
    }
    figures.latency = latency_summary(&mut latencies_ms);
    figures
}

/// The smallest of `sorted` (not empty) with at least a share `q` of the values at or below
/// it: the nearest-rank quantile, as the link's own counters define it.
fn nearest_rank(sorted: &[f64], q: f64) -> f64 {
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

/// Count, mean, sample deviation, extremes and the nearest-rank p50 and p99 of `values_ms`;
/// `None` when empty.
pub fn latency_summary(values_ms: &mut [f64]) -> Option<LatencySummary> {
    values_ms.sort_by(f64::total_cmp);
    let (&min_ms, &max_ms) = (values_ms.first()?, values_ms.last()?);
    let n = values_ms.len() as f64;
    let mean_ms = values_ms.iter().sum::<f64>() / n;
    let std_ms = if values_ms.len() > 1 {
        (values_ms.iter().map(|v| (v - mean_ms).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    Some(LatencySummary {
        count: values_ms.len() as u64,
        mean_ms,
        std_ms,
        min_ms,
        max_ms,
        p50_ms: nearest_rank(values_ms, 0.50),
        p99_ms: nearest_rank(values_ms, 0.99),
    })
}

/// The extent of `values` grown by `fraction` of it on each side; `(v − 1, v + 1)` when they
/// are all `v`, `(0, 1)` when there are none. Non-finite values are left out.
fn padded_range(values: impl IntoIterator<Item = f64>, fraction: f64) -> Range<f64> {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        0.0..1.0
    } else if lo == hi {
        lo - 1.0..hi + 1.0
    } else {
        let pad = fraction * (hi - lo);
        lo - pad..hi + pad
    }
}

/// A y axis for curves with brief outliers (the true flow as the vehicle lands, Z → 0; a
/// measurement while the tracker starts): from the 2nd to the 98th percentile of `values`
/// (nearest rank), with every one of `always` in it, grown by a quarter on each side.
pub fn robust_range(
    values: impl IntoIterator<Item = f64>,
    always: impl IntoIterator<Item = f64>,
) -> Range<f64> {
    let mut values: Vec<f64> = values.into_iter().filter(|v| v.is_finite()).collect();
    values.sort_by(f64::total_cmp);
    let core =
        (!values.is_empty()).then(|| [nearest_rank(&values, 0.02), nearest_rank(&values, 0.98)]);
    padded_range(core.into_iter().flatten().chain(always), 0.25)
}

/// From 0 to a little above the largest of `values`, at least to 1: the axis of latencies
/// and loss rates.
pub fn from_zero(values: impl IntoIterator<Item = f64>) -> Range<f64> {
    let highest = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    0.0..(1.1 * highest).max(1.0)
}

/// The runs of consecutive points of `curve` within `y`: what a line plot on that axis can
/// draw.
pub fn within(curve: &[(f64, f64)], y: &Range<f64>) -> Vec<Curve> {
    curve
        .split(|p| !(y.start..=y.end).contains(&p.1))
        .filter(|run| !run.is_empty())
        .map(<[(f64, f64)]>::to_vec)
        .collect()
}

/// The time axis of every time plot: the whole run, s.
pub fn time_range(data: &RunData) -> Range<f64> {
    0.0..data.end_s.max(1e-3)
}

/// A curve: `(t_s, value)` points.
pub type Curve = Vec<(f64, f64)>;

/// The forward (index 0) and lateral (index 1) flows of `cam_d`, as in Fig. 5, px/s.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FlowSeries {
    /// Ṽ_OFx and Ṽ_OFy of each `cam_d` frame that gave a measurement (guidance).
    pub measured_px_s: [Curve; 2],
    /// Their set points V̄_OF ref (eq. 40), each held until the next guidance message (a step
    /// curve).
    pub reference_px_s: [Curve; 2],
    /// The true −f·V_X/Z and −f·V_Y/Z of each capture.
    pub truth_px_s: [Curve; 2],
}

/// The flows of Fig. 5; `None` without any guidance from `cam_d`.
pub fn flow_series(data: &RunData) -> Option<FlowSeries> {
    let mut series = FlowSeries::default();
    for g in measured(&data.guidance, CameraId::Down) {
        let t_s = g.t_us.as_secs_f64();
        for (k, flow) in [g.flow_x_px_s, g.flow_y_px_s].into_iter().enumerate() {
            if let Some(flow) = flow {
                series.measured_px_s[k].push((t_s, flow));
            }
        }
    }
    if series.measured_px_s.iter().all(Vec::is_empty) {
        return None;
    }
    for (k, curve) in series.reference_px_s.iter_mut().enumerate() {
        *curve = steps(data.guidance.iter().map(|g| {
            let reference_px_s = [g.flow_ref_x_px_s, g.flow_ref_y_px_s];
            (g.t_us.as_secs_f64(), reference_px_s[k])
        }));
    }
    for f in &data.frames {
        if let Some(flow) = f.flow_down_px_s {
            for (k, curve) in series.truth_px_s.iter_mut().enumerate() {
                curve.push((f.capture_us.as_secs_f64(), flow[k]));
            }
        }
    }
    Some(series)
}

/// η as in Fig. 6, 1/s.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EtaSeries {
    /// η of each `cam_f` frame that gave a measurement (guidance).
    pub measured_per_s: Curve,
    /// The true η of each capture.
    pub truth_per_s: Curve,
    /// ε_obs from the diagnostics, a step curve (empty without them).
    pub threshold_per_s: Curve,
}

/// The η of Fig. 6; `None` without any η in guidance from `cam_f`.
pub fn eta_series(data: &RunData) -> Option<EtaSeries> {
    let measured_per_s: Curve = measured(&data.guidance, CameraId::Front)
        .filter_map(|g| g.eta_per_s.map(|eta| (g.t_us.as_secs_f64(), eta)))
        .collect();
    if measured_per_s.is_empty() {
        return None;
    }
    Some(EtaSeries {
        measured_per_s,
        truth_per_s: data
            .frames
            .iter()
            .filter_map(|f| f.eta_per_s.map(|eta| (f.capture_us.as_secs_f64(), eta)))
            .collect(),
        threshold_per_s: steps(
            data.diagnostics
                .iter()
                .map(|d| (d.t_us.as_secs_f64(), d.eta_threshold_per_s)),
        ),
    })
}

/// `points` as a step curve: each value held until the next point's time (the corners only;
/// repeated values add nothing).
pub fn steps(points: impl IntoIterator<Item = (f64, f64)>) -> Curve {
    let mut curve: Curve = Vec::new();
    let mut last = None;
    for (t, v) in points {
        match last {
            Some((_, held)) if held == v => {}
            Some((_, held)) => curve.extend([(t, held), (t, v)]),
            None => curve.push((t, v)),
        }
        last = Some((t, v));
    }
    // The last value up to the last point.
    if let (Some(end), Some(&(t, _))) = (last, curve.last())
        && end.0 > t
    {
        curve.push(end);
    }
    curve
}

/// The guidance of `camera`'s frames that gave a measurement (no staleness reports).
fn measured(guidance: &[Guidance], camera: CameraId) -> impl Iterator<Item = &Guidance> {
    guidance
        .iter()
        .filter(move |g| g.camera == camera && g.staleness_us == 0)
}

/// The alarms of eq. 20 and 23–26.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Alarm {
    /// S_o, an obstacle ahead.
    So,
    /// S1, passed laterally.
    S1,
    /// S2, lateral avoidance impossible.
    S2,
    /// S3, passed in altitude.
    S3,
    /// S4, a dead end.
    S4,
}

impl Alarm {
    /// Every alarm, in the order of the timeline's rows.
    pub const ALL: [Alarm; 5] = [Alarm::So, Alarm::S1, Alarm::S2, Alarm::S3, Alarm::S4];

    /// Its row in the timeline, its index in [`Alarm::ALL`].
    pub fn row(self) -> usize {
        self as usize
    }

    /// Its name in the paper.
    pub fn label(self) -> &'static str {
        match self {
            Alarm::So => "S_o",
            Alarm::S1 => "S1",
            Alarm::S2 => "S2",
            Alarm::S3 => "S3",
            Alarm::S4 => "S4",
        }
    }

    fn raised(self, alarms: &Alarms) -> bool {
        match self {
            Alarm::So => alarms.s_o,
            Alarm::S1 => alarms.s1,
            Alarm::S2 => alarms.s2,
            Alarm::S3 => alarms.s3,
            Alarm::S4 => alarms.s4,
        }
    }
}

/// A stretch of guidance with an alarm raised: from its first message with the alarm to the
/// first without it (or the last message), s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmSpan {
    /// The alarm.
    pub alarm: Alarm,
    /// From, s.
    pub start_s: f64,
    /// To, s.
    pub end_s: f64,
}

/// The spans of every alarm, alarm by alarm.
pub fn alarm_spans(guidance: &[Guidance]) -> Vec<AlarmSpan> {
    let mut spans = Vec::new();
    for alarm in Alarm::ALL {
        let mut open: Option<f64> = None;
        for g in guidance {
            let t_s = g.t_us.as_secs_f64();
            match (open, alarm.raised(&g.alarms)) {
                (None, true) => open = Some(t_s),
                (Some(start_s), false) => {
                    spans.push(AlarmSpan {
                        alarm,
                        start_s,
                        end_s: t_s,
                    });
                    open = None;
                }
                _ => {}
            }
        }
        if let (Some(start_s), Some(last)) = (open, guidance.last()) {
            spans.push(AlarmSpan {
                alarm,
                start_s,
                end_s: last.t_us.as_secs_f64(),
            });
        }
    }
    spans
}

/// The rows of the state timeline, bottom to top.
pub const STATE_ROWS: [NavState; 5] = [
    NavState::Hover,
    NavState::Frontal,
    NavState::Lateral,
    NavState::Altitude,
    NavState::DeadEnd,
];

/// The row of `state` in the timeline ([`STATE_ROWS`]).
pub fn state_row(state: NavState) -> usize {
    match state {
        NavState::Hover => 0,
        NavState::Frontal => 1,
        NavState::Lateral => 2,
        NavState::Altitude => 3,
        NavState::DeadEnd => 4,
    }
}

/// The state timeline as a step curve: `(t_s, row)` corners.
pub fn state_steps(spans: &[StateSpan]) -> Curve {
    spans
        .iter()
        .flat_map(|s| {
            let row = state_row(s.state) as f64;
            [(s.start_s, row), (s.end_s, row)]
        })
        .collect()
}

/// A piece of the true trajectory in one navigation state (`None`: before the first
/// guidance), thinned to [`TRACK_PERIOD`]; each piece starts where the one before ends.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackPiece {
    /// The state.
    pub state: Option<NavState>,
    /// Positions, world frame, m.
    pub points_m: Vec<[f64; 3]>,
}

/// The truth thinned to one sample per [`TRACK_PERIOD`] (and the last), cut where the
/// navigation state of `spans` changes.
pub fn track_pieces(truth: &[VehicleTruth], spans: &[StateSpan]) -> Vec<TrackPiece> {
    let mut pieces: Vec<TrackPiece> = Vec::new();
    let mut next = None;
    let mut span = 0;
    for (i, t) in truth.iter().enumerate() {
        if next.is_some_and(|next| t.t_us < next) && i + 1 < truth.len() {
            continue;
        }
        next = Some(t.t_us + TRACK_PERIOD);
        let t_s = t.t_us.as_secs_f64();
        while span + 1 < spans.len() && spans[span + 1].start_s <= t_s {
            span += 1;
        }
        let state = spans
            .get(span)
            .filter(|s| s.start_s <= t_s)
            .map(|s| s.state);
        match pieces.last_mut() {
            Some(last) if last.state == state => last.points_m.push(t.position_m),
            last => {
                let mut points_m: Vec<[f64; 3]> = last
                    .and_then(|p| p.points_m.last().copied())
                    .into_iter()
                    .collect();
                points_m.push(t.position_m);
                pieces.push(TrackPiece { state, points_m });
            }
        }
    }
    pieces
}

/// A rectangle in a plot's coordinates.
#[derive(Debug, Clone, PartialEq)]
pub struct Rect {
    /// Horizontal extent.
    pub x: Range<f64>,
    /// Vertical extent.
    pub y: Range<f64>,
}

impl Rect {
    fn union(&self, other: &Rect) -> Rect {
        Rect {
            x: self.x.start.min(other.x.start)..self.x.end.max(other.x.end),
            y: self.y.start.min(other.y.start)..self.y.end.max(other.y.end),
        }
    }

    /// The part of `self` inside `other`, if any.
    fn intersection(&self, other: &Rect) -> Option<Rect> {
        let x = self.x.start.max(other.x.start)..self.x.end.min(other.x.end);
        let y = self.y.start.max(other.y.start)..self.y.end.min(other.y.end);
        (x.start < x.end && y.start < y.end).then_some(Rect { x, y })
    }

    /// `self` grown by `by` on every side.
    fn grown(&self, by: f64) -> Rect {
        Rect {
            x: self.x.start - by..self.x.end + by,
            y: self.y.start - by..self.y.end + by,
        }
    }

    /// `self` grown about its centre along one axis to a width-to-height ratio `ratio`.
    fn with_aspect(&self, ratio: f64) -> Rect {
        let (w, h) = (self.x.end - self.x.start, self.y.end - self.y.start);
        let (cx, cy) = (
            (self.x.start + self.x.end) / 2.0,
            (self.y.start + self.y.end) / 2.0,
        );
        let (w, h) = if w / h < ratio {
            (h * ratio, h)
        } else {
            (w, w / ratio)
        };
        Rect {
            x: cx - w / 2.0..cx + w / 2.0,
            y: cy - h / 2.0..cy + h / 2.0,
        }
    }
}

/// A projection of the world onto a map view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Projection {
    /// From above: (x, −y), so that y (right) points down the page.
    Top,
    /// From the side: (x, altitude = −z).
    Side,
}

impl Projection {
    /// The plot coordinates of a world point.
    pub fn point(self, p_m: [f64; 3]) -> (f64, f64) {
        match self {
            Projection::Top => (p_m[0], -p_m[1]),
            Projection::Side => (p_m[0], -p_m[2]),
        }
    }

    fn rect(self, min_m: [f64; 3], max_m: [f64; 3]) -> Rect {
        let axis = match self {
            Projection::Top => 1,
            Projection::Side => 2,
        };
        Rect {
            x: min_m[0]..max_m[0],
            y: -max_m[axis]..-min_m[axis],
        }
    }
}

/// One map view of the trajectory and the boxes.
#[derive(Debug, Clone, PartialEq)]
pub struct MapView {
    /// What the view shows, in plot coordinates.
    pub bounds: Rect,
    /// The boxes, clipped to the view.
    pub boxes: Vec<Rect>,
    /// The trajectory's pieces, in plot coordinates.
    pub pieces: Vec<(Option<NavState>, Curve)>,
    /// The first position.
    pub start: (f64, f64),
    /// The last position.
    pub end: (f64, f64),
}

/// How a map view's bounds are chosen.
#[derive(Debug, Clone, PartialEq)]
pub enum Fit {
    /// Grown to a width-to-height ratio: equal scales on a plot area of that shape.
    Aspect(f64),
    /// This horizontal extent (another view's), the vertical one as the content needs.
    Across(Range<f64>),
}

/// From the side, how far across (y) from the path a box may be and still be drawn, m.
const SIDE_VIEW_BAND_M: f64 = 1.0;

/// The world points of `pieces`.
fn pieces_m(pieces: &[TrackPiece]) -> impl Iterator<Item = [f64; 3]> + '_ {
    pieces.iter().flat_map(|p| p.points_m.iter().copied())
}

/// The view of `pieces` and the boxes of `world` in `projection`: the trajectory and the
/// boxes, no more than 3 m beyond the trajectory (and the floor, from the side, where boxes
/// beside the path are left out), fitted by `fit`. `None` without a trajectory.
pub fn map_view(
    pieces: &[TrackPiece],
    world: Option<&World>,
    projection: Projection,
    fit: Fit,
) -> Option<MapView> {
    // From the side, a box beside the path (a hall's side wall) would hide the path: only
    // the boxes within SIDE_VIEW_BAND_M of the path's extent across are shown.
    let across = pieces_m(pieces).fold(f64::INFINITY..f64::NEG_INFINITY, |r, p| {
        r.start.min(p[1])..r.end.max(p[1])
    });
    let in_view = |b: &&crate::camera::AxisBox| {
        projection == Projection::Top
            || (b.min_m[1] <= across.end + SIDE_VIEW_BAND_M
                && b.max_m[1] >= across.start - SIDE_VIEW_BAND_M)
    };
    let pieces: Vec<(Option<NavState>, Curve)> = pieces
        .iter()
        .map(|p| {
            let curve = p.points_m.iter().map(|&q| projection.point(q)).collect();
            (p.state, curve)
        })
        .collect();
    let points = || pieces.iter().flat_map(|(_, c)| c.iter().copied());
    let start = points().next()?;
    let end = points().last()?;
    let mut track = points().fold(
        Rect {
            x: start.0..start.0,
            y: start.1..start.1,
        },
        |r, (x, y)| r.union(&Rect { x: x..x, y: y..y }),
    );
    if projection == Projection::Side {
        track = track.union(&Rect {
            x: start.0..start.0,
            y: 0.0..0.0,
        });
    }
    let boxes: Vec<Rect> = world
        .map(|w| {
            w.boxes
                .iter()
                .filter(in_view)
                .map(|b| projection.rect(b.min_m, b.max_m))
                .collect()
        })
        .unwrap_or_default();
    let limit = track.grown(MAP_MARGIN_M);
    let shown = boxes
        .iter()
        .filter_map(|b| b.intersection(&limit))
        .fold(track.grown(0.5), |r, b| r.union(&b));
    let bounds = match fit {
        Fit::Aspect(ratio) => shown.with_aspect(ratio),
        Fit::Across(x) => Rect { x, y: shown.y },
    };
    Some(MapView {
        boxes: boxes
            .iter()
            .filter_map(|b| b.intersection(&bounds))
            .collect(),
        bounds,
        pieces,
        start,
        end,
    })
}

/// The link as plotted: per direction, index 0 downlink, 1 uplink.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LinkSeries {
    /// `(send time s, applied latency ms)` of each delivered message.
    pub latency_ms: [Curve; 2],
    /// `(second's start s, share lost %)` of each whole second of send time in which messages
    /// were sent.
    pub loss_pct: [Curve; 2],
}

/// The link's latencies and losses; `None` without any fate.
pub fn link_series(fates: &[LinkFate]) -> Option<LinkSeries> {
    if fates.is_empty() {
        return None;
    }
    let mut series = LinkSeries::default();
    for (k, downlink) in [true, false].into_iter().enumerate() {
        let fates = || fates.iter().filter(move |f| f.downlink == downlink);
        series.latency_ms[k] = fates()
            .filter_map(|f| f.latency_s().map(|l| (f.t_sent_us.as_secs_f64(), l * 1e3)))
            .collect();
        // (sent, lost) per whole second of send time.
        let mut seconds: BTreeMap<u64, (u64, u64)> = BTreeMap::new();
        for f in fates() {
            let counts = seconds
                .entry(f.t_sent_us.as_micros() / 1_000_000)
                .or_default();
            counts.0 += 1;
            counts.1 += u64::from(f.deliver_at_us.is_none());
        }
        series.loss_pct[k] = seconds
            .into_iter()
            .map(|(s, (sent, lost))| (s as f64, 100.0 * lost as f64 / sent as f64))
            .collect();
    }
    Some(series)
}

#[cfg(test)]
mod tests {
    use protocol::SimTime;

    use super::*;
    use crate::camera::AxisBox;

    fn us(t: u64) -> SimTime {
        SimTime::from_micros(t)
    }

    fn guidance(t_ms: u64, camera: CameraId, state: NavState) -> Guidance {
        Guidance {
            t_us: us(t_ms * 1000),
            camera,
            frame_seq: 0,
            capture_us: us(t_ms * 1000),
            staleness_us: 0,
            state,
            flow_x_px_s: Some(-50.0),
            flow_y_px_s: Some(1.0),
            flow_ref_x_px_s: -60.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: None,
            eta_per_s: Some(0.1),
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: Alarms::default(),
        }
    }

    fn truth(t_ms: u64, x_m: f64) -> VehicleTruth {
        VehicleTruth {
            t_us: us(t_ms * 1000),
            position_m: [x_m, 0.0, -1.0],
            velocity_m_s: [0.0; 3],
            attitude_rad: [0.0; 3],
            body_rates_rad_s: [0.0; 3],
            esc_commands: [0; 4],
        }
    }

    fn fate(t_ms: u64, downlink: bool, latency_ms: Option<u64>, dropped: Option<&str>) -> LinkFate {
        LinkFate {
            t_sent_us: us(t_ms * 1000),
            topic: "telemetry".into(),
            downlink,
            bytes: 100,
            deliver_at_us: latency_ms.map(|l| us((t_ms + l) * 1000)),
            dropped: dropped.map(str::to_owned),
        }
    }

    fn assert_curve(actual: &[(f64, f64)], expected: &[(f64, f64)]) {
        assert_eq!(actual.len(), expected.len(), "{actual:?}");
        for (a, e) in actual.iter().zip(expected) {
            assert!(
                (a.0 - e.0).abs() < 1e-9 && (a.1 - e.1).abs() < 1e-9,
                "{actual:?}"
            );
        }
    }

    #[test]
    fn states_merge_repeats_and_end_at_the_next_state() {
        let g = [
            guidance(100, CameraId::Down, NavState::Hover),
            guidance(200, CameraId::Front, NavState::Hover),
            guidance(300, CameraId::Down, NavState::Frontal),
            guidance(400, CameraId::Down, NavState::Frontal),
            guidance(500, CameraId::Down, NavState::Hover),
        ];
        let spans = state_spans(&g);
        let expected = [
            (NavState::Hover, 0.1, 0.3),
            (NavState::Frontal, 0.3, 0.5),
            (NavState::Hover, 0.5, 0.5),
        ];
        assert_eq!(spans.len(), expected.len());
        for (s, (state, start_s, end_s)) in spans.iter().zip(expected) {
            assert_eq!(s.state, state);
            assert!((s.start_s - start_s).abs() < 1e-9 && (s.end_s - end_s).abs() < 1e-9);
        }
        assert_curve(
            &state_steps(&spans)[..4],
            &[(0.1, 0.0), (0.3, 0.0), (0.3, 1.0), (0.5, 1.0)],
        );
    }

    #[test]
    fn alarm_spans_run_until_the_first_message_without_them() {
        let mut g: Vec<Guidance> = (1..=6)
            .map(|k| guidance(k * 100, CameraId::Down, NavState::Frontal))
            .collect();
        g[1].alarms.s_o = true;
        g[2].alarms.s_o = true;
        g[5].alarms.s1 = true;
        let spans = alarm_spans(&g);
        assert_eq!(spans.len(), 2);
        assert_eq!(spans[0].alarm, Alarm::So);
        assert!((spans[0].start_s - 0.2).abs() < 1e-9 && (spans[0].end_s - 0.4).abs() < 1e-9);
        assert_eq!(spans[1].alarm, Alarm::S1);
        assert!((spans[1].start_s - 0.6).abs() < 1e-9 && (spans[1].end_s - 0.6).abs() < 1e-9);
    }

    #[test]
    fn latency_percentiles_are_nearest_rank() {
        let mut values: Vec<f64> = (1..=10).rev().map(|k| 10.0 * k as f64).collect();
        let s = latency_summary(&mut values).unwrap();
        assert_eq!(s.count, 10);
        assert!((s.mean_ms - 55.0).abs() < 1e-9);
        assert!((s.std_ms - 30.276_503_5).abs() < 1e-6);
        assert_eq!(
            (s.min_ms, s.max_ms, s.p50_ms, s.p99_ms),
            (10.0, 100.0, 50.0, 100.0)
        );
        let mut hundred: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = latency_summary(&mut hundred).unwrap();
        assert_eq!((s.p50_ms, s.p99_ms), (50.0, 99.0));
        let s = latency_summary(&mut [7.0]).unwrap();
        assert_eq!((s.std_ms, s.p50_ms, s.p99_ms), (0.0, 7.0, 7.0));
        assert_eq!(latency_summary(&mut []), None);
    }

    #[test]
    fn link_figures_count_per_direction_and_cause() {
        let fates = [
            fate(0, true, Some(40), None),
            fate(100, true, None, Some("loss")),
            fate(200, true, None, Some("burst")),
            fate(300, true, None, Some("loss")),
            fate(1200, true, Some(60), None),
            fate(50, false, Some(10), None),
        ];
        let down = direction_figures(&fates, true);
        assert_eq!((down.sent, down.delivered, down.lost), (5, 2, 3));
        assert_eq!(
            down.lost_by_cause,
            BTreeMap::from([("burst".to_owned(), 1), ("loss".to_owned(), 2)])
        );
        let latency = down.latency.unwrap();
        assert!((latency.mean_ms - 50.0).abs() < 1e-9 && latency.max_ms == 60.0);
        let up = direction_figures(&fates, false);
        assert_eq!((up.sent, up.lost), (1, 0));
        assert!(up.lost_by_cause.is_empty());
        let series = link_series(&fates).unwrap();
        assert_eq!(series.latency_ms[0].len(), 2);
        assert!((series.latency_ms[0][1].0 - 1.2).abs() < 1e-9);
        assert!((series.latency_ms[0][1].1 - 60.0).abs() < 1e-6);
        // Second 0: 3 lost of 4; second 1: none of 1.
        assert_eq!(series.loss_pct[0], [(0.0, 75.0), (1.0, 0.0)]);
        assert_eq!(series.loss_pct[1], [(0.0, 0.0)]);
        assert_eq!(link_series(&[]), None);
    }

    #[test]
    fn the_closest_approach_is_to_the_nearest_box() {
        let world = World {
            boxes: vec![
                AxisBox::new([5.0, -1.0, -2.0], [5.2, 1.0, 0.0]),
                AxisBox::new([1.0, 2.0, -2.0], [3.0, 3.0, 0.0]),
            ],
            ..World::default()
        };
        let truth: Vec<VehicleTruth> = (0..=40).map(|k| truth(k * 100, 0.1 * k as f64)).collect();
        let c = closest_approach(&truth, &world).unwrap();
        assert_eq!(c.box_index, 0);
        assert!((c.distance_m - 1.0).abs() < 1e-9, "{}", c.distance_m);
        assert!((c.t_s - 4.0).abs() < 1e-9);
        assert_eq!(closest_approach(&truth, &World::default()), None);
    }

    #[test]
    fn the_track_is_thinned_and_cut_by_state() {
        // 500 Hz for 1 s; frontal from 0.5 s.
        let truth: Vec<VehicleTruth> = (0..500).map(|k| truth(k * 2, k as f64 * 0.002)).collect();
        let spans = [
            StateSpan {
                state: NavState::Hover,
                start_s: 0.2,
                end_s: 0.5,
            },
            StateSpan {
                state: NavState::Frontal,
                start_s: 0.5,
                end_s: 1.0,
            },
        ];
        let pieces = track_pieces(&truth, &spans);
        let states: Vec<Option<NavState>> = pieces.iter().map(|p| p.state).collect();
        assert_eq!(
            states,
            [None, Some(NavState::Hover), Some(NavState::Frontal)]
        );
        // Joined: each piece starts at the previous one's last point.
        assert_eq!(pieces[1].points_m[0], *pieces[0].points_m.last().unwrap());
        let points: usize = pieces.iter().map(|p| p.points_m.len()).sum();
        assert_eq!(
            points,
            51 + 2,
            "one point per 20 ms, the last, the two joins"
        );
        assert_eq!(pieces[2].points_m.last().unwrap()[0], 0.998);
    }

    #[test]
    fn map_views_project_clip_and_keep_the_aspect() {
        let world = World {
            boxes: vec![
                // Ahead, right of the track.
                AxisBox::new([4.0, 0.5, -1.5], [4.5, 1.0, 0.0]),
                // A wall 50 m long.
                AxisBox::new([-25.0, 1.5, -2.0], [25.0, 1.7, 0.0]),
            ],
            ..World::default()
        };
        let pieces = [TrackPiece {
            state: Some(NavState::Frontal),
            points_m: vec![[0.0, 0.0, -1.0], [2.0, 0.0, -1.0]],
        }];
        let top = map_view(&pieces, Some(&world), Projection::Top, Fit::Aspect(2.0)).unwrap();
        assert_eq!((top.start, top.end), ((0.0, 0.0), (2.0, 0.0)));
        // y right → down the page.
        assert_eq!(
            top.boxes[0],
            Rect {
                x: 4.0..4.5,
                y: -1.0..-0.5
            }
        );
        let (w, h) = (
            top.bounds.x.end - top.bounds.x.start,
            top.bounds.y.end - top.bounds.y.start,
        );
        assert!((w / h - 2.0).abs() < 1e-9);
        assert!(top.bounds.x.start >= -3.0 - 1e-9 && top.bounds.x.end <= 5.0 + 1e-9);
        assert!(top.boxes[1].x.start >= top.bounds.x.start);
        let across = Fit::Across(top.bounds.x.clone());
        let side = map_view(&pieces, Some(&world), Projection::Side, across).unwrap();
        assert_eq!(side.start, (0.0, 1.0));
        assert_eq!(side.bounds.x, top.bounds.x);
        assert_eq!(
            side.boxes[0],
            Rect {
                x: 4.0..4.5,
                y: 0.0..1.5
            }
        );
        // The wall beside the path is left out from the side.
        assert_eq!(side.boxes.len(), 1, "{:?}", side.boxes);
        assert!(side.bounds.y.start <= 0.0);
        assert_eq!(map_view(&[], None, Projection::Top, Fit::Aspect(1.0)), None);
    }

    #[test]
    fn flow_and_eta_come_from_their_cameras_measurements() {
        let mut stale = guidance(300, CameraId::Down, NavState::Frontal);
        stale.staleness_us = 100_000;
        let data = RunData {
            guidance: vec![
                guidance(100, CameraId::Down, NavState::Frontal),
                guidance(200, CameraId::Front, NavState::Frontal),
                stale,
            ],
            ..RunData::default()
        };
        let flow = flow_series(&data).unwrap();
        assert_curve(&flow.measured_px_s[0], &[(0.1, -50.0)]);
        assert_curve(&flow.measured_px_s[1], &[(0.1, 1.0)]);
        // -60 px/s all along: one step, from the first guidance to the last.
        assert_curve(&flow.reference_px_s[0], &[(0.1, -60.0), (0.3, -60.0)]);
        let eta = eta_series(&data).unwrap();
        assert_curve(&eta.measured_per_s, &[(0.2, 0.1)]);
        assert!(eta.threshold_per_s.is_empty());
        assert_eq!(flow_series(&RunData::default()), None);
        assert_eq!(eta_series(&RunData::default()), None);
    }

    #[test]
    fn steps_hold_each_value_until_the_next() {
        let curve = steps([(0.0, 1.0), (1.0, 1.0), (2.0, 3.0), (4.0, 3.0)]);
        assert_eq!(curve, [(0.0, 1.0), (2.0, 1.0), (2.0, 3.0), (4.0, 3.0)]);
        assert_eq!(steps([(1.0, 5.0)]), [(1.0, 5.0)]);
        assert_eq!(
            steps([(0.0, 1.0), (1.0, 2.0)]),
            [(0.0, 1.0), (1.0, 1.0), (1.0, 2.0)]
        );
        assert!(steps([]).is_empty());
    }

    #[test]
    fn ranges_are_padded() {
        assert_eq!(padded_range([1.0, 3.0, f64::NAN], 0.05), 0.9..3.1);
        assert_eq!(padded_range([2.0], 0.05), 1.0..3.0);
        assert_eq!(padded_range([], 0.05), 0.0..1.0);
        assert_eq!(from_zero([0.0, 0.0]), 0.0..1.0);
        assert_eq!(from_zero([50.0, 100.0]), 0.0..110.00000000000001);
    }

    #[test]
    fn robust_ranges_leave_brief_outliers_out() {
        // 100 values from 0 to 99 and one spike; the reference at -10 always in.
        let values = (0..100).map(f64::from).chain([1e4]);
        let y = robust_range(values, [-10.0]);
        // The 2nd and 98th percentiles: 1 and 98; with -10: a span of 108, grown by 27.
        assert!(
            (y.start - -37.0).abs() < 1e-9 && (y.end - 125.0).abs() < 1e-9,
            "{y:?}"
        );
        assert_eq!(robust_range([], [0.0]), -1.0..1.0);
        let runs = within(
            &[(0.0, 1.0), (1.0, 2.0), (2.0, 1e4), (3.0, 3.0)],
            &(0.0..5.0),
        );
        assert_eq!(runs, [vec![(0.0, 1.0), (1.0, 2.0)], vec![(3.0, 3.0)]]);
    }
}
