//! Rays against the world: the image a camera sees, one ray per pixel centre, and the depth
//! of its optical axis.
//!
//! A ray meets the floor (z = 0), the ceiling (z = −`ceiling_height_m`) and the boxes (slab
//! test); the nearest hit is shaded with its surface's texture at the two world coordinates
//! in the face's plane (x, y on the floor, the ceiling and box tops; y, z or x, z on box
//! sides). A ray from inside a box sees the box's inner faces. A ray that meets nothing sees
//! mid-grey sky, which distant textures fade into, so every pixel is defined. Boxes wholly
//! outside the view are set aside once per frame, and those wholly outside a tile of 16×16
//! pixels once per tile, so that most rays test one box or none. The textures are read from
//! the renderer's texels ([`super::texels`]). A tile's row of 16 pixels is shaded at once, a
//! vector lane a pixel (`span.rs`); a single ray ([`cast_ray`], [`depth_along_axis`]) goes
//! through `first_hit`.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

use super::CameraError;
use super::pinhole::CameraModel;
use super::texels::TexelCache;
use super::vector_unit::VectorUnit;
use super::world::{World, slab_inverse};
use span::Span;

/// The grey of the sky, what a ray that meets nothing sees.
const SKY_LEVEL: u8 = 128;

/// What a ray met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// The floor, z = 0.
    Floor,
    /// The ceiling.
    Ceiling,
    /// The box of this index in [`World::boxes`].
    Box(usize),
}

/// Where a ray met the world.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance from the ray's origin, m.
    pub distance_m: f64,
    /// The point hit, world frame, m.
    pub point_m: Vector3<f64>,
    /// The surface hit.
    pub surface: Surface,
}

/// The nearest hit along `origin + t · direction`, in units of `direction`.
struct RayHit {
    t: f64,
    surface: Surface,
}

/// The nearest surface along the ray `origin_m + t · direction`, t > 0, among the floor,
/// the ceiling and the boxes of `world.boxes` at `candidates`, for a finite `origin_m` (the
/// callers check it). One ray at a time; a frame's rays go through [`span`], lanes at a time.
fn first_hit(
    world: &World,
    candidates: &[usize],
    origin_m: &Vector3<f64>,
    direction: &Vector3<f64>,
) -> Option<RayHit> {
    let reciprocal_z = 1.0 / direction.z;
    let mut best = RayHit {
        t: f64::INFINITY,
        surface: Surface::Floor,
    };
    // Infinite for a level ray, NaN for one along the plane: neither is below best.t.
    let floor_t = -origin_m.z * reciprocal_z;
    if floor_t > 0.0 && floor_t < best.t {
        best.t = floor_t;
    }
    if let Some(height_m) = world.ceiling_height_m {
        let t = (-height_m - origin_m.z) * reciprocal_z;
        if t > 0.0 && t < best.t {
            (best.t, best.surface) = (t, Surface::Ceiling);
        }
    }
    if !candidates.is_empty() {
        let inverse = direction.map(|c| slab_inverse(1.0 / c));
        for &i in candidates {
            if let Some(b) = world.boxes.get(i) {
                let (t, _) = b.ray_hit(origin_m, &inverse);
                if t < best.t {
                    (best.t, best.surface) = (t, Surface::Box(i));
                }
            }
        }
    }
    (best.t < f64::INFINITY).then_some(best)
}

/// The first surface along a ray from `origin_m` in `direction` (any length); `None` if the
/// ray meets nothing or the direction is zero or not finite.
pub fn cast_ray(world: &World, origin_m: Vector3<f64>, direction: Vector3<f64>) -> Option<Hit> {
    let unit = direction.try_normalize(0.0)?;
    first_hit_of_any(world, &origin_m, &unit).map(|hit| Hit {
        distance_m: hit.t,
        point_m: origin_m + unit * hit.t,
        surface: hit.surface,
    })
}

/// Distance along the camera's optical axis to the first surface, m (ground truth for the
/// vision); `None` if the axis meets nothing.
pub fn depth_along_axis(
    world: &World,
    camera: &CameraModel,
    position_m: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
) -> Option<f64> {
    let axis = attitude * (camera.body_from_camera() * Vector3::z());
    first_hit_of_any(world, &position_m, &axis).map(|hit| hit.t)
}

/// [`first_hit`] among all the boxes, from any origin: a single ray, not a frame's.
fn first_hit_of_any(
    world: &World,
    origin_m: &Vector3<f64>,
    direction: &Vector3<f64>,
) -> Option<RayHit> {
    if !finite(origin_m) {
        return None;
    }
    let all: Vec<usize> = (0..world.boxes.len()).collect();
    first_hit(world, &all, origin_m, direction)
}

/// Whether every coordinate of `point_m` is finite (a ray from elsewhere meets nothing).
fn finite(point_m: &Vector3<f64>) -> bool {
    point_m.iter().all(|c| c.is_finite())
}

/// The texture seed of every surface of a world: floor, ceiling, and each box's six faces.
struct Seeds {
    floor: u64,
    ceiling: u64,
    /// Per box, per face (2 · axis + at max).
    faces: Vec<[u64; 6]>,
}

impl Seeds {
    fn of(world: &World) -> Self {
        Self {
            floor: world.floor_seed(),
            ceiling: world.ceiling_seed(),
            faces: (0..world.boxes.len())
                .map(|i| std::array::from_fn(|face| world.face_seed(i, face / 2, face % 2 == 1)))
                .collect(),
        }
    }

    /// The seed of the face of box `i` hit through its sides normal to `axis` by a ray whose
    /// direction along `axis` is `along_axis`, from inside the box or not.
    #[inline(always)]
    fn of_face(&self, i: usize, axis: usize, along_axis: f64, inside: bool) -> u64 {
        // Entering, the face hit is at min_m when moving towards +axis; leaving, at max_m.
        let at_max = (along_axis > 0.0) == inside;
        self.faces[i][2 * axis + usize::from(at_max)]
    }
}

/// A brightness in [0, 1] as a grey level, rounded to nearest (`round` is a libm call on
/// baseline x86-64).
fn grey_level(brightness: f64) -> u8 {
    (brightness * 255.0 + 0.5) as u8
}

/// The rays through a camera's pixel centres, world frame, each with camera-frame z
/// component 1 (so that a hit's t is its depth): the ray of pixel (i, j) is row(j) + i · the
/// step from one column to the next, three multiply-adds a pixel.
struct Rays {
    /// Pixel (0, 0)'s.
    first: Vector3<f64>,
    per_column: Vector3<f64>,
    per_row: Vector3<f64>,
}

impl Rays {
    fn new(camera: &CameraModel, world_from_camera: &Matrix3<f64>) -> Self {
        let per_focal_px = 1.0 / camera.focal_px();
        let (cx, cy) = camera.principal_point_px();
        Self {
            first: world_from_camera * Vector3::new(-cx * per_focal_px, -cy * per_focal_px, 1.0),
            per_column: world_from_camera.column(0) * per_focal_px,
            per_row: world_from_camera.column(1) * per_focal_px,
        }
    }

    /// The ray of row `j`'s first pixel.
    fn row(&self, j: usize) -> Vector3<f64> {
        self.first + self.per_row * j as f64
    }
}

/// Pixels along a side of the square tiles whose boxes are sorted out together.
const TILE_PX: usize = 16;

/// Renders camera images, keeping the textures' texels from one frame to the next (a
/// renderer per camera: each sees mostly what it saw a frame before).
#[derive(Debug, Clone, Default)]
pub struct Renderer {
    texels: TexelCache,
}

impl Renderer {
    /// Renders the ideal image of `camera` on the vehicle at `position_m` (world, m) with
    /// body→world `attitude` into `pixels`, row-major, width × height bytes. The image
    /// depends on nothing but the arguments.
    pub fn render(
        &mut self,
        world: &World,
        camera: &CameraModel,
        position_m: Vector3<f64>,
        attitude: UnitQuaternion<f64>,
        pixels: &mut [u8],
    ) -> Result<(), CameraError> {
        let vector_unit = VectorUnit::detected();
        self.render_on(vector_unit, world, camera, position_m, attitude, pixels)
    }

    /// [`Renderer::render`] with the lanes on `vector_unit` (the image is the same on each).
    fn render_on(
        &mut self,
        vector_unit: VectorUnit,
        world: &World,
        camera: &CameraModel,
        position_m: Vector3<f64>,
        attitude: UnitQuaternion<f64>,
        pixels: &mut [u8],
    ) -> Result<(), CameraError> {
        camera.validate()?;
        let (width, height) = (usize::from(camera.width), usize::from(camera.height));
        if pixels.len() != width * height {
            return Err(CameraError::BufferSize {
                width: camera.width,
                height: camera.height,
                expected: width * height,
                found: pixels.len(),
            });
        }
        if !finite(&position_m) {
            pixels.fill(SKY_LEVEL);
            self.texels.end_frame();
            return Ok(());
        }
        let per_focal_px = 1.0 / camera.focal_px();
        let (cx, cy) = camera.principal_point_px();
        let world_from_camera =
            (attitude.to_rotation_matrix() * camera.body_from_camera()).into_inner();
        let normalised = |px: usize, centre: f64| (px as f64 - centre) * per_focal_px;
        let corners = visible_corners(world, camera, &position_m, &world_from_camera);
        let seeds = Seeds::of(world);
        let rays = Rays::new(camera, &world_from_camera);
        let frame = span::Frame {
            world,
            seeds: &seeds,
            origin_m: position_m,
            per_column: rays.per_column,
            per_focal_px,
            vector_unit,
        };
        let mut span = Span::default();
        let mut candidates = Vec::with_capacity(corners.len());
        for (band, rows) in pixels.chunks_mut(TILE_PX * width).enumerate() {
            let (row_0, rows_here) = (band * TILE_PX, rows.len() / width);
            let y_range = (normalised(row_0, cy), normalised(row_0 + rows_here - 1, cy));
            for column_0 in (0..width).step_by(TILE_PX) {
                let column_end = (column_0 + TILE_PX).min(width);
                let x_range = (normalised(column_0, cx), normalised(column_end - 1, cx));
                candidates.clear();
                candidates.extend(
                    corners
                        .iter()
                        .filter(|(_, c)| in_tile(c, x_range, y_range))
                        .map(|(i, _)| *i),
                );
                for (r, row) in rows.chunks_exact_mut(width).enumerate() {
                    let row = span::Row {
                        ray: rays.row(row_0 + r),
                        column_0,
                        candidates: &candidates,
                        pixels: &mut row[column_0..column_end],
                    };
                    span.shade(&frame, &mut self.texels, row);
                }
            }
        }
        self.texels.end_frame();
        Ok(())
    }
}

/// Renders one image with a renderer of its own (see [`Renderer::render`]): it computes
/// every texel it reads, which a renderer kept from frame to frame mostly reads back.
pub fn render(
    world: &World,
    camera: &CameraModel,
    position_m: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
    pixels: &mut [u8],
) -> Result<(), CameraError> {
    Renderer::default().render(world, camera, position_m, attitude, pixels)
}

/// The boxes that may appear in the image, each with its corners in the camera frame
/// relative to the camera: all but those wholly behind the camera or wholly beyond one edge
/// of the pixel centres (the whole image as one tile, [`in_tile`]).
fn visible_corners(
    world: &World,
    camera: &CameraModel,
    position_m: &Vector3<f64>,
    world_from_camera: &Matrix3<f64>,
) -> Vec<(usize, [Vector3<f64>; 8])> {
    let per_focal_px = 1.0 / camera.focal_px();
    let (cx, cy) = camera.principal_point_px();
    let x_range = (
        -cx * per_focal_px,
        (f64::from(camera.width) - 1.0 - cx) * per_focal_px,
    );
    let y_range = (
        -cy * per_focal_px,
        (f64::from(camera.height) - 1.0 - cy) * per_focal_px,
    );
    let camera_from_world = world_from_camera.transpose();
    world
        .boxes
        .iter()
        .map(|b| b.corners().map(|c| camera_from_world * (c - position_m)))
        .enumerate()
        .filter(|(_, corners)| {
            corners.iter().any(|c| c.z > 0.0) && in_tile(corners, x_range, y_range)
        })
        .collect()
}

/// Slack on a tile's edges, in x / z and y / z: far above the rounding of a ray.
const TILE_SLACK: f64 = 1e-6;

/// Whether a box with `corners` (camera frame) may meet a ray through a pixel centre
/// (x, y, 1) with x, y in the ranges: not wholly beyond one of the four planes through the
/// camera centre and the ranges' edges (a box is the hull of its corners).
fn in_tile(corners: &[Vector3<f64>; 8], x_range: (f64, f64), y_range: (f64, f64)) -> bool {
    let (x0, x1) = (x_range.0 - TILE_SLACK, x_range.1 + TILE_SLACK);
    let (y0, y1) = (y_range.0 - TILE_SLACK, y_range.1 + TILE_SLACK);
    !(corners.iter().all(|c| c.x < x0 * c.z)
        || corners.iter().all(|c| c.x > x1 * c.z)
        || corners.iter().all(|c| c.y < y0 * c.z)
        || corners.iter().all(|c| c.y > y1 * c.z))
}

mod span;

#[cfg(test)]
pub(super) mod tests;
