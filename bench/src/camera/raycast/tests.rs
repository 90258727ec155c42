use std::f64::consts::{FRAC_PI_2, FRAC_PI_6};

use protocol::link::CameraId;

use super::*;
use crate::camera::footprint::Taps;
use crate::camera::texture::Texture;
use crate::camera::world::AxisBox;

const WIDTH: usize = 320;
const HEIGHT: usize = 240;

fn camera(mount: CameraId) -> CameraModel {
    CameraModel {
        mount,
        ..CameraModel::default()
    }
}

fn level() -> UnitQuaternion<f64> {
    UnitQuaternion::identity()
}

fn frame(
    world: &World,
    mount: CameraId,
    position_m: Vector3<f64>,
    attitude: UnitQuaternion<f64>,
) -> Vec<u8> {
    let mut pixels = vec![0; WIDTH * HEIGHT];
    render(world, &camera(mount), position_m, attitude, &mut pixels).unwrap();
    pixels
}

/// The ray of pixel (`i`, `j`): its row's first pixel's and `i` steps along the row.
fn ray(rays: &Rays, i: usize, j: usize) -> Vector3<f64> {
    rays.row(j) + rays.per_column * i as f64
}

/// What a camera at `origin_m` sees through each pixel, ray by ray, among all the boxes: the
/// reference for the renderer's lanes.
struct RayByRay<'a> {
    world: &'a World,
    seeds: Seeds,
    all: Vec<usize>,
    origin_m: Vector3<f64>,
    per_focal_px: f64,
}

impl<'a> RayByRay<'a> {
    fn new(world: &'a World, camera: &CameraModel, origin_m: Vector3<f64>) -> Self {
        Self {
            world,
            seeds: Seeds::of(world),
            all: (0..world.boxes.len()).collect(),
            origin_m,
            per_focal_px: 1.0 / camera.focal_px(),
        }
    }

    /// The texture seed of the face that the pixel ray `direction` (camera-frame z component
    /// 1, so that the hit's t is its depth) hits, the point hit as the face's two world
    /// coordinates (s, t) m, and the taps the pixel's footprint there is read as.
    fn face_hit(&self, direction: &Vector3<f64>) -> Option<(u64, f64, f64, Taps)> {
        let (world, origin_m) = (self.world, &self.origin_m);
        let hit = first_hit(world, &self.all, origin_m, direction)?;
        let inverse = direction.map(|c| slab_inverse(1.0 / c));
        let (seed, axis) = match hit.surface {
            Surface::Floor => (self.seeds.floor, 2),
            Surface::Ceiling => (self.seeds.ceiling, 2),
            Surface::Box(i) => {
                let b = &world.boxes[i];
                let (_, inside) = b.ray_hit(origin_m, &inverse);
                let axis = b.hit_axis(origin_m, &inverse, inside);
                (self.seeds.of_face(i, axis, direction[axis], inside), axis)
            }
        };
        let point = origin_m + direction * hit.t;
        let ((s_m, t_m), along) = match axis {
            0 => ((point.y, point.z), [direction.y, direction.z]),
            1 => ((point.x, point.z), [direction.x, direction.z]),
            _ => ((point.x, point.y), [direction.x, direction.y]),
        };
        let taps = Taps::of(hit.t, self.per_focal_px, inverse[axis], along);
        Some((seed, s_m, t_m, taps))
    }

    /// The grey level the pixel ray `direction` sees through `texels`.
    fn shade(&self, direction: &Vector3<f64>, texels: &mut TexelCache) -> u8 {
        match self.face_hit(direction) {
            None => SKY_LEVEL,
            Some((seed, s_m, t_m, taps)) => grey_level(mean_of_taps(s_m, t_m, &taps, |s, t, f| {
                texels.brightness(Texture::new(seed), s, t, f)
            })),
        }
    }
}

/// The mean brightness of the taps of a hit at (`s_m`, `t_m`), each read by `brightness`
/// (at a point and a footprint), summed in the taps' order as the renderer's lanes sum them.
fn mean_of_taps(
    s_m: f64,
    t_m: f64,
    taps: &Taps,
    mut brightness: impl FnMut(f64, f64, f64) -> f64,
) -> f64 {
    let mut sum = 0.0;
    for k in 0..taps.count as usize {
        let [ds, dt] = taps.offset_m(k);
        sum += brightness(s_m + ds, t_m + dt, taps.footprint_m);
    }
    sum / taps.count
}

/// A wall across the way, its near face at x = `x_m`.
fn wall_ahead(x_m: f64) -> World {
    World {
        boxes: vec![AxisBox::new([x_m, -20.0, -20.0], [x_m + 0.2, 20.0, 0.0])],
        ..World::default()
    }
}

/// The standard deviation of the grey levels.
pub(in crate::camera) fn std_dev(pixels: &[u8]) -> f64 {
    let n = pixels.len() as f64;
    let mean = pixels.iter().map(|&p| f64::from(p)).sum::<f64>() / n;
    (pixels
        .iter()
        .map(|&p| (f64::from(p) - mean).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

/// Shi–Tomasi corners: pixels whose 3×3 structure tensor (central-difference gradients, grey
/// levels per px) has a smaller eigenvalue above `threshold` and the largest within 7×7.
fn corners(pixels: &[u8], threshold: f64) -> usize {
    let at = |i: usize, j: usize| f64::from(pixels[j * WIDTH + i]);
    let mut gradient = vec![(0.0, 0.0); WIDTH * HEIGHT];
    for j in 1..HEIGHT - 1 {
        for i in 1..WIDTH - 1 {
            gradient[j * WIDTH + i] = (
                (at(i + 1, j) - at(i - 1, j)) / 2.0,
                (at(i, j + 1) - at(i, j - 1)) / 2.0,
            );
        }
    }
    let mut score = vec![0.0; WIDTH * HEIGHT];
    for j in 2..HEIGHT - 2 {
        for i in 2..WIDTH - 2 {
            let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
            for (gx, gy) in (j - 1..=j + 1)
                .flat_map(|y| (i - 1..=i + 1).map(move |x| (x, y)))
                .map(|(x, y)| gradient[y * WIDTH + x])
            {
                (a, b, c) = (a + gx * gx, b + gx * gy, c + gy * gy);
            }
            score[j * WIDTH + i] = (a + c) / 2.0 - (((a - c) / 2.0).powi(2) + b * b).sqrt();
        }
    }
    let mut count = 0;
    for j in 5..HEIGHT - 5 {
        for i in 5..WIDTH - 5 {
            let s = score[j * WIDTH + i];
            let peak = (j - 3..=j + 3)
                .flat_map(|y| (i - 3..=i + 3).map(move |x| (x, y)))
                .all(|(x, y)| score[y * WIDTH + x] <= s);
            if s > threshold && peak {
                count += 1;
            }
        }
    }
    count
}

/// Mean squared difference between `b` and `a` shifted by (dx, dy) px, bilinear, over the
/// central half of the image: small when b(u, v) = a(u + dx, v + dy).
fn shifted_difference(a: &[u8], b: &[u8], dx: f64, dy: f64) -> f64 {
    let sample = |x: f64, y: f64| {
        let (i, j) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = (x - x.floor(), y - y.floor());
        let p = |i: usize, j: usize| f64::from(a[j * WIDTH + i]);
        let top = p(i, j) * (1.0 - fx) + p(i + 1, j) * fx;
        let bottom = p(i, j + 1) * (1.0 - fx) + p(i + 1, j + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    };
    let (mut sum, mut n) = (0.0, 0.0);
    for j in HEIGHT / 4..3 * HEIGHT / 4 {
        for i in WIDTH / 4..3 * WIDTH / 4 {
            let d = f64::from(b[j * WIDTH + i]) - sample(i as f64 + dx, j as f64 + dy);
            (sum, n) = (sum + d * d, n + 1.0);
        }
    }
    sum / n
}

/// The (dx, dy) minimising [`shifted_difference`]: whole pixels in ±4, then 0.01 px steps
/// along each axis in turn.
fn image_shift(a: &[u8], b: &[u8]) -> (f64, f64) {
    let argmin = |candidates: Vec<(f64, f64)>| {
        candidates
            .into_iter()
            .min_by(|p, q| {
                shifted_difference(a, b, p.0, p.1).total_cmp(&shifted_difference(a, b, q.0, q.1))
            })
            .unwrap()
    };
    let whole = argmin(
        (-4..=4)
            .flat_map(|y| (-4..=4).map(move |x| (f64::from(x), f64::from(y))))
            .collect(),
    );
    let steps = || (-100..=100).map(|k| f64::from(k) * 0.01);
    let dx = argmin(steps().map(|s| (whole.0 + s, whole.1)).collect()).0;
    let dy = argmin(steps().map(|s| (dx, whole.1 + s)).collect()).1;
    (dx, dy)
}

#[test]
fn cam_d_centre_ray_hits_the_floor_below_and_forward_is_plus_u() {
    let c = camera(CameraId::Down);
    let position = Vector3::new(2.0, -1.0, -1.0);
    for yaw_rad in [0.0, FRAC_PI_2, 2.5] {
        let attitude = UnitQuaternion::from_euler_angles(0.0, 0.0, yaw_rad);
        let ray = attitude * c.ray_direction_body(159.5, 119.5);
        let hit = cast_ray(&World::open_floor(), position, ray).unwrap();
        assert_eq!(hit.surface, Surface::Floor);
        assert!((hit.point_m - Vector3::new(2.0, -1.0, 0.0)).norm() < 1e-12);
        assert!((hit.distance_m - 1.0).abs() < 1e-12);
        // A floor point 0.1 m ahead of the vehicle: 16 px right of the centre column.
        let forward = attitude * Vector3::x();
        let point_body = attitude.inverse() * (hit.point_m + 0.1 * forward - position);
        let (u, v) = c.project_body(point_body).unwrap();
        assert!(
            (u - 175.5).abs() < 1e-9 && (v - 119.5).abs() < 1e-9,
            "{u} {v}"
        );
    }
}

#[test]
fn cam_f_sees_a_wall_2_m_ahead_in_the_centre() {
    let world = wall_ahead(2.0);
    let position = Vector3::new(0.0, 0.0, -1.0);
    let c = camera(CameraId::Front);
    let hit = cast_ray(&world, position, c.ray_direction_body(159.5, 119.5)).unwrap();
    assert_eq!(hit.surface, Surface::Box(0));
    assert!((hit.distance_m - 2.0).abs() < 1e-12);
    let depth = depth_along_axis(&world, &c, position, level()).unwrap();
    assert!((depth - 2.0).abs() < 1e-12);
    assert!((world.frontal_distance(position, Vector3::x()).unwrap() - 2.0).abs() < 1e-12);
    let pixels = frame(&world, CameraId::Front, position, level());
    let centre: Vec<u8> = (100..140)
        .flat_map(|j| pixels[j * WIDTH + 140..j * WIDTH + 180].to_vec())
        .collect();
    assert!(std_dev(&centre) > 15.0, "{}", std_dev(&centre));
}

#[test]
fn every_pixel_is_written_and_the_sky_is_mid_grey() {
    let mut pixels = vec![7; WIDTH * HEIGHT];
    let position = Vector3::new(0.0, 0.0, -1.0);
    render(
        &World::open_floor(),
        &camera(CameraId::Front),
        position,
        level(),
        &mut pixels,
    )
    .unwrap();
    // Above the horizon (the centre row), nothing: sky.
    assert!(pixels[..WIDTH * 119].iter().all(|&p| p == 128));
    // Below it, the floor, fading to grey towards the horizon.
    assert!(std_dev(&pixels[WIDTH * 200..]) > 20.0);
    // A pose that is not finite sees only sky.
    let mut pixels = vec![7; WIDTH * HEIGHT];
    let nowhere = Vector3::new(f64::NAN, 0.0, -1.0);
    render(
        &wall_ahead(2.0),
        &camera(CameraId::Down),
        nowhere,
        level(),
        &mut pixels,
    )
    .unwrap();
    assert!(pixels.iter().all(|&p| p == 128));
}

#[test]
fn renders_are_deterministic_and_differ_between_seeds() {
    let position = Vector3::new(0.3, -0.2, -1.2);
    let attitude = UnitQuaternion::from_euler_angles(0.05, -0.1, 0.7);
    let world = |seed| World {
        seed,
        ..World::corridor(10.0, 2.0, 2.5).unwrap()
    };
    for mount in [CameraId::Down, CameraId::Front] {
        let a = frame(&world(1), mount, position, attitude);
        assert_eq!(a, frame(&world(1), mount, position, attitude));
        let b = frame(&world(2), mount, position, attitude);
        let differ = a
            .iter()
            .zip(&b)
            .filter(|(p, q)| p.abs_diff(**q) > 8)
            .count();
        assert!(differ > a.len() / 2, "{mount:?}: {differ}");
    }
}

#[test]
fn frames_have_structure_from_0_3_to_5_m() {
    let down = |altitude_m: f64| {
        let p = Vector3::new(0.0, 0.0, -altitude_m);
        frame(&World::open_floor(), CameraId::Down, p, level())
    };
    let front = |distance_m: f64| {
        // Halfway up the 20 m wall, which then fills the view.
        let p = Vector3::new(0.0, 0.0, -10.0);
        frame(&wall_ahead(distance_m), CameraId::Front, p, level())
    };
    let one_metre = down(1.0);
    assert!(std_dev(&one_metre) > 25.0, "{}", std_dev(&one_metre));
    let n = corners(&one_metre, 900.0);
    assert!(n >= 100, "{n} corners at 1 m");
    for (name, pixels) in [
        ("cam_d 0.3 m", down(0.3)),
        ("cam_d 5 m", down(5.0)),
        ("cam_f 0.3 m", front(0.3)),
        ("cam_f 5 m", front(5.0)),
    ] {
        let (s, n) = (std_dev(&pixels), corners(&pixels, 900.0));
        assert!(s > 25.0 && n >= 100, "{name}: σ {s}, {n} corners");
    }
}

#[test]
fn moving_1_cm_shifts_cam_d_image_by_f_times_1_cm() {
    let world = World::open_floor();
    let shift_px = camera(CameraId::Down).focal_px() * 0.01;
    let a = frame(
        &world,
        CameraId::Down,
        Vector3::new(0.0, 0.0, -1.0),
        level(),
    );
    // 1 cm forward: b(u, v) = a(u + f · 0.01, v), the floor moved towards −u.
    let b = frame(
        &world,
        CameraId::Down,
        Vector3::new(0.01, 0.0, -1.0),
        level(),
    );
    let (dx, dy) = image_shift(&a, &b);
    assert!(
        (dx - shift_px).abs() < 0.3 && dy.abs() < 0.3,
        "({dx}, {dy}) px"
    );
    // 1 cm right: b(u, v) = a(u, v + f · 0.01), the floor moved towards −v (image up).
    let c = frame(
        &world,
        CameraId::Down,
        Vector3::new(0.0, 0.01, -1.0),
        level(),
    );
    let (dx, dy) = image_shift(&a, &c);
    assert!(
        dx.abs() < 0.3 && (dy - shift_px).abs() < 0.3,
        "({dx}, {dy}) px"
    );
}

#[test]
fn ceiling_and_box_hits() {
    let world = World {
        ceiling_height_m: Some(3.0),
        boxes: vec![AxisBox::new([1.0, -0.5, -0.5], [2.0, 0.5, 0.0])],
        ..World::default()
    };
    let nose_up = UnitQuaternion::from_euler_angles(0.0, FRAC_PI_2, 0.0);
    let front = camera(CameraId::Front);
    let below = Vector3::new(0.0, 0.0, -1.0);
    let hit = cast_ray(&world, below, nose_up * Vector3::x()).unwrap();
    assert_eq!(hit.surface, Surface::Ceiling);
    assert!((hit.distance_m - 2.0).abs() < 1e-12);
    let depth = depth_along_axis(&world, &front, below, nose_up).unwrap();
    assert!((depth - 2.0).abs() < 1e-12);
    let ceiling = frame(&world, CameraId::Front, below, nose_up);
    assert!(std_dev(&ceiling) > 20.0);
    // cam_d over the low box: its top, 1 m down.
    let down = camera(CameraId::Down);
    let above = Vector3::new(1.5, 0.0, -1.5);
    let hit = cast_ray(&world, above, Vector3::z()).unwrap();
    assert_eq!(hit.surface, Surface::Box(0));
    assert!((hit.point_m - Vector3::new(1.5, 0.0, -0.5)).norm() < 1e-12);
    assert!((depth_along_axis(&world, &down, above, level()).unwrap() - 1.0).abs() < 1e-12);
    // The box's faces wear textures of their own, different from the floor's.
    let top = frame(&world, CameraId::Down, above, level());
    let floor_only = frame(&World::open_floor(), CameraId::Down, above, level());
    let centre = |p: &[u8]| p[120 * WIDTH + 150..120 * WIDTH + 170].to_vec();
    assert_ne!(centre(&top), centre(&floor_only));
    // From inside the box, its inner faces.
    let inside = Vector3::new(1.5, 0.0, -0.25);
    let hit = cast_ray(&world, inside, Vector3::x()).unwrap();
    assert_eq!(hit.surface, Surface::Box(0));
    assert!((hit.distance_m - 0.5).abs() < 1e-12);
    let mut pixels = vec![0; WIDTH * HEIGHT];
    render(&world, &front, inside, level(), &mut pixels).unwrap();
}

#[test]
fn depth_along_axis_matches_geometry() {
    let world = World::open_floor();
    let position = Vector3::new(3.0, 1.0, -1.0);
    let down = camera(CameraId::Down);
    let front = camera(CameraId::Front);
    let rolled = UnitQuaternion::from_euler_angles(FRAC_PI_6, 0.0, 0.4);
    let d = depth_along_axis(&world, &down, position, rolled).unwrap();
    assert!((d - 1.0 / FRAC_PI_6.cos()).abs() < 1e-12, "{d}");
    let nose_down = UnitQuaternion::from_euler_angles(0.0, -FRAC_PI_6, 1.0);
    let d = depth_along_axis(&world, &front, position, nose_down).unwrap();
    assert!((d - 2.0).abs() < 1e-12, "{d}");
    assert_eq!(depth_along_axis(&world, &front, position, level()), None);
    let upside_down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    assert_eq!(depth_along_axis(&world, &down, position, upside_down), None);
    let corridor = World::corridor(10.0, 2.0, 2.5).unwrap();
    let yawed_right = UnitQuaternion::from_euler_angles(0.0, 0.0, FRAC_PI_2);
    let d = depth_along_axis(&corridor, &front, Vector3::new(5.0, 0.3, -1.0), yawed_right);
    assert!((d.unwrap() - 0.7).abs() < 1e-12);
}

#[test]
fn render_rejects_a_wrong_buffer_or_camera() {
    let mut pixels = vec![0; WIDTH * HEIGHT - 1];
    let err = render(
        &World::open_floor(),
        &camera(CameraId::Down),
        Vector3::new(0.0, 0.0, -1.0),
        level(),
        &mut pixels,
    );
    assert!(matches!(
        err,
        Err(CameraError::BufferSize { found: 76_799, .. })
    ));
    let bad = CameraModel {
        fov_x_rad: 4.0,
        ..CameraModel::default()
    };
    let err = render(
        &World::open_floor(),
        &bad,
        Vector3::zeros(),
        level(),
        &mut pixels,
    );
    assert!(matches!(err, Err(CameraError::Parameter { .. })));
}

/// A corridor under a ceiling, a box across part of the way and one behind the start.
fn boxed_corridor() -> World {
    let mut world = World::corridor(8.0, 2.0, 2.5).unwrap();
    world.ceiling_height_m = Some(3.0);
    world
        .boxes
        .push(AxisBox::new([3.0, -1.0, -2.0], [3.3, 0.2, 0.0]));
    world
        .boxes
        .push(AxisBox::new([-2.0, -0.3, -0.6], [-1.5, 0.3, 0.0]));
    world
}

/// Poses in [`boxed_corridor`], the last inside the box across the way.
fn boxed_corridor_poses() -> [(Vector3<f64>, UnitQuaternion<f64>); 4] {
    [
        (Vector3::new(0.5, 0.0, -1.0), (0.0, 0.0, 0.0)),
        (Vector3::new(2.0, 0.6, -0.4), (0.3, -0.4, 0.8)),
        (Vector3::new(-1.0, -0.5, -2.0), (-0.2, 0.5, 3.0)),
        (Vector3::new(3.15, -0.5, -1.0), (0.0, 0.0, 1.2)),
    ]
    .map(|(position, (roll, pitch, yaw))| {
        (
            position,
            UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        )
    })
}

#[test]
fn culling_boxes_out_of_view_changes_no_pixel() {
    let world = boxed_corridor();
    let all: Vec<usize> = (0..world.boxes.len()).collect();
    let mut culled = 0;
    for (position, attitude) in boxed_corridor_poses() {
        for mount in [CameraId::Down, CameraId::Front] {
            let c = camera(mount);
            let pixels = frame(&world, mount, position, attitude);
            let m = (attitude.to_rotation_matrix() * c.body_from_camera()).into_inner();
            culled += all.len() - visible_corners(&world, &c, &position, &m).len();
            let (reference, mut texels) =
                (RayByRay::new(&world, &c, position), TexelCache::default());
            let rays = Rays::new(&c, &m);
            for (k, &p) in pixels.iter().enumerate() {
                let expected = reference.shade(&ray(&rays, k % WIDTH, k / WIDTH), &mut texels);
                assert_eq!(p, expected, "{mount:?} at {position:?}, pixel {k}");
            }
        }
    }
    assert!(culled >= 8, "{culled}");
}

#[test]
fn every_vector_unit_draws_the_same_image() {
    // Odd sizes, so that the last tiles are short.
    let world = boxed_corridor();
    let units = VectorUnit::every_detected();
    let mut differing_pixels = vec![0; units.len()];
    for (position, attitude) in boxed_corridor_poses() {
        for mount in [CameraId::Down, CameraId::Front] {
            let c = CameraModel {
                width: 157,
                height: 83,
                ..camera(mount)
            };
            let images: Vec<_> = units
                .iter()
                .map(|&unit| {
                    let mut pixels = vec![0; 157 * 83];
                    Renderer::default()
                        .render_on(unit, &world, &c, position, attitude, &mut pixels)
                        .unwrap();
                    pixels
                })
                .collect();
            let baseline = &images[0];
            for (differing, image) in differing_pixels.iter_mut().zip(&images) {
                *differing += baseline.iter().zip(image).filter(|(a, b)| a != b).count();
            }
            assert!(
                std_dev(baseline) > 5.0,
                "{mount:?} at {position:?} sees structure"
            );
        }
    }
    assert_eq!(differing_pixels, vec![0; units.len()], "{units:?}");
}

#[test]
fn a_renderer_kept_between_frames_draws_pixel_for_pixel_the_ray_by_ray_image() {
    // A box half across the view, so that tiles see different things; odd sizes, so that
    // the last tiles are short.
    let world = World {
        boxes: vec![AxisBox::new([3.0, -0.5, -2.0], [3.5, 4.0, 0.0])],
        ..World::default()
    };
    let camera = CameraModel {
        width: 97,
        height: 61,
        mount: CameraId::Front,
        ..CameraModel::default()
    };
    let mut renderer = Renderer::default();
    let mut pixels = vec![0; 97 * 61];
    // A frame from elsewhere first: the renderer holds texels when it draws the one tested.
    for position in [Vector3::new(0.4, 0.3, -1.2), Vector3::new(0.0, 0.0, -1.0)] {
        let attitude = UnitQuaternion::from_euler_angles(0.05, -0.1, 0.2);
        renderer
            .render(&world, &camera, position, attitude, &mut pixels)
            .unwrap();
    }
    let (position, attitude) = (
        Vector3::new(0.0, 0.0, -1.0),
        UnitQuaternion::from_euler_angles(0.05, -0.1, 0.2),
    );
    let world_from_camera =
        (attitude.to_rotation_matrix() * camera.body_from_camera()).into_inner();
    let per_focal_px = 1.0 / camera.focal_px();
    let (reference, mut texels) = (
        RayByRay::new(&world, &camera, position),
        TexelCache::default(),
    );
    let rays = Rays::new(&camera, &world_from_camera);
    for j in 0..61 {
        for i in 0..97 {
            let (cx, cy) = camera.principal_point_px();
            let exact = world_from_camera
                * Vector3::new(
                    (i as f64 - cx) * per_focal_px,
                    (j as f64 - cy) * per_focal_px,
                    1.0,
                );
            let direction = ray(&rays, i, j);
            assert!((direction - exact).norm() < 1e-12, "ray ({i}, {j})");
            let expected = reference.shade(&direction, &mut texels);
            assert_eq!(pixels[j * 97 + i], expected, "pixel ({i}, {j})");
        }
    }
}

/// The image of `world` as the texture itself gives it at each pixel (no texels): the
/// reference the texels approximate.
fn texture_image(
    world: &World,
    c: &CameraModel,
    position: Vector3<f64>,
    q: UnitQuaternion<f64>,
) -> Vec<u8> {
    let m = (q.to_rotation_matrix() * c.body_from_camera()).into_inner();
    let (rays, reference) = (Rays::new(c, &m), RayByRay::new(world, c, position));
    let width = usize::from(c.width);
    (0..width * usize::from(c.height))
        .map(
            |k| match reference.face_hit(&ray(&rays, k % width, k / width)) {
                None => SKY_LEVEL,
                Some((seed, s, t, taps)) => grey_level(mean_of_taps(s, t, &taps, |s, t, f| {
                    Texture::new(seed).brightness(s, t, f)
                })),
            },
        )
        .collect()
}

#[test]
fn the_texels_give_the_texture_s_image() {
    let mut world = wall_ahead(3.0);
    world
        .boxes
        .push(AxisBox::new([2.0, 0.5, -1.0], [2.4, 0.9, 0.0]));
    let tilted = UnitQuaternion::from_euler_angles(0.1, -0.15, 0.3);
    for (mount, position, attitude) in [
        (CameraId::Down, Vector3::new(0.0, 0.0, -1.0), level()),
        (CameraId::Down, Vector3::new(0.3, -0.2, -0.4), tilted),
        (CameraId::Front, Vector3::new(0.0, 0.0, -1.0), level()),
        (CameraId::Front, Vector3::new(1.0, 0.3, -0.7), tilted),
    ] {
        let got = frame(&world, mount, position, attitude);
        let expected = texture_image(&world, &camera(mount), position, attitude);
        let n = got.len() as f64;
        let mean = |v: &[u8]| v.iter().map(|&p| f64::from(p)).sum::<f64>() / n;
        let (mg, me) = (mean(&got), mean(&expected));
        let covariance = got
            .iter()
            .zip(&expected)
            .map(|(&g, &e)| (f64::from(g) - mg) * (f64::from(e) - me))
            .sum::<f64>()
            / n;
        let correlation = covariance / (std_dev(&got) * std_dev(&expected));
        let mean_abs = got
            .iter()
            .zip(&expected)
            .map(|(&g, &e)| (f64::from(g) - f64::from(e)).abs())
            .sum::<f64>()
            / n;
        eprintln!(
            "{mount:?} at {position:?}: correlation {correlation:.3}, mean |difference| {mean_abs:.2}, σ {:.1} vs {:.1}",
            std_dev(&got),
            std_dev(&expected)
        );
        assert!(correlation > 0.9, "{mount:?}: correlation {correlation}");
        assert!(mean_abs < 8.0, "{mount:?}: mean |difference| {mean_abs}");
        assert!(
            std_dev(&got) > 0.8 * std_dev(&expected),
            "{mount:?}: contrast lost"
        );
    }
}
