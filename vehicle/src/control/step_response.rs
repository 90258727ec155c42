//! Step-response figures for the closed-loop tests: settling time and overshoot.

/// How a recorded response reached its target.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StepResponse {
    /// The first time after which the response stays within the tolerance, s; infinite
    /// when the last sample is still outside.
    pub settling_s: f64,
    /// The largest excursion past the target, as a fraction of the step.
    pub overshoot: f64,
}

/// Measures `samples` (time s, value) of a step from `start` to `target`.
pub(crate) fn measure(
    samples: &[(f64, f64)],
    start: f64,
    target: f64,
    tolerance: f64,
) -> StepResponse {
    let step = target - start;
    let settling_s = match samples
        .iter()
        .rposition(|(_, x)| (x - target).abs() > tolerance)
    {
        None => samples.first().map_or(0.0, |(t, _)| *t),
        Some(i) => samples.get(i + 1).map_or(f64::INFINITY, |(t, _)| *t),
    };
    let overshoot = samples
        .iter()
        .map(|(_, x)| (x - target) / step)
        .fold(0.0, f64::max);
    StepResponse {
        settling_s,
        overshoot,
    }
}
