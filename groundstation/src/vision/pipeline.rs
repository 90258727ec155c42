//! The per-frame pipeline of section II, for both cameras: Lucas–Kanade flow ([`super::flow`]),
//! then, for `cam_d`, derotation and outlier rejection (eq. 12–14), the Kalman fusion with
//! the gyro (eq. 8–11) and the egomotion of eq. 15; for `cam_f`, derotation, the fit of
//! eq. 16 on the mesh's dominant surface (the translational flow, the focus of expansion
//! and η, eq. 16–19), S_o (eq. 20), the WMA of the lateral and vertical flows (eq. 21–22)
//! and S1–S4 (eq. 23–26); η is the dominant surface's, or that of what lies in the vehicle's
//! path where it is nearer ([`super::path`]).
//!
//! The gyro comes from the vehicle's telemetry, aligned to each frame interval by timestamp
//! (the mean of the body rates stamped inside the interval), never by arrival. For `cam_f`
//! the interval is the mesh's baseline, up to 8 frames when the flow is small
//! ([`super::flow`]): its flows are means over it, and η is carried from the middle of it to
//! the frame's time ([`super::ttc::eta_ahead`]).
//!
//! Axes. Flows come out in the body axes the vehicle's speed loop uses: `cam_d`'s image x is
//! body X and its image y body Y (the paper's Y_d = −Y_r is image "up"), so its flows are
//! −f·V_x/Z and −f·V_y/Z directly. Body rates go into each camera's own axes: `cam_d`
//! (x, y, z) = body (X, Y, Z); `cam_f` (x, y, z) = body (Y, Z, X).

use std::collections::VecDeque;

use nalgebra::{Vector2, Vector3};
use protocol::SimTime;
use protocol::link::{CameraFrame, CameraId};

use super::alarms::{AvoidanceAlarm, AvoidanceSignal, deviation_px_s};
use super::egomotion::{divergence_across_per_s, fit_similarity};
use super::flow::{FlowError, FlowField, FlowTracker};
use super::focus::focus_of_flows;
use super::kalman::{FlowKalman, FlowMeasurement};
use super::outliers::select_inliers;
use super::passage::{Motion, passage};
use super::path::{Velocity, path_eta, surface_in_path};
use super::rim::{RimFlows, rim_flows};
use super::rotation::derotate;
use super::sidestep::{side_clearances_m, side_room_m};
use super::speed_compensation::SpeedCompensation;
use super::surfaces::{Depths, SplitConfig, at_sonar_depth};
use super::trailing::trailing;
use super::ttc::{ObstacleAlarm, TtcEstimate, estimate_ttc, eta_ahead, half_etas};
use super::wma::WeightedMovingAverage;
use super::{ConfigError, FlowSample, VisionConfig};

/// The gyro history, from telemetry.
#[derive(Debug, Clone, Default)]
pub struct GyroHistory {
    samples: VecDeque<(SimTime, [f64; 3])>,
}

impl GyroHistory {
    /// Keeps this much history.
    const SPAN_US: u64 = 2_000_000;

    /// Adds body rates stamped `t`.
    pub fn push(&mut self, t: SimTime, rates_rad_s: [f64; 3]) {
        if self.samples.back().is_some_and(|(last, _)| *last >= t) {
            return;
        }
        self.samples.push_back((t, rates_rad_s));
        while self
            .samples
            .front()
            .is_some_and(|(first, _)| t.as_micros() - first.as_micros() > Self::SPAN_US)
        {
            self.samples.pop_front();
        }
    }

    /// The mean body rates over [t0, t1]; the sample nearest the interval when none is in
    /// it; `None` without any.
    pub fn mean(&self, t0: SimTime, t1: SimTime) -> Option<Vector3<f64>> {
        let inside: Vec<_> = self
            .samples
            .iter()
            .filter(|(t, _)| *t >= t0 && *t <= t1)
            .collect();
        if inside.is_empty() {
            let mid = (t0.as_micros() + t1.as_micros()) / 2;
            return self
                .samples
                .iter()
                .min_by_key(|(t, _)| t.as_micros().abs_diff(mid))
                .map(|(_, r)| Vector3::from(*r));
        }
        let sum = inside
            .iter()
            .fold(Vector3::zeros(), |acc, (_, r)| acc + Vector3::from(*r));
        Some(sum / inside.len() as f64)
    }
}

/// What `cam_d` gives for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DownMeasurement {
    /// The frame's capture time.
    pub t: SimTime,
    /// Rotation-compensated forward flow Ṽ_OFx (eq. 10), px/s (−f·V_x/Z).
    pub flow_x_px_s: f64,
    /// Rotation-compensated lateral flow Ṽ_OFy (eq. 10), px/s (−f·V_y/Z).
    pub flow_y_px_s: f64,
    /// The mean flow without compensation, px/s (for comparison).
    pub raw_flow_px_s: [f64; 2],
    /// Divergence Ṽ_OFz (eq. 15), 1/s.
    pub divergence_per_s: Option<f64>,
    /// Points tracked and points kept.
    pub points: (usize, usize),
    /// Time since a frame was last fused, s.
    pub staleness_s: f64,
}

/// What `cam_f` gives for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrontMeasurement {
    /// The frame's capture time.
    pub t: SimTime,
    /// η, the inverse time-to-contact (eq. 19) at `t`, 1/s; `None` when unknown: the fit
    /// of eq. 16 failed (too few points agree), or η's standard error is above
    /// `max_eta_std_ratio` × ε_obs ([`super::ttc::ObstacleAlarmConfig`]). With
    /// `[vision.path] enabled`, the η of a nearer surface in the vehicle's path where there
    /// is one ([`super::path`]).
    pub eta_per_s: Option<f64>,
    /// The focus of expansion, px from the principal point.
    pub foe_px: Option<[f64; 2]>,
    /// η of the dominant surface's sure fit, 1/s, whatever the path's.
    pub dominant_eta_per_s: Option<f64>,
    /// η of what lies in the vehicle's path ([`super::path::path_eta`]), 1/s.
    pub path_eta_per_s: Option<f64>,
    /// The dominant surface lies beside the path: S_o takes the path's η alone.
    pub beside_path: bool,
    /// The η S_o was given, 1/s.
    pub alarm_eta_per_s: Option<f64>,
    /// S_o (eq. 20).
    pub obstacle: bool,
    /// V̄_OFy^f and V̄_OFz^f: the translational flow along the image axes, px/s, the mean
    /// over the baseline; `None` when η is unknown.
    pub flow_px_s: Option<[f64; 2]>,
    /// Their WMA (eq. 21–22) over the frames whose flow was known (0 before any).
    pub wma_px_s: [f64; 2],
    /// The flow at the rim of the mesh, for the watch on the side of motion
    /// ([`super::rim`]).
    pub rim_flow_px_s: Option<RimFlows>,
    /// Whether the way ahead is open during a slide and during a climb, at the speeds
    /// last given ([`super::passage`]); `false` when unknown or `[vision.passage]` is off.
    pub passage_open: [bool; 2],
    /// The room to the left and to the right in a slide, m ([`super::passage`]; `None`:
    /// nothing seen on that side, or unknown).
    pub passage_room_m: [Option<f64>; 2],
    /// Whether the dominant surface lay on the trailing side of the slide, being passed:
    /// nothing of it went into the lateral WMA and alarm, and it gives eq. 42 no lateral
    /// deviation ([`super::trailing`]).
    pub passing: bool,
    /// S1 (crossed) or S2 (blocked) on the lateral axis (eq. 23–24).
    pub lateral: Option<AvoidanceSignal>,
    /// S3 (crossed) or S4 (blocked) on the vertical axis (eq. 25–26).
    pub vertical: Option<AvoidanceSignal>,
    /// η of the mesh's left and right halves, 1/s ([`super::ttc::half_etas`]): the nearer
    /// side expands faster.
    pub half_eta_per_s: Option<[f64; 2]>,
    /// The least slide to the left and to the right that clears what lies ahead, m (each
    /// `None` beyond the view), while flying ahead ([`super::sidestep`]).
    pub side_clearance_m: Option<[Option<f64>; 2]>,
    /// The room to the left and to the right of the path while flying ahead, m (each `None`
    /// when nothing is seen beside it on that side; [`super::sidestep::side_room_m`]).
    pub side_room_m: Option<[Option<f64>; 2]>,
    /// The baseline the flows were measured over, ending at `t`, s.
    pub baseline_s: f64,
    /// Mesh points tracked and points kept by the fit (on the dominant surface).
    pub points: (usize, usize),
}

/// A frame the pipeline could not use.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The tracker failed.
    #[error(transparent)]
    Flow(#[from] FlowError),
    /// A bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Both cameras' state.
pub struct Pipeline {
    config: VisionConfig,
    down: FlowTracker,
    front: FlowTracker,
    kalman: FlowKalman,
    obstacle: ObstacleAlarm,
    wma: [WeightedMovingAverage; 2],
    avoidance: [AvoidanceAlarm; 2],
    gyro: GyroHistory,
    compensate: bool,
    /// The last flow field of `cam_f` and `cam_d`, for the diagnostics.
    fields: [Option<FlowField>; 2],
    /// The last fit of eq. 16, whose surface the next one holds ([`estimate_ttc`]).
    front_fit: Option<TtcEstimate>,
    /// The vehicle's forward speed, for the path's η ([`super::path`]), m/s.
    forward_speed_m_s: Option<f64>,
    /// Its speeds along `cam_f`'s x (the slide) and y (the climb), m/s.
    avoidance_speeds_m_s: [Option<f64>; 2],
    /// The average of each, to take the flow at ([`super::speed_compensation`]).
    speed_compensation: [SpeedCompensation; 2],
    /// The height above the surface below, for the way ahead's look-ahead
    /// ([`super::passage`]), m.
    height_m: Option<f64>,
    /// The sonar's range, the depth `cam_d`'s flows are expressed at, m, and over a step of
    /// the surface the other surface's ([`super::surfaces`]).
    down_depths: (Option<f64>, Option<f64>),
    /// The depth the last `cam_d` frame's flows were expressed at, m.
    expressed_at_m: Option<f64>,
}

impl std::fmt::Debug for Pipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Pipeline")
            .field("config", &self.config)
            .finish()
    }
}

/// The samples of points at `points_px` flowing at `flow_px_s`.
fn samples_of(points_px: &[[f64; 2]], flow_px_s: &[[f64; 2]]) -> Vec<FlowSample> {
    points_px
        .iter()
        .zip(flow_px_s)
        .map(|(p, f)| FlowSample::new(*p, *f))
        .collect()
}

/// The tracked points of `field` (a mesh's, without its edge columns).
fn samples(field: &FlowField) -> Vec<FlowSample> {
    samples_of(&field.points_px, &field.flow_px_s)
}

impl Pipeline {
    /// A pipeline; `compensate` false skips the rotation compensation (for comparison).
    pub fn new(config: VisionConfig, compensate: bool) -> Result<Self, PipelineError> {
        config.validate()?;
        Ok(Self {
            down: FlowTracker::new(config.down),
            front: FlowTracker::new(config.front),
            kalman: FlowKalman::new(config.kalman)?,
            obstacle: ObstacleAlarm::new(config.obstacle)?,
            wma: [
                WeightedMovingAverage::new(config.wma)?,
                WeightedMovingAverage::new(config.wma)?,
            ],
            avoidance: [
                AvoidanceAlarm::new(config.avoidance)?,
                AvoidanceAlarm::new(config.avoidance)?,
            ],
            gyro: GyroHistory::default(),
            compensate,
            config,
            fields: [None, None],
            front_fit: None,
            forward_speed_m_s: None,
            avoidance_speeds_m_s: [None, None],
            speed_compensation: Default::default(),
            height_m: None,
            down_depths: (None, None),
            expressed_at_m: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &VisionConfig {
        &self.config
    }

    /// The flow field of `camera`'s last frame (`None` when that frame gave none: the first
    /// one, a lost track).
    pub fn last_field(&self, camera: CameraId) -> Option<&FlowField> {
        self.fields[camera.index()].as_ref()
    }

    /// Takes the vehicle's forward speed (from `cam_d`'s flow and the altitude), for the
    /// path's η; `None` when unknown.
    pub fn set_forward_speed(&mut self, speed_m_s: Option<f64>) {
        self.forward_speed_m_s = speed_m_s.filter(|v| v.is_finite());
    }

    /// Takes the vehicle's lateral speed (from `cam_d`'s flow and the altitude) and its
    /// climb rate, for S1–S4's flows at the manoeuvre's average speed; `None` when unknown.
    pub fn set_avoidance_speeds(&mut self, lateral_m_s: Option<f64>, climb_m_s: Option<f64>) {
        self.avoidance_speeds_m_s = [lateral_m_s, climb_m_s].map(|v| v.filter(|v| v.is_finite()));
    }

    /// Takes the vehicle's height above the surface below (from telemetry), for the way
    /// ahead's look-ahead; `None` when unknown.
    pub fn set_height(&mut self, height_m: Option<f64>) {
        self.height_m = height_m.filter(|h| h.is_finite());
    }

    /// The sonar's range below `cam_d`, m, and over a step of the surface the other
    /// surface's depth (`None`: one surface), for [`super::surfaces`]: `cam_d`'s flows are
    /// expressed at the sonar's depth.
    pub fn set_down_depths(&mut self, sonar_m: Option<f64>, other_m: Option<f64>) {
        let depth = |d: Option<f64>| d.filter(|d| d.is_finite() && *d > 0.0);
        self.down_depths = (depth(sonar_m), depth(other_m));
    }

    /// Takes the vehicle's body rates stamped `t` (from telemetry).
    pub fn on_rates(&mut self, t: SimTime, rates_rad_s: [f64; 3]) {
        self.gyro.push(t, rates_rad_s);
    }

    fn rates(&self, field: &FlowField) -> Vector3<f64> {
        let t0 = field.t - std::time::Duration::from_secs_f64(field.dt_s);
        match (self.compensate, self.gyro.mean(t0, field.t)) {
            (true, Some(r)) => r,
            _ => Vector3::zeros(),
        }
    }

    /// A `cam_d` frame; `None` for the first one.
    pub fn on_down(
        &mut self,
        frame: &CameraFrame,
    ) -> Result<Option<DownMeasurement>, PipelineError> {
        let Some(field) = self.down.track(frame)? else {
            return Ok(None);
        };
        self.fields[CameraId::Down.index()] = Some(field.clone());
        let focal = f64::from(frame.intrinsics.fx_px);
        let rates = self.rates(&field);
        let all = samples(&field);
        let n = all.len().max(1) as f64;
        let raw = all.iter().fold(Vector2::zeros(), |a, s| a + s.flow_px_s) / n;
        let t_s = field.t.as_secs_f64();
        // The same speed at a new depth: the filter's flow rescaled to it.
        if let Some(sonar_m) = self.down_depths.0
            && let Some(before_m) = self.expressed_at_m.replace(sonar_m)
        {
            self.kalman.rescale_flow(before_m / sonar_m);
        }
        let all = match self.down_depths {
            (Some(sonar_m), Some(other_m)) => {
                let outliers = &self.config.outliers;
                let split = SplitConfig {
                    sigma: outliers.sigma,
                    floor_px_s: outliers.min_bound_px_s,
                    min_points: outliers.min_inliers,
                };
                let depths = Depths { sonar_m, other_m };
                let expected = self.kalman.estimate().translational_flow_px_s;
                at_sonar_depth(&all, focal, rates, depths, Some(expected), &split).0
            }
            _ => all,
        };
        let (estimate, kept, divergence) =
            match select_inliers(&all, focal, rates, &self.config.outliers) {
                Ok(inliers) => {
                    let divergence = match inliers.across_motion {
                        Some(n) => divergence_across_per_s(&inliers.derotated, n),
                        None => fit_similarity(&inliers.derotated).map(|f| f.divergence_per_s),
                    }
                    .ok();
                    let mut m = FlowMeasurement::from_inliers(&inliers, rates);
                    // Eq. 9's divergence term K V̄_OFz, with V̄_OFz fitted by eq. 15 (across
                    // the motion while it moves, vision::outliers): out of the mean, a climb
                    // or a descent does not read as a translation (the inliers are seldom
                    // centred on the principal point).
                    if let Some(d) = divergence {
                        m.mean_flow_px_s -= inliers.rotation.divergence_gain_px() * d;
                    }
                    (
                        self.kalman.step(t_s, Some(&m)).ok(),
                        inliers.indices.len(),
                        divergence,
                    )
                }
                Err(_) => (self.kalman.step(t_s, None).ok(), 0, None),
            };
        let estimate = estimate.unwrap_or_else(|| self.kalman.estimate());
        let flow = if self.compensate {
            estimate.translational_flow_px_s
        } else {
            raw
        };
        Ok(Some(DownMeasurement {
            t: field.t,
            flow_x_px_s: flow.x,
            flow_y_px_s: flow.y,
            raw_flow_px_s: [raw.x, raw.y],
            divergence_per_s: divergence,
            points: (all.len(), kept),
            staleness_s: estimate.staleness_s,
        }))
    }

    /// A `cam_f` frame; `None` for the first one.
    pub fn on_front(
        &mut self,
        frame: &CameraFrame,
    ) -> Result<Option<FrontMeasurement>, PipelineError> {
        let Some(field) = self.front.track(frame)? else {
            return Ok(None);
        };
        self.fields[CameraId::Front.index()] = Some(field.clone());
        let focal = f64::from(frame.intrinsics.fx_px);
        let body = self.rates(&field);
        let rates = Vector3::new(body.y, body.z, body.x);
        let derotated_of = |samples: Vec<FlowSample>| -> Vec<FlowSample> {
            samples
                .into_iter()
                .map(|s| FlowSample {
                    position_px: s.position_px,
                    flow_px_s: derotate(s.position_px, s.flow_px_s, focal, rates),
                })
                .collect()
        };
        let derotated = derotated_of(samples(&field));
        // The edge columns ([`super::flow::FlowConfig::edge_cols`]): the side watch's alone.
        let edge = derotated_of(samples_of(&field.edge_points_px, &field.edge_flow_px_s));
        let t_s = field.t.as_secs_f64();
        let fit = estimate_ttc(&derotated, &self.config.ttc, self.front_fit.as_ref()).ok();
        // A fit too unsure to tell η = 0 from ε_obs is no fit: η and the flow are unknown,
        // and nothing goes into S_o, the WMA or S1–S4 (they keep what they had).
        let max_eta_std_per_s =
            self.config.obstacle.max_eta_std_ratio * self.config.obstacle.eta_threshold_per_s;
        let sure = fit
            .as_ref()
            .filter(|f| f.eta_std_per_s <= max_eta_std_per_s);
        // η of the dominant surface (eq. 19), or of a nearer one in the vehicle's path; for
        // S_o, the path's alone when the dominant surface lies beside it.
        let [lateral, climb] = self.avoidance_speeds_m_s;
        let velocity = self.forward_speed_m_s.zip(lateral).zip(climb).map(
            |((forward_m_s, lateral), climb)| Velocity {
                forward_m_s,
                crossing_m_s: [lateral, climb],
            },
        );
        // Each point is placed across the way about the focus the flows point from
        // ([`super::focus`]), or the fit's where that one is not known.
        let path_config = &self.config.path;
        let judged = sure
            .filter(|_| path_config.enabled)
            .zip(velocity)
            .map(|(f, velocity)| {
                let fitted = f.focus_px.unwrap_or_else(Vector2::zeros);
                let focus = path_config
                    .focus_from_flows
                    .then(|| focus_of_flows(&derotated, fitted, path_config))
                    .flatten();
                (f, focus.unwrap_or(fitted), velocity)
            });
        let path = judged.and_then(|(_, focus, velocity)| {
            path_eta(&derotated, focus, focal, velocity, &self.config.path)
        });
        let beside = judged.is_some_and(|(f, focus, velocity)| {
            surface_in_path(
                &derotated,
                &f.inliers,
                f.eta_per_s,
                focus,
                focal,
                velocity,
                &self.config.path,
            ) == Some(false)
        });
        let nearest = sure.map(|f| {
            let nearer = self.config.path.nearer_ratio;
            path.filter(|p| *p > nearer * f.eta_per_s.max(0.0))
                .unwrap_or(f.eta_per_s)
        });
        let side_clearance_m = judged.zip(nearest).and_then(|((_, focus, velocity), eta)| {
            side_clearances_m(&derotated, focus, focal, velocity, eta, &self.config.path)
        });
        // Beside the path, as near as the way ahead a slide or a climb looks along.
        let look_ahead_m = self.height_m.map(|h| self.config.passage.look_ahead_m(h));
        let side_room_m = judged.zip(nearest).zip(look_ahead_m).and_then(
            |(((_, focus, velocity), eta), look_ahead_m)| {
                // The edge columns see a side wall nearest.
                let with_edge = [derotated.as_slice(), edge.as_slice()].concat();
                side_room_m(
                    &with_edge,
                    focus,
                    focal,
                    velocity,
                    eta,
                    look_ahead_m,
                    path_config,
                )
            },
        );
        let eta = nearest.map(|e| eta_ahead(e, field.dt_s / 2.0));
        let alarm_eta = if beside {
            path.map(|p| eta_ahead(p, field.dt_s / 2.0))
        } else {
            eta
        };
        let obstacle = match alarm_eta {
            Some(eta) => self
                .obstacle
                .update(t_s, eta)
                .unwrap_or(self.obstacle.is_raised()),
            None => self.obstacle.is_raised(),
        };
        let translation = sure.map(|f| [f.translation_px_s.x, f.translation_px_s.y]);
        // A dominant surface on the trailing side of the slide is being passed: nothing of it
        // goes into the lateral axis's WMA and alarm ([`super::trailing`]).
        let passing = sure
            .zip(self.avoidance_speeds_m_s[0])
            .is_some_and(|(f, speed)| {
                trailing(
                    &derotated,
                    &f.inliers,
                    speed,
                    self.config.passage.min_speed_m_s,
                )
            });
        let mut signals = [0, 1].map(|axis| self.avoidance[axis].signal());
        if let Some(translation) = translation {
            for axis in 0..2 {
                if passing && axis == 0 {
                    continue;
                }
                let speed = self.avoidance_speeds_m_s[axis]
                    .filter(|_| self.config.avoidance.speed_compensated);
                let flow = self.speed_compensation[axis].compensate(t_s, translation[axis], speed);
                let Ok(wma) = self.wma[axis].push(flow) else {
                    continue;
                };
                signals[axis] = self.avoidance[axis]
                    .update(t_s, deviation_px_s(flow, wma), wma)
                    .unwrap_or(signals[axis]);
            }
        }
        let passages = [Motion::Lateral, Motion::Climb].map(|motion| {
            let config = &self.config.passage;
            let axis = usize::from(motion == Motion::Climb);
            self.avoidance_speeds_m_s[axis]
                .zip(self.height_m)
                .filter(|_| config.enabled)
                .and_then(|(v, h)| {
                    passage(&derotated, &field.blank_px, focal, motion, v, h, config)
                })
        });
        let measurement = FrontMeasurement {
            t: field.t,
            eta_per_s: eta,
            foe_px: sure.and_then(|f| f.focus_px).map(|p| [p.x, p.y]),
            dominant_eta_per_s: sure.map(|f| f.eta_per_s),
            path_eta_per_s: path,
            beside_path: beside,
            alarm_eta_per_s: alarm_eta,
            obstacle,
            flow_px_s: translation,
            wma_px_s: [0, 1].map(|axis| self.wma[axis].value().unwrap_or(0.0)),
            lateral: signals[0],
            vertical: signals[1],
            rim_flow_px_s: rim_flows(&derotated, &edge),
            passage_open: passages.map(|p| p.is_some_and(|p| p.is_open(&self.config.passage))),
            passage_room_m: passages[0].map_or([None; 2], |p| p.room_m),
            passing,
            baseline_s: field.dt_s,
            points: (
                derotated.len(),
                fit.as_ref().map_or(0, |f| f.inlier_count()),
            ),
            half_eta_per_s: half_etas(&derotated),
            side_clearance_m,
            side_room_m,
        };
        self.front_fit = fit;
        Ok(Some(measurement))
    }

    /// A frame of either camera.
    pub fn on_frame(&mut self, frame: &CameraFrame) -> Result<FrameOutput, PipelineError> {
        self.fields[frame.camera.index()] = None;
        Ok(match frame.camera {
            CameraId::Down => FrameOutput::Down(self.on_down(frame)?),
            CameraId::Front => FrameOutput::Front(self.on_front(frame)?.map(Box::new)),
        })
    }

    /// Clears the avoidance state when a new manoeuvre starts.
    pub fn reset_avoidance(&mut self) {
        self.obstacle.reset();
        for axis in 0..2 {
            self.wma[axis].reset();
            self.avoidance[axis].reset();
            self.speed_compensation[axis].reset();
        }
    }
}

/// The output of one frame.
#[derive(Debug, Clone, PartialEq)]
pub enum FrameOutput {
    /// From `cam_d` (none for its first frame).
    Down(Option<DownMeasurement>),
    /// From `cam_f` (none for its first frame); boxed, as it is four times the size.
    Front(Option<Box<FrontMeasurement>>),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gyro_history_averages_by_timestamp() {
        let mut g = GyroHistory::default();
        for k in 0..10u64 {
            g.push(SimTime::from_micros(k * 20_000), [k as f64, 0.0, 0.0]);
        }
        // Samples at 40, 60 and 80 ms.
        let m = g
            .mean(SimTime::from_micros(30_000), SimTime::from_micros(90_000))
            .unwrap();
        assert!((m.x - 3.0).abs() < 1e-12);
        // Nothing inside: the nearest.
        let m = g
            .mean(SimTime::from_micros(500_000), SimTime::from_micros(510_000))
            .unwrap();
        assert_eq!(m.x, 9.0);
        assert!(
            GyroHistory::default()
                .mean(SimTime::ZERO, SimTime::ZERO)
                .is_none()
        );
    }
}
