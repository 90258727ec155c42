//! The three real binaries in real time through the emulated link: the bench does not wait
//! for the sides' batch answers there, and must still take them in (a zenoh subscriber
//! nobody reads fills up and stops the bench's reception: the ground station's commands and
//! guidance stopped reaching the vehicle after about 2 s, which went to its link failsafes).

use std::time::Duration;

use tests::flight::Flight;

const MINUTE: Duration = Duration::from_secs(60);

/// What every flight here must show: the script done, the vehicle landed and disarmed by the
/// operator's stop, no link failsafe, no crash, and the uplink's commands delivered.
fn assert_flown_and_landed(f: &Flight, gcs: &str) {
    let station = f.read(gcs);
    assert!(station.contains("script: done"), "{}", f.logs());
    let vehicle = f.read("vehicle-1.log");
    for mode in [
        "to=Armed",
        "to=TakingOff",
        "to=Hovering",
        "to=Landing",
        "to=Disarmed",
    ] {
        assert!(vehicle.contains(mode), "no {mode} in\n{}", f.logs());
    }
    assert!(!vehicle.contains("failsafe=LinkLost"), "{}", f.logs());
    let summary = f.summary();
    let uplink = &summary["link"]["uplink"]["topics"];
    // arm, take_off, stop (and any resends).
    assert!(
        uplink["command"]["delivered"].as_u64().unwrap() >= 3,
        "{uplink}"
    );
    // Guidance for most frames, not only the first two seconds' worth.
    let frames = summary["captures"].as_u64().unwrap();
    let guidance = uplink["guidance"]["sent"].as_u64().unwrap();
    assert!(
        guidance * 2 >= frames,
        "{guidance} guidance for {frames} captures"
    );
    f.assert_landed();
}

#[test]
fn the_operators_sequence_completes_in_real_time_through_the_link() {
    let mut f = Flight::new("rt_link_sequence");
    f.start_bench(16, &["--mode", "real-time"]);
    f.start_vehicle(&[]);
    f.start_gcs(
        "arm; take_off 1.0; wait hover; start; wait 2s; stop; wait disarmed",
        true,
        &[],
    );
    assert!(f.finish(MINUTE).success(), "{}", f.logs());
    assert_flown_and_landed(&f, "gcs-1.log");
}

#[test]
fn a_ground_station_started_3_s_into_a_real_time_run_flies_the_vehicle() {
    let mut f = Flight::new("rt_link_late_join");
    f.start_bench(18, &["--mode", "real-time"]);
    f.start_vehicle(&[]);
    std::thread::sleep(Duration::from_secs(3));
    f.start_gcs(
        "arm; take_off 1.0; wait hover; stop; wait disarmed",
        true,
        &[],
    );
    assert!(f.finish(MINUTE).success(), "{}", f.logs());
    assert_flown_and_landed(&f, "gcs-1.log");
}
