//! A row of a tile's pixels shaded together, a lane a pixel: the rays, their hits and where
//! they fall among the texels computed lane by lane over arrays of fixed length, the texels
//! fetched pixel by pixel (a tile of texels a lookup), then blended lane by lane again.
//!
//! Each lane does what [`super::first_hit`] and [`TexelCache::brightness`] do for one ray,
//! operation for operation, so the image is the same bit for bit; only the order of the work
//! differs. Each step is a loop of its own, short and without branches (selections instead),
//! which the compiler turns into vector instructions: four lanes at once with AVX2, eight
//! with AVX-512 ([`VectorUnit`]). Fused into one loop a lane, the steps stayed scalar code
//! (callgrind: the placing alone took 123 instructions a pixel, split 39).

use nalgebra::Vector3;

use super::super::texels::{LEVELS, TexelCache, TexelPair, TexelPlace, level_of};
use super::super::vector_unit::VectorUnit;
use super::super::world::{World, slab_inverse};
use super::{SKY_LEVEL, Seeds, grey_level};

/// Pixels shaded together: a tile's width.
pub(super) const LANES: usize = super::TILE_PX;

/// A lane's surface code for the floor; a box's is its index in [`World::boxes`].
const FLOOR: u64 = u64::MAX;

/// A lane's surface code for the ceiling.
const CEILING: u64 = u64::MAX - 1;

/// Where the lanes fall among the texels of the level they read, a field an array
/// ([`TexelPlace`]), and the texels there.
#[derive(Clone, Copy)]
struct Places {
    u: [i64; LANES],
    v: [i64; LANES],
    fraction_u: [f64; LANES],
    fraction_v: [f64; LANES],
    /// The texels, each with the next level at its point.
    texels: [TexelPair; LANES],
}

impl Places {
    const ZERO: Self = Self {
        u: [0; LANES],
        v: [0; LANES],
        fraction_u: [0.0; LANES],
        fraction_v: [0.0; LANES],
        texels: [TexelPair([0; 2]); LANES],
    };

    /// Every lane's place among the texels of its level in `levels`, at its point (`s_m`,
    /// `t_m`).
    #[inline(always)]
    fn set(&mut self, levels: &[usize; LANES], s_m: &[f64; LANES], t_m: &[f64; LANES]) {
        for k in 0..LANES {
            let place = TexelPlace::of(levels[k], s_m[k], t_m[k]);
            (self.u[k], self.v[k]) = (place.u, place.v);
            (self.fraction_u[k], self.fraction_v[k]) = (place.fraction_u, place.fraction_v);
        }
    }

    /// Lane `k`'s place.
    #[inline(always)]
    fn place(&self, k: usize) -> TexelPlace {
        TexelPlace {
            u: self.u[k],
            v: self.v[k],
            fraction_u: self.fraction_u[k],
            fraction_v: self.fraction_v[k],
        }
    }
}

/// The lanes' rays and what they meet, a field an array (a lane a pixel).
pub(super) struct Span {
    /// The rays, world frame, camera-frame z component 1.
    direction: [[f64; LANES]; 3],
    /// The directions' reciprocals through [`slab_inverse`].
    inverse: [[f64; LANES]; 3],
    /// Distance to the nearest hit in units of the direction; infinite for none.
    t: [f64; LANES],
    /// The surface hit: [`FLOOR`], [`CEILING`] or a box's index.
    surface: [u64; LANES],
    /// The world axis normal to the face hit.
    axis: [u64; LANES],
    /// For a box, whether the ray starts inside it.
    inside: [bool; LANES],
    /// The level each pixel reads and the weight of the next.
    level: [usize; LANES],
    blend: [f64; LANES],
    /// Where each pixel falls among its level's texels.
    places: Places,
}

impl Default for Span {
    fn default() -> Self {
        Self {
            direction: [[0.0; LANES]; 3],
            inverse: [[0.0; LANES]; 3],
            t: [0.0; LANES],
            surface: [FLOOR; LANES],
            axis: [2; LANES],
            inside: [false; LANES],
            level: [0; LANES],
            blend: [0.0; LANES],
            places: Places::ZERO,
        }
    }
}

/// What stays the same for every span of a frame.
pub(super) struct Frame<'a> {
    pub(super) world: &'a World,
    pub(super) seeds: &'a Seeds,
    pub(super) origin_m: Vector3<f64>,
    /// The ray of a row's pixel i is the row's + i · `per_column`.
    pub(super) per_column: Vector3<f64>,
    pub(super) per_focal_px: f64,
    pub(super) vector_unit: VectorUnit,
}

/// A tile's row of pixels to shade.
pub(super) struct Row<'a> {
    /// The ray of the image row's first pixel.
    pub(super) ray: Vector3<f64>,
    /// The column of the first of `pixels`.
    pub(super) column_0: usize,
    /// The boxes the tile may see.
    pub(super) candidates: &'a [usize],
    /// At most [`LANES`].
    pub(super) pixels: &'a mut [u8],
}

impl Span {
    /// Shades `row`'s pixels, on the vector unit of `frame`.
    pub(super) fn shade(&mut self, frame: &Frame, texels: &mut TexelCache, row: Row) {
        #[cfg(target_arch = "x86_64")]
        if frame.vector_unit.is_avx512() {
            // SAFETY: only detection gives AVX-512, and only on a CPU that has it.
            return unsafe { self.shade_avx512(frame, texels, row) };
        }
        #[cfg(target_arch = "x86_64")]
        if frame.vector_unit.is_avx2() {
            // SAFETY: only detection gives AVX2, and only on a CPU that has it.
            return unsafe { self.shade_avx2(frame, texels, row) };
        }
        self.shade_lanes(frame, texels, row)
    }

    /// [`Span::shade`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn shade_avx2(&mut self, frame: &Frame, texels: &mut TexelCache, row: Row) {
        self.shade_lanes(frame, texels, row)
    }

    /// [`Span::shade`] compiled for AVX-512.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq,avx512vl,avx512bw")]
    fn shade_avx512(&mut self, frame: &Frame, texels: &mut TexelCache, row: Row) {
        self.shade_lanes(frame, texels, row)
    }

    /// The four steps of [`Span::shade`], inlined into each vector unit's copy.
    #[inline(always)]
    fn shade_lanes(&mut self, frame: &Frame, texels: &mut TexelCache, row: Row) {
        self.cast(frame, row.candidates, &row.ray, row.column_0);
        self.place(frame);
        self.fetch(frame.seeds, texels, row.pixels.len());
        self.blend_into(row.pixels);
    }

    /// The rays and their nearest hits (as [`super::first_hit`] finds one ray's), with the
    /// face a box's hit is on.
    #[inline(always)]
    fn cast(&mut self, frame: &Frame, candidates: &[usize], row: &Vector3<f64>, column_0: usize) {
        let origin = &frame.origin_m;
        for axis in 0..3 {
            for k in 0..LANES {
                let column = (column_0 + k) as f64;
                self.direction[axis][k] = row[axis] + frame.per_column[axis] * column;
            }
        }
        let ceiling_m = frame.world.ceiling_height_m;
        for k in 0..LANES {
            let reciprocal_z = 1.0 / self.direction[2][k];
            let mut t = f64::INFINITY;
            let mut surface = FLOOR;
            let floor_t = -origin.z * reciprocal_z;
            if floor_t > 0.0 && floor_t < t {
                t = floor_t;
            }
            if let Some(height_m) = ceiling_m {
                let ceiling_t = (-height_m - origin.z) * reciprocal_z;
                if ceiling_t > 0.0 && ceiling_t < t {
                    (t, surface) = (ceiling_t, CEILING);
                }
            }
            self.t[k] = t;
            self.surface[k] = surface;
            self.axis[k] = 2;
            self.inside[k] = false;
            self.inverse[2][k] = slab_inverse(reciprocal_z);
        }
        if candidates.is_empty() {
            return;
        }
        for axis in 0..2 {
            for k in 0..LANES {
                self.inverse[axis][k] = slab_inverse(1.0 / self.direction[axis][k]);
            }
        }
        for &i in candidates {
            let Some(b) = frame.world.boxes.get(i) else {
                continue;
            };
            for k in 0..LANES {
                let inverse =
                    Vector3::new(self.inverse[0][k], self.inverse[1][k], self.inverse[2][k]);
                let (t, inside) = b.ray_hit(origin, &inverse);
                let axis = b.hit_axis(origin, &inverse, inside) as u64;
                let nearer = t < self.t[k];
                self.t[k] = if nearer { t } else { self.t[k] };
                self.surface[k] = if nearer { i as u64 } else { self.surface[k] };
                self.axis[k] = if nearer { axis } else { self.axis[k] };
                self.inside[k] = if nearer { inside } else { self.inside[k] };
            }
        }
    }

    /// Where each hit falls on its face and among the texels of the level its footprint
    /// reads and the next (as [`TexelCache::brightness`] places one point).
    #[inline(always)]
    fn place(&mut self, frame: &Frame) {
        let origin = &frame.origin_m;
        let (mut s_m, mut t_m, mut footprint_m) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
        for k in 0..LANES {
            let (axis, t) = (self.axis[k], self.t[k]);
            let x = origin.x + self.direction[0][k] * t;
            let y = origin.y + self.direction[1][k] * t;
            let z = origin.z + self.direction[2][k] * t;
            s_m[k] = if axis == 0 { y } else { x };
            t_m[k] = if axis == 2 { y } else { z };
            // The reciprocal along the face's normal: 1 / direction.z but on a box's side.
            let (r_x, r_y, r_z) = (self.inverse[0][k], self.inverse[1][k], self.inverse[2][k]);
            let reciprocal = if axis == 0 {
                r_x
            } else if axis == 1 {
                r_y
            } else {
                r_z
            };
            footprint_m[k] = t * frame.per_focal_px * reciprocal.abs().max(1.0);
        }
        for (k, footprint_m) in footprint_m.into_iter().enumerate() {
            (self.level[k], self.blend[k]) = level_of(footprint_m);
        }
        let levels = self.level.map(|level| level.min(LEVELS - 1));
        self.places.set(&levels, &s_m, &t_m);
    }

    /// The texels of the first `n` lanes, each with the next level at its point.
    #[inline(always)]
    fn fetch(&mut self, seeds: &Seeds, texels: &mut TexelCache, n: usize) {
        for k in 0..n.min(LANES) {
            let level = self.level[k];
            if self.t[k] == f64::INFINITY || level >= LEVELS {
                continue;
            }
            let seed = match self.surface[k] {
                FLOOR => seeds.floor,
                CEILING => seeds.ceiling,
                i => {
                    let axis = self.axis[k] as usize;
                    seeds.of_face(i as usize, axis, self.direction[axis][k], self.inside[k])
                }
            };
            let places = &mut self.places;
            places.texels[k] = texels.corners(seed, level, places.u[k], places.v[k]);
        }
    }

    /// The grey levels of the lanes into `pixels` (one a lane, from the first).
    #[inline(always)]
    fn blend_into(&self, pixels: &mut [u8]) {
        let (mut fine, mut coarse) = ([0.0; LANES], [0.0; LANES]);
        for (k, fine) in fine.iter_mut().enumerate() {
            *fine = self.places.place(k).blend(self.places.texels[k].fine());
        }
        for (k, coarse) in coarse.iter_mut().enumerate() {
            *coarse = self.places.place(k).blend(self.places.texels[k].coarse());
        }
        let mut grey = [SKY_LEVEL; LANES];
        for (k, grey) in grey.iter_mut().enumerate() {
            let brightness = TexelPair::blend(self.level[k], self.blend[k], fine[k], coarse[k]);
            *grey = if self.t[k] != f64::INFINITY {
                grey_level(brightness)
            } else {
                SKY_LEVEL
            };
        }
        pixels.copy_from_slice(&grey[..pixels.len()]);
    }
}
