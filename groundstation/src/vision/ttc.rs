//! The forward camera's focus of expansion, inverse time-to-contact η and obstacle alarm
//! S_o: eq. 16–20.
//!
//! Model (eq. 16–18). Derotated, the flow at mesh point p_i is OF_i = η (p_i − p_foe): it
//! radiates from the focus of expansion p_foe at the rate η = V̄_OFx, the inverse
//! time-to-contact (eq. 7 for this camera, V_x / depth).
//!
//! Focus (eq. 17), by least squares. Each flow vector puts the focus on the line through
//! p_i along OF_i: OF_i × (p_foe − p_i) = 0, linear in p_foe. The normal equations
//! (Σ m_i m_iᵀ) p_foe = Σ m_i (m_i · p_i), with m_i = OF_i rotated by a quarter turn,
//! weight each point by |OF_i|² and do not involve η. When the flows are all parallel
//! (det ≤ 10⁻⁹ of its largest value: a pure sideways translation, the focus at infinity)
//! there is no focus and η = 0.
//!
//! η (eq. 19) and the choice of K_η. The mean of eq. 18 over the mesh is η (p̄ − p_foe),
//! p̄ = (K_y^y, K_z^z) of eq. 4 for this camera, so eq. 19 holds with K_η = |p̄ − p_foe|;
//! but that is 0/0 when the focus sits at the mesh's centroid, i.e. flying straight at a
//! wall with a centred mesh, the case that matters. We take instead the least-squares η
//! of eq. 18 given the focus:
//!
//!   η = mean((p_i − p_foe) · OF_i) / K_η²,
//!   K_η² = mean |p_i − p_foe|² = |p̄ − p_foe|² + mean |p_i − p̄|²,
//!
//! i.e. eq. 19 with the mean flow replaced by its projection on the points' offsets from
//! the focus, and K_η the RMS distance of the mesh points from the focus: the paper's
//! |p̄ − p_foe| plus the mesh's own spread, so never zero for a mesh of two or more
//! points. For a fronto-parallel wall at depth D it gives exactly η = V_x / D; it is
//! signed (negative when moving away) and zero-mean noise does not bias it.
//!
//! Alarm S_o (eq. 20: "∃T, η(T) > ε_obs"). Raised once η has exceeded ε_obs on
//! `confirm_samples` consecutive samples, none more than `max_gap_s` after the previous
//! one (a single noisy frame does not stop the vehicle); then latched, as the ∃ of
//! eq. 20 reads, until [`ObstacleAlarm::reset`].

use nalgebra::{Matrix2, Vector2};
use serde::{Deserialize, Serialize};

use super::{ConfigError, FlowSample, InputError, SampleError, at_least, check_samples, positive};

const SECTION: &str = "vision.obstacle";

/// det(A) / (tr(A)/2)² below this: the flows are parallel, the focus is at infinity.
const MIN_FOE_CONDITIONING: f64 = 1e-9;

/// Where the flow radiates from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FocusOfExpansion {
    /// p_foe, px from the principal point.
    pub position_px: Vector2<f64>,
    /// K_η = √(mean |p_i − p_foe|²), px.
    pub k_eta_px: f64,
    /// √(mean |OF_i − η (p_i − p_foe)|²), px/s.
    pub residual_rms_px_s: f64,
}

/// Eq. 16–19 on one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TtcEstimate {
    /// η, the inverse time-to-contact, 1/s: positive when closing in.
    pub eta_per_s: f64,
    /// The focus, or `None` when the flows are parallel (then η = 0).
    pub focus: Option<FocusOfExpansion>,
}

/// η and the focus of expansion from the derotated flows on the mesh (at least 2 points).
pub fn estimate_ttc(samples: &[FlowSample]) -> Result<TtcEstimate, InputError> {
    check_samples(samples, 2)?;
    let perp = |v: Vector2<f64>| Vector2::new(-v.y, v.x);
    let (a, b) = samples.iter().fold(
        (Matrix2::zeros(), Vector2::zeros()),
        |(a, b): (Matrix2<f64>, Vector2<f64>), s| {
            let m = perp(s.flow_px_s);
            (a + m * m.transpose(), b + m * m.dot(&s.position_px))
        },
    );
    let half_trace = a.trace() / 2.0;
    let foe = match a.try_inverse() {
        Some(inverse) if a.determinant() > MIN_FOE_CONDITIONING * half_trace * half_trace => {
            inverse * b
        }
        _ => {
            return Ok(TtcEstimate {
                eta_per_s: 0.0,
                focus: None,
            });
        }
    };
    let n = samples.len() as f64;
    let k_eta2 = samples
        .iter()
        .map(|s| (s.position_px - foe).norm_squared())
        .sum::<f64>()
        / n;
    if k_eta2 <= 1e-12 * foe.norm_squared().max(1.0) {
        return Err(InputError::CoincidentPoints);
    }
    let eta = samples
        .iter()
        .map(|s| (s.position_px - foe).dot(&s.flow_px_s))
        .sum::<f64>()
        / n
        / k_eta2;
    let residual2 = samples
        .iter()
        .map(|s| (s.flow_px_s - eta * (s.position_px - foe)).norm_squared())
        .sum::<f64>()
        / n;
    Ok(TtcEstimate {
        eta_per_s: eta,
        focus: Some(FocusOfExpansion {
            position_px: foe,
            k_eta_px: k_eta2.sqrt(),
            residual_rms_px_s: residual2.sqrt(),
        }),
    })
}

/// The `[vision.obstacle]` section: S_o of eq. 20.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObstacleAlarmConfig {
    /// ε_obs: the η above which an obstacle is too close, 1/s.
    pub eta_threshold_per_s: f64,
    /// Consecutive samples above ε_obs that raise S_o.
    pub confirm_samples: usize,
    /// A longer gap between samples restarts the count, s.
    pub max_gap_s: f64,
}

impl Default for ObstacleAlarmConfig {
    fn default() -> Self {
        Self {
            eta_threshold_per_s: 0.5,
            confirm_samples: 3,
            max_gap_s: 0.2,
        }
    }
}

impl ObstacleAlarmConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        positive(SECTION, "eta_threshold_per_s", self.eta_threshold_per_s)?;
        at_least(SECTION, "confirm_samples", self.confirm_samples, 1)?;
        positive(SECTION, "max_gap_s", self.max_gap_s)
    }
}

/// S_o of eq. 20, fed one η at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct ObstacleAlarm {
    config: ObstacleAlarmConfig,
    last_t_s: Option<f64>,
    above: usize,
    raised: bool,
}

impl ObstacleAlarm {
    /// A lowered alarm.
    pub fn new(config: ObstacleAlarmConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            last_t_s: None,
            above: 0,
            raised: false,
        })
    }

    /// Takes η at `t_s`; gives whether S_o is raised. A rejected sample changes nothing.
    pub fn update(&mut self, t_s: f64, eta_per_s: f64) -> Result<bool, SampleError> {
        if !t_s.is_finite() || !eta_per_s.is_finite() {
            return Err(SampleError::NonFinite);
        }
        if let Some(previous_s) = self.last_t_s {
            if t_s <= previous_s {
                return Err(SampleError::TimeNotIncreasing { t_s, previous_s });
            }
            if t_s - previous_s > self.config.max_gap_s {
                self.above = 0;
            }
        }
        self.last_t_s = Some(t_s);
        self.above = if eta_per_s > self.config.eta_threshold_per_s {
            self.above + 1
        } else {
            0
        };
        self.raised |= self.above >= self.config.confirm_samples;
        Ok(self.raised)
    }

    /// Whether S_o is raised.
    pub fn is_raised(&self) -> bool {
        self.raised
    }

    /// Lowers the alarm and forgets the samples (a new frontal displacement).
    pub fn reset(&mut self) {
        self.last_t_s = None;
        self.above = 0;
        self.raised = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::{Noise, grid};

    const F: f64 = 200.0;

    /// Eq. 2 for a fronto-parallel wall at `depth_m`: the camera moves at `v_m_s` (x, y in
    /// the image plane, z along the optical axis).
    fn wall(v_m_s: [f64; 3], depth_m: f64, noise_px_s: f64, seed: u64) -> Vec<FlowSample> {
        let mut noise = Noise::new(seed);
        let [vx, vy, vz] = v_m_s;
        grid(9, 7, 20.0, [0.0, 0.0])
            .into_iter()
            .map(|[x, y]| {
                let flow = [
                    (-F * vx + x * vz) / depth_m + noise.gauss(noise_px_s),
                    (-F * vy + y * vz) / depth_m + noise.gauss(noise_px_s),
                ];
                FlowSample::new([x, y], flow)
            })
            .collect()
    }

    #[test]
    fn a_wall_gives_its_focus_and_time_to_contact() {
        // 2 m/s at a wall 4 m away: TTC 2 s. The focus is f (V_x, V_y) / V_z = (30, −20) px.
        let e = estimate_ttc(&wall([0.3, -0.2, 2.0], 4.0, 0.2, 1)).unwrap();
        let focus = e.focus.unwrap();
        assert!(
            (focus.position_px - Vector2::new(30.0, -20.0)).norm() < 1.0,
            "{e:?}"
        );
        assert!((e.eta_per_s / 0.5 - 1.0).abs() < 0.01, "{e:?}");
        assert!(focus.residual_rms_px_s < 0.5, "{e:?}");
    }

    #[test]
    fn k_eta_makes_eta_exact_for_a_wall_even_with_a_centred_focus() {
        let e = estimate_ttc(&wall([0.0, 0.0, 1.5], 3.0, 0.0, 2)).unwrap();
        let focus = e.focus.unwrap();
        assert!(focus.position_px.norm() < 1e-9, "{e:?}");
        assert!((e.eta_per_s - 0.5).abs() < 1e-12, "{e:?}");
        // The mesh centred on the focus: K_η is the mesh's own RMS radius.
        let points = grid(9, 7, 20.0, [0.0, 0.0]);
        let rms = (points.iter().map(|[x, y]| x * x + y * y).sum::<f64>() / 63.0).sqrt();
        assert!((focus.k_eta_px - rms).abs() < 1e-9);
        // And off-centre, K_η² = |p̄ − p_foe|² + the mesh's spread.
        let e = estimate_ttc(&wall([0.5, 0.25, 1.0], 2.0, 0.0, 3)).unwrap();
        let focus = e.focus.unwrap();
        let offset2 = focus.position_px.norm_squared();
        assert!((focus.k_eta_px.powi(2) - (offset2 + rms * rms)).abs() < 1e-6);
        assert!((e.eta_per_s - 0.5).abs() < 1e-12, "{e:?}");
    }

    #[test]
    fn moving_away_is_negative_and_sideways_is_zero() {
        let e = estimate_ttc(&wall([0.0, 0.0, -1.0], 2.0, 0.0, 4)).unwrap();
        assert!((e.eta_per_s + 0.5).abs() < 1e-12, "{e:?}");
        let e = estimate_ttc(&wall([1.0, 0.0, 0.0], 2.0, 0.0, 5)).unwrap();
        assert_eq!(
            e,
            TtcEstimate {
                eta_per_s: 0.0,
                focus: None
            }
        );
        let still = vec![FlowSample::new([1.0, 1.0], [0.0, 0.0]); 4];
        assert_eq!(estimate_ttc(&still).unwrap().focus, None);
    }

    #[test]
    fn bad_meshes_are_errors() {
        assert_eq!(
            estimate_ttc(&[FlowSample::new([0.0, 0.0], [1.0, 1.0])]),
            Err(InputError::TooFewPoints { got: 1, needed: 2 })
        );
        let mut nan = wall([0.0, 0.0, 1.0], 2.0, 0.0, 6);
        nan[0].flow_px_s.y = f64::NAN;
        assert_eq!(estimate_ttc(&nan), Err(InputError::NonFinite));
    }

    #[test]
    fn s_o_waits_for_the_confirmation_count_then_latches() {
        let config = ObstacleAlarmConfig::default();
        let mut alarm = ObstacleAlarm::new(config).unwrap();
        let dt = 1.0 / 30.0;
        let high = config.eta_threshold_per_s * 1.2;
        let mut t = 0.0;
        let mut feed = |alarm: &mut ObstacleAlarm, eta: f64| {
            t += dt;
            alarm.update(t, eta).unwrap()
        };
        // Above, above, a dip: the count restarts.
        assert!(!feed(&mut alarm, high));
        assert!(!feed(&mut alarm, high));
        assert!(!feed(&mut alarm, config.eta_threshold_per_s));
        for _ in 1..config.confirm_samples {
            assert!(!feed(&mut alarm, high));
        }
        assert!(feed(&mut alarm, high));
        assert!(feed(&mut alarm, 0.0), "S_o latches");
        alarm.reset();
        assert!(!alarm.is_raised());
        assert!(!feed(&mut alarm, high));
    }

    #[test]
    fn s_o_restarts_its_count_after_a_gap_and_rejects_bad_samples() {
        let config = ObstacleAlarmConfig::default();
        let mut alarm = ObstacleAlarm::new(config).unwrap();
        let high = config.eta_threshold_per_s * 2.0;
        assert!(!alarm.update(0.0, high).unwrap());
        assert!(!alarm.update(0.03, high).unwrap());
        assert!(!alarm.update(0.03 + config.max_gap_s * 1.5, high).unwrap());
        assert_eq!(
            alarm.update(0.3, high),
            Err(SampleError::TimeNotIncreasing {
                t_s: 0.3,
                previous_s: 0.03 + config.max_gap_s * 1.5
            })
        );
        assert_eq!(alarm.update(1.0, f64::NAN), Err(SampleError::NonFinite));
        assert!(!alarm.update(0.36, high).unwrap());
        assert!(alarm.update(0.39, high).unwrap());
    }
}
