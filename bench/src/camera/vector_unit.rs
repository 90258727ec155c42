//! The vector unit the renderer's and the sensor's loops run on, found at run time: the
//! build targets every x86-64 CPU (two f64 lanes), and the loops are compiled a second time
//! for AVX2 (four), which nearly every x86-64 CPU since 2013 has.
//!
//! The standard library's `is_x86_feature_detected!` and `#[target_feature]` do this for
//! the two functions that need it (no crate for so little). IEEE arithmetic gives the same
//! result in a vector lane as in a scalar register, and Rust never contracts a multiply and
//! an add into one fused operation, so the images are the same bit for bit on every unit.

/// A vector unit this CPU has.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VectorUnit(Unit);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Unit {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl VectorUnit {
    /// What every CPU of the target has.
    pub const BASELINE: Self = Self(Unit::Baseline);

    /// The widest this CPU has.
    pub fn detected() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Self(Unit::Avx2);
        }
        Self::BASELINE
    }

    /// Whether it is AVX2 (which only [`VectorUnit::detected`] gives, on a CPU that has it).
    pub fn is_avx2(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self.0 == Unit::Avx2 {
            return true;
        }
        false
    }
}
