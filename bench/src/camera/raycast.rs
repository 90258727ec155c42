//! Rays against the world: the image a camera sees, one ray per pixel centre, the depth of
//! its optical axis, and the sensor's exposure gain and noise.
//!
//! A ray meets the floor (z = 0), the ceiling (z = −`ceiling_height_m`) and the boxes (slab
//! test); the nearest hit is shaded with its surface's texture at the two world coordinates
//! in the face's plane (x, y on the floor, the ceiling and box tops; y, z or x, z on box
//! sides). A ray from inside a box sees the box's inner faces. A ray that meets nothing sees
//! mid-grey sky, which distant textures fade into, so every pixel is defined. Boxes wholly
//! outside the view are set aside once per frame.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use super::pinhole::CameraModel;
use super::texture::{Sampler, Texture};
use super::world::{World, slab_inverse};
use super::{CameraError, non_negative, positive};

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
    /// The world axis normal to the face hit.
    axis: usize,
    /// For a box, the face at `max_m` along `axis`.
    at_max: bool,
}

/// The nearest surface along the ray `origin_m + t · direction`, t > 0, among the floor,
/// the ceiling and the boxes of `world.boxes` at `candidates`; and the slab inverse of the
/// direction.
fn first_hit(
    world: &World,
    candidates: &[usize],
    origin_m: &Vector3<f64>,
    direction: &Vector3<f64>,
) -> Option<(RayHit, Vector3<f64>)> {
    if !origin_m.iter().all(|c| c.is_finite()) {
        return None;
    }
    let reciprocal = direction.map(|c| 1.0 / c);
    let mut best = RayHit {
        t: f64::INFINITY,
        surface: Surface::Floor,
        axis: 2,
        at_max: false,
    };
    // Infinite for a level ray, NaN for one along the plane: neither is below best.t.
    let floor_t = -origin_m.z * reciprocal.z;
    if floor_t > 0.0 && floor_t < best.t {
        best.t = floor_t;
    }
    if let Some(height_m) = world.ceiling_height_m {
        let t = (-height_m - origin_m.z) * reciprocal.z;
        if t > 0.0 && t < best.t {
            (best.t, best.surface) = (t, Surface::Ceiling);
        }
    }
    let inverse = reciprocal.map(slab_inverse);
    let mut inside_best = false;
    for &i in candidates {
        if let Some((t, inside)) = world
            .boxes
            .get(i)
            .and_then(|b| b.ray_hit(origin_m, &inverse))
            && t < best.t
        {
            (best.t, best.surface, inside_best) = (t, Surface::Box(i), inside);
        }
    }
    if let Surface::Box(i) = best.surface
        && let Some(b) = world.boxes.get(i)
    {
        best.axis = b.hit_axis(origin_m, &inverse, inside_best);
        // Entering, the face hit is at min_m when moving towards +axis; leaving, at max_m.
        best.at_max = (direction[best.axis] > 0.0) == inside_best;
    }
    (best.t < f64::INFINITY).then_some((best, inverse))
}

/// The first surface along a ray from `origin_m` in `direction` (any length); `None` if the
/// ray meets nothing or the direction is zero or not finite.
pub fn cast_ray(world: &World, origin_m: Vector3<f64>, direction: Vector3<f64>) -> Option<Hit> {
    let unit = direction.try_normalize(0.0)?;
    let all: Vec<usize> = (0..world.boxes.len()).collect();
    first_hit(world, &all, &origin_m, &unit).map(|(hit, _)| Hit {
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
    let all: Vec<usize> = (0..world.boxes.len()).collect();
    first_hit(world, &all, &position_m, &axis).map(|(hit, _)| hit.t)
}

/// The grey level seen along `direction`, a ray whose camera-frame z component is 1 (so the
/// hit's t is its depth), from a camera whose focal length is 1 / `per_focal_px`.
fn shade(
    world: &World,
    visible: &[usize],
    origin_m: &Vector3<f64>,
    direction: &Vector3<f64>,
    per_focal_px: f64,
    sampler: &mut Sampler,
) -> u8 {
    let Some((hit, inverse)) = first_hit(world, visible, origin_m, direction) else {
        return SKY_LEVEL;
    };
    let point = origin_m + direction * hit.t;
    let (s_m, t_m) = match hit.axis {
        0 => (point.y, point.z),
        1 => (point.x, point.z),
        _ => (point.x, point.y),
    };
    let seed = match hit.surface {
        Surface::Floor => world.floor_seed(),
        Surface::Ceiling => world.ceiling_seed(),
        Surface::Box(i) => world.face_seed(i, hit.axis, hit.at_max),
    };
    // A pixel spans depth / f on a fronto-parallel surface, stretched by 1 / cos(incidence)
    // on a slanted one (the face's normal is the axis, and |direction| · cos = |direction_axis|).
    let slant = inverse[hit.axis].abs().max(1.0);
    let footprint_m = hit.t * per_focal_px * slant;
    let brightness = sampler.brightness(Texture::new(seed), s_m, t_m, footprint_m);
    // Rounded to nearest (`round` is a libm call on baseline x86-64).
    (brightness * 255.0 + 0.5) as u8
}

/// Renders the ideal image of `camera` on the vehicle at `position_m` (world, m) with body→world
/// `attitude` into `pixels`, row-major, width × height bytes.
pub fn render(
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
    let per_focal_px = 1.0 / camera.focal_px();
    let (cx, cy) = camera.principal_point_px();
    let world_from_camera =
        (attitude.to_rotation_matrix() * camera.body_from_camera()).into_inner();
    let visible = visible_boxes(world, camera, &position_m, &world_from_camera);
    // Rows in interleaved bands, one band a thread (the rows that see boxes and those that
    // see the floor are shared out alike); each pixel depends on nothing but its ray, so the
    // image is the same however many threads render it.
    let threads = render_threads();
    let band_rows = BAND_ROWS.min(height.div_ceil(threads)).max(1);
    let bands: Vec<(usize, &mut [u8])> = pixels.chunks_mut(band_rows * width).enumerate().collect();
    let mut shares: Vec<Vec<(usize, &mut [u8])>> = (0..threads).map(|_| Vec::new()).collect();
    for (k, band) in bands {
        shares[k % threads].push((k, band));
    }
    let render_share = |share: Vec<(usize, &mut [u8])>| {
        let mut sampler = Sampler::default();
        for (k, band) in share {
            for (r, row) in band.chunks_exact_mut(width).enumerate() {
                let y = ((k * band_rows + r) as f64 - cy) * per_focal_px;
                for (i, pixel) in row.iter_mut().enumerate() {
                    let x = (i as f64 - cx) * per_focal_px;
                    let direction = world_from_camera * Vector3::new(x, y, 1.0);
                    *pixel = shade(
                        world,
                        &visible,
                        &position_m,
                        &direction,
                        per_focal_px,
                        &mut sampler,
                    );
                }
            }
        }
    };
    std::thread::scope(|scope| {
        let mut shares = shares.into_iter();
        let mine = shares.next();
        let others: Vec<_> = shares.map(|s| scope.spawn(|| render_share(s))).collect();
        if let Some(share) = mine {
            render_share(share);
        }
        for other in others {
            other
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        }
    });
    Ok(())
}

/// Rows of a band: a thread renders every n-th band.
const BAND_ROWS: usize = 8;

/// The threads a frame is rendered on: the machine's cores, at most 8.
fn render_threads() -> usize {
    static THREADS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    *THREADS.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(8)))
}

/// The indices of the boxes that may appear in the image: all but those wholly behind the
/// camera or wholly beyond one edge of the image (outside one plane of the view frustum).
fn visible_boxes(
    world: &World,
    camera: &CameraModel,
    position_m: &Vector3<f64>,
    world_from_camera: &Matrix3<f64>,
) -> Vec<usize> {
    let per_focal_px = 1.0 / camera.focal_px();
    let (cx, cy) = camera.principal_point_px();
    // The image's edges (not its outer pixel centres), as x / z and y / z.
    let x_range = (
        (-0.5 - cx) * per_focal_px,
        (f64::from(camera.width) - 0.5 - cx) * per_focal_px,
    );
    let y_range = (
        (-0.5 - cy) * per_focal_px,
        (f64::from(camera.height) - 0.5 - cy) * per_focal_px,
    );
    // Inward normals of the frustum's planes through the camera centre, world frame.
    let planes = [
        Vector3::z(),
        Vector3::new(1.0, 0.0, -x_range.0),
        Vector3::new(-1.0, 0.0, x_range.1),
        Vector3::new(0.0, 1.0, -y_range.0),
        Vector3::new(0.0, -1.0, y_range.1),
    ]
    .map(|n| world_from_camera * n);
    world
        .boxes
        .iter()
        .enumerate()
        .filter(|(_, b)| {
            let corners: [Vector3<f64>; 8] = std::array::from_fn(|k| {
                let pick = |axis: usize| {
                    if k >> axis & 1 == 0 {
                        b.min_m[axis]
                    } else {
                        b.max_m[axis]
                    }
                };
                Vector3::new(pick(0), pick(1), pick(2)) - position_m
            });
            !planes
                .iter()
                .any(|n| corners.iter().all(|c| n.dot(c) < 0.0))
        })
        .map(|(i, _)| i)
        .collect()
}

/// The sensor between the ideal image and the frame: gain, then Gaussian noise.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RenderConfig {
    /// 1σ of the additive Gaussian noise, grey levels. Default 0.
    pub noise_sigma: f64,
    /// Factor on every grey level, before the noise. Default 1.
    pub exposure_gain: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            noise_sigma: 0.0,
            exposure_gain: 1.0,
        }
    }
}

impl RenderConfig {
    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), CameraError> {
        non_negative("noise_sigma", self.noise_sigma)?;
        positive("exposure_gain", self.exposure_gain)
    }

    /// Applies the gain and the noise to a rendered image, rounding and saturating at 0 and
    /// 255. The noise is drawn from `seed` and `frame` alone: the same pair, the same noise.
    pub fn apply(&self, pixels: &mut [u8], seed: u64, frame: u64) -> Result<(), CameraError> {
        self.validate()?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(frame);
        for pixel in pixels.iter_mut() {
            let mut level = f64::from(*pixel) * self.exposure_gain;
            if self.noise_sigma > 0.0 {
                level += self.noise_sigma * rng.sample::<f64, _>(StandardNormal);
            }
            *pixel = (level.clamp(0.0, 255.0) + 0.5) as u8;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests;
