//! Whether a mesh point has texture enough to be tracked: the smaller eigenvalue of the
//! gradient matrix over its Lucas–Kanade window (Shi and Tomasi's test, which the paper's
//! corner detector for `cam_d` applies; not in the paper for `cam_f`'s mesh; issue 24).
//!
//! Why. On a blank surface, or the sky beyond a gap, Lucas–Kanade still returns a flow: the
//! sensor's noise, ±10-35 px/s from frame to frame on the mesh points beyond a gap in tuning
//! world `corridors-8`, which read as surfaces a metre or two ahead. A point there is seen to
//! be blank, not tracked. The test is in grey levels per pixel, √λ_min of the window's mean
//! ∇I ∇Iᵀ with Scharr's derivative (normalised to grey levels per pixel), so that it reads
//! against the sensor's noise: an IMX255 at 12 dB (3.5 grey levels a pixel at mid-grey)
//! gives 1.5-1.9 on the rendered sky, a textured wall 6-25, a wall's texture faded at 30 m
//! 2.3-4.4.

/// √λ_min (grey levels per pixel) of the gradient matrix over the `window_px` square
/// around pixel (`x`, `y`) of an 8-bit `width`-wide image; 0 when the window does not fit
/// inside the image with a pixel to spare for the derivative.
pub fn min_gradient_grey_px(
    pixels: &[u8],
    width: usize,
    x: usize,
    y: usize,
    window_px: usize,
) -> f64 {
    let height = pixels.len() / width.max(1);
    let half = window_px / 2;
    if x < half + 1 || y < half + 1 || x + half + 1 >= width || y + half + 1 >= height {
        return 0.0;
    }
    let at = |u: usize, v: usize| f64::from(pixels[v * width + u]);
    let (mut gxx, mut gxy, mut gyy) = (0.0, 0.0, 0.0);
    for v in y - half..=y + half {
        for u in x - half..=x + half {
            // Scharr's 3 × 3 derivative, divided by its gain (32) on a ramp of 1 grey/px.
            let gx = (3.0 * (at(u + 1, v - 1) - at(u - 1, v - 1))
                + 10.0 * (at(u + 1, v) - at(u - 1, v))
                + 3.0 * (at(u + 1, v + 1) - at(u - 1, v + 1)))
                / 32.0;
            let gy = (3.0 * (at(u - 1, v + 1) - at(u - 1, v - 1))
                + 10.0 * (at(u, v + 1) - at(u, v - 1))
                + 3.0 * (at(u + 1, v + 1) - at(u + 1, v - 1)))
                / 32.0;
            gxx += gx * gx;
            gxy += gx * gy;
            gyy += gy * gy;
        }
    }
    let n = ((2 * half + 1) * (2 * half + 1)) as f64;
    let (a, b, c) = (gxx / n, gxy / n, gyy / n);
    let min = (a + c) / 2.0 - (((a - c) / 2.0).powi(2) + b * b).sqrt();
    min.max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::Noise;

    const W: usize = 64;

    fn image(mut value: impl FnMut(usize, usize) -> f64) -> Vec<u8> {
        (0..W * W)
            .map(|i| value(i % W, i / W).round().clamp(0.0, 255.0) as u8)
            .collect()
    }

    #[test]
    fn a_blank_patch_has_none_and_a_ramp_has_one_direction_only() {
        let blank = image(|_, _| 128.0);
        assert_eq!(min_gradient_grey_px(&blank, W, 32, 32, 15), 0.0);
        // A ramp of 2 grey/px along x: one eigenvalue 4, the other 0 (the aperture problem).
        let ramp = image(|x, _| 2.0 * x as f64);
        assert!(min_gradient_grey_px(&ramp, W, 32, 32, 15) < 1e-9);
    }

    #[test]
    fn a_texture_in_both_directions_has_its_gradient() {
        // 20 sin(x/3) + 20 sin(y/3): each derivative's rms is 20/3/√2 ≈ 4.7 grey/px.
        let texture =
            image(|x, y| 128.0 + 20.0 * (x as f64 / 3.0).sin() + 20.0 * (y as f64 / 3.0).sin());
        let g = min_gradient_grey_px(&texture, W, 32, 32, 15);
        assert!((3.8..5.2).contains(&g), "{g}");
    }

    #[test]
    fn sensor_noise_alone_stays_below_a_textured_surface() {
        // 3.5 grey levels a pixel: Scharr's derivative / 32 has σ √(236/1024) ≈ 1.7.
        let mut noise = Noise::new(7);
        let noisy = image(|_, _| 128.0 + noise.gauss(3.5));
        let g = min_gradient_grey_px(&noisy, W, 32, 32, 15);
        assert!((1.0..2.0).contains(&g), "{g}");
    }

    #[test]
    fn a_window_off_the_image_is_blank() {
        let texture = image(|x, y| ((x * 7 + y * 13) % 50) as f64 * 4.0);
        assert_eq!(min_gradient_grey_px(&texture, W, 3, 32, 15), 0.0);
        assert_eq!(min_gradient_grey_px(&texture, W, 32, W - 8, 15), 0.0);
        assert!(min_gradient_grey_px(&texture, W, 32, 32, 15) > 5.0);
    }
}
