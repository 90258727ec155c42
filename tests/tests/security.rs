//! Security on a real network, with the shipped zenoh configuration of `config/zenoh/`
//! loaded by the real binaries in lockstep: the bench is the zenoh router and admits only the
//! users of its dictionary (user/password authentication), each to its own keys (access
//! control); the vehicle and the ground station connect to it as clients with their
//! credentials. The tests show that:
//!
//! - An intruder is not obeyed. While the vehicle hovers, sessions publish kills and starts
//!   with the next sequence numbers and the current stamp, on the ground station's `tx` key
//!   (which the bench forwards) and on the vehicle's `rx` key (past the link), and try to cut
//!   the emulated link. A client without credentials and one with a wrong password are
//!   refused at the handshake; tauflow's default session (a peer, no credentials) opens but
//!   reaches nobody; the read-only `viewer` (it reads the telemetry), the `vehicle` user
//!   posing as the ground station, and the ground station's own user on the vehicle's `rx`
//!   key are let in, and the access control drops what they send. The flight ends as the
//!   script says: nothing of theirs reached the vehicle, not even to be refused.
//! - The same intruder with the ground station's credentials, on its `tx` key, is obeyed: the
//!   vehicle is killed in flight. The attack is well formed and in time; only the
//!   credentials stop it above.
//! - Replayed and stale commands are refused: a session with the ground station's
//!   credentials replays, byte for byte, the commands it captured on the link (lower and equal
//!   sequence numbers), then sends a kill with a new number stamped 5 s ago (the vehicle's
//!   `max_command_age_s` is 3 s). The vehicle refuses them and says so over the link; the
//!   flight goes on.
//! - A process with a wrong password does not start: it exits with an error that says which
//!   user the hub refused.
//! - The access control is the table of `config/zenoh/README.md`, key by key: what each user
//!   may send the bench and what the bench delivers to it.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use protocol::SimTime;
use protocol::link::codec::{decode_json, encode_json};
use protocol::link::diagnostics::DiagTopic;
use protocol::link::gcs_to_vehicle::{Command as Order, OperatorCommand};
use protocol::link::session::DefaultRole;
use protocol::link::vehicle_to_gcs::{Event, Failsafe, FlightMode, Telemetry};
use protocol::link::{BenchTopic, Keys, LinkTopic, SessionArgs, Side};
use tests::{ChildGuard, binary, free_tcp_endpoint, package_dir, test_bus};
use zenoh::Wait;

/// The shipped configuration of a real network.
fn config_dir() -> PathBuf {
    package_dir().join("../config/zenoh")
}

fn keys() -> Keys {
    Keys::new(Keys::DEFAULT_VEHICLE).unwrap()
}

/// A flight of the three binaries, each with its shipped config file and the test's
/// endpoint on top.
struct Run {
    dir: tempfile::TempDir,
    endpoint: String,
    bus: String,
    bench: ChildGuard,
    vehicle: Option<ChildGuard>,
    gcs: Option<ChildGuard>,
}

/// How a flight ended.
struct Outcome {
    bench_ok: bool,
    summary: serde_json::Value,
    gcs_status: ExitStatus,
    gcs_log: String,
    vehicle_log: String,
    bench_log: String,
    telemetry: Vec<Telemetry>,
}

impl Run {
    /// Starts the bench (lockstep, `duration_s` of simulation time) as the router.
    fn bench(name: &str, duration_s: u32) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let endpoint = free_tcp_endpoint();
        let bus = test_bus(name);
        let bench = ChildGuard::spawn(
            Command::new(binary("bench"))
                .args(["run", "--can", &bus, "--mode", "lockstep", "--seed", "7"])
                .args(["--duration", &duration_s.to_string()])
                .args(["--answer-timeout", "10", "--wait-for-vehicle", "30"])
                .arg("--zenoh-config")
                .arg(config_dir().join("bench.json5"))
                .args(["--zenoh-listen", &endpoint])
                .arg("--summary")
                .arg(dir.path().join("summary.json"))
                .stdout(Stdio::null())
                .stderr(log_file(dir.path(), "bench.log")),
        );
        Self {
            dir,
            endpoint,
            bus,
            bench,
            vehicle: None,
            gcs: None,
        }
    }

    /// Starts the vehicle and the ground station (running `script`, then exiting).
    fn fly(&mut self, script: &str) {
        let config = |name: &str| config_dir().join(name);
        self.vehicle = Some(ChildGuard::spawn(
            Command::new(binary("vehicle"))
                .args(["--can", &self.bus])
                .arg("--zenoh-config")
                .arg(config("vehicle.json5"))
                .args(["--zenoh-connect", &self.endpoint])
                .stdout(Stdio::null())
                .stderr(log_file(self.dir.path(), "vehicle.log")),
        ));
        self.gcs = Some(ChildGuard::spawn(
            Command::new(binary("groundstation"))
                .args(["--no-console", "--exit-after-script", "--script", script])
                .arg("--zenoh-config")
                .arg(config("groundstation.json5"))
                .args(["--zenoh-connect", &self.endpoint])
                .arg("--telemetry-log")
                .arg(self.dir.path().join("telemetry.jsonl"))
                .stdout(Stdio::null())
                .stderr(log_file(self.dir.path(), "gcs.log")),
        ));
    }

    /// Whether the bench still runs (it ends the flight).
    fn running(&mut self) -> bool {
        self.bench.0.try_wait().unwrap().is_none()
    }

    fn read(&self, name: &str) -> String {
        std::fs::read_to_string(self.dir.path().join(name)).unwrap_or_default()
    }

    /// Waits for the bench to end, then for the ground station (killed after 10 s).
    fn finish(mut self) -> Outcome {
        let bench_ok = self.bench.wait_bounded(Duration::from_secs(150)).success();
        let gcs = self.gcs.as_mut().expect("flying");
        let gcs_status = gcs.wait_or_kill(Duration::from_secs(10));
        drop(self.vehicle.take());
        let summary = serde_json::from_str(&self.read("summary.json"))
            .unwrap_or_else(|_| panic!("no summary; the bench said:\n{}", self.read("bench.log")));
        Outcome {
            bench_ok,
            summary,
            gcs_status,
            gcs_log: self.read("gcs.log"),
            vehicle_log: self.read("vehicle.log"),
            bench_log: self.read("bench.log"),
            telemetry: self
                .read("telemetry.jsonl")
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .collect(),
        }
    }
}

fn log_file(dir: &Path, name: &str) -> std::fs::File {
    std::fs::File::create(dir.join(name)).unwrap()
}

/// A session's configuration as a tauflow process builds it: from shipped file `file` (none:
/// tauflow's defaults, a loopback peer without credentials), connecting to `endpoint`, trying
/// for `connect_ms`.
fn session_config(file: Option<&str>, endpoint: &str, connect_ms: u32) -> zenoh::Config {
    let args = SessionArgs {
        config_file: file.map(|f| config_dir().join(f)),
        connect: vec![endpoint.into()],
        ..Default::default()
    };
    let mut config = args.to_config(DefaultRole::Spoke).unwrap();
    config
        .insert_json5("connect/timeout_ms", &connect_ms.to_string())
        .unwrap();
    config
}

/// Sets (or, with `None`, removes) the credentials of `config`.
fn with_credentials(
    mut config: zenoh::Config,
    user: Option<&str>,
    password: Option<&str>,
) -> zenoh::Config {
    let json = |v: Option<&str>| serde_json::to_string(&v).unwrap();
    config
        .insert_json5("transport/auth/usrpwd/user", &json(user))
        .unwrap();
    config
        .insert_json5("transport/auth/usrpwd/password", &json(password))
        .unwrap();
    config
}

/// What a session saw of the link.
#[derive(Default)]
struct Seen {
    telemetry: Option<Telemetry>,
    telemetry_count: u64,
    events: Vec<Event>,
    /// The ground station's commands, as sent.
    commands: Vec<(u64, Vec<u8>)>,
}

/// Subscribers that fill a [`Seen`]; kept alive by the caller.
fn watch(
    session: &zenoh::Session,
    keys: &[String],
) -> (Arc<Mutex<Seen>>, Vec<zenoh::pubsub::Subscriber<()>>) {
    let seen = Arc::new(Mutex::new(Seen::default()));
    let subscribers = keys
        .iter()
        .map(|key| {
            let seen = seen.clone();
            session
                .declare_subscriber(key.as_str())
                .callback(move |sample| {
                    let bytes = sample.payload().to_bytes();
                    let key = sample.key_expr().as_str();
                    let mut seen = seen.lock().unwrap();
                    if key.ends_with("/telemetry") {
                        if let Ok(t) = decode_json::<Telemetry>(&bytes) {
                            seen.telemetry = Some(t);
                            seen.telemetry_count += 1;
                        }
                    } else if key.ends_with("/event") {
                        if let Ok(e) = decode_json::<Event>(&bytes) {
                            seen.events.push(e);
                        }
                    } else if let Ok(c) = decode_json::<OperatorCommand>(&bytes) {
                        seen.commands.push((c.seq, bytes.into_owned()));
                    }
                })
                .wait()
                .unwrap()
        })
        .collect();
    (seen, subscribers)
}

fn put(session: &zenoh::Session, key: &str, command: &OperatorCommand) {
    session
        .put(key, encode_json(command).unwrap())
        .wait()
        .unwrap();
}

/// An intruder: a session that opened, the keys it publishes commands on, and whether it
/// also tries to cut the emulated link (a LinkConfig that loses everything).
struct Attacker {
    name: &'static str,
    session: zenoh::Session,
    keys: Vec<String>,
    cut_link: bool,
    sent: u64,
}

impl Attacker {
    fn new(name: &'static str, session: zenoh::Session, keys: &[String], cut_link: bool) -> Self {
        Self {
            name,
            session,
            keys: keys.to_vec(),
            cut_link,
            sent: 0,
        }
    }
}

/// Both directions of the emulated link lose every message.
const CUT_LINK: &str = r#"{"uplink": {"loss": 1.0}, "downlink": {"loss": 1.0}}"#;

/// While the flight runs: every 100 ms that `watcher` sees the vehicle hovering, each
/// attacker publishes a kill and a start with the next two sequence numbers and the
/// telemetry's stamp on each of its keys (and cuts the link if it would). Returns the rounds
/// played.
fn attack(run: &mut Run, watcher: &Mutex<Seen>, attackers: &mut [Attacker]) -> u64 {
    let mut rounds = 0;
    while run.running() {
        let telemetry = watcher.lock().unwrap().telemetry.clone();
        if let Some(t) = telemetry.filter(|t| t.mode == FlightMode::Hovering) {
            let last = t.last_command.as_ref().map_or(0, |a| a.seq);
            for attacker in attackers.iter_mut() {
                for key in &attacker.keys {
                    for (next, command) in [(1, Order::Kill), (2, Order::Start)] {
                        let order = OperatorCommand {
                            seq: last + next,
                            t_us: t.t_us,
                            command,
                        };
                        put(&attacker.session, key, &order);
                        attacker.sent += 1;
                    }
                }
                if attacker.cut_link {
                    let key = keys().bench(BenchTopic::LinkConfig);
                    attacker.session.put(key, CUT_LINK).wait().unwrap();
                }
            }
            rounds += 1;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    rounds
}

/// A session with shipped client file `file`: it retries for up to 20 s, until the bench
/// listens.
fn open(file: &str, endpoint: &str) -> zenoh::Session {
    zenoh::open(session_config(Some(file), endpoint, 20_000))
        .wait()
        .unwrap_or_else(|e| panic!("{file}: {e}"))
}

const HOVER_SCRIPT: &str = "arm; take_off 1.0; wait hover; wait 6s; stop; wait disarmed";

fn command_lines(log: &str) -> Vec<&str> {
    log.lines()
        .filter(|l| l.contains(" command seq="))
        .collect()
}

fn assert_flew_the_script(o: &Outcome) {
    assert!(
        o.bench_ok && o.summary["crashed"] == false,
        "the bench failed: {}\nvehicle:\n{}\nground station:\n{}",
        o.summary,
        o.vehicle_log,
        o.gcs_log
    );
    assert!(
        o.gcs_status.success() && o.gcs_log.contains("script: done"),
        "{}",
        o.gcs_log
    );
    assert!(
        -o.summary["final_truth"]["position_m"][2].as_f64().unwrap() < 0.02,
        "not on the floor: {}",
        o.summary
    );
    assert!(o.vehicle_log.contains("to=Disarmed"), "{}", o.vehicle_log);
}

#[test]
fn an_intruder_without_the_ground_stations_credentials_is_not_obeyed() {
    let mut run = Run::bench("security_intruders", 20);
    let k = keys();
    let viewer = open("viewer.json5", &run.endpoint);
    let (seen, _subs) = watch(&viewer, &[k.rx(LinkTopic::Telemetry)]);
    let targets = vec![k.tx(LinkTopic::Command), k.rx(LinkTopic::Command)];
    // Refused at the handshake: a client without credentials, and the ground station's user
    // with a guessed password.
    let anonymous_client = with_credentials(
        session_config(Some("viewer.json5"), &run.endpoint, 1000),
        None,
        None,
    );
    let guessed = with_credentials(
        session_config(Some("groundstation.json5"), &run.endpoint, 1000),
        Some("gcs"),
        Some("tauflow"),
    );
    for (name, config) in [
        ("anonymous client", anonymous_client),
        ("wrong password", guessed),
    ] {
        assert!(zenoh::open(config).wait().is_err(), "the {name} was let in");
    }
    // Open, but not obeyed: tauflow's default session (a peer without credentials: it opens,
    // connected to nobody); and, let in by the bench, the viewer (read-only), the vehicle's
    // user (credentials taken off a vehicle) posing as the ground station, and the ground
    // station's user past the link, on the vehicle's rx key. All try to cut the link.
    let anonymous = zenoh::open(session_config(None, &run.endpoint, 1000))
        .wait()
        .unwrap();
    let rx_only = [k.rx(LinkTopic::Command)];
    let mut attackers = vec![
        Attacker::new("anonymous peer", anonymous, &targets, true),
        Attacker::new(
            "viewer",
            open("viewer.json5", &run.endpoint),
            &targets,
            true,
        ),
        Attacker::new(
            "vehicle user",
            open("vehicle.json5", &run.endpoint),
            &targets,
            true,
        ),
        Attacker::new(
            "gcs user past the link",
            open("groundstation.json5", &run.endpoint),
            &rx_only,
            true,
        ),
    ];
    run.fly(HOVER_SCRIPT);
    let rounds = attack(&mut run, &seen, &mut attackers);
    let telemetry_seen = seen.lock().unwrap().telemetry_count;
    let info = attackers[0].session.info();
    let peer_links = info.routers_zid().wait().count() + info.peers_zid().wait().count();
    let o = run.finish();

    assert_flew_the_script(&o);
    assert!(rounds >= 5, "only {rounds} attack rounds during the hover");
    for a in &attackers {
        assert!(a.sent >= 10, "the {} sent only {} commands", a.name, a.sent);
    }
    assert_eq!(peer_links, 0, "the anonymous peer reached someone");
    // The viewer is in: it reads the telemetry it is allowed to.
    assert!(
        telemetry_seen > 100,
        "the viewer saw {telemetry_seen} telemetry messages"
    );
    // Nothing the intruders sent reached the vehicle, not even to be refused, nor the bench.
    let commands = command_lines(&o.vehicle_log);
    assert_eq!(commands.len(), 3, "{commands:#?}");
    assert!(
        commands
            .iter()
            .all(|l| !l.contains("Kill") && !l.contains("Start")),
        "{commands:#?}"
    );
    assert!(
        !o.vehicle_log.contains("uplink rejected"),
        "{}",
        o.vehicle_log
    );
    assert!(
        !o.vehicle_log.contains("to=Displacement"),
        "{}",
        o.vehicle_log
    );
    assert!(o.telemetry.iter().all(|t| t.failsafe == Failsafe::None));
    let uplink = &o.summary["link"]["uplink"]["topics"]["command"];
    assert_eq!(uplink["sent"], 3, "{uplink}");
    // The link was never reconfigured (nor a configuration refused: none arrived).
    assert!(
        !o.bench_log.contains("link impairments changed")
            && !o.bench_log.contains("rejected a link configuration"),
        "{}",
        o.bench_log
    );
}

#[test]
fn the_same_intruder_with_the_ground_stations_credentials_is_obeyed() {
    let mut run = Run::bench("security_obeyed", 20);
    let k = keys();
    let viewer = open("viewer.json5", &run.endpoint);
    let (seen, _subs) = watch(&viewer, &[k.rx(LinkTopic::Telemetry)]);
    let mut attackers = vec![Attacker::new(
        "gcs user on the link",
        open("groundstation.json5", &run.endpoint),
        &[k.tx(LinkTopic::Command)],
        false,
    )];
    run.fly(HOVER_SCRIPT);
    let rounds = attack(&mut run, &seen, &mut attackers);
    let o = run.finish();
    assert!(rounds >= 1, "no attack round");
    // Killed in flight, it falls: the bench reports the crash.
    assert!(!o.bench_ok && o.summary["crashed"] == true, "{}", o.summary);
    let kill = command_lines(&o.vehicle_log)
        .into_iter()
        .find(|l| l.contains("command=Kill"))
        .unwrap_or_else(|| panic!("no kill in\n{}", o.vehicle_log));
    assert!(kill.contains("accepted=true"), "{kill}");
}

#[test]
fn replayed_and_stale_commands_are_refused_and_the_flight_goes_on() {
    let script =
        "arm; take_off 1.0; wait hover; take_off 1.5; wait hover; wait 5s; stop; wait disarmed";
    let mut run = Run::bench("security_replay", 26);
    let k = keys();
    // Authenticated as the ground station: it captures the commands on the link and reads
    // the telemetry and the events.
    let replayer = open("groundstation.json5", &run.endpoint);
    let (seen, _subs) = watch(
        &replayer,
        &[
            k.tx(LinkTopic::Command),
            k.rx(LinkTopic::Telemetry),
            k.rx(LinkTopic::Event),
        ],
    );
    run.fly(script);
    let mut replayed_at = None;
    while run.running() && replayed_at.is_none() {
        let (telemetry, captured) = {
            let s = seen.lock().unwrap();
            (s.telemetry.clone(), s.commands.clone())
        };
        let hovering_high = telemetry.filter(|t| {
            t.mode == FlightMode::Hovering && t.last_command.as_ref().is_some_and(|a| a.seq == 3)
        });
        if let Some(t) = hovering_high {
            // Byte for byte, oldest first: seq 1 and 2 are older than the last, 3 is the last.
            let mut seqs: Vec<u64> = captured.iter().map(|c| c.0).collect();
            seqs.dedup();
            assert_eq!(seqs, [1, 2, 3], "captured");
            for (_, bytes) in &captured {
                replayer
                    .put(k.tx(LinkTopic::Command), bytes.clone())
                    .wait()
                    .unwrap();
            }
            let stale = OperatorCommand {
                seq: 4,
                t_us: SimTime::from_micros(t.t_us.as_micros().saturating_sub(5_000_000)),
                command: Order::Kill,
            };
            put(&replayer, &k.tx(LinkTopic::Command), &stale);
            replayed_at = Some(t.t_us);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    while run.running() {
        std::thread::sleep(Duration::from_millis(50));
    }
    let events = std::mem::take(&mut seen.lock().unwrap().events);
    let o = run.finish();
    let replayed_at = replayed_at.expect("never saw the vehicle hover at 1.5 m");

    assert_flew_the_script(&o);
    // Refused, said in the log and over the link.
    for reason in [
        "command 1 replays an old sequence number (last was 3)",
        "command 2 replays an old sequence number (last was 3)",
        "command 4 is out of date",
    ] {
        assert!(
            o.vehicle_log.contains(reason),
            "no `{reason}` in\n{}",
            o.vehicle_log
        );
        assert!(
            events
                .iter()
                .any(|e| e.kind == "uplink_rejected" && e.message.contains(reason)),
            "no `{reason}` event"
        );
    }
    // The replay of 3, the last applied, is acknowledged again as a resend...
    let acks_of_3 = command_lines(&o.vehicle_log)
        .iter()
        .filter(|l| l.contains("seq=3 "))
        .count();
    assert!(acks_of_3 >= 2, "{}", o.vehicle_log);
    // ...but nothing is applied: no second climb (2 or 3 again), no kill; the stop that came
    // next (seq 4, which the refused kill did not use up) landed it.
    assert_eq!(
        o.vehicle_log.matches("to=TakingOff").count(),
        2,
        "{}",
        o.vehicle_log
    );
    assert!(
        !command_lines(&o.vehicle_log)
            .iter()
            .any(|l| l.contains("command=Kill")),
        "{}",
        o.vehicle_log
    );
    let stop = command_lines(&o.vehicle_log)
        .into_iter()
        .find(|l| l.contains("seq=4"))
        .unwrap_or_else(|| panic!("no stop in\n{}", o.vehicle_log));
    assert!(
        stop.contains("command=Stop") && stop.contains("accepted=true"),
        "{stop}"
    );
    // Hovering at 1.5 m from the replay until the stop, and the telemetry counted the refusals.
    let after: Vec<&Telemetry> = o
        .telemetry
        .iter()
        .filter(|t| t.t_us > replayed_at && t.mode == FlightMode::Hovering)
        .collect();
    assert!(!after.is_empty());
    assert!(
        after.iter().all(|t| (t.altitude_m - 1.5).abs() < 0.2),
        "left 1.5 m before the stop"
    );
    let rejected = |t: &Telemetry| t.loop_stats.link_rejected;
    let before = o
        .telemetry
        .iter()
        .filter(|t| t.t_us <= replayed_at)
        .map(rejected)
        .max()
        .unwrap_or(0);
    let end = o.telemetry.iter().map(rejected).max().unwrap_or(0);
    assert!(
        end >= before + 3,
        "link_rejected went from {before} to {end}"
    );
}

#[test]
fn a_process_with_a_wrong_password_stops_with_an_error_naming_its_user() {
    // The hub: a router session with the bench's shipped file.
    let endpoint = free_tcp_endpoint();
    let hub = SessionArgs {
        config_file: Some(config_dir().join("bench.json5")),
        listen: vec![endpoint.clone()],
        ..Default::default()
    }
    .to_config(DefaultRole::Hub)
    .unwrap();
    let _hub = zenoh::open(hub).wait().unwrap();
    let dir = tempfile::tempdir().unwrap();
    let wrong = dir.path().join("vehicle.json5");
    let shipped = std::fs::read_to_string(config_dir().join("vehicle.json5")).unwrap();
    assert!(shipped.contains("timeout_ms: 10000"), "{shipped}");
    std::fs::write(
        &wrong,
        shipped
            .replace("tauflow-example-vehicle-password", "guessed")
            .replace("timeout_ms: 10000", "timeout_ms: 1000"),
    )
    .unwrap();
    let out = tests::run_bounded(
        Command::new(binary("vehicle"))
            .args(["--can", &test_bus("auth_password")])
            .arg("--zenoh-config")
            .arg(&wrong)
            .args(["--zenoh-connect", &endpoint]),
        Duration::from_secs(30),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{stderr}");
    assert!(stderr.contains("user `vehicle`"), "{stderr}");
}

/// Every key a tauflow process uses, for the access-control matrix.
fn every_key() -> Vec<String> {
    let k = keys();
    let mut all: Vec<String> = LinkTopic::ALL
        .into_iter()
        .flat_map(|t| [k.tx(t), k.rx(t)])
        .collect();
    for side in [Side::Vehicle, Side::Gcs] {
        all.push(k.bench(BenchTopic::Delivered(side)));
        all.push(k.bench(BenchTopic::Processed(side)));
        all.push(k.alive(side));
    }
    for topic in [
        BenchTopic::TruthState,
        BenchTopic::FrameTruth,
        BenchTopic::LinkStats,
        BenchTopic::LinkConfig,
    ] {
        all.push(k.bench(topic));
    }
    all.push(k.diag(DiagTopic::Transition));
    all
}

/// The keys of `every_key` that end with one of `suffixes` (after `tauflow/uav1/`).
fn named(suffixes: &[&str]) -> Vec<String> {
    let mut keys: Vec<String> = suffixes
        .iter()
        .map(|s| format!("tauflow/{}/{s}", Keys::DEFAULT_VEHICLE))
        .collect();
    keys.sort();
    keys
}

#[test]
fn each_user_may_send_and_receive_only_on_its_own_keys() {
    // The hub: a router with the bench's shipped file; its own subscriber is the bench.
    let endpoint = free_tcp_endpoint();
    let hub_config = SessionArgs {
        config_file: Some(config_dir().join("bench.json5")),
        listen: vec![endpoint.clone()],
        ..Default::default()
    }
    .to_config(DefaultRole::Hub)
    .unwrap();
    let hub = zenoh::open(hub_config).wait().unwrap();
    let at_hub = Arc::new(Mutex::new(Vec::<(String, String)>::new()));
    let sink = at_hub.clone();
    let _bench = hub
        .declare_subscriber("tauflow/**")
        .callback(move |s| {
            let who = s.payload().try_to_string().unwrap().into_owned();
            sink.lock().unwrap().push((who, s.key_expr().to_string()));
        })
        .wait()
        .unwrap();
    let users = [
        ("vehicle", "vehicle.json5"),
        ("gcs", "groundstation.json5"),
        ("viewer", "viewer.json5"),
    ];
    let delivered = Arc::new(Mutex::new(Vec::<(String, String)>::new()));
    let mut sessions = Vec::new();
    let mut subscribers = Vec::new();
    for (user, file) in users {
        let session = open(file, &endpoint);
        // Each key on its own, as the processes subscribe (a wider one is refused).
        for key in every_key() {
            let sink = delivered.clone();
            subscribers.push(
                session
                    .declare_subscriber(key)
                    .callback(move |s| {
                        // Its own publications come back locally: not the hub's doing.
                        if s.payload().try_to_string().unwrap() == "hub" {
                            sink.lock()
                                .unwrap()
                                .push((user.into(), s.key_expr().to_string()));
                        }
                    })
                    .wait()
                    .unwrap(),
            );
        }
        sessions.push((user, session));
    }
    std::thread::sleep(Duration::from_millis(500));
    for (user, session) in &sessions {
        for key in every_key() {
            session.put(key, *user).wait().unwrap();
        }
    }
    for key in every_key() {
        hub.put(key, "hub").wait().unwrap();
    }
    std::thread::sleep(Duration::from_secs(1));
    let of = |list: &Mutex<Vec<(String, String)>>, user: &str| {
        let mut keys: Vec<String> = list
            .lock()
            .unwrap()
            .iter()
            .filter(|(who, _)| who == user)
            .map(|(_, key)| key.clone())
            .collect();
        keys.sort();
        keys
    };
    // What reached the bench from each user.
    assert_eq!(
        of(&at_hub, "vehicle"),
        named(&[
            "bench/vehicle/processed",
            "vehicle/tx/camera/down",
            "vehicle/tx/camera/front",
            "vehicle/tx/event",
            "vehicle/tx/telemetry",
        ])
    );
    assert_eq!(
        of(&at_hub, "gcs"),
        named(&[
            "bench/gcs/processed",
            "gcs/diag/transition",
            "gcs/tx/command",
            "gcs/tx/guidance",
            "gcs/tx/heartbeat",
        ])
    );
    assert_eq!(of(&at_hub, "viewer"), named(&[]));
    // What each user got of the bench's publications.
    assert_eq!(
        of(&delivered, "vehicle"),
        named(&[
            "bench/vehicle/delivered",
            "vehicle/rx/command",
            "vehicle/rx/guidance",
            "vehicle/rx/heartbeat",
        ])
    );
    assert_eq!(
        of(&delivered, "gcs"),
        named(&[
            "bench/gcs/delivered",
            "bench/link/stats",
            "gcs/rx/camera/down",
            "gcs/rx/camera/front",
            "gcs/rx/event",
            "gcs/rx/telemetry",
            "gcs/tx/command",
            "gcs/tx/guidance",
            "gcs/tx/heartbeat",
        ])
    );
    assert_eq!(
        of(&delivered, "viewer"),
        named(&["bench/link/stats", "gcs/rx/event", "gcs/rx/telemetry"])
    );
}
