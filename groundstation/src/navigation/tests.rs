use super::*;
use crate::vision::rim::Band;

const DISPLACING: Option<FlightMode> = Some(FlightMode::Displacement);

fn at(ms: u64) -> SimTime {
    SimTime::from_micros(ms * 1000)
}

/// Without the reference ramp and the clearance, so that references and transitions are
/// checked as soon as a state starts; avoidances settle in 1 s; a climb that finds no way is
/// the dead end at once (the search of the other side has its own test).
fn navigator() -> Navigator {
    Navigator::new(NavigationConfig {
        ramp_s: 0.0,
        clearance_s: 0.0,
        search_other_side: false,
        lateral_settle_s: 1.0,
        lateral_flow_px_s: 50.0,
        ..NavigationConfig::default()
    })
    .unwrap()
}

/// Inputs with the vehicle in displacement, stopped, and `alarms`.
fn stopped(alarms: Alarms) -> NavInputs {
    NavInputs {
        vehicle_mode: DISPLACING,
        alarms,
        down_flow_px_s: Some([0.0, 0.0]),
        ..NavInputs::default()
    }
}

fn moving(alarms: Alarms) -> NavInputs {
    NavInputs {
        down_flow_px_s: Some([-60.0, 0.0]),
        ..stopped(alarms)
    }
}

/// Moving at `altitude_m`.
fn at_altitude(altitude_m: f64, alarms: Alarms) -> NavInputs {
    NavInputs {
        altitude_m: Some(altitude_m),
        ..moving(alarms)
    }
}

fn s_o() -> Alarms {
    Alarms {
        s_o: true,
        ..Alarms::default()
    }
}

fn alarm(n: u8) -> Alarms {
    Alarms {
        s1: n == 1,
        s2: n == 2,
        s3: n == 3,
        s4: n == 4,
        ..Alarms::default()
    }
}

/// Steps every 10 ms from `from_ms` to `to_ms` with `inputs`; the transitions.
fn run(n: &mut Navigator, from_ms: u64, to_ms: u64, inputs: &NavInputs) -> Vec<Transition> {
    (from_ms..=to_ms)
        .step_by(10)
        .flat_map(|ms| n.update(at(ms), inputs).transitions)
        .collect()
}

fn states(transitions: &[Transition]) -> Vec<(NavState, Cause)> {
    transitions.iter().map(|t| (t.to, t.cause)).collect()
}

/// Drives a navigator into `target` (Frontal, Lateral settled, Altitude settled, DeadEnd or a
/// pause); returns it and the time reached, ms.
fn into(target: NavState) -> (Navigator, u64) {
    into_with(navigator(), target)
}

fn into_with(mut n: Navigator, target: NavState) -> (Navigator, u64) {
    let mut t = 0;
    n.update(at(t), &moving(Alarms::default()));
    assert_eq!(n.state(), NavState::Frontal);
    if target == NavState::Frontal {
        return (n, t);
    }
    t += 10;
    n.update(at(t), &moving(s_o()));
    if target == NavState::Hover {
        return (n, t);
    }
    run(&mut n, t + 10, t + 2000, &stopped(Alarms::default()));
    t += 2000;
    assert_eq!(n.state(), NavState::Lateral);
    run(&mut n, t + 10, t + 1500, &moving(Alarms::default()));
    t += 1500;
    if target == NavState::Lateral {
        return (n, t);
    }
    n.update(at(t + 10), &moving(alarm(2)));
    run(&mut n, t + 20, t + 2000, &stopped(Alarms::default()));
    t += 2000;
    assert_eq!(n.state(), NavState::Altitude);
    run(&mut n, t + 10, t + 1500, &moving(Alarms::default()));
    t += 1500;
    if target == NavState::Altitude {
        return (n, t);
    }
    n.update(at(t + 10), &moving(alarm(4)));
    assert_eq!(n.state(), NavState::DeadEnd);
    (n, t + 10)
}

#[test]
fn it_starts_in_hover_and_waits_for_the_vehicle_to_displace() {
    let mut n = navigator();
    assert_eq!(n.state(), NavState::Hover);
    assert_eq!(n.references(), References::default());
    for mode in [
        FlightMode::Hovering,
        FlightMode::TakingOff,
        FlightMode::Armed,
    ] {
        let inputs = NavInputs {
            vehicle_mode: Some(mode),
            ..moving(s_o())
        };
        assert!(n.update(at(0), &inputs).transitions.is_empty());
    }
    let step = n.update(at(100), &moving(Alarms::default()));
    assert!(step.reset_alarms);
    assert_eq!(
        step.transitions,
        vec![Transition {
            t_us: at(100),
            from: NavState::Hover,
            to: NavState::Frontal,
            cause: Cause::Start
        }]
    );
    assert_eq!(n.references().flow_x_px_s, -60.0);
    assert_eq!(n.references().flow_y_px_s, 0.0);
}

#[test]
fn an_obstacle_ahead_stops_then_starts_the_lateral_avoidance() {
    let (mut n, t) = into(NavState::Frontal);
    let step = n.update(at(t + 10), &moving(s_o()));
    assert_eq!(
        states(&step.transitions),
        [(NavState::Hover, Cause::ObstacleAhead)]
    );
    assert_eq!(n.references(), References::default());
    // Still moving after the pause: no lateral yet.
    assert!(run(&mut n, t + 20, t + 1500, &moving(s_o())).is_empty());
    // Stopped: after stopped_for_s, the lateral displacement.
    let transitions = run(&mut n, t + 1510, t + 2000, &stopped(s_o()));
    assert_eq!(states(&transitions), [(NavState::Lateral, Cause::Stopped)]);
    assert!((transitions[0].t_us.as_micros() as i64 - (t as i64 + 1810) * 1000).abs() <= 10_000);
    // Left by default, positive flow reference (−f·V_y/Z with V_y < 0).
    assert_eq!(n.side(), Side::Left);
    assert_eq!(n.references().flow_y_px_s, 50.0);
    assert_eq!(n.references().flow_x_px_s, 0.0);
}

#[test]
fn the_pause_lasts_at_least_pause_s_even_when_stopped() {
    let (mut n, t) = into(NavState::Frontal);
    n.update(at(t + 10), &stopped(s_o()));
    assert!(run(&mut n, t + 20, t + 1000, &stopped(Alarms::default())).is_empty());
    assert_eq!(
        run(&mut n, t + 1010, t + 1100, &stopped(Alarms::default())).len(),
        1
    );
}

#[test]
fn the_side_is_the_half_of_cam_f_that_expands_less() {
    for (halves, side, sign) in [
        ([0.5, 0.2], Side::Right, -1.0),
        ([0.2, 0.5], Side::Left, 1.0),
    ] {
        let (mut n, t) = into(NavState::Frontal);
        let approach = NavInputs {
            half_eta_per_s: Some(halves),
            ..moving(Alarms::default())
        };
        n.update(at(t + 10), &approach);
        n.update(at(t + 20), &moving(s_o()));
        run(&mut n, t + 30, t + 2000, &stopped(Alarms::default()));
        assert_eq!((n.state(), n.side()), (NavState::Lateral, side));
        assert_eq!(n.references().flow_y_px_s, sign * 50.0);
    }
}

#[test]
fn the_side_comes_from_the_approach_not_from_its_last_frames() {
    // Three seconds at 30 Hz: the left half expands a third as fast as the right, until
    // the obstacle fills the view and the two come within noise of each other.
    let (mut n, t) = into(NavState::Frontal);
    for k in 0..90 {
        let halves = if k < 85 { [0.05, 0.15] } else { [0.25, 0.24] };
        let approach = NavInputs {
            half_eta_per_s: Some(halves),
            ..moving(Alarms::default())
        };
        n.update(at(t + 10 + k * 33), &approach);
    }
    n.update(at(t + 3010), &moving(s_o()));
    run(&mut n, t + 3020, t + 5000, &stopped(Alarms::default()));
    assert_eq!((n.state(), n.side()), (NavState::Lateral, Side::Left));
}

#[test]
fn the_side_is_first_the_least_slide_that_clears_the_way_within_the_view() {
    // The left half expands faster (a near side wall), but what lies ahead is cleared by
    // 0.24 m to the left, and to the right only beyond the view: left. Known on both sides,
    // the smaller; beyond the view on both, the halves decide.
    for (clearance, side) in [
        ([Some(0.24), None], Side::Left),
        ([Some(1.1), Some(0.6)], Side::Right),
        ([None, None], Side::Right),
    ] {
        let chosen = side_after_approach(|k| NavInputs {
            half_eta_per_s: Some([0.13, 0.10]),
            // A frame in five is judged blocked the other way, a frame in five not at all.
            side_clearance_m: match k % 5 {
                0 => Some([clearance[1], clearance[0]]),
                1 => None,
                _ => Some(clearance),
            },
            ..moving(Alarms::default())
        });
        assert_eq!(chosen, (NavState::Lateral, side), "{clearance:?}");
    }
}

#[test]
fn the_side_is_not_one_whose_slide_the_side_watch_would_end_before_it_clears() {
    // corridors-1071: 0.56 m from the left wall, nothing beside the path to the right, the
    // left half expanding less: right, as the watch would end a slide left at once. With a
    // clearance of 0.24 m to the left, room 0.8 m is too little for it and 0.9 m enough;
    // no room either side, the halves decide; none to the right for its 0.1 m, left.
    for (room, clearance, side) in [
        ([Some(0.56), None], None, Side::Right),
        ([Some(0.56), Some(0.5)], None, Side::Left),
        ([Some(0.8), None], Some([Some(0.24), None]), Side::Right),
        ([Some(0.9), None], Some([Some(0.24), None]), Side::Left),
        ([None, Some(0.56)], Some([None, Some(0.1)]), Side::Left),
    ] {
        let chosen = side_after_approach(|k| NavInputs {
            half_eta_per_s: Some([0.10, 0.13]),
            side_clearance_m: clearance,
            // A frame in five sees nothing beside the path.
            side_room_m: Some(if k % 5 == 0 { [None, None] } else { room }),
            ..moving(Alarms::default())
        });
        assert_eq!(chosen, (NavState::Lateral, side), "{room:?} {clearance:?}");
    }
}

/// Two seconds of frontal flight at 30 Hz, frame `k` seeing `approach(k)`, then S_o and the
/// stop: the state and the side after it.
fn side_after_approach(approach: impl Fn(u64) -> NavInputs) -> (NavState, Side) {
    let (mut n, t) = into(NavState::Frontal);
    for k in 0..60 {
        n.update(at(t + 10 + k * 33), &approach(k));
    }
    n.update(at(t + 2010), &moving(s_o()));
    run(&mut n, t + 2020, t + 4000, &stopped(Alarms::default()));
    (n.state(), n.side())
}

#[test]
fn eq_42_decelerates_the_avoidance_with_the_frontal_flow_deviation() {
    let (mut n, t) = into(NavState::Lateral);
    let deviating = |d: [f64; 2]| NavInputs {
        front_deviation_px_s: Some(d),
        ..moving(Alarms::default())
    };
    n.update(at(t + 10), &deviating([-40.0, 0.0]));
    // 50 − 0.5 × 40 = 30 px/s.
    assert_eq!(n.references().flow_y_px_s, 30.0);
    n.update(at(t + 20), &deviating([200.0, 0.0]));
    assert_eq!(n.references().flow_y_px_s, 0.0, "never backwards");
    let (mut n, t) = into(NavState::Altitude);
    n.update(at(t + 10), &deviating([0.0, 20.0]));
    assert!((n.references().climb_rate_m_s - (0.3 - 0.1)).abs() < 1e-12);
    assert_eq!(n.references().flow_x_px_s, 0.0);
}

#[test]
fn avoidance_alarms_count_only_once_the_displacement_has_settled() {
    let mut n = navigator();
    n.update(at(0), &moving(Alarms::default()));
    n.update(at(10), &moving(s_o()));
    let started = run(&mut n, 20, 2000, &stopped(Alarms::default()));
    assert_eq!(n.state(), NavState::Lateral);
    let start_ms = started[0].t_us.as_micros() / 1000;
    // S1 during the first lateral_settle_s (the acceleration) is ignored.
    assert!(run(&mut n, start_ms + 10, start_ms + 990, &moving(alarm(1))).is_empty());
    // Settling asks for an alarm reset, once.
    let resets: usize = (start_ms + 1000..=start_ms + 1500)
        .step_by(10)
        .map(|ms| usize::from(n.update(at(ms), &moving(Alarms::default())).reset_alarms))
        .sum();
    assert_eq!(resets, 1);
    let step = n.update(at(start_ms + 1510), &moving(alarm(1)));
    assert_eq!(
        states(&step.transitions),
        [(NavState::Hover, Cause::CrossedLaterally)]
    );
}

#[test]
fn s1_resumes_the_frontal_displacement() {
    let (mut n, t) = into(NavState::Lateral);
    let step = n.update(at(t + 10), &moving(alarm(1)));
    assert_eq!(
        states(&step.transitions),
        [(NavState::Hover, Cause::CrossedLaterally)]
    );
    let transitions = run(&mut n, t + 20, t + 2000, &stopped(Alarms::default()));
    assert_eq!(states(&transitions), [(NavState::Frontal, Cause::Stopped)]);
    assert_eq!(n.references().flow_x_px_s, -60.0);
}

#[test]
fn after_s1_and_s3_the_avoidance_goes_on_for_its_clearance() {
    for (crossed, state, cause) in [
        (1, NavState::Lateral, Cause::CrossedLaterally),
        (3, NavState::Altitude, Cause::CrossedInAltitude),
    ] {
        let mut config = navigator().config;
        config.clearance_s = 0.5;
        let (mut n, t) = into_with(Navigator::new(config).unwrap(), state);
        let references = n.references();
        assert!(
            n.update(at(t + 10), &moving(alarm(crossed)))
                .transitions
                .is_empty()
        );
        // The alarm is latched; the avoidance goes on with its references for 0.5 s.
        assert!(run(&mut n, t + 20, t + 500, &moving(alarm(crossed))).is_empty());
        assert_eq!((n.state(), n.references()), (state, references));
        let step = n.update(at(t + 510), &moving(alarm(crossed)));
        assert_eq!(states(&step.transitions), [(NavState::Hover, cause)]);
        let transitions = run(&mut n, t + 520, t + 2500, &stopped(Alarms::default()));
        assert_eq!(states(&transitions), [(NavState::Frontal, Cause::Stopped)]);
    }
}

#[test]
fn s2_goes_to_altitude_and_s3_back_to_frontal() {
    let (mut n, t) = into(NavState::Lateral);
    let step = n.update(at(t + 10), &moving(alarm(2)));
    assert_eq!(
        states(&step.transitions),
        [(NavState::Hover, Cause::BlockedLaterally)]
    );
    let transitions = run(&mut n, t + 20, t + 2000, &stopped(Alarms::default()));
    assert_eq!(states(&transitions), [(NavState::Altitude, Cause::Stopped)]);
    assert_eq!(n.references().climb_rate_m_s, 0.3);
    let (mut n, t) = into(NavState::Altitude);
    let step = n.update(at(t + 10), &moving(alarm(3)));
    assert_eq!(
        states(&step.transitions),
        [(NavState::Hover, Cause::CrossedInAltitude)]
    );
    let transitions = run(&mut n, t + 20, t + 2000, &stopped(Alarms::default()));
    assert_eq!(states(&transitions), [(NavState::Frontal, Cause::Stopped)]);
}

#[test]
fn s4_is_a_dead_end_that_holds_until_the_vehicle_stops_displacing() {
    let (mut n, t) = into(NavState::DeadEnd);
    assert_eq!(n.references(), References::default());
    let all = Alarms {
        s_o: true,
        s1: true,
        s2: true,
        s3: true,
        s4: true,
    };
    assert!(run(&mut n, t + 10, t + 5000, &moving(all)).is_empty());
    assert_eq!(n.state(), NavState::DeadEnd);
}

#[test]
fn stop_kill_and_failsafes_end_every_state_in_hover() {
    for target in [
        NavState::Frontal,
        NavState::Hover,
        NavState::Lateral,
        NavState::Altitude,
        NavState::DeadEnd,
    ] {
        // The operator's stop (landing), kill (disarmed), a link-loss hover.
        for mode in [
            FlightMode::Landing,
            FlightMode::Disarmed,
            FlightMode::Hovering,
        ] {
            let (mut n, t) = into(target);
            let from = n.state();
            let inputs = NavInputs {
                vehicle_mode: Some(mode),
                ..moving(s_o())
            };
            let step = n.update(at(t + 10), &inputs);
            assert_eq!(
                step.transitions,
                vec![Transition {
                    t_us: at(t + 10),
                    from,
                    to: NavState::Hover,
                    cause: Cause::VehicleLeftDisplacement
                }],
                "{target:?} with the vehicle {mode:?}"
            );
            assert_eq!(n.references(), References::default());
            // And a new start begins again with the frontal displacement.
            let step = n.update(at(t + 20), &moving(Alarms::default()));
            assert_eq!(
                states(&step.transitions),
                [(NavState::Frontal, Cause::Start)]
            );
        }
    }
    // No telemetry at all counts as not displacing.
    let (mut n, t) = into(NavState::Frontal);
    let step = n.update(at(t + 10), &NavInputs::default());
    assert_eq!(step.transitions.len(), 1);
}

#[test]
fn the_lateral_reference_ramps_up_from_zero_too() {
    let config = NavigationConfig {
        ramp_s: 1.0,
        ..navigator().config
    };
    let (mut n, t) = into_with(Navigator::new(config).unwrap(), NavState::Hover);
    let start_ms = (t + 10..t + 2000)
        .step_by(10)
        .find(|&ms| {
            !n.update(at(ms), &stopped(Alarms::default()))
                .transitions
                .is_empty()
        })
        .unwrap();
    assert_eq!(n.state(), NavState::Lateral);
    assert_eq!(n.references().flow_y_px_s, 0.0);
    for (after_ms, flow_px_s) in [(500, 25.0), (1000, 50.0), (3000, 50.0)] {
        n.update(at(start_ms + after_ms), &moving(Alarms::default()));
        let y = n.references().flow_y_px_s;
        assert!((y - flow_px_s).abs() < 1e-9, "{after_ms} ms: {y}");
    }
}

#[test]
fn the_frontal_reference_ramps_up_from_zero() {
    let mut n = Navigator::new(NavigationConfig::default()).unwrap();
    n.update(at(1000), &moving(Alarms::default()));
    assert_eq!(n.references().flow_x_px_s, 0.0);
    n.update(at(1500), &moving(Alarms::default()));
    assert_eq!(n.references().flow_x_px_s, -30.0);
    n.update(at(2000), &moving(Alarms::default()));
    assert_eq!(n.references().flow_x_px_s, -60.0);
    n.update(at(9000), &moving(Alarms::default()));
    assert_eq!(n.references().flow_x_px_s, -60.0);
}

#[test]
fn above_speed_height_the_flows_shrink_so_that_the_speeds_stay() {
    let at_height = |h: f64| NavInputs {
        altitude_m: Some(h),
        flow_depth_m: Some(h),
        ..moving(Alarms::default())
    };
    // Frontal: 60 px/s at 1 m or lower, 60 / 2.5 px/s at 2.5 m (the same speed).
    let mut n = navigator();
    for (ms, h, flow_px_s) in [(0, 1.0, 60.0), (10, 0.6, 60.0), (20, 2.5, 24.0)] {
        n.update(at(ms), &at_height(h));
        let x = n.references().flow_x_px_s;
        assert!((x + flow_px_s).abs() < 1e-9, "{h} m: {x}");
    }
    // Lateral, after a climb to 2 m: half the flow.
    let (mut n, t) = into(NavState::Lateral);
    n.update(at(t + 10), &at_height(2.0));
    assert!((n.references().flow_y_px_s - 25.0).abs() < 1e-9);
    // No altitude known: the last factor stays.
    n.update(at(t + 20), &moving(Alarms::default()));
    assert!((n.references().flow_y_px_s - 25.0).abs() < 1e-9);
    // Over a low wall's top 0.9 m below, the altitude over the floor unknown: the flows
    // are expressed at the top's depth, and so is the factor (1 at 0.9 m).
    let over_top = NavInputs {
        flow_depth_m: Some(0.9),
        ..moving(Alarms::default())
    };
    n.update(at(t + 30), &over_top);
    assert!((n.references().flow_y_px_s - 50.0).abs() < 1e-9);
}

#[test]
fn bad_settings_name_the_field() {
    let config = NavigationConfig {
        cruise_flow_px_s: 0.0,
        ..NavigationConfig::default()
    };
    let error = Navigator::new(config).unwrap_err().to_string();
    assert!(error.contains("navigation.cruise_flow_px_s"), "{error}");
    let config = NavigationConfig {
        pause_s: -1.0,
        ..NavigationConfig::default()
    };
    assert!(Navigator::new(config).is_err());
}

/// `inputs` with η unknown for `unknown_s`.
fn unsure(unknown_s: f64, inputs: NavInputs) -> NavInputs {
    NavInputs {
        eta_unknown_s: unknown_s,
        ..inputs
    }
}

#[test]
fn eta_unknown_too_long_holds_the_frontal_displacement_until_it_is_known_again() {
    let (mut n, t) = into(NavState::Frontal);
    // Unknown for 0.2 s: within eta_unknown_hold_s (0.3 s), on.
    assert!(
        run(
            &mut n,
            t + 10,
            t + 500,
            &unsure(0.2, moving(Alarms::default()))
        )
        .is_empty()
    );
    let step = n.update(at(t + 510), &unsure(0.4, moving(Alarms::default())));
    assert_eq!(
        states(&step.transitions),
        [(NavState::Hover, Cause::EtaUnknown)]
    );
    assert_eq!(n.references(), References::default());
    // Stopped, the pause over, but still unsure: no frontal displacement.
    assert!(
        run(
            &mut n,
            t + 520,
            t + 3000,
            &unsure(5.0, stopped(Alarms::default()))
        )
        .is_empty()
    );
    assert_eq!(n.state(), NavState::Hover);
    // Known again: on.
    let back = run(&mut n, t + 3010, t + 3100, &stopped(Alarms::default()));
    assert_eq!(states(&back), [(NavState::Frontal, Cause::Stopped)]);
}

#[test]
fn a_start_with_eta_never_known_goes_no_further_than_its_brief_hover() {
    let mut n = navigator();
    let transitions = run(
        &mut n,
        0,
        2000,
        &unsure(f64::INFINITY, stopped(Alarms::default())),
    );
    assert_eq!(
        states(&transitions),
        [
            (NavState::Frontal, Cause::Start),
            (NavState::Hover, Cause::EtaUnknown)
        ]
    );
    assert_eq!(n.references(), References::default());
}

/// Sliding at `flow_y` px/s of `cam_d` at 1 m with f = 160 px: |V_y| = flow_y / 160 m/s.
fn sliding(flow_y: f64) -> NavInputs {
    NavInputs {
        down_flow_px_s: Some([0.0, flow_y]),
        altitude_m: Some(1.0),
        down_focal_px: Some(160.0),
        ..moving(Alarms::default())
    }
}

#[test]
fn a_lateral_displacement_ends_at_its_distance_bound_as_if_blocked() {
    let (mut n, t) = into(NavState::Lateral);
    // 3 m at 0.3125 m/s: 9.6 s, less what into() already slid (nothing: no altitude there).
    let transitions = run(&mut n, t + 10, t + 9_500, &sliding(50.0));
    assert!(transitions.is_empty(), "{transitions:?}");
    let transitions = run(&mut n, t + 9_510, t + 9_700, &sliding(50.0));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::LateralDistanceBound)]
    );
    // The altitude displacement follows, as after S2.
    run(&mut n, t + 9_710, t + 12_000, &stopped(Alarms::default()));
    assert_eq!(n.state(), NavState::Altitude);
}

#[test]
fn a_lateral_displacement_with_no_measure_of_its_travel_ends_at_its_time_bound() {
    let (mut n, t) = into(NavState::Lateral);
    // into() entered Lateral at 1.01 s (S_o at 10 ms, then the 1 s pause), t = 3.51 s; the
    // bound is 30 s after that.
    assert_eq!(t, 3510);
    assert!(run(&mut n, t + 10, 31_000, &moving(Alarms::default())).is_empty());
    let transitions = run(&mut n, 31_010, 31_100, &moving(Alarms::default()));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::LateralTimeBound)]
    );
}

/// A rim's band `offset_px` from the principal point flowing at `flow_px_s`.
fn band(offset_px: f64, flow_px_s: f64) -> Band {
    Band {
        offset_px,
        flow_px_s,
    }
}

/// `inputs` with the reference (WMA) of `cam_f`'s lateral and vertical flows and the flows at
/// its left, right, top and bottom rims.
/// (Each rim 88 px from the principal point.)
fn watching(reference: [f64; 2], rims: [f64; 4], inputs: NavInputs) -> NavInputs {
    let rim = |flow_px_s: f64| {
        Some(Rim {
            outer: band(88.0, flow_px_s),
            inner: None,
        })
    };
    NavInputs {
        front_wma_px_s: Some(reference),
        rim_flow_px_s: Some(RimFlows {
            x: [rim(rims[0]), rim(rims[1])],
            y: [rim(rims[2]), rim(rims[3])],
            edge_x: [None; 2],
        }),
        ..inputs
    }
}

#[test]
fn a_nearer_surface_on_the_side_of_motion_ends_the_slide() {
    // Sliding left (the default side): the world flows to +x, the left rim leads.
    let (mut n, t) = into(NavState::Lateral);
    // A nearer surface at the trailing (right) rim, or the leading rim at 1.2 times the
    // reference: nothing.
    let calm = watching(
        [20.0, 0.0],
        [24.0, 60.0, 0.0, 0.0],
        moving(Alarms::default()),
    );
    assert!(run(&mut n, t + 10, t + 2000, &calm).is_empty());
    // The leading rim at 1.5 times: after side_confirm_s (0.3 s).
    let near = watching(
        [20.0, 0.0],
        [30.0, 20.0, 0.0, 0.0],
        moving(Alarms::default()),
    );
    assert!(run(&mut n, t + 2010, t + 2250, &near).is_empty());
    let transitions = run(&mut n, t + 2260, t + 2400, &near);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::SideObstacle)]
    );
}

#[test]
fn the_edge_s_rim_ends_the_slide_where_the_mesh_s_rim_does_not_yet() {
    // Sliding left: the mesh's rim flows as the reference (it sees the wall ahead), nothing.
    let (mut n, t) = into(NavState::Lateral);
    let mut inputs = watching(
        [20.0, 0.0],
        [20.0, 20.0, 0.0, 0.0],
        moving(Alarms::default()),
    );
    assert!(run(&mut n, t + 10, t + 2000, &inputs).is_empty());
    // The edge's rim at 1.5 times the reference and its band inside (the mesh's rim): a
    // side wall seen from the image's edge ends the slide after side_confirm_s.
    if let Some(rims) = inputs.rim_flow_px_s.as_mut() {
        rims.edge_x[0] = Some(Rim {
            outer: band(137.0, 30.0),
            inner: Some(band(88.0, 20.0)),
        });
    }
    assert!(run(&mut n, t + 2010, t + 2250, &inputs).is_empty());
    let transitions = run(&mut n, t + 2260, t + 2400, &inputs);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::SideObstacle)]
    );
}

#[test]
fn a_face_that_flows_at_the_rim_as_inside_it_does_not_end_the_slide() {
    // The leading rim at 1.5 times the reference, as in the test above, but the band inside
    // it flowing as fast: a face across the way, not a side wall.
    let (mut n, t) = into(NavState::Lateral);
    let mut face = watching(
        [20.0, 0.0],
        [30.0, 20.0, 0.0, 0.0],
        moving(Alarms::default()),
    );
    let with_inner = |flow_px_s: f64, mut inputs: NavInputs| {
        if let Some(rims) = inputs.rim_flow_px_s.as_mut()
            && let Some(rim) = rims.x[0].as_mut()
        {
            rim.inner = Some(band(52.0, flow_px_s));
        }
        inputs
    };
    face = with_inner(28.0, face);
    assert!(run(&mut n, t + 10, t + 2000, &face).is_empty());
    // The band inside flowing slower by the offsets' ratio: a side wall.
    let wall = with_inner(30.0 * 52.0 / 88.0, face);
    let transitions = run(&mut n, t + 2010, t + 2400, &wall);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::SideObstacle)]
    );
}

#[test]
fn the_side_watch_asks_the_surface_to_be_near_when_the_speed_is_known() {
    // The leading rim at 1.5 times the reference, sliding at 0.25 m/s (40 px/s of cam_d at
    // 1 m): its surface 88 × 0.25 / 30 = 0.73 m across, not near; at 0.1 m/s, 0.29 m: near.
    let (mut n, t) = into(NavState::Lateral);
    let far = watching([20.0, 0.0], [30.0, 20.0, 0.0, 0.0], sliding(40.0));
    assert!(run(&mut n, t + 10, t + 1000, &far).is_empty());
    let near = watching([20.0, 0.0], [30.0, 20.0, 0.0, 0.0], sliding(16.0));
    let transitions = run(&mut n, t + 1010, t + 1400, &near);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::SideObstacle)]
    );
}

/// A navigator with the slide back after the side watch.
fn sliding_back() -> Navigator {
    Navigator::new(NavigationConfig {
        slide_back: true,
        ..navigator().config
    })
    .unwrap()
}

/// Runs `n`, in a settled slide at `t`, on `inputs` whose leading rim sees a side wall, until
/// the watch ends the slide (0.4 s).
fn end_on_the_side_watch(n: &mut Navigator, t: u64, inputs: &NavInputs) {
    let transitions = run(n, t + 10, t + 400, inputs);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::SideObstacle)]
    );
}

#[test]
fn a_slide_the_side_watch_ends_too_near_goes_back_to_its_clearance_before_the_climb() {
    // Sliding left at 0.1 m/s (16 px/s of cam_d at 1 m), the leading rim at 1.5 times the
    // reference: its surface 88 × 0.1 / 30 = 0.29 m to the left, placed when first seen.
    let (mut n, t) = into_with(sliding_back(), NavState::Lateral);
    let near = watching([20.0, 0.0], [30.0, 20.0, 0.0, 0.0], sliding(16.0));
    end_on_the_side_watch(&mut n, t, &near);
    // Stopped 0.04 m further left, 0.25 m from the surface: after the pause, back to the
    // right until 0.6 m from it, 0.35 m at 0.1 m/s.
    let transitions = run(&mut n, t + 410, t + 1500, &sliding(0.0));
    assert_eq!(states(&transitions), [(NavState::Lateral, Cause::Stopped)]);
    assert!(n.references().flow_y_px_s < 0.0, "{:?}", n.references());
    let transitions = run(&mut n, t + 1510, t + 6000, &sliding(-16.0));
    assert_eq!(states(&transitions), [(NavState::Hover, Cause::BackedOff)]);
    let back_s = transitions[0].t_us.as_secs_f64() - at(t + 1500).as_secs_f64();
    assert!((3.3..3.6).contains(&back_s), "{back_s} s back");
    // Then the climb.
    let transitions = run(&mut n, t + 6010, t + 8000, &sliding(0.0));
    assert_eq!(states(&transitions), [(NavState::Altitude, Cause::Stopped)]);
}

#[test]
fn a_slide_climbs_at_once_without_the_slide_back_or_a_surface_placed() {
    // Without the slide back, the climb starts where the watch stopped the slide.
    let (mut n, t) = into(NavState::Lateral);
    let near = watching([20.0, 0.0], [30.0, 20.0, 0.0, 0.0], sliding(16.0));
    end_on_the_side_watch(&mut n, t, &near);
    let transitions = run(&mut n, t + 410, t + 2000, &sliding(0.0));
    assert_eq!(states(&transitions), [(NavState::Altitude, Cause::Stopped)]);
    // With it, the watch at an unknown speed (no altitude): the ratio alone, no place for
    // the surface.
    let (mut n, t) = into_with(sliding_back(), NavState::Lateral);
    let near = watching(
        [20.0, 0.0],
        [30.0, 20.0, 0.0, 0.0],
        moving(Alarms::default()),
    );
    end_on_the_side_watch(&mut n, t, &near);
    let transitions = run(&mut n, t + 410, t + 2000, &stopped(Alarms::default()));
    assert_eq!(states(&transitions), [(NavState::Altitude, Cause::Stopped)]);
    // The distance bound, where no surface was seen at all.
    let (mut n, t) = into_with(sliding_back(), NavState::Lateral);
    let transitions = run(&mut n, t + 10, t + 12_000, &sliding(-50.0));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::LateralDistanceBound)]
    );
    let end = transitions[0].t_us.as_micros() / 1000;
    let transitions = run(&mut n, end + 10, end + 2000, &sliding(0.0));
    assert_eq!(states(&transitions), [(NavState::Altitude, Cause::Stopped)]);
}

#[test]
fn the_side_watch_waits_for_the_slide_to_settle() {
    let mut n = navigator();
    n.update(at(0), &moving(Alarms::default()));
    n.update(at(10), &moving(s_o()));
    // The 1 s pause: Lateral from 1.01 s, settled (lateral_settle_s, 1 s here) at 2.01 s.
    run(&mut n, 20, 1010, &stopped(Alarms::default()));
    assert_eq!(n.state(), NavState::Lateral);
    // Before, the start's overshoot may read as a nearer surface: nothing.
    let near = watching(
        [20.0, 0.0],
        [40.0, 20.0, 0.0, 0.0],
        moving(Alarms::default()),
    );
    assert!(run(&mut n, 1020, 2000, &near).is_empty());
    // Counted from 2.01 s: side_confirm_s later.
    assert!(run(&mut n, 2010, 2300, &near).is_empty());
    let transitions = run(&mut n, 2310, 2400, &near);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::SideObstacle)]
    );
}

#[test]
fn an_altitude_displacement_ends_in_a_dead_end_at_its_climb_bound_or_under_a_surface() {
    let (mut n, t) = into(NavState::Altitude);
    let at_altitude = |altitude_m: f64| NavInputs {
        altitude_m: Some(altitude_m),
        ..moving(Alarms::default())
    };
    // The climb counts from the first altitude heard in the displacement.
    n.update(at(t + 10), &at_altitude(1.0));
    assert!(run(&mut n, t + 20, t + 100, &at_altitude(2.9)).is_empty());
    let step = n.update(at(t + 110), &at_altitude(3.05));
    assert_eq!(
        states(&step.transitions),
        [(NavState::DeadEnd, Cause::ClimbBound)]
    );

    // Climbing: the world flows to +y (down the image); the top rim leads.
    let (mut n, t) = into(NavState::Altitude);
    let under = watching(
        [0.0, 15.0],
        [0.0, 0.0, 25.0, 15.0],
        moving(Alarms::default()),
    );
    let transitions = run(&mut n, t + 10, t + 400, &under);
    assert_eq!(
        states(&transitions),
        [(NavState::DeadEnd, Cause::ObstacleAbove)]
    );
}

#[test]
fn a_climb_or_its_clearance_at_the_ceiling_is_a_dead_end() {
    // Climbing from 2.5 m: under the 3.4 m ceiling nothing, at it a dead end.
    let (mut n, t) = into(NavState::Altitude);
    assert!(
        run(
            &mut n,
            t + 10,
            t + 100,
            &at_altitude(2.5, Alarms::default())
        )
        .is_empty()
    );
    assert!(
        run(
            &mut n,
            t + 110,
            t + 200,
            &at_altitude(3.39, Alarms::default())
        )
        .is_empty()
    );
    let step = n.update(at(t + 210), &at_altitude(3.4, Alarms::default()));
    assert_eq!(
        states(&step.transitions),
        [(NavState::DeadEnd, Cause::Ceiling)]
    );

    // S3 just under it: the clearance would climb on, and ends at the ceiling.
    let config = NavigationConfig {
        clearance_s: 2.0,
        ..navigator().config
    };
    let (mut n, t) = into_with(Navigator::new(config).unwrap(), NavState::Altitude);
    assert!(
        n.update(at(t + 10), &at_altitude(3.3, alarm(3)))
            .transitions
            .is_empty()
    );
    assert_eq!(n.state(), NavState::Altitude, "clearing");
    assert!(n.references().climb_rate_m_s > 0.0);
    let transitions = run(
        &mut n,
        t + 20,
        t + 500,
        &at_altitude(3.45, Alarms::default()),
    );
    assert_eq!(states(&transitions), [(NavState::DeadEnd, Cause::Ceiling)]);
    // Back down to where the climb began, as after any climb that found no way.
    assert!(n.references().climb_rate_m_s < 0.0, "{:?}", n.references());
}

#[test]
fn a_dead_end_comes_back_down_to_the_altitude_the_climb_started_from() {
    // The climb starts at 1 m; S4 at 2.2 m, once settled.
    let (mut n, t) = into(NavState::Altitude);
    assert!(
        run(
            &mut n,
            t + 10,
            t + 100,
            &at_altitude(1.0, Alarms::default())
        )
        .is_empty()
    );
    let transitions = run(&mut n, t + 2100, t + 2200, &at_altitude(2.2, alarm(4)));
    assert_eq!(states(&transitions), [(NavState::DeadEnd, Cause::DeadEnd)]);
    // Down at the climb rate, slowing over the last metre, then a hover at 1 m; the state
    // stays a dead end throughout.
    let rate = navigator().config.climb_rate_m_s;
    for (altitude_m, down_m_s) in [(2.2, rate), (1.2, 0.2), (1.1, 0.1), (1.04, 0.0), (0.9, 0.0)] {
        assert!(
            run(
                &mut n,
                t + 2300,
                t + 2310,
                &at_altitude(altitude_m, Alarms::default())
            )
            .is_empty()
        );
        let climb = n.references().climb_rate_m_s;
        assert!(
            (climb + down_m_s).abs() < 1e-9,
            "{climb} m/s at {altitude_m} m"
        );
        assert_eq!(n.state(), NavState::DeadEnd);
    }
}

#[test]
fn an_altitude_displacement_that_never_ends_is_bounded_in_time() {
    let (mut n, t) = into(NavState::Altitude);
    // into() entered Altitude at 4.52 s (S2 at 3.52 s, then the 1 s pause), t = 7.01 s; the
    // bound is 20 s after that.
    assert_eq!(t, 7010);
    assert!(run(&mut n, t + 10, 24_510, &moving(Alarms::default())).is_empty());
    let transitions = run(&mut n, 24_520, 24_600, &moving(Alarms::default()));
    assert_eq!(
        states(&transitions),
        [(NavState::DeadEnd, Cause::AltitudeTimeBound)]
    );
}

#[test]
fn bad_bounds_are_refused() {
    for (config, field) in [
        (
            NavigationConfig {
                max_lateral_m: 0.0,
                ..NavigationConfig::default()
            },
            "max_lateral_m",
        ),
        (
            NavigationConfig {
                side_flow_ratio: 1.0,
                ..NavigationConfig::default()
            },
            "side_flow_ratio",
        ),
        (
            NavigationConfig {
                eta_unknown_hold_s: f64::NAN,
                ..NavigationConfig::default()
            },
            "eta_unknown_hold_s",
        ),
    ] {
        let error = Navigator::new(config).unwrap_err().to_string();
        assert!(error.contains(field), "{error}");
    }
}

#[test]
fn an_open_way_ahead_ends_the_slide_and_the_climb_after_their_clearance() {
    let open = |axis: usize| NavInputs {
        passage_open: [axis == 0, axis == 1],
        ..moving(Alarms::default())
    };
    let mut config = navigator().config;
    config.clearance_s = 0.5;
    // The slide: once open for passage_confirm_s (0.2 s), its clearance (0.5 s here), its
    // hover, then Frontal; the climb's passage says nothing during a slide.
    let (mut n, t) = into_with(Navigator::new(config).unwrap(), NavState::Lateral);
    assert!(run(&mut n, t + 10, t + 1000, &open(1)).is_empty());
    assert!(run(&mut n, t + 1010, t + 1600, &open(0)).is_empty());
    assert_eq!(n.state(), NavState::Lateral);
    let transitions = run(&mut n, t + 1610, t + 1800, &moving(Alarms::default()));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::PassageBeside)]
    );
    let transitions = run(&mut n, t + 1810, t + 3800, &stopped(Alarms::default()));
    assert_eq!(states(&transitions), [(NavState::Frontal, Cause::Stopped)]);
    // An opening that does not last 0.2 s is nothing.
    let (mut n, t) = into(NavState::Lateral);
    for k in 0..10 {
        let from = t + 10 + k * 300;
        assert!(run(&mut n, from, from + 150, &open(0)).is_empty());
        assert!(run(&mut n, from + 160, from + 290, &moving(Alarms::default())).is_empty());
    }
    // The climb: open for 0.2 s, then its clearance, then the hover.
    let (mut n, t) = into_with(Navigator::new(config).unwrap(), NavState::Altitude);
    assert!(run(&mut n, t + 10, t + 1000, &open(0)).is_empty());
    assert!(run(&mut n, t + 1010, t + 1600, &open(1)).is_empty());
    assert_eq!(n.state(), NavState::Altitude);
    let transitions = run(&mut n, t + 1610, t + 1800, &open(1));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::PassageAbove)]
    );
}

#[test]
fn in_a_gap_the_slides_clearance_ends_where_the_room_either_side_is_even() {
    let mut config = navigator().config;
    config.clearance_s = 5.0;
    // Sliding left (the preferred side) past a box, towards a side wall.
    let rooms = |left: Option<f64>, right: Option<f64>| NavInputs {
        passage_room_m: [left, right],
        ..moving(Alarms::default())
    };
    let open = NavInputs {
        passage_open: [true, false],
        ..rooms(Some(0.8), Some(0.45))
    };
    let (mut n, t) = into_with(Navigator::new(config).unwrap(), NavState::Lateral);
    assert!(run(&mut n, t + 10, t + 300, &open).is_empty());
    assert_eq!(n.state(), NavState::Lateral);
    // More room ahead than behind: the clearance goes on.
    assert!(run(&mut n, t + 310, t + 1500, &rooms(Some(0.7), Some(0.55))).is_empty());
    // Even for less than passage_confirm_s (0.2 s): nothing; the same room behind only
    // (the wall unseen), or ahead only: nothing either.
    assert!(run(&mut n, t + 1510, t + 1600, &rooms(Some(0.62), Some(0.63))).is_empty());
    assert!(run(&mut n, t + 1610, t + 2500, &rooms(None, Some(0.63))).is_empty());
    assert!(run(&mut n, t + 2510, t + 3500, &rooms(Some(0.3), None)).is_empty());
    assert_eq!(n.state(), NavState::Lateral);
    // Even for 0.2 s: the hover, long before the clearance's 5 s.
    let transitions = run(&mut n, t + 3510, t + 3800, &rooms(Some(0.6), Some(0.64)));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::PassageBeside)]
    );
    assert!(transitions[0].t_us >= at(t + 3700));
    // With no room seen, the clearance lasts its time.
    let (mut n, t) = into_with(Navigator::new(config).unwrap(), NavState::Lateral);
    assert!(run(&mut n, t + 10, t + 300, &open).is_empty());
    assert!(run(&mut n, t + 310, t + 5200, &rooms(None, None)).is_empty());
    let transitions = run(&mut n, t + 5210, t + 5400, &rooms(None, None));
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::PassageBeside)]
    );
}

/// Stopped at `h` m, sliding at `flow_y` px/s of `cam_d` (f = 160 px).
fn at_m(h: f64, flow_y: f64) -> NavInputs {
    NavInputs {
        altitude_m: Some(h),
        down_focal_px: Some(160.0),
        down_flow_px_s: Some([0.0, flow_y]),
        ..stopped(Alarms::default())
    }
}

/// From the start to the climb at 1 m: S_o, a slide of 2 m to the left (a flow of
/// +32 px/s at 1 m is 0.2 m/s leftwards), then S2; at 14 s.
fn climb_after_a_slide(n: &mut Navigator) {
    n.update(at(0), &at_m(1.0, 0.0));
    n.update(
        at(10),
        &NavInputs {
            alarms: s_o(),
            ..at_m(1.0, 0.0)
        },
    );
    run(n, 20, 2000, &at_m(1.0, 0.0));
    assert_eq!((n.state(), n.side()), (NavState::Lateral, Side::Left));
    let slid = run(n, 2010, 12_000, &at_m(1.0, 32.0));
    assert!(slid.is_empty(), "{slid:?}");
    n.update(
        at(12_010),
        &NavInputs {
            alarms: alarm(2),
            ..at_m(1.0, 0.0)
        },
    );
    run(n, 12_020, 14_000, &at_m(1.0, 0.0));
    assert_eq!(n.state(), NavState::Altitude);
}

#[test]
fn a_climb_that_finds_no_way_comes_back_down_and_searches_the_other_side_once() {
    let mut config = navigator().config;
    config.search_other_side = true;
    let mut n = Navigator::new(config).unwrap();
    climb_after_a_slide(&mut n);
    // S4: back down, in state Altitude, with S4 as its cause.
    run(&mut n, 14_010, 16_000, &at_m(1.5, 0.0));
    let t = n.update(
        at(16_010),
        &NavInputs {
            alarms: alarm(4),
            ..at_m(2.0, 0.0)
        },
    );
    assert_eq!(
        states(&t.transitions),
        [(NavState::Altitude, Cause::DeadEnd)]
    );
    assert!(n.references().climb_rate_m_s < 0.0);
    assert!(run(&mut n, 16_020, 18_000, &at_m(1.5, 0.0)).is_empty());
    let down = run(&mut n, 18_010, 18_100, &at_m(1.0, 0.0));
    assert_eq!(states(&down), [(NavState::Hover, Cause::BackDown)]);
    let slide = run(&mut n, 18_110, 21_000, &at_m(1.0, 0.0));
    assert_eq!(states(&slide), [(NavState::Lateral, Cause::Stopped)]);
    assert_eq!(n.side(), Side::Right);
    assert!(n.references().flow_y_px_s < 0.0, "rightwards");
    // Its bound is the first slide's 2 m more than max_lateral_m (3 m): 4.6 m at 0.2 m/s
    // is nothing yet; past 5 m, the dead end, at once and at that altitude.
    let t0 = 21_010;
    assert!(run(&mut n, t0, t0 + 23_000, &at_m(1.0, -32.0)).is_empty());
    assert_eq!(n.state(), NavState::Lateral);
    let end = run(&mut n, t0 + 23_010, t0 + 26_000, &at_m(1.0, -32.0));
    assert_eq!(
        states(&end),
        [(NavState::DeadEnd, Cause::LateralDistanceBound)]
    );
    assert_eq!(n.references(), References::default());

    // S3 just under the ceiling: the clearance meets it, and the climb has found no way it
    // can take; back down from the ceiling, and the other way.
    let mut n = Navigator::new(NavigationConfig {
        clearance_s: 2.0,
        ..config
    })
    .unwrap();
    climb_after_a_slide(&mut n);
    run(&mut n, 14_010, 16_000, &at_m(2.0, 0.0));
    let cleared = n.update(
        at(16_010),
        &NavInputs {
            alarms: alarm(3),
            ..at_m(3.3, 0.0)
        },
    );
    assert!(cleared.transitions.is_empty(), "clearing");
    let ceiling = run(&mut n, 16_020, 16_500, &at_m(3.45, 0.0));
    assert_eq!(states(&ceiling), [(NavState::Altitude, Cause::Ceiling)]);
    assert!(n.references().climb_rate_m_s < 0.0, "back down");
    let down = run(&mut n, 16_510, 21_000, &at_m(1.0, 0.0));
    assert_eq!(
        states(&down),
        [
            (NavState::Hover, Cause::BackDown),
            (NavState::Lateral, Cause::Stopped)
        ]
    );
    assert_eq!(n.side(), Side::Right);
}

#[test]
fn the_way_ahead_counts_only_once_the_displacement_has_settled() {
    let mut config = navigator().config;
    config.clearance_s = 0.01;
    let mut n = Navigator::new(config).unwrap();
    n.update(at(0), &moving(Alarms::default()));
    n.update(at(10), &moving(s_o()));
    let started = run(&mut n, 20, 2000, &stopped(Alarms::default()));
    assert_eq!(n.state(), NavState::Lateral);
    let since_ms = started.last().unwrap().t_us.as_micros() / 1000;
    // lateral_settle_s is 1 s: the first second's opening is not counted.
    let open = NavInputs {
        passage_open: [true, false],
        ..moving(Alarms::default())
    };
    assert!(run(&mut n, 2010, since_ms + 1000, &open).is_empty());
    let transitions = run(&mut n, since_ms + 1010, since_ms + 1320, &open);
    assert_eq!(
        states(&transitions),
        [(NavState::Hover, Cause::PassageBeside)]
    );
    assert!(transitions[0].t_us >= at(since_ms + 1200));
}
