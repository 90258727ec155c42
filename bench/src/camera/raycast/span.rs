//! A row of a tile's pixels shaded together, a lane a pixel: the rays, their hits, their
//! footprints' taps ([`Taps`]) and where each tap falls among the texels computed lane by
//! lane over arrays of fixed length, the texels fetched pixel by pixel (a tile of texels a
//! lookup), then blended and summed lane by lane again, a tap at a time.
//!
//! Each lane does what [`super::first_hit`], [`Taps::of`] and [`TexelCache::brightness`] on
//! each tap do for one ray, operation for operation, so the image is the same bit for bit; only the order of the work
//! differs. Each step is a loop of its own, short and without branches (selections instead),
//! which the compiler turns into vector instructions: four lanes at once with AVX2, eight
//! with AVX-512 ([`VectorUnit`]). Fused into one loop a lane, the steps stayed scalar code
//! (callgrind: the placing alone took 123 instructions a pixel, split 39).

use nalgebra::Vector3;

use super::super::footprint::Taps;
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
    /// Where each hit falls on its face, (s, t), m.
    centre_m: [[f64; LANES]; 2],
    /// The taps each pixel reads ([`Taps`]): their number and the step between them.
    taps: [f64; LANES],
    step_m: [[f64; LANES]; 2],
    /// The level each pixel's taps read and the weight of the next.
    level: [usize; LANES],
    blend: [f64; LANES],
    /// The texture seed of the surface each pixel sees.
    seed: [u64; LANES],
    /// Where each pixel's tap falls among its level's texels.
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
            centre_m: [[0.0; LANES]; 2],
            taps: [1.0; LANES],
            step_m: [[0.0; LANES]; 2],
            level: [0; LANES],
            blend: [0.0; LANES],
            seed: [0; LANES],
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

    /// The steps of [`Span::shade`], inlined into each vector unit's copy.
    #[inline(always)]
    fn shade_lanes(&mut self, frame: &Frame, texels: &mut TexelCache, row: Row) {
        let n = row.pixels.len();
        self.cast(frame, row.candidates, &row.ray, row.column_0);
        self.place(frame);
        self.seed(frame.seeds, n);
        let taps = self.taps[..n.min(LANES)].iter().fold(0.0, |a, b| b.max(a));
        let mut sum = [0.0; LANES];
        for tap in 0..taps as usize {
            self.place_tap(tap);
            self.fetch(texels, n, tap);
            self.accumulate(tap, &mut sum);
        }
        self.write(&sum, row.pixels);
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

    /// Where each hit falls on its face, the taps its footprint is read as
    /// ([`Taps`]), and the level they read and the weight of the next (as
    /// [`TexelCache::brightness`] places one point).
    #[inline(always)]
    fn place(&mut self, frame: &Frame) {
        let origin = &frame.origin_m;
        let mut footprint_m = [0.0; LANES];
        for (k, footprint_m) in footprint_m.iter_mut().enumerate() {
            let (axis, t) = (self.axis[k], self.t[k]);
            let (d_x, d_y, d_z) = (
                self.direction[0][k],
                self.direction[1][k],
                self.direction[2][k],
            );
            let x = origin.x + d_x * t;
            let y = origin.y + d_y * t;
            let z = origin.z + d_z * t;
            self.centre_m[0][k] = if axis == 0 { y } else { x };
            self.centre_m[1][k] = if axis == 2 { y } else { z };
            let along = [
                if axis == 0 { d_y } else { d_x },
                if axis == 2 { d_y } else { d_z },
            ];
            // The reciprocal along the face's normal: 1 / direction.z but on a box's side.
            let (r_x, r_y, r_z) = (self.inverse[0][k], self.inverse[1][k], self.inverse[2][k]);
            let reciprocal = if axis == 0 {
                r_x
            } else if axis == 1 {
                r_y
            } else {
                r_z
            };
            let taps = Taps::of(t, frame.per_focal_px, reciprocal, along);
            self.taps[k] = taps.count;
            *footprint_m = taps.footprint_m;
            self.step_m[0][k] = taps.step_m[0];
            self.step_m[1][k] = taps.step_m[1];
        }
        for (k, footprint_m) in footprint_m.into_iter().enumerate() {
            (self.level[k], self.blend[k]) = level_of(footprint_m);
        }
    }

    /// The texture seed of each of the first `n` lanes' surface.
    #[inline(always)]
    fn seed(&mut self, seeds: &Seeds, n: usize) {
        for k in 0..n.min(LANES) {
            self.seed[k] = match self.surface[k] {
                FLOOR => seeds.floor,
                CEILING => seeds.ceiling,
                i => {
                    let axis = self.axis[k] as usize;
                    seeds.of_face(i as usize, axis, self.direction[axis][k], self.inside[k])
                }
            };
        }
    }

    /// Where tap `tap` of each lane falls among the texels of its level.
    #[inline(always)]
    fn place_tap(&mut self, tap: usize) {
        let (mut s_m, mut t_m) = ([0.0; LANES], [0.0; LANES]);
        for k in 0..LANES {
            let [ds, dt] = self.offsets(k, tap);
            s_m[k] = self.centre_m[0][k] + ds;
            t_m[k] = self.centre_m[1][k] + dt;
        }
        let levels = self.level.map(|level| level.min(LEVELS - 1));
        self.places.set(&levels, &s_m, &t_m);
    }

    /// Lane `k`'s tap `tap` offset from its hit ([`Taps::offset_m`]).
    #[inline(always)]
    fn offsets(&self, k: usize, tap: usize) -> [f64; 2] {
        Taps {
            count: self.taps[k],
            footprint_m: 0.0,
            step_m: [self.step_m[0][k], self.step_m[1][k]],
        }
        .offset_m(tap)
    }

    /// The texels of tap `tap` of the first `n` lanes that have it, each with the next
    /// level at its point.
    #[inline(always)]
    fn fetch(&mut self, texels: &mut TexelCache, n: usize, tap: usize) {
        for k in 0..n.min(LANES) {
            let level = self.level[k];
            if self.t[k] == f64::INFINITY || level >= LEVELS || tap as f64 >= self.taps[k] {
                continue;
            }
            let places = &mut self.places;
            places.texels[k] = texels.corners(self.seed[k], level, places.u[k], places.v[k]);
        }
    }

    /// Adds tap `tap`'s brightness to each lane's `sum` that has the tap.
    #[inline(always)]
    fn accumulate(&self, tap: usize, sum: &mut [f64; LANES]) {
        let (mut fine, mut coarse) = ([0.0; LANES], [0.0; LANES]);
        for (k, fine) in fine.iter_mut().enumerate() {
            *fine = self.places.place(k).blend(self.places.texels[k].fine());
        }
        for (k, coarse) in coarse.iter_mut().enumerate() {
            *coarse = self.places.place(k).blend(self.places.texels[k].coarse());
        }
        for (k, sum) in sum.iter_mut().enumerate() {
            let brightness = TexelPair::blend(self.level[k], self.blend[k], fine[k], coarse[k]);
            *sum += if (tap as f64) < self.taps[k] {
                brightness
            } else {
                0.0
            };
        }
    }

    /// The grey levels of the lanes into `pixels` (one a lane, from the first): the mean of
    /// their taps' brightness `sum`.
    #[inline(always)]
    fn write(&self, sum: &[f64; LANES], pixels: &mut [u8]) {
        let mut grey = [SKY_LEVEL; LANES];
        for (k, grey) in grey.iter_mut().enumerate() {
            let brightness = sum[k] / self.taps[k];
            *grey = if self.t[k] != f64::INFINITY {
                grey_level(brightness)
            } else {
                SKY_LEVEL
            };
        }
        pixels.copy_from_slice(&grey[..pixels.len()]);
    }
}
