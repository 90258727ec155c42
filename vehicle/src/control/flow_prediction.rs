//! The downward flow carried over the link's delay, so that the speed loop of eq. 40 acts
//! on the flow of now rather than that of the frame's capture (a Smith-predictor-like
//! correction; the paper's base station had the same delay and does not treat it).
//!
//! Model. The attitude and the air's linear drag set the acceleration (eq. 27–28 linearised
//! about hover): V̇_x = −g tan θ − d_x V_x, V̇_y = g tan φ − d_y V_y, d = drag / mass, so the
//! flows −f V/Z of `cam_d` change as
//!
//!   d V̄_OFx/dt = (f g / Z) tan θ − d_x V̄_OFx,   d V̄_OFy/dt = −(f g / Z) tan φ − d_y V̄_OFy,
//!
//! and the flow at `now` is the measured one plus (f g / Z) times the integral of
//! (tan θ, −tan φ) from the capture to now, less the drag's d·V̄·Δ over that delay Δ (first
//! order: without it, the tilt that holds a cruise against the drag would read as an
//! acceleration and bias the loop). The vehicle knows θ, φ (its estimator), Z (its range
//! sensor) and its drag (the airframe); f comes with the guidance. The integral is kept as a
//! running sum at every control step, over the last `horizon_s`.

use std::collections::VecDeque;

use protocol::SimTime;
use protocol::airframe::Airframe;

/// The running integral of (tan θ, −tan φ) at the control steps.
#[derive(Debug, Clone, Default)]
pub struct TiltIntegral {
    /// (t, ∫tan θ dt, ∫−tan φ dt) from the first step kept, s.
    steps: VecDeque<(SimTime, f64, f64)>,
    horizon_us: u64,
}

impl TiltIntegral {
    /// An integral that keeps `horizon_s` of history.
    pub fn new(horizon_s: f64) -> Self {
        Self {
            steps: VecDeque::new(),
            horizon_us: (horizon_s.max(0.0) * 1e6) as u64,
        }
    }

    /// Adds the step at `t` with the attitude held since the previous one.
    pub fn push(&mut self, t: SimTime, roll_rad: f64, pitch_rad: f64) {
        let (ix, iy) = match self.steps.back() {
            Some(&(last, ix, iy)) if t > last => {
                let dt = (t.as_micros() - last.as_micros()) as f64 * 1e-6;
                (ix + pitch_rad.tan() * dt, iy - roll_rad.tan() * dt)
            }
            Some(_) => return,
            None => (0.0, 0.0),
        };
        if !(ix.is_finite() && iy.is_finite()) {
            return;
        }
        self.steps.push_back((t, ix, iy));
        while self
            .steps
            .front()
            .is_some_and(|(first, ..)| t.as_micros() - first.as_micros() > self.horizon_us)
        {
            self.steps.pop_front();
        }
    }

    /// ∫(tan θ, −tan φ) dt from `since` to the last step, s, and that span, s; `None` when
    /// `since` is older than the history kept.
    pub fn since(&self, since: SimTime) -> Option<(f64, f64, f64)> {
        let &(now, ..) = self.steps.back()?;
        self.between(since, now)
    }

    /// ∫(tan θ, −tan φ) dt from `from` to `to`, s, and that span, s; `None` when `from` is
    /// older than the history kept or after `to`.
    pub fn between(&self, from: SimTime, to: SimTime) -> Option<(f64, f64, f64)> {
        let first = self.steps.front()?.0;
        if from < first || to < from {
            return None;
        }
        // The last step at or before each (the attitude is held between steps).
        let at = |t: SimTime| {
            let k = self.steps.partition_point(|(s, ..)| *s <= t);
            self.steps
                .get(k.saturating_sub(1))
                .map(|&(_, ix, iy)| (ix, iy))
        };
        let ((ix_from, iy_from), (ix_to, iy_to)) = (at(from)?, at(to)?);
        let span_s = to.as_micros().saturating_sub(from.as_micros()) as f64 * 1e-6;
        Some((ix_to - ix_from, iy_to - iy_from, span_s))
    }
}

/// The drag per unit mass along body X and Y, 1/s.
pub fn drag_per_s(airframe: &Airframe) -> [f64; 2] {
    [
        airframe.linear_drag_n_s_m[0] / airframe.mass_kg,
        airframe.linear_drag_n_s_m[1] / airframe.mass_kg,
    ]
}

/// The flows `measured_px_s` of the frame captured at `capture`, carried to the last step of
/// `tilt` at height `depth_m` with focal length `focal_px` and drag `drag_per_s`, the tilt
/// taken less `level` (the [`super::level_observer`]'s, in the integral's (tan θ, −tan φ));
/// unchanged when the history does not reach back to the capture or the depth is not
/// positive.
pub fn predicted_flow_px_s(
    measured_px_s: (f64, f64),
    capture: SimTime,
    tilt: &TiltIntegral,
    focal_px: f64,
    depth_m: f64,
    drag_per_s: [f64; 2],
    level: [f64; 2],
) -> (f64, f64) {
    let gain = focal_px * Airframe::GRAVITY_M_S2 / depth_m;
    match tilt.since(capture) {
        Some((ix, iy, span_s)) if gain.is_finite() && depth_m > 0.0 => (
            measured_px_s.0 * (1.0 - drag_per_s[0] * span_s) + gain * (ix - level[0] * span_s),
            measured_px_s.1 * (1.0 - drag_per_s[1] * span_s) + gain * (iy - level[1] * span_s),
        ),
        _ => measured_px_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_ms(ms: u64) -> SimTime {
        SimTime::from_micros(ms * 1000)
    }

    #[test]
    fn a_held_pitch_changes_the_forward_flow_at_f_g_over_z() {
        let mut tilt = TiltIntegral::new(1.0);
        // Nose up 0.1 rad for 200 ms at 500 Hz.
        for k in 0..=100 {
            tilt.push(at_ms(2 * k), 0.0, 0.1);
        }
        let (x, y) = predicted_flow_px_s(
            (-40.0, 5.0),
            at_ms(50),
            &tilt,
            160.0,
            1.0,
            [0.0; 2],
            [0.0; 2],
        );
        let expected = -40.0 + 160.0 * Airframe::GRAVITY_M_S2 * 0.1f64.tan() * 0.15;
        assert!((x - expected).abs() < 1e-9, "{x} vs {expected}");
        assert_eq!(y, 5.0);
    }

    #[test]
    fn a_cruise_held_against_the_drag_predicts_no_change() {
        // The tilt that balances the drag at −40 px/s (1 m, f = 160 px, d = 0.3/s):
        // (f g / Z) tan θ = d × flow.
        let drag = [0.3, 0.3];
        let pitch = (drag[0] * -40.0 / (160.0 * Airframe::GRAVITY_M_S2)).atan();
        let mut tilt = TiltIntegral::new(1.0);
        for k in 0..=100 {
            tilt.push(at_ms(2 * k), 0.0, pitch);
        }
        let (x, _) =
            predicted_flow_px_s((-40.0, 0.0), at_ms(50), &tilt, 160.0, 1.0, drag, [0.0; 2]);
        assert!((x + 40.0).abs() < 1e-9, "{x}");
    }

    #[test]
    fn a_held_roll_changes_the_lateral_flow_the_other_way() {
        let mut tilt = TiltIntegral::new(1.0);
        for k in 0..=50 {
            tilt.push(at_ms(2 * k), 0.05, 0.0);
        }
        let (x, y) =
            predicted_flow_px_s((0.0, 0.0), at_ms(0), &tilt, 160.0, 2.0, [0.3; 2], [0.0; 2]);
        let expected = -80.0 * Airframe::GRAVITY_M_S2 * 0.05f64.tan() * 0.1;
        assert!(x.abs() < 1e-12 && (y - expected).abs() < 1e-9, "{y}");
    }

    #[test]
    fn without_history_back_to_the_capture_nothing_is_predicted() {
        let mut tilt = TiltIntegral::new(0.1);
        for k in 0..=100 {
            tilt.push(at_ms(2 * k), 0.1, 0.1);
        }
        // Kept: the last 100 ms.
        assert!(tilt.since(at_ms(50)).is_none());
        assert!(tilt.since(at_ms(150)).is_some());
        assert_eq!(
            predicted_flow_px_s((1.0, 2.0), at_ms(50), &tilt, 160.0, 1.0, [0.3; 2], [0.0; 2]),
            (1.0, 2.0)
        );
        assert_eq!(
            predicted_flow_px_s(
                (1.0, 2.0),
                at_ms(150),
                &tilt,
                160.0,
                0.0,
                [0.3; 2],
                [0.0; 2]
            ),
            (1.0, 2.0)
        );
        assert_eq!(TiltIntegral::new(1.0).since(at_ms(0)), None);
        assert_eq!(tilt.between(at_ms(180), at_ms(150)), None);
    }

    #[test]
    fn a_level_taken_off_the_tilt_predicts_no_change_where_it_is_the_tilt_held() {
        // Held 0.01 rad nose down where that is the vehicle's level (the estimator's).
        let mut tilt = TiltIntegral::new(1.0);
        for k in 0..=100 {
            tilt.push(at_ms(2 * k), 0.0, 0.01);
        }
        let level = [0.01f64.tan(), 0.0];
        let (x, y) = predicted_flow_px_s((0.0, 0.0), at_ms(50), &tilt, 160.0, 1.0, [0.3; 2], level);
        assert!(x.abs() < 1e-9 && y == 0.0, "{x} {y}");
        // Between two steps: 0.01 rad for 60 ms.
        let (ix, iy, span) = tilt.between(at_ms(100), at_ms(160)).unwrap();
        assert!(
            (ix - 0.01f64.tan() * 0.06).abs() < 1e-12 && iy == 0.0 && (span - 0.06).abs() < 1e-12
        );
    }
}
