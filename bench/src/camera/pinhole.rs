//! The pinhole camera model and the two fixed mounts of the paper's Fig. 1.
//!
//! Both cameras sit at the body origin O, where their optical axes cross. Each uses the
//! standard right-handed camera frame: x right in the image, y down in the image, z along
//! the optical axis. Pixel (i, j) has its centre at (u, v) = (i, j); (0, 0) is the top-left
//! pixel.
//!
//! ```text
//!   side view (body X forward, Z down)    cam_f's image          cam_d's image
//!                                         (optical axis X)       (optical axis Z)
//!        O ──── X_f = X_r ──▶             ┌────────▶ u = Y_r     ┌────────▶ u = X_r
//!        │      (cam_f)                   │  (right)             │  (forward)
//!        │                                │                      │
//!        ▼ Z_d = Z_r (cam_d)              ▼ v = Z_r (down)       ▼ v = Y_r (right)
//! ```
//!
//! So `cam_f` is `(x, y, z)_cam = (Y, Z, X)_body`, its image plane (Y_f, Z_f) parallel to
//! (Y_r, Z_r); `cam_d` is `(x, y, z)_cam = (X, Y, Z)_body`, its image x the paper's
//! X_d = X_r and image up its Y_d = −Y_r. Flying forward, the floor flows towards −u in
//! `cam_d`; sliding right, towards −v.

use nalgebra::{Matrix3, Rotation3, Vector3};
use protocol::link::{CameraId, Intrinsics};
use serde::{Deserialize, Serialize};

use super::{CameraError, positive};

/// A camera: image size, horizontal field of view and mount. Default: 320×240, 90°, `cam_d`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraModel {
    /// Image width, px.
    pub width: u16,
    /// Image height, px.
    pub height: u16,
    /// Horizontal field of view, rad, in (0, π). Default π/2.
    pub fov_x_rad: f64,
    /// Which of the two mounts.
    pub mount: CameraId,
}

impl Default for CameraModel {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            fov_x_rad: std::f64::consts::FRAC_PI_2,
            mount: CameraId::Down,
        }
    }
}

impl CameraModel {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), CameraError> {
        positive("width", f64::from(self.width))?;
        positive("height", f64::from(self.height))?;
        positive("fov_x_rad", self.fov_x_rad)?;
        if self.fov_x_rad >= std::f64::consts::PI {
            return Err(CameraError::Parameter {
                field: "fov_x_rad".to_owned(),
                requirement: "less than π",
                value: self.fov_x_rad,
            });
        }
        Ok(())
    }

    /// Focal length, px, the same along x and y: (width / 2) / tan(fov_x / 2).
    pub fn focal_px(&self) -> f64 {
        f64::from(self.width) / 2.0 / (self.fov_x_rad / 2.0).tan()
    }

    /// Principal point (cx, cy), px: the image's centre, ((width − 1) / 2, (height − 1) / 2).
    pub fn principal_point_px(&self) -> (f64, f64) {
        (
            (f64::from(self.width) - 1.0) / 2.0,
            (f64::from(self.height) - 1.0) / 2.0,
        )
    }

    /// The intrinsics a camera frame carries.
    pub fn intrinsics(&self) -> Intrinsics {
        let f = self.focal_px() as f32;
        let (cx, cy) = self.principal_point_px();
        Intrinsics {
            fx_px: f,
            fy_px: f,
            cx_px: cx as f32,
            cy_px: cy as f32,
        }
    }

    /// The mount: the rotation taking camera-frame vectors to body-frame vectors.
    pub fn body_from_camera(&self) -> Rotation3<f64> {
        let columns = match self.mount {
            // Camera x, y, z are body Y, Z, X.
            CameraId::Front => [Vector3::y(), Vector3::z(), Vector3::x()],
            CameraId::Down => [Vector3::x(), Vector3::y(), Vector3::z()],
        };
        Rotation3::from_matrix_unchecked(Matrix3::from_columns(&columns))
    }

    /// The unit ray, body frame, through image point (`u`, `v`), px.
    pub fn ray_direction_body(&self, u: f64, v: f64) -> Vector3<f64> {
        let f = self.focal_px();
        let (cx, cy) = self.principal_point_px();
        let camera = Vector3::new((u - cx) / f, (v - cy) / f, 1.0);
        self.body_from_camera() * camera.normalize()
    }

    /// Where a body-frame point projects, (u, v) px; `None` unless it is in front of the
    /// camera (the point may still fall outside the image).
    pub fn project_body(&self, point_body: Vector3<f64>) -> Option<(f64, f64)> {
        let camera = self.body_from_camera().inverse() * point_body;
        if !(camera.z > 0.0 && camera.iter().all(|c| c.is_finite())) {
            return None;
        }
        let f = self.focal_px();
        let (cx, cy) = self.principal_point_px();
        Some((cx + f * camera.x / camera.z, cy + f * camera.y / camera.z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(mount: CameraId) -> CameraModel {
        CameraModel {
            mount,
            ..CameraModel::default()
        }
    }

    #[test]
    fn intrinsics_of_the_default_camera() {
        let k = CameraModel::default().intrinsics();
        assert!((k.fx_px - 160.0).abs() < 1e-4);
        assert_eq!(k.fx_px, k.fy_px);
        assert_eq!((k.cx_px, k.cy_px), (159.5, 119.5));
    }

    #[test]
    fn ray_and_projection_round_trip() {
        for mount in [CameraId::Front, CameraId::Down] {
            let c = camera(mount);
            for (u, v) in [(0.0, 0.0), (159.5, 119.5), (319.0, 7.25), (12.5, 239.0)] {
                let ray = c.ray_direction_body(u, v);
                assert!((ray.norm() - 1.0).abs() < 1e-12);
                let (pu, pv) = c.project_body(ray * 3.7).unwrap();
                assert!((pu - u).abs() < 1e-9 && (pv - v).abs() < 1e-9, "{mount:?}");
            }
            assert_eq!(c.project_body(-c.ray_direction_body(10.0, 20.0)), None);
            assert_eq!(c.project_body(Vector3::zeros()), None);
        }
    }

    #[test]
    fn optical_axes_and_image_axes_follow_fig_1() {
        let front = camera(CameraId::Front);
        let down = camera(CameraId::Down);
        let centre = (159.5, 119.5);
        assert!((front.ray_direction_body(centre.0, centre.1) - Vector3::x()).norm() < 1e-12);
        assert!((down.ray_direction_body(centre.0, centre.1) - Vector3::z()).norm() < 1e-12);
        // cam_f: right (+Y) is +u, down (+Z) is +v.
        let (u, v) = front.project_body(Vector3::new(2.0, 0.1, 0.0)).unwrap();
        assert!(u > centre.0 && (v - centre.1).abs() < 1e-9);
        let (u, v) = front.project_body(Vector3::new(2.0, 0.0, 0.1)).unwrap();
        assert!((u - centre.0).abs() < 1e-9 && v > centre.1);
        // cam_d: forward (+X) is +u, right (+Y) is +v (image up is −Y_r).
        let (u, v) = down.project_body(Vector3::new(0.1, 0.0, 1.0)).unwrap();
        assert!((u - centre.0 - 16.0).abs() < 1e-9 && (v - centre.1).abs() < 1e-9);
        let (u, v) = down.project_body(Vector3::new(0.0, 0.1, 1.0)).unwrap();
        assert!((u - centre.0).abs() < 1e-9 && v > centre.1);
        // Both mounts are proper rotations.
        for c in [front, down] {
            assert!((c.body_from_camera().matrix().determinant() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn validation_names_the_field() {
        let bad = |c: CameraModel| match c.validate() {
            Err(CameraError::Parameter { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        assert_eq!(
            bad(CameraModel {
                width: 0,
                ..CameraModel::default()
            }),
            "width"
        );
        for fov_x_rad in [0.0, 3.2, f64::NAN] {
            assert_eq!(
                bad(CameraModel {
                    fov_x_rad,
                    ..CameraModel::default()
                }),
                "fov_x_rad"
            );
        }
        assert_eq!(CameraModel::default().validate(), Ok(()));
    }

    #[test]
    fn reads_from_toml() {
        let c: CameraModel = toml::from_str("mount = \"front\"\nwidth = 160").unwrap();
        assert_eq!((c.mount, c.width, c.height), (CameraId::Front, 160, 240));
        assert!(toml::from_str::<CameraModel>("fov_deg = 90").is_err());
    }
}
