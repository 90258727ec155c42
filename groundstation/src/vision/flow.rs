//! Pyramidal Lucas–Kanade optical flow between consecutive frames of one camera, with
//! OpenCV (the paper's reference 10, Bouguet). Two ways to choose the points, as in section II-A:
//! `cam_d` tracks Shi–Tomasi corners (the "rich texture detector"), re-detected when too few
//! survive; `cam_f` tracks a fixed mesh. Each frame's pyramid is built once and reused as the
//! previous pyramid of the next pair.

use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use protocol::SimTime;
use protocol::link::CameraFrame;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How the tracked points are chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PointSource {
    /// Shi–Tomasi corners, re-detected when fewer than `min_tracked` survive (cam_d).
    Features,
    /// A fixed mesh of `mesh_cols × mesh_rows` points over the image (cam_f).
    Mesh,
}

/// The tracker's settings (`[vision.down]` / `[vision.front]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlowConfig {
    /// How points are chosen.
    pub points: PointSource,
    /// Most corners detected.
    pub max_features: i32,
    /// Shi–Tomasi quality, relative to the best corner.
    pub quality_level: f64,
    /// Least distance between corners, px.
    pub min_distance_px: f64,
    /// Re-detect when fewer corners survive.
    pub min_tracked: usize,
    /// Mesh columns.
    pub mesh_cols: usize,
    /// Mesh rows.
    pub mesh_rows: usize,
    /// The share of the image's width and height the mesh covers, around the principal
    /// point: cam_f looks for what is ahead, not for the floor below the horizon.
    pub mesh_extent: [f64; 2],
    /// Lucas–Kanade window side, px (odd).
    pub window_px: i32,
    /// Pyramid levels above the image.
    pub levels: i32,
    /// Iterations per level.
    pub iterations: i32,
    /// A point whose LK error exceeds this is dropped.
    pub max_error: f32,
}

impl Default for FlowConfig {
    fn default() -> Self {
        Self {
            points: PointSource::Features,
            max_features: 100,
            quality_level: 0.01,
            min_distance_px: 8.0,
            min_tracked: 40,
            mesh_cols: 12,
            mesh_rows: 9,
            mesh_extent: [1.0, 1.0],
            window_px: 15,
            levels: 3,
            iterations: 20,
            max_error: 30.0,
        }
    }
}

impl FlowConfig {
    /// The settings for `cam_f`: a mesh over the middle 60 % of the width and 30 % of the
    /// height, where a frontal obstacle shows before the floor does (at 1 m above the floor
    /// and 4 m from a wall, the wall's foot is 14° below the optical axis).
    pub fn front() -> Self {
        Self {
            points: PointSource::Mesh,
            mesh_extent: [0.6, 0.3],
            ..Self::default()
        }
    }
}

/// Why a frame could not be tracked.
#[derive(Debug, Error)]
pub enum FlowError {
    /// OpenCV refused.
    #[error("OpenCV: {0}")]
    OpenCv(#[from] opencv::Error),
    /// The frame's size changed between two frames.
    #[error("frame size changed from {from:?} to {to:?}")]
    SizeChanged {
        /// Before.
        from: (u16, u16),
        /// After.
        to: (u16, u16),
    },
}

/// The flow of one frame pair: each tracked point's position in the earlier frame, relative
/// to the principal point (x right, y down, px), and its flow, px/s.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowField {
    /// The later frame's capture time.
    pub t: SimTime,
    /// Time between the two frames, s.
    pub dt_s: f64,
    /// Points relative to the principal point, px.
    pub points_px: Vec<[f64; 2]>,
    /// Their flow, px/s.
    pub flow_px_s: Vec<[f64; 2]>,
}

struct Previous {
    pyramid: Vector<Mat>,
    points: Vector<Point2f>,
    t: SimTime,
    size: (u16, u16),
}

/// Tracks one camera's frames.
pub struct FlowTracker {
    config: FlowConfig,
    previous: Option<Previous>,
}

impl std::fmt::Debug for FlowTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlowTracker")
            .field("config", &self.config)
            .field("tracking", &self.previous.as_ref().map(|p| p.points.len()))
            .finish()
    }
}

impl FlowTracker {
    /// A tracker with no frame yet.
    pub fn new(config: FlowConfig) -> Self {
        Self {
            config,
            previous: None,
        }
    }

    /// Forgets the previous frame (after a gap: a flow across lost frames is not used).
    pub fn reset(&mut self) {
        self.previous = None;
    }

    fn window(&self) -> Size {
        Size::new(self.config.window_px, self.config.window_px)
    }

    fn choose_points(
        &self,
        image: &impl opencv::core::ToInputArray,
        width: u16,
        height: u16,
    ) -> Result<Vector<Point2f>, FlowError> {
        let c = &self.config;
        let mut points = Vector::<Point2f>::new();
        match c.points {
            PointSource::Features => {
                opencv::imgproc::good_features_to_track(
                    image,
                    &mut points,
                    c.max_features,
                    c.quality_level,
                    c.min_distance_px,
                    &Mat::default(),
                    3,
                    false,
                    0.04,
                )?;
            }
            PointSource::Mesh => {
                let margin = c.window_px as f32;
                let (w, h) = (
                    f32::from(width) - 2.0 * margin,
                    f32::from(height) - 2.0 * margin,
                );
                for row in 0..c.mesh_rows {
                    for col in 0..c.mesh_cols {
                        let x = margin + w * (col as f32 + 0.5) / c.mesh_cols as f32;
                        let y = margin + h * (row as f32 + 0.5) / c.mesh_rows as f32;
                        points.push(Point2f::new(x, y));
                    }
                }
            }
        }
        Ok(points)
    }

    /// Takes the next frame; returns the flow since the previous one (none for the first).
    pub fn track(&mut self, frame: &CameraFrame) -> Result<Option<FlowField>, FlowError> {
        let size = (frame.width, frame.height);
        let image = Mat::new_rows_cols_with_data::<u8>(
            i32::from(frame.height),
            i32::from(frame.width),
            &frame.pixels,
        )?;
        let mut pyramid = Vector::<Mat>::new();
        opencv::video::build_optical_flow_pyramid(
            &image,
            &mut pyramid,
            self.window(),
            self.config.levels,
            true,
            opencv::core::BORDER_REFLECT_101,
            opencv::core::BORDER_CONSTANT,
            false,
        )?;
        let Some(previous) = self.previous.take() else {
            let points = self.choose_points(&image, frame.width, frame.height)?;
            self.previous = Some(Previous {
                pyramid,
                points,
                t: frame.capture,
                size,
            });
            return Ok(None);
        };
        if previous.size != size {
            return Err(FlowError::SizeChanged {
                from: previous.size,
                to: size,
            });
        }
        let dt_s = frame.capture.saturating_since(previous.t).as_secs_f64();
        let mut next = Vector::<Point2f>::new();
        let mut status = Vector::<u8>::new();
        let mut error = Vector::<f32>::new();
        if !previous.points.is_empty() {
            let criteria = TermCriteria::new(
                TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
                self.config.iterations,
                0.01,
            )?;
            opencv::video::calc_optical_flow_pyr_lk(
                &previous.pyramid,
                &pyramid,
                &previous.points,
                &mut next,
                &mut status,
                &mut error,
                self.window(),
                self.config.levels,
                criteria,
                0,
                1e-4,
            )?;
        }
        let (cx, cy) = (
            f64::from(frame.intrinsics.cx_px),
            f64::from(frame.intrinsics.cy_px),
        );
        let mut field = FlowField {
            t: frame.capture,
            dt_s,
            points_px: Vec::new(),
            flow_px_s: Vec::new(),
        };
        let mut survivors = Vector::<Point2f>::new();
        for i in 0..previous.points.len() {
            let (Ok(ok), Ok(err), Ok(p0), Ok(p1)) = (
                status.get(i),
                error.get(i),
                previous.points.get(i),
                next.get(i),
            ) else {
                continue;
            };
            let inside = p1.x >= 0.0
                && p1.y >= 0.0
                && p1.x < f32::from(frame.width)
                && p1.y < f32::from(frame.height);
            if ok != 1 || err > self.config.max_error || !inside || dt_s <= 0.0 {
                continue;
            }
            field
                .points_px
                .push([f64::from(p0.x) - cx, f64::from(p0.y) - cy]);
            field
                .flow_px_s
                .push([f64::from(p1.x - p0.x) / dt_s, f64::from(p1.y - p0.y) / dt_s]);
            survivors.push(p1);
        }
        // Corners move on; a mesh stays where it is.
        let points = match self.config.points {
            PointSource::Features if survivors.len() >= self.config.min_tracked => survivors,
            _ => self.choose_points(&image, frame.width, frame.height)?,
        };
        self.previous = Some(Previous {
            pyramid,
            points,
            t: frame.capture,
            size,
        });
        Ok(Some(field))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::link::{CameraId, Intrinsics};

    /// A textured frame shifted by (dx, dy) px: a smooth pattern sampled at (x − dx, y − dy).
    fn frame(t_us: u64, dx: f64, dy: f64) -> CameraFrame {
        let (w, h) = (160u16, 120u16);
        let pixels = (0..usize::from(h))
            .flat_map(|y| {
                (0..usize::from(w)).map(move |x| {
                    let (x, y) = (x as f64 - dx, y as f64 - dy);
                    let v = 128.0
                        + 60.0 * (x * 0.21).sin() * (y * 0.17).cos()
                        + 40.0 * (x * 0.05 + y * 0.07).sin()
                        + 20.0 * (x * 0.5).cos() * (y * 0.43).sin();
                    v.clamp(0.0, 255.0) as u8
                })
            })
            .collect();
        CameraFrame {
            camera: CameraId::Down,
            seq: 0,
            capture: SimTime::from_micros(t_us),
            width: w,
            height: h,
            intrinsics: Intrinsics {
                fx_px: 80.0,
                fy_px: 80.0,
                cx_px: 79.5,
                cy_px: 59.5,
            },
            pixels,
        }
    }

    fn mean(field: &FlowField) -> [f64; 2] {
        let n = field.flow_px_s.len() as f64;
        let sx: f64 = field.flow_px_s.iter().map(|f| f[0]).sum();
        let sy: f64 = field.flow_px_s.iter().map(|f| f[1]).sum();
        [sx / n, sy / n]
    }

    #[test]
    fn corners_track_a_known_shift() {
        let mut t = FlowTracker::new(FlowConfig::default());
        assert!(t.track(&frame(0, 0.0, 0.0)).unwrap().is_none());
        let field = t.track(&frame(100_000, 1.5, -0.8)).unwrap().unwrap();
        assert!(
            field.flow_px_s.len() >= 40,
            "{} points",
            field.flow_px_s.len()
        );
        let [fx, fy] = mean(&field);
        assert!(
            (fx - 15.0).abs() < 0.5 && (fy + 8.0).abs() < 0.5,
            "{fx} {fy}"
        );
        assert!((field.dt_s - 0.1).abs() < 1e-9);
    }

    #[test]
    fn a_mesh_stays_put_and_tracks_too() {
        let mut t = FlowTracker::new(FlowConfig::front());
        t.track(&frame(0, 0.0, 0.0)).unwrap();
        let a = t.track(&frame(50_000, 1.0, 0.0)).unwrap().unwrap();
        let b = t.track(&frame(100_000, 2.0, 0.0)).unwrap().unwrap();
        assert_eq!(a.points_px, b.points_px);
        assert!((mean(&b)[0] - 20.0).abs() < 1.0, "{:?}", mean(&b));
    }

    #[test]
    fn a_size_change_is_an_error_and_reset_starts_over() {
        let mut t = FlowTracker::new(FlowConfig::default());
        t.track(&frame(0, 0.0, 0.0)).unwrap();
        let mut small = frame(10_000, 0.0, 0.0);
        small.width = 80;
        small.pixels.truncate(80 * 120);
        assert!(matches!(
            t.track(&small),
            Err(FlowError::SizeChanged { .. })
        ));
        t.reset();
        assert!(t.track(&small).unwrap().is_none());
    }
}
