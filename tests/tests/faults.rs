//! Faults in flight, each with what must hold, on the three real binaries (lockstep unless
//! said otherwise): the ground station killed and started again (the vehicle hovers, then
//! flies on under the new one); the bench paused past the IMU bound (the vehicle cuts its
//! motors and says why); the vehicle restarted on the ground (the running bench takes the
//! new one in, and it flies); a burst of corrupted CAN datagrams and malformed zenoh messages (counted,
//! ignored, the flight goes on); link blackouts of 3 s (hover, then on) and 10 s (land); a
//! full disk under the recording (a clear error; the flight is not affected).

use std::net::{Ipv4Addr, SocketAddrV4};
use std::time::Duration;

use protocol::can::{CanFrame, MCAST_PORT, encode_datagram, mcast_group};
use protocol::link::session::{DefaultRole, SessionArgs};
use protocol::link::{Keys, LinkTopic};
use tests::Signal;
use tests::flight::Flight;

const MINUTE: Duration = Duration::from_secs(60);
const FLY_OUT: &str = "arm; take_off 1.0; wait hover; start; wait displacement";

/// A vehicle configuration (`toml`: the sections that differ from the defaults), written
/// into the flight's directory.
fn vehicle_config(f: &Flight, toml: &str) -> String {
    let path = f.dir().join("vehicle.toml");
    std::fs::write(&path, toml).unwrap();
    path.display().to_string()
}

/// The value of `field=` on the last line of `log` that contains `message`.
fn logged_count(log: &str, message: &str, field: &str) -> u64 {
    let line = log
        .lines()
        .rfind(|l| l.contains(message))
        .unwrap_or_else(|| panic!("no {message:?} in\n{log}"));
    let value = line
        .split_whitespace()
        .find_map(|w| w.strip_prefix(&format!("{field}=")))
        .unwrap_or_else(|| panic!("no {field}= in {line}"));
    value.parse().unwrap_or_else(|_| panic!("{field}={value}"))
}

#[test]
fn a_ground_station_restarted_in_flight_gets_the_vehicle_back() {
    let mut f = Flight::new("fault_gcs_restart");
    f.start_bench(30, &["--answer-timeout", "10"]);
    // A land bound long enough that the new station's start-up (wall time, while the
    // bench runs on alone) cannot reach it.
    let config = vehicle_config(&f, "[failsafe]\nlink_land_after_s = 60.0\n");
    f.start_vehicle(&["--config", &config]);
    f.start_gcs(FLY_OUT, false, &[]);
    f.wait_for("gcs-1.log", "script: done", 3 * MINUTE);
    f.gcs(1).0.kill().unwrap();
    f.wait_for("vehicle-1.log", "LinkLostHover", MINUTE);
    // As an operator would: wait for the failsafe to clear once the link is back.
    f.start_gcs(
        "wait hover; wait 1s; start; wait 2s; stop; wait disarmed",
        true,
        &[],
    );
    f.wait_for("gcs-2.log", "script: done", 3 * MINUTE);
    f.finish(3 * MINUTE);
    let vehicle = f.read("vehicle-1.log");
    assert!(!vehicle.contains("LinkLostLand"), "{vehicle}");
    let lost = vehicle.find("LinkLostHover").unwrap();
    let resumed = vehicle[lost..]
        .find("to=Displacement")
        .expect("not displacing again under the new ground station");
    assert!(
        vehicle[lost + resumed..].contains("to=Disarmed"),
        "{vehicle}"
    );
    // The new station numbered its commands after the old one's: none was a replay.
    assert!(!vehicle.contains("replays"), "{vehicle}");
    f.assert_landed();
}

#[test]
fn a_bench_paused_past_the_imu_bound_makes_the_vehicle_cut_its_motors() {
    let mut f = Flight::new("fault_bench_pause");
    f.start_bench(20, &["--reply-timeout", "30"]);
    f.start_vehicle(&[]);
    f.start_gcs("arm; take_off 1.0; wait hover", false, &[]);
    f.wait_for("gcs-1.log", "script: done", 3 * MINUTE);
    // The IMU bound is 0.5 s of wall time ([failsafe] imu_timeout_s).
    f.bench().signal(Signal::SIGSTOP);
    std::thread::sleep(Duration::from_millis(1500));
    f.bench().signal(Signal::SIGCONT);
    f.wait_for("vehicle-1.log", "failsafe=ImuLost", MINUTE);
    f.finish(3 * MINUTE);
    let vehicle = f.read("vehicle-1.log");
    let line = vehicle
        .lines()
        .find(|l| l.contains("failsafe=ImuLost"))
        .unwrap();
    assert!(line.contains("reason="), "no reason given: {line}");
    // The ground station heard why.
    assert!(f.read("telemetry-1.jsonl").contains("\"imu_lost\""));
    // Cut in the air, and cut for good.
    let truth = f.truth();
    let cut = truth
        .iter()
        .position(|s| -s.position_m[2] > 0.5 && s.esc_commands == [0; 4])
        .expect("the motors were never cut in the air");
    assert!(truth[cut..].iter().all(|s| s.esc_commands == [0; 4]));
}

#[test]
fn a_vehicle_restarted_on_the_ground_is_taken_in_by_the_running_bench() {
    // Real time through the emulated link: the bench goes on while the vehicle is away, as a
    // HIL bench does, and the same ground station flies the new vehicle.
    let mut f = Flight::new("fault_vehicle_restart");
    f.start_bench(16, &["--mode", "real-time"]);
    f.start_vehicle(&[]);
    f.start_gcs("wait 4s; arm; take_off 1.0; wait hover", false, &[]);
    std::thread::sleep(Duration::from_secs(2));
    f.vehicle(1).0.kill().unwrap();
    std::thread::sleep(Duration::from_millis(500));
    f.start_vehicle(&[]);
    assert!(f.finish(MINUTE).success(), "{}", f.logs());
    let second = f.read("vehicle-2.log");
    for mode in ["to=Armed", "to=TakingOff", "to=Hovering"] {
        assert!(second.contains(mode), "no {mode} in\n{}", f.logs());
    }
    assert!(!second.contains("failsafe=LinkLost"), "{}", f.logs());
    assert!(!f.read("vehicle-1.log").contains("to=Armed"));
    assert!(f.read("gcs-1.log").contains("script: done"), "{}", f.logs());
    let truth = f.truth();
    let last = truth.last().unwrap();
    assert!(
        (-last.position_m[2] - 1.0).abs() < 0.1,
        "not hovering at 1 m: {last:?}"
    );
    assert_eq!(f.summary()["crashed"], false);
}

/// Deterministic noise for the corrupted inputs.
fn noise(state: &mut u64) -> u8 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    (*state >> 24) as u8
}

const BAD_DATAGRAMS: u64 = 400;
const BAD_MESSAGES: u64 = 50;

/// Sends the burst of corrupted CAN datagrams to the flight's mcast bus: random bytes,
/// truncated headers, a wrong magic, and real ESC commands with a bit flipped (bad CRC).
fn corrupt_the_bus(f: &Flight) {
    let bus: u8 = f.bus().trim_start_matches("mcast:").parse().unwrap();
    let socket = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::DGRAM, None).unwrap();
    socket
        .bind(&SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0).into())
        .unwrap();
    socket.set_multicast_if_v4(&Ipv4Addr::LOCALHOST).unwrap();
    socket.set_multicast_loop_v4(true).unwrap();
    let to = SocketAddrV4::new(mcast_group(bus), MCAST_PORT).into();
    let mut state = 0x9E37_79B9_7F4A_7C15;
    // An ESC RawCommand-looking frame from the vehicle's node: full throttle if it got in.
    let esc = CanFrame::extended(0x1004_030A, &[0xFF; 8]).unwrap();
    for i in 0..BAD_DATAGRAMS {
        let datagram: Vec<u8> = match i % 4 {
            0 => (0..noise(&mut state) % 40)
                .map(|_| noise(&mut state))
                .collect(),
            1 => encode_datagram(&esc)[..(noise(&mut state) % 10) as usize].to_vec(),
            2 => {
                let mut d = encode_datagram(&esc);
                d[0] ^= 0xFF;
                d
            }
            _ => {
                let mut d = encode_datagram(&esc);
                let last = d.len() - 1;
                d[last] ^= 1 << (noise(&mut state) % 8);
                d
            }
        };
        socket.send_to(&datagram, &to).unwrap();
        if i % 50 == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

/// Publishes malformed messages on every key the vehicle, the ground station and the bench
/// read: bytes that are not JSON, JSON of the wrong shape, a truncated camera frame.
fn corrupt_the_link(f: &Flight) {
    let args = SessionArgs {
        connect: vec![f.endpoint().to_owned()],
        ..SessionArgs::default()
    };
    let config = args.to_config(DefaultRole::Spoke).unwrap();
    let runtime = tokio::runtime::Runtime::new().unwrap();
    runtime.block_on(async {
        let session = zenoh::open(config).await.unwrap();
        let keys = Keys::new(Keys::DEFAULT_VEHICLE).unwrap();
        let garbage: [&[u8]; 5] = [
            b"\xff\xfe not json",
            br#"{"seq": "three", "t_us": -1}"#,
            br#"{"t_us": 1000, "command": "self_destruct", "seq": 1}"#,
            b"TFCF\x01\x00",
            b"",
        ];
        for topic in LinkTopic::ALL {
            for key in [keys.rx(topic), keys.tx(topic)] {
                for i in 0..BAD_MESSAGES {
                    let payload = garbage[i as usize % garbage.len()];
                    // Block, not zenoh's default Drop: every one must arrive to be counted.
                    session
                        .put(&key, payload.to_vec())
                        .congestion_control(zenoh::qos::CongestionControl::Block)
                        .await
                        .unwrap();
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
        session.close().await.unwrap();
    });
}

#[test]
fn corrupted_can_datagrams_and_malformed_link_messages_are_counted_and_ignored() {
    let mut f = Flight::new("fault_garbage");
    // Real time: the flight gives the burst 8 s of wall time to arrive in. A lockstep bench
    // on a fast machine can finish the flight before the last message is sent.
    f.start_bench(25, &["--mode", "real-time"]);
    f.start_vehicle(&[]);
    f.start_gcs(
        "arm; take_off 1.0; wait hover; start; wait 8s; stop; wait disarmed",
        true,
        &[],
    );
    f.wait_for("vehicle-1.log", "to=Displacement", 3 * MINUTE);
    corrupt_the_bus(&f);
    corrupt_the_link(&f);
    assert!(
        !f.read("vehicle-1.log").contains("to=Landing"),
        "the flight landed before the burst was sent: the machine is too loaded for this test"
    );
    f.wait_for("gcs-1.log", "script: done", 3 * MINUTE);
    f.finish(3 * MINUTE);
    let vehicle = f.read("vehicle-1.log");
    assert_eq!(
        logged_count(&vehicle, "vehicle stopped", "bad_datagrams"),
        BAD_DATAGRAMS,
        "{vehicle}"
    );
    // Commands, guidance and heartbeats: not JSON, the wrong shape, or empty. One payload in
    // five, `{"t_us": 1000, "command": "self_destruct", "seq": 1}`, is a well-formed heartbeat
    // with a field it does not know, which a receiver ignores (forward compatibility): the
    // vehicle takes those 10 in; as a command or guidance it is refused.
    let rejected = logged_count(&vehicle, "vehicle stopped", "link_rejected");
    let expected = 3 * BAD_MESSAGES - BAD_MESSAGES / 5;
    assert!(
        rejected >= expected,
        "link_rejected={rejected}, expected at least {expected}\n{vehicle}"
    );
    let gcs = f.read("gcs-1.log");
    assert!(
        logged_count(&gcs, "malformed=", "malformed") >= 2 * BAD_MESSAGES,
        "{gcs}"
    );
    assert!(
        f.read("bench.log")
            .contains("link samples without a readable time")
    );
    assert!(vehicle.contains("to=Landing") && vehicle.contains("to=Disarmed"));
    f.assert_landed();
}

/// A bench configuration whose link goes dark in both directions from `from_s` for
/// `for_s` (the `[[link_schedule]]` of bench/src/link/schedule.rs); the downlink alone when
/// not `uplink`.
fn blackout(f: &Flight, from_s: f64, for_s: f64, uplink: bool) -> String {
    let path = f.dir().join("bench.toml");
    let (dark, back) = if uplink {
        ("\nuplink = { loss = 1.0 }", "\nuplink = { loss = 0.0 }")
    } else {
        ("", "")
    };
    let text = format!(
        "[[link_schedule]]\nat_s = {from_s}\ndownlink = {{ loss = 1.0 }}{dark}\n\n\
         [[link_schedule]]\nat_s = {}\ndownlink = {{ loss = 0.0 }}{back}\n",
        from_s + for_s
    );
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// When the blackout starts: a few seconds into the displacement (seed 7, lockstep).
const BLACKOUT_AT_S: f64 = 9.0;

/// The vehicle is flying when the blackout starts (else the test shows nothing).
fn assert_flying_at(f: &Flight, t_s: f64) {
    let truth = f.truth();
    let at = truth
        .iter()
        .find(|s| s.t_us.as_secs_f64() >= t_s)
        .expect("the run reached the blackout");
    assert!(-at.position_m[2] > 0.8, "not flying at {t_s} s: {at:?}");
}

/// Flies out and, from [`BLACKOUT_AT_S`], through a blackout of `for_s` (of the downlink
/// alone when not `uplink`), with `script`.
fn fly_through_blackout(name: &str, for_s: f64, uplink: bool, script: &str) -> Flight {
    let mut f = Flight::new(name);
    let config = blackout(&f, BLACKOUT_AT_S, for_s, uplink);
    f.start_bench(30, &["--config", &config]);
    f.start_vehicle(&[]);
    f.start_gcs(script, true, &[]);
    f.wait_for("gcs-1.log", "script: done", 3 * MINUTE);
    f.finish(3 * MINUTE);
    assert_flying_at(&f, BLACKOUT_AT_S);
    f
}

#[test]
fn a_3_s_link_blackout_makes_the_vehicle_hover_then_fly_on() {
    let f = fly_through_blackout(
        "fault_blackout_3",
        3.0,
        true,
        "arm; take_off 1.0; wait hover; start; wait displacement; wait 8s; stop; wait disarmed",
    );
    let vehicle = f.read("vehicle-1.log");
    let lost = vehicle.find("LinkLostHover").expect("no hover failsafe");
    assert!(!vehicle.contains("LinkLostLand"), "{vehicle}");
    // Back on the link, the operator's stop lands it.
    let landing = vehicle[lost..].find("to=Landing").expect("no landing");
    assert!(
        vehicle[lost + landing..].contains("to=Disarmed"),
        "{vehicle}"
    );
    // It hovered: level at its altitude, not speeding up. (It cannot hold its position: its
    // speed comes from the flow the ground station measures, and only drag brakes it; and
    // its "level" is the accelerometer's, which the body drag of its flight tilts by a
    // fraction of a degree against the true vertical, so it may not slow down either.)
    let truth = f.truth();
    let at = |t_s: f64| *truth.iter().find(|s| s.t_us.as_secs_f64() >= t_s).unwrap();
    let speed_m_s =
        |s: &protocol::link::bench::VehicleTruth| s.velocity_m_s[0].hypot(s.velocity_m_s[1]);
    let (early, late) = (at(BLACKOUT_AT_S + 1.5), at(BLACKOUT_AT_S + 2.9));
    assert!(
        speed_m_s(&late) < speed_m_s(&early) + 0.1,
        "speeding up: {early:?} {late:?}"
    );
    for s in truth
        .iter()
        .filter(|s| (BLACKOUT_AT_S + 1.0..BLACKOUT_AT_S + 3.0).contains(&s.t_us.as_secs_f64()))
    {
        assert!(
            (-s.position_m[2] - 1.0).abs() < 0.1,
            "off its altitude: {s:?}"
        );
        assert!(
            s.attitude_rad[0].abs().max(s.attitude_rad[1].abs()) < 0.05,
            "not level: {s:?}"
        );
    }
    f.assert_landed();
}

#[test]
fn a_10_s_link_blackout_makes_the_vehicle_land() {
    let f = fly_through_blackout(
        "fault_blackout_10",
        10.0,
        true,
        "arm; take_off 1.0; wait hover; start; wait displacement; wait disarmed",
    );
    let vehicle = f.read("vehicle-1.log");
    let hover = vehicle.find("LinkLostHover").expect("no hover failsafe");
    let land = vehicle.find("LinkLostLand").expect("no land failsafe");
    assert!(hover < land, "{vehicle}");
    assert!(vehicle[land..].contains("to=Disarmed"), "{vehicle}");
    // Down before the link came back.
    let truth = f.truth();
    let back = truth
        .iter()
        .find(|s| s.t_us.as_secs_f64() >= BLACKOUT_AT_S + 10.0)
        .unwrap();
    assert!(-back.position_m[2] < 0.02, "still in the air: {back:?}");
    f.assert_landed();
}

#[test]
fn a_4_s_downlink_blackout_ends_the_displacement_in_a_guidance_hover() {
    // The ground station still heard (its heartbeats go up), but no frame comes down, so no
    // flow goes up: 2 s later the vehicle leaves its displacement and hovers; the frames
    // back, the failsafe clears and the operator's stop lands it.
    let f = fly_through_blackout(
        "fault_downlink_4",
        4.0,
        false,
        "arm; take_off 1.0; wait hover; start; wait displacement; wait 10s; stop; wait disarmed",
    );
    let vehicle = f.read("vehicle-1.log");
    assert!(!vehicle.contains("LinkLost"), "{vehicle}");
    let lost = vehicle
        .find("failsafe=GuidanceLostHover")
        .expect("no guidance failsafe");
    assert!(!vehicle.contains("GuidanceLostLand"), "{vehicle}");
    // 2 s after the last frame's capture, and a frame or two.
    let line = &vehicle[vehicle[..lost].rfind('\n').map_or(0, |i| i + 1)..];
    let at_s: f64 = line
        .split("t=")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|t| t.parse().ok())
        .expect("the failsafe's time");
    assert!(
        (BLACKOUT_AT_S + 1.9..BLACKOUT_AT_S + 2.3).contains(&at_s),
        "GuidanceLostHover at {at_s} s for a blackout from {BLACKOUT_AT_S} s"
    );
    // The displacement ended with it (the mode's line comes just before the failsafe's).
    let ended = vehicle[..lost]
        .rfind("from=Displacement to=Hovering")
        .expect("the displacement did not end");
    assert!(
        !vehicle[ended..lost].contains("mode t="),
        "another mode change between: {vehicle}"
    );
    let back = vehicle[lost..]
        .find("fresh flow from the ground station again")
        .expect("the failsafe did not clear");
    assert!(
        vehicle[lost + back..].contains("to=Landing"),
        "the operator's stop did not land it: {vehicle}"
    );
    let gcs = f.read("gcs-1.log");
    assert!(gcs.contains("VehicleLeftDisplacement"), "{gcs}");
    f.assert_landed();
}

#[test]
fn disk_full_under_the_recording_is_a_clear_error_and_the_flight_goes_on() {
    let mut f = Flight::new("fault_disk_full");
    f.start_bench(25, &["--record", "/dev/full"]);
    f.start_vehicle(&[]);
    f.start_gcs(
        "arm; take_off 1.0; wait hover; start; wait 2s; stop; wait disarmed",
        true,
        &[],
    );
    let status = f.finish(3 * MINUTE);
    assert!(!status.success(), "the bench hid the failed recording");
    let bench = f.read("bench.log");
    assert!(
        bench.contains("the recording failed: the run goes on unrecorded"),
        "{bench}"
    );
    assert!(bench.contains("No space left on device"), "{bench}");
    assert!(
        bench.contains("the recording /dev/full failed during the run, which went on without it"),
        "{bench}"
    );
    assert!(f.read("gcs-1.log").contains("script: done"), "{}", f.logs());
    assert_eq!(f.summary()["sim_time_s"], 25.0);
    assert!(
        f.summary()["recording_error"]
            .as_str()
            .unwrap()
            .contains("No space")
    );
    f.assert_landed();
}
