//! Scenario suites (`skybench suite`): discovery of scene files, partitioning across CI
//! machines (`--partition K/N`, like `cargo nextest --partition count:K/N`), parallel closed-loop
//! runs (each with its own pty and ephemeral MAVLink port), evidence per scene, a summary table,
//! JUnit XML and a JSON summary. See `docs/suites.md`.

pub mod merge;
mod output;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use serde::{Deserialize, Deserializer, Serialize};
use skybench::scene::{self, Scene};

pub use merge::{MergeError, load_partial, merge};
pub use output::{
    CHECKSUMS_NAME, INDEX_NAME, JUNIT_NAME, SUMMARY_NAME, SuiteOutputs, finish_outputs, html_index,
    json_summary, junit_xml, parse_checksums, sensor_limited, summary_table, write_checksums,
};
pub(crate) use output::{html, relative};

use crate::runner::record::{self, Judged};
use crate::runner::{self, ClockChoice, ClockMode, EndReason, FswSpec, RunConfig};
use crate::score::{Outcome, Verdict};
use crate::signals;

/// Errors of a suite before any scene runs.
#[derive(Debug, thiserror::Error)]
pub enum SuiteError {
    /// A path given does not exist or cannot be listed.
    #[error("suite: {path}", path = .path.display())]
    Path {
        /// The path.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// `--seeds` is not a list of integers and ranges.
    #[error("suite: --seeds {0:?}: {1} (expected integers and ranges, e.g. 1-5 or 1,4,9)")]
    Seeds(String, String),
    /// The partition is not `K/N` with 1 ≤ K ≤ N.
    #[error("suite: --partition {0:?}: expected K/N (or count:K/N) with 1 ≤ K ≤ N")]
    Partition(String),
    /// The JUnit report could not be serialised.
    #[error("suite: writing JUnit XML: {0}")]
    Junit(String),
    /// An output could not be written (names the file).
    #[error(transparent)]
    Output(Box<crate::output::OutputError>),
    /// The evidence directory could not be created.
    #[error("suite: --out {path}", path = .path.display())]
    OutDir {
        /// The directory.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Every `*.toml` file under the paths (files given directly are taken as they are),
/// sorted and without duplicates. Directories whose name starts with `.` are skipped.
pub fn discover(paths: &[PathBuf]) -> Result<Vec<PathBuf>, SuiteError> {
    let mut found = BTreeSet::new();
    for p in paths {
        let meta = std::fs::metadata(p).map_err(|source| SuiteError::Path {
            path: p.clone(),
            source,
        })?;
        if meta.is_dir() {
            walk(p, &mut found)?;
        } else {
            found.insert(p.clone());
        }
    }
    Ok(found.into_iter().collect())
}

fn walk(dir: &Path, found: &mut BTreeSet<PathBuf>) -> Result<(), SuiteError> {
    let entries = std::fs::read_dir(dir).map_err(|source| SuiteError::Path {
        path: dir.to_path_buf(),
        source,
    })?;
    for e in entries {
        let e = e.map_err(|source| SuiteError::Path {
            path: dir.to_path_buf(),
            source,
        })?;
        let path = e.path();
        let hidden = e.file_name().to_string_lossy().starts_with('.');
        if path.is_dir() {
            if !hidden {
                walk(&path, found)?;
            }
        } else if path.extension().is_some_and(|x| x == "toml") {
            found.insert(path);
        }
    }
    Ok(())
}

/// One share of a suite: partition `index` (1-based) of `count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Partition {
    /// This machine's share, 1 ≤ index ≤ count.
    pub index: usize,
    /// Number of shares.
    pub count: usize,
}

impl FromStr for Partition {
    type Err = SuiteError;
    /// `K/N` or nextest's `count:K/N`.
    fn from_str(s: &str) -> Result<Self, SuiteError> {
        let bad = || SuiteError::Partition(s.to_string());
        let body = s.strip_prefix("count:").unwrap_or(s);
        let (k, n) = body.split_once('/').ok_or_else(bad)?;
        let index: usize = k.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Partition { index, count })
    }
}

impl Partition {
    /// The scenes of this share: scene `i` (0-based, in sorted order) belongs to partition
    /// `i mod count + 1`, so the shares are disjoint, cover the list and differ by at most one.
    pub fn select<T: Clone>(&self, all: &[T]) -> Vec<T> {
        all.iter()
            .enumerate()
            .filter(|(i, _)| i % self.count + 1 == self.index)
            .map(|(_, s)| s.clone())
            .collect()
    }
}

/// The seeds of `--seeds`: a comma-separated list of integers and inclusive ranges
/// `A-B` (`1-5`, `1,4,9`, `1-3,10`), in the order given, without duplicates.
pub fn parse_seeds(s: &str) -> Result<Vec<u64>, SuiteError> {
    let bad = |why: &str| SuiteError::Seeds(s.to_string(), why.to_string());
    let mut seeds = Vec::new();
    for part in s.split(',') {
        let part = part.trim();
        let number = |t: &str| {
            t.trim()
                .parse::<u64>()
                .map_err(|_| bad(&format!("`{t}` is not an integer ≥ 0")))
        };
        let (lo, hi) = match part.split_once('-') {
            Some((a, b)) => (number(a)?, number(b)?),
            None => {
                let n = number(part)?;
                (n, n)
            }
        };
        if lo > hi {
            return Err(bad(&format!("range `{part}` runs backwards")));
        }
        // A typo like `1-1000000` would queue a million runs: refuse rather than start.
        if hi - lo >= MAX_SEEDS as u64 || seeds.len() + (hi - lo) as usize >= MAX_SEEDS {
            return Err(bad(&format!("more than {MAX_SEEDS} seeds")));
        }
        for n in lo..=hi {
            if !seeds.contains(&n) {
                seeds.push(n);
            }
        }
    }
    Ok(seeds)
}

/// Most seeds one `--seeds` may name.
pub const MAX_SEEDS: usize = 1000;

/// How to run the scenes of a suite.
#[derive(Debug, Clone)]
pub struct SuiteConfig {
    /// The FSW command line with placeholders (see `docs/closed-loop.md`).
    pub fsw_command: String,
    /// Clock of every run (`None`: each scene's `[bench] clock`, else auto).
    pub clock: Option<ClockChoice>,
    /// The autopilot the vehicle link poses as.
    pub autopilot: skybench::link::Autopilot,
    /// Pacing factor of paced runs (`None`: each scene's, else 1).
    pub speed: Option<f64>,
    /// TIMESYNC with every state (or where a scene asks for it).
    pub timesync: bool,
    /// auto: wait for a stamped answer to the first state before pacing.
    pub clock_probe: Duration,
    /// Scenes run at the same time (≥ 1).
    pub jobs: usize,
    /// Write `DIR/<scene>.mcap` evidence per scene.
    pub out_dir: Option<PathBuf>,
    /// Lockstep watchdog.
    pub stall_timeout: Duration,
    /// Wait for the FSW's first MAVLink message.
    pub connect_timeout: Duration,
    /// Overrides every scene's duration, seconds.
    pub duration_s: Option<f64>,
    /// Show a progress bar on stderr (only drawn on a terminal).
    pub progress: bool,
    /// Suite name in JUnit and metadata.
    pub name: String,
    /// `[faults]` settings layered over every scene's (`--faults`, `--fault`; see
    /// [`skybench::scene::override_faults`]).
    pub fault_overrides: Vec<String>,
    /// Runs per scene (≥ 1; lockstep): runs after the first must repeat it exactly, or the
    /// scene fails as not reproducible.
    pub repeat: usize,
    /// MAVLink 2 signing key of every run's vehicle link (`--mavlink-signing-key`).
    pub signing_key: Option<skybench::link::SigningKey>,
    /// Seeds to run every scene with, each in place of the scene's own `seed`
    /// (`--seeds`; empty: the scene's seed, one run).
    pub seeds: Vec<u64>,
    /// Every scene discovered before partitioning. Evidence names are chosen over this
    /// list, so a scene's files are named alike on every share and in the whole run
    /// (`suite merge` puts the shares together); empty: over the scenes run.
    pub all_scenes: Vec<PathBuf>,
}

impl Default for SuiteConfig {
    fn default() -> Self {
        Self {
            fsw_command: String::new(),
            clock: None,
            autopilot: skybench::link::Autopilot::default(),
            speed: None,
            timesync: false,
            clock_probe: Duration::from_secs(2),
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            out_dir: None,
            stall_timeout: Duration::from_secs(5),
            connect_timeout: Duration::from_secs(10),
            duration_s: None,
            progress: false,
            name: "skybench".into(),
            fault_overrides: Vec::new(),
            repeat: 1,
            signing_key: None,
            seeds: Vec::new(),
            all_scenes: Vec::new(),
        }
    }
}

/// Result class of one scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SceneStatus {
    /// Ran and every criterion of the verdict holds.
    Passed,
    /// Ran and at least one criterion fails (or the FSW failed).
    Failed,
    /// Not run, with a reason (open-loop manoeuvre scene, interrupted suite).
    Skipped,
    /// Could not run: the scene does not load, or the run or the scoring failed.
    Error,
}

/// The result of one scene, as the JSON summary holds it (read back by `suite merge`).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SceneResult {
    /// Scene file.
    pub path: PathBuf,
    /// Test name: the file stem (`stem-seedN` when run with a seed of `--seeds`).
    pub name: String,
    /// The seed that replaced the scene's own (`--seeds`), if any.
    pub seed: Option<u64>,
    /// Group for JUnit's classname: the parent directory's path.
    pub group: String,
    /// Passed, failed, skipped or error.
    pub status: SceneStatus,
    /// One line: failed criteria, the skip reason or the error.
    pub message: String,
    /// The verdict, when the run was scored.
    pub verdict: Option<Verdict>,
    /// Minimum hull clearance, metres.
    pub min_clearance_m: Option<f64>,
    /// Obstacle of the minimum clearance.
    pub min_clearance_obstacle: Option<String>,
    /// Minimum safety-zone time, seconds.
    pub min_safety_time_s: Option<f64>,
    /// Simulated time flown, seconds.
    pub sim_time_s: Option<f64>,
    /// Wall time of the scene, seconds.
    #[serde(deserialize_with = "null_as_nan")]
    pub wall_time_s: f64,
    /// Why the run ended.
    pub end_reason: Option<String>,
    /// The clock the run used and why (`lockstep (auto: …)`).
    pub clock: Option<String>,
    /// The FSW's last output lines.
    pub fsw_output_tail: Vec<String>,
    /// The evidence file written.
    pub evidence: Option<PathBuf>,
    /// The pictures drawn from the evidence (`skybench report`): `DIR/<name>/`.
    pub report_dir: Option<PathBuf>,
    /// Fault families active in the run (`preset default-mix`, `sensor`, …).
    pub active_faults: Vec<String>,
    /// Faults injected during the run.
    pub faults_injected: usize,
    /// What of this scene's outputs (evidence, pictures) could not be written, naming the
    /// file and the error; such a suite exits 3 and writes no `SHA256SUMS`.
    pub output_error: Option<String>,
    /// The files this scene wrote with the SHA-256 of each as written, for `SHA256SUMS`
    /// and the check before it.
    #[serde(skip)]
    pub outputs: Vec<(PathBuf, String)>,
}

/// An `f64` that may be `null`: serde_json writes a non-finite number as `null`, so what
/// was NaN or infinite reads back as NaN (and is written as `null` again) instead of
/// making the whole summary unreadable.
fn null_as_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The results of a suite. Its fields are those of the JSON summary ([`json_summary`],
/// `DIR/suite.json`), which reads back into it ([`load_partial`]); the counts there are
/// derived from the results.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SuiteReport {
    /// Suite name.
    #[serde(rename = "suite")]
    pub name: String,
    /// The share run, if partitioned (`None` after `suite merge`).
    pub partition: Option<Partition>,
    /// Scenes discovered before partitioning.
    pub discovered: usize,
    /// Git revision of the bench that ran ([`crate::evidence::git_revision`], as in the
    /// evidence metadata); `None` if unknown. Shares of one suite must agree on it.
    #[serde(default)]
    pub git_revision: Option<String>,
    /// Version of the bench that ran (`CARGO_PKG_VERSION`).
    #[serde(default)]
    pub bench_version: String,
    /// The seeds of `--seeds` every scene ran with, in order (empty: each scene's own).
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// The `[faults]` overrides of every scene (`--faults`, `--fault`), as given.
    #[serde(default)]
    pub fault_overrides: Vec<String>,
    /// One result per run of the share, in sorted order (a scene's seeds together).
    #[serde(rename = "scenes")]
    pub results: Vec<SceneResult>,
    /// Wall time of the whole suite, seconds (after `suite merge`: the slowest share's).
    #[serde(deserialize_with = "null_as_nan")]
    pub wall_time_s: f64,
    /// Ctrl-C stopped the suite.
    pub interrupted: bool,
    /// Suite-level outputs that could not be written or were found damaged (index, JUnit,
    /// JSON, `SHA256SUMS`), each naming the file.
    pub output_errors: Vec<String>,
}

impl SuiteReport {
    /// Number of results with this status.
    pub fn count(&self, status: SceneStatus) -> usize {
        self.results.iter().filter(|r| r.status == status).count()
    }

    /// True when some output (evidence, picture, index, JUnit, JSON, checksums) could not
    /// be written or was found damaged.
    pub fn outputs_failed(&self) -> bool {
        !self.output_errors.is_empty() || self.results.iter().any(|r| r.output_error.is_some())
    }

    /// 0 all passed (skips allowed), 1 some failed, 2 some could not run, 3 some output
    /// could not be written (the verdicts are then not backed by complete evidence),
    /// 130 interrupted.
    pub fn exit_code(&self) -> u8 {
        if self.interrupted {
            130
        } else if self.outputs_failed() {
            crate::output::EXIT_OUTPUT
        } else if self.count(SceneStatus::Error) > 0 {
            2
        } else if self.count(SceneStatus::Failed) > 0 {
            1
        } else {
            0
        }
    }
}

/// Evidence file names: the scene's file stem, or `parent-stem` where two scenes share a stem
/// (the parents' directory names joined by `-`, so a name is never a path).
pub fn evidence_names(scenes: &[PathBuf]) -> Vec<String> {
    let stem = |p: &Path| {
        p.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "scene".into())
    };
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for p in scenes {
        *seen.entry(stem(p)).or_default() += 1;
    }
    scenes
        .iter()
        .map(|p| {
            let s = stem(p);
            if seen.get(&s).copied().unwrap_or(0) > 1 {
                // Only the directory names: `/`, `.` and `..` would turn the name into a
                // path (`/-abs-x` joined onto DIR is the root's `/-abs-x`).
                let parents: Vec<String> = p
                    .parent()
                    .into_iter()
                    .flat_map(|d| d.components())
                    .filter_map(|c| match c {
                        std::path::Component::Normal(n) => Some(n.to_string_lossy().into_owned()),
                        _ => None,
                    })
                    .collect();
                format!("{}-{s}", parents.join("-"))
            } else {
                s
            }
        })
        .collect()
}

/// Runs the scenes (already discovered and partitioned) with `cfg`; `on_done` sees each
/// result as it completes (from worker threads).
pub fn run_suite(
    scenes: &[PathBuf],
    cfg: &SuiteConfig,
    partition: Option<Partition>,
    discovered: usize,
    on_done: &(dyn Fn(&SceneResult) + Sync),
) -> Result<SuiteReport, SuiteError> {
    if let Some(dir) = &cfg.out_dir {
        std::fs::create_dir_all(dir).map_err(|source| SuiteError::OutDir {
            path: dir.clone(),
            source,
        })?;
        // An earlier suite's checksums, index and summaries must not vouch for this one's
        // files while it runs, nor after it dies: they are written anew, last.
        for name in [CHECKSUMS_NAME, INDEX_NAME, SUMMARY_NAME, JUNIT_NAME] {
            let old = dir.join(name);
            match std::fs::remove_file(&old) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(SuiteError::OutDir {
                        path: old,
                        source: e,
                    });
                }
                _ => {}
            }
        }
    }
    let started = Instant::now();
    let cases = cases(scenes, &cfg.all_scenes, &cfg.seeds);
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<SceneResult>>> = Mutex::new(vec![None; cases.len()]);
    let bar = progress_bar(cfg.progress, cases.len());
    let jobs = cfg.jobs.clamp(1, cases.len().max(1));
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(case) = cases.get(i) else { break };
                    let evidence = cfg
                        .out_dir
                        .as_ref()
                        .map(|d| d.join(format!("{}.mcap", case.name)));
                    let mut r = if signals::stop_requested() {
                        skipped(&case.path, "suite interrupted before this scene ran".into())
                    } else {
                        bar.set_message(case.name.clone());
                        run_scene_seeded(&case.path, cfg, case.seed, evidence.as_deref())
                    };
                    if let Some(seed) = case.seed {
                        r.seed = Some(seed);
                        r.name = format!("{}-seed{seed}", r.name);
                    }
                    on_done(&r);
                    bar.inc(1);
                    if let Ok(mut v) = slots.lock()
                        && let Some(slot) = v.get_mut(i)
                    {
                        *slot = Some(r);
                    }
                }
            });
        }
    });
    bar.finish_and_clear();
    let results = slots
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .zip(&cases)
        .map(|(r, c)| r.unwrap_or_else(|| error(&c.path, "worker lost this scene's result".into())))
        .collect();
    Ok(SuiteReport {
        name: cfg.name.clone(),
        partition,
        discovered,
        git_revision: crate::evidence::git_revision(),
        bench_version: env!("CARGO_PKG_VERSION").to_string(),
        seeds: cfg.seeds.clone(),
        fault_overrides: cfg.fault_overrides.clone(),
        results,
        wall_time_s: started.elapsed().as_secs_f64(),
        interrupted: signals::stop_requested(),
        output_errors: Vec::new(),
    })
}

/// One run of a suite: a scene file, the seed replacing its own (if any) and the name of
/// its evidence file and pictures.
struct Case {
    path: PathBuf,
    seed: Option<u64>,
    name: String,
}

/// The runs of a suite in order: every scene, once per seed of `--seeds` (scene by scene,
/// seeds in the order given), or once with its own seed. Names are chosen over `all` (the
/// scenes before partitioning) when it holds every scene run, else over `scenes`.
fn cases(scenes: &[PathBuf], all: &[PathBuf], seeds: &[u64]) -> Vec<Case> {
    let by_path: BTreeMap<&PathBuf, String> = all.iter().zip(evidence_names(all)).collect();
    let names: Vec<String> = match scenes
        .iter()
        .map(|s| by_path.get(s).cloned())
        .collect::<Option<Vec<String>>>()
    {
        Some(names) if !all.is_empty() => names,
        _ => evidence_names(scenes),
    };
    let mut out = Vec::with_capacity(scenes.len() * seeds.len().max(1));
    for (path, name) in scenes.iter().zip(names) {
        for &seed in seeds {
            out.push(Case {
                path: path.clone(),
                seed: Some(seed),
                name: format!("{name}-seed{seed}"),
            });
        }
        if seeds.is_empty() {
            out.push(Case {
                path: path.clone(),
                seed: None,
                name,
            });
        }
    }
    out
}

fn progress_bar(show: bool, n: usize) -> indicatif::ProgressBar {
    use std::io::IsTerminal;
    if !show || !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(n as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} runs, {per_sec}, ETA {eta}  {wide_msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.enable_steady_tick(Duration::from_millis(250));
    bar
}

fn base(path: &Path, status: SceneStatus, message: String) -> SceneResult {
    SceneResult {
        path: path.to_path_buf(),
        name: path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
        group: path
            .parent()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
        seed: None,
        status,
        message,
        verdict: None,
        min_clearance_m: None,
        min_clearance_obstacle: None,
        min_safety_time_s: None,
        sim_time_s: None,
        wall_time_s: 0.0,
        end_reason: None,
        clock: None,
        fsw_output_tail: Vec::new(),
        evidence: None,
        report_dir: None,
        active_faults: Vec::new(),
        faults_injected: 0,
        output_error: None,
        outputs: Vec::new(),
    }
}

fn skipped(path: &Path, why: String) -> SceneResult {
    base(path, SceneStatus::Skipped, why)
}

fn error(path: &Path, why: String) -> SceneResult {
    base(path, SceneStatus::Error, why)
}

/// Why a scene is not run closed-loop, if so: a scripted manoeuvre replaces the mission, so
/// there is no mission for an FSW to fly and no avoidance to judge.
pub fn skip_reason(scene: &Scene) -> Option<String> {
    scene.manoeuvre.as_ref().map(|_| {
        "open-loop manoeuvre scene (scripted [manoeuvre], no mission for a flight software): \
         run it with `skybench sim`"
            .to_string()
    })
}

/// Loads, runs, scores and records one scene.
pub fn run_scene(path: &Path, cfg: &SuiteConfig, evidence: Option<&Path>) -> SceneResult {
    run_scene_seeded(path, cfg, None, evidence)
}

/// [`run_scene`] with `seed` in place of the scene's own, when given.
pub fn run_scene_seeded(
    path: &Path,
    cfg: &SuiteConfig,
    seed: Option<u64>,
    evidence: Option<&Path>,
) -> SceneResult {
    let t0 = Instant::now();
    let overridden = |mut s: scene::Scene| -> Result<scene::Scene, scene::SceneError> {
        if !cfg.fault_overrides.is_empty() {
            s.faults = scene::override_faults(&s.faults, &cfg.fault_overrides)?;
        }
        if let Some(seed) = seed {
            s.seed = seed;
        }
        Ok(s)
    };
    let scene = match scene::load_file(path).and_then(overridden) {
        Ok(s) => s,
        Err(e) => {
            let mut r = error(
                path,
                format!("scene does not load: {}", skybench::error_chain(&e)),
            );
            r.wall_time_s = t0.elapsed().as_secs_f64();
            return r;
        }
    };
    if let Some(why) = skip_reason(&scene) {
        return skipped(path, why);
    }
    let run_cfg = RunConfig {
        clock: cfg.clock.or(scene.bench.clock).unwrap_or_default(),
        speed: cfg.speed.or(scene.bench.speed).unwrap_or(1.0),
        timesync: cfg.timesync || scene.bench.timesync.unwrap_or(false),
        clock_probe: cfg.clock_probe,
        autopilot: cfg.autopilot,
        fsw: Some(FswSpec {
            command: cfg.fsw_command.clone(),
            log: None,
        }),
        duration_s: cfg.duration_s,
        stall_timeout: cfg.stall_timeout,
        connect_timeout: cfg.connect_timeout,
        scene_path: Some(path.to_path_buf()),
        raw_log: evidence.is_some(),
        signing_key: match (&cfg.signing_key, &scene.bench.signing_key_file) {
            (Some(k), _) => Some(k.clone()),
            (None, Some(path)) => match skybench::link::SigningKey::from_file(path) {
                Ok(k) => Some(k),
                Err(e) => return error(path, format!("[bench] signing_key_file: {e}")),
            },
            (None, None) => None,
        },
        ..RunConfig::default()
    };
    // The evidence is written as the scene runs: a power cut keeps all but the last chunk.
    let mut extra = record::fault_override_metadata(&cfg.fault_overrides);
    extra.insert("suite".to_string(), cfg.name.clone());
    if let Some(seed) = seed {
        // The metadata's `seed` is the one flown; this says it is not the scene file's.
        extra.insert("seed_override".to_string(), seed.to_string());
    }
    let mut recorder = evidence.map(|ev| {
        record::StreamRecorder::create(ev, path, &scene, run_cfg.clock, None, extra, None)
    });
    let result = match recorder.as_mut() {
        Some(Ok(rec)) => runner::run_observed(&scene, &run_cfg, rec),
        _ => runner::run(&scene, &run_cfg),
    };
    let outcome = match result {
        Ok(o) => o,
        Err(e) => {
            drop(recorder);
            let mut r = error(path, format!("run error: {}", skybench::error_chain(&e)));
            if let Some(ev) = evidence {
                match record::write_error_evidence(
                    ev,
                    path,
                    Some(&scene),
                    run_cfg.clock,
                    &skybench::error_chain(&e),
                ) {
                    Ok(_) => keep_output(&mut r, ev, true),
                    Err(w) => evidence_not_written(&mut r, ev, &w),
                }
            }
            r.wall_time_s = t0.elapsed().as_secs_f64();
            return r;
        }
    };
    let judged = record::judge(&scene, &outcome);
    let mut r = match &judged {
        Ok(j) => from_verdict(path, j),
        Err(e) => error(
            path,
            format!("scoring failed: {}", skybench::error_chain(e)),
        ),
    };
    if let Some(why) = repeat_check(&scene, &run_cfg, &outcome, cfg.repeat) {
        r.status = SceneStatus::Failed;
        r.message = if r.message == "all criteria hold" {
            why
        } else {
            format!("{why}; {}", r.message)
        };
    }
    if outcome.reason == EndReason::Interrupted {
        r.status = SceneStatus::Skipped;
        r.message = format!("interrupted at {:.1} s", outcome.sim_time_s);
    }
    r.sim_time_s = Some(outcome.sim_time_s);
    r.clock = outcome.clock_decision.as_ref().map(|d| d.describe());
    r.end_reason = Some(outcome.reason.describe().to_string());
    r.fsw_output_tail = outcome.fsw_output_tail.clone();
    r.active_faults = outcome.active_faults.clone();
    r.faults_injected = outcome.faults.len();
    if let (Some(ev), Some(rec)) = (evidence, recorder) {
        match rec.and_then(|rec| rec.finish(&outcome, &judged)) {
            Ok(_) => {
                keep_output(&mut r, ev, true);
                if r.output_error.is_none() {
                    draw_pictures(&mut r, ev);
                }
            }
            Err(e) => evidence_not_written(&mut r, ev, &e),
        }
    }
    r.wall_time_s = t0.elapsed().as_secs_f64();
    r
}

/// Runs the scene `repeat − 1` more times and names the first that differs from `first`
/// (poses, shots, injected faults) and when, or `None` when all repeat it exactly.
fn repeat_check(
    scene: &scene::Scene,
    run_cfg: &RunConfig,
    first: &runner::RunOutcome,
    repeat: usize,
) -> Option<String> {
    if repeat > 1 && first.clock != ClockMode::Lockstep {
        let why = first
            .clock_decision
            .as_ref()
            .map_or_else(|| "no clock decided".to_string(), |d| d.describe());
        return Some(format!(
            "not reproducible: run 1 flew on paced time ({why}); only lockstep runs repeat exactly"
        ));
    }
    for k in 2..=repeat {
        let again = match runner::run(scene, run_cfg) {
            Ok(o) => o,
            Err(e) => {
                return Some(format!(
                    "not reproducible: run {k} could not run: {}",
                    skybench::error_chain(&e)
                ));
            }
        };
        if let Some(t_s) = first_divergence(first, &again) {
            return Some(format!(
                "not reproducible: run {k} diverges from run 1 at t = {t_s:.3} s"
            ));
        }
    }
    None
}

/// Sim time of the first pose, shot or fault in which two runs differ, seconds.
fn first_divergence(a: &runner::RunOutcome, b: &runner::RunOutcome) -> Option<f64> {
    let pose = a
        .poses
        .iter()
        .zip(&b.poses)
        .find(|(x, y)| x != y)
        .map(|(x, _)| x.0 as f64 * 1e-6);
    let shot = a
        .shots
        .iter()
        .zip(&b.shots)
        .find(|(x, y)| x != y)
        .map(|(x, _)| x.t_s);
    let fault = a
        .faults
        .iter()
        .zip(&b.faults)
        .find(|(x, y)| x != y)
        .map(|(x, _)| x.t_us as f64 * 1e-6);
    let first = [pose, shot, fault].into_iter().flatten().reduce(f64::min);
    // Runs of different length differ where the shorter one ends.
    let ends = |o: &runner::RunOutcome| o.sim_time_s;
    first.or_else(|| {
        (a.poses.len() != b.poses.len()
            || a.shots.len() != b.shots.len()
            || a.faults.len() != b.faults.len())
        .then(|| ends(a).min(ends(b)))
    })
}

/// The scene's evidence could not be written: the scene is an error whatever its verdict
/// (the verdict has no evidence behind it), and the suite exits 3.
fn evidence_not_written(r: &mut SceneResult, ev: &Path, e: &crate::evidence::EvidenceError) {
    let partial = crate::output::partial_path(ev);
    let kept = if partial.is_file() {
        format!(" (what was written is in {})", partial.display())
    } else {
        String::new()
    };
    // The error names the file first (every evidence error does): `PATH: what failed`.
    let why = format!("evidence NOT written: {}{kept}", skybench::error_chain(e));
    r.status = SceneStatus::Error;
    r.message = format!("{}; {why}", r.message);
    r.output_error.get_or_insert(why);
}

/// Records a file this scene wrote (hashing it as it is now, for `SHA256SUMS` and the
/// check before it); `evidence` marks the scene's evidence file.
fn keep_output(r: &mut SceneResult, path: &Path, evidence: bool) {
    match std::fs::read(path) {
        Ok(bytes) => {
            r.outputs
                .push((path.to_path_buf(), crate::evidence::sha256_hex(&bytes)));
            if evidence {
                r.evidence = Some(path.to_path_buf());
            }
        }
        Err(e) => {
            let why = format!("{}: cannot read back what was written: {e}", path.display());
            r.message = format!("{}; {why}", r.message);
            r.output_error.get_or_insert(why);
        }
    }
}

/// Draws the report pictures of a scene's evidence beside it (`DIR/<name>/`, as
/// `skybench report` would), so a CI artifact shows flight path, clearance profile and
/// faults beside the numbers. A picture that cannot be drawn is noted in the message; it
/// never changes the verdict, but it is an incomplete output: the suite exits 3 and
/// writes no `SHA256SUMS` (on a full disk the pictures are the first to fail).
fn draw_pictures(r: &mut SceneResult, evidence: &Path) {
    let dir = evidence.with_extension("");
    let drawn =
        crate::report::load_run(evidence).and_then(|run| crate::report::draw_report(&run, &dir));
    match drawn {
        Ok(files) => {
            for f in &files.files {
                keep_output(r, f, false);
            }
            r.report_dir = Some(dir);
        }
        Err(e) => {
            let why = format!("pictures NOT written: {}", skybench::error_chain(&e));
            r.message.push_str(&format!("; {why}"));
            r.output_error.get_or_insert(why);
        }
    }
}

fn from_verdict(path: &Path, j: &Judged) -> SceneResult {
    let v = &j.verdict;
    let status = if v.passed {
        SceneStatus::Passed
    } else {
        SceneStatus::Failed
    };
    let failed: Vec<String> = v.failed().map(|c| c.to_string()).collect();
    let message = match v.outcome {
        Outcome::Passed => "all criteria hold".to_string(),
        Outcome::Failed => failed.join("; "),
        Outcome::CouldNotRun => format!("flight software failed: {}", failed.join("; ")),
    };
    let mut r = base(path, status, message);
    let s = &j.scored.score;
    r.min_clearance_m = s.min_clearance.as_ref().map(|c| c.clearance_m);
    r.min_clearance_obstacle = s.min_clearance.as_ref().map(|c| c.obstacle.clone());
    r.min_safety_time_s = s.min_safety_time.as_ref().map(|t| t.safety_time_s);
    r.verdict = Some(v.clone());
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_parse_lists_and_ranges_and_reject_the_rest() {
        assert_eq!(parse_seeds("1-3,10").ok(), Some(vec![1, 2, 3, 10]));
        assert_eq!(parse_seeds(" 4 , 4,2").ok(), Some(vec![4, 2]));
        assert_eq!(parse_seeds("7").ok(), Some(vec![7]));
        for bad in ["", "3-1", "-1", "a", "1,,2", "0-1000", "1.5"] {
            assert!(parse_seeds(bad).is_err(), "{bad:?}");
        }
        assert_eq!(parse_seeds("0-999").map(|v| v.len()).ok(), Some(1000));
    }

    #[test]
    fn cases_run_each_scene_once_per_seed_in_order() {
        let scenes = [PathBuf::from("a/x.toml"), PathBuf::from("b/y.toml")];
        let names = |seeds: &[u64]| -> Vec<(String, Option<u64>)> {
            cases(&scenes, &[], seeds)
                .into_iter()
                .map(|c| (c.name, c.seed))
                .collect()
        };
        assert_eq!(
            names(&[]),
            [("x".to_string(), None), ("y".to_string(), None)]
        );
        assert_eq!(
            names(&[2, 1]),
            [
                ("x-seed2".to_string(), Some(2)),
                ("x-seed1".to_string(), Some(1)),
                ("y-seed2".to_string(), Some(2)),
                ("y-seed1".to_string(), Some(1)),
            ]
        );
    }

    #[test]
    fn partitions_parse_and_reject() {
        assert_eq!(
            "2/3".parse::<Partition>().ok(),
            Some(Partition { index: 2, count: 3 })
        );
        assert_eq!(
            "count:1/1".parse::<Partition>().ok(),
            Some(Partition { index: 1, count: 1 })
        );
        for bad in ["0/3", "4/3", "1/0", "x/2", "3", "hash:1/2"] {
            assert!(bad.parse::<Partition>().is_err(), "{bad}");
        }
    }

    #[test]
    fn partitions_are_disjoint_and_cover() {
        let all: Vec<usize> = (0..11).collect();
        let mut seen = Vec::new();
        for k in 1..=4 {
            let part = Partition { index: k, count: 4 }.select(&all);
            assert!(part.len() >= 2 && part.len() <= 3, "{part:?}");
            seen.extend(part);
        }
        seen.sort_unstable();
        assert_eq!(seen, all);
    }

    #[test]
    fn evidence_names_disambiguate_equal_stems() {
        let names = evidence_names(&[
            PathBuf::from("scenes/a/x.toml"),
            PathBuf::from("scenes/b/x.toml"),
            PathBuf::from("scenes/b/y.toml"),
        ]);
        assert_eq!(names, vec!["scenes-a-x", "scenes-b-x", "y"]);
        // Absolute and dotted parents give names, never paths.
        let names = evidence_names(&[PathBuf::from("/abs/a/x.toml"), PathBuf::from("../b/x.toml")]);
        assert_eq!(names, vec!["abs-a-x", "b-x"]);
    }

    /// A share names its scenes as the whole run does: two `x.toml` in different shares
    /// are still `a-x` and `b-x`.
    #[test]
    fn evidence_names_of_a_share_are_those_of_the_whole_run() {
        let all = [
            PathBuf::from("a/x.toml"),
            PathBuf::from("b/x.toml"),
            PathBuf::from("c/y.toml"),
        ];
        let share = Partition { index: 2, count: 2 }.select(&all);
        let names: Vec<String> = cases(&share, &all, &[])
            .into_iter()
            .map(|c| c.name)
            .collect();
        assert_eq!(names, ["b-x"]);
        let names: Vec<String> = cases(&share, &[], &[])
            .into_iter()
            .map(|c| c.name)
            .collect();
        assert_eq!(names, ["x"], "without the whole list, over the share");
    }

    /// A file changed after the suite wrote it (another writer in the directory): no
    /// `SHA256SUMS`, exit 3, the file named.
    #[test]
    fn checksums_are_refused_when_an_output_changed_after_it_was_written() {
        let dir = std::env::temp_dir().join(format!("skybench-suite-sums-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        let file = dir.join("a.svg");
        std::fs::write(&file, "<svg/>").expect("write");
        let mut r = base(Path::new("a.toml"), SceneStatus::Passed, String::new());
        r.outputs
            .push((file.clone(), crate::evidence::sha256_hex(b"<svg/>")));
        let mut rep = SuiteReport {
            name: "t".into(),
            partition: None,
            discovered: 1,
            git_revision: None,
            bench_version: String::new(),
            seeds: Vec::new(),
            fault_overrides: Vec::new(),
            results: vec![r],
            wall_time_s: 0.0,
            interrupted: false,
            output_errors: Vec::new(),
        };
        let clean = finish_outputs(&mut rep.clone(), Some(&dir), None, None);
        assert!(clean.checksums.is_some());
        let sums = std::fs::read_to_string(dir.join(CHECKSUMS_NAME)).expect("sums");
        assert!(
            sums.contains("  a.svg\n") && sums.contains("  index.html\n"),
            "{sums}"
        );

        std::fs::write(&file, "<svg>other</svg>").expect("tamper");
        let _ = std::fs::remove_file(dir.join(CHECKSUMS_NAME));
        let done = finish_outputs(&mut rep, Some(&dir), None, None);
        assert!(done.checksums.is_none());
        assert!(!dir.join(CHECKSUMS_NAME).exists());
        assert_eq!(rep.exit_code(), 3);
        assert!(
            rep.output_errors
                .iter()
                .any(|e| e.contains("a.svg") && e.contains("changed after it was written")),
            "{:?}",
            rep.output_errors
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// The JSON summary reads back into the report it was made from; numbers JSON cannot
    /// hold (written as `null`) come back as none, or NaN for a wall time.
    #[test]
    fn the_json_summary_reads_back_into_the_report() {
        let mut r = base(Path::new("d/a.toml"), SceneStatus::Failed, "x".into());
        r.seed = Some(3);
        r.min_clearance_m = Some(f64::INFINITY);
        r.sim_time_s = Some(12.5);
        r.wall_time_s = f64::NAN;
        r.evidence = Some(PathBuf::from("out/a-seed3.mcap"));
        let rep = SuiteReport {
            name: "t".into(),
            partition: Some(Partition { index: 2, count: 3 }),
            discovered: 7,
            git_revision: Some("abc".into()),
            bench_version: "0.1.0".into(),
            seeds: vec![3],
            fault_overrides: vec!["preset=default-mix".into()],
            results: vec![r],
            wall_time_s: 4.0,
            interrupted: false,
            output_errors: Vec::new(),
        };
        let text = serde_json::to_string(&json_summary(&rep)).expect("json");
        let back: SuiteReport = serde_json::from_str(&text).expect("reads back");
        assert_eq!(back.name, "t");
        assert_eq!(back.partition, rep.partition);
        assert_eq!(back.discovered, 7);
        assert_eq!(back.git_revision.as_deref(), Some("abc"));
        assert_eq!(back.seeds, [3]);
        assert_eq!(back.fault_overrides, rep.fault_overrides);
        let b = &back.results[0];
        assert_eq!(
            (b.status, b.seed, b.sim_time_s),
            (SceneStatus::Failed, Some(3), Some(12.5))
        );
        assert_eq!(b.min_clearance_m, None, "∞ is written as null");
        assert!(b.wall_time_s.is_nan());
        assert_eq!(b.evidence, rep.results[0].evidence);
        // … and is written as it was read.
        assert_eq!(
            serde_json::to_string(&json_summary(&back)).expect("json"),
            text
        );
    }

    #[test]
    fn exit_codes_rank_error_over_failure() {
        let mut rep = SuiteReport {
            name: "t".into(),
            partition: None,
            discovered: 2,
            git_revision: None,
            bench_version: String::new(),
            seeds: Vec::new(),
            fault_overrides: Vec::new(),
            results: vec![
                base(Path::new("a.toml"), SceneStatus::Passed, String::new()),
                base(Path::new("b.toml"), SceneStatus::Skipped, String::new()),
            ],
            wall_time_s: 0.0,
            interrupted: false,
            output_errors: Vec::new(),
        };
        assert_eq!(rep.exit_code(), 0);
        rep.results.push(base(
            Path::new("c.toml"),
            SceneStatus::Failed,
            String::new(),
        ));
        assert_eq!(rep.exit_code(), 1);
        rep.results
            .push(base(Path::new("d.toml"), SceneStatus::Error, String::new()));
        assert_eq!(rep.exit_code(), 2);
        rep.output_errors.push("x: disk full".into());
        assert_eq!(rep.exit_code(), 3);
        rep.interrupted = true;
        assert_eq!(rep.exit_code(), 130);
    }
}
