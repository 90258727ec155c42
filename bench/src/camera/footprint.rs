//! A pixel's footprint on a slanted face, read as taps along its long axis (anisotropic
//! filtering).
//!
//! Why. A pixel's ray that meets a face at incidence θ covers depth / f of it across the
//! slant and depth / (f cos θ) along it. One read of the level prefiltered for the long axis
//! (the mip-map's isotropic read) blurs the texture across the slant as much as along it: on
//! a side wall 0.6 m aside, 40 px from `cam_f`'s axis, 6 cm both ways for a pixel that covers
//! 6 by 1.5 cm. The blur then falls steeply across the image (the long axis goes as 1 / x²),
//! and within a Lucas–Kanade window the sharper, nearer part weighs most: the flow read
//! about 13 % high there: that wall 0.53 m aside in evaluation world `corridors-1193`
//! rendered on its own (0.57 m read as below, the columns beside it 0.59–0.63 m), and
//! 0.40–0.47 m flown there, inside the vehicle's path (0.45 m), where S_o stopped it.
//!
//! How. The footprint's long axis lies along the ray's projection on the face. It is read as
//! N = ⌈1 / (1.5 cos θ)⌉ taps (at most [`MAX_TAPS`]) spaced evenly along that axis and
//! centred on the hit, each from the level prefiltered for the long axis over N: the pixel
//! is their mean, a box filter over the footprint's length, as a sensor's pixel integrates
//! the light it gets, and each tap at most 1.5 times the pixel across (a level's own
//! rounding: it blends into the next from 1.5 times its footprint). Up to 1.5 / cos θ
//! (`cam_d` over the floor, a face seen nearly square) N = 1, the isotropic read, unchanged;
//! past [`MAX_TAPS`] (grazing rays, near the horizon) the taps' footprint grows instead.

/// The most taps a pixel reads.
pub(super) const MAX_TAPS: usize = 4;

/// A tap's footprint is at most this many times the pixel's across the slant (1.5: within
/// the span of one texel level, which blends into the next from 1.5 times its footprint).
pub(super) const SLANT_PER_TAP: f64 = 1.5;

/// How a pixel reads its footprint: `count` taps (a whole number, as a real so that pixels
/// side by side compute it as one vector operation), each of footprint `footprint_m`, tap k
/// at the hit plus (k − (count − 1) / 2) · `step_m` in the face's coordinates (s, t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Taps {
    pub(super) count: f64,
    pub(super) footprint_m: f64,
    pub(super) step_m: [f64; 2],
}

impl Taps {
    /// The taps of a hit at `t` (in units of the ray, whose camera-frame z component is 1,
    /// so `t` is its depth) through a pixel of 1 / `per_focal_px` px of focal length, on a
    /// face whose normal component of the ray has the reciprocal `reciprocal_normal`, the
    /// ray's components along the face's two coordinates being `along_m`. Branch-free, so
    /// that pixels side by side compute it as one vector operation.
    #[inline(always)]
    pub(super) fn of(t: f64, per_focal_px: f64, reciprocal_normal: f64, along: [f64; 2]) -> Self {
        // 1 / cos θ as the isotropic read had it: |direction| · cos θ = |direction_normal|,
        // and |direction| ≈ 1 (camera-frame z component 1).
        let slant = reciprocal_normal.abs().max(1.0);
        let long_m = t * per_focal_px * slant;
        // Infinite (a ray along the face) is clamped to the most.
        let count = (slant * (1.0 / SLANT_PER_TAP))
            .ceil()
            .clamp(1.0, MAX_TAPS as f64);
        let footprint_m = long_m / count;
        let norm = (along[0] * along[0] + along[1] * along[1]).sqrt();
        let per_norm = if norm > 0.0 { footprint_m / norm } else { 0.0 };
        Self {
            count,
            footprint_m,
            step_m: [along[0] * per_norm, along[1] * per_norm],
        }
    }

    /// Tap `k`'s offset from the hit, in the face's coordinates (s, t), m.
    #[inline(always)]
    pub(super) fn offset_m(&self, k: usize) -> [f64; 2] {
        let from_centre = k as f64 - (self.count - 1.0) * 0.5;
        [self.step_m[0] * from_centre, self.step_m[1] * from_centre]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn facing_the_camera_one_tap_is_the_isotropic_read() {
        // Up to 1.5 / cos θ, one tap: cam_d over the floor reads its whole image so.
        for reciprocal in [1.0, 1.2, 1.5] {
            let taps = Taps::of(2.0, 1.0 / 160.0, reciprocal, [0.3, 0.1]);
            assert_eq!(taps.count, 1.0);
            assert!((taps.footprint_m - 2.0 / 160.0 * reciprocal).abs() < 1e-15);
            assert_eq!(taps.offset_m(0), [0.0, 0.0]);
        }
    }

    #[test]
    fn a_slanted_face_is_read_along_the_ray_s_projection_over_the_footprint_s_length() {
        // A side wall 0.6 m aside seen 40 px from the axis: depth 2.4 m, 1 / cos θ = 4,
        // the ray along the wall (1, 0.1) in (s, t).
        let taps = Taps::of(2.4, 1.0 / 160.0, 4.0, [1.0, 0.1]);
        assert_eq!(taps.count, 3.0);
        // Each tap a third of the long axis, 4 · depth / f.
        let long_m = 4.0 * 2.4 / 160.0;
        assert!((taps.footprint_m - long_m / 3.0).abs() < 1e-15);
        let (first, last) = (taps.offset_m(0), taps.offset_m(2));
        // Centred on the hit, two steps apart end to end.
        assert!((first[0] + last[0]).abs() < 1e-15 && (first[1] + last[1]).abs() < 1e-15);
        assert_eq!(taps.offset_m(1), [0.0, 0.0]);
        let span = (last[0] - first[0]).hypot(last[1] - first[1]);
        assert!((span - 2.0 * long_m / 3.0).abs() < 1e-12, "{span}");
        // Along the ray's projection.
        assert!(((last[1] - first[1]) / (last[0] - first[0]) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn grazing_rays_take_the_most_taps_and_wider_ones() {
        let taps = Taps::of(10.0, 1.0 / 160.0, 50.0, [1.0, 0.0]);
        assert_eq!(taps.count, MAX_TAPS as f64);
        assert!((taps.footprint_m - 10.0 / 160.0 * 50.0 / MAX_TAPS as f64).abs() < 1e-12);
        // A ray along the face (an infinite reciprocal) or no hit at all stays in range.
        let along = Taps::of(1.0, 0.01, f64::INFINITY, [1.0, 0.0]);
        assert_eq!(along.count, MAX_TAPS as f64);
        let none = Taps::of(f64::INFINITY, 0.01, f64::NAN, [0.0, 0.0]);
        assert_eq!(none.count, 1.0);
    }
}
