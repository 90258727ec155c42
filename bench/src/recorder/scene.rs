//! The 3D scene of a run for Foxglove: the world's boxes as cubes in the `world` frame, and
//! the vehicle's true pose as the transform `world → base_link`.

use foxglove::messages::{
    Color, CubePrimitive, FrameTransform, Pose, SceneEntity, SceneUpdate, Vector3,
};
use protocol::SimTime;
use protocol::foxglove::{BODY_FRAME, WORLD_FRAME, quaternion_rpy, timestamp, transform};
use protocol::link::bench::VehicleTruth;

use crate::camera::World;

/// The boxes of `world` as one entity of cubes (lifetime forever), stamped `t`.
pub fn world_scene(world: &World, t: SimTime) -> SceneUpdate {
    let cubes = world
        .boxes
        .iter()
        .map(|b| {
            let centre = [0, 1, 2].map(|k| 0.5 * (b.min_m[k] + b.max_m[k]));
            let size = [0, 1, 2].map(|k| b.max_m[k] - b.min_m[k]);
            CubePrimitive {
                pose: Some(Pose {
                    position: Some(Vector3 {
                        x: centre[0],
                        y: centre[1],
                        z: centre[2],
                    }),
                    orientation: Some(quaternion_rpy([0.0; 3])),
                }),
                size: Some(Vector3 {
                    x: size[0],
                    y: size[1],
                    z: size[2],
                }),
                color: Some(Color {
                    r: 0.55,
                    g: 0.6,
                    b: 0.7,
                    a: 0.8,
                }),
            }
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(t)),
            frame_id: WORLD_FRAME.into(),
            id: "obstacles".into(),
            cubes,
            ..Default::default()
        }],
    }
}

/// The true pose of the body in the world.
pub fn truth_pose(truth: &VehicleTruth) -> FrameTransform {
    transform(
        truth.t_us,
        WORLD_FRAME,
        BODY_FRAME,
        truth.position_m,
        quaternion_rpy(truth.attitude_rad),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::AxisBox;

    #[test]
    fn boxes_become_cubes_at_their_centre() {
        let world = World {
            boxes: vec![AxisBox::new([4.0, -2.0, -3.0], [4.2, 2.0, 0.0])],
            ..World::default()
        };
        let scene = world_scene(&world, SimTime::ZERO);
        let cube = &scene.entities[0].cubes[0];
        let p = cube.pose.unwrap().position.unwrap();
        assert_eq!((p.x, p.y, p.z), (4.1, 0.0, -1.5));
        let s = cube.size.unwrap();
        assert!((s.x - 0.2).abs() < 1e-12 && s.y == 4.0 && s.z == 3.0);
        assert_eq!(scene.entities[0].frame_id, "world");
    }

    #[test]
    fn the_pose_is_the_truth() {
        let truth = VehicleTruth {
            t_us: SimTime::from_micros(2_000_000),
            position_m: [1.0, 2.0, -1.0],
            velocity_m_s: [0.0; 3],
            attitude_rad: [0.0, 0.0, 0.0],
            body_rates_rad_s: [0.0; 3],
            esc_commands: [0; 4],
        };
        let pose = truth_pose(&truth);
        let t = pose.translation.unwrap();
        assert_eq!((t.x, t.y, t.z), (1.0, 2.0, -1.0));
        assert_eq!(pose.rotation.unwrap().w, 1.0);
        assert_eq!(pose.timestamp.unwrap().sec(), 2);
    }
}
