//! The saturation function σ_a of eq. 36, which bounds every term of the attitude law
//! (eq. 33–35) and the altitude law's acceleration (eq. 38).

/// σ_a(s) (eq. 36): `s` clamped to [−a, a]. Total: a negative bound counts as its magnitude,
/// an infinite one does not saturate, and a NaN input or bound gives 0, never more than `a`.
pub fn sigma(a: f64, s: f64) -> f64 {
    let a = a.abs();
    if s.is_nan() || a.is_nan() {
        0.0
    } else {
        s.clamp(-a, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_inside_and_clamps_outside_the_bound() {
        assert_eq!(sigma(0.5, 0.2), 0.2);
        assert_eq!(sigma(0.5, -0.2), -0.2);
        assert_eq!(sigma(0.5, 0.5), 0.5);
        assert_eq!(sigma(0.5, 3.0), 0.5);
        assert_eq!(sigma(0.5, -3.0), -0.5);
        assert_eq!(sigma(0.5, f64::INFINITY), 0.5);
        assert_eq!(sigma(0.5, f64::NEG_INFINITY), -0.5);
    }

    #[test]
    fn is_total_on_odd_bounds_and_inputs() {
        assert_eq!(sigma(0.0, 1.0), 0.0);
        assert_eq!(sigma(-0.5, 3.0), 0.5);
        assert_eq!(sigma(f64::INFINITY, 1e9), 1e9);
        assert_eq!(sigma(0.5, f64::NAN), 0.0);
        assert_eq!(sigma(f64::NAN, 1.0), 0.0);
    }
}
