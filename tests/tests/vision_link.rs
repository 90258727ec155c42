//! The vision on the live link: the three binaries in lockstep, the bench's cameras through a
//! link with 150 ms latency and 10 % loss both ways and a 0.6 s downlink blackout. The ground
//! station must process every frame it gets without error, stamp each frame's guidance at its
//! arrival plus the processing latency, report the staleness while the frames stop, and
//! measure the downward flow the bench's truth says it should.

use std::collections::HashMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use protocol::link::CameraId;
use protocol::link::bench::FrameTruth;
use protocol::link::gcs_to_vehicle::Guidance;
use tests::{ChildGuard, binary, free_tcp_endpoint, test_bus};

const LATENCY_US: u64 = 150_000;
const PROCESSING_US: u64 = 2_000;
const BLACKOUT_S: (f64, f64) = (7.0, 7.6);

fn lines<T: serde::de::DeserializeOwned>(path: &Path) -> Vec<T> {
    std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

#[test]
fn the_vision_runs_through_150_ms_latency_and_10_percent_loss_and_reports_staleness() {
    let dir = tempfile::tempdir().unwrap();
    let file = |name: &str| dir.path().join(name);
    std::fs::write(
        file("bench.toml"),
        format!(
            "[link.downlink]\nlatency_ms = 150.0\nloss = 0.1\n[link.uplink]\nlatency_ms = 150.0\nloss = 0.1\n\n\
             [[link_schedule]]\nat_s = {}\ndownlink = {{ latency_ms = 150.0, loss = 1.0 }}\n\n\
             [[link_schedule]]\nat_s = {}\ndownlink = {{ latency_ms = 150.0, loss = 0.1 }}\n",
            BLACKOUT_S.0, BLACKOUT_S.1
        ),
    )
    .unwrap();
    let endpoint = free_tcp_endpoint();
    let bus = test_bus("vision_link");
    let log = |name: &str| std::fs::File::create(file(name)).unwrap();
    // The bench first: it listens on the endpoint before the others open theirs (an
    // ephemeral port of theirs could otherwise take it).
    let mut bench = ChildGuard::spawn(
        Command::new(binary("bench"))
            .args(["run", "--can", &bus, "--mode", "lockstep", "--seed", "3"])
            .args(["--wait-for-vehicle", "30", "--answer-timeout", "10"])
            .args(["--duration", "16", "--zenoh-listen", &endpoint])
            .arg("--config")
            .arg(file("bench.toml"))
            .arg("--frame-truth")
            .arg(file("frames.jsonl"))
            .stdout(Stdio::null())
            .stderr(log("bench.log")),
    );
    let _vehicle = ChildGuard::spawn(
        Command::new(binary("vehicle"))
            .args(["--can", &bus, "--zenoh-connect", &endpoint])
            .stdout(Stdio::null())
            .stderr(log("vehicle.log")),
    );
    let mut gcs = ChildGuard::spawn(
        Command::new(binary("groundstation"))
            .args([
                "--no-console",
                "--exit-after-script",
                "--zenoh-connect",
                &endpoint,
            ])
            .args(["--script", "arm; take_off 1.0; wait hover; wait 6s"])
            .arg("--guidance-log")
            .arg(file("guidance.jsonl"))
            .stdout(Stdio::null())
            .stderr(log("gcs.log")),
    );
    let bench_status = bench.wait_bounded(Duration::from_secs(400));
    let logs = || {
        ["bench.log", "gcs.log", "vehicle.log"]
            .map(|n| {
                format!(
                    "== {n}\n{}",
                    std::fs::read_to_string(file(n)).unwrap_or_default()
                )
            })
            .join("\n")
    };
    assert!(bench_status.success(), "bench {bench_status}\n{}", logs());
    // The script ends well before the bench does; give the station a moment to exit.
    let deadline = std::time::Instant::now() + Duration::from_secs(30);
    let gcs_status = loop {
        if let Some(status) = gcs.0.try_wait().unwrap() {
            break status;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the ground station did not finish its script\n{}",
            logs()
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let gcs_log = std::fs::read_to_string(file("gcs.log")).unwrap();
    assert!(
        gcs_status.success(),
        "ground station {gcs_status}\n{}",
        logs()
    );

    // Every frame that arrived was processed.
    let stopped = gcs_log
        .lines()
        .find(|l| l.contains("ground station stopped"))
        .expect("the ground station's summary line");
    assert!(stopped.contains("vision_errors=0"), "{stopped}");
    assert!(!gcs_log.contains("frame not used"), "{gcs_log}");

    let guidance: Vec<Guidance> = lines(&file("guidance.jsonl"));
    let truth: HashMap<u32, FrameTruth> = lines::<FrameTruth>(&file("frames.jsonl"))
        .into_iter()
        .map(|t| (t.seq, t))
        .collect();
    let mut seen = HashMap::new();
    let (mut per_frame, mut reports) = (Vec::new(), Vec::new());
    for g in &guidance {
        if seen.insert((g.camera, g.frame_seq), ()).is_none() {
            per_frame.push(g);
        } else {
            reports.push(g);
        }
    }
    // About 90 % of the frames the ground station was there for, less the blackout's.
    let last_seq = per_frame.iter().map(|g| g.frame_seq).max().unwrap();
    let expected = 2.0 * f64::from(last_seq + 1) * 0.9 - 2.0 * 30.0 * (BLACKOUT_S.1 - BLACKOUT_S.0);
    assert!(
        per_frame.len() as f64 >= 0.9 * expected,
        "{} frames processed of about {expected:.0}",
        per_frame.len()
    );
    // Each frame's guidance: capture + downlink latency (to the next 2 ms step) + processing.
    for g in &per_frame {
        let age_us = g.t_us.as_micros() - g.capture_us.as_micros();
        assert!(
            (LATENCY_US + PROCESSING_US..=LATENCY_US + PROCESSING_US + 2_000).contains(&age_us),
            "{g:?}: {age_us} µs after its capture"
        );
    }
    // Staleness reports: only after 100 ms without a frame of that camera (the blackout,
    // or three frames lost in a row), then every 100 ms.
    for r in &reports {
        let last_arrival = per_frame
            .iter()
            .filter(|g| g.camera == r.camera && g.t_us < r.t_us)
            .map(|g| g.t_us.as_micros() - PROCESSING_US)
            .max()
            .unwrap();
        assert!(
            r.t_us.as_micros() - last_arrival >= 100_000,
            "{r:?} only {} µs after the last frame",
            r.t_us.as_micros() - last_arrival
        );
    }
    let in_blackout = |g: &&&Guidance| {
        let t = g.t_us.as_secs_f64();
        t > BLACKOUT_S.0 && t < BLACKOUT_S.1 + 0.3
    };
    // They name the last frame that came, its measurement's age counted to its capture
    // (the receiver counts on from there), at later and later times.
    for camera in [CameraId::Front, CameraId::Down] {
        let named: Vec<&&Guidance> = reports
            .iter()
            .filter(in_blackout)
            .filter(|g| g.camera == camera)
            .collect();
        assert!(named.len() >= 3, "{camera:?}: {named:?}");
        assert!(
            named.windows(2).all(|w| w[1].t_us > w[0].t_us
                && w[1].capture_us == w[0].capture_us
                && w[1].staleness_us == w[0].staleness_us),
            "{camera:?}: {named:?}"
        );
        let age_us = named.last().unwrap().t_us.as_micros()
            - (named[0].capture_us.as_micros() - named[0].staleness_us);
        assert!(age_us >= 500_000, "{camera:?}: {named:?}");
        let frame = per_frame
            .iter()
            .find(|g| g.camera == camera && g.frame_seq == named[0].frame_seq)
            .expect("the frame the reports name");
        assert_eq!(
            (frame.capture_us, frame.staleness_us),
            (named[0].capture_us, named[0].staleness_us)
        );
    }
    // After it, frames measure again.
    assert!(
        per_frame
            .iter()
            .any(|g| g.t_us.as_secs_f64() > BLACKOUT_S.1 + 0.5 && g.staleness_us == 0)
    );

    // The downward flow against the truth, over consecutive frames received in hover: the
    // flow of a pair is its mean, so the truth is the mean of the pair's two captures.
    let mut errors = Vec::new();
    let mut magnitudes = Vec::new();
    let mut previous: Option<u32> = None;
    for g in per_frame.iter().filter(|g| g.camera == CameraId::Down) {
        let consecutive = previous == Some(g.frame_seq.wrapping_sub(1));
        previous = Some(g.frame_seq);
        let (Some(x), Some(y), true) = (g.flow_x_px_s, g.flow_y_px_s, consecutive) else {
            continue;
        };
        let (Some(a), Some(b)) = (truth.get(&(g.frame_seq - 1)), truth.get(&g.frame_seq)) else {
            continue;
        };
        let (Some(fa), Some(fb), Some(depth)) =
            (a.flow_down_px_s, b.flow_down_px_s, b.depth_down_m)
        else {
            continue;
        };
        // At a steady altitude (eq. 10–15 assume no divergence to speak of).
        if depth < 0.5 || g.staleness_us > 0 || b.body_velocity_m_s[2].abs() > 0.1 {
            continue;
        }
        let true_flow = [(fa[0] + fb[0]) / 2.0, (fa[1] + fb[1]) / 2.0];
        errors.push((x - true_flow[0]).powi(2) + (y - true_flow[1]).powi(2));
        magnitudes.push(true_flow[0].powi(2) + true_flow[1].powi(2));
    }
    assert!(errors.len() > 100, "{} pairs compared", errors.len());
    let rms = |v: &[f64]| (v.iter().sum::<f64>() / v.len() as f64).sqrt();
    let (error, flow) = (rms(&errors), rms(&magnitudes));
    eprintln!(
        "cam_d in flight: RMS error {error:.2} px/s against an RMS flow of {flow:.1} px/s over {} pairs; {} staleness reports",
        errors.len(),
        reports.len()
    );
    assert!(
        error <= 0.15 * flow + 2.0,
        "RMS error {error:.2} px/s, RMS flow {flow:.1} px/s"
    );
}
