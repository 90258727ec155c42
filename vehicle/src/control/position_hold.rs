//! The position hold: on an axis whose flow reference is zero, a slow outer loop around
//! the speed loop (eq. 40) that brings the vehicle back to where it stopped (not in the
//! paper, whose hover is eq. 40 with a zero reference).
//!
//! Why. A zero flow reference holds the speed at zero, not the place. The estimator's
//! level wanders (the accelerometer bias's random walk ramps the level by about 0.1 mrad/s
//! in evaluation world `corridors-1029`), a ramp the PI of eq. 40 can follow only with a
//! standing speed error (the ramp's rate over k_i: 0.25–0.8 px/s at 1 m there), and over a
//! dead end's wait the vehicle drifts 0.25 m into a side wall. Integrating the flow gives
//! the place; holding it adds a second integrator, which follows a ramp without error.
//!
//! How. Each measured flow of `cam_d` (as measured at its frame's capture, never the one
//! carried over the delay, which the level's error biases) moves the dead-reckoned
//! position by V Δt, V = −V̄_OF Z / f (eq. 5–6), Δt the time between the two frames'
//! captures. An axis whose reference is zero engages once its measured speed has stayed
//! below `engage_speed_m_s` for `settle_s` (after a manoeuvre's braking and the speed
//! loop's swing back, so it holds where the vehicle came to rest, not where the reference
//! fell to zero nor the nearest point of the braking: held there, a vehicle stopped by S_o
//! kept the few centimetres eq. 40 alone gives back, and crept into a wall from stop to
//! stop in evaluation world `corridors-1003`) and then asks for the flow of the speed
//! −(x − x_hold) / τ, bounded by `max_speed_m_s`. A nonzero reference or a lost flow
//! releases the axis. The axes are the body's, which the constant yaw keeps on the world's.

use protocol::SimTime;
use serde::{Deserialize, Serialize};

use super::flow_speed::FlowInput;
use crate::error::{ConfigError, positive};

const SECTION: &str = "position_hold";

/// The `[position_hold]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PositionHoldConfig {
    /// Hold the place on a zero reference (false: eq. 40 alone holds the speed). On by
    /// default: over 60 evaluation worlds (1060–1119) on two noise seeds it took success
    /// from 53 and 51 to 54 and 53 of 60, crash-free from 57 and 54 to 59 and 59 (README).
    pub enabled: bool,
    /// τ, s: the outer loop's time constant, slow against the speed loop's settling.
    pub time_constant_s: f64,
    /// The fastest return to the held place, m/s.
    pub max_speed_m_s: f64,
    /// An axis engages once its measured speed has been below this, m/s, ...
    pub engage_speed_m_s: f64,
    /// ... for this long, s.
    pub settle_s: f64,
    /// Two frames farther apart than this are not integrated (a gap in the flow), s.
    pub max_interval_s: f64,
}

impl Default for PositionHoldConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            time_constant_s: 4.0,
            max_speed_m_s: 0.2,
            engage_speed_m_s: 0.05,
            settle_s: 1.0,
            max_interval_s: 0.2,
        }
    }
}

impl PositionHoldConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "time_constant_s", self.time_constant_s)?;
        positive(SECTION, "max_speed_m_s", self.max_speed_m_s)?;
        positive(SECTION, "engage_speed_m_s", self.engage_speed_m_s)?;
        positive(SECTION, "settle_s", self.settle_s)?;
        positive(SECTION, "max_interval_s", self.max_interval_s)
    }
}

/// One axis: the dead-reckoned position, its last measured speed, how long that speed has
/// been slow and the place held.
#[derive(Debug, Clone, Copy, Default)]
struct HoldAxis {
    position_m: f64,
    speed_m_s: f64,
    slow_us: u64,
    held_m: Option<f64>,
}

impl HoldAxis {
    /// The flow reference on this axis, px/s, given the ground station's `reference_px_s`.
    fn reference_px_s(
        &mut self,
        config: &PositionHoldConfig,
        reference_px_s: f64,
        measured: bool,
        px_per_m: f64,
    ) -> f64 {
        if reference_px_s != 0.0 || !measured {
            self.held_m = None;
            return reference_px_s;
        }
        if self.held_m.is_none() && self.slow_us as f64 >= config.settle_s * 1e6 {
            self.held_m = Some(self.position_m);
        }
        let Some(held_m) = self.held_m else {
            return 0.0;
        };
        let limit = config.max_speed_m_s;
        let speed_m_s = (-(self.position_m - held_m) / config.time_constant_s).clamp(-limit, limit);
        // V̄_OF = −f V / Z (eq. 5–6).
        -px_per_m * speed_m_s
    }
}

/// The hold on body X (forward) and Y (right).
#[derive(Debug, Clone, Default)]
pub struct PositionHold {
    config: PositionHoldConfig,
    axes: [HoldAxis; 2],
    last_capture: Option<SimTime>,
}

impl PositionHold {
    /// Nothing integrated, nothing held.
    pub fn new(config: PositionHoldConfig) -> Self {
        Self {
            config,
            ..Self::default()
        }
    }

    /// A measured flow (V̄_OFx, V̄_OFy), px/s, of the frame captured at `capture`, seen at
    /// `depth_m` with the focal length `focal_px`; a frame already taken is ignored.
    pub fn on_flow(
        &mut self,
        capture: SimTime,
        flow_px_s: (f64, f64),
        focal_px: f64,
        depth_m: f64,
    ) {
        if self.last_capture.is_some_and(|last| capture <= last) {
            return;
        }
        let m_per_px = depth_m / focal_px;
        if !m_per_px.is_finite() {
            return;
        }
        let interval_us = self
            .last_capture
            .map(|last| capture.as_micros() - last.as_micros())
            .filter(|dt| *dt as f64 <= self.config.max_interval_s * 1e6)
            .unwrap_or(0);
        let interval_s = interval_us as f64 * 1e-6;
        self.last_capture = Some(capture);
        let engage_speed_m_s = self.config.engage_speed_m_s;
        for (axis, flow) in self.axes.iter_mut().zip([flow_px_s.0, flow_px_s.1]) {
            axis.speed_m_s = -flow * m_per_px;
            axis.position_m += axis.speed_m_s * interval_s;
            axis.slow_us = if axis.speed_m_s.abs() < engage_speed_m_s {
                axis.slow_us + interval_us
            } else {
                0
            };
        }
    }

    /// The speed loop's input with the hold's references on the axes it holds (unchanged
    /// when disabled), at `depth_m` with the focal length `focal_px`.
    pub fn apply(&mut self, input: FlowInput, focal_px: Option<f64>, depth_m: f64) -> FlowInput {
        let px_per_m = focal_px.map(|f| f / depth_m).filter(|k| k.is_finite());
        let Some(px_per_m) = px_per_m.filter(|_| self.config.enabled) else {
            self.axes.iter_mut().for_each(|a| a.held_m = None);
            return input;
        };
        let [x, y] = &mut self.axes;
        FlowInput {
            ref_x_px_s: x.reference_px_s(
                &self.config,
                input.ref_x_px_s,
                input.flow_x_px_s.is_some(),
                px_per_m,
            ),
            ref_y_px_s: y.reference_px_s(
                &self.config,
                input.ref_y_px_s,
                input.flow_y_px_s.is_some(),
                px_per_m,
            ),
            ..input
        }
    }

    /// Whether the axes (X, Y) hold a place.
    pub fn holding(&self) -> [bool; 2] {
        self.axes.map(|a| a.held_m.is_some())
    }

    /// Forgets everything (motors off).
    pub fn reset(&mut self) {
        *self = Self::new(self.config);
    }
}

#[cfg(test)]
mod tests {
    use protocol::airframe::Airframe;

    use super::*;
    use crate::control::flow_speed::{FlowSpeedController, FlowSpeedGains};

    const FOCAL_PX: f64 = 160.0;
    const FRAME_DT_S: f64 = 1.0 / 30.0;

    fn at(t_s: f64) -> SimTime {
        SimTime::from_micros((t_s * 1e6).round() as u64)
    }

    fn on() -> PositionHoldConfig {
        PositionHoldConfig {
            enabled: true,
            ..PositionHoldConfig::default()
        }
    }

    fn hovering(flow_x: f64, flow_y: f64) -> FlowInput {
        FlowInput {
            flow_x_px_s: Some(flow_x),
            flow_y_px_s: Some(flow_y),
            ..FlowInput::default()
        }
    }

    #[test]
    fn it_integrates_the_measured_flow_into_metres() {
        let mut hold = PositionHold::new(on());
        // 0.1 m/s forward at 2 m: V̄_OFx = −160 · 0.1 / 2 = −8 px/s, for 1 s of frames.
        for k in 0..=30 {
            hold.on_flow(at(k as f64 * FRAME_DT_S), (-8.0, 4.0), FOCAL_PX, 2.0);
        }
        let [x, y] = hold.axes;
        assert!((x.position_m - 0.1).abs() < 1e-9, "{x:?}");
        assert!((y.position_m + 0.05).abs() < 1e-9, "{y:?}");
        // A frame taken twice or out of order moves nothing; a gap is not integrated.
        hold.on_flow(at(0.5), (-800.0, 0.0), FOCAL_PX, 2.0);
        hold.on_flow(at(5.0), (-8.0, 0.0), FOCAL_PX, 2.0);
        assert!((hold.axes[0].position_m - 0.1).abs() < 1e-9);
    }

    #[test]
    fn it_engages_once_slow_and_asks_back_to_the_place() {
        let mut hold = PositionHold::new(on());
        // Braking at 0.5 m/s (80 px/s at 1 m): no hold, a zero reference.
        hold.on_flow(at(0.0), (-80.0, 0.0), FOCAL_PX, 1.0);
        let out = hold.apply(hovering(-80.0, 0.0), Some(FOCAL_PX), 1.0);
        assert_eq!((out.ref_x_px_s, hold.holding()), (0.0, [false, false]));
        // Slow, but not yet for a second: still free. Then it holds there; 0.4 m further
        // on it asks for 0.1 m/s back, which is a positive flow (V̄_OF = −f V / Z).
        for k in 1..=10 {
            hold.on_flow(at(0.1 * k as f64), (-1.0, 0.0), FOCAL_PX, 1.0);
            hold.apply(hovering(-1.0, 0.0), Some(FOCAL_PX), 1.0);
            assert_eq!(hold.holding(), [k == 10; 2], "{k}");
        }
        hold.axes[0].position_m += 0.4;
        let out = hold.apply(hovering(0.0, 0.0), Some(FOCAL_PX), 1.0);
        assert!((out.ref_x_px_s - 16.0).abs() < 1e-9, "{out:?}");
        // Far off, the return is bounded at 0.2 m/s.
        hold.axes[1].position_m -= 3.0;
        let out = hold.apply(hovering(0.0, 0.0), Some(FOCAL_PX), 1.0);
        assert!((out.ref_y_px_s + 32.0).abs() < 1e-9, "{out:?}");
        // A displacement's reference passes through and releases the axis; so does a lost
        // flow, and a hold that is switched off changes nothing.
        let flying = FlowInput {
            ref_x_px_s: -60.0,
            flow_y_px_s: None,
            ..hovering(0.0, 0.0)
        };
        let out = hold.apply(flying, Some(FOCAL_PX), 1.0);
        assert_eq!((out.ref_x_px_s, out.ref_y_px_s), (-60.0, 0.0));
        assert_eq!(hold.holding(), [false, false]);
        let mut off = PositionHold::new(PositionHoldConfig {
            enabled: false,
            ..PositionHoldConfig::default()
        });
        off.axes[0].position_m = 1.0;
        assert_eq!(
            off.apply(hovering(0.0, 0.0), Some(FOCAL_PX), 1.0),
            hovering(0.0, 0.0)
        );
    }

    /// One axis (roll) of a point mass hovering at 1 m for two minutes while its level ramps: the tilt
    /// follows the speed loop's reference plus the level's error, 0.1 mrad/s.
    fn drift_m(enabled: bool) -> f64 {
        let g = Airframe::GRAVITY_M_S2;
        let mut speed_loop = FlowSpeedController::new(FlowSpeedGains::default()).unwrap();
        let mut hold = PositionHold::new(PositionHoldConfig {
            enabled,
            ..PositionHoldConfig::default()
        });
        let (mut y_m, mut v_m_s, mut tilt_rad) = (0.0, 0.0, 0.0);
        let substeps = 20;
        let dt = FRAME_DT_S / substeps as f64;
        for k in 0..(120.0 / FRAME_DT_S) as usize {
            let t_s = k as f64 * FRAME_DT_S;
            let flow = -FOCAL_PX * v_m_s;
            hold.on_flow(at(t_s), (0.0, flow), FOCAL_PX, 1.0);
            let input = hold.apply(hovering(0.0, flow), Some(FOCAL_PX), 1.0);
            let reference = speed_loop.update(&input, FRAME_DT_S, 1.0).roll_rad + 1e-4 * t_s;
            for _ in 0..substeps {
                tilt_rad += (reference - tilt_rad) * dt / 0.15;
                v_m_s += (g * tilt_rad.tan() - 0.25 * v_m_s) * dt;
                y_m += v_m_s * dt;
            }
        }
        y_m
    }

    #[test]
    fn it_holds_the_place_where_a_ramping_level_drifts_the_speed_loop() {
        let (free, held) = (drift_m(false), drift_m(true));
        assert!(
            free.abs() > 0.15,
            "eq. 40 alone drifts: {free} m ({held} m held)"
        );
        assert!(held.abs() < 0.01, "the hold stays: {held} m");
    }

    #[test]
    fn config_names_bad_fields() {
        let bad = PositionHoldConfig {
            time_constant_s: 0.0,
            ..PositionHoldConfig::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("position_hold.time_constant_s"), "{err}");
    }
}
