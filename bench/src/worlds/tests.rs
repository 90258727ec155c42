use nalgebra::Vector3;
use proptest::prelude::*;

use super::*;
use crate::scenario::Scenario;

fn shipped() -> Family {
    let path =
        Path::new(&std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"))
            .join("../worlds/corridors.toml");
    Family::load(&path).unwrap()
}

/// The widest free interval across the corridor (y in [−half, half]) left by `obstacle`'s
/// boxes that reach above `top_m` (m above the floor).
fn widest_gap(obstacle: &Obstacle, half: f64, top_m: f64) -> f64 {
    let mut spans: Vec<(f64, f64)> = obstacle
        .boxes
        .iter()
        .filter(|b| -b.min_m[2] > top_m)
        .map(|b| (b.min_m[1], b.max_m[1]))
        .collect();
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut widest, mut from) = (0.0f64, -half);
    for (left, right) in spans {
        widest = widest.max(left - from);
        from = from.max(right);
    }
    widest.max(half - from)
}

fn check_world(family: &Family, w: &GeneratedWorld) -> Result<(), TestCaseError> {
    let half = w.width_m / 2.0;
    prop_assert!(w.world.validate().is_ok(), "{:?}", w.world.validate());
    prop_assert!((family.corridor.width_m[0]..=family.corridor.width_m[1]).contains(&w.width_m));
    // Nothing within 1 m of the start at the take-off altitude.
    let start = Vector3::new(0.0, 0.0, -w.altitude_m);
    let clear = w.world.distance_to_nearest_box(start).unwrap();
    prop_assert!(clear >= half.min(1.0) - 1e-9, "{clear} m from the start");
    // In a row, apart, inside the corridor; a full wall only last.
    for pair in w.obstacles.windows(2) {
        prop_assert!(pair[1].near_x_m - pair[0].far_x_m >= family.obstacles.spacing_m[0] - 1e-9);
        prop_assert!(pair[0].kind.passable(), "an obstacle after a dead end");
    }
    for o in &w.obstacles {
        prop_assert!(o.far_x_m > o.near_x_m && o.far_x_m - o.near_x_m <= generate::MAX_DEPTH_M);
        for b in &o.boxes {
            prop_assert!(b.min_m[1] >= -half - 1e-9 && b.max_m[1] <= half + 1e-9);
            prop_assert!(b.min_m[0] >= o.near_x_m - 1e-9 && b.max_m[0] <= o.far_x_m + 1e-9);
        }
        let climbable_top_m = w.altitude_m + MAX_CLIMB_M - family.flight.margin_m;
        match o.kind {
            ObstacleKind::Box | ObstacleKind::Pillar | ObstacleKind::Opening => {
                // A way round at least MIN_GAP_M wide, at any height.
                prop_assert!(widest_gap(o, half, 0.0) >= MIN_GAP_M - 1e-9, "{o:?}");
            }
            ObstacleKind::LowWall => {
                // Across the whole way, but below what a climb reaches.
                prop_assert!(widest_gap(o, half, 0.0) < 1e-9);
                prop_assert!(widest_gap(o, half, climbable_top_m) >= 2.0 * half - 1e-9);
            }
            ObstacleKind::FullWall => {
                prop_assert!(widest_gap(o, half, family.corridor.wall_height_m - 1e-6) < 1e-9);
            }
        }
    }
    // The goal inside the corridor, beyond every obstacle; the expectations as the
    // geometry says.
    match w.goal_x_m() {
        Some(goal) => {
            prop_assert!(goal < w.length_m - 1.0);
            prop_assert!(w.obstacles.iter().all(|o| o.far_x_m < goal));
            prop_assert_eq!(w.expect.final_x_min_m, Some(goal));
            prop_assert_eq!(w.expect.dead_end, Some(false));
        }
        None => {
            prop_assert_eq!(w.expect.dead_end, Some(true));
            prop_assert_eq!(w.expect.final_x_min_m, None);
        }
    }
    prop_assert_eq!(
        w.expect.obstacle_alarm,
        w.obstacles.is_empty().then_some(false)
    );
    prop_assert_eq!(w.expect.collisions, Some(0));
    // It reads back as the scenario it says it is.
    let scenario = Scenario::parse(&w.to_scenario_toml(), &w.name)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(&scenario.bench.world, &w.world);
    prop_assert_eq!(&scenario.expect, &w.expect);
    prop_assert_eq!(&scenario.mission, &w.mission);
    prop_assert_eq!(&scenario.name, &w.name);
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn every_generated_world_is_valid_and_says_what_its_geometry_gives(seed in 0u64..1_000_000) {
        let family = shipped();
        check_world(&family, &generate(&family, seed))?;
    }

    #[test]
    fn narrow_corridors_and_long_rows_are_valid_too(seed in 0u64..1_000_000, count in 1usize..=4) {
        let mut family = shipped();
        family.corridor.width_m = [MIN_GAP_M + 0.3, 2.5];
        family.obstacles.count = [count, count];
        family.corridor.length_m = 60.0;
        family.validate().unwrap();
        let world = generate(&family, seed);
        prop_assert!(!world.obstacles.is_empty());
        check_world(&family, &world)?;
    }
}

#[test]
fn the_same_family_and_seed_give_the_same_world_and_two_seeds_differ() {
    let family = shipped();
    assert_eq!(generate(&family, 7), generate(&family, 7));
    assert_ne!(generate(&family, 7).world, generate(&family, 8).world);
    // Another family's name draws other worlds from the same seed.
    let other = Family {
        name: "halls".into(),
        ..family.clone()
    };
    assert_ne!(generate(&family, 7).world, generate(&other, 7).world);
}

#[test]
fn the_shipped_family_draws_every_kind_open_and_closed_worlds_and_empty_ones() {
    let family = shipped();
    let worlds: Vec<GeneratedWorld> = (family.tuning_seeds[0]..=family.tuning_seeds[1])
        .map(|seed| generate(&family, seed))
        .collect();
    for kind in [
        ObstacleKind::Box,
        ObstacleKind::Pillar,
        ObstacleKind::LowWall,
        ObstacleKind::Opening,
        ObstacleKind::FullWall,
    ] {
        assert!(
            worlds
                .iter()
                .any(|w| w.obstacles.iter().any(|o| o.kind == kind)),
            "no {kind:?} in the tuning set"
        );
    }
    assert!(worlds.iter().any(|w| w.closed()));
    assert!(worlds.iter().any(|w| w.obstacles.is_empty()));
    assert!(worlds.iter().any(|w| w.width_m < 3.0));
}

#[test]
fn bad_families_are_refused_with_the_field() {
    let text = std::fs::read_to_string(
        Path::new(&std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"))
            .join("../worlds/corridors.toml"),
    )
    .unwrap();
    for (from, to, field) in [
        (
            "evaluation_seeds = [1000, 1199]",
            "evaluation_seeds = [50, 1199]",
            "overlap",
        ),
        (
            "width_m = [2.5, 10.0]",
            "width_m = [1.0, 10.0]",
            "corridor.width_m",
        ),
        (
            "wall_height_m = 3.5",
            "wall_height_m = 2.5",
            "corridor.wall_height_m",
        ),
        ("length_m = 36.0", "length_m = 20.0", "corridor.length_m"),
        ("count = [0, 3]", "count = [3, 1]", "obstacles.count"),
        ("full_wall = 0.5", "full_wall = -1.0", "obstacles.kinds"),
        ("margin_m = 0.3", "margin = 0.3", "unknown field"),
    ] {
        assert!(text.contains(from), "{from}");
        let error = Family::parse(&text.replace(from, to), "f.toml")
            .unwrap_err()
            .to_string();
        assert!(
            error.contains(field) && error.starts_with("f.toml"),
            "{to}: {error}"
        );
    }
}

#[test]
fn seeds_are_read_as_a_range() {
    assert_eq!(parse_seeds("3-7"), Ok([3, 7]));
    assert_eq!(parse_seeds("12"), Ok([12, 12]));
    assert!(parse_seeds("7-3").unwrap_err().contains("after the last"));
    assert!(parse_seeds("a-3").unwrap_err().contains("not a seed"));
}
