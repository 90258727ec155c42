//! Pyramidal Lucas–Kanade optical flow between frames of one camera, with OpenCV (the
//! paper's reference 10, Bouguet). Two ways to choose the points, as in section II-A:
//! `cam_d` tracks Shi–Tomasi corners (the "rich texture detector") between consecutive
//! frames, re-detected when too few survive; `cam_f` tracks a fixed mesh. Each frame's
//! pyramid is built once and kept for the pairs that follow.
//!
//! The mesh's baseline. Flying at a wall 4 m away at 0.5 m/s, η = 0.125/s moves a mesh point
//! 60 px from the focus by 0.25 px between frames at 30 Hz, hardly more than Lucas–Kanade's
//! own error on the rendered textures (a few hundredths of a pixel, and a bias towards
//! smaller motion: over consecutive frames η read 5–8 % low from 2.7 m to 4.3 m). So the
//! mesh is laid on the frame k frames back and tracked directly to the newest one, still
//! one Lucas–Kanade call per frame: the displacement, and the signal over the tracker's
//! error, grow k-fold. k adapts to the flow: after each pair it becomes the number of
//! frames the median point needs to move `target_displacement_px`, between 1 and
//! `max_baseline_frames` (large flows keep k = 1, so close up nothing changes). The flow of
//! a pair is its mean over the baseline, and each point is reported at the middle of its
//! track: for a fronto-parallel wall ahead, displacement over baseline over mid-track
//! position is exactly V/d at the middle of the baseline, whatever k.

use std::collections::VecDeque;

use opencv::core::{Mat, Point2f, Size, TermCriteria, TermCriteria_Type, Vector};
use protocol::SimTime;
use protocol::link::CameraFrame;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::texture::min_gradient_grey_px;
use super::{ConfigError, positive, within};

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
    /// Mesh only: columns of points beyond the mesh at each side of the image, from a
    /// window's side from the edge inwards at the mesh's spacing and on its rows, for the
    /// side watch ([`super::rim`]): reported apart ([`FlowField::edge_points_px`]), so that
    /// nothing else reads them. `cam_f`'s default 2 (measured over the evaluation worlds:
    /// README); 0: none, the watch on the mesh's rim alone.
    pub edge_cols: usize,
    /// Lucas–Kanade window side, px (odd).
    pub window_px: i32,
    /// Pyramid levels above the image.
    pub levels: i32,
    /// Iterations per level.
    pub iterations: i32,
    /// A point whose LK error exceeds this is dropped.
    pub max_error: f32,
    /// Mesh only: the median displacement over the baseline aimed at, px.
    pub target_displacement_px: f64,
    /// Mesh only: the longest baseline, frames (1: consecutive frames). Corners always
    /// track consecutive frames.
    pub max_baseline_frames: usize,
    /// Mesh only: a point whose window on the pair's first frame has a smaller gradient
    /// than this (√λ_min, grey levels per pixel, [`super::texture`]) is blank: not
    /// tracked, reported in [`FlowField::blank_px`]. 0 tracks every point.
    pub min_texture_grey_px: f64,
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
            edge_cols: 0,
            window_px: 15,
            levels: 3,
            iterations: 20,
            max_error: 30.0,
            target_displacement_px: 2.0,
            max_baseline_frames: 1,
            min_texture_grey_px: 0.0,
        }
    }
}

impl FlowConfig {
    /// The settings for `cam_f`: a mesh over the middle 60 % of the width and 30 % of the
    /// height, where a frontal obstacle shows before the floor does (at 1 m above the floor
    /// and 4 m from a wall, the wall's foot is 14° below the optical axis), tracked over up
    /// to 8 frames (0.27 s at 30 Hz) when its flow is small; points with a gradient under
    /// 3 grey levels a pixel are blank (twice the sensor's noise on the rendered sky, below
    /// every textured wall nearer than 30 m).
    pub fn front() -> Self {
        Self {
            points: PointSource::Mesh,
            mesh_extent: [0.6, 0.3],
            max_baseline_frames: 8,
            min_texture_grey_px: 3.0,
            edge_cols: 2,
            ..Self::default()
        }
    }
}

impl FlowConfig {
    /// Checks every field; the error names it within `section` (`vision.down`, ...).
    pub fn validate(&self, section: &'static str) -> Result<(), ConfigError> {
        let counts = [
            ("max_features", f64::from(self.max_features), 1.0, 10_000.0),
            ("min_tracked", self.min_tracked as f64, 0.0, 10_000.0),
            ("mesh_cols", self.mesh_cols as f64, 1.0, 200.0),
            ("mesh_rows", self.mesh_rows as f64, 1.0, 200.0),
            ("edge_cols", self.edge_cols as f64, 0.0, 16.0),
            ("window_px", f64::from(self.window_px), 3.0, 101.0),
            ("levels", f64::from(self.levels), 0.0, 8.0),
            ("iterations", f64::from(self.iterations), 1.0, 1000.0),
            (
                "max_baseline_frames",
                self.max_baseline_frames as f64,
                1.0,
                64.0,
            ),
            ("quality_level", self.quality_level, f64::MIN_POSITIVE, 1.0),
            ("min_distance_px", self.min_distance_px, 0.0, 1000.0),
            ("min_texture_grey_px", self.min_texture_grey_px, 0.0, 255.0),
            (
                "mesh_extent[0]",
                self.mesh_extent[0],
                f64::MIN_POSITIVE,
                1.0,
            ),
            (
                "mesh_extent[1]",
                self.mesh_extent[1],
                f64::MIN_POSITIVE,
                1.0,
            ),
        ];
        for (field, value, min, max) in counts {
            within(section, field, value, min, max)?;
        }
        if self.window_px % 2 == 0 {
            return Err(ConfigError::NotOdd {
                section,
                field: "window_px",
                value: i64::from(self.window_px),
            });
        }
        positive(section, "max_error", f64::from(self.max_error))?;
        positive(
            section,
            "target_displacement_px",
            self.target_displacement_px,
        )
    }

    /// Reads `[vision.front]`: the fields given over [`FlowConfig::front`]'s.
    pub(super) fn deserialize_front<'de, D>(deserializer: D) -> Result<Self, D::Error>
    where
        D: serde::Deserializer<'de>,
    {
        use serde::de::Error;
        let given = serde_json::Map::<String, serde_json::Value>::deserialize(deserializer)?;
        let serde_json::Value::Object(mut fields) =
            serde_json::to_value(Self::front()).map_err(D::Error::custom)?
        else {
            return Err(D::Error::custom("the mesh's defaults are not a table"));
        };
        fields.extend(given);
        serde_json::from_value(serde_json::Value::Object(fields)).map_err(D::Error::custom)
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

/// The flow of one pair of frames, `dt_s` apart (consecutive frames, or the mesh's
/// baseline): each tracked point's position at the middle of its track, relative to the
/// principal point (x right, y down, px), and its mean flow over the pair, px/s.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowField {
    /// The later frame's capture time.
    pub t: SimTime,
    /// Time between the two frames, s.
    pub dt_s: f64,
    /// Points at mid-track, relative to the principal point, px.
    pub points_px: Vec<[f64; 2]>,
    /// Their flow, px/s.
    pub flow_px_s: Vec<[f64; 2]>,
    /// Mesh only: the edge columns' points ([`FlowConfig::edge_cols`]) at mid-track, px,
    /// apart from the mesh's.
    pub edge_points_px: Vec<[f64; 2]>,
    /// Their flow, px/s.
    pub edge_flow_px_s: Vec<[f64; 2]>,
    /// Mesh points left untracked as blank on the pair's first frame (a surface without
    /// texture, or the sky), relative to the principal point, px: seen, with no flow to
    /// measure.
    pub blank_px: Vec<[f64; 2]>,
}

/// A frame kept for the pairs that follow.
struct Kept {
    pyramid: Vector<Mat>,
    t: SimTime,
    /// Mesh: whether each mesh point has texture on this frame. Corners: empty.
    textured: Vec<bool>,
}

/// Tracks one camera's frames.
pub struct FlowTracker {
    config: FlowConfig,
    /// The last frames, oldest first: at most `max_baseline_frames` (at least one).
    frames: VecDeque<Kept>,
    size: (u16, u16),
    /// Corners: in the newest frame. Mesh: the mesh, laid on whichever frame starts a pair.
    points: Vector<Point2f>,
    /// The mesh's next baseline, frames.
    baseline_frames: usize,
}

impl std::fmt::Debug for FlowTracker {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FlowTracker")
            .field("config", &self.config)
            .field("frames", &self.frames.len())
            .field("points", &self.points.len())
            .field("baseline_frames", &self.baseline_frames)
            .finish()
    }
}

impl FlowTracker {
    /// A tracker with no frame yet. OpenCV is set to run on one thread (a setting of the
    /// process): its parallel loops would make corner detection and tracking differ from
    /// run to run, and lockstep runs must repeat exactly.
    pub fn new(config: FlowConfig) -> Self {
        if let Err(error) = opencv::core::set_num_threads(1) {
            tracing::warn!(%error, "OpenCV keeps its threads: runs may not repeat exactly");
        }
        Self {
            config,
            frames: VecDeque::new(),
            size: (0, 0),
            points: Vector::new(),
            baseline_frames: 1,
        }
    }

    /// Forgets the previous frames (after a gap: a flow across lost frames is not used).
    pub fn reset(&mut self) {
        self.frames.clear();
        self.baseline_frames = 1;
    }

    /// The baseline, frames, the next pair will span (once that many frames are kept).
    pub fn baseline_frames(&self) -> usize {
        self.baseline_frames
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
                // `mesh_extent` of the image around its centre, a window's side from the edges.
                let margin = f64::from(c.window_px);
                let (w, h) = (f64::from(width), f64::from(height));
                let half_x = (c.mesh_extent[0] * w / 2.0).min(w / 2.0 - margin);
                let half_y = (c.mesh_extent[1] * h / 2.0).min(h / 2.0 - margin);
                let at = |k: usize, n: usize, half: f64, size: f64| {
                    (size - 1.0) / 2.0 + half * (2.0 * (k as f64 + 0.5) / n as f64 - 1.0)
                };
                for row in 0..c.mesh_rows {
                    for col in 0..c.mesh_cols {
                        points.push(Point2f::new(
                            at(col, c.mesh_cols, half_x, w) as f32,
                            at(row, c.mesh_rows, half_y, h) as f32,
                        ));
                    }
                }
                // The edge columns, after the mesh: a window's side from each edge, inwards
                // at the mesh's spacing.
                let spacing = 2.0 * half_x / c.mesh_cols as f64;
                let edge = w / 2.0 - margin;
                for row in 0..c.mesh_rows {
                    for col in 0..c.edge_cols {
                        let x = edge - col as f64 * spacing;
                        for side in [-1.0, 1.0] {
                            points.push(Point2f::new(
                                ((w - 1.0) / 2.0 + side * x) as f32,
                                at(row, c.mesh_rows, half_y, h) as f32,
                            ));
                        }
                    }
                }
            }
        }
        Ok(points)
    }

    /// Takes the next frame; returns the flow since the frame the pair starts from (none
    /// for the first frame).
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
        if self.frames.is_empty() {
            self.points = self.choose_points(&image, frame.width, frame.height)?;
            self.size = size;
            let textured = self.textured(frame);
            self.frames.push_back(Kept {
                pyramid,
                t: frame.capture,
                textured,
            });
            return Ok(None);
        }
        if self.size != size {
            return Err(FlowError::SizeChanged {
                from: self.size,
                to: size,
            });
        }
        let mesh = self.config.points == PointSource::Mesh;
        let k = if mesh {
            self.baseline_frames.clamp(1, self.frames.len())
        } else {
            1
        };
        let start = &self.frames[self.frames.len() - k];
        let dt_s = frame.capture.saturating_since(start.t).as_secs_f64();
        let (cx, cy) = (
            f64::from(frame.intrinsics.cx_px),
            f64::from(frame.intrinsics.cy_px),
        );
        // The mesh's blank points on the pair's first frame are seen, not tracked; the edge
        // columns' (after the mesh's) are neither.
        let mesh_points = if mesh {
            self.config.mesh_cols * self.config.mesh_rows
        } else {
            usize::MAX
        };
        let mut blank_px = Vec::new();
        let mut tracked = Vector::<Point2f>::new();
        let mut on_edge = Vec::new();
        for (i, p) in self.points.iter().enumerate() {
            if start.textured.get(i).copied().unwrap_or(true) {
                tracked.push(p);
                on_edge.push(i >= mesh_points);
            } else if i < mesh_points {
                blank_px.push([f64::from(p.x) - cx, f64::from(p.y) - cy]);
            }
        }
        let mut next = Vector::<Point2f>::new();
        let mut status = Vector::<u8>::new();
        let mut error = Vector::<f32>::new();
        if !tracked.is_empty() {
            let criteria = TermCriteria::new(
                TermCriteria_Type::COUNT as i32 + TermCriteria_Type::EPS as i32,
                self.config.iterations,
                0.01,
            )?;
            opencv::video::calc_optical_flow_pyr_lk(
                &start.pyramid,
                &pyramid,
                &tracked,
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
        let mut field = FlowField {
            t: frame.capture,
            dt_s,
            points_px: Vec::new(),
            flow_px_s: Vec::new(),
            edge_points_px: Vec::new(),
            edge_flow_px_s: Vec::new(),
            blank_px,
        };
        let mut survivors = Vector::<Point2f>::new();
        let mut moved_px = Vec::new();
        for (i, &edge_point) in on_edge.iter().enumerate() {
            let (Ok(ok), Ok(err), Ok(p0), Ok(p1)) =
                (status.get(i), error.get(i), tracked.get(i), next.get(i))
            else {
                continue;
            };
            let inside = p1.x >= 0.0
                && p1.y >= 0.0
                && p1.x < f32::from(frame.width)
                && p1.y < f32::from(frame.height);
            if ok != 1 || err > self.config.max_error || !inside || dt_s <= 0.0 {
                continue;
            }
            let (p0x, p0y, dx, dy) = (
                f64::from(p0.x),
                f64::from(p0.y),
                f64::from(p1.x - p0.x),
                f64::from(p1.y - p0.y),
            );
            let (at_px, flow_px_s) = (
                [p0x + dx / 2.0 - cx, p0y + dy / 2.0 - cy],
                [dx / dt_s, dy / dt_s],
            );
            if edge_point {
                field.edge_points_px.push(at_px);
                field.edge_flow_px_s.push(flow_px_s);
                continue;
            }
            field.points_px.push(at_px);
            field.flow_px_s.push(flow_px_s);
            moved_px.push(dx.hypot(dy));
            survivors.push(p1);
        }
        if mesh {
            self.baseline_frames = self.next_baseline(&mut moved_px, k);
        } else if survivors.len() >= self.config.min_tracked {
            // Corners move on; a mesh stays where it is.
            self.points = survivors;
        } else {
            self.points = self.choose_points(&image, frame.width, frame.height)?;
        }
        let textured = self.textured(frame);
        self.frames.push_back(Kept {
            pyramid,
            t: frame.capture,
            textured,
        });
        while self.frames.len() > self.config.max_baseline_frames.max(1) {
            self.frames.pop_front();
        }
        Ok(Some(field))
    }

    /// Mesh: whether each mesh point has texture on `frame` ([`super::texture`]); corners
    /// (found where there is texture) and a test of 0: empty, every point tracked.
    fn textured(&self, frame: &CameraFrame) -> Vec<bool> {
        if self.config.points != PointSource::Mesh || self.config.min_texture_grey_px <= 0.0 {
            return Vec::new();
        }
        let window = self.config.window_px.max(1) as usize;
        self.points
            .iter()
            .map(|p| {
                let (x, y) = (p.x.round().max(0.0) as usize, p.y.round().max(0.0) as usize);
                min_gradient_grey_px(&frame.pixels, usize::from(frame.width), x, y, window)
                    >= self.config.min_texture_grey_px
            })
            .collect()
    }

    /// The frames the median point needs to move `target_displacement_px`, given how far
    /// the points moved over the last `k` frames; the longest baseline when nothing moved.
    fn next_baseline(&self, moved_px: &mut [f64], k: usize) -> usize {
        let longest = self.config.max_baseline_frames.max(1);
        if moved_px.is_empty() {
            return longest;
        }
        moved_px.sort_by(f64::total_cmp);
        let per_frame_px = moved_px[moved_px.len() / 2] / k as f64;
        let frames = (self.config.target_displacement_px / per_frame_px).ceil();
        if frames.is_finite() {
            (frames as usize).clamp(1, longest)
        } else {
            longest
        }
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
    fn the_mesh_covers_its_extent_and_is_reported_at_mid_track() {
        let mut t = FlowTracker::new(FlowConfig {
            max_baseline_frames: 1,
            edge_cols: 2,
            ..FlowConfig::front()
        });
        t.track(&frame(0, 0.0, 0.0)).unwrap();
        let a = t.track(&frame(50_000, 1.0, 0.0)).unwrap().unwrap();
        let b = t.track(&frame(100_000, 2.0, 0.0)).unwrap().unwrap();
        assert_eq!(a.points_px.len(), 12 * 9);
        // The same mesh each time, half the shift along: 12 × 9 over 60 % of the 160 px
        // width and 30 % of the 120 px height, cell centres at ±44 px and ±16 px.
        for (p, q) in a.points_px.iter().zip(&b.points_px) {
            assert!((p[0] - q[0]).abs() < 0.05 && (p[1] - q[1]).abs() < 0.05);
        }
        let (x, y): (Vec<f64>, Vec<f64>) = a.points_px.iter().map(|p| (p[0], p[1])).unzip();
        let range = |v: &[f64]| {
            let (lo, hi) = v
                .iter()
                .fold((f64::MAX, f64::MIN), |(l, h), &v| (l.min(v), h.max(v)));
            (lo, hi)
        };
        let ((x0, x1), (y0, y1)) = (range(&x), range(&y));
        assert!(
            (x0 + 43.5).abs() < 0.05 && (x1 - 44.5).abs() < 0.05,
            "{x0} {x1}"
        );
        assert!(
            (y0 + 16.0).abs() < 0.05 && (y1 - 16.0).abs() < 0.05,
            "{y0} {y1}"
        );
        assert!((mean(&b)[0] - 20.0).abs() < 0.5, "{:?}", mean(&b));
        // The edge columns apart, a window's side (15 px) from each edge and the mesh's
        // spacing (8 px) inwards, on the mesh's rows: at ±65 and ±57 px, as the image moves.
        assert_eq!(b.edge_points_px.len(), 2 * 2 * 9);
        for x_px in [-65.0, -57.0, 57.0, 65.0] {
            let column = b
                .edge_points_px
                .iter()
                .filter(|p| (p[0] - 0.5 - x_px).abs() < 0.05)
                .count();
            assert_eq!(column, 9, "{x_px}: {:?}", b.edge_points_px);
        }
        assert!(
            b.edge_flow_px_s
                .iter()
                .all(|f| (f[0] - 20.0).abs() < 0.5 && f[1].abs() < 0.5),
            "{:?}",
            b.edge_flow_px_s
        );
    }

    #[test]
    fn blank_mesh_points_are_seen_not_tracked() {
        // The right of the image blank (mid-grey, as the rendered sky): its mesh points give
        // no flow and are reported blank; with the test off, they are tracked (and drift).
        let blank_right = |f: CameraFrame| CameraFrame {
            pixels: f
                .pixels
                .iter()
                .enumerate()
                .map(|(i, &v)| if i % 160 >= 90 { 128 } else { v })
                .collect(),
            ..f
        };
        let field_with = |min_texture_grey_px: f64| {
            let mut t = FlowTracker::new(FlowConfig {
                max_baseline_frames: 1,
                min_texture_grey_px,
                ..FlowConfig::front()
            });
            t.track(&blank_right(frame(0, 0.0, 0.0))).unwrap();
            t.track(&blank_right(frame(50_000, 1.0, 0.0)))
                .unwrap()
                .unwrap()
        };
        let field = field_with(FlowConfig::front().min_texture_grey_px);
        assert!(!field.blank_px.is_empty());
        assert_eq!(field.points_px.len() + field.blank_px.len(), 12 * 9);
        // The blank begins at x = 90, 10.5 px right of the principal point (79.5): points
        // whose 15 px window reaches texture are tracked.
        assert!(
            field.blank_px.iter().all(|p| p[0] > 10.5),
            "{:?}",
            field.blank_px
        );
        assert!(field.points_px.iter().all(|p| p[0] < 10.5 + 8.0));
        assert!(field.blank_px.iter().any(|p| p[0] > 40.0));
        let field = field_with(0.0);
        assert!(field.blank_px.is_empty());
    }

    #[test]
    fn a_small_flow_is_tracked_over_more_frames() {
        let mut t = FlowTracker::new(FlowConfig::front());
        t.track(&frame(0, 0.0, 0.0)).unwrap();
        // 0.25 px a frame at 20 Hz (5 px/s): 8 frames make the 2 px aimed at.
        let mut last = None;
        for k in 1..=12u32 {
            last = t
                .track(&frame(u64::from(k) * 50_000, 0.25 * f64::from(k), 0.0))
                .unwrap();
        }
        let field = last.unwrap();
        assert_eq!(t.baseline_frames(), 8);
        assert!((field.dt_s - 0.4).abs() < 1e-9, "{}", field.dt_s);
        assert!((mean(&field)[0] - 5.0).abs() < 0.1, "{:?}", mean(&field));
        // 3 px a frame: the baseline shrinks back to consecutive frames within 3 pairs.
        let mut last = None;
        for k in 13..=16u32 {
            let shift = 3.0 + 3.0 * f64::from(k - 12);
            last = t.track(&frame(u64::from(k) * 50_000, shift, 0.0)).unwrap();
        }
        assert_eq!(t.baseline_frames(), 1);
        let field = last.unwrap();
        assert!((field.dt_s - 0.05).abs() < 1e-9, "{}", field.dt_s);
        assert!((mean(&field)[0] - 60.0).abs() < 1.0, "{:?}", mean(&field));
        // Corners always pair consecutive frames.
        assert_eq!(FlowConfig::default().max_baseline_frames, 1);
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
