//! The forward camera's flow as S1–S4 take it: at the avoidance's average speed. Eq.
//! 21–26 compare the flow V̄_OF of the surface ahead with its moving average and read a
//! rise as a nearer surface (S2, S4). But V̄_OF = f V / Z grows with the speed V as much as
//! with the nearness 1 / Z, and the vehicle's speed in a slide or a climb is not constant:
//! through 100 ms of link delay, with a plant that is not the model, the slide's speed
//! swung by a quarter about its reference every 2.5 s, the flow with it, and the swing
//! read as a rise: a false S2 beside a box narrower than the way (`lateral`, seed 3).
//!
//! So the flow is taken at the average speed, V̄_OF · v̄ / |v|, with v the vehicle's own
//! speed along the axis (the slide's from `cam_d`'s flow and the height, eq. 5–6; the
//! climb's from the vehicle's altitude estimate) and v̄ its exponential average over
//! [`AVERAGE_TIME_CONSTANT_S`], from the manoeuvre's start (reset with the alarms): long
//! against the swing, so that v̄ hardly moves with it. A nearer surface still raises the
//! flow, a faster vehicle no longer does. The factor is held within [1/2, 2], and the flow
//! is taken as it is while the speed is unknown or below [`MIN_SPEED_M_S`].

/// Below this speed the factor is not used, m/s: the avoidances move at 0.15 m/s or more.
pub const MIN_SPEED_M_S: f64 = 0.03;

/// The average's time constant, s: twice the 2.5 s swing of the slide seen through the
/// link's delay.
pub const AVERAGE_TIME_CONSTANT_S: f64 = 5.0;

/// The bounds of the factor v̄ / |v|.
const FACTOR_BOUNDS: [f64; 2] = [0.5, 2.0];

/// One axis' average speed.
#[derive(Debug, Clone, Default)]
pub struct SpeedCompensation {
    /// v̄ and the time it was last updated, s.
    average: Option<(f64, f64)>,
}

impl SpeedCompensation {
    /// `flow_px_s` at `t_s` at the average speed, given the speed then `speed_m_s`.
    pub fn compensate(&mut self, t_s: f64, flow_px_s: f64, speed_m_s: Option<f64>) -> f64 {
        let Some(speed) = speed_m_s
            .map(f64::abs)
            .filter(|v| v.is_finite() && *v >= MIN_SPEED_M_S && t_s.is_finite())
        else {
            return flow_px_s;
        };
        let average = match self.average {
            Some((average, last_t)) => {
                let dt = (t_s - last_t).max(0.0);
                let alpha = 1.0 - (-dt / AVERAGE_TIME_CONSTANT_S).exp();
                average + alpha * (speed - average)
            }
            None => speed,
        };
        self.average = Some((average, t_s));
        let [low, high] = FACTOR_BOUNDS;
        flow_px_s * (average / speed).clamp(low, high)
    }

    /// Forgets the average (a new manoeuvre).
    pub fn reset(&mut self) {
        self.average = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::wma::{WeightedMovingAverage, WmaConfig};

    #[test]
    fn a_speed_swing_is_taken_out_and_a_nearer_surface_is_not() {
        // A wall 2 m away, f = 160 px: the flow is 80 V px/s; the speed swings ±25 % every
        // 2.6 s at 30 frames a second. What S1–S4 see is the deviation from the WMA.
        let deviation_range = |compensated: bool| {
            let mut c = SpeedCompensation::default();
            let mut wma = WeightedMovingAverage::new(WmaConfig::default()).unwrap();
            let mut deviations = Vec::new();
            for k in 0..360 {
                let t = k as f64 / 30.0;
                let v = 0.16 * (1.0 + 0.25 * (k as f64 * 0.08).sin());
                let flow = if compensated {
                    c.compensate(t, 80.0 * v, Some(v))
                } else {
                    80.0 * v
                };
                let reference = wma.push(flow).unwrap();
                deviations.push(flow - reference);
            }
            deviations[180..].iter().fold(0.0f64, |m, d| m.max(d.abs()))
        };
        let (raw, compensated) = (deviation_range(false), deviation_range(true));
        assert!(compensated < 0.3 * raw, "{compensated} vs {raw}");
        // The wall comes nearer at a steady speed: the flow rises as it is.
        let mut c = SpeedCompensation::default();
        for k in 0..30 {
            c.compensate(f64::from(k) / 30.0, 12.8, Some(0.16));
        }
        assert!((c.compensate(1.0, 25.6, Some(0.16)) - 25.6).abs() < 1e-9);
    }

    #[test]
    fn unknown_or_slow_speeds_leave_the_flow_as_it_is() {
        let mut c = SpeedCompensation::default();
        assert_eq!(c.compensate(0.0, 10.0, None), 10.0);
        assert_eq!(c.compensate(0.0, 10.0, Some(0.01)), 10.0);
        assert_eq!(c.compensate(0.0, 10.0, Some(f64::NAN)), 10.0);
        // A speed far from its average: the factor is bounded.
        for k in 0..300 {
            c.compensate(f64::from(k) / 30.0, 10.0, Some(1.0));
        }
        assert!((c.compensate(10.0, 10.0, Some(0.1)) - 20.0).abs() < 1e-9);
        c.reset();
        assert_eq!(c.compensate(11.0, 10.0, Some(0.1)), 10.0, "a fresh average");
    }
}
