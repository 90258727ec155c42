//! The rotational flow: eq. 3 at one point, and its mean over a point set, the constants
//! K of eq. 4 that make up K_R (eq. 11).
//!
//! At a point (x, y), with focal length f (px), the body rates ω give (eq. 3)
//!
//!   R_OF = [ x y / f     −(f + x²/f)   y ] ω
//!          [ f + y²/f    −x y / f     −x ]
//!
//! and its mean over the points is K_R ω with (eq. 4, the bars are means over the points)
//!
//!   K_R = [ K_xy      −K_x²^x    K_y ]     K_xy = mean(x y)/f,   K_x = mean(x),
//!         [ K_y²^y    −K_xy     −K_x ]     K_y = mean(y),
//!                                          K_x²^x = f + mean(x²)/f,  K_y²^y = f + mean(y²)/f.
//!
//! The same means give the divergence's share of the mean flow (eq. 4, 9): the mean of
//! eq. 2 is V̄_OF + (K_x^x, K_y^y) V̄_OFz with K_x^x = K_x and K_y^y = K_y.

use nalgebra::{Matrix2x3, Vector2, Vector3};

use super::{InputError, check_focal};

/// The means of eq. 4 over a point set, in px (the focal length folded in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationConstants {
    /// The focal length f, px.
    pub focal_px: f64,
    /// K_x = mean(x): K_x^x of eq. 4 and K_x^y of the ω_z term, px.
    pub k_x_px: f64,
    /// K_y = mean(y): K_y^y of eq. 4 and K_y^x of the ω_z term, px.
    pub k_y_px: f64,
    /// K_xy = mean(x y)/f, px.
    pub k_xy_px: f64,
    /// K_x²^x = f + mean(x²)/f, px.
    pub k_x2_px: f64,
    /// K_y²^y = f + mean(y²)/f, px.
    pub k_y2_px: f64,
}

impl RotationConstants {
    /// The constants of eq. 4 over `points_px` (px from the principal point).
    pub fn from_points(points_px: &[Vector2<f64>], focal_px: f64) -> Result<Self, InputError> {
        check_focal(focal_px)?;
        if points_px.is_empty() {
            return Err(InputError::TooFewPoints { got: 0, needed: 1 });
        }
        if !points_px.iter().all(|p| p.x.is_finite() && p.y.is_finite()) {
            return Err(InputError::NonFinite);
        }
        let n = points_px.len() as f64;
        let mean = |g: &dyn Fn(&Vector2<f64>) -> f64| points_px.iter().map(g).sum::<f64>() / n;
        Ok(Self {
            focal_px,
            k_x_px: mean(&|p| p.x),
            k_y_px: mean(&|p| p.y),
            k_xy_px: mean(&|p| p.x * p.y) / focal_px,
            k_x2_px: focal_px + mean(&|p| p.x * p.x) / focal_px,
            k_y2_px: focal_px + mean(&|p| p.y * p.y) / focal_px,
        })
    }

    /// K_R of eq. 11: the mean rotational flow per unit body rate, px/s per rad/s.
    pub fn k_r(&self) -> Matrix2x3<f64> {
        Matrix2x3::new(
            self.k_xy_px,
            -self.k_x2_px,
            self.k_y_px,
            self.k_y2_px,
            -self.k_xy_px,
            -self.k_x_px,
        )
    }

    /// (K_x^x, K_y^y) of eq. 4 and 9: the mean flow per unit divergence V̄_OFz, px.
    pub fn divergence_gain_px(&self) -> Vector2<f64> {
        Vector2::new(self.k_x_px, self.k_y_px)
    }
}

/// The matrix of eq. 3 at `point_px`: the rotational flow there per unit body rate.
pub fn rotational_flow_matrix(point_px: Vector2<f64>, focal_px: f64) -> Matrix2x3<f64> {
    let (x, y, f) = (point_px.x, point_px.y, focal_px);
    Matrix2x3::new(
        x * y / f,
        -(f + x * x / f),
        y,
        f + y * y / f,
        -x * y / f,
        -x,
    )
}

/// The flow at `point_px` less its rotational part (eq. 1, 3): the translational flow.
pub fn derotate(
    point_px: Vector2<f64>,
    flow_px_s: Vector2<f64>,
    focal_px: f64,
    rates_rad_s: Vector3<f64>,
) -> Vector2<f64> {
    flow_px_s - rotational_flow_matrix(point_px, focal_px) * rates_rad_s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::testing::grid;

    const F: f64 = 200.0;

    fn points(centre: [f64; 2]) -> Vec<Vector2<f64>> {
        grid(5, 3, 20.0, centre)
            .into_iter()
            .map(Vector2::from)
            .collect()
    }

    #[test]
    fn a_symmetric_grid_has_no_odd_terms() {
        let k = RotationConstants::from_points(&points([0.0, 0.0]), F).unwrap();
        assert!(k.k_x_px.abs() < 1e-12);
        assert!(k.k_y_px.abs() < 1e-12);
        assert!(k.k_xy_px.abs() < 1e-12);
        // x ∈ {−40, −20, 0, 20, 40}: mean x² = 800; y ∈ {−20, 0, 20}: mean y² = 800/3.
        assert!((k.k_x2_px - (F + 800.0 / F)).abs() < 1e-9);
        assert!((k.k_y2_px - (F + 800.0 / 3.0 / F)).abs() < 1e-9);
        let k_r = k.k_r();
        assert_eq!(k_r[(0, 0)], k.k_xy_px);
        assert_eq!(k_r[(0, 1)], -k.k_x2_px);
        assert_eq!(k_r[(1, 0)], k.k_y2_px);
        // Only ω_y moves the mean along x and only ω_x along y.
        assert!(k_r[(0, 2)].abs() < 1e-12 && k_r[(1, 2)].abs() < 1e-12);
    }

    #[test]
    fn a_shifted_grid_has_the_shifted_moments() {
        let (cx, cy) = (30.0, -10.0);
        let k = RotationConstants::from_points(&points([cx, cy]), F).unwrap();
        assert!((k.k_x_px - cx).abs() < 1e-9);
        assert!((k.k_y_px - cy).abs() < 1e-9);
        // mean(xy) = cx cy (the grid's own xy averages to 0); mean(x²) = cx² + 800.
        assert!((k.k_xy_px - cx * cy / F).abs() < 1e-9);
        assert!((k.k_x2_px - (F + (cx * cx + 800.0) / F)).abs() < 1e-9);
        assert!((k.k_y2_px - (F + (cy * cy + 800.0 / 3.0) / F)).abs() < 1e-9);
        assert_eq!(k.divergence_gain_px(), Vector2::new(k.k_x_px, k.k_y_px));
    }

    #[test]
    fn k_r_is_the_mean_of_the_pointwise_rotational_flow() {
        let pts = points([25.0, 15.0]);
        let omega = Vector3::new(0.3, -0.2, 0.5);
        let mean = pts
            .iter()
            .map(|p| rotational_flow_matrix(*p, F) * omega)
            .sum::<Vector2<f64>>()
            / pts.len() as f64;
        let k = RotationConstants::from_points(&pts, F).unwrap();
        assert!((k.k_r() * omega - mean).norm() < 1e-9);
        let p = pts[3];
        let flow = Vector2::new(1.0, 2.0) + rotational_flow_matrix(p, F) * omega;
        assert!((derotate(p, flow, F, omega) - Vector2::new(1.0, 2.0)).norm() < 1e-12);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert_eq!(
            RotationConstants::from_points(&[], F),
            Err(InputError::TooFewPoints { got: 0, needed: 1 })
        );
        assert_eq!(
            RotationConstants::from_points(&points([0.0, 0.0]), 0.0),
            Err(InputError::FocalLength { focal_px: 0.0 })
        );
        assert_eq!(
            RotationConstants::from_points(&[Vector2::new(f64::NAN, 0.0)], F),
            Err(InputError::NonFinite)
        );
    }
}
