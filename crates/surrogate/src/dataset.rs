//! Training sets: the spec, the crash-safe parallel runner, loading and merging shards.
//!
//! File contract (`DIR/` is the `--out` directory):
//! * `DIR/spec.toml`: the [`DatasetSpec`] the run used (written once, atomically; a later
//!   run or `--resume` into the same directory must use the same spec).
//! * `DIR/samples.jsonl`: one [`SampleRecord`] per line, appended as each sample finishes:
//!   `{"id":7,"parameters":{"g_zs":1.3,...},"status":"ok","wall_s":0.8,
//!   "outputs":{"histories":{"flat":{"time_s":[..],"force_nN":[..]}},"contours":{..}}}`
//!   or `{"id":8,...,"status":"failed","reason":"Newton did not converge at t = 3 s"}`.
//!   Lines are in completion order, not id order. A killed run leaves at most a truncated
//!   last line, which loading ignores and `--resume` cuts off before appending.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{self, File, OpenOptions};
use std::io::{IsTerminal, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::sampling::Sampler;
use crate::space::{ParameterPoint, ParameterSpace};

/// Name of the samples file inside a dataset directory.
pub const SAMPLES_FILE: &str = "samples.jsonl";
/// Name of the spec copy inside a dataset directory.
pub const SPEC_FILE: &str = "spec.toml";

/// A force history: sample times (s) and indenter forces (nN), equal lengths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct ForceHistory {
    /// Times, s, increasing. Shape (n_time,).
    pub time_s: Vec<f64>,
    /// Forces, nN (positive when the indenter pushes). Shape (n_time,).
    #[serde(rename = "force_nN")]
    pub force_nn: Vec<f64>,
}

impl ForceHistory {
    /// Check equal lengths, at least two samples, finite values, strictly increasing times.
    pub fn validate(&self, name: &str) -> Result<()> {
        let bad = |message: String| Error::InvalidInput {
            name: name.to_string(),
            message,
        };
        if self.time_s.len() != self.force_nn.len() {
            return Err(bad(format!(
                "{} times but {} forces: give one force per time",
                self.time_s.len(),
                self.force_nn.len()
            )));
        }
        if self.time_s.len() < 2 {
            return Err(bad("a history needs at least two samples".into()));
        }
        if let Some(i) = self
            .time_s
            .iter()
            .zip(&self.force_nn)
            .position(|(t, f)| !t.is_finite() || !f.is_finite())
        {
            return Err(bad(format!("non-finite time or force at sample {i}")));
        }
        if let Some(i) = self.time_s.windows(2).position(|w| w[1] <= w[0]) {
            return Err(bad(format!(
                "times must increase strictly (sample {} at {} s after {} s)",
                i + 1,
                self.time_s[i + 1],
                self.time_s[i]
            )));
        }
        Ok(())
    }
}

/// What one simulation returns and what the network reads: named force histories (by scene
/// template, e.g. `"flat"`, `"sharp"`) and optional named contour vectors (opaque flat
/// vectors of fixed length per name, e.g. r, z pairs of `"flat/outer@10"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct SampleOutputs {
    /// template name -> force history.
    #[serde(default)]
    pub histories: BTreeMap<String, ForceHistory>,
    /// contour name -> flat vector (um), fixed length per name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub contours: BTreeMap<String, Vec<f64>>,
}

impl SampleOutputs {
    /// Check every history and that contours are finite.
    pub fn validate(&self) -> Result<()> {
        for (name, h) in &self.histories {
            h.validate(name)?;
        }
        for (name, c) in &self.contours {
            if let Some(i) = c.iter().position(|v| !v.is_finite()) {
                return Err(Error::InvalidInput {
                    name: name.clone(),
                    message: format!("non-finite contour value at index {i}"),
                });
            }
        }
        Ok(())
    }
}

/// Outcome of one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SampleStatus {
    /// The forward model returned valid outputs.
    Ok,
    /// The forward model failed (or returned invalid outputs); see `reason`.
    Failed,
}

/// One line of `samples.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SampleRecord {
    /// Design index of the sample.
    pub id: u64,
    /// name -> value, physical units.
    pub parameters: BTreeMap<String, f64>,
    /// "ok" or "failed".
    pub status: SampleStatus,
    /// Why the sample failed (failed only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<String>,
    /// Wall time of the forward model, s.
    #[serde(default)]
    pub wall_s: f64,
    /// The outputs (ok only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outputs: Option<SampleOutputs>,
}

/// Outputs a dataset asks the simulator for (the forward model reads them from the spec).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputRequest {
    /// Record the force history of each template (default true).
    #[serde(default = "yes")]
    pub force: bool,
    /// Times (s) at which deformed contours are recorded (default none).
    #[serde(default)]
    pub contours_at_s: Vec<f64>,
    /// Contour names ("outer", "interface"); default `["outer"]` when times are given.
    #[serde(default)]
    pub contour_names: Vec<String>,
    /// How each contour becomes a fixed-length vector (default `radial`).
    #[serde(default)]
    pub contour_sampling: ContourSampling,
}

/// The fixed-length parametrisation of a recorded contour (`[outputs] contour_sampling`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContourSampling {
    /// The distance from the cell's centre along rays from the top pole: for a cell that
    /// stays star-shaped about its initial centre (indentation shallower than the radius).
    #[default]
    Radial,
    /// Points equally spaced in arc length from the top pole, (r, z) each: for any shape
    /// (a sphere pressed to the depth of its radius, whose top passes its initial centre).
    ArcLength,
}

fn yes() -> bool {
    true
}

impl Default for OutputRequest {
    fn default() -> Self {
        OutputRequest {
            force: true,
            contours_at_s: Vec::new(),
            contour_names: Vec::new(),
            contour_sampling: ContourSampling::Radial,
        }
    }
}

fn default_templates() -> Vec<String> {
    vec!["flat".to_string()]
}

/// The most points a dataset spec may ask for: a million simulations is weeks of machine
/// time, and the design is built in memory.
pub const MAX_COUNT: usize = 1_000_000;

/// A dataset spec (TOML). Example:
/// ```toml
/// templates = ["flat", "sharp"]   # scene templates, each sample runs all (default ["flat"])
/// count = 1500
/// seed = 42
/// sampler = "latin_hypercube"     # or "lhs", "halton", "random"
/// [outputs]
/// force = true
/// contours_at_s = [10.0]
/// # [[space.parameters]] ... (default: the default oocyte space, docs/architecture.md)
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSpec {
    /// Scene template names, opaque here (the simulator resolves them).
    #[serde(default = "default_templates")]
    pub templates: Vec<String>,
    /// Number of design points.
    pub count: usize,
    /// Seed of the design.
    #[serde(default)]
    pub seed: u64,
    /// Design (default Latin hypercube).
    #[serde(default)]
    pub sampler: Sampler,
    /// Requested outputs.
    #[serde(default)]
    pub outputs: OutputRequest,
    /// Parameter space (default [`ParameterSpace::oocyte_default`]).
    #[serde(default = "ParameterSpace::oocyte_default")]
    pub space: ParameterSpace,
}

impl DatasetSpec {
    /// A spec of `count` points of the default oocyte space, flat template, Latin hypercube.
    pub fn oocyte_flat(count: usize, seed: u64) -> Self {
        DatasetSpec {
            templates: default_templates(),
            count,
            seed,
            sampler: Sampler::LatinHypercube,
            outputs: OutputRequest::default(),
            space: ParameterSpace::oocyte_default(),
        }
    }

    /// Parse and check a TOML spec.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        let spec: DatasetSpec =
            toml::from_str(text).map_err(|e| crate::error::toml_error("dataset spec", text, &e))?;
        spec.validate()?;
        Ok(spec)
    }

    /// Read and check a TOML spec file.
    pub fn from_toml_file(path: &Path) -> Result<Self> {
        let text = fs::read_to_string(path).map_err(|e| Error::io("read", path, e))?;
        let spec: DatasetSpec = toml::from_str(&text)
            .map_err(|e| crate::error::toml_error(format!("`{}`", path.display()), &text, &e))?;
        spec.validate()?;
        Ok(spec)
    }

    /// The TOML form.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Check 0 < count <= [`MAX_COUNT`], at least one unique template, finite non-negative
    /// contour times.
    pub fn validate(&self) -> Result<()> {
        let bad = |message: String| Error::InvalidConfig {
            what: "dataset spec",
            message,
        };
        if self.count == 0 {
            return Err(bad("count must be at least 1".into()));
        }
        if self.count > MAX_COUNT {
            return Err(bad(format!(
                "count = {} is more than {MAX_COUNT} points (the design is built in memory): split the study into several specs",
                self.count
            )));
        }
        if self.templates.is_empty() {
            return Err(bad(
                "templates is empty: name at least one, e.g. [\"flat\"]".into(),
            ));
        }
        let set: BTreeSet<&String> = self.templates.iter().collect();
        if set.len() != self.templates.len() {
            return Err(bad(format!(
                "templates repeat a name: {:?}",
                self.templates
            )));
        }
        if let Some(t) = self
            .outputs
            .contours_at_s
            .iter()
            .find(|t| !t.is_finite() || **t < 0.0)
        {
            return Err(bad(format!("contours_at_s has {t}: times must be >= 0 s")));
        }
        Ok(())
    }

    /// The full design: `count` points, ids 0..count (the same for every shard and for
    /// `--samples N`, which runs ids 0..N). Note: the first N points of a Latin hypercube
    /// of `count` points are a random subset, not an N-point hypercube; the Halton design
    /// is prefix-stable (its first N points are themselves well spread).
    pub fn design(&self) -> Result<Vec<ParameterPoint>> {
        self.space.sample(self.sampler, self.count, self.seed)
    }
}

/// `--shard i/n`: this process runs the ids with `id % n == i`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, 0-based, < count.
    pub index: usize,
    /// Number of shards, >= 1.
    pub count: usize,
}

impl Shard {
    /// Whether sample `id` belongs to this shard.
    pub fn contains(&self, id: u64) -> bool {
        id % self.count as u64 == self.index as u64
    }
}

impl FromStr for Shard {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        let bad = || Error::InvalidShard {
            given: s.to_string(),
        };
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Progress {
    /// A bar when stderr is a terminal, log lines otherwise.
    #[default]
    Auto,
    /// Always the bar.
    Bar,
    /// Plain log lines on stderr (about every 10 s and at the end).
    Log,
    /// Nothing.
    Quiet,
}

/// Options of [`run_dataset`] (the CLI flags).
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// `--shard i/n`.
    pub shard: Option<Shard>,
    /// `--resume`: skip ids already in `samples.jsonl` (ok or failed).
    pub resume: bool,
    /// `--samples N`: only ids 0..N of the spec's design.
    pub samples: Option<usize>,
    /// Worker threads (default: all cores). One simulation per thread.
    pub threads: Option<usize>,
    /// Progress display.
    pub progress: Progress,
    /// fsync after each line (slower; survives power loss, not only a kill).
    pub fsync: bool,
    /// When set (by another thread), samples not yet started are skipped: the run ends
    /// after the ones in flight, each written as usual (`resume` continues it).
    pub cancel: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// Points in the design (spec count, or `--samples`).
    pub design: usize,
    /// Of those, in this shard.
    pub in_shard: usize,
    /// Skipped because already finished (`--resume`).
    pub skipped: usize,
    /// Simulated now.
    pub ran: usize,
    /// Of those, ok.
    pub ok: usize,
    /// Of those, failed (recorded with their reason).
    pub failed: usize,
    /// Wall time, s.
    pub wall_s: f64,
    /// Throughput, simulations per minute.
    pub per_minute: f64,
    /// The first sample that failed in this run (id, reason), if any.
    pub first_failure: Option<(u64, String)>,
}

/// Write `bytes` to `path` atomically: a temporary name in the same directory, then rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let file_name = path
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = path.with_file_name(format!(".{file_name}.tmp{}", std::process::id()));
    {
        let mut f = File::create(&tmp).map_err(|e| Error::io("create", &tmp, e))?;
        f.write_all(bytes)
            .map_err(|e| Error::io("write", &tmp, e))?;
        f.sync_all().map_err(|e| Error::io("sync", &tmp, e))?;
    }
    fs::rename(&tmp, path).map_err(|e| Error::io("rename into", path, e))
}

/// Samples read from a `samples.jsonl`.
#[derive(Debug, Clone, Default)]
pub struct LoadedSamples {
    /// Records in file order.
    pub records: Vec<SampleRecord>,
    /// Whether a truncated last line was ignored.
    pub truncated_tail: bool,
}

/// Read a `samples.jsonl` (a missing file is an error). A last line without its newline that
/// does not parse is ignored (a killed writer); any other bad line is an error.
pub fn load_samples(path: &Path) -> Result<LoadedSamples> {
    let text = fs::read_to_string(path).map_err(|e| Error::io("read", path, e))?;
    let mut out = LoadedSamples::default();
    let ends_clean = text.is_empty() || text.ends_with('\n');
    let lines: Vec<&str> = text.split('\n').collect();
    let last = lines.len().saturating_sub(1);
    for (i, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        match serde_json::from_str::<SampleRecord>(line) {
            Ok(r) => out.records.push(r),
            Err(e) => {
                if i == last && !ends_clean {
                    out.truncated_tail = true;
                } else {
                    return Err(Error::MalformedLine {
                        path: path.to_path_buf(),
                        line: i + 1,
                        message: e.to_string(),
                    });
                }
            }
        }
    }
    Ok(out)
}

/// Make the file end at a line boundary before appending: a last line without its newline
/// is completed when it is a whole record (as [`load_samples`] counts it) and cut away when
/// it is not (a killed writer's partial line).
fn repair_tail(path: &Path) -> Result<()> {
    let mut f = OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)
        .map_err(|e| Error::io("open", path, e))?;
    let mut buf = Vec::new();
    f.read_to_end(&mut buf)
        .map_err(|e| Error::io("read", path, e))?;
    if buf.is_empty() || buf.ends_with(b"\n") {
        return Ok(());
    }
    let keep = buf.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
    if serde_json::from_slice::<SampleRecord>(&buf[keep..]).is_ok() {
        f.seek(SeekFrom::End(0))
            .map_err(|e| Error::io("seek", path, e))?;
        return f
            .write_all(b"\n")
            .map_err(|e| Error::io("append to", path, e));
    }
    f.set_len(keep as u64)
        .map_err(|e| Error::io("truncate", path, e))?;
    f.seek(SeekFrom::End(0))
        .map_err(|e| Error::io("seek", path, e))?;
    Ok(())
}

fn check_or_write_spec(spec: &DatasetSpec, dir: &Path) -> Result<()> {
    let path = dir.join(SPEC_FILE);
    if path.exists() {
        let old = DatasetSpec::from_toml_file(&path)?;
        if &old != spec {
            return Err(Error::ExistingRun {
                path,
                message: "holds a different dataset spec: resume with the same spec, or use a new --out directory".into(),
            });
        }
        Ok(())
    } else {
        write_atomic(&path, spec.to_toml_string().as_bytes())
    }
}

struct Sink {
    file: File,
    done: usize,
    ok: usize,
    failed: usize,
    first_failure: Option<(u64, String)>,
    last_log: Instant,
}

fn run_one<F>(forward: &F, point: &ParameterPoint) -> SampleRecord
where
    F: Fn(&ParameterPoint) -> std::result::Result<SampleOutputs, String> + Sync,
{
    let start = Instant::now();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| forward(point)));
    let wall_s = start.elapsed().as_secs_f64();
    let outcome = match result {
        Ok(Ok(outputs)) => match outputs.validate() {
            Ok(()) => Ok(outputs),
            Err(e) => Err(format!("invalid outputs: {e}")),
        },
        Ok(Err(reason)) => Err(reason),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown panic".into());
            Err(format!("forward model panicked: {msg}"))
        }
    };
    match outcome {
        Ok(outputs) => SampleRecord {
            id: point.id,
            parameters: point.values.clone(),
            status: SampleStatus::Ok,
            reason: None,
            wall_s,
            outputs: Some(outputs),
        },
        Err(reason) => SampleRecord {
            id: point.id,
            parameters: point.values.clone(),
            status: SampleStatus::Failed,
            reason: Some(reason),
            wall_s,
            outputs: None,
        },
    }
}

fn fmt_duration(secs: f64) -> String {
    let s = secs.max(0.0).round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else if s >= 60 {
        format!("{}m{:02}s", s / 60, s % 60)
    } else {
        format!("{s}s")
    }
}

/// Run (or resume) a dataset: simulate each selected design point with `forward` in
/// parallel (one call per rayon worker at a time; `forward` should be single-threaded) and
/// append one [`SampleRecord`] line per finished sample to `out_dir/samples.jsonl`.
///
/// Selection: ids `0..options.samples.unwrap_or(spec.count)`, in `options.shard`, minus the
/// ids already in the file when `options.resume`. Without `resume`, an existing non-empty
/// `samples.jsonl` is an error (nothing is overwritten). Each line is serialised in full and
/// written with one `write_all` on an append-mode file under a lock, so a killed run loses
/// only the samples in flight. A panic or an `Err` from `forward`, or outputs with NaN, is
/// recorded as `"failed"` with its reason.
pub fn run_dataset<F>(
    spec: &DatasetSpec,
    out_dir: &Path,
    forward: F,
    options: &RunOptions,
) -> Result<RunSummary>
where
    F: Fn(&ParameterPoint) -> std::result::Result<SampleOutputs, String> + Sync,
{
    spec.validate()?;
    let start = Instant::now();
    // everything that can be refused is refused before anything is written
    match options.samples {
        Some(0) => {
            return Err(Error::InvalidConfig {
                what: "dataset run",
                message: "--samples must be at least 1".into(),
            });
        }
        Some(n) if n > spec.count => {
            return Err(Error::InvalidConfig {
                what: "dataset run",
                message: format!(
                    "--samples {n} is more than the spec's count = {}: raise count, or ask for at most {} samples",
                    spec.count, spec.count
                ),
            });
        }
        _ => {}
    }
    let design = spec.design()?;
    fs::create_dir_all(out_dir).map_err(|e| Error::io("create directory", out_dir, e))?;
    check_or_write_spec(spec, out_dir)?;
    let samples_path = out_dir.join(SAMPLES_FILE);
    let mut finished: BTreeSet<u64> = BTreeSet::new();
    if samples_path.exists() {
        let loaded = load_samples(&samples_path)?;
        if !options.resume && (!loaded.records.is_empty() || loaded.truncated_tail) {
            return Err(Error::ExistingRun {
                path: samples_path,
                message: format!(
                    "already holds {} samples: pass --resume to continue it, or use a new --out directory",
                    loaded.records.len()
                ),
            });
        }
        finished = loaded.records.iter().map(|r| r.id).collect();
        repair_tail(&samples_path)?;
    }
    let n_design = options.samples.unwrap_or(spec.count);
    let in_shard: Vec<&ParameterPoint> = design[..n_design]
        .iter()
        .filter(|p| options.shard.is_none_or(|s| s.contains(p.id)))
        .collect();
    let todo: Vec<&ParameterPoint> = in_shard
        .iter()
        .copied()
        .filter(|p| !finished.contains(&p.id))
        .collect();
    let skipped = in_shard.len() - todo.len();

    let file = OpenOptions::new()
        .create(true)
        .append(true)
        .open(&samples_path)
        .map_err(|e| Error::io("open for appending", &samples_path, e))?;
    let sink = Mutex::new(Sink {
        file,
        done: 0,
        ok: 0,
        failed: 0,
        first_failure: None,
        last_log: Instant::now(),
    });
    let total = todo.len();
    let mode = match options.progress {
        Progress::Auto if std::io::stderr().is_terminal() => Progress::Bar,
        Progress::Auto => Progress::Log,
        m => m,
    };
    let bar = if mode == Progress::Bar {
        let pb = indicatif::ProgressBar::new(total as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {pos}/{len} {per_sec} ETA {eta} {msg}",
        ) {
            pb.set_style(style.progress_chars("=> "));
        }
        Some(pb)
    } else {
        None
    };
    if mode == Progress::Log {
        eprintln!(
            "dataset: {total} samples to run ({skipped} already done) into {}",
            samples_path.display()
        );
    }

    let threads = options
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::InvalidConfig {
            what: "dataset run",
            message: format!("cannot start {threads} worker threads: {e}"),
        })?;
    let result: Result<()> = pool.install(|| {
        todo.par_iter().with_max_len(1).try_for_each(|point| {
            if options
                .cancel
                .as_ref()
                .is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed))
            {
                return Ok(());
            }
            let record = run_one(&forward, point);
            let mut line = serde_json::to_vec(&record).map_err(|e| Error::Json {
                origin: format!("sample {}", record.id),
                message: e.to_string(),
            })?;
            line.push(b'\n');
            let mut s = sink.lock().unwrap_or_else(|p| p.into_inner());
            s.file
                .write_all(&line)
                .and_then(|_| s.file.flush())
                .map_err(|e| Error::io("append to", &samples_path, e))?;
            if options.fsync {
                s.file
                    .sync_data()
                    .map_err(|e| Error::io("sync", &samples_path, e))?;
            }
            s.done += 1;
            match record.status {
                SampleStatus::Ok => s.ok += 1,
                SampleStatus::Failed => {
                    s.failed += 1;
                    if s.first_failure.is_none() {
                        s.first_failure =
                            Some((record.id, record.reason.clone().unwrap_or_default()));
                    }
                }
            }
            if let Some(pb) = &bar {
                pb.inc(1);
                if s.failed > 0 {
                    pb.set_message(format!("{} failed", s.failed));
                }
            } else if mode == Progress::Log
                && (s.last_log.elapsed() >= Duration::from_secs(10) || s.done == total)
            {
                s.last_log = Instant::now();
                let el = start.elapsed().as_secs_f64();
                let rate = s.done as f64 / el.max(1e-9);
                eprintln!(
                    "dataset: {}/{} done ({} failed), {:.1}/min, elapsed {}, ETA {}",
                    s.done,
                    total,
                    s.failed,
                    rate * 60.0,
                    fmt_duration(el),
                    fmt_duration((total - s.done) as f64 / rate.max(1e-12))
                );
            }
            Ok(())
        })
    });
    if let Some(pb) = &bar {
        pb.finish();
    }
    result?;
    let s = sink.into_inner().unwrap_or_else(|p| p.into_inner());
    let wall_s = start.elapsed().as_secs_f64();
    Ok(RunSummary {
        design: n_design,
        in_shard: in_shard.len(),
        skipped,
        ran: s.done,
        ok: s.ok,
        failed: s.failed,
        wall_s,
        per_minute: s.done as f64 / wall_s.max(1e-9) * 60.0,
        first_failure: s.first_failure,
    })
}

/// What [`merge_shards`] did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MergeSummary {
    /// Lines read over all inputs.
    pub read: usize,
    /// Lines dropped as duplicate ids.
    pub duplicates: usize,
    /// Records written.
    pub written: usize,
    /// Of those, failed.
    pub failed: usize,
}

/// Merge shard directories into `out_dir`: concatenate their `samples.jsonl`, keep one
/// record per id (an ok record wins over a failed one, else the first seen), sort by id,
/// write `out_dir/samples.jsonl` and `out_dir/spec.toml` atomically. All inputs must hold
/// the same spec. `out_dir` may be one of the inputs.
pub fn merge_shards(inputs: &[PathBuf], out_dir: &Path) -> Result<MergeSummary> {
    let first = inputs.first().ok_or_else(|| Error::InvalidConfig {
        what: "merge",
        message: "no input directories given".into(),
    })?;
    let spec = DatasetSpec::from_toml_file(&first.join(SPEC_FILE))?;
    let mut by_id: BTreeMap<u64, SampleRecord> = BTreeMap::new();
    let mut read = 0;
    let mut duplicates = 0;
    for dir in inputs {
        let other = DatasetSpec::from_toml_file(&dir.join(SPEC_FILE))?;
        if other != spec {
            return Err(Error::ExistingRun {
                path: dir.join(SPEC_FILE),
                message: format!(
                    "differs from the spec of `{}`: only shards of one spec can be merged",
                    first.display()
                ),
            });
        }
        for r in load_samples(&dir.join(SAMPLES_FILE))?.records {
            read += 1;
            match by_id.get(&r.id) {
                Some(old) => {
                    duplicates += 1;
                    if old.status == SampleStatus::Failed && r.status == SampleStatus::Ok {
                        by_id.insert(r.id, r);
                    }
                }
                None => {
                    by_id.insert(r.id, r);
                }
            }
        }
    }
    let mut text = Vec::new();
    for r in by_id.values() {
        serde_json::to_writer(&mut text, r).map_err(|e| Error::Json {
            origin: format!("sample {}", r.id),
            message: e.to_string(),
        })?;
        text.push(b'\n');
    }
    fs::create_dir_all(out_dir).map_err(|e| Error::io("create directory", out_dir, e))?;
    write_atomic(&out_dir.join(SPEC_FILE), spec.to_toml_string().as_bytes())?;
    write_atomic(&out_dir.join(SAMPLES_FILE), &text)?;
    Ok(MergeSummary {
        read,
        duplicates,
        written: by_id.len(),
        failed: by_id
            .values()
            .filter(|r| r.status == SampleStatus::Failed)
            .count(),
    })
}

/// A training set in memory: the space and the successful samples, one per id, by id.
#[derive(Debug, Clone)]
pub struct Dataset {
    /// The parameter space of the samples.
    pub space: ParameterSpace,
    /// Successful samples, sorted by id, unique ids.
    pub records: Vec<SampleRecord>,
    /// Number of failed samples seen (not used for training).
    pub n_failed: usize,
}

impl Dataset {
    /// Load `dir/spec.toml` and `dir/samples.jsonl`.
    pub fn load(dir: &Path) -> Result<Self> {
        let spec = DatasetSpec::from_toml_file(&dir.join(SPEC_FILE))?;
        let loaded = load_samples(&dir.join(SAMPLES_FILE))?;
        Dataset::from_records(spec.space, loaded.records)
    }

    /// From records: keeps ok records with outputs (first per id), sorts by id, checks every
    /// parameter of the space is present and in bounds.
    pub fn from_records(space: ParameterSpace, records: Vec<SampleRecord>) -> Result<Self> {
        let mut by_id: BTreeMap<u64, SampleRecord> = BTreeMap::new();
        let mut n_failed = 0;
        for r in records {
            if r.status != SampleStatus::Ok || r.outputs.is_none() {
                n_failed += 1;
                continue;
            }
            let x = space.values_from_map(&r.parameters)?;
            space.normalise(&x)?;
            by_id.entry(r.id).or_insert(r);
        }
        Ok(Dataset {
            space,
            records: by_id.into_values().collect(),
            n_failed,
        })
    }

    /// Number of usable samples.
    pub fn len(&self) -> usize {
        self.records.len()
    }

    /// Whether there are no usable samples.
    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::toy::ToyModel;

    fn quiet() -> RunOptions {
        RunOptions {
            progress: Progress::Quiet,
            threads: Some(2),
            ..RunOptions::default()
        }
    }

    fn read_sorted(dir: &Path) -> Vec<SampleRecord> {
        let mut r = load_samples(&dir.join(SAMPLES_FILE)).unwrap().records;
        r.sort_by_key(|r| r.id);
        r
    }

    #[test]
    fn shards_union_equals_single_run_and_failures_are_recorded() {
        let tmp = tempfile::tempdir().unwrap();
        let spec = DatasetSpec::oocyte_flat(40, 11);
        let toy = ToyModel::default();
        // ids divisible by 7 fail: recorded, counted, never dropped.
        let forward = |p: &ParameterPoint| {
            if p.id.is_multiple_of(7) {
                Err(format!("synthetic failure of sample {}", p.id))
            } else {
                toy.forward(p)
            }
        };
        let single = tmp.path().join("single");
        let s = run_dataset(&spec, &single, forward, &quiet()).unwrap();
        assert_eq!((s.ran, s.ok, s.failed), (40, 34, 6));
        let mut shard_dirs = Vec::new();
        for i in 0..3 {
            let d = tmp.path().join(format!("shard{i}"));
            let opts = RunOptions {
                shard: Some(Shard { index: i, count: 3 }),
                ..quiet()
            };
            let s = run_dataset(&spec, &d, forward, &opts).unwrap();
            assert_eq!(s.in_shard, [14, 13, 13][i]);
            shard_dirs.push(d);
        }
        let merged = tmp.path().join("merged");
        let m = merge_shards(&shard_dirs, &merged).unwrap();
        assert_eq!((m.read, m.duplicates, m.written, m.failed), (40, 0, 40, 6));
        let a = read_sorted(&single);
        let b = read_sorted(&merged);
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(
                (x.id, &x.parameters, x.status),
                (y.id, &y.parameters, y.status)
            );
            assert_eq!(x.outputs, y.outputs);
            assert_eq!(x.reason, y.reason);
        }
        assert_eq!(
            b[7].reason.as_deref(),
            Some("synthetic failure of sample 7")
        );
        // The merged directory loads as a training set without the failures.
        let ds = Dataset::load(&merged).unwrap();
        assert_eq!((ds.len(), ds.n_failed), (34, 6));
    }

    #[test]
    fn resume_skips_finished_and_survives_a_truncated_line() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let spec = DatasetSpec::oocyte_flat(30, 5);
        let toy = ToyModel::default();
        let f = |p: &ParameterPoint| toy.forward(p);
        // --samples 10: the first 10 ids of the same 30-point design.
        let opts = RunOptions {
            samples: Some(10),
            ..quiet()
        };
        let s = run_dataset(&spec, &dir, f, &opts).unwrap();
        assert_eq!((s.design, s.ran), (10, 10));
        let design = spec.design().unwrap();
        let first = read_sorted(&dir);
        assert_eq!(first[3].parameters, design[3].values);
        // Simulate a kill in the middle of writing a line.
        let path = dir.join(SAMPLES_FILE);
        let mut file = OpenOptions::new().append(true).open(&path).unwrap();
        file.write_all(b"{\"id\":12,\"parameters\":{\"g_zs\":1.")
            .unwrap();
        drop(file);
        let loaded = load_samples(&path).unwrap();
        assert!(loaded.truncated_tail);
        assert_eq!(loaded.records.len(), 10);
        // Without --resume: refused, nothing overwritten.
        let e = run_dataset(&spec, &dir, f, &quiet()).unwrap_err();
        assert!(e.to_string().contains("pass --resume"), "{e}");
        let opts = RunOptions {
            resume: true,
            ..quiet()
        };
        let s = run_dataset(&spec, &dir, f, &opts).unwrap();
        assert_eq!((s.skipped, s.ran), (10, 20));
        let all = load_samples(&path).unwrap();
        assert!(!all.truncated_tail);
        let ids: BTreeSet<u64> = all.records.iter().map(|r| r.id).collect();
        assert_eq!(ids, (0..30).collect());
        assert_eq!(all.records.len(), 30);
        // A different spec in the same directory is refused.
        let e = run_dataset(&DatasetSpec::oocyte_flat(30, 6), &dir, f, &opts).unwrap_err();
        assert!(e.to_string().contains("different dataset spec"), "{e}");
    }

    /// A kill right after a whole record but before its newline: the record counts as done
    /// (load_samples reads it) and resuming completes its line instead of cutting it away.
    #[test]
    fn resume_keeps_a_complete_last_record_that_lacks_its_newline() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let spec = DatasetSpec::oocyte_flat(12, 3);
        let toy = ToyModel::default();
        let f = |p: &ParameterPoint| toy.forward(p);
        let opts = RunOptions {
            samples: Some(5),
            ..quiet()
        };
        run_dataset(&spec, &dir, f, &opts).unwrap();
        let path = dir.join(SAMPLES_FILE);
        let text = fs::read_to_string(&path).unwrap();
        fs::write(&path, text.trim_end_matches('\n')).unwrap();
        let resumed = RunOptions {
            resume: true,
            ..quiet()
        };
        let s = run_dataset(&spec, &dir, f, &resumed).unwrap();
        assert_eq!((s.skipped, s.ran), (5, 7));
        let all = load_samples(&path).unwrap();
        assert!(!all.truncated_tail);
        let ids: BTreeSet<u64> = all.records.iter().map(|r| r.id).collect();
        assert_eq!(ids, (0..12).collect());
        assert_eq!(fs::read_to_string(&path).unwrap().lines().count(), 12);
    }

    /// Runs killed at random points (a prefix of the lines kept, the next one cut anywhere)
    /// and resumed lose nothing, duplicate nothing, and give the samples of an uninterrupted
    /// run bit for bit.
    #[test]
    fn killed_and_resumed_runs_equal_an_uninterrupted_one() {
        let tmp = tempfile::tempdir().unwrap();
        let spec = DatasetSpec::oocyte_flat(16, 9);
        let toy = ToyModel::default();
        let f = |p: &ParameterPoint| toy.forward(p);
        let full = tmp.path().join("full");
        run_dataset(&spec, &full, f, &quiet()).unwrap();
        let reference = read_sorted(&full);
        let bytes = fs::read(full.join(SAMPLES_FILE)).unwrap();
        let mut rng = crate::rng::Rng::new(17);
        for trial in 0..8 {
            // kill after a random byte of the uninterrupted file
            let cut = (rng.uniform() * bytes.len() as f64) as usize;
            let dir = tmp.path().join(format!("killed{trial}"));
            fs::create_dir_all(&dir).unwrap();
            fs::copy(full.join(SPEC_FILE), dir.join(SPEC_FILE)).unwrap();
            fs::write(dir.join(SAMPLES_FILE), &bytes[..cut]).unwrap();
            let resumed = RunOptions {
                resume: true,
                ..quiet()
            };
            run_dataset(&spec, &dir, f, &resumed).unwrap();
            let text = fs::read_to_string(dir.join(SAMPLES_FILE)).unwrap();
            assert_eq!(text.lines().count(), 16, "trial {trial}, cut at {cut}");
            let got = read_sorted(&dir);
            assert_eq!(got.len(), reference.len());
            for (a, b) in got.iter().zip(&reference) {
                assert_eq!(
                    (a.id, &a.parameters, &a.outputs, a.status),
                    (b.id, &b.parameters, &b.outputs, b.status),
                    "trial {trial}"
                );
            }
        }
    }

    #[test]
    fn impossible_runs_are_refused_before_anything_is_written() {
        let tmp = tempfile::tempdir().unwrap();
        let toy = ToyModel::default();
        let f = |p: &ParameterPoint| toy.forward(p);
        let dir = tmp.path().join("more");
        let opts = RunOptions {
            samples: Some(5),
            ..quiet()
        };
        let e = run_dataset(&DatasetSpec::oocyte_flat(2, 1), &dir, f, &opts).unwrap_err();
        assert!(
            e.to_string()
                .contains("--samples 5 is more than the spec's count = 2"),
            "{e}"
        );
        assert!(!dir.exists());
        let e = DatasetSpec::from_toml_str("count = 1000000000000000").unwrap_err();
        assert!(e.to_string().contains("more than 1000000 points"), "{e}");
    }

    #[test]
    fn panics_and_nan_outputs_become_failures() {
        let tmp = tempfile::tempdir().unwrap();
        let spec = DatasetSpec::oocyte_flat(4, 1);
        let f = |p: &ParameterPoint| -> std::result::Result<SampleOutputs, String> {
            match p.id {
                0 => panic!("solver blew up"),
                1 => {
                    let mut o = SampleOutputs::default();
                    o.histories.insert(
                        "flat".into(),
                        ForceHistory {
                            time_s: vec![0.0, 1.0],
                            force_nn: vec![0.0, f64::NAN],
                        },
                    );
                    Ok(o)
                }
                _ => ToyModel::default().forward(p),
            }
        };
        let s = run_dataset(&spec, tmp.path(), f, &quiet()).unwrap();
        assert_eq!((s.ok, s.failed), (2, 2));
        let r = read_sorted(tmp.path());
        assert_eq!(
            r[0].reason.as_deref(),
            Some("forward model panicked: solver blew up")
        );
        assert_eq!(
            r[1].reason.as_deref(),
            Some("invalid outputs: input `flat`: non-finite time or force at sample 1")
        );
    }

    #[test]
    fn spec_toml_and_shard_parsing() {
        let spec = DatasetSpec::from_toml_str(
            "templates = ['flat', 'sharp']\ncount = 1500\nseed = 42\nsampler = 'lhs'\n[outputs]\ncontours_at_s = [10.0]\n",
        )
        .unwrap();
        assert_eq!(spec.space, ParameterSpace::oocyte_default());
        assert_eq!(spec.sampler, Sampler::LatinHypercube);
        let back = DatasetSpec::from_toml_str(&spec.to_toml_string()).unwrap();
        assert_eq!(spec, back);
        let e = DatasetSpec::from_toml_str("count = 0").unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid dataset spec: count must be at least 1"
        );
        let e = DatasetSpec::from_toml_str("count = 3\ncolour = 'red'").unwrap_err();
        assert!(e.to_string().contains("unknown field `colour`"), "{e}");
        assert_eq!(
            "2/5".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 5 }
        );
        for bad in ["5/5", "1", "a/b", "0/0"] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("invalid shard `{bad}`: write i/n with 0 <= i < n, for example 0/4")
            );
        }
    }

    #[test]
    fn malformed_middle_line_is_an_error_with_its_line_number() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join(SAMPLES_FILE);
        fs::write(
            &p,
            "{\"id\":0,\"parameters\":{},\"status\":\"failed\",\"reason\":\"x\"}\nnot json\n",
        )
        .unwrap();
        let e = load_samples(&p).unwrap_err();
        assert!(e.to_string().contains(":2: malformed sample line"), "{e}");
    }
}
