use super::*;
use crate::camera::AxisBox;
use protocol::SimTime;
use protocol::link::CameraId;
use protocol::link::gcs_to_vehicle::Alarms;
use protocol::link::vehicle_to_gcs::{FlightMode, LoopStats};

fn truth(t_s: f64, x_m: f64, vx_m_s: f64) -> VehicleTruth {
    VehicleTruth {
        t_us: SimTime::from_secs_f64(t_s),
        position_m: [x_m, 0.0, -1.0],
        velocity_m_s: [vx_m_s, 0.0, 0.0],
        attitude_rad: [0.0; 3],
        body_rates_rad_s: [0.0; 3],
        esc_commands: [0; 4],
    }
}

fn guidance(t_s: f64, state: NavState, s_o: bool) -> Guidance {
    Guidance {
        t_us: SimTime::from_secs_f64(t_s),
        camera: CameraId::Down,
        frame_seq: 0,
        capture_us: SimTime::from_secs_f64(t_s),
        staleness_us: 0,
        state,
        flow_x_px_s: None,
        flow_y_px_s: None,
        flow_ref_x_px_s: if state == NavState::Frontal {
            -60.0
        } else {
            0.0
        },
        flow_ref_y_px_s: 0.0,
        climb_rate_ref_m_s: 0.0,
        down_focal_px: Some(160.0),
        divergence_per_s: None,
        eta_per_s: None,
        front_flow_px_s: None,
        front_wma_px_s: None,
        alarms: Alarms {
            s_o,
            ..Alarms::default()
        },
    }
}

fn frame(t_s: f64, flow_x: f64) -> FrameTruth {
    FrameTruth {
        seq: 0,
        capture_us: SimTime::from_secs_f64(t_s),
        body_velocity_m_s: [0.0; 3],
        body_rates_rad_s: [0.0; 3],
        depth_down_m: Some(1.0),
        depth_front_m: None,
        frontal_distance_m: None,
        nearest_obstacle_m: None,
        flow_down_px_s: Some([flow_x, 0.0]),
        divergence_down_per_s: None,
        eta_per_s: None,
    }
}

fn telemetry(failsafe: Failsafe) -> Telemetry {
    Telemetry {
        t_us: SimTime::ZERO,
        seq: 0,
        attitude_rad: [0.0; 3],
        body_rates_rad_s: [0.0; 3],
        altitude_m: 1.0,
        vertical_speed_m_s: 0.0,
        mode: FlightMode::Hovering,
        armed: true,
        failsafe,
        last_command: None,
        loop_stats: LoopStats::default(),
    }
}

/// A wall at x = 5 m; the vehicle flies from 0 at 0.5 m/s, decelerating from 3.5 m to rest at
/// 4 m, then creeps on to 4.8 m.
fn approach() -> (Vec<VehicleTruth>, World) {
    let world = World {
        boxes: vec![AxisBox::new([5.0, -3.0, -3.0], [5.2, 3.0, 0.0])],
        ..World::open_floor()
    };
    let mut truth = Vec::new();
    let mut x: f64 = 0.0;
    for k in 0..2000 {
        let t = k as f64 * 0.01;
        let v = if x < 3.5 {
            0.5
        } else if x < 4.0 && t < 10.0 {
            (0.5 * (4.0 - x) / 0.5).max(0.0)
        } else if t >= 12.0 && x < 4.8 {
            0.2
        } else {
            0.0
        };
        truth.push(self::truth(t, x, v));
        x += v * 0.01;
    }
    (truth, world)
}

fn recorded<'a>(
    truth: &'a [VehicleTruth],
    frames: &'a [FrameTruth],
    guidance: &'a [Guidance],
    telemetry: &'a [Telemetry],
    world: &'a World,
) -> Recorded<'a> {
    Recorded {
        truth,
        frames,
        guidance,
        telemetry,
        world,
        collision_radius_m: 0.3,
        completed: Some(19.0),
        crashed: false,
    }
}

#[test]
fn hovers_between_modes_are_left_out() {
    use NavState::*;
    assert_eq!(
        modes(&[Hover, Frontal, Hover, Lateral, Hover, Frontal, Hover]),
        [Hover, Frontal, Lateral, Frontal, Hover]
    );
    assert_eq!(
        modes(&[
            Hover, Frontal, Hover, Lateral, Hover, Altitude, DeadEnd, Hover
        ]),
        [Hover, Frontal, Lateral, Altitude, DeadEnd, Hover]
    );
    assert_eq!(modes(&[Hover]), [Hover]);
    // A slide, its slide back, the climb.
    assert_eq!(
        modes(&[
            Hover, Frontal, Hover, Lateral, Hover, Lateral, Hover, Altitude, Hover
        ]),
        [Hover, Frontal, Lateral, Altitude, Hover]
    );
}

#[test]
fn collisions_distances_and_the_stop_after_s_o() {
    let (truth, world) = approach();
    let guidance = [
        guidance(0.0, NavState::Hover, false),
        guidance(1.0, NavState::Frontal, false),
        guidance(7.0, NavState::Frontal, true),
        guidance(7.1, NavState::Hover, true),
    ];
    let telemetry = [
        telemetry(Failsafe::None),
        telemetry(Failsafe::LinkLostHover),
        telemetry(Failsafe::None),
    ];
    let expect = Expectations {
        collisions: Some(0),
        min_obstacle_distance_m: Some(0.3),
        stop_distance_min_m: Some(0.5),
        states: Some(vec!["hover".into(), "frontal".into(), "hover".into()]),
        completes: Some(true),
        failsafes: Some(0),
        ..Expectations::default()
    };
    let s = score(
        "k",
        1,
        &recorded(&truth, &[], &guidance, &telemetry, &world),
        &expect,
    );
    // At rest at x ≈ 4.0: 1 m from the wall's face.
    let stop = s.stop_distance_m.unwrap();
    assert!((stop - 1.0).abs() < 0.05, "{stop}");
    assert_eq!(s.obstacle_alarm_s, Some(7.0));
    // It creeps to 4.8 m: one collision (0.2 m < 0.3 m), the least distance 0.2 m.
    assert_eq!(s.collisions, 1);
    assert!((s.min_obstacle_distance_m.unwrap() - 0.2).abs() < 0.01);
    assert_eq!(s.failsafes, 1);
    assert_eq!(
        s.states,
        [NavState::Hover, NavState::Frontal, NavState::Hover]
    );
    assert_eq!(s.time_to_complete_s, Some(19.0));
    // Missed: the collision, the distance, the failsafe.
    assert_eq!(s.failures.len(), 3, "{:?}", s.failures);
    assert!(
        s.failures[0].starts_with("1 collisions"),
        "{:?}",
        s.failures
    );
}

#[test]
fn the_frontal_flow_settles_on_its_reference() {
    let (truth, world) = approach();
    let guidance = [
        guidance(0.0, NavState::Hover, false),
        guidance(1.0, NavState::Frontal, false),
        guidance(9.0, NavState::Hover, false),
    ];
    // From 0 to −60 px/s in 3 s, then ±3 %.
    let frames: Vec<FrameTruth> = (0..300)
        .map(|k| {
            let t = k as f64 / 30.0;
            let flow = if t < 1.0 {
                0.0
            } else if t < 4.0 {
                -60.0 * (t - 1.0) / 3.0
            } else {
                -60.0 * (1.0 + 0.03 * (t * 7.0).sin())
            };
            frame(t, flow)
        })
        .collect();
    let expect = Expectations {
        speed_settle_s: Some(5.0),
        ..Expectations::default()
    };
    let s = score(
        "k",
        1,
        &recorded(&truth, &frames, &guidance, &[], &world),
        &expect,
    );
    let speed = s.speed.clone().unwrap();
    assert_eq!(speed.reference_px_s, -60.0);
    // Within 10 % once past −54 px/s, 2.7 s after the start.
    let settle = speed.settle_time_s.unwrap();
    assert!((settle - 2.7).abs() < 0.05, "{settle}");
    assert!(speed.tracking_error_rms_pct < 3.0 && speed.tracking_error_rms_pct > 1.0);
    assert!(s.failures.is_empty(), "{:?}", s.failures);
    let strict = Expectations {
        speed_settle_s: Some(2.0),
        ..Expectations::default()
    };
    assert_eq!(check(&strict, &s).len(), 1);
}

#[test]
fn stop_distances_must_grow_across_variants() {
    let (truth, world) = approach();
    let run = |d: Option<f64>| RunScore {
        stop_distance_m: d,
        ..score(
            "k",
            1,
            &recorded(&truth, &[], &[], &[], &world),
            &Expectations::default(),
        )
    };
    assert_eq!(
        check_stop_distances(&[run(Some(0.5)), run(Some(0.7)), run(Some(0.9))]),
        None
    );
    assert!(check_stop_distances(&[run(Some(0.5)), run(Some(0.4))]).is_some());
    assert!(check_stop_distances(&[run(Some(0.5)), run(None)]).is_some());
}

/// At 1 m from `t_s`: hovering with a drift along y of `drift_m` over 5 s, then frontal from
/// 5 s (moving 1 m along x), then lateral to the left from 8 s and to the right from 12 s.
fn flight() -> (Vec<VehicleTruth>, Vec<Guidance>) {
    let mut truth = Vec::new();
    for k in 0..1600 {
        let t = k as f64 * 0.01;
        let (x, y) = if t < 5.0 {
            (0.0, 0.04 * t)
        } else if t < 8.0 {
            ((t - 5.0) / 3.0, 0.2)
        } else if t < 12.0 {
            (1.0, 0.2 - 0.2 * (t - 8.0))
        } else {
            (1.0, -0.6 + 0.1 * (t - 12.0))
        };
        let mut sample = self::truth(t, x, 0.0);
        sample.position_m[1] = y;
        // Airborne from 0.5 s.
        sample.position_m[2] = if t < 0.5 { -0.2 } else { -1.0 };
        truth.push(sample);
    }
    let guidance = vec![
        guidance(0.0, NavState::Hover, false),
        guidance(5.0, NavState::Frontal, false),
        guidance(8.0, NavState::Lateral, false),
        guidance(11.9, NavState::Hover, false),
        guidance(12.0, NavState::Lateral, false),
    ];
    (truth, guidance)
}

#[test]
fn hover_drift_final_position_and_sides_come_from_the_truth() {
    let (truth, guidance) = flight();
    let world = World::open_floor();
    let expect = Expectations {
        hover_drift_max_m: Some(0.25),
        final_x_min_m: Some(0.9),
        sides: Some(vec!["left".into()]),
        ..Expectations::default()
    };
    let s = score(
        "k",
        1,
        &recorded(&truth, &[], &guidance, &[], &world),
        &expect,
    );
    // From y = 0.02 at 0.5 s to 0.2 just before 5 s.
    let drift = s.hover_drift_m.unwrap();
    assert!((drift - 0.18).abs() < 0.01, "{drift}");
    assert_eq!(s.sides, [Side::Left, Side::Right]);
    assert_eq!(s.final_position_m.unwrap()[0], 1.0);
    assert!(s.failures.is_empty(), "{:?}", s.failures);
    // Each can fail.
    for (strict, words) in [
        (
            Expectations {
                hover_drift_max_m: Some(0.1),
                ..Expectations::default()
            },
            "drifted",
        ),
        (
            Expectations {
                final_x_min_m: Some(1.5),
                ..Expectations::default()
            },
            "x at least 1.50 m",
        ),
        (
            Expectations {
                sides: Some(vec!["right".into()]),
                ..Expectations::default()
            },
            "lateral sides",
        ),
        (
            Expectations {
                sides: Some(vec!["left".into(), "right".into(), "left".into()]),
                ..Expectations::default()
            },
            "lateral sides",
        ),
        (
            Expectations {
                stop_distance_max_m: Some(1.0),
                ..Expectations::default()
            },
            "at most 1.00 m",
        ),
        (
            Expectations {
                speed_rms_max_pct: Some(1.0),
                ..Expectations::default()
            },
            "no frontal displacement",
        ),
    ] {
        let failures = check(&strict, &s);
        assert_eq!(failures.len(), 1, "{failures:?}");
        assert!(failures[0].contains(words), "{failures:?}");
    }
}

#[test]
fn the_speed_rms_and_the_stop_distance_band_are_checked() {
    let (truth, world) = approach();
    let guidance = [
        guidance(0.0, NavState::Hover, false),
        guidance(1.0, NavState::Frontal, false),
        guidance(7.0, NavState::Frontal, true),
        guidance(9.0, NavState::Hover, true),
    ];
    let frames: Vec<FrameTruth> = (0..300)
        .map(|k| {
            let t = k as f64 / 30.0;
            frame(t, -60.0 * (1.0 + 0.05 * (t * 7.0).sin()))
        })
        .collect();
    let s = score(
        "k",
        1,
        &recorded(&truth, &frames, &guidance, &[], &world),
        &Expectations::default(),
    );
    let rms = s.speed.as_ref().unwrap().tracking_error_rms_pct;
    // A sine of 5 %: an RMS of 3.5 %.
    assert!((rms - 3.5).abs() < 0.3, "{rms}");
    let band = |min: f64, max: f64, rms_max: f64| Expectations {
        stop_distance_min_m: Some(min),
        stop_distance_max_m: Some(max),
        speed_rms_max_pct: Some(rms_max),
        ..Expectations::default()
    };
    assert!(check(&band(0.9, 1.1, 4.0), &s).is_empty());
    assert_eq!(check(&band(0.5, 0.8, 4.0), &s).len(), 1);
    assert_eq!(check(&band(0.9, 1.1, 3.0), &s).len(), 1);
}
