//! What the console shows, pure: updated by the node from what it handles (telemetry,
//! guidance, navigation transitions, the station's clock and outcome lines, the bench's link
//! counters), read by the view. Every time is simulation time; nothing here reads a clock.
//!
//! Link statistics, from the telemetry: its latency is the station clock at handling (the
//! delivery batch's time) minus its stamp; its loss is the gaps in its sequence numbers; its
//! age is the station clock minus the stamp of the newest, LINK LOST above `link_lost_after`
//! (as the status line counts it).

use std::collections::VecDeque;
use std::time::Duration;

use protocol::SimTime;
use protocol::link::CameraId;
use protocol::link::diagnostics::NavTransition;
use protocol::link::gcs_to_vehicle::{Guidance, OperatorCommand};
use protocol::link::vehicle_to_gcs::Telemetry;

use crate::status::link_line;

/// How far back the histories go, s of simulation time.
pub const HISTORY_S: f64 = 20.0;

/// The most samples a history keeps whatever their stamps (20 s at 100 Hz).
pub const HISTORY_CAPACITY: usize = 2_000;

/// Operator lines kept for the log pane.
pub const LOG_CAPACITY: usize = 200;

/// Navigation transitions kept.
pub const TRANSITION_CAPACITY: usize = 8;

/// What the console needs to know of the station's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConsoleSettings {
    /// Telemetry older than this (station clock) means LINK LOST.
    pub link_lost_after: Duration,
    /// ε_obs, the η above which S_o rises (eq. 20), 1/s: drawn with η.
    pub eta_threshold_per_s: f64,
}

/// The state of the downlink, as the telemetry tells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkState {
    /// No telemetry has come yet.
    NoTelemetry,
    /// The last telemetry is fresh.
    Up,
    /// The last telemetry is older than `link_lost_after`.
    Lost,
}

/// A time series of the last [`HISTORY_S`], as (s, value) points in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct History {
    points: VecDeque<(f64, f64)>,
}

impl History {
    /// Adds `value` at `t_s`; ignores non-finite values and points older than the last.
    /// Drops what falls out of the window or beyond [`HISTORY_CAPACITY`].
    pub fn push(&mut self, t_s: f64, value: f64) {
        if !(t_s.is_finite() && value.is_finite()) {
            return;
        }
        if self.points.back().is_some_and(|&(last_s, _)| t_s < last_s) {
            return;
        }
        self.points.push_back((t_s, value));
        while self
            .points
            .front()
            .is_some_and(|&(first_s, _)| first_s < t_s - HISTORY_S)
            || self.points.len() > HISTORY_CAPACITY
        {
            self.points.pop_front();
        }
    }

    /// The points, oldest first.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.points.iter().copied().collect()
    }

    /// How many points there are.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The least and greatest values, if any.
    pub fn range(&self) -> Option<(f64, f64)> {
        self.points.iter().fold(None, |acc, &(_, v)| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
    }
}

/// The histories the console plots.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Histories {
    /// η from `cam_f`'s measurements, 1/s.
    pub eta_per_s: History,
    /// Forward flow Ṽ_OFx from `cam_d`'s measurements, px/s.
    pub flow_x_px_s: History,
    /// Its reference, px/s.
    pub flow_ref_x_px_s: History,
    /// Lateral flow Ṽ_OFy from `cam_d`'s measurements, px/s.
    pub flow_y_px_s: History,
    /// Its reference, px/s.
    pub flow_ref_y_px_s: History,
    /// The vehicle's altitude estimate, m.
    pub altitude_m: History,
}

/// Telemetry counted by sequence number since the first one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TelemetryCount {
    /// Messages received.
    pub received: u64,
    /// Messages missing from the sequence numbers (lost, or not arrived yet).
    pub missing: u64,
}

impl TelemetryCount {
    /// The share of messages missing, 0 to 1 (0 before any).
    pub fn loss_ratio(&self) -> f64 {
        let expected = self.received + self.missing;
        if expected == 0 {
            0.0
        } else {
            self.missing as f64 / expected as f64
        }
    }
}

/// What an operator line says happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutcomeKind {
    /// A command (re)sent.
    Sent,
    /// A command refused, by the station or the vehicle.
    Refused,
    /// A command accepted by the vehicle.
    Acked,
    /// A command never acknowledged, or a script that failed.
    Failed,
    /// Anything else (vehicle events, the script's end).
    Info,
}

impl OutcomeKind {
    /// The kind of one of the station's lines ([`crate::station::Output::Say`]).
    pub fn of(text: &str) -> Self {
        if text.contains("refused") {
            Self::Refused
        } else if text.contains("failed") {
            Self::Failed
        } else if text.contains("accepted") {
            Self::Acked
        } else if text.contains("sending") {
            Self::Sent
        } else {
            Self::Info
        }
    }
}

/// One line of the log pane.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLine {
    /// The station clock when it came.
    pub t_us: SimTime,
    /// What happened.
    pub kind: OutcomeKind,
    /// The line.
    pub text: String,
}

/// Everything the screen shows.
#[derive(Debug, Clone, PartialEq)]
pub struct ConsoleModel {
    settings: ConsoleSettings,
    now: Option<SimTime>,
    telemetry: Option<Telemetry>,
    latency: Option<Duration>,
    first_seq: Option<u64>,
    highest_seq: u64,
    received: u64,
    guidance: Option<Guidance>,
    transitions: VecDeque<NavTransition>,
    outstanding: Option<OperatorCommand>,
    log: VecDeque<LogLine>,
    bench_link: Option<String>,
    histories: Histories,
    /// The capture of the last frame plotted, per camera (`cam_f`, `cam_d`).
    last_capture: [Option<SimTime>; 2],
}

impl ConsoleModel {
    /// Nothing received yet.
    pub fn new(settings: ConsoleSettings) -> Self {
        Self {
            settings,
            now: None,
            telemetry: None,
            latency: None,
            first_seq: None,
            highest_seq: 0,
            received: 0,
            guidance: None,
            transitions: VecDeque::new(),
            outstanding: None,
            log: VecDeque::new(),
            bench_link: None,
            histories: Histories::default(),
            last_capture: [None; 2],
        }
    }

    /// Advances the station clock to `now` (never back).
    pub fn on_clock(&mut self, now: SimTime) {
        self.now = Some(self.now.map_or(now, |n| n.max(now)));
    }

    /// Takes a telemetry message handled when the station clock read `arrival` (its
    /// delivery batch's time); `None` without a bench clock (direct mode): no latency then,
    /// and the telemetry is the clock.
    pub fn on_telemetry(&mut self, telemetry: &Telemetry, arrival: Option<SimTime>) {
        self.on_clock(arrival.unwrap_or(telemetry.t_us));
        self.latency = arrival.map(|a| a.saturating_since(telemetry.t_us));
        self.received += 1;
        match self.first_seq {
            Some(first) if telemetry.seq >= first => {
                self.highest_seq = self.highest_seq.max(telemetry.seq);
            }
            _ => {
                self.first_seq = Some(telemetry.seq);
                self.highest_seq = self.highest_seq.max(telemetry.seq);
            }
        }
        if self
            .telemetry
            .as_ref()
            .is_some_and(|last| telemetry.t_us < last.t_us)
        {
            return;
        }
        self.histories
            .altitude_m
            .push(telemetry.t_us.as_secs_f64(), telemetry.altitude_m);
        self.telemetry = Some(telemetry.clone());
    }

    /// Takes a guidance message the station sent: the navigation state, the alarms, η and
    /// the flows. Plots only fresh measurements (`staleness_us` 0, of a frame not plotted
    /// before: a staleness report names the last frame again), η from `cam_f`'s and the
    /// flows from `cam_d`'s; the references from every message.
    pub fn on_guidance(&mut self, guidance: &Guidance) {
        let t_s = guidance.t_us.as_secs_f64();
        let h = &mut self.histories;
        h.flow_ref_x_px_s.push(t_s, guidance.flow_ref_x_px_s);
        h.flow_ref_y_px_s.push(t_s, guidance.flow_ref_y_px_s);
        let camera = guidance.camera.index();
        let new_frame = self.last_capture[camera].is_none_or(|c| guidance.capture_us > c);
        if guidance.staleness_us == 0 && new_frame {
            self.last_capture[camera] = Some(guidance.capture_us);
            match guidance.camera {
                CameraId::Front => {
                    if let Some(eta) = guidance.eta_per_s {
                        h.eta_per_s.push(t_s, eta);
                    }
                }
                CameraId::Down => {
                    if let Some(x) = guidance.flow_x_px_s {
                        h.flow_x_px_s.push(t_s, x);
                    }
                    if let Some(y) = guidance.flow_y_px_s {
                        h.flow_y_px_s.push(t_s, y);
                    }
                }
            }
        }
        if self
            .guidance
            .as_ref()
            .is_none_or(|last| guidance.t_us >= last.t_us)
        {
            self.guidance = Some(guidance.clone());
        }
    }

    /// Takes a change of the navigation state.
    pub fn on_transition(&mut self, transition: NavTransition) {
        self.transitions.push_back(transition);
        while self.transitions.len() > TRANSITION_CAPACITY {
            self.transitions.pop_front();
        }
    }

    /// Takes one of the station's lines for the operator, at the station clock.
    pub fn on_outcome(&mut self, text: impl Into<String>) {
        let text = text.into();
        self.log.push_back(LogLine {
            t_us: self.now.unwrap_or(SimTime::ZERO),
            kind: OutcomeKind::of(&text),
            text,
        });
        while self.log.len() > LOG_CAPACITY {
            self.log.pop_front();
        }
    }

    /// Takes the command awaiting its ack ([`crate::station::Station::outstanding`]).
    pub fn on_outstanding(&mut self, outstanding: Option<&OperatorCommand>) {
        self.outstanding = outstanding.copied();
    }

    /// Takes the link emulator's counters (`bench/link/stats`).
    pub fn on_link_stats(&mut self, stats: &serde_json::Value) {
        self.bench_link = Some(link_line(stats));
    }

    /// The settings.
    pub fn settings(&self) -> &ConsoleSettings {
        &self.settings
    }

    /// The station clock, once anything has come.
    pub fn now(&self) -> Option<SimTime> {
        self.now
    }

    /// The newest telemetry.
    pub fn telemetry(&self) -> Option<&Telemetry> {
        self.telemetry.as_ref()
    }

    /// The age of the newest telemetry on the station clock.
    pub fn telemetry_age(&self) -> Option<Duration> {
        let t = self.telemetry.as_ref()?;
        Some(self.now.unwrap_or(t.t_us).saturating_since(t.t_us))
    }

    /// Up, lost or not yet heard.
    pub fn link_state(&self) -> LinkState {
        match self.telemetry_age() {
            None => LinkState::NoTelemetry,
            Some(age) if age > self.settings.link_lost_after => LinkState::Lost,
            Some(_) => LinkState::Up,
        }
    }

    /// The latency of the last telemetry handled (`None` before any, or without a bench
    /// clock).
    pub fn latency(&self) -> Option<Duration> {
        self.latency
    }

    /// Telemetry received and missing.
    pub fn telemetry_count(&self) -> TelemetryCount {
        let span = self
            .first_seq
            .map_or(0, |first| self.highest_seq - first + 1);
        TelemetryCount {
            received: self.received,
            missing: span.saturating_sub(self.received),
        }
    }

    /// The newest guidance sent.
    pub fn guidance(&self) -> Option<&Guidance> {
        self.guidance.as_ref()
    }

    /// The last transitions, oldest first.
    pub fn transitions(&self) -> impl DoubleEndedIterator<Item = &NavTransition> {
        self.transitions.iter()
    }

    /// The command awaiting its ack.
    pub fn outstanding(&self) -> Option<&OperatorCommand> {
        self.outstanding.as_ref()
    }

    /// The operator lines, oldest first.
    pub fn log(&self) -> impl DoubleEndedIterator<Item = &LogLine> {
        self.log.iter()
    }

    /// The link emulator's counters as one line ([`link_line`]), when a bench sends them.
    pub fn bench_link(&self) -> Option<&str> {
        self.bench_link.as_deref()
    }

    /// The histories.
    pub fn histories(&self) -> &Histories {
        &self.histories
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::operator::OperatorConfig;
    use crate::station::{Output, Station};
    use crate::testing::{telemetry, with_ack};
    use crate::tui::testing::guidance;
    use protocol::link::gcs_to_vehicle::{Command, NavState};
    use protocol::link::vehicle_to_gcs::FlightMode;

    const SETTINGS: ConsoleSettings = ConsoleSettings {
        link_lost_after: Duration::from_secs(1),
        eta_threshold_per_s: 0.25,
    };

    fn at(t_us: u64, seq: u64) -> Telemetry {
        let mut t = telemetry(t_us, FlightMode::Hovering);
        t.seq = seq;
        t.altitude_m = 1.0;
        t
    }

    #[test]
    fn latency_age_and_link_loss_follow_the_station_clock() {
        let mut m = ConsoleModel::new(SETTINGS);
        assert_eq!(m.link_state(), LinkState::NoTelemetry);
        assert_eq!(m.telemetry_age(), None);
        // Stamped 1.0 s, handled in the batch of 1.1 s: 100 ms of latency.
        m.on_telemetry(&at(1_000_000, 50), Some(SimTime::from_micros(1_100_000)));
        assert_eq!(m.latency(), Some(Duration::from_millis(100)));
        assert_eq!(m.telemetry_age(), Some(Duration::from_millis(100)));
        assert_eq!(m.link_state(), LinkState::Up);
        // Batches without telemetry: the age grows; at the bound it is still up.
        m.on_clock(SimTime::from_micros(2_000_000));
        assert_eq!(m.link_state(), LinkState::Up);
        m.on_clock(SimTime::from_micros(2_000_001));
        assert_eq!(m.link_state(), LinkState::Lost);
        // The clock never goes back.
        m.on_clock(SimTime::from_micros(1_500_000));
        assert_eq!(m.now(), Some(SimTime::from_micros(2_000_001)));
        // Telemetry again: the link is back, with the new latency.
        m.on_telemetry(&at(2_050_000, 52), Some(SimTime::from_micros(2_200_000)));
        assert_eq!(m.link_state(), LinkState::Up);
        assert_eq!(m.latency(), Some(Duration::from_millis(150)));
        assert_eq!(m.telemetry_age(), Some(Duration::from_millis(150)));
    }

    #[test]
    fn direct_mode_has_no_latency_and_telemetry_is_the_clock() {
        let mut m = ConsoleModel::new(SETTINGS);
        m.on_telemetry(&at(3_000_000, 0), None);
        assert_eq!(m.latency(), None);
        assert_eq!(m.now(), Some(SimTime::from_micros(3_000_000)));
        assert_eq!(m.telemetry_age(), Some(Duration::ZERO));
    }

    #[test]
    fn loss_counts_the_gaps_in_sequence_numbers() {
        let mut m = ConsoleModel::new(SETTINGS);
        assert_eq!(m.telemetry_count().loss_ratio(), 0.0);
        // 10..=19 with 13 and 17 lost, 15 and 16 swapped on the link.
        for seq in [10, 11, 12, 14, 16, 15, 18, 19] {
            let t = at(seq * 20_000, seq);
            m.on_telemetry(&t, Some(t.t_us + Duration::from_millis(50)));
        }
        let count = m.telemetry_count();
        assert_eq!(
            count,
            TelemetryCount {
                received: 8,
                missing: 2
            }
        );
        assert!((count.loss_ratio() - 0.2).abs() < 1e-12);
        // The reordered message did not replace the newer one.
        assert_eq!(m.telemetry().map(|t| t.seq), Some(19));
    }

    #[test]
    fn histories_keep_the_last_20_s_and_a_bounded_count() {
        let mut h = History::default();
        for k in 0..200u32 {
            h.push(f64::from(k) * 0.25, 1.0);
        }
        // Up to 49.75 s at 4 Hz: the 81 points from 29.75 s on.
        assert_eq!(h.len(), 81);
        assert_eq!(h.points().first().map(|p| p.0), Some(29.75));
        let mut dense = History::default();
        for k in 0..10_000u32 {
            dense.push(f64::from(k) * 1e-4, 0.0);
        }
        assert_eq!(dense.len(), HISTORY_CAPACITY);
        // Out of order and non-finite points are ignored.
        dense.push(0.0, 1.0);
        dense.push(2.0, f64::NAN);
        assert_eq!(dense.len(), HISTORY_CAPACITY);
        assert_eq!(dense.range(), Some((0.0, 0.0)));

        let mut m = ConsoleModel::new(SETTINGS);
        for k in 0..2_000u64 {
            m.on_guidance(&guidance(k * 33_333, CameraId::Front));
            m.on_telemetry(&at(k * 20_000, k), None);
            m.on_outcome(format!("line {k}"));
        }
        let h = m.histories();
        assert!(h.eta_per_s.len() <= 601, "{}", h.eta_per_s.len());
        assert!(h.altitude_m.len() <= 1_001, "{}", h.altitude_m.len());
        assert_eq!(m.log().count(), LOG_CAPACITY);
        assert_eq!(m.log().last().map(|l| l.text.as_str()), Some("line 1999"));
    }

    #[test]
    fn guidance_fills_eta_from_the_front_camera_and_flows_from_the_down_one() {
        let mut m = ConsoleModel::new(SETTINGS);
        m.on_guidance(&guidance(100_000, CameraId::Front));
        m.on_guidance(&guidance(110_000, CameraId::Down));
        let mut stale = guidance(120_000, CameraId::Down);
        stale.staleness_us = 100_000;
        m.on_guidance(&stale);
        // A staleness report: the last frame named again, later.
        let mut report = guidance(210_000, CameraId::Down);
        report.capture_us = SimTime::from_micros(108_000);
        m.on_guidance(&report);
        let h = m.histories();
        let one_point = |h: &History, t_s: f64, value: f64| match h.points()[..] {
            [(t, v)] => (t - t_s).abs() < 1e-9 && v == value,
            _ => false,
        };
        assert!(one_point(&h.eta_per_s, 0.1, 0.31), "{:?}", h.eta_per_s);
        assert!(
            one_point(&h.flow_x_px_s, 0.11, -58.0),
            "{:?}",
            h.flow_x_px_s
        );
        assert!(one_point(&h.flow_y_px_s, 0.11, 1.5), "{:?}", h.flow_y_px_s);
        assert_eq!(h.flow_ref_x_px_s.len(), 4);
        assert_eq!(m.guidance().map(|g| g.t_us.as_micros()), Some(210_000));
        for k in 0..20 {
            m.on_transition(NavTransition {
                t_us: SimTime::from_micros(k),
                from: NavState::Hover,
                to: NavState::Frontal,
                cause: "Start".into(),
            });
        }
        assert_eq!(m.transitions().count(), TRANSITION_CAPACITY);
    }

    #[test]
    fn the_station_lines_are_classified() {
        let mut s = Station::new(OperatorConfig::default(), None);
        let says = |out: Vec<Output>| -> Vec<OutcomeKind> {
            out.into_iter()
                .filter_map(|o| match o {
                    Output::Say(text) => Some(OutcomeKind::of(&text)),
                    _ => None,
                })
                .collect()
        };
        assert_eq!(says(s.command(Command::Arm)), [OutcomeKind::Refused]);
        s.on_telemetry(telemetry(0, FlightMode::Disarmed));
        assert_eq!(says(s.command(Command::Arm)), [OutcomeKind::Sent]);
        let acked = with_ack(telemetry(20_000, FlightMode::Armed), 1, true, "");
        assert_eq!(says(s.on_telemetry(acked)), [OutcomeKind::Acked]);
        assert_eq!(says(s.command(Command::Start)), [OutcomeKind::Refused]);
        s.command(Command::TakeOff { altitude_m: 1.0 });
        let refused = with_ack(telemetry(40_000, FlightMode::Armed), 2, false, "no");
        assert_eq!(says(s.on_telemetry(refused)), [OutcomeKind::Refused]);
        s.command(Command::Stop);
        let mut kinds = Vec::new();
        for k in 1..=40 {
            kinds.extend(says(s.tick(SimTime::from_micros(40_000 + k * 100_000))));
        }
        assert_eq!(kinds.iter().filter(|&&k| k == OutcomeKind::Sent).count(), 3);
        assert_eq!(kinds.last(), Some(&OutcomeKind::Failed));
    }
}
