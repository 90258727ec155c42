//! The avoidance alarms S1–S4 of eq. 23–26: whether the obstacle was crossed during a
//! sideways (S1, S2) or upward (S3, S4) avoidance, from the sign of d/dt(V̄_OF − WMA).
//!
//! One [`AvoidanceAlarm`] runs per axis, fed the deviation e = V̄_OF − WMA (eq. 21–22) of
//! the forward camera's lateral flow for S1/S2, of its vertical flow for S3/S4, one sample
//! at a time with its time, from the start of the avoidance at its steady speed (create it
//! or [`AvoidanceAlarm::reset`] it then: eq. 23's t > 0; the acceleration from a hover
//! would read as a rise).
//!
//! Signs (the paper gives none). e is taken along the flow's own direction,
//! [`deviation_px_s`]: positive when there is more flow than the reference, i.e. a nearer
//! surface at the same speed, whichever way the vehicle slides or climbs. V̄_OF is the flow
//! of the mesh's dominant surface ([`super::ttc`]), so what matters is what lies around
//! the optical axis, not at the mesh's rim.
//!
//! The derivative's sign, noise-robust (the paper does not say how). ė is the
//! least-squares slope b of e against t over the last `slope_window_samples` samples, with
//! the standard error s_b = σ / √Σ(t_i − t̄)², σ the noise of e estimated from the window's
//! successive differences, median |e_i − e_{i−1}| / (√2 × 0.6745): unlike the residuals
//! about the line, it is not inflated by a step, and the flow steps when the dominant
//! surface changes at an edge. The trend is Rising when b > k s_b + b_min, Falling when
//! b < −(k s_b + b_min), Flat in the dead band between (and until the window is full);
//! k = `dead_band_sigmas`, b_min = `min_slope_px_s2`. A trend is confirmed once it has held
//! on `persistence_samples` consecutive samples.
//!
//! How large (the paper does not say either). The flow of a surface wanders slowly with its
//! texture as the vehicle slides, more than the successive differences show: on a plain
//! wall a fall of 1 px/s over half a second passes the slope test. So a deviation counts
//! only when it is large against the reference itself: the gate g = max(`min_deviation_px_s`,
//! `min_deviation_ratio` × |WMA|). A rise counts once e has reached g during it; a fall
//! decides S1/S3 once e has reached −g_c during it, with the deeper gate
//! g_c = max(`min_deviation_px_s`, `min_fall_ratio` × |WMA|): past the obstacle's edge the
//! far background's flow is a fraction of the obstacle's (e/|WMA| reached −0.8 to −0.97
//! at every crossing of the scenarios, seeds 1-6), where the flow of a nearer or farther
//! part of the same obstacle taking the middle of the view is not (−0.2 to −0.45: a recess's
//! back beside its edge, a soffit's underside seen edge-on). The fall of S2/S4, from the
//! top of a rise, needs no gate.
//! (The extremes of the run, not its last sample: at an edge the dominant surface may
//! flicker between the two for a few frames while the trend is being confirmed.) The same
//! flicker widens the dead band and breaks the runs of the slope test, so a step up counts
//! as a rise at once (e ≥ g, up by more than g from the sample before: a nearer surface has
//! taken the middle of the view), and S2/S4 are also decided once e, after a rise, has come
//! back below g/2 on half the persistence's samples in a row, from within 2 T_e of the
//! rise's end. Likewise a step down (e ≤ −g, down by more than g from the sample before: a
//! farther surface has taken the middle of the view) decides the fall once e has stayed at
//! or below −g on half the persistence's samples in a row from it (S1/S3 once that run
//! has also reached −g_c): past a box's edge the
//! middle of the view may flicker between box and background for several frames, and the
//! WMA then catches up within a second, so that no run of the slope test is long enough.
//! No step counts until the window holds `persistence_samples` samples since the alarm's
//! reset: the reference (the WMA, reset with it) starts from the first sample, so the
//! first frames' jitter is all deviation. (Climbing 0.3 m from a side wall in a corridor
//! 4 m wide, a vertical flow of 6 px/s jittering by 3 px/s from frame to frame read as a
//! step up and back within 0.2 s of the reset: a false S4 over a wall 1.06 m tall.)
//!
//! The alarms, a latched outcome decided by the first confirmed fall:
//!
//! - S2/S4 (eq. 24, 26: ė > 0 before T − T_e, ė < 0 after T + T_e),
//!   [`AvoidanceSignal::Blocked`]: a confirmed rise whose last Rising sample is at most
//!   2 T_e before the first sample of the confirmed fall. The flow rose above its
//!   reference, a nearer surface came into the middle of the view, and e fell back, as the
//!   WMA caught up or the avoiding controller (eq. 42) stopped the vehicle: the obstacle
//!   goes on, wider (or taller) than the manoeuvre can clear.
//! - S1/S3 (eq. 23, 25: ė < 0 for all t > 0), [`AvoidanceSignal::Crossed`]: any other
//!   confirmed fall, i.e. the deviation fell with no rise turning into it: past the
//!   obstacle's edge the far background's smaller flow takes over the middle of the view.
//!   A rise followed by a plateau longer than 2 T_e does not count as S2's rise.
//!
//! Once decided, the outcome holds until `reset`; rises alone decide nothing. A vehicle
//! that stops in front of the same surface reads as S1: the alarms assume the lateral (or
//! vertical) speed is held until the deviation itself stops it.

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use super::{ConfigError, SampleError, at_least, median, positive};

const SECTION: &str = "vision.avoidance";

/// The median of |e_i − e_{i−1}| for white noise of unit σ: √2 × 0.6745.
const DIFFERENCE_MEDIAN: f64 = std::f64::consts::SQRT_2 * 0.674_489_75;

/// The `[vision.avoidance]` section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AvoidanceConfig {
    /// Samples in the slope's least-squares window (at least 3).
    pub slope_window_samples: usize,
    /// k: the dead band in standard errors of the slope.
    pub dead_band_sigmas: f64,
    /// b_min: the dead band's floor, (px/s)/s.
    pub min_slope_px_s2: f64,
    /// Consecutive samples a trend must hold to count.
    pub persistence_samples: usize,
    /// T_e of eq. 24 and 26: half the longest turn from rise to fall, s.
    pub transition_half_width_s: f64,
    /// The gate's share of |WMA|.
    pub min_deviation_ratio: f64,
    /// The gate's floor, px/s.
    pub min_deviation_px_s: f64,
    /// The share of |WMA| a fall must reach to decide S1/S3.
    pub min_fall_ratio: f64,
    /// Take the flow at the manoeuvre's average speed ([`super::speed_compensation`]).
    pub speed_compensated: bool,
}

impl Default for AvoidanceConfig {
    fn default() -> Self {
        Self {
            slope_window_samples: 15,
            dead_band_sigmas: 4.0,
            min_slope_px_s2: 2.0,
            persistence_samples: 8,
            transition_half_width_s: 0.5,
            min_deviation_ratio: 0.2,
            min_deviation_px_s: 1.5,
            min_fall_ratio: 0.6,
            speed_compensated: true,
        }
    }
}

impl AvoidanceConfig {
    /// Checks every value; the error names the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        at_least(
            SECTION,
            "slope_window_samples",
            self.slope_window_samples,
            3,
        )?;
        positive(SECTION, "dead_band_sigmas", self.dead_band_sigmas)?;
        positive(SECTION, "min_slope_px_s2", self.min_slope_px_s2)?;
        at_least(SECTION, "persistence_samples", self.persistence_samples, 1)?;
        positive(
            SECTION,
            "transition_half_width_s",
            self.transition_half_width_s,
        )?;
        positive(SECTION, "min_deviation_ratio", self.min_deviation_ratio)?;
        positive(SECTION, "min_deviation_px_s", self.min_deviation_px_s)?;
        positive(SECTION, "min_fall_ratio", self.min_fall_ratio)
    }
}

/// The deviation e of eq. 23–26 fed to an [`AvoidanceAlarm`]: V̄_OF − WMA, signed along the
/// flow's own direction (that of its WMA; positive for a zero WMA), so that e > 0 means
/// more flow than the reference (a nearer surface) whichever way the vehicle moves.
pub fn deviation_px_s(flow_px_s: f64, wma_px_s: f64) -> f64 {
    (flow_px_s - wma_px_s) * if wma_px_s < 0.0 { -1.0 } else { 1.0 }
}

/// The sign of d/dt(V̄_OF − WMA) over the slope window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trend {
    /// Significantly positive.
    Rising,
    /// Significantly negative.
    Falling,
    /// Within the dead band, or too few samples yet.
    Flat,
}

/// What the avoidance found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AvoidanceSignal {
    /// S1 (lateral) or S3 (vertical): the obstacle was crossed.
    Crossed,
    /// S2 (lateral) or S4 (vertical): it cannot be crossed on this axis.
    Blocked,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Run {
    trend: Trend,
    samples: usize,
    first_t_s: f64,
    /// The largest e of the run, and the smallest.
    highest_px_s: f64,
    lowest_px_s: f64,
}

/// S1/S2 (or S3/S4) for one axis, fed one deviation sample at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct AvoidanceAlarm {
    config: AvoidanceConfig,
    window: VecDeque<(f64, f64)>,
    run: Option<Run>,
    rise_end_t_s: Option<f64>,
    /// Since when, and on how many samples, e has been back below g/2 after a rise.
    back_down: Option<(f64, usize)>,
    /// Since when, on how many samples, and how low e has stayed at or below −g from a step
    /// down.
    stepped_below: Option<(f64, usize, f64)>,
    signal: Option<AvoidanceSignal>,
}

impl AvoidanceAlarm {
    /// An alarm at the start of an avoidance.
    pub fn new(config: AvoidanceConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        Ok(Self {
            config,
            window: VecDeque::with_capacity(config.slope_window_samples),
            run: None,
            rise_end_t_s: None,
            back_down: None,
            stepped_below: None,
            signal: None,
        })
    }

    /// Takes e = V̄_OF − WMA at `t_s`, with |WMA| (`reference_px_s`, for the gate); gives the
    /// outcome once decided. A rejected sample changes nothing.
    pub fn update(
        &mut self,
        t_s: f64,
        deviation_px_s: f64,
        reference_px_s: f64,
    ) -> Result<Option<AvoidanceSignal>, SampleError> {
        if !t_s.is_finite() || !deviation_px_s.is_finite() || !reference_px_s.is_finite() {
            return Err(SampleError::NonFinite);
        }
        if let Some(&(previous_s, _)) = self.window.back()
            && t_s <= previous_s
        {
            return Err(SampleError::TimeNotIncreasing { t_s, previous_s });
        }
        let previous_px_s = self.window.back().map(|&(_, e)| e);
        if self.window.len() == self.config.slope_window_samples {
            self.window.pop_front();
        }
        self.window.push_back((t_s, deviation_px_s));
        let trend = self.trend();
        let run = match self.run {
            Some(run) if run.trend == trend => Run {
                samples: run.samples + 1,
                highest_px_s: run.highest_px_s.max(deviation_px_s),
                lowest_px_s: run.lowest_px_s.min(deviation_px_s),
                ..run
            },
            _ => Run {
                trend,
                samples: 1,
                first_t_s: t_s,
                highest_px_s: deviation_px_s,
                lowest_px_s: deviation_px_s,
            },
        };
        self.run = Some(run);
        // The gates g (rises) and g_c (S1/S3's falls).
        let gate_at = |ratio: f64| {
            self.config
                .min_deviation_px_s
                .max(ratio * reference_px_s.abs())
        };
        let gate = gate_at(self.config.min_deviation_ratio);
        let crossing_gate = gate_at(self.config.min_fall_ratio);
        // A step is a change from one sample to the next beyond the gate; none before the
        // window holds `persistence_samples` samples (the reference has settled by then).
        let step_gate = if self.window.len() >= self.config.persistence_samples {
            gate
        } else {
            f64::INFINITY
        };
        let stepped_up = previous_px_s.is_some_and(|p| deviation_px_s - p >= step_gate);
        if self.signal.is_none() && stepped_up && deviation_px_s >= gate {
            self.rise_end_t_s = Some(t_s);
        }
        self.back_down = match (self.rise_end_t_s, self.back_down) {
            (Some(_), Some((since, n))) if deviation_px_s <= gate / 2.0 => Some((since, n + 1)),
            (Some(_), None) if deviation_px_s <= gate / 2.0 => Some((t_s, 1)),
            _ => None,
        };
        if let (None, Some((since_s, n))) = (self.signal, self.back_down)
            && 2 * n >= self.config.persistence_samples
            && self.rose_into(since_s)
        {
            self.signal = Some(AvoidanceSignal::Blocked);
        }
        let stepped_down = previous_px_s.is_some_and(|p| p - deviation_px_s >= step_gate);
        self.stepped_below = match self.stepped_below {
            _ if stepped_down && deviation_px_s <= -gate => Some((t_s, 1, deviation_px_s)),
            Some((since_s, n, lowest)) if deviation_px_s <= -gate => {
                Some((since_s, n + 1, lowest.min(deviation_px_s)))
            }
            _ => None,
        };
        if let (None, Some((since_s, n, lowest))) = (self.signal, self.stepped_below)
            && 2 * n >= self.config.persistence_samples
        {
            if self.rose_into(since_s) {
                self.signal = Some(AvoidanceSignal::Blocked);
            } else if lowest <= -crossing_gate {
                self.signal = Some(AvoidanceSignal::Crossed);
            }
        }
        if self.signal.is_none() && run.samples >= self.config.persistence_samples {
            match run.trend {
                Trend::Rising if run.highest_px_s >= gate => self.rise_end_t_s = Some(t_s),
                Trend::Falling => {
                    if self.rose_into(run.first_t_s) {
                        self.signal = Some(AvoidanceSignal::Blocked);
                    } else if run.lowest_px_s <= -crossing_gate {
                        self.signal = Some(AvoidanceSignal::Crossed);
                    }
                }
                Trend::Rising | Trend::Flat => {}
            }
        }
        Ok(self.signal)
    }

    /// Whether a rise ended at most 2 T_e before a fall that starts at `start_s`: the fall
    /// turns out of it (S2/S4).
    fn rose_into(&self, start_s: f64) -> bool {
        let turn_s = 2.0 * self.config.transition_half_width_s;
        self.rise_end_t_s
            .is_some_and(|end_s| start_s - end_s <= turn_s)
    }

    /// The outcome, once decided.
    pub fn signal(&self) -> Option<AvoidanceSignal> {
        self.signal
    }

    /// Forgets everything: a new avoidance starts.
    pub fn reset(&mut self) {
        self.window.clear();
        self.run = None;
        self.rise_end_t_s = None;
        self.back_down = None;
        self.stepped_below = None;
        self.signal = None;
    }

    /// The trend over the current window.
    pub fn trend(&self) -> Trend {
        let n = self.window.len();
        if n < self.config.slope_window_samples {
            return Trend::Flat;
        }
        let count = n as f64;
        let t0 = self.window[0].0;
        let (mean_t, mean_e) = self.window.iter().fold((0.0, 0.0), |(a, b), &(t, e)| {
            (a + (t - t0) / count, b + e / count)
        });
        let (sxx, sxe) = self.window.iter().fold((0.0, 0.0), |(a, b), &(t, e)| {
            let dt = t - t0 - mean_t;
            (a + dt * dt, b + dt * (e - mean_e))
        });
        let slope = sxe / sxx;
        let steps: Vec<f64> = self
            .window
            .iter()
            .zip(self.window.iter().skip(1))
            .map(|(a, b)| (b.1 - a.1).abs())
            .collect();
        let sigma = median(steps) / DIFFERENCE_MEDIAN;
        let band = self.config.dead_band_sigmas * sigma / sxx.sqrt() + self.config.min_slope_px_s2;
        if slope > band {
            Trend::Rising
        } else if slope < -band {
            Trend::Falling
        } else {
            Trend::Flat
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::Noise;

    const DT: f64 = 1.0 / 30.0;
    const NOISE_PX_S: f64 = 0.5;
    /// |WMA|: a box 1 m away passed at 0.125 m/s by a camera of 160 px focal length.
    const REFERENCE_PX_S: f64 = 20.0;

    /// Feeds `deviation(t)` plus noise for `duration_s`; gives the outcome and when.
    fn run(
        seed: u64,
        duration_s: f64,
        deviation: impl Fn(f64) -> f64,
    ) -> Option<(AvoidanceSignal, f64)> {
        let mut alarm = AvoidanceAlarm::new(AvoidanceConfig::default()).unwrap();
        let mut noise = Noise::new(seed);
        let mut decided = None;
        for k in 0..(duration_s / DT) as usize {
            let t = k as f64 * DT;
            let signal = alarm
                .update(t, deviation(t) + noise.gauss(NOISE_PX_S), REFERENCE_PX_S)
                .unwrap();
            if let (Some(s), None) = (signal, decided) {
                decided = Some((s, t));
            }
            if let Some((first, _)) = decided {
                assert_eq!(signal, Some(first), "the outcome latches");
            }
        }
        decided
    }

    /// `deviation` (plus noise of `seed`) decides `expected`, within `window_s`.
    fn decides(
        seed: u64,
        deviation: impl Fn(f64) -> f64,
        expected: AvoidanceSignal,
        window_s: (f64, f64),
    ) {
        let (signal, t) = run(seed, 4.0, deviation).expect("decided");
        assert_eq!(signal, expected, "seed {seed}");
        assert!(
            t > window_s.0 && t < window_s.1,
            "seed {seed}: decided at {t}"
        );
    }

    /// Steady beside the box, then past its edge the deviation keeps falling.
    fn box_passed(t: f64) -> f64 {
        if t < 1.5 { 0.0 } else { -15.0 * (t - 1.5) }
    }

    /// Along a wall too wide: the deviation rises, turns, falls.
    fn wall_too_wide(t: f64) -> f64 {
        if t < 1.5 {
            10.0 * t
        } else {
            15.0 - 10.0 * (t - 1.5)
        }
    }

    #[test]
    fn a_box_passed_sideways_raises_s1_not_s2() {
        for seed in 0..20 {
            decides(seed, box_passed, AvoidanceSignal::Crossed, (1.5, 2.5));
        }
    }

    #[test]
    fn a_wall_too_wide_raises_s2_not_s1() {
        for seed in 0..20 {
            decides(seed, wall_too_wide, AvoidanceSignal::Blocked, (1.5, 2.5));
        }
    }

    /// Past a box's edge the flow of the middle of the view drops to the background's in
    /// one frame, and e with it; then e recovers over the WMA's second.
    fn box_edge(t: f64) -> f64 {
        if t < 1.5 {
            0.0
        } else {
            -30.0 * (2.5 - t).clamp(0.0, 1.0)
        }
    }

    /// A nearer section of a wall too wide comes into the middle of the view: a step up,
    /// and e falls back as the WMA catches up.
    fn nearer_section(t: f64) -> f64 {
        if t < 1.5 {
            0.0
        } else {
            15.0 * (2.5 - t).clamp(0.0, 1.0)
        }
    }

    #[test]
    fn a_step_down_raises_s1_and_a_step_up_s2() {
        for seed in 0..20 {
            decides(seed + 400, box_edge, AvoidanceSignal::Crossed, (1.5, 1.9));
            decides(
                seed + 500,
                nearer_section,
                AvoidanceSignal::Blocked,
                (1.5, 2.5),
            );
        }
    }

    /// A nearer section, whose first frames flicker between it and the farther one.
    fn flickering_step(t: f64) -> f64 {
        let k = ((t - 1.5) / DT).round() as i64;
        match k {
            ..0 => 0.0,
            2 | 3 | 5 => -1.0,
            _ => 12.0 * (1.0 - (t - 1.5) / 1.2).max(0.0),
        }
    }

    /// As recorded at a recess's edge through a delayed link: e jumps, flickers back and
    /// forth for six frames, then falls below the reference as the WMA catches up and the
    /// vehicle slows (eq. 42).
    fn step_with_a_long_flicker(t: f64) -> f64 {
        let k = ((t - 1.5) / DT).round() as i64;
        if k < 0 {
            0.0
        } else if matches!(k, 1 | 3 | 4 | 6) {
            0.4
        } else {
            12.0 - 17.0 * ((t - 1.5) / 1.2).min(1.0)
        }
    }

    /// As recorded past a box's edge: the middle of the view flickers between box and
    /// background for four frames in eight, then stays on the background while the WMA
    /// catches up (e recovers with a time constant of 0.3 s).
    fn edge_that_flickers(t: f64) -> f64 {
        let k = ((t - 1.5) / DT).round() as i64;
        match k {
            ..0 => 0.0,
            0..=7 if k % 2 == 1 => 0.3,
            0..=7 => -15.5,
            _ => -15.0 * (-(t - 1.5 - 8.0 * DT) / 0.3).exp(),
        }
    }

    #[test]
    fn the_first_frames_jitter_after_a_reset_is_no_step() {
        // A flow of 6 px/s jittering: the deviation's first samples after the reset (the
        // WMA starts from the first one), as in a climb beside a side wall.
        let mut alarm = AvoidanceAlarm::new(AvoidanceConfig::default()).unwrap();
        for (k, e) in [0.0, 1.9, -0.83, 0.42, 0.48, 0.47, 1.4, -1.2, -0.6, 0.2]
            .into_iter()
            .enumerate()
        {
            let signal = alarm.update(k as f64 * DT, e, 6.0).unwrap();
            assert_eq!(signal, None, "sample {k}");
        }
    }

    #[test]
    fn an_edge_that_flickers_is_still_s1() {
        for seed in 0..20 {
            decides(
                seed + 900,
                edge_that_flickers,
                AvoidanceSignal::Crossed,
                (1.5, 2.2),
            );
        }
    }

    #[test]
    fn a_step_up_broken_at_once_by_the_flicker_is_still_s2() {
        for seed in 0..20 {
            decides(
                seed + 800,
                step_with_a_long_flicker,
                AvoidanceSignal::Blocked,
                (1.5, 3.0),
            );
        }
    }

    #[test]
    fn a_step_up_that_flickers_is_still_s2() {
        for seed in 0..20 {
            decides(
                seed + 700,
                flickering_step,
                AvoidanceSignal::Blocked,
                (1.5, 3.0),
            );
        }
    }

    /// As recorded climbing beside a recess's edge (and below a soffit): the middle of the
    /// view goes to a farther part of the same obstacle, e steps down to 0.4 |WMA| below
    /// it, and recovers as the WMA catches up; or dips to 0.25 |WMA| for a third of a
    /// second.
    fn farther_part_of_the_obstacle(t: f64) -> f64 {
        if t < 1.5 {
            0.0
        } else {
            -0.4 * REFERENCE_PX_S * (2.5 - t).clamp(0.0, 1.0)
        }
    }

    fn shallow_dip(t: f64) -> f64 {
        if (1.5..1.85).contains(&t) {
            -0.25 * REFERENCE_PX_S
        } else {
            0.0
        }
    }

    #[test]
    fn a_shallow_fall_is_not_a_crossing() {
        for seed in 0..20 {
            let recess = run(seed + 1000, 4.0, farther_part_of_the_obstacle);
            assert_eq!(recess, None, "seed {seed}");
            assert_eq!(run(seed + 1100, 4.0, shallow_dip), None, "seed {seed}");
        }
    }

    #[test]
    fn the_deviation_is_signed_along_the_flow() {
        // Sliding right the flow is negative: less of it (−8 against −40) is a fall.
        assert_eq!(deviation_px_s(-8.0, -40.0), -32.0);
        assert_eq!(deviation_px_s(-48.0, -32.0), 16.0);
        assert_eq!(deviation_px_s(8.0, 40.0), -32.0);
        assert_eq!(deviation_px_s(1.0, 0.0), 1.0);
    }

    #[test]
    fn noise_alone_raises_neither() {
        for seed in 0..20 {
            assert_eq!(run(100 + seed, 60.0, |_| 0.0), None, "seed {seed}");
        }
        // Nor a slow drift inside the dead band's floor.
        assert_eq!(run(200, 20.0, |t| 1.0 * t), None);
        // Nor the wander of a plain wall's flow: falls of 2 px/s over 0.6 s, steeper than
        // the dead band, but small against the reference's 20 px/s.
        for seed in 0..20 {
            let wander = |t: f64| 2.0 * (t * std::f64::consts::TAU / 1.2).sin();
            assert_eq!(run(600 + seed, 20.0, wander), None, "seed {seed}");
        }
    }

    #[test]
    fn a_rise_that_settled_long_ago_does_not_make_s2() {
        // The start of the manoeuvre: a rise, a plateau of 2 s ≫ 2 T_e, then the edge.
        let signal = run(300, 6.0, |t| {
            if t < 1.0 {
                10.0 * t
            } else if t < 3.0 {
                10.0
            } else {
                10.0 - 15.0 * (t - 3.0)
            }
        });
        assert_eq!(signal.map(|(s, _)| s), Some(AvoidanceSignal::Crossed));
    }

    #[test]
    fn reset_forgets_and_bad_samples_are_refused() {
        let mut alarm = AvoidanceAlarm::new(AvoidanceConfig::default()).unwrap();
        let mut t = 0.0;
        let mut decided = None;
        while decided.is_none() {
            decided = alarm.update(t, -20.0 * t, REFERENCE_PX_S).unwrap();
            t += DT;
        }
        assert_eq!(alarm.signal(), Some(AvoidanceSignal::Crossed));
        assert_eq!(alarm.trend(), Trend::Falling);
        assert_eq!(
            alarm.update(t, f64::NAN, REFERENCE_PX_S),
            Err(SampleError::NonFinite)
        );
        assert!(matches!(
            alarm.update(0.0, 0.0, REFERENCE_PX_S),
            Err(SampleError::TimeNotIncreasing { t_s: 0.0, .. })
        ));
        alarm.reset();
        assert_eq!(alarm.signal(), None);
        assert_eq!(alarm.trend(), Trend::Flat);
        assert_eq!(alarm.update(0.0, 0.0, REFERENCE_PX_S), Ok(None));
    }
}
