//! The ground station's guidance as the vehicle holds it between frames: the last flow
//! measurements and references for the speed loop (eq. 40), η for the anti-collision law
//! (eq. 41), each with the capture time of the frame it came from.
//!
//! Freshness. A measurement is used while its frame is at most `max_age_s` old (simulation
//! time, capture to now: the downlink, the processing and the uplink together); older, or
//! below `min_altitude_m` where the downward camera sees too little of the floor, the loop
//! gets no measurement and levels the vehicle (eq. 40 with no error term). Guidance that is
//! older than what is held (reordered on the link) is ignored.
//!
//! Delay. With `predict_delay` the flow is carried from its frame's capture to now with the
//! vehicle's own attitude ([`crate::control::flow_prediction`]), so the loop does not act
//! on the flow of a link delay ago.

use protocol::SimTime;
use protocol::link::CameraId;
use protocol::link::gcs_to_vehicle::{Guidance, NavState};
use serde::{Deserialize, Serialize};

use crate::control::flow_prediction::{TiltIntegral, predicted_flow_px_s};
use crate::control::flow_speed::FlowInput;
use crate::error::{ConfigError, positive};

const SECTION: &str = "guidance";

/// The `[guidance]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GuidanceConfig {
    /// Oldest frame whose measurements the loops use, s (capture to now).
    pub max_age_s: f64,
    /// Lowest altitude at which the speed loop uses the downward flow, m.
    pub min_altitude_m: f64,
    /// Carry the flow over the delay from its capture to now with the attitude.
    pub predict_delay: bool,
}

impl Default for GuidanceConfig {
    fn default() -> Self {
        Self {
            max_age_s: 0.5,
            min_altitude_m: 0.3,
            predict_delay: true,
        }
    }
}

impl GuidanceConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "max_age_s", self.max_age_s)?;
        positive(SECTION, "min_altitude_m", self.min_altitude_m)
    }
}

/// A value with the capture time of the frame it came from.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Stamped<T> {
    capture: SimTime,
    value: T,
}

/// The held guidance.
#[derive(Debug, Clone, Default)]
pub struct GuidanceHold {
    config: GuidanceConfig,
    flow: Option<Stamped<(f64, f64)>>,
    eta: Option<Stamped<f64>>,
    references: (f64, f64),
    climb_rate_m_s: f64,
    focal_px: Option<f64>,
    state: Option<NavState>,
    latest: Option<SimTime>,
    drag_per_s: [f64; 2],
}

impl GuidanceHold {
    /// Nothing held yet; the prediction over the delay uses the drag per unit mass
    /// `drag_per_s` along body X and Y ([`crate::control::flow_prediction::drag_per_s`]).
    pub fn new(config: GuidanceConfig, drag_per_s: [f64; 2]) -> Self {
        Self {
            config,
            drag_per_s,
            ..Self::default()
        }
    }

    /// Takes a guidance message; false when it is older than what is held (ignored).
    pub fn on_guidance(&mut self, g: &Guidance) -> bool {
        if self.latest.is_some_and(|t| g.t_us < t) {
            return false;
        }
        self.latest = Some(g.t_us);
        self.references = (g.flow_ref_x_px_s, g.flow_ref_y_px_s);
        self.climb_rate_m_s = g.climb_rate_ref_m_s;
        if let Some(f) = g.down_focal_px.filter(|f| f.is_finite() && *f > 0.0) {
            self.focal_px = Some(f);
        }
        self.state = Some(g.state);
        // The measurement's age runs from the last frame that gave it.
        let measured =
            SimTime::from_micros(g.capture_us.as_micros().saturating_sub(g.staleness_us));
        let (down_capture, front_capture) = match g.camera {
            CameraId::Down => (measured, self.eta.map_or(measured, |e| e.capture)),
            CameraId::Front => (self.flow.map_or(measured, |f| f.capture), measured),
        };
        if let (Some(x), Some(y)) = (g.flow_x_px_s, g.flow_y_px_s)
            && x.is_finite()
            && y.is_finite()
        {
            self.flow = Some(Stamped {
                capture: down_capture,
                value: (x, y),
            });
        }
        if let Some(eta) = g.eta_per_s.filter(|e| e.is_finite()) {
            self.eta = Some(Stamped {
                capture: front_capture,
                value: eta,
            });
        }
        true
    }

    fn fresh<T: Copy>(&self, held: Option<Stamped<T>>, now: SimTime) -> Option<Stamped<T>> {
        let max_age_us = (self.config.max_age_s * 1e6) as u64;
        held.filter(|s| now.as_micros().saturating_sub(s.capture.as_micros()) <= max_age_us)
    }

    /// The climb rate of the ground station's altitude displacement, while its guidance is
    /// fresh; 0 otherwise, m/s.
    pub fn climb_rate_m_s(&self, now: SimTime) -> f64 {
        let max_age_us = (self.config.max_age_s * 1e6) as u64;
        match self.latest {
            Some(t) if now.as_micros().saturating_sub(t.as_micros()) <= max_age_us => {
                self.climb_rate_m_s
            }
            _ => 0.0,
        }
    }

    /// The ground station's navigation state, once it has sent one.
    pub fn state(&self) -> Option<NavState> {
        self.state
    }

    /// The speed loop's input at `now` and `altitude_m`: the fresh flows (carried to now with
    /// `tilt`, less the learnt `level`, when `predict_delay`) and the ground station's
    /// references, or zero references
    /// when `hold_position` (the vehicle's own hover: before the operator's start, during a
    /// link-loss hover).
    pub fn flow_input(
        &self,
        now: SimTime,
        altitude_m: f64,
        hold_position: bool,
        tilt: &TiltIntegral,
        level: [f64; 2],
    ) -> FlowInput {
        let flow = self
            .fresh(self.flow, now)
            .filter(|_| altitude_m >= self.config.min_altitude_m)
            .map(|s| match self.focal_px {
                Some(f) if self.config.predict_delay => predicted_flow_px_s(
                    s.value,
                    s.capture,
                    tilt,
                    f,
                    altitude_m,
                    self.drag_per_s,
                    level,
                ),
                _ => s.value,
            });
        let (ref_x_px_s, ref_y_px_s) = if hold_position {
            (0.0, 0.0)
        } else {
            self.references
        };
        FlowInput {
            flow_x_px_s: flow.map(|f| f.0),
            flow_y_px_s: flow.map(|f| f.1),
            ref_x_px_s,
            ref_y_px_s,
        }
    }

    /// The capture time of the flow held, fresh or not; `None` before the first.
    pub fn flow_captured(&self) -> Option<SimTime> {
        self.flow.map(|f| f.capture)
    }

    /// The downward camera's focal length, px, once the ground station has sent it.
    pub fn focal_px(&self) -> Option<f64> {
        self.focal_px
    }

    /// η at `now` when fresh.
    pub fn eta_per_s(&self, now: SimTime) -> Option<f64> {
        self.fresh(self.eta, now).map(|s| s.value)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::link::gcs_to_vehicle::Alarms;

    fn guidance(camera: CameraId, capture_ms: u64, staleness_ms: u64) -> Guidance {
        Guidance {
            t_us: SimTime::from_micros(capture_ms * 1000 + 4000),
            camera,
            frame_seq: 0,
            capture_us: SimTime::from_micros(capture_ms * 1000),
            staleness_us: staleness_ms * 1000,
            state: NavState::Frontal,
            flow_x_px_s: Some(-40.0),
            flow_y_px_s: Some(2.0),
            flow_ref_x_px_s: -50.0,
            flow_ref_y_px_s: 0.0,
            climb_rate_ref_m_s: 0.0,
            down_focal_px: Some(160.0),
            divergence_per_s: None,
            eta_per_s: Some(0.3),
            front_flow_px_s: None,
            front_wma_px_s: None,
            alarms: Alarms::default(),
        }
    }

    fn at_ms(ms: u64) -> SimTime {
        SimTime::from_micros(ms * 1000)
    }

    /// No attitude history: nothing to predict with.
    fn level() -> TiltIntegral {
        TiltIntegral::new(1.0)
    }

    #[test]
    fn fresh_guidance_feeds_the_loop_with_its_references() {
        let mut h = GuidanceHold::new(GuidanceConfig::default(), [0.0; 2]);
        assert_eq!(
            h.flow_input(at_ms(0), 1.0, false, &level(), [0.0; 2])
                .flow_x_px_s,
            None
        );
        assert!(h.on_guidance(&guidance(CameraId::Down, 100, 0)));
        let input = h.flow_input(at_ms(300), 1.0, false, &level(), [0.0; 2]);
        assert_eq!(input.flow_x_px_s, Some(-40.0));
        assert_eq!(input.flow_y_px_s, Some(2.0));
        assert_eq!((input.ref_x_px_s, input.ref_y_px_s), (-50.0, 0.0));
        assert_eq!(h.state(), Some(NavState::Frontal));
        // The vehicle's own hover zeroes the references but keeps the measurement.
        let hold = h.flow_input(at_ms(300), 1.0, true, &level(), [0.0; 2]);
        assert_eq!((hold.ref_x_px_s, hold.flow_x_px_s), (0.0, Some(-40.0)));
        assert_eq!(h.eta_per_s(at_ms(300)), Some(0.3));
    }

    #[test]
    fn old_or_low_measurements_are_not_used() {
        let mut h = GuidanceHold::new(GuidanceConfig::default(), [0.0; 2]);
        h.on_guidance(&guidance(CameraId::Down, 100, 0));
        // 0.5 s after its capture: still used; after: not.
        assert!(
            h.flow_input(at_ms(600), 1.0, false, &level(), [0.0; 2])
                .flow_x_px_s
                .is_some()
        );
        assert!(
            h.flow_input(at_ms(601), 1.0, false, &level(), [0.0; 2])
                .flow_x_px_s
                .is_none()
        );
        assert!(h.eta_per_s(at_ms(601)).is_none());
        // Below the altitude floor.
        assert!(
            h.flow_input(at_ms(200), 0.2, false, &level(), [0.0; 2])
                .flow_x_px_s
                .is_none()
        );
        // A staleness report: the value is as old as the last measured frame.
        let mut h = GuidanceHold::new(GuidanceConfig::default(), [0.0; 2]);
        h.on_guidance(&guidance(CameraId::Down, 1000, 600));
        assert!(
            h.flow_input(at_ms(1050), 1.0, false, &level(), [0.0; 2])
                .flow_x_px_s
                .is_none()
        );
    }

    #[test]
    fn the_flow_is_carried_over_the_delay_and_the_climb_rate_held_while_fresh() {
        let mut h = GuidanceHold::new(GuidanceConfig::default(), [0.0; 2]);
        let mut g = guidance(CameraId::Down, 100, 0);
        g.climb_rate_ref_m_s = 0.3;
        h.on_guidance(&g);
        let mut tilt = TiltIntegral::new(1.0);
        for k in 0..=150 {
            tilt.push(at_ms(2 * k), 0.0, 0.1);
        }
        // 200 ms nose up since the capture at 100 ms, f = 160 px, 1 m up.
        let input = h.flow_input(at_ms(300), 1.0, false, &tilt, [0.0; 2]);
        let expected = -40.0 + 160.0 * 9.80665 * 0.1f64.tan() * 0.2;
        assert!(
            (input.flow_x_px_s.unwrap() - expected).abs() < 0.1,
            "{input:?}"
        );
        let off = GuidanceHold {
            config: GuidanceConfig {
                predict_delay: false,
                ..GuidanceConfig::default()
            },
            ..h.clone()
        };
        assert_eq!(
            off.flow_input(at_ms(300), 1.0, false, &tilt, [0.0; 2])
                .flow_x_px_s,
            Some(-40.0)
        );
        assert_eq!(h.climb_rate_m_s(at_ms(500)), 0.3);
        assert_eq!(
            h.climb_rate_m_s(at_ms(700)),
            0.0,
            "stale guidance: no climb"
        );
    }

    #[test]
    fn reordered_guidance_is_ignored() {
        let mut h = GuidanceHold::new(GuidanceConfig::default(), [0.0; 2]);
        assert!(h.on_guidance(&guidance(CameraId::Down, 200, 0)));
        let mut old = guidance(CameraId::Down, 100, 0);
        old.flow_x_px_s = Some(99.0);
        assert!(!h.on_guidance(&old));
        assert_eq!(
            h.flow_input(at_ms(250), 1.0, false, &level(), [0.0; 2])
                .flow_x_px_s,
            Some(-40.0)
        );
    }

    #[test]
    fn bad_settings_name_the_field() {
        let config = GuidanceConfig {
            max_age_s: 0.0,
            ..GuidanceConfig::default()
        };
        let error = config.validate().unwrap_err().to_string();
        assert!(error.contains("guidance.max_age_s"), "{error}");
    }
}
