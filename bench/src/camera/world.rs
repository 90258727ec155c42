//! The scene the cameras see: a textured floor at z = 0, an optional ceiling, and
//! axis-aligned boxes (walls, pillars, low walls), read from a scenario's TOML; with the
//! ground-truth distances to the boxes.
//!
//! World frame: x forward, y right, z down, so a box standing on the floor has `max_m[2] = 0`
//! and `min_m[2]` = −its height.
//!
//! ```toml
//! [world]
//! seed = 7
//! ceiling_height_m = 3.0
//! boxes = [
//!     { min_m = [4.0, -2.0, -3.0], max_m = [4.2, 2.0, 0.0] },                  # a wall ahead
//!     { min_m = [2.0, 0.5, -1.0], max_m = [2.3, 0.8, 0.0], texture_seed = 3 }, # a low box
//! ]
//! ```

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::{CameraError, mix, positive};

/// An axis-aligned box, world frame, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct AxisBox {
    /// The corner with the smallest x, y and z (z down: the top of a box on the floor).
    pub min_m: [f64; 3],
    /// The corner with the largest x, y and z.
    pub max_m: [f64; 3],
    /// The seed of its texture; by default one drawn from the world's seed and its index.
    #[serde(default)]
    pub texture_seed: Option<u64>,
}

impl AxisBox {
    /// The box between two corners, textured from the world's seed.
    pub fn new(min_m: [f64; 3], max_m: [f64; 3]) -> Self {
        Self {
            min_m,
            max_m,
            texture_seed: None,
        }
    }

    /// Its eight corners, m: corner k takes `max_m` along the axes whose bit is set in k.
    pub fn corners(&self) -> [Vector3<f64>; 8] {
        std::array::from_fn(|k| {
            Vector3::from_fn(|axis, _| {
                if k >> axis & 1 == 0 {
                    self.min_m[axis]
                } else {
                    self.max_m[axis]
                }
            })
        })
    }

    /// Distance from `point_m` to the box, m; 0 inside.
    pub fn distance_m(&self, point_m: Vector3<f64>) -> f64 {
        (0..3)
            .map(|k| {
                let outside = (self.min_m[k] - point_m[k]).max(point_m[k] - self.max_m[k]);
                outside.max(0.0).powi(2)
            })
            .sum::<f64>()
            .sqrt()
    }

    /// The slab test: where the ray `origin + t · direction`, t > 0, first meets the box's
    /// surface, given `inverse`, the direction's reciprocals through [`slab_inverse`];
    /// `(t, inside)`, t infinite if it never does, where `inside` says the ray starts inside
    /// the box and the hit is where it leaves. Without a branch, so that rays side by side
    /// take it as one vector operation.
    #[inline(always)]
    pub(super) fn ray_hit(&self, origin_m: &Vector3<f64>, inverse: &Vector3<f64>) -> (f64, bool) {
        let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            let (enter, leave) = self.slab(origin_m, inverse, k);
            if enter > near {
                near = enter;
            }
            if leave < far {
                far = leave;
            }
        }
        // Neither bound is NaN: a NaN slab bound never replaces them.
        let inside = near < 0.0;
        let met = far >= near && far > 0.0 && far < f64::INFINITY;
        (
            if !met {
                f64::INFINITY
            } else if inside {
                far
            } else {
                near
            },
            inside,
        )
    }

    /// The axis of the face through which the ray of [`AxisBox::ray_hit`] enters the box
    /// (leaves it, when it starts `inside`).
    #[inline(always)]
    pub(super) fn hit_axis(
        &self,
        origin_m: &Vector3<f64>,
        inverse: &Vector3<f64>,
        inside: bool,
    ) -> usize {
        let bound = |k| {
            let (enter, leave) = self.slab(origin_m, inverse, k);
            if inside { -leave } else { enter }
        };
        let (x, y, z) = (bound(0), bound(1), bound(2));
        if x >= y && x >= z {
            0
        } else if y >= z {
            1
        } else {
            2
        }
    }

    /// Where the ray enters and leaves the slab between the box's faces along axis `k`.
    #[inline(always)]
    fn slab(&self, origin_m: &Vector3<f64>, inverse: &Vector3<f64>, k: usize) -> (f64, f64) {
        let t1 = (self.min_m[k] - origin_m[k]) * inverse[k];
        let t2 = (self.max_m[k] - origin_m[k]) * inverse[k];
        if t1 < t2 { (t1, t2) } else { (t2, t1) }
    }
}

/// The reciprocal of a ray direction's component for the slab test: `1 / c`, infinities
/// replaced by ±10³⁰⁰ (so that a ray from a face along it has 0, not NaN, for its slab).
pub(super) fn slab_inverse(reciprocal: f64) -> f64 {
    if reciprocal.is_finite() {
        reciprocal
    } else {
        1e300_f64.copysign(reciprocal)
    }
}

/// The scene: a floor, an optional ceiling and boxes, each surface with its own texture.
/// Default: the open floor.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct World {
    /// The seed from which the floor's, the ceiling's and unseeded boxes' textures are drawn.
    pub seed: u64,
    /// The ceiling's height above the floor (it lies at z = −height), m; none by default.
    pub ceiling_height_m: Option<f64>,
    /// The boxes.
    pub boxes: Vec<AxisBox>,
}

impl World {
    /// Wall thickness of the presets, m.
    pub const WALL_THICKNESS_M: f64 = 0.2;

    /// The floor alone.
    pub fn open_floor() -> Self {
        Self::default()
    }

    /// A corridor along +x from x = 0 to `length_m`, `width_m` wide between the inner faces of
    /// its two side walls (centred on y = 0), the walls `height_m` tall; no ceiling.
    pub fn corridor(length_m: f64, width_m: f64, height_m: f64) -> Result<Self, CameraError> {
        positive("length_m", length_m)?;
        positive("width_m", width_m)?;
        positive("height_m", height_m)?;
        let (inner, outer) = (width_m / 2.0, width_m / 2.0 + Self::WALL_THICKNESS_M);
        Ok(Self {
            boxes: vec![
                AxisBox::new([0.0, -outer, -height_m], [length_m, -inner, 0.0]),
                AxisBox::new([0.0, inner, -height_m], [length_m, outer, 0.0]),
            ],
            ..Self::default()
        })
    }

    /// Checks every field; the error names the bad one.
    pub fn validate(&self) -> Result<(), CameraError> {
        if let Some(height_m) = self.ceiling_height_m {
            positive("ceiling_height_m", height_m)?;
        }
        for (i, b) in self.boxes.iter().enumerate() {
            for k in 0..3 {
                for (name, value) in [("min_m", b.min_m[k]), ("max_m", b.max_m[k])] {
                    if !value.is_finite() {
                        return Err(CameraError::Parameter {
                            field: format!("boxes[{i}].{name}[{k}]"),
                            requirement: "finite",
                            value,
                        });
                    }
                }
                if b.min_m[k] >= b.max_m[k] {
                    return Err(CameraError::Parameter {
                        field: format!("boxes[{i}].max_m[{k}]"),
                        requirement: "greater than min_m",
                        value: b.max_m[k],
                    });
                }
            }
        }
        Ok(())
    }

    /// The seed of the floor's texture.
    pub(super) fn floor_seed(&self) -> u64 {
        mix(self.seed, 0)
    }

    /// The seed of the ceiling's texture.
    pub(super) fn ceiling_seed(&self) -> u64 {
        mix(self.seed, 1)
    }

    /// The seed of one face of box `index`: `axis` 0..3, `at_max` for the face at `max_m`.
    pub(super) fn face_seed(&self, index: usize, axis: usize, at_max: bool) -> u64 {
        let box_seed = self
            .boxes
            .get(index)
            .and_then(|b| b.texture_seed)
            .unwrap_or_else(|| mix(self.seed, 2 + index as u64));
        mix(box_seed, (2 * axis + usize::from(at_max)) as u64)
    }

    /// Distance from `position_m` to the nearest box, m (0 inside one); `None` without boxes.
    pub fn distance_to_nearest_box(&self, position_m: Vector3<f64>) -> Option<f64> {
        self.boxes
            .iter()
            .map(|b| b.distance_m(position_m))
            .min_by(f64::total_cmp)
    }

    /// The first box face the ray from `position_m` along `direction` (unit) meets: its
    /// distance, m, and the axis of the face's normal (0 x, 1 y, 2 z); `None` if it meets
    /// none or starts inside a box.
    pub fn first_face(
        &self,
        position_m: Vector3<f64>,
        direction: Vector3<f64>,
    ) -> Option<(f64, usize)> {
        if !direction
            .iter()
            .chain(position_m.iter())
            .all(|c| c.is_finite())
        {
            return None;
        }
        let inverse = direction.map(|c| slab_inverse(1.0 / c));
        let (t, b, inside) = self
            .boxes
            .iter()
            .map(|b| {
                let (t, inside) = b.ray_hit(&position_m, &inverse);
                (t, b, inside)
            })
            .filter(|(t, _, _)| *t < f64::INFINITY)
            .min_by(|a, b| a.0.total_cmp(&b.0))?;
        (!inside).then(|| (t, b.hit_axis(&position_m, &inverse, false)))
    }

    /// Distance from `position_m` along `direction` to the first box, m (0 inside one);
    /// `None` if the ray meets none or the direction is zero or not finite. The floor and
    /// the ceiling do not count.
    pub fn frontal_distance(
        &self,
        position_m: Vector3<f64>,
        direction: Vector3<f64>,
    ) -> Option<f64> {
        let unit = direction.try_normalize(0.0)?;
        if !unit.iter().chain(position_m.iter()).all(|c| c.is_finite()) {
            return None;
        }
        let inverse = unit.map(|c| slab_inverse(1.0 / c));
        self.boxes
            .iter()
            .map(|b| b.ray_hit(&position_m, &inverse))
            .filter(|(t, _)| *t < f64::INFINITY)
            .map(|(t, inside)| if inside { 0.0 } else { t })
            .min_by(f64::total_cmp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_documented_toml() {
        #[derive(Deserialize)]
        struct Scenario {
            world: World,
        }
        let doc = crate::config::doc_example(include_str!("world.rs"), "[world]");
        let world = toml::from_str::<Scenario>(&doc).unwrap().world;
        assert_eq!(world.seed, 7);
        assert_eq!(world.ceiling_height_m, Some(3.0));
        assert_eq!(world.boxes.len(), 2);
        assert_eq!(world.boxes[1].texture_seed, Some(3));
        assert_eq!(world.validate(), Ok(()));
        assert_eq!(toml::from_str::<World>("").unwrap(), World::open_floor());
        assert!(toml::from_str::<World>("fog = 1.0").is_err());
        assert!(toml::from_str::<World>("boxes = [{ min_m = [0, 0, 0] }]").is_err());
    }

    #[test]
    fn validation_names_the_field() {
        let field = |w: World| match w.validate() {
            Err(CameraError::Parameter { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        let mut w = World::corridor(10.0, 2.0, 2.5).unwrap();
        assert_eq!(w.validate(), Ok(()));
        w.boxes[1].max_m[2] = -3.0;
        assert_eq!(field(w.clone()), "boxes[1].max_m[2]");
        w.boxes[1].max_m[2] = f64::NAN;
        assert_eq!(field(w), "boxes[1].max_m[2]");
        assert_eq!(
            World::corridor(10.0, -2.0, 2.5).map_err(|e| e.to_string()),
            Err("width_m must be positive and finite, not -2".to_owned())
        );
        let w = World {
            ceiling_height_m: Some(0.0),
            ..World::default()
        };
        assert_eq!(field(w), "ceiling_height_m");
    }

    #[test]
    fn corridor_walls_are_where_asked() {
        let w = World::corridor(20.0, 2.0, 2.5).unwrap();
        let p = Vector3::new(5.0, 0.3, -1.0);
        assert!((w.distance_to_nearest_box(p).unwrap() - 0.7).abs() < 1e-12);
        let right = w.frontal_distance(p, Vector3::y()).unwrap();
        let left = w.frontal_distance(p, -Vector3::y() * 3.0).unwrap();
        assert!((right - 0.7).abs() < 1e-12 && (left - 1.3).abs() < 1e-12);
        assert_eq!(w.frontal_distance(p, Vector3::x()), None);
        // Over the top of the 2.5 m walls: nothing.
        assert_eq!(
            w.frontal_distance(Vector3::new(5.0, 0.0, -3.0), Vector3::y()),
            None
        );
        assert_eq!(World::open_floor().distance_to_nearest_box(p), None);
    }

    #[test]
    fn frontal_distance_to_a_wall_ahead() {
        let w = World {
            boxes: vec![AxisBox::new([4.0, -2.0, -3.0], [4.2, 2.0, 0.0])],
            ..World::default()
        };
        let p = Vector3::new(1.0, 0.5, -1.0);
        assert!((w.frontal_distance(p, Vector3::x()).unwrap() - 3.0).abs() < 1e-12);
        let diagonal = Vector3::new(1.0, 1.0, 0.0);
        let d = w
            .frontal_distance(Vector3::new(1.0, -1.5, -1.0), diagonal)
            .unwrap();
        assert!((d - 3.0 * 2f64.sqrt()).abs() < 1e-12, "{d}");
        assert_eq!(w.frontal_distance(p, -Vector3::x()), None);
        assert_eq!(w.frontal_distance(p, Vector3::zeros()), None);
        assert_eq!(
            w.frontal_distance(p, Vector3::new(f64::NAN, 0.0, 0.0)),
            None
        );
        let inside = Vector3::new(4.1, 0.0, -1.0);
        assert_eq!(w.frontal_distance(inside, Vector3::x()), Some(0.0));
        assert_eq!(w.distance_to_nearest_box(inside), Some(0.0));
        // A ray along a face's plane, from on it, sees the box.
        let on_face = Vector3::new(4.0, -3.0, -1.0);
        assert!((w.frontal_distance(on_face, Vector3::y()).unwrap() - 1.0).abs() < 1e-12);
    }
}
