//! The vision pipeline and the navigation on the link, pure: camera frames and telemetry in,
//! [`Guidance`] out, one message per frame, stamped in simulation time. The vision's alarms
//! and flows drive the [`Navigator`] (Fig. 3), whose state and references each guidance
//! carries; its transitions are kept for the node to log.
//!
//! Timing. A frame captured at `capture` reaches the station at `arrival` (its delivery
//! batch's time, after the downlink's delay); processing starts then and takes
//! `processing_latency_ms`, so its guidance is stamped `max(capture, arrival) + latency`.
//! In lockstep this makes the closed loop see a realistic delay that does not depend on the
//! machine; the real cost is measured by the node and logged.
//!
//! Staleness. A frame that gives no measurement (the first one, a tracking failure, a
//! `cam_d` frame whose points the outlier test all refused: the Kalman filter predicts) still
//! produces guidance, with the camera's last values and `staleness_us` = time since the last
//! frame that did. A `cam_f` frame whose η is unknown (the fit of eq. 16 failed or is unsure)
//! gives no measurement either, and its guidance says so: η and the frontal flows `None`,
//! never 0; the navigation holds once η has been unknown for `eta_unknown_hold_s`. When
//! frames stop coming (link loss), a report goes out once no frame of that camera has
//! arrived for `frame_timeout_ms` of station time, and again every such period, with the
//! last values, the last frame named and its `staleness_us` (to that frame's capture, as
//! for the frame itself): the vehicle counts the age from there on its own clock. (Counted
//! to the report's time instead, the vehicle took the report's age as older than the frame
//! and the flow of a 0.1 s outage as 0.2 s old.)
//!
//! Steps of the surface below. The vehicle's altitude is the height above the surface under
//! it ([`Telemetry::altitude_m`], the depth of what `cam_d` sees), and the speeds over the
//! floor are `cam_d`'s flows times it (eq. 5–6). At a step's edge the two part: the sonar's
//! cone reaches a low wall's top before `cam_d`'s view is mostly of it, and leaves it after.
//! Flying at 2.66 m towards the low wall of `course-plain`, the altitude fell to 0.87 m 0.1 m
//! before the wall while `cam_d` still saw the floor; the forward speed read a third of the
//! truth, the path's cross-section ([`crate::vision::path`]) three times too wide in the
//! image, and a side wall 0.6 m away read as ahead (a false S_o); and the navigation, its
//! references scaled to the height ("speed at height"), asked for 60 px/s of a floor 2.7 m
//! below, 1 m/s. Over the top it is no better: `cam_d`'s view (±45°) of a wall 0.8 m thick
//! 0.87 m below is mostly of the floor beyond it, and the speed read a third of the truth
//! again. So when the altitude changes by more than `step_m` from one telemetry message to
//! the next (faster than the vehicle can climb), the surface below has stepped by that
//! much; while the steps since the take-off do not add up to the floor again (within
//! `step_m`), and for `step_settle_s` after the step back down, the depth of what `cam_d`
//! sees is unknown: no speeds over the floor (the path and the way ahead are not judged;
//! S_o goes by the dominant surface, as in the paper), and the navigation keeps the
//! altitude it had. Meanwhile both depths are known, the sonar's range and the other
//! surface's (the floor's over a raised surface, the one left during the settling), and
//! `cam_d`'s flows are expressed at the sonar's depth point by point
//! ([`crate::vision::surfaces`]), as are the navigation's references and the vehicle's gains.

use std::time::Duration;

use protocol::SimTime;
use protocol::link::diagnostics::{FrameDiagnostics, FrontDiagnostics, RimDiagnostics};
use protocol::link::gcs_to_vehicle::{Alarms, Guidance};
use protocol::link::vehicle_to_gcs::{FlightMode, Telemetry};
use protocol::link::{CameraFrame, CameraId};
use serde::{Deserialize, Serialize};

use crate::navigation::{NavInputs, NavigationConfig, Navigator, Transition};
use crate::vision::alarms::{AvoidanceSignal, deviation_px_s};
use crate::vision::pipeline::{
    DownMeasurement, FrameOutput, FrontMeasurement, Pipeline, PipelineError,
};
use crate::vision::rim::Rim;
use crate::vision::{ConfigError, VisionConfig, ground_speed_m_s, positive};

const SECTION: &str = "perception";

/// The `[perception]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PerceptionConfig {
    /// Processing time added to a frame's arrival for its guidance's stamp, ms. Default 2:
    /// about the median measured per frame at 320×240 (1.4 ms, p99 3.2 ms, on one core of
    /// the 2-core development machine; the ground station logs its own figures at exit).
    pub processing_latency_ms: f64,
    /// A camera whose frames have stopped arriving for this long (station time) gets a
    /// staleness report, and again every such period, ms. Default 100 (three frames at
    /// 30 Hz).
    pub frame_timeout_ms: f64,
    /// Compensate the rotation with the gyro (eq. 3–11); off only for comparison.
    pub rotation_compensation: bool,
    /// A change of the altitude by more than this between two telemetry messages is a step
    /// of the surface below, m.
    pub step_m: f64,
    /// For this long after a step the speeds over the floor from `cam_d` are unknown, s.
    pub step_settle_s: f64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            processing_latency_ms: 2.0,
            frame_timeout_ms: 100.0,
            rotation_compensation: true,
            step_m: 0.3,
            step_settle_s: 1.0,
        }
    }
}

impl PerceptionConfig {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        // Zero allowed: no processing time, no settling after a step.
        for (field, value) in [
            ("processing_latency_ms", self.processing_latency_ms),
            ("step_settle_s", self.step_settle_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ConfigError::NotPositive {
                    section: SECTION,
                    field,
                    value,
                });
            }
        }
        positive(SECTION, "frame_timeout_ms", self.frame_timeout_ms)?;
        positive(SECTION, "step_m", self.step_m)?;
        Ok(())
    }
}

/// What the station knows of one camera.
#[derive(Debug, Clone, Copy, Default)]
struct CameraTrack {
    /// The last frame's sequence number, capture time and arrival time.
    last_frame: Option<(u32, SimTime, SimTime)>,
    /// The capture time of the last frame that gave a measurement.
    last_measured: Option<SimTime>,
    /// When the next staleness report is due, once the camera is silent.
    next_report: Option<SimTime>,
}

/// Counters of the perception.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct PerceptionStats {
    /// Frames handled.
    pub frames: u64,
    /// Frames that gave a measurement.
    pub measured: u64,
    /// Frames the pipeline refused (bad size, tracking failure).
    pub errors: u64,
    /// Frames older than the camera's last one (dropped).
    pub out_of_order: u64,
    /// Frames missing from the sequence numbers (lost on the link).
    pub missing: u64,
    /// Staleness reports sent while a camera was silent.
    pub stale_reports: u64,
}

/// The pipeline and what it last measured.
#[derive(Debug)]
pub struct Perception {
    config: PerceptionConfig,
    pipeline: Pipeline,
    tracks: [CameraTrack; 2],
    down: Option<DownMeasurement>,
    front: Option<FrontMeasurement>,
    alarms: Alarms,
    stats: PerceptionStats,
    navigator: Navigator,
    vehicle_mode: Option<FlightMode>,
    nav_time: SimTime,
    transitions: Vec<Transition>,
    focal_px: Option<f64>,
    /// The vehicle's altitude and climb rate from its last telemetry, m and m/s.
    altitude_m: Option<f64>,
    climb_rate_m_s: Option<f64>,
    /// When (telemetry time) the surface below last stepped.
    surface_step_at: Option<SimTime>,
    /// How the sonar's range changed at that step, m (negative: up onto a raised surface).
    surface_step_m: f64,
    /// The height of the surface below over the floor, the steps added up, m.
    surface_m: f64,
    /// When (station time) the last `cam_f` frame with a known η was processed.
    eta_known_at: Option<SimTime>,
}

fn micros(ms: f64) -> Duration {
    Duration::from_micros((ms * 1e3).round() as u64)
}

impl Perception {
    /// A perception with `config`, the vision parameters `vision` and the navigation's.
    pub fn new(
        config: PerceptionConfig,
        vision: VisionConfig,
        navigation: NavigationConfig,
    ) -> Result<Self, PipelineError> {
        config.validate()?;
        Ok(Self {
            navigator: Navigator::new(navigation)?,
            vehicle_mode: None,
            nav_time: SimTime::ZERO,
            transitions: Vec::new(),
            focal_px: None,
            altitude_m: None,
            climb_rate_m_s: None,
            surface_step_at: None,
            surface_step_m: 0.0,
            surface_m: 0.0,
            eta_known_at: None,
            pipeline: Pipeline::new(vision, config.rotation_compensation)?,
            config,
            tracks: [CameraTrack::default(); 2],
            down: None,
            front: None,
            alarms: Alarms::default(),
            stats: PerceptionStats::default(),
        })
    }

    /// The counters.
    pub fn stats(&self) -> PerceptionStats {
        self.stats
    }

    /// The last `cam_d` measurement.
    pub fn down(&self) -> Option<&DownMeasurement> {
        self.down.as_ref()
    }

    /// The last `cam_f` measurement.
    pub fn front(&self) -> Option<&FrontMeasurement> {
        self.front.as_ref()
    }

    /// The navigation state machine.
    pub fn navigator(&self) -> &Navigator {
        &self.navigator
    }

    /// The navigation's transitions since the last call.
    pub fn take_transitions(&mut self) -> Vec<Transition> {
        std::mem::take(&mut self.transitions)
    }

    /// Takes the gyro (the vehicle's body rates at its stamp) and the vehicle's mode from a
    /// telemetry message.
    pub fn on_telemetry(&mut self, telemetry: &Telemetry) {
        self.pipeline
            .on_rates(telemetry.t_us, telemetry.body_rates_rad_s);
        self.vehicle_mode = Some(telemetry.mode);
        let altitude_m = Some(telemetry.altitude_m).filter(|a| a.is_finite());
        if let (Some(before), Some(now)) = (self.altitude_m, altitude_m)
            && (now - before).abs() > self.config.step_m
        {
            self.surface_step_at = Some(telemetry.t_us);
            self.surface_step_m = now - before;
            self.surface_m += before - now;
        }
        self.altitude_m = altitude_m;
        self.climb_rate_m_s = Some(telemetry.vertical_speed_m_s).filter(|v| v.is_finite());
        self.navigate(telemetry.t_us);
    }

    /// Runs the navigation at `t` (never backwards) on the latest measurements.
    fn navigate(&mut self, t: SimTime) {
        self.nav_time = self.nav_time.max(t);
        let t = self.nav_time;
        let timeout = micros(self.config.frame_timeout_ms);
        let fresh = |camera: CameraId| {
            self.tracks[camera.index()]
                .last_measured
                .is_some_and(|m| t <= m + timeout + timeout)
        };
        let (down_fresh, front_fresh) = (fresh(CameraId::Down), fresh(CameraId::Front));
        let fresh_front = self.front.filter(|_| front_fresh);
        let inputs = NavInputs {
            vehicle_mode: self.vehicle_mode,
            alarms: self.alarms,
            down_flow_px_s: self
                .down
                .filter(|_| down_fresh)
                .map(|m| [m.flow_x_px_s, m.flow_y_px_s]),
            front_deviation_px_s: self.front.and_then(|m| {
                let flow = m.flow_px_s?;
                Some([0, 1].map(|axis| {
                    if m.passing && axis == 0 {
                        0.0
                    } else {
                        deviation_px_s(flow[axis], m.wma_px_s[axis])
                    }
                }))
            }),
            front_wma_px_s: self.front.map(|m| m.wma_px_s),
            rim_flow_px_s: self.front.and_then(|m| m.rim_flow_px_s),
            passage_open: fresh_front.map_or([false; 2], |m| m.passage_open),
            passage_room_m: fresh_front.map_or([None; 2], |m| m.passage_room_m),
            half_eta_per_s: self.front.and_then(|m| m.half_eta_per_s),
            side_clearance_m: fresh_front.and_then(|m| m.side_clearance_m),
            side_room_m: fresh_front.and_then(|m| m.side_room_m),
            eta_unknown_s: self
                .eta_known_at
                .map_or(f64::INFINITY, |k| t.saturating_since(k).as_secs_f64()),
            altitude_m: self.down_depth_m(t),
            flow_depth_m: self.altitude_m,
            down_focal_px: self.focal_px,
            climb_rate_m_s: self.climb_rate_m_s,
        };
        let step = self.navigator.update(t, &inputs);
        if step.reset_alarms {
            self.pipeline.reset_avoidance();
            self.alarms = Alarms::default();
        }
        self.transitions.extend(step.transitions);
    }

    /// Processes `frame`, which arrived at `arrival`; the guidance to send, or the reason
    /// there is none (a frame older than the camera's last, or one the pipeline refused).
    pub fn on_frame(
        &mut self,
        frame: &CameraFrame,
        arrival: SimTime,
    ) -> Result<Guidance, FrameRejected> {
        let track = &mut self.tracks[frame.camera.index()];
        if let Some((seq, capture, _)) = track.last_frame {
            if frame.capture <= capture {
                self.stats.out_of_order += 1;
                return Err(FrameRejected::OutOfOrder {
                    camera: frame.camera,
                    seq: frame.seq,
                    last_seq: seq,
                });
            }
            self.stats.missing += u64::from(frame.seq.wrapping_sub(seq).saturating_sub(1));
        }
        track.last_frame = Some((frame.seq, frame.capture, arrival));
        track.next_report = None;
        self.stats.frames += 1;
        if frame.camera == CameraId::Front {
            let depth_m = self.down_depth_m(frame.capture);
            self.pipeline.set_forward_speed(
                self.down
                    .and_then(|d| ground_speed_m_s(d.flow_x_px_s, depth_m, self.focal_px)),
            );
            let lateral = self
                .down
                .and_then(|d| ground_speed_m_s(d.flow_y_px_s, depth_m, self.focal_px));
            self.pipeline
                .set_avoidance_speeds(lateral, self.climb_rate_m_s);
            self.pipeline.set_height(depth_m);
        } else {
            self.pipeline
                .set_down_depths(self.altitude_m, self.other_depth_m(frame.capture));
        }
        let measured = match self.pipeline.on_frame(frame) {
            // Fused into the Kalman filter this frame; otherwise its prediction, kept but
            // not counted as a measurement.
            Ok(FrameOutput::Down(Some(m))) => {
                self.down = Some(m);
                m.staleness_s == 0.0
            }
            Ok(FrameOutput::Front(Some(m))) => {
                self.front = Some(*m);
                self.alarms = alarms_of(&m);
                m.eta_per_s.is_some()
            }
            Ok(_) => false,
            Err(e) => {
                self.stats.errors += 1;
                return Err(FrameRejected::Pipeline(e));
            }
        };
        let track = &mut self.tracks[frame.camera.index()];
        if measured {
            self.stats.measured += 1;
            track.last_measured = Some(frame.capture);
        }
        if frame.camera == CameraId::Down {
            self.focal_px = Some(f64::from(frame.intrinsics.fx_px));
        }
        let t = frame.capture.max(arrival) + micros(self.config.processing_latency_ms);
        if measured && frame.camera == CameraId::Front {
            self.eta_known_at = Some(t);
        }
        self.navigate(t);
        Ok(self.guidance(frame.camera, frame.seq, frame.capture, t))
    }

    /// What the vision saw in `frame`, which gave `guidance`: its flow field in image pixels
    /// (from the top-left corner), η and the focus of expansion (`cam_f`), and ε_obs.
    pub fn diagnostics(&self, frame: &CameraFrame, guidance: &Guidance) -> FrameDiagnostics {
        let (cx, cy) = (
            f64::from(frame.intrinsics.cx_px),
            f64::from(frame.intrinsics.cy_px),
        );
        let image = |p: [f64; 2]| [p[0] + cx, p[1] + cy];
        let field = self
            .pipeline
            .last_field(frame.camera)
            .filter(|f| f.t == frame.capture);
        let front = self
            .front
            .as_ref()
            .filter(|m| frame.camera == CameraId::Front && m.t == frame.capture);
        FrameDiagnostics {
            t_us: guidance.t_us,
            camera: frame.camera,
            frame_seq: frame.seq,
            capture_us: frame.capture,
            width: u32::from(frame.width),
            height: u32::from(frame.height),
            points_px: field.map_or_else(Vec::new, |f| {
                f.points_px
                    .iter()
                    .chain(&f.edge_points_px)
                    .copied()
                    .map(image)
                    .collect()
            }),
            flow_px_s: field.map_or_else(Vec::new, |f| {
                f.flow_px_s
                    .iter()
                    .chain(&f.edge_flow_px_s)
                    .copied()
                    .collect()
            }),
            eta_per_s: front.and_then(|m| m.eta_per_s),
            eta_threshold_per_s: self.pipeline.config().obstacle.eta_threshold_per_s,
            foe_px: front.and_then(|m| m.foe_px).map(image),
            front: front.map(front_diagnostics),
        }
    }

    /// The depth of what `cam_d` sees at `t`: the altitude over the floor; unknown while
    /// it may see another surface too ([`Self::other_depth_m`]: over a raised surface and
    /// within `step_settle_s` after a step), m.
    fn down_depth_m(&self, t: SimTime) -> Option<f64> {
        self.altitude_m.filter(|_| self.other_depth_m(t).is_none())
    }

    /// The depth of the surface other than the sonar's that `cam_d` may see at `t`
    /// ([`crate::vision::surfaces`]): over a raised surface, the floor's; within
    /// `step_settle_s` after a step, the one the sonar left; `None` over the floor, settled.
    fn other_depth_m(&self, t: SimTime) -> Option<f64> {
        let sonar_m = self.altitude_m?;
        let settle = Duration::from_secs_f64(self.config.step_settle_s);
        if self.surface_m.abs() >= self.config.step_m {
            Some(sonar_m + self.surface_m)
        } else if self.surface_step_at.is_some_and(|step| t < step + settle) {
            Some(sonar_m - self.surface_step_m)
        } else {
            None
        }
    }

    /// Staleness reports due at `now` for cameras that have gone silent.
    pub fn tick(&mut self, now: SimTime) -> Vec<Guidance> {
        self.navigate(now);
        let timeout = micros(self.config.frame_timeout_ms);
        let mut out = Vec::new();
        for camera in [CameraId::Front, CameraId::Down] {
            let track = &mut self.tracks[camera.index()];
            let Some((seq, capture, arrival)) = track.last_frame else {
                continue;
            };
            let due = track.next_report.unwrap_or(arrival + timeout);
            if now < due {
                continue;
            }
            track.next_report = Some(now + timeout);
            self.stats.stale_reports += 1;
            out.push(self.guidance(camera, seq, capture, now));
        }
        out
    }

    /// The guidance for `camera`'s frame `seq` captured at `capture`, stamped `t`, its
    /// staleness counted up to the capture.
    fn guidance(&self, camera: CameraId, seq: u32, capture: SimTime, t: SimTime) -> Guidance {
        let staleness_us = self.tracks[camera.index()]
            .last_measured
            .map_or(capture.as_micros(), |m| {
                capture.as_micros().saturating_sub(m.as_micros())
            });
        let down = self.down.as_ref();
        let front = self.front.as_ref();
        let references = self.navigator.references();
        Guidance {
            t_us: t,
            camera,
            frame_seq: seq,
            capture_us: capture,
            staleness_us,
            state: self.navigator.state(),
            flow_x_px_s: down.map(|m| m.flow_x_px_s),
            flow_y_px_s: down.map(|m| m.flow_y_px_s),
            flow_ref_x_px_s: references.flow_x_px_s,
            flow_ref_y_px_s: references.flow_y_px_s,
            climb_rate_ref_m_s: references.climb_rate_m_s,
            down_focal_px: self.focal_px,
            divergence_per_s: down.and_then(|m| m.divergence_per_s),
            eta_per_s: front.and_then(|m| m.eta_per_s),
            front_flow_px_s: front.and_then(|m| m.flow_px_s),
            front_wma_px_s: front.map(|m| m.wma_px_s),
            alarms: self.alarms,
        }
    }
}

/// The alarms S_o and S1–S4 of a `cam_f` measurement.
/// What `m` holds beyond η, for the recording.
fn front_diagnostics(m: &FrontMeasurement) -> FrontDiagnostics {
    let rim = |r: Option<Rim>| {
        r.map(|r| RimDiagnostics {
            offset_px: r.outer.offset_px,
            flow_px_s: r.outer.flow_px_s,
            inner_offset_px: r.inner.map(|b| b.offset_px),
            inner_flow_px_s: r.inner.map(|b| b.flow_px_s),
        })
    };
    let rims = m.rim_flow_px_s.unwrap_or_default();
    FrontDiagnostics {
        dominant_eta_per_s: m.dominant_eta_per_s,
        path_eta_per_s: m.path_eta_per_s,
        beside_path: m.beside_path,
        alarm_eta_per_s: m.alarm_eta_per_s,
        obstacle: m.obstacle,
        flow_px_s: m.flow_px_s,
        wma_px_s: m.wma_px_s,
        rims: [rims.x[0], rims.x[1], rims.y[0], rims.y[1]].map(rim),
        passage_open: m.passage_open,
        passage_room_m: m.passage_room_m,
        side_clearance_m: m.side_clearance_m,
        side_room_m: m.side_room_m,
        passing: m.passing,
        points: [m.points.0, m.points.1],
    }
}

fn alarms_of(m: &FrontMeasurement) -> Alarms {
    Alarms {
        s_o: m.obstacle,
        s1: m.lateral == Some(AvoidanceSignal::Crossed),
        s2: m.lateral == Some(AvoidanceSignal::Blocked),
        s3: m.vertical == Some(AvoidanceSignal::Crossed),
        s4: m.vertical == Some(AvoidanceSignal::Blocked),
    }
}

/// A frame that gave no guidance.
#[derive(Debug, thiserror::Error)]
pub enum FrameRejected {
    /// Not newer than the camera's last frame (reordered or duplicated on the link).
    #[error("{camera:?} frame {seq} is not newer than frame {last_seq}: dropped")]
    OutOfOrder {
        /// The camera.
        camera: CameraId,
        /// Its sequence number.
        seq: u32,
        /// The last one handled.
        last_seq: u32,
    },
    /// The pipeline could not use it.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::link::Intrinsics;
    use protocol::link::gcs_to_vehicle::NavState;

    /// A textured frame shifted by `shift_px` columns.
    fn frame(camera: CameraId, seq: u32, t_us: u64, shift_px: usize) -> CameraFrame {
        let (w, h) = (160usize, 120usize);
        let mut pixels = vec![0u8; w * h];
        for (j, row) in pixels.chunks_exact_mut(w).enumerate() {
            for (i, p) in row.iter_mut().enumerate() {
                let x = (i + shift_px) as f64;
                let y = j as f64;
                let v = 128.0
                    + 60.0 * (x * 0.31).sin() * (y * 0.17).cos()
                    + 40.0 * (x * 0.07 + y * 0.11).sin();
                *p = v as u8;
            }
        }
        CameraFrame {
            camera,
            seq,
            capture: SimTime::from_micros(t_us),
            width: w as u16,
            height: h as u16,
            intrinsics: Intrinsics {
                fx_px: 80.0,
                fy_px: 80.0,
                cx_px: 79.5,
                cy_px: 59.5,
            },
            pixels,
        }
    }

    fn perception() -> Perception {
        Perception::new(
            PerceptionConfig::default(),
            VisionConfig::default(),
            NavigationConfig::default(),
        )
        .unwrap()
    }

    #[test]
    fn guidance_is_stamped_at_arrival_plus_the_processing_latency() {
        let mut p = perception();
        let first = p
            .on_frame(&frame(CameraId::Down, 0, 0, 0), SimTime::ZERO)
            .unwrap();
        // No measurement from a first frame: none to report, stale since the start.
        assert_eq!(first.flow_x_px_s, None);
        assert_eq!(first.t_us, SimTime::from_micros(2_000));
        // The second frame arrives 150 ms after its capture (a slow downlink).
        let second = p
            .on_frame(
                &frame(CameraId::Down, 1, 33_333, 2),
                SimTime::from_micros(183_333),
            )
            .unwrap();
        assert_eq!(second.t_us, SimTime::from_micros(185_333));
        assert_eq!(second.capture_us, SimTime::from_micros(33_333));
        assert_eq!((second.camera, second.frame_seq), (CameraId::Down, 1));
        assert_eq!(second.staleness_us, 0);
        // Two columns to the left in 1/30 s: about −60 px/s along x.
        let flow = second.flow_x_px_s.unwrap();
        assert!((flow + 60.0).abs() < 6.0, "{flow}");
        assert_eq!(p.stats().measured, 1);
    }

    #[test]
    fn a_silent_camera_gets_staleness_reports() {
        let mut p = perception();
        p.on_frame(&frame(CameraId::Down, 0, 0, 0), SimTime::ZERO)
            .unwrap();
        p.on_frame(
            &frame(CameraId::Down, 1, 33_333, 1),
            SimTime::from_micros(33_333),
        )
        .unwrap();
        assert!(p.tick(SimTime::from_micros(100_000)).is_empty());
        let reports = p.tick(SimTime::from_micros(133_333));
        assert_eq!(reports.len(), 1);
        // Frame 1 gave a measurement: the age runs from its capture.
        assert_eq!(reports[0].staleness_us, 0);
        assert_eq!(reports[0].capture_us, SimTime::from_micros(33_333));
        assert_eq!(reports[0].frame_seq, 1);
        assert_eq!(reports[0].t_us, SimTime::from_micros(133_333));
        assert!(reports[0].flow_x_px_s.is_some());
        // Then once per timeout, not at every tick.
        assert!(p.tick(SimTime::from_micros(200_000)).is_empty());
        let again = &p.tick(SimTime::from_micros(233_333))[0];
        assert_eq!(again.t_us, SimTime::from_micros(233_333));
        assert_eq!(again.staleness_us, 0);
        // A frame ends the silence; a lost one in between is counted.
        let g = p
            .on_frame(
                &frame(CameraId::Down, 3, 300_000, 3),
                SimTime::from_micros(300_000),
            )
            .unwrap();
        assert_eq!(g.staleness_us, 0);
        assert_eq!(p.stats().missing, 1);
        assert_eq!(p.stats().stale_reports, 2);
        assert!(p.tick(SimTime::from_micros(350_000)).is_empty());
    }

    #[test]
    fn a_slow_but_steady_link_is_not_stale() {
        let mut p = perception();
        // Every frame arrives 150 ms after its capture, none lost.
        for k in 0..10u64 {
            let capture = k * 33_333;
            let arrival = SimTime::from_micros(capture + 150_000);
            p.on_frame(
                &frame(CameraId::Down, k as u32, capture, k as usize),
                arrival,
            )
            .unwrap();
            assert!(p.tick(arrival).is_empty(), "frame {k}");
        }
        assert_eq!(p.stats().stale_reports, 0);
    }

    #[test]
    fn old_and_bad_frames_are_refused_and_counted() {
        let mut p = perception();
        p.on_frame(
            &frame(CameraId::Front, 5, 100_000, 0),
            SimTime::from_micros(100_000),
        )
        .unwrap();
        let old = p.on_frame(
            &frame(CameraId::Front, 4, 66_666, 0),
            SimTime::from_micros(100_000),
        );
        assert!(matches!(old, Err(FrameRejected::OutOfOrder { seq: 4, .. })));
        let mut bad = frame(CameraId::Front, 6, 133_333, 0);
        bad.width = 80;
        assert!(matches!(
            p.on_frame(&bad, SimTime::from_micros(133_333)),
            Err(FrameRejected::Pipeline(_))
        ));
        assert_eq!((p.stats().out_of_order, p.stats().errors), (1, 1));
    }

    /// A frame of independent noise: no flow to track, so no fit of eq. 16.
    fn noise(camera: CameraId, seq: u32, t_us: u64) -> CameraFrame {
        let mut f = frame(camera, seq, t_us, 0);
        let mut state = 0x9E37_79B9_7F4A_7C15_u64 ^ u64::from(seq);
        for p in &mut f.pixels {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            *p = (state >> 56) as u8;
        }
        f
    }

    #[test]
    fn an_unsure_eta_goes_out_unknown_and_holds_the_frontal_displacement() {
        let mut p = perception();
        let telemetry = |p: &mut Perception, t_us: u64, mode: FlightMode| {
            p.on_telemetry(&crate::testing::telemetry(t_us, mode));
        };
        let displacing = |p: &mut Perception, t_us: u64| {
            telemetry(p, t_us, FlightMode::Displacement);
        };
        // Hovering before a textured wall sliding past: η known, ≈ 0.
        let mut t_us = 0;
        for seq in 0..10 {
            telemetry(&mut p, t_us, FlightMode::Hovering);
            let g = p
                .on_frame(
                    &frame(CameraId::Front, seq, t_us, seq as usize),
                    SimTime::from_micros(t_us),
                )
                .unwrap();
            if seq > 0 {
                let eta = g.eta_per_s.expect("η known on a textured wall");
                assert!(eta.abs() < 0.1, "{eta}");
                assert!(g.front_flow_px_s.is_some());
            }
            t_us += 33_333;
        }
        // The operator's start: the frontal displacement, η known.
        displacing(&mut p, t_us);
        assert_eq!(p.navigator().state(), NavState::Frontal);
        // Noise: η unknown, never 0, and the frontal displacement holds after 0.3 s.
        for seq in 10..30 {
            displacing(&mut p, t_us);
            let g = p
                .on_frame(
                    &noise(CameraId::Front, seq, t_us),
                    SimTime::from_micros(t_us),
                )
                .unwrap();
            assert_eq!(g.eta_per_s, None, "frame {seq}");
            assert_eq!(g.front_flow_px_s, None, "frame {seq}");
            assert!(!g.alarms.s_o);
            t_us += 33_333;
        }
        let transitions = p.take_transitions();
        assert_eq!(
            transitions.last().map(|t| (t.to, t.cause)),
            Some((NavState::Hover, crate::navigation::Cause::EtaUnknown)),
            "{transitions:?}"
        );
        // The held η's frames count as unmeasured.
        assert_eq!(p.stats().measured, 9);
    }

    #[test]
    fn a_front_frames_diagnostics_hold_the_alarms_inputs_and_the_rims() {
        let mut p = perception();
        let mut last = None;
        for seq in 0..10u32 {
            let t_us = u64::from(seq) * 33_333;
            p.on_telemetry(&crate::testing::telemetry(t_us, FlightMode::Hovering));
            let f = frame(CameraId::Front, seq, t_us, seq as usize);
            let g = p.on_frame(&f, SimTime::from_micros(t_us)).unwrap();
            last = Some((f, g));
        }
        let (f, g) = last.unwrap();
        let front = p.diagnostics(&f, &g).front.expect("a measured cam_f frame");
        // Hovering: the path is not judged, and S_o was given the guidance's η.
        assert!(front.dominant_eta_per_s.is_some());
        assert_eq!((front.path_eta_per_s, front.beside_path), (None, false));
        assert_eq!(front.alarm_eta_per_s, g.eta_per_s);
        assert_eq!(front.obstacle, g.alarms.s_o);
        assert_eq!(Some(front.wma_px_s), g.front_wma_px_s);
        // The texture slides one column a frame to the left: the side rims flow as the
        // mean does, about −30 px/s.
        let flow_x = front.flow_px_s.unwrap()[0];
        for rim in &front.rims[..2] {
            let rim = rim.expect("both side rims tracked");
            assert!((rim.flow_px_s - flow_x).abs() < 3.0, "{rim:?} vs {flow_x}");
        }
        assert!(front.points[1] > 0 && front.points[1] <= front.points[0]);
        // A `cam_d` frame has none.
        let down = frame(CameraId::Down, 0, 400_000, 0);
        let g = p.on_frame(&down, SimTime::from_micros(400_000)).unwrap();
        assert_eq!(p.diagnostics(&down, &g).front, None);
    }

    #[test]
    fn a_step_of_the_surface_below_leaves_the_depth_of_cam_d_unknown_while_it_settles() {
        let mut p = perception();
        let at = |p: &mut Perception, t_us: u64, altitude_m: f64| {
            let mut t = crate::testing::telemetry(t_us, FlightMode::Displacement);
            t.altitude_m = altitude_m;
            p.on_telemetry(&t);
        };
        // Climbing at 0.5 m/s, 20 ms apart: no step.
        for k in 0..50 {
            at(&mut p, k * 20_000, 1.0 + 0.01 * k as f64);
        }
        assert_eq!(p.down_depth_m(SimTime::from_micros(980_000)), Some(1.49));
        // Over a low wall's top, 1.49 m to 0.5 m in one message: unknown while over it.
        for t_us in (1_000_000..4_000_000).step_by(20_000) {
            at(&mut p, t_us, 0.5);
            assert_eq!(p.down_depth_m(SimTime::from_micros(t_us)), None, "{t_us}");
        }
        // Off it, back to the floor: known again 1 s after.
        at(&mut p, 4_000_000, 1.5);
        for t_us in [4_000_000, 4_500_000, 4_999_999] {
            assert_eq!(p.down_depth_m(SimTime::from_micros(t_us)), None, "{t_us}");
        }
        assert_eq!(p.down_depth_m(SimTime::from_micros(5_000_000)), Some(1.5));
    }

    #[test]
    fn bad_settings_are_refused() {
        let config = PerceptionConfig {
            frame_timeout_ms: 0.0,
            ..PerceptionConfig::default()
        };
        let error = Perception::new(config, VisionConfig::default(), NavigationConfig::default())
            .unwrap_err();
        assert!(error.to_string().contains("frame_timeout_ms"), "{error}");
    }
}
