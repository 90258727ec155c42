//! Texels: the procedural [`Texture`]s sampled on mip-mapped square grids, computed a tile at
//! a time when first seen and kept between frames, read back with trilinear filtering.
//!
//! Level L has a texel every h = `BASE_SPACING_M · 2^L` along both surface axes, each the
//! texture's brightness at that point prefiltered for a footprint of h
//! ([`Texture::brightness`]), as 8 bits (the frames' own quantum): a mip-map's usual
//! convention, one texel a footprint. A pixel of footprint f reads the level whose texels are
//! prefiltered for the largest footprint not above f, bilinearly; from f = 1.5 h it blends
//! linearly into level L + 1, which it reaches at f = 2 h (so that half the pixels read one
//! level, not two): the brightness is continuous in the surface point and in f, and a
//! surface neither jumps nor swims as the camera moves. The texture has faded to mid-grey at
//! footprints of 0.6 m (the coarsest octave's cell); footprints past the last stored level's,
//! 1.024 m, see mid-grey without reading a texel.
//!
//! Beside each texel of level L is level L + 1 at the same point: its four texels around
//! it interpolated bilinearly (a byte too). Bilinear interpolation on level L's grid of
//! those values gives back the bilinear interpolation of level L + 1 itself, since each cell
//! of the fine grid lies in one cell of the coarse, where that is a bilinear function, and
//! bilinear interpolation reproduces a bilinear function from its corners. So a blending
//! pixel reads both levels from one place, four texel pairs, within half a grey level of
//! reading the two levels apart (the rounding of the byte beside).
//!
//! Evaluating the texture costs about 50 ns a point; reading a texel back, a few. From one
//! frame to the next a camera sees mostly what it saw, so after the first frame almost every
//! pixel is a read. A texel depends on nothing but its texture, level and place: the image
//! is the same whatever the cache holds. One texel a footprint and a byte a texel keep a
//! frame's texels small (a camera over the floor at 1 m reads about 0.25 MB of them, where
//! two texels a footprint at 16 bits read 1.9 MB): on a host whose caches other machines
//! share, the reads are what slows down first.

use std::collections::HashMap;

use foldhash::fast::FixedState;

use super::texture::{Sampler, Texture};

/// Texel spacing of level 0, m.
const BASE_SPACING_M: f64 = 0.25e-3;

/// Stored levels: spacings from 0.25 mm to 0.512 m. Level `LEVELS` (1.024 m, prefiltered for
/// as much) and beyond is mid-grey and not stored.
pub(super) const LEVELS: usize = 12;

/// A level's texels are prefiltered for this many spacings of footprint.
const SPACINGS_PER_FOOTPRINT: f64 = 1.0;

/// Texels along a tile's side; a tile stores one more row and column (its neighbours'
/// first), so that a bilinear read never crosses tiles.
const TILE: i64 = 32;

/// Texels along a stored tile's side.
const STRIDE: usize = TILE as usize + 1;

/// Bytes a stored tile holds: a pair a texel, its level's and the next level's.
const TILE_BYTES: usize = 2 * STRIDE * STRIDE;

/// The brightness footprints past the last stored level's see.
const MID_GREY: f64 = 0.5;

/// The brightness of a texel, 0..=1 as 0..=255.
const TEXEL_SCALE: f64 = 255.0;

/// Tiles kept between frames before the least recently read are dropped (about 2 KiB each),
/// at the least: a cache keeps twice the tiles its last frame read, so that a large image
/// does not drop what its next frame reads.
const CAPACITY_TILES: usize = 6144;

/// The place of a tile: texture, level, and its first texel along s and t, in tiles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
struct TileKey {
    seed: u64,
    level: u8,
    tile: (i64, i64),
}

impl TileKey {
    /// A key no tile has (there is no level 255).
    const NONE: TileKey = TileKey {
        seed: 0,
        level: u8::MAX,
        tile: (0, 0),
    };
}

#[derive(Debug, Clone)]
struct Tile {
    key: TileKey,
    /// Row-major pairs: the texel, then the next level at its point.
    texels: Box<[u8; TILE_BYTES]>,
    /// The frame that last read it.
    last_read: u64,
}

/// The tiles seen so far, and a direct-mapped memo of the tiles read in this frame (a row of
/// pixels reads neighbouring texels, and the next row mostly the same tiles again, so most
/// reads hit it).
#[derive(Debug, Clone)]
pub struct TexelCache {
    tiles: Vec<Tile>,
    /// Where each tile is in `tiles` (the hasher is fixed: nothing here is adversarial).
    index: HashMap<TileKey, usize, FixedState>,
    /// Tiles read in this frame and where they are in `tiles`, at [`memo_slot`].
    memo: Box<[(TileKey, usize); MEMO_SLOTS]>,
    frame: u64,
    /// Tiles read in this frame.
    read_in_frame: usize,
    sampler: Sampler,
}

impl Default for TexelCache {
    fn default() -> Self {
        Self {
            tiles: Vec::new(),
            index: HashMap::default(),
            memo: Box::new([(TileKey::NONE, 0); MEMO_SLOTS]),
            frame: 0,
            read_in_frame: 0,
            sampler: Sampler::default(),
        }
    }
}

impl TexelCache {
    /// Brightness in [0, 1] of `texture` at surface point (`s_m`, `t_m`) through a pixel of
    /// footprint `footprint_m` (positive), trilinearly from the texels.
    pub fn brightness(&mut self, texture: Texture, s_m: f64, t_m: f64, footprint_m: f64) -> f64 {
        let (level, blend) = level_of(footprint_m);
        if level >= LEVELS {
            return MID_GREY;
        }
        let (fine, coarse) = self.bilinear(texture, level, s_m, t_m);
        TexelPair::blend(level, blend, fine, coarse)
    }

    /// Ends a frame: drops the tiles read least recently when there are too many.
    pub fn end_frame(&mut self) {
        let capacity = CAPACITY_TILES.max(2 * self.read_in_frame);
        self.frame += 1;
        self.read_in_frame = 0;
        self.memo.fill((TileKey::NONE, 0));
        if self.tiles.len() <= capacity {
            return;
        }
        // Keep the most recently read three quarters (this frame's among them); ties keep
        // their order (deterministic, though the image does not depend on it).
        self.tiles
            .sort_by_key(|tile| std::cmp::Reverse(tile.last_read));
        self.tiles.truncate(capacity * 3 / 4);
        self.index = self
            .tiles
            .iter()
            .enumerate()
            .map(|(i, tile)| (tile.key, i))
            .collect();
    }

    /// Tiles held.
    pub fn tiles(&self) -> usize {
        self.tiles.len()
    }

    /// The texture at levels `level` and `level` + 1 between the four texels of `level`
    /// around (`s_m`, `t_m`).
    #[inline(always)]
    fn bilinear(&mut self, texture: Texture, level: usize, s_m: f64, t_m: f64) -> (f64, f64) {
        let place = TexelPlace::of(level, s_m, t_m);
        let pairs = self.corners(texture.seed(), level, place.u, place.v);
        (place.blend(pairs.fine()), place.blend(pairs.coarse()))
    }

    /// The four texels of the texture of `seed` at level `level` whose first is texel
    /// (`u`, `v`), (u, v), (u + 1, v), (u, v + 1), (u + 1, v + 1), each with the next level
    /// at its point.
    #[inline(always)]
    pub(super) fn corners(&mut self, seed: u64, level: usize, u: i64, v: i64) -> TexelPair {
        let key = TileKey {
            seed,
            level: level as u8,
            tile: (u.div_euclid(TILE), v.div_euclid(TILE)),
        };
        let tile = self.tile(key);
        let texels = &self.tiles[tile].texels;
        let k = 2 * (v.rem_euclid(TILE) as usize * STRIDE + u.rem_euclid(TILE) as usize);
        let pair = |k: usize| u32::from(u16::from_le_bytes([texels[k], texels[k + 1]]));
        let row = |k: usize| pair(k) | pair(k + 2) << 16;
        TexelPair([row(k), row(k + 2 * STRIDE)])
    }

    /// The index of the tile at `key`, computed if it is new.
    #[inline(always)]
    fn tile(&mut self, key: TileKey) -> usize {
        let slot = memo_slot(&key);
        let (memo_key, i) = self.memo[slot];
        if memo_key == key {
            return i;
        }
        let i = self.tile_from_index(key);
        self.memo[slot] = (key, i);
        i
    }

    /// The index of the tile at `key`, from the index or computed: a tile not in the memo.
    #[cold]
    #[inline(never)]
    fn tile_from_index(&mut self, key: TileKey) -> usize {
        let i = match self.index.get(&key) {
            Some(&i) => i,
            None => {
                let texels = self.compute(key);
                self.tiles.push(Tile {
                    key,
                    texels,
                    // Not yet read in any frame: counted below.
                    last_read: self.frame.wrapping_sub(1),
                });
                self.index.insert(key, self.tiles.len() - 1);
                self.tiles.len() - 1
            }
        };
        if self.tiles[i].last_read != self.frame {
            self.read_in_frame += 1;
        }
        self.tiles[i].last_read = self.frame;
        i
    }

    /// The texels of the tile at `key`, each with the next level at its point.
    #[inline(never)]
    fn compute(&mut self, key: TileKey) -> Box<[u8; TILE_BYTES]> {
        let level = usize::from(key.level);
        let mut texels = Box::new([0u8; TILE_BYTES]);
        let fine = self.grid(
            key.seed,
            level,
            key.tile.0 * TILE,
            key.tile.1 * TILE,
            STRIDE,
        );
        // Level L + 1's texels over the tile: the first is at half the tile's first texel
        // (a tile starts at an even texel).
        let half = TILE as usize / 2 + 1;
        let coarse = (level + 1 < LEVELS).then(|| {
            let (u, v) = (key.tile.0 * TILE / 2, key.tile.1 * TILE / 2);
            self.grid(key.seed, level + 1, u, v, half)
        });
        for (k, pair) in texels.chunks_exact_mut(2).enumerate() {
            let (a, b) = (k % STRIDE, k / STRIDE);
            pair[0] = fine[k];
            // Past the last level, a filler: `TexelPair::blend` takes MID_GREY there.
            pair[1] = coarse.as_ref().map_or(128, |coarse| {
                let at = |i: usize, j: usize| f64::from(coarse[j * half + i]);
                let (i, j) = (a / 2, b / 2);
                let (i_next, j_next) = (a.div_ceil(2), b.div_ceil(2));
                let mid = 0.25 * (at(i, j) + at(i_next, j) + at(i, j_next) + at(i_next, j_next));
                (mid + 0.5) as u8
            });
        }
        texels
    }

    /// The texels of level `level` of the texture of `seed` from texel (`u`, `v`), `side` ×
    /// `side` of them, row-major.
    fn grid(&mut self, seed: u64, level: usize, u: i64, v: i64, side: usize) -> Vec<u8> {
        let spacing_m = spacing_m(level);
        let texture = Texture::new(seed);
        let mut texels = vec![0u8; side * side];
        for (b, row) in texels.chunks_exact_mut(side).enumerate() {
            let t_m = (v + b as i64) as f64 * spacing_m;
            for (a, texel) in row.iter_mut().enumerate() {
                let s_m = (u + a as i64) as f64 * spacing_m;
                let brightness =
                    self.sampler
                        .brightness(texture, s_m, t_m, SPACINGS_PER_FOOTPRINT * spacing_m);
                *texel = (brightness * TEXEL_SCALE + 0.5) as u8;
            }
        }
        texels
    }
}

/// Four texels of a level, (u, v), (u + 1, v), (u, v + 1), (u + 1, v + 1), each with the
/// next level at its point: a row's two pairs a word, (texel, next level) a pair, from the
/// lowest byte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct TexelPair(pub(super) [u32; 2]);

impl TexelPair {
    /// The four texels of the level.
    #[inline(always)]
    pub(super) fn fine(self) -> [u8; 4] {
        let [top, bottom] = self.0.map(u32::to_le_bytes);
        [top[0], top[2], bottom[0], bottom[2]]
    }

    /// The next level at the four texels' points.
    #[inline(always)]
    pub(super) fn coarse(self) -> [u8; 4] {
        let [top, bottom] = self.0.map(u32::to_le_bytes);
        [top[1], top[3], bottom[1], bottom[3]]
    }

    /// The brightness of a pixel reading level `level` whose weight of the next is `blend`,
    /// from the two levels' bilinear brightness there: mid-grey from the first level not
    /// stored (whatever `fine` and `coarse`).
    #[inline(always)]
    pub(super) fn blend(level: usize, blend: f64, fine: f64, coarse: f64) -> f64 {
        if level >= LEVELS {
            return MID_GREY;
        }
        // A blend of 0 gives the fine level exactly.
        let coarse = if level + 1 < LEVELS { coarse } else { MID_GREY };
        fine + blend * (coarse - fine)
    }
}

/// Where a point falls among a level's texels: the first of the four around it, and how far
/// past it the point is along s and t, in [0, 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TexelPlace {
    pub(super) u: i64,
    pub(super) v: i64,
    pub(super) fraction_u: f64,
    pub(super) fraction_v: f64,
}

impl TexelPlace {
    /// The place of surface point (`s_m`, `t_m`) among the texels of `level` (below
    /// [`LEVELS`]).
    #[inline(always)]
    pub(super) fn of(level: usize, s_m: f64, t_m: f64) -> Self {
        let per_spacing = per_spacing(level);
        let (u, fraction_u) = floor(s_m * per_spacing);
        let (v, fraction_v) = floor(t_m * per_spacing);
        Self {
            u,
            v,
            fraction_u,
            fraction_v,
        }
    }

    /// The brightness in [0, 1] between the four texels of [`TexelCache::corners`].
    #[inline(always)]
    pub(super) fn blend(&self, corners: [u8; 4]) -> f64 {
        let at = |k: usize| f64::from(corners[k]);
        let top = lerp(at(0), at(1), self.fraction_u);
        let bottom = lerp(at(2), at(3), self.fraction_u);
        lerp(top, bottom, self.fraction_v) * (1.0 / TEXEL_SCALE)
    }
}

/// Slots of the memo of tiles read in a frame.
const MEMO_SLOTS: usize = 256;

/// The memo's slot for `key`: 16 × 16 neighbouring tiles of a level take different slots.
fn memo_slot(key: &TileKey) -> usize {
    let (u, v) = key.tile;
    (((u & 15) | (v & 15) << 4) as usize ^ usize::from(key.level) << 3) % MEMO_SLOTS
}

/// Texel spacing of `level`, m.
fn spacing_m(level: usize) -> f64 {
    BASE_SPACING_M * f64::from(1u32 << level)
}

/// 1 / the texel spacing of `level`, 1/m: level 0's scaled by 2^−level, which is exact (a
/// power of two), built from its bits so that pixels side by side compute it as one vector
/// operation rather than a table read each.
#[inline(always)]
fn per_spacing(level: usize) -> f64 {
    (1.0 / BASE_SPACING_M) * f64::from_bits((1023 - level as u64) << 52)
}

/// The level whose texels' footprint, h, is the largest not above `footprint_m` (0 below
/// the finest), and the weight of the next level, in [0, 1): 0 up to a footprint of 1.5 h,
/// then rising linearly to 1 at 2 h (from the exponent and mantissa of footprint / level 0's
/// texels' footprint).
#[inline(always)]
pub(super) fn level_of(footprint_m: f64) -> (usize, f64) {
    let ratio = footprint_m * (1.0 / (SPACINGS_PER_FOOTPRINT * BASE_SPACING_M));
    let bits = ratio.to_bits();
    let exponent = ((bits >> 52) & 0x7FF).wrapping_sub(1023) as usize;
    let mantissa = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    let blend = ((mantissa - 1.5) * 2.0).max(0.0);
    // Selections rather than branches, so that pixels side by side take them as one vector
    // operation: below the finest (or NaN), level 0 alone; past the last, none.
    let finest = ratio.is_nan() || ratio < 1.0;
    let beyond = ratio >= f64::from(1u32 << LEVELS);
    let level = if finest {
        0
    } else if beyond {
        LEVELS
    } else {
        exponent
    };
    (level, if finest || beyond { 0.0 } else { blend })
}

/// `x` rounded down, as an integer, and the fraction above it.
#[inline(always)]
fn floor(x: f64) -> (i64, f64) {
    let (integer, down) = super::texture::floor(x);
    (integer, x - down)
}

#[inline(always)]
fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + t * (b - a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_bracket_the_footprint() {
        // Level L is prefiltered for its spacing, 0.25 mm · 2^L.
        assert_eq!(level_of(0.1e-3), (0, 0.0));
        assert_eq!(level_of(0.25e-3), (0, 0.0));
        assert_eq!(level_of(0.375e-3), (0, 0.0));
        assert_eq!(level_of(0.4375e-3), (0, 0.5));
        assert_eq!(level_of(1.0e-3), (2, 0.0));
        assert_eq!(level_of(5.0e-3), (4, 0.0));
        let (level, blend) = level_of(7.5e-3);
        assert_eq!(level, 4);
        assert!((blend - 0.75).abs() < 1e-12);
        assert_eq!(level_of(1.1).0, LEVELS);
        assert_eq!(level_of(f64::NAN), (0, 0.0));
        for k in 0..LEVELS {
            let (level, blend) = level_of(SPACINGS_PER_FOOTPRINT * spacing_m(k));
            assert_eq!((level, blend), (k, 0.0));
            assert!(SPACINGS_PER_FOOTPRINT * spacing_m(k) <= 0.6);
        }
    }

    #[test]
    fn a_level_s_spacing_is_level_0_s_halved_level_times() {
        for level in 0..=LEVELS {
            assert_eq!(per_spacing(level), 1.0 / spacing_m(level), "level {level}");
        }
    }

    #[test]
    fn texels_are_the_texture_at_their_points() {
        let texture = Texture::new(11);
        let mut cache = TexelCache::default();
        for level in [0, 3, 6, 9] {
            let h = spacing_m(level);
            for (i, j) in [(0, 0), (5, -7), (-33, 31), (64, 32), (-1, -1)] {
                let (s, t) = (f64::from(i) * h, f64::from(j) * h);
                let got = cache.bilinear(texture, level, s, t).0;
                let expected = texture.brightness(s, t, SPACINGS_PER_FOOTPRINT * h);
                assert!(
                    (got - expected).abs() <= 0.5 / TEXEL_SCALE + 1e-12,
                    "{got} {expected}"
                );
            }
        }
    }

    #[test]
    fn the_next_level_beside_each_texel_reads_as_the_next_level() {
        let texture = Texture::new(12);
        let mut cache = TexelCache::default();
        for level in 0..LEVELS - 1 {
            let h = spacing_m(level);
            for k in 0..400 {
                // Points across several tiles of both signs, not on texels.
                let (s, t) = (
                    (f64::from(k) * 0.73 - 150.0) * h,
                    (f64::from(k) * 0.41 - 60.0) * h,
                );
                let beside = cache.bilinear(texture, level, s, t).1;
                let next = cache.bilinear(texture, level + 1, s, t).0;
                // Within the rounding of the byte beside.
                assert!(
                    (beside - next).abs() <= 0.5 / TEXEL_SCALE + 1e-12,
                    "{level} {k}"
                );
            }
        }
    }

    #[test]
    fn the_brightness_is_continuous_in_place_and_footprint() {
        let texture = Texture::new(3);
        let mut cache = TexelCache::default();
        let footprint_m = 4.0e-3;
        // Across tiles and texels, 0.1 mm steps change the brightness a little.
        for i in -2000..2000 {
            let s = f64::from(i) * 1.0e-4;
            let step = (cache.brightness(texture, s + 1.0e-4, 0.3, footprint_m)
                - cache.brightness(texture, s, 0.3, footprint_m))
            .abs();
            assert!(step < 0.03, "jump of {step} at s = {s}");
        }
        // Across levels, 1 % steps in footprint too.
        let mut footprint_m = 0.3e-3;
        while footprint_m < 1.0 {
            let next = footprint_m * 1.01;
            let step = (cache.brightness(texture, 0.123, -0.456, next)
                - cache.brightness(texture, 0.123, -0.456, footprint_m))
            .abs();
            assert!(step < 0.03, "jump of {step} at footprint {footprint_m}");
            footprint_m = next;
        }
        assert_eq!(cache.brightness(texture, 0.123, -0.456, 1.1), 0.5);
    }

    #[test]
    fn a_full_cache_drops_the_least_recently_read_and_reads_the_same() {
        let texture = Texture::new(5);
        let mut cache = TexelCache::default();
        let first = cache.brightness(texture, 0.01, 0.02, 1.0e-3);
        cache.end_frame();
        // Fill the cache past its capacity with other tiles, a frame at a time.
        let h = spacing_m(0) * TILE as f64;
        for frame in 0..4 {
            for k in 0..CAPACITY_TILES / 2 {
                let s = (frame * CAPACITY_TILES + k) as f64 * h + 100.0;
                cache.brightness(texture, s, 0.0, spacing_m(0));
            }
            cache.end_frame();
            assert!(cache.tiles() <= CAPACITY_TILES);
        }
        assert!(!cache.index.contains_key(&TileKey {
            seed: texture.seed(),
            level: 2,
            tile: (0, 0),
        }));
        assert_eq!(cache.brightness(texture, 0.01, 0.02, 1.0e-3), first);
    }

    #[test]
    fn a_frame_that_reads_more_than_the_capacity_keeps_its_tiles() {
        let texture = Texture::new(6);
        let mut cache = TexelCache::default();
        let h = spacing_m(0) * TILE as f64;
        let frame = |cache: &mut TexelCache| {
            for k in 0..CAPACITY_TILES + 1000 {
                cache.brightness(
                    texture,
                    (k as f64 + 0.5) * h,
                    0.0,
                    SPACINGS_PER_FOOTPRINT * spacing_m(0),
                );
            }
            cache.end_frame();
        };
        frame(&mut cache);
        assert_eq!(cache.tiles(), CAPACITY_TILES + 1000);
        // The same frame again computes nothing: every tile is still there.
        frame(&mut cache);
        assert_eq!(cache.tiles(), CAPACITY_TILES + 1000);
    }
}
