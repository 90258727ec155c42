//! The seeded procedural mono texture every surface wears, evaluated at 2-D surface
//! coordinates in metres.
//!
//! Brightness is three octaves of value noise (cells of 60, 14 and 3 cm, the lattices
//! rotated or shifted so that none line up) under sparse high-contrast blobs, discs and
//! squares in their cells (radii of 6–21 cm, 1.4–4.9 cm and 4.5–12 mm): structure for
//! corner detectors and Lucas–Kanade at every distance from 0.3 m to 5 m.
//!
//! Detail finer than about two pixel footprints fades to its mean, mid-grey (a cheap
//! mip-map), so far and grazing surfaces do not alias and the horizon meets the grey sky.
//! The same seed and point give the same brightness; nothing allocates. A [`Sampler`]
//! walking a row of pixels keeps each octave's lattice cell while the points stay in it,
//! which spares most of the hashing.

/// The two lattice orientations; each octave uses one, shifted by its own offset.
#[derive(Clone, Copy)]
enum Frame {
    /// The surface's own axes.
    Surface,
    /// Rotated by atan(4/3) ≈ 53°.
    Rotated,
}

/// cos and sin of the rotated frame's angle (a 3-4-5 triangle).
const ROTATION: (f64, f64) = (0.6, 0.8);

/// One octave: value noise on a lattice, with sparse blobs in its cells.
struct Octave {
    cell_m: f64,
    /// 1 / `cell_m`.
    cells_per_m: f64,
    amplitude: f64,
    frame: Frame,
    /// Shift of the lattice, cells.
    offset: (f64, f64),
    /// Mixed into the texture's seed: the octave's own values.
    salt: u64,
    /// Chance that a cell holds a blob, in 256ths.
    blob_density: u64,
    /// Blob radius range, fractions of the cell (below 0.5, so that a blob stays inside).
    blob_radius: (f64, f64),
}

const OCTAVES: [Octave; 3] = [
    Octave {
        cell_m: 0.6,
        cells_per_m: 1.0 / 0.6,
        amplitude: 1.0,
        frame: Frame::Surface,
        offset: (0.0, 0.0),
        salt: 0x243F_6A88_85A3_08D3,
        blob_density: 60,
        blob_radius: (0.1, 0.35),
    },
    Octave {
        cell_m: 0.14,
        cells_per_m: 1.0 / 0.14,
        amplitude: 0.7,
        frame: Frame::Rotated,
        offset: (0.31, 0.77),
        salt: 0x1319_8A2E_0370_7344,
        blob_density: 110,
        blob_radius: (0.1, 0.35),
    },
    Octave {
        cell_m: 0.03,
        cells_per_m: 1.0 / 0.03,
        amplitude: 0.5,
        frame: Frame::Surface,
        offset: (0.53, 0.19),
        salt: 0xA409_3822_299F_31D0,
        blob_density: 100,
        blob_radius: (0.15, 0.4),
    },
];

/// The noise's gain: a stretch of 1.6 about mid-grey over the sum of the amplitudes.
const NOISE_GAIN: f64 = 1.6 / (1.0 + 0.7 + 0.5);

/// Brightness of dark and bright blobs.
const BLOB_LEVELS: (f64, f64) = (0.04, 0.96);

/// Mixed into an octave's key for its blobs.
const BLOB_SALT: u64 = 0x4528_21E6_38D0_1377;

/// Multipliers of the lattice hash.
const HASH_X: u64 = 0x9E37_79B9_7F4A_7C15;
const HASH_Y: u64 = 0xC2B2_AE3D_27D4_EB4F;
const HASH_MIX: u64 = 0xD6E8_FEB8_6659_FD93;

/// A seeded procedural texture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Texture {
    seed: u64,
}

impl Texture {
    /// The texture of `seed`.
    pub fn new(seed: u64) -> Self {
        Self { seed }
    }

    /// Its seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Brightness in [0, 1] at surface point (`s_m`, `t_m`) seen through a pixel whose
    /// footprint on the surface is `footprint_m` across. Meaningful for |s|, |t| below
    /// about 10⁹ m.
    pub fn brightness(&self, s_m: f64, t_m: f64, footprint_m: f64) -> f64 {
        Sampler::default().brightness(*self, s_m, t_m, footprint_m)
    }
}

/// Evaluates textures at runs of nearby points, keeping each octave's last lattice cell;
/// gives exactly [`Texture::brightness`].
#[derive(Debug, Clone)]
pub struct Sampler {
    cells: [Cell; OCTAVES.len()],
}

impl Default for Sampler {
    fn default() -> Self {
        Self {
            cells: [Cell::EMPTY; OCTAVES.len()],
        }
    }
}

impl Sampler {
    /// [`Texture::brightness`] of `texture`.
    pub fn brightness(&mut self, texture: Texture, s_m: f64, t_m: f64, footprint_m: f64) -> f64 {
        let per_footprint = 1.0 / footprint_m;
        let rotated = (
            ROTATION.0 * s_m - ROTATION.1 * t_m,
            ROTATION.1 * s_m + ROTATION.0 * t_m,
        );
        // Blobs composited front to back, finest (topmost) first, over the noise.
        let (mut noise, mut blob_light, mut transmittance) = (0.0, 0.0, 1.0);
        for (octave, cell) in OCTAVES.iter().rev().zip(self.cells.iter_mut().rev()) {
            let cell_footprints = octave.cell_m * per_footprint;
            let detail = detail(cell_footprints);
            if detail <= 0.0 {
                continue;
            }
            let (x, y) = match octave.frame {
                Frame::Surface => (s_m, t_m),
                Frame::Rotated => rotated,
            };
            let (x, y) = (
                x * octave.cells_per_m + octave.offset.0,
                y * octave.cells_per_m + octave.offset.1,
            );
            let key = texture.seed ^ octave.salt;
            if !cell.holds(key, x, y) {
                *cell = Cell::new(octave, key, x, y);
            }
            let within = (x - cell.corner.0, y - cell.corner.1);
            noise += octave.amplitude * detail * (cell.value_noise(within) - 0.5);
            if let Some(blob) = &cell.blob {
                let alpha = blob.coverage(within, cell_footprints);
                blob_light += transmittance * alpha * blob.level;
                transmittance *= 1.0 - alpha;
            }
        }
        (blob_light + transmittance * (0.5 + NOISE_GAIN * noise)).clamp(0.0, 1.0)
    }
}

/// How much of a feature survives when it spans `footprints` pixel footprints: all of it
/// above 2.5, none below one, linear between.
fn detail(footprints: f64) -> f64 {
    ((footprints - 1.0) * (1.0 / 1.5)).clamp(0.0, 1.0)
}

/// `x` rounded down, as an integer and as a float, for |x| < 2⁵¹ (beyond, meaningless but
/// harmless): adding 1.5 · 2⁵² rounds to the nearest integer and leaves it in the low bits.
/// Without a branch: whether the nearest is above `x` is as good as random from one texel to
/// the next, a branch on it mispredicted about one time in four.
#[inline(always)]
pub(super) fn floor(x: f64) -> (i64, f64) {
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    let shifted = x + ROUNDER;
    let nearest = shifted - ROUNDER;
    let integer = (shifted.to_bits() as i64).wrapping_sub(ROUNDER.to_bits() as i64);
    // Selections, not a conversion of `above` (which vector units lack for 64 bits).
    let above = nearest > x;
    (
        integer.wrapping_sub(i64::from(above)),
        nearest - if above { 1.0 } else { 0.0 },
    )
}

/// A well-mixed hash of a lattice corner, from its coordinates times `HASH_X` and `HASH_Y`.
fn hash(key: u64, x_term: u64, y_term: u64) -> u64 {
    let h = (key ^ x_term ^ y_term).wrapping_mul(HASH_MIX);
    let h = (h ^ (h >> 32)).wrapping_mul(HASH_MIX);
    h ^ (h >> 29)
}

/// A fraction in [0, 1) from 16 bits of `h` starting at `shift`.
fn bits_fraction(h: u64, shift: u32) -> f64 {
    ((h >> shift) & 0xFFFF) as i64 as f64 * (1.0 / 65536.0)
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + t * (b - a)
}

/// One lattice cell of one octave of one texture: its corners' values and its blob.
#[derive(Debug, Clone, Copy)]
struct Cell {
    key: u64,
    /// The lower corner, cells; NaN in an empty cell, which holds nothing.
    corner: (f64, f64),
    /// Values in [0, 1) at the corners (x0 y0, x1 y0, x0 y1, x1 y1).
    values: [f64; 4],
    blob: Option<Blob>,
}

/// A disc or square inside a cell.
#[derive(Debug, Clone, Copy)]
struct Blob {
    /// Radius, or half the side, cells.
    radius: f64,
    /// Centre, cells from the lower corner.
    centre: (f64, f64),
    square: bool,
    level: f64,
}

impl Cell {
    const EMPTY: Cell = Cell {
        key: 0,
        corner: (f64::NAN, f64::NAN),
        values: [0.0; 4],
        blob: None,
    };

    /// The cell of `octave` with `key` that holds (x, y), cells.
    fn new(octave: &Octave, key: u64, x: f64, y: f64) -> Self {
        let (ix, x0) = floor(x);
        let (iy, y0) = floor(y);
        let x_term = (ix as u64).wrapping_mul(HASH_X);
        let y_term = (iy as u64).wrapping_mul(HASH_Y);
        let value = |dx: u64, dy: u64| {
            let h = hash(
                key,
                x_term.wrapping_add(dx.wrapping_mul(HASH_X)),
                y_term.wrapping_add(dy.wrapping_mul(HASH_Y)),
            );
            (h >> 40) as i64 as f64 * (1.0 / (1u64 << 24) as f64)
        };
        let h = hash(key ^ BLOB_SALT, x_term, y_term);
        let blob = (h & 0xFF < octave.blob_density).then(|| {
            let radius = lerp(
                octave.blob_radius.0,
                octave.blob_radius.1,
                bits_fraction(h, 8),
            );
            Blob {
                radius,
                centre: (
                    radius + (1.0 - 2.0 * radius) * bits_fraction(h, 24),
                    radius + (1.0 - 2.0 * radius) * bits_fraction(h, 40),
                ),
                square: h & (1 << 56) != 0,
                level: if h & (1 << 57) != 0 {
                    BLOB_LEVELS.1
                } else {
                    BLOB_LEVELS.0
                },
            }
        });
        Self {
            key,
            corner: (x0, y0),
            values: [value(0, 0), value(1, 0), value(0, 1), value(1, 1)],
            blob,
        }
    }

    /// Whether this is the cell of `key` holding (x, y).
    fn holds(&self, key: u64, x: f64, y: f64) -> bool {
        key == self.key
            && x >= self.corner.0
            && x < self.corner.0 + 1.0
            && y >= self.corner.1
            && y < self.corner.1 + 1.0
    }

    /// Value noise in [0, 1] at `within` the cell: the corners' values blended with
    /// smoothstep.
    fn value_noise(&self, (fx, fy): (f64, f64)) -> f64 {
        let sx = fx * fx * (3.0 - 2.0 * fx);
        let sy = fy * fy * (3.0 - 2.0 * fy);
        let [v00, v10, v01, v11] = self.values;
        lerp(lerp(v00, v10, sx), lerp(v01, v11, sx), sy)
    }
}

impl Blob {
    /// How much of a pixel at `within` the cell the blob covers: edges softened over one
    /// footprint, blobs under two footprints across faded. `cell_footprints` is the cell's
    /// size in footprints.
    fn coverage(&self, within: (f64, f64), cell_footprints: f64) -> f64 {
        let (dx, dy) = (
            (within.0 - self.centre.0).abs(),
            (within.1 - self.centre.1).abs(),
        );
        let distance = if self.square {
            dx.max(dy)
        } else {
            (dx * dx + dy * dy).sqrt()
        };
        let edge = ((self.radius - distance) * cell_footprints + 0.5).clamp(0.0, 1.0);
        edge * detail(2.0 * self.radius * cell_footprints)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deterministic_and_seeded() {
        let (a, b) = (Texture::new(1), Texture::new(2));
        let points = (0..200).map(|i| (f64::from(i) * 0.037 - 3.0, f64::from(i) * 0.011 + 1.0));
        let mut differ = 0;
        for (s, t) in points {
            assert_eq!(a.brightness(s, t, 0.005), a.brightness(s, t, 0.005));
            if (a.brightness(s, t, 0.005) - b.brightness(s, t, 0.005)).abs() > 0.02 {
                differ += 1;
            }
        }
        assert!(differ > 150, "{differ}");
    }

    #[test]
    fn continuous_at_negative_coordinates_and_cell_edges() {
        let t = Texture::new(9);
        let footprint_m = 0.05;
        for i in -400..400 {
            let s = f64::from(i) * 0.01;
            let step = (t.brightness(s + 1e-6, 0.3, footprint_m)
                - t.brightness(s, 0.3, footprint_m))
            .abs();
            assert!(step < 0.02, "jump of {step} at s = {s}");
        }
    }

    #[test]
    fn detail_fades_to_mid_grey_far_away() {
        let t = Texture::new(3);
        assert_eq!(t.brightness(1.0, 2.0, 10.0), 0.5);
        let mean = (0..1000)
            .map(|i| t.brightness(f64::from(i) * 0.173, f64::from(i) * 0.291, 0.5))
            .sum::<f64>()
            / 1000.0;
        assert!((mean - 0.5).abs() < 0.05, "{mean}");
    }

    #[test]
    fn octaves_are_consistent() {
        for o in &OCTAVES {
            assert!((o.cell_m * o.cells_per_m - 1.0).abs() < 1e-15);
            assert!(o.blob_radius.0 <= o.blob_radius.1 && o.blob_radius.1 < 0.5);
        }
        let sum: f64 = OCTAVES.iter().map(|o| o.amplitude).sum();
        assert!((NOISE_GAIN * sum - 1.6).abs() < 1e-12);
    }

    #[test]
    fn floor_rounds_down() {
        assert_eq!(floor(1.25), (1, 1.0));
        assert_eq!(floor(-1.25), (-2, -2.0));
        assert_eq!(floor(-2.0), (-2, -2.0));
        assert_eq!(floor(2.5), (2, 2.0));
        assert_eq!(floor(3.5), (3, 3.0));
        assert_eq!(floor(-0.0), (0, 0.0));
        assert_eq!(floor(1e12 + 0.5), (1_000_000_000_000, 1e12));
        assert_eq!(floor(-3.0 - 1e-9), (-4, -4.0));
    }

    #[test]
    fn a_sampler_gives_what_the_texture_gives() {
        let (a, b) = (Texture::new(4), Texture::new(5));
        let mut sampler = Sampler::default();
        for i in 0..2000 {
            let (s, t) = (f64::from(i) * 0.0031 - 2.0, 0.7 - f64::from(i) * 0.0007);
            let texture = if i % 7 < 4 { a } else { b };
            let footprint_m = 0.002 + f64::from(i % 13) * 0.001;
            assert_eq!(
                sampler.brightness(texture, s, t, footprint_m),
                texture.brightness(s, t, footprint_m)
            );
        }
    }
}
