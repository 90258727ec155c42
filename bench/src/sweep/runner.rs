//! The sweep's runs, the I/O. Each run is a child `bench run SCENARIO --no-record` (this
//! executable) with its seed and link settings on the command line, its own zenoh port and
//! its own CAN bus (one per job slot), in its own process group with the vehicle and the
//! ground station it starts, so that a timeout or Ctrl-C kills all three. As many run at
//! once as there are jobs, under a progress bar with the time left.
//!
//! The sweep's directory: `scenarios/` (each scenario as the sweep runs it, its variants
//! selected), `runs/<scenario>/<link point>/seed<S>/` (each run's `bench.log` and the
//! bench's own files under `<scenario>/<variant>-seed<S>/`), and the outputs
//! ([`super::output`]). A run is done when every variant's `score.json` parses and its
//! `summary.json` says the run was not interrupted; done runs are skipped, so an
//! interrupted sweep resumes where it stopped.

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressStyle};
use nix::sys::signal::{Signal, killpg};
use nix::unistd::Pid;
use protocol::config_file::ConfigFileError;
use serde::Deserialize;
use serde::de::DeserializeOwned;
use tokio::task::JoinSet;

use super::aggregate::{Row, SafeLatency};
use super::generalization::{Group, WorldTag, groups};
use super::grid::{self, Run, duration_text, time_left};
use super::output::{OutputPaths, write_outputs};
use super::{SweepConfig, SweepError, select_variants};
use crate::scenario::runner::run_dir;
use crate::scenario::score::RunScore;
use crate::scenario::{Scenario, Variant};
use crate::worlds::{Family, generate};

/// How the sweep runs.
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// The sweep's directory.
    pub out: PathBuf,
    /// Runs at once.
    pub jobs: usize,
    /// The mcast bus numbers the jobs take, first and last.
    pub buses: [u8; 2],
    /// Show a progress bar (else a line per run).
    pub progress: bool,
    /// Keep each run's recording and report.
    pub record: bool,
    /// Wall time one run may take.
    pub timeout: Duration,
}

impl SweepOptions {
    /// The options of `config`, with `jobs` and `buses` from the command line when given;
    /// jobs default to the machine's cores (at most one per bus).
    pub fn new(
        config: &SweepConfig,
        out: PathBuf,
        jobs: Option<usize>,
        buses: Option<[u8; 2]>,
        progress: bool,
    ) -> Result<Self, SweepError> {
        let buses = buses.unwrap_or(config.run.buses);
        if buses[0] > buses[1] {
            return Err(SweepError::Options(format!(
                "the buses {}-{} are in the wrong order",
                buses[0], buses[1]
            )));
        }
        let bus_count = usize::from(buses[1] - buses[0]) + 1;
        let jobs = match jobs.or(config.run.jobs) {
            Some(0) => return Err(SweepError::Options("jobs must be at least 1".into())),
            Some(n) if n > bus_count => {
                return Err(SweepError::Options(format!(
                    "{n} jobs need {n} CAN buses, the buses {}-{} are {bus_count}",
                    buses[0], buses[1]
                )));
            }
            Some(n) => n,
            None => std::thread::available_parallelism()
                .map_or(1, usize::from)
                .min(bus_count),
        };
        Ok(Self {
            out,
            jobs,
            buses,
            progress,
            record: config.run.record,
            timeout: Duration::from_secs_f64(config.run.timeout_s),
        })
    }
}

/// What the sweep did.
#[derive(Debug, Clone)]
pub struct SweepReport {
    /// Runs in the grid.
    pub runs: usize,
    /// Runs found done and skipped.
    pub skipped: usize,
    /// Rows (a run gives one per variant).
    pub rows: usize,
    /// Runs that gave no score, each with why.
    pub broken: Vec<String>,
    /// The outputs written.
    pub paths: OutputPaths,
    /// The safe envelope.
    pub envelope: Vec<SafeLatency>,
    /// The generated worlds' rates by kind (none without worlds).
    pub generalization: Vec<Group>,
    /// The sweep's wall time.
    pub wall_time: Duration,
}

/// A scenario as the sweep runs it.
struct Prepared {
    name: String,
    path: PathBuf,
    variants: Vec<String>,
    /// What it is, when it is a generated world.
    world: Option<WorldTag>,
}

/// The bench's `summary.json` of a run, the part the sweep reads.
#[derive(Deserialize)]
struct BenchSummary {
    interrupted: bool,
    wall_time_s: f64,
}

fn file_error(path: &Path) -> impl FnOnce(std::io::Error) -> SweepError + '_ {
    move |source| SweepError::File {
        path: path.to_path_buf(),
        source,
    }
}

/// Writes each scenario, its variants selected, and each generated world into `dir`.
fn prepare(config: &SweepConfig, dir: &Path) -> Result<Vec<Prepared>, SweepError> {
    std::fs::create_dir_all(dir).map_err(file_error(dir))?;
    let mut sources: Vec<(String, String, Option<WorldTag>)> = Vec::new();
    for entry in &config.scenarios {
        let name = entry.path.display().to_string();
        let text = protocol::config_file::read(&entry.path)?;
        let text = select_variants(&text, &entry.variants, &name)?;
        sources.push((name, text, None));
    }
    for entry in &config.worlds {
        let family = Family::load(&entry.family)?;
        let [first, last] = entry.seeds(&family);
        for seed in first..=last {
            let world = generate(&family, seed);
            let tag = WorldTag::of(&family.name, &world);
            let name = format!("{} (seed {seed})", entry.family.display());
            let text = with_variants(world.to_scenario_toml(), &entry.variants, &name)?;
            sources.push((name, text, Some(tag)));
        }
    }
    let mut prepared: Vec<Prepared> = Vec::new();
    for (name, text, world) in sources {
        let scenario = Scenario::parse(&text, &name)?;
        if prepared.iter().any(|p| p.name == scenario.name) {
            let message = format!("a second scenario named `{}` in the sweep", scenario.name);
            return Err(ConfigFileError::invalid(&name, message).into());
        }
        let path = dir.join(format!("{}.toml", scenario.name));
        std::fs::write(&path, &text).map_err(file_error(&path))?;
        prepared.push(Prepared {
            variants: scenario.runs().into_iter().map(|r| r.0).collect(),
            name: scenario.name,
            path,
            world,
        });
    }
    Ok(prepared)
}

/// A world's scenario `text` with the sweep's `variants` in place of none (its leading
/// comment kept).
fn with_variants(text: String, variants: &[Variant], name: &str) -> Result<String, SweepError> {
    if variants.is_empty() {
        return Ok(text);
    }
    let header: String = text
        .lines()
        .take_while(|l| l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect();
    let invalid = |message: String| ConfigFileError::invalid(name, message);
    let mut table: toml::Table = toml::from_str(&text).map_err(|e| invalid(e.to_string()))?;
    let variants = toml::Value::try_from(variants).map_err(|e| invalid(e.to_string()))?;
    table.insert("variants".into(), variants);
    let body = toml::to_string(&table).map_err(|e| invalid(e.to_string()))?;
    Ok(header + &body)
}

fn read_json<T: DeserializeOwned>(path: &Path) -> Option<T> {
    serde_json::from_slice(&std::fs::read(path).ok()?).ok()
}

/// The rows of `run` (in the generated world `world` if it is one) in `dir` if it is
/// done: every variant scored, none interrupted.
fn done_rows(
    dir: &Path,
    run: &Run,
    variants: &[String],
    world: Option<&WorldTag>,
) -> Option<Vec<Row>> {
    variants
        .iter()
        .map(|variant| {
            let scored = run_dir(dir, &run.scenario, variant, run.seed);
            let score: RunScore = read_json(&scored.join("score.json"))?;
            let summary: BenchSummary = read_json(&scored.join("summary.json"))?;
            (!summary.interrupted && score.seed == run.seed && score.variant == *variant)
                .then(|| Row::new(&run.scenario, run, &score, summary.wall_time_s, world))
        })
        .collect()
}

/// A process group, killed when dropped: a run's bench with its vehicle and ground station.
struct ProcessGroup(Option<Pid>);

impl ProcessGroup {
    fn kill(&mut self) {
        if let Some(pid) = self.0.take() {
            // Gone already (ESRCH) is fine.
            let _ = killpg(pid, Signal::SIGKILL);
        }
    }
}

impl Drop for ProcessGroup {
    fn drop(&mut self) {
        self.kill();
    }
}

/// One run to start.
struct Job {
    index: usize,
    slot: usize,
    program: PathBuf,
    args: Vec<String>,
    dir: PathBuf,
    timeout: Duration,
}

/// A run ended: whether its process ran to its end (else why not), and its wall time.
struct Ended {
    index: usize,
    slot: usize,
    outcome: Result<std::process::ExitStatus, String>,
    wall_time: Duration,
}

/// Runs `job` in a fresh directory; the group is killed on a timeout or when dropped.
async fn run_job(job: Job) -> Ended {
    let started = Instant::now();
    let outcome = run_child(&job).await;
    Ended {
        index: job.index,
        slot: job.slot,
        outcome,
        wall_time: started.elapsed(),
    }
}

async fn run_child(job: &Job) -> Result<std::process::ExitStatus, String> {
    if job.dir.exists() {
        std::fs::remove_dir_all(&job.dir).map_err(|e| format!("clearing it: {e}"))?;
    }
    std::fs::create_dir_all(&job.dir).map_err(|e| format!("creating it: {e}"))?;
    let log = std::fs::File::create(job.dir.join("bench.log"))
        .map_err(|e| format!("creating bench.log: {e}"))?;
    let log_too = log
        .try_clone()
        .map_err(|e| format!("opening bench.log: {e}"))?;
    let mut child = tokio::process::Command::new(&job.program)
        .args(&job.args)
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(log_too)
        .process_group(0)
        .kill_on_drop(true)
        .spawn()
        .map_err(|e| format!("starting {}: {e}", job.program.display()))?;
    let mut group = ProcessGroup(
        child
            .id()
            .and_then(|id| i32::try_from(id).ok())
            .map(Pid::from_raw),
    );
    let status = tokio::time::timeout(job.timeout, child.wait()).await;
    // Whatever is left of the group (a vehicle whose bench died) goes too.
    group.kill();
    match status {
        Ok(Ok(status)) => Ok(status),
        Ok(Err(e)) => Err(format!("waiting for the bench: {e}")),
        Err(_) => Err(format!(
            "killed after {} s (run.timeout_s)",
            job.timeout.as_secs_f64()
        )),
    }
}

/// A TCP port on loopback that was free a moment ago, and not one of `taken`.
fn free_port(taken: &[Option<u16>]) -> Result<u16, SweepError> {
    for _ in 0..100 {
        let listener = std::net::TcpListener::bind("127.0.0.1:0")
            .map_err(|e| SweepError::Spawn(format!("finding a free port: {e}")))?;
        let port = listener
            .local_addr()
            .map_err(|e| SweepError::Spawn(format!("finding a free port: {e}")))?
            .port();
        if !taken.contains(&Some(port)) {
            return Ok(port);
        }
    }
    Err(SweepError::Spawn("no free TCP port on loopback".into()))
}

/// The progress bar over `len` runs, hidden unless `shown`.
fn progress_bar(len: usize, shown: bool) -> ProgressBar {
    if !shown {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(len as u64);
    bar.set_style(
        ProgressStyle::with_template(
            "{spinner} sweep [{bar:30}] {pos}/{len} runs, {elapsed} so far, eta {eta} {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.enable_steady_tick(Duration::from_millis(500));
    bar
}

/// Runs every run of `config` not done yet under `options.out`, then writes the outputs of
/// all. `shutdown` (Ctrl-C) kills the runs in progress and returns
/// [`SweepError::Interrupted`]; the finished runs stay.
pub async fn run_sweep(
    config: &SweepConfig,
    options: &SweepOptions,
    shutdown: impl std::future::Future<Output = ()>,
) -> Result<SweepReport, SweepError> {
    let started = Instant::now();
    let prepared = prepare(config, &options.out.join("scenarios"))?;
    let names: Vec<String> = prepared.iter().map(|p| p.name.clone()).collect();
    let runs = grid::runs(&names, &config.link, &config.seeds);
    let runs_dir = options.out.join("runs");
    let scenario_of = |run: &Run| prepared.iter().find(|p| p.name == run.scenario);
    let variants_of = |run: &Run| scenario_of(run).map_or(&[][..], |p| &p.variants[..]);
    let world_of = |run: &Run| scenario_of(run).and_then(|p| p.world.as_ref());
    let mut results: Vec<Option<Vec<Row>>> = runs
        .iter()
        .map(|run| {
            done_rows(
                &runs_dir.join(run.dir()),
                run,
                variants_of(run),
                world_of(run),
            )
        })
        .collect();
    let todo: Vec<usize> = (0..runs.len()).filter(|&i| results[i].is_none()).collect();
    let skipped = runs.len() - todo.len();
    if todo.is_empty() {
        println!("{skipped} done, 0 to run");
    } else {
        let at_once = options.jobs.min(todo.len());
        println!("{skipped} done, {} to run, {at_once} at once", todo.len());
    }
    let program = std::env::current_exe()
        .map_err(|e| SweepError::Spawn(format!("finding this executable: {e}")))?;

    let bar = progress_bar(todo.len(), options.progress);
    let say = |line: String| {
        if bar.is_hidden() {
            println!("{line}");
        } else {
            bar.println(line);
        }
    };
    let mut shutdown = std::pin::pin!(shutdown);
    let mut set: JoinSet<Ended> = JoinSet::new();
    let mut ports: Vec<Option<u16>> = vec![None; options.jobs];
    let mut free: Vec<usize> = (0..options.jobs).rev().collect();
    let mut queue = todo.iter().copied();
    let mut broken = Vec::new();
    let mut finished = 0;
    let pool_started = Instant::now();
    loop {
        while let Some(slot) = free.pop() {
            let Some(index) = queue.next() else {
                free.push(slot);
                break;
            };
            let run = &runs[index];
            let dir = runs_dir.join(run.dir());
            let port = free_port(&ports)?;
            ports[slot] = Some(port);
            let scenario = scenario_of(run).map(|p| p.path.display().to_string());
            let mut args: Vec<String> = vec!["run".into(), scenario.unwrap_or_default()];
            args.extend(["--out".into(), dir.display().to_string()]);
            args.extend(["--seeds".into(), run.seed.to_string()]);
            args.extend(run.link.args());
            args.extend(["--zenoh-listen".into(), format!("tcp/127.0.0.1:{port}")]);
            let bus = usize::from(options.buses[0]) + slot;
            args.extend(["--can".into(), format!("mcast:{bus}")]);
            if !options.record {
                args.push("--no-record".into());
            }
            set.spawn(run_job(Job {
                index,
                slot,
                program: program.clone(),
                args,
                dir,
                timeout: options.timeout,
            }));
        }
        let joined = tokio::select! {
            joined = set.join_next() => joined,
            () = &mut shutdown => {
                set.abort_all();
                while set.join_next().await.is_some() {}
                bar.abandon();
                let done = results.iter().filter(|r| r.is_some()).count();
                return Err(SweepError::Interrupted { done, total: runs.len() });
            }
        };
        let Some(joined) = joined else { break };
        let ended = joined.map_err(|e| SweepError::Spawn(format!("a run's task failed: {e}")))?;
        free.push(ended.slot);
        ports[ended.slot] = None;
        finished += 1;
        bar.inc(1);
        let run = &runs[ended.index];
        let dir = runs_dir.join(run.dir());
        let rows = ended
            .outcome
            .map_err(|why| format!("{}: {why}", dir.display()))
            .and_then(|status| {
                done_rows(&dir, run, variants_of(run), world_of(run)).ok_or_else(|| {
                    format!(
                        "{}: no score ({status}); see {}",
                        dir.display(),
                        dir.join("bench.log").display()
                    )
                })
            });
        let verdict = match &rows {
            Ok(rows) => rows
                .iter()
                .map(|r| {
                    let v = if r.success { "passed" } else { "FAILED" };
                    if r.variant == "default" {
                        v.to_owned()
                    } else {
                        format!("{} {v}", r.variant)
                    }
                })
                .collect::<Vec<_>>()
                .join(", "),
            Err(why) => format!("BROKEN: {why}"),
        };
        let eta = time_left(pool_started.elapsed(), finished, todo.len() - finished)
            .map_or_else(|| "?".into(), duration_text);
        say(format!(
            "[{finished}/{}] {}: {verdict} in {}; {} left",
            todo.len(),
            run.dir().display(),
            duration_text(ended.wall_time),
            eta
        ));
        match rows {
            Ok(rows) => results[ended.index] = Some(rows),
            Err(why) => broken.push(why),
        }
    }
    bar.finish_and_clear();
    let rows: Vec<Row> = results.into_iter().flatten().flatten().collect();
    let (paths, envelope) = write_outputs(&options.out, config, &rows)?;
    Ok(SweepReport {
        runs: runs.len(),
        skipped,
        rows: rows.len(),
        broken,
        paths,
        envelope,
        generalization: groups(&rows),
        wall_time: started.elapsed(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::grid::LinkPoint;

    fn config(run: &str) -> SweepConfig {
        let text = format!(
            "name = \"t\"\nseeds = [1]\n[[scenarios]]\npath = \"a.toml\"\n\
             [link]\nlatency_ms = [0]\n[run]\n{run}\n"
        );
        SweepConfig::parse(&text, "t.toml").unwrap()
    }

    #[test]
    fn each_job_needs_a_bus_of_its_own() {
        let options = |run: &str, jobs, buses| {
            SweepOptions::new(&config(run), "out".into(), jobs, buses, false)
        };
        assert_eq!(options("buses = [40, 41]", Some(2), None).unwrap().jobs, 2);
        let error = options("buses = [40, 41]", Some(3), None).unwrap_err();
        assert!(
            error.to_string().contains("3 jobs need 3 CAN buses"),
            "{error}"
        );
        assert!(options("jobs = 3", None, Some([50, 50])).is_err());
        let default = options("buses = [60, 60]", None, None).unwrap();
        assert_eq!((default.jobs, default.buses), (1, [60, 60]));
        assert_eq!(
            options("timeout_s = 5.0", None, None)
                .unwrap()
                .timeout
                .as_secs(),
            5
        );
    }

    /// The shipped family, from cargo's run-time `CARGO_MANIFEST_DIR`.
    fn corridors_family() -> String {
        format!(
            "{}/../worlds/corridors.toml",
            std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR")
        )
    }

    #[test]
    fn generated_worlds_become_the_sweeps_scenarios() {
        let family = corridors_family();
        let text = format!(
            "name = \"g\"\nseeds = [1]\n[[worlds]]\nfamily = \"{family}\"\nseeds = [1000, 1002]\n\
             [link]\nlatency_ms = [0]\n"
        );
        let config = SweepConfig::parse(&text, "g.toml").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let prepared = prepare(&config, dir.path()).unwrap();
        let names: Vec<&str> = prepared.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            ["corridors-1000", "corridors-1001", "corridors-1002"]
        );
        let family = Family::load(Path::new(&family)).unwrap();
        for p in &prepared {
            let seed = p.name["corridors-".len()..].parse().unwrap();
            let world = generate(&family, seed);
            assert_eq!(p.world.as_ref(), Some(&WorldTag::of("corridors", &world)));
            let written = std::fs::read_to_string(&p.path).unwrap();
            assert_eq!(written, world.to_scenario_toml());
            assert_eq!(p.variants, ["default"]);
        }
        // A scenario file of the same name as a world is refused.
        let world = dir.path().join("corridors-1000.toml");
        let twice = format!("{text}[[scenarios]]\npath = \"{}\"\n", world.display());
        let config = SweepConfig::parse(&twice, "g.toml").unwrap();
        let error = prepare(&config, &dir.path().join("again"))
            .err()
            .unwrap()
            .to_string();
        assert!(
            error.contains("a second scenario named `corridors-1000`"),
            "{error}"
        );
    }

    #[test]
    fn a_worlds_entry_s_variants_run_in_every_world() {
        let family = corridors_family();
        let text = format!(
            "name = \"g\"\nseeds = [1]\n[[worlds]]\nfamily = \"{family}\"\nseeds = [1000, 1001]\n\
             [[worlds.variants]]\nname = \"as drawn\"\n\
             [[worlds.variants]]\nname = \"path\"\n\
             groundstation = {{ vision = {{ path = {{ enabled = true }} }} }}\n\
             [link]\nlatency_ms = [0]\n"
        );
        let config = SweepConfig::parse(&text, "g.toml").unwrap();
        let dir = tempfile::tempdir().unwrap();
        let prepared = prepare(&config, dir.path()).unwrap();
        assert_eq!(prepared.len(), 2);
        for p in &prepared {
            assert_eq!(p.variants, ["as drawn", "path"]);
            let written = std::fs::read_to_string(&p.path).unwrap();
            assert!(
                written.starts_with("# Generated by `bench worlds`"),
                "{written}"
            );
            let scenario = Scenario::parse(&written, "w.toml").unwrap();
            let runs = scenario.runs();
            let path = runs
                .iter()
                .find(|r| r.0 == "path")
                .map(|r| r.2.clone())
                .unwrap();
            assert_eq!(path["vision"]["path"]["enabled"].as_bool(), Some(true));
        }
        // A variant with a field the scenario format has not is refused, named.
        let bad = text.replace("name = \"path\"", "name = \"path\"\nbench = {}");
        let error = SweepConfig::parse(&bad, "g.toml")
            .err()
            .unwrap()
            .to_string();
        assert!(error.contains("bench"), "{error}");
    }

    fn score_json(seed: u64) -> String {
        format!(
            "{{\"variant\": \"default\", \"seed\": {seed}, \"sim_time_s\": 9.0, \"collisions\": 0, \
             \"crashed\": false, \"min_obstacle_distance_m\": null, \"stop_distance_m\": null, \
             \"obstacle_alarm_s\": null, \"states\": [\"hover\"], \"modes\": [\"hover\"], \
             \"speed\": null, \"completed\": true, \"time_to_complete_s\": 9.0, \
             \"failsafes\": 0, \"failures\": []}}"
        )
    }

    #[test]
    fn a_run_is_done_once_scored_and_not_interrupted() {
        let dir = tempfile::tempdir().unwrap();
        let run = Run {
            scenario: "hover".into(),
            link: LinkPoint {
                latency_ms: 100.0,
                jitter_ms: 0.0,
                loss: 0.1,
                burst_loss: 0.0,
            },
            seed: 2,
        };
        let variants = ["default".to_owned()];
        let scored = run_dir(dir.path(), "hover", "default", 2);
        std::fs::create_dir_all(&scored).unwrap();
        assert_eq!(done_rows(dir.path(), &run, &variants, None), None);
        std::fs::write(scored.join("score.json"), score_json(2)).unwrap();
        assert_eq!(done_rows(dir.path(), &run, &variants, None), None);
        let summary = |interrupted: bool| {
            format!("{{\"interrupted\": {interrupted}, \"wall_time_s\": 4.5, \"imu_samples\": 1}}")
        };
        std::fs::write(scored.join("summary.json"), summary(true)).unwrap();
        assert_eq!(done_rows(dir.path(), &run, &variants, None), None);
        std::fs::write(scored.join("summary.json"), summary(false)).unwrap();
        let rows = done_rows(dir.path(), &run, &variants, None).unwrap();
        assert_eq!(rows.len(), 1);
        assert_eq!(
            (rows[0].latency_ms, rows[0].seed, rows[0].wall_time_s),
            (100.0, 2, 4.5)
        );
        // A score of another seed, or half written, is not this run's.
        std::fs::write(scored.join("score.json"), score_json(3)).unwrap();
        assert_eq!(done_rows(dir.path(), &run, &variants, None), None);
        std::fs::write(scored.join("score.json"), &score_json(2)[..40]).unwrap();
        assert_eq!(done_rows(dir.path(), &run, &variants, None), None);
    }
}
