//! The tilt at which the vehicle truly holds still, learnt in flight from the ground
//! station's flow, for the delay prediction ([`super::flow_prediction`]; not in the paper).
//!
//! Why. The prediction carries the flow over the link's delay with the estimated tilt: a
//! tilt θ accelerates the flow at (f g / Z) tan θ. But the estimator's level is not the true
//! one for long: it is calibrated at rest, and the accelerometer's bias wanders (the EuRoC
//! random walk, 3·10⁻³ m/s³/√Hz, tilts it 4 mrad σ in 200 s) and the body's drag tilts the
//! gravity it sees. Hovering, the flow loop's integral takes the true level's tilt (2.6 mrad
//! of roll after two minutes in evaluation world `corridors-1029`), the prediction reads it
//! as an acceleration over the 0.1–0.2 s of delay, and the loop holds the flow it predicts
//! at zero, not the one measured: 0.8 px/s, 5 mm/s at 1 m, a drift of 0.25 m over a dead
//! end's wait into a side wall's reach.
//!
//! How. Between two measured flows F_{k−1} and F_k of `cam_d`, Δ apart, the model of
//! [`super::flow_prediction`] with the level b taken off the tilt predicts
//! F̂_k = F_{k−1} (1 − d Δ) + (f g / Z) (∫ tan θ dt − b Δ). What it misses is the level's
//! error: F_k − F̂_k = −(f g / Z)(b_true − b) Δ. So b follows it with a time constant τ:
//! b ← b − (F_k − F̂_k) / ((f g / Z) τ). The measurements' noise telescopes in the sum (each
//! F_k enters once with each sign), so b's own noise is that of one flow over (f g / Z) τ.
//! The learnt level is bounded (`max_level_rad`) and forgotten on the floor.

use protocol::SimTime;
use protocol::airframe::Airframe;
use serde::{Deserialize, Serialize};

use super::flow_prediction::TiltIntegral;
use crate::error::{ConfigError, positive};

const SECTION: &str = "level_observer";

/// The `[level_observer]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LevelObserverConfig {
    /// Whether the prediction learns the level; off by default: over the 60 evaluation
    /// worlds it took the hover's lateral flow in `corridors-1029` from 0.77 to 0.44 px/s
    /// and the hover drift after take-off down in 37 of 44 worlds (median 0.304 to 0.297
    /// m), but changed no outcome for the better (the level there ramps at 0.1 mrad/s,
    /// which the flow loop's PI follows with a steady error; see the README).
    pub enabled: bool,
    /// τ, s: long against a manoeuvre's transients, short against the level's wander.
    pub time_constant_s: f64,
    /// The largest level learnt, per axis, rad.
    pub max_level_rad: f64,
    /// Two measurements farther apart than this are not compared (a gap in the flow), s.
    pub max_interval_s: f64,
}

impl Default for LevelObserverConfig {
    fn default() -> Self {
        Self {
            enabled: false,
            time_constant_s: 10.0,
            max_level_rad: 0.05,
            max_interval_s: 0.2,
        }
    }
}

impl LevelObserverConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "time_constant_s", self.time_constant_s)?;
        positive(SECTION, "max_level_rad", self.max_level_rad)?;
        positive(SECTION, "max_interval_s", self.max_interval_s)
    }
}

/// The observer's state.
#[derive(Debug, Clone, Default)]
pub struct LevelObserver {
    config: LevelObserverConfig,
    /// b in the tilt integral's (tan θ, −tan φ).
    level: [f64; 2],
    /// The last measured flow and its capture.
    last: Option<(SimTime, (f64, f64))>,
    /// The drag per unit mass along body X and Y, 1/s.
    drag_per_s: [f64; 2],
}

impl LevelObserver {
    /// Level as the estimator has it; the model's drag per unit mass `drag_per_s`
    /// ([`super::flow_prediction::drag_per_s`]).
    pub fn new(config: LevelObserverConfig, drag_per_s: [f64; 2]) -> Self {
        Self {
            config,
            drag_per_s,
            ..Self::default()
        }
    }

    /// The learnt level, (tan θ, −tan φ); zero when disabled.
    pub fn level(&self) -> [f64; 2] {
        self.level
    }

    /// On the floor: forget what was learnt.
    pub fn reset(&mut self) {
        self.level = [0.0; 2];
        self.last = None;
    }

    /// A measured flow `flow_px_s` of `cam_d` captured at `capture`, at height `depth_m`,
    /// focal length `focal_px`, with the attitude's history `tilt`: compares it with the
    /// previous one carried over by the model.
    pub fn on_flow(
        &mut self,
        capture: SimTime,
        flow_px_s: (f64, f64),
        tilt: &TiltIntegral,
        focal_px: f64,
        depth_m: f64,
    ) {
        if !(self.config.enabled && flow_px_s.0.is_finite() && flow_px_s.1.is_finite()) {
            return;
        }
        let previous = self.last.replace((capture, flow_px_s));
        let Some((from, before)) = previous.filter(|(from, _)| *from < capture) else {
            return;
        };
        let gain = focal_px * Airframe::GRAVITY_M_S2 / depth_m;
        let Some((ix, iy, span_s)) = tilt.between(from, capture) else {
            return;
        };
        if !(gain.is_finite() && gain > 0.0 && span_s <= self.config.max_interval_s) {
            return;
        }
        let c = self.config;
        let integral = [ix, iy];
        let pairs = [(before.0, flow_px_s.0), (before.1, flow_px_s.1)];
        for (axis, (then, now)) in pairs.into_iter().enumerate() {
            let predicted = then * (1.0 - self.drag_per_s[axis] * span_s)
                + gain * (integral[axis] - self.level[axis] * span_s);
            let missed = now - predicted;
            let bound = c.max_level_rad.tan();
            self.level[axis] =
                (self.level[axis] - missed / (gain * c.time_constant_s)).clamp(-bound, bound);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_ms(ms: u64) -> SimTime {
        SimTime::from_micros(ms * 1000)
    }

    const FOCAL_PX: f64 = 160.0;
    const DRAG_PER_S: [f64; 2] = [0.25; 2];

    /// Flies `seconds` from `t_ms` holding the estimated tilt `pitch_rad`, `roll_rad` while
    /// the true level is `true_level` (the integral's units): the flow follows the true
    /// model, measured every 33 ms, each fed to the observer.
    fn fly(
        o: &mut LevelObserver,
        tilt: &mut TiltIntegral,
        flow: &mut (f64, f64),
        t_ms: &mut u64,
        seconds: f64,
        (pitch_rad, roll_rad): (f64, f64),
        true_level: [f64; 2],
    ) {
        let gain = FOCAL_PX * Airframe::GRAVITY_M_S2 / 1.0;
        let end = *t_ms + (seconds * 1000.0) as u64;
        while *t_ms < end {
            *t_ms += 1;
            tilt.push(at_ms(*t_ms), roll_rad, pitch_rad);
            let dt = 1e-3;
            flow.0 += (gain * (pitch_rad.tan() - true_level[0]) - DRAG_PER_S[0] * flow.0) * dt;
            flow.1 += (gain * (-roll_rad.tan() - true_level[1]) - DRAG_PER_S[1] * flow.1) * dt;
            if t_ms.is_multiple_of(33) {
                o.on_flow(at_ms(*t_ms), *flow, tilt, FOCAL_PX, 1.0);
            }
        }
    }

    fn on() -> LevelObserverConfig {
        LevelObserverConfig {
            enabled: true,
            ..LevelObserverConfig::default()
        }
    }

    #[test]
    fn it_learns_the_tilt_the_vehicle_holds_still_at() {
        let mut o = LevelObserver::new(on(), DRAG_PER_S);
        let mut tilt = TiltIntegral::new(1.0);
        let (mut flow, mut t_ms) = ((0.0, 0.0), 0);
        // The estimator reads level where the vehicle is tilted 3 mrad nose down and 2 mrad
        // right: holding its level drifts; held still at 3 mrad (the loop's integral), the
        // observer learns it within a few τ, through a cruise and a stop.
        let true_level = [0.003f64.tan(), -(0.002f64.tan())];
        let legs = [
            (5.0, (-0.02, 0.0)),
            (5.0, (0.03, 0.0)),
            (40.0, (0.003, 0.002)),
        ];
        for (seconds, attitude) in legs {
            fly(
                &mut o, &mut tilt, &mut flow, &mut t_ms, seconds, attitude, true_level,
            );
        }
        let level = o.level();
        assert!((level[0] - true_level[0]).abs() < 2e-4, "{level:?}");
        assert!((level[1] - true_level[1]).abs() < 2e-4, "{level:?}");
        // On the floor it is forgotten.
        o.reset();
        assert_eq!(o.level(), [0.0; 2]);
    }

    #[test]
    fn gaps_and_disabled_learn_nothing() {
        let mut tilt = TiltIntegral::new(1.0);
        for k in 0..=500 {
            tilt.push(at_ms(k), 0.0, 0.01);
        }
        // A gap wider than max_interval_s.
        let mut o = LevelObserver::new(on(), DRAG_PER_S);
        o.on_flow(at_ms(100), (0.0, 0.0), &tilt, FOCAL_PX, 1.0);
        o.on_flow(at_ms(400), (0.0, 0.0), &tilt, FOCAL_PX, 1.0);
        assert_eq!(o.level(), [0.0; 2]);
        // Consecutive: learnt.
        o.on_flow(at_ms(433), (0.0, 0.0), &tilt, FOCAL_PX, 1.0);
        assert!(o.level()[0] > 0.0);
        let mut off = LevelObserver::new(LevelObserverConfig::default(), DRAG_PER_S);
        off.on_flow(at_ms(100), (0.0, 0.0), &tilt, FOCAL_PX, 1.0);
        off.on_flow(at_ms(133), (0.0, 0.0), &tilt, FOCAL_PX, 1.0);
        assert_eq!(off.level(), [0.0; 2]);
    }
}
