//! The vector unit the renderer's and the sensor's loops run on, found at run time: the
//! build targets every x86-64 CPU (two f64 lanes), and the loops are compiled again for AVX2
//! (four), which nearly every x86-64 CPU since 2013 has, and the renderer's for AVX-512
//! (eight, and the conversions between f64 and i64 its texel places need in one
//! instruction).
//!
//! The standard library's `is_x86_feature_detected!` and `#[target_feature]` do this for
//! the functions that need it (no crate for so little). IEEE arithmetic gives the same
//! result in a vector lane as in a scalar register, and Rust never contracts a multiply and
//! an add into one fused operation, so the images are the same bit for bit on every unit.

/// A vector unit this CPU has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct VectorUnit(Unit);

/// From the narrowest: each has what those before it have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Unit {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    /// F, DQ, VL and BW, as every AVX-512 CPU since 2017 has them.
    #[cfg(target_arch = "x86_64")]
    Avx512,
}

/// Every unit of the target, from the narrowest.
const ALL_UNITS: &[Unit] = &[
    Unit::Baseline,
    #[cfg(target_arch = "x86_64")]
    Unit::Avx2,
    #[cfg(target_arch = "x86_64")]
    Unit::Avx512,
];

impl VectorUnit {
    /// What every CPU of the target has.
    pub const BASELINE: Self = Self(Unit::Baseline);

    /// The widest this CPU has.
    pub fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            // AVX-512 only beside AVX2: `is_avx2` says yes to it.
            if has!("avx2") {
                if has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx512bw") {
                    return Self(Unit::Avx512);
                }
                return Self(Unit::Avx2);
            }
        }
        Self::BASELINE
    }

    /// Every unit this CPU has, from the narrowest: those up to the widest.
    pub fn every_detected() -> Vec<Self> {
        let widest = Self::detected();
        ALL_UNITS
            .iter()
            .map(|&unit| Self(unit))
            .filter(|unit| *unit <= widest)
            .collect()
    }

    /// Whether it has AVX2 (which only detection gives, on a CPU that has it).
    pub fn is_avx2(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.0 >= Unit::Avx2 {
            return true;
        }
        false
    }

    /// Whether it has AVX-512 (which only detection gives, on a CPU that has it).
    pub fn is_avx512(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.0 == Unit::Avx512 {
            return true;
        }
        false
    }
}
