//! `oocyte._oocyte`: the compiled half of the `oocyte` Python package.
//!
//! Thin conversions between Python values and `calib`'s types around `calib`'s stable API;
//! no logic of its own. The Python half (`python/oocyte/__init__.py`) builds numpy arrays
//! and dicts from what these functions return and holds the docstrings.
//!
//! Long calls run on a worker thread while the calling thread waits with the GIL released,
//! polling for signals every 50 ms: Ctrl-C raises `KeyboardInterrupt` at once. The engine
//! has no cancellation point inside a simulation, a calibration or a training, so an
//! interrupted worker finishes its current call in the background and its result is
//! dropped (a simulation's `out` files are not written); a dataset run stops after
//! the samples in flight (`RunOptions::cancel`).

use std::collections::BTreeMap;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::Duration;

use calib::axifem::Parallelism;
use calib::calibrate::{CalibrationOptions, calibrate, load_model};
use calib::columns::Columns;
use calib::experiment::{DepthReference, Experiment, Indenter, Metadata};
use calib::files::FileError;
use calib::oocyte_geom::image::{DynamicImage, ImageBuffer};
use calib::oocyte_geom::{GeomError, measure};
use calib::surrogate::{DatasetSpec, MeasurementModel, Preset, RunOptions, Shard, TrainConfig};
use calib::{Error, Scene, SimulationOptions};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

/// How often the waiting thread checks for Ctrl-C and calls the progress callback.
const POLL: Duration = Duration::from_millis(50);

/// The message on one line, as the CLI prints it after `error: `.
fn one_line(message: String) -> String {
    message.replace('\n', " ")
}

/// A calib error as the Python exception of its kind: a simulation that fails is a
/// `RuntimeError`, an output that cannot be written an `OSError`, anything else (the input)
/// a `ValueError`; `origin` (a file) prefixes the message as in the CLI.
fn calib_err(origin: Option<&Path>, e: Error) -> PyErr {
    let message = one_line(match origin {
        Some(o) => format!("{}: {e}", o.display()),
        None => e.to_string(),
    });
    match e {
        Error::Solver(_)
        | Error::DeepSphere { .. }
        | Error::FallbackFailed { .. }
        | Error::EdgeOverrun { .. } => PyRuntimeError::new_err(message),
        Error::File(FileError::Write { .. }) => PyOSError::new_err(message),
        _ => PyValueError::new_err(message),
    }
}

fn value_err(message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(one_line(message.to_string()))
}

/// Runs `work` on a worker thread; the calling thread waits with the GIL released, checks
/// for signals (Ctrl-C: `KeyboardInterrupt`; `cancel` is set, and the worker is left to
/// finish on its own) and calls `progress` (if any) every [`POLL`]. A panic of the worker is a `RuntimeError`.
fn run_detached<T: Send + 'static>(
    py: Python<'_>,
    progress: Option<&Bound<'_, PyAny>>,
    cancel: Option<&Arc<AtomicBool>>,
    work: impl FnOnce() -> T + Send + 'static,
) -> PyResult<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::Builder::new()
        .name("oocyte-worker".into())
        .spawn(move || {
            let result = catch_unwind(AssertUnwindSafe(work));
            let _ = tx.send(result);
        })
        .map_err(|e| PyRuntimeError::new_err(format!("cannot start a worker thread: {e}")))?;
    // (a receiver is not Sync: the closure that waits with the GIL released borrows it)
    let rx = std::sync::Mutex::new(rx);
    loop {
        let received = py.detach(|| match rx.lock() {
            Ok(r) => r.recv_timeout(POLL),
            Err(_) => Err(mpsc::RecvTimeoutError::Disconnected),
        });
        match received {
            Ok(Ok(value)) => {
                if let Some(p) = progress {
                    p.call0()?;
                }
                return Ok(value);
            }
            Ok(Err(panic)) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "unknown panic".into());
                return Err(PyRuntimeError::new_err(one_line(format!(
                    "internal error (please report): {what}"
                ))));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if let Err(interrupt) = py.check_signals() {
                    if let Some(c) = cancel {
                        c.store(true, Ordering::Relaxed);
                    }
                    return Err(interrupt);
                }
                if let Some(p) = progress {
                    p.call0()?;
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                return Err(PyRuntimeError::new_err(
                    "internal error (please report): the worker thread ended without a result",
                ));
            }
        }
    }
}

/// A Python value (dict, list, tuple, str, int, float, bool; numpy scalars and arrays via
/// `tolist()`; paths via `os.fspath`) as a TOML value; `key` names it in messages.
fn to_toml(obj: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        let v: i64 = obj
            .extract()
            .map_err(|_| value_err(format!("{key}: {obj} does not fit a 64-bit integer")))?;
        return Ok(toml::Value::Integer(v));
    }
    if obj.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(obj.extract()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let mut table = toml::Table::new();
        for (k, v) in d.iter() {
            let name: String = k
                .extract()
                .map_err(|_| value_err(format!("{key}: key {k} is not a string")))?;
            let path = if key.is_empty() {
                name.clone()
            } else {
                format!("{key}.{name}")
            };
            if v.is_none() {
                continue; // None: the key's default, as if it were left out
            }
            table.insert(name, to_toml(&v, &path)?);
        }
        return Ok(toml::Value::Table(table));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut items = Vec::new();
        for (i, v) in obj.try_iter()?.enumerate() {
            items.push(to_toml(&v?, &format!("{key}[{i}]"))?);
        }
        return Ok(toml::Value::Array(items));
    }
    if obj.hasattr("tolist")? {
        return to_toml(&obj.call_method0("tolist")?, key);
    }
    if obj.hasattr("__fspath__")? {
        return to_toml(&obj.call_method0("__fspath__")?, key);
    }
    Err(value_err(format!(
        "{key}: a {} is not a scene value (use dict, list, str, int, float or bool)",
        obj.get_type().name()?
    )))
}

/// A scene from a file or a dict shaped like the TOML file.
fn scene_from(path: Option<PathBuf>, dict: Option<&Bound<'_, PyAny>>) -> PyResult<Scene> {
    match (path, dict) {
        (Some(p), _) => Scene::from_file(&p).map_err(|e| calib_err(Some(&p), e)),
        (None, Some(d)) => {
            let text = toml::to_string(&to_toml(d, "")?)
                .map_err(|e| value_err(format!("scene: not expressible as TOML: {e}")))?;
            Scene::from_toml_str(&text, Path::new("scene")).map_err(|e| calib_err(None, e))
        }
        (None, None) => Err(value_err("scene: give a path or a dict")),
    }
}

/// Force history `(time_s, depth_um, force_nN)`.
type Force = (Vec<f64>, Vec<f64>, Vec<f64>);
/// Contours `(name, time_s, points)`.
type Contours = Vec<(String, f64, Vec<[f64; 2]>)>;

/// `simulate(path, dict, threads, out)`: the force history, `summary.json` text and the
/// contours; with `out`, the CLI's files too (`SimulationResult::write`).
#[pyfunction]
#[pyo3(signature = (path, dict, threads, out))]
fn simulate(
    py: Python<'_>,
    path: Option<PathBuf>,
    dict: Option<&Bound<'_, PyAny>>,
    threads: usize,
    out: Option<PathBuf>,
) -> PyResult<(Force, String, Contours)> {
    let origin = path.clone();
    let scene = scene_from(path, dict)?;
    let parallelism = if threads <= 1 {
        Parallelism::Serial
    } else {
        Parallelism::Rayon { threads }
    };
    let cancel = Arc::new(AtomicBool::new(false));
    let cancelled = cancel.clone();
    let result = run_detached(py, None, Some(&cancel), move || {
        let r = calib::simulate(&scene, &SimulationOptions { parallelism })?;
        // an interrupted call writes nothing
        if let Some(dir) = &out
            && !cancelled.load(Ordering::Relaxed)
        {
            r.write(dir)?;
        }
        Ok::<_, Error>(r)
    })?
    .map_err(|e| calib_err(origin.as_deref(), e))?;
    let summary = serde_json::to_string(&result.summary)
        .map_err(|e| PyRuntimeError::new_err(format!("summary: {e}")))?;
    let force = (
        result.force.iter().map(|f| f.time_s).collect(),
        result.force.iter().map(|f| f.depth_um).collect(),
        result.force.iter().map(|f| f.force_nn).collect(),
    );
    let contours = result
        .contours
        .into_iter()
        .map(|c| (c.name, c.time_s, c.points))
        .collect();
    Ok((force, summary, contours))
}

/// `measure(path, pixels, pixel_size_um)`: `oocyte measure`'s JSON. `pixels` is
/// `(bytes, width, height, dtype)` of a C-ordered 2-D array, dtype `"u8"`, `"u16"` (as an
/// 8- or 16-bit file) or `"f32"` (gray levels in [0, 1]), little-endian.
#[pyfunction]
#[pyo3(signature = (path, pixels, pixel_size_um))]
fn measure_image(
    py: Python<'_>,
    path: Option<PathBuf>,
    pixels: Option<(Vec<u8>, u32, u32, String)>,
    pixel_size_um: f64,
) -> PyResult<String> {
    let geom_err = |origin: Option<PathBuf>| {
        move |e: GeomError| match (&e, origin) {
            // file errors already name the file
            (GeomError::Io { .. }, _) | (_, None) => value_err(e),
            (_, Some(p)) => value_err(format!("{}: {e}", p.display())),
        }
    };
    let m = match (path, pixels) {
        (Some(p), _) => {
            let origin = p.clone();
            run_detached(py, None, None, move || {
                measure::measure_image(&p, pixel_size_um)
            })?
            .map_err(geom_err(Some(origin)))?
        }
        (None, Some((bytes, w, h, dtype))) => {
            let n = bytes.len();
            let wrong = || value_err(format!("image: {n} bytes for {w} x {h} {dtype}"));
            let image = match dtype.as_str() {
                "u8" => {
                    DynamicImage::ImageLuma8(ImageBuffer::from_raw(w, h, bytes).ok_or_else(wrong)?)
                }
                "u16" => {
                    let v: Vec<u16> = bytes
                        .chunks_exact(2)
                        .map(|c| u16::from_le_bytes([c[0], c[1]]))
                        .collect();
                    DynamicImage::ImageLuma16(ImageBuffer::from_raw(w, h, v).ok_or_else(wrong)?)
                }
                "f32" => {
                    let v: Vec<f32> = bytes
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect();
                    let gray = ImageBuffer::from_raw(w, h, v).ok_or_else(wrong)?;
                    let m = run_detached(py, None, None, move || {
                        measure::measure_gray(
                            &gray,
                            pixel_size_um,
                            &measure::MeasureOptions::default(),
                        )
                    })?
                    .map_err(geom_err(None))?;
                    return Ok(m.to_json_pretty());
                }
                other => {
                    return Err(value_err(format!(
                        "image: dtype {other}: use uint8, uint16 or float"
                    )));
                }
            };
            run_detached(py, None, None, move || {
                measure::measure_dynamic(&image, pixel_size_um)
            })?
            .map_err(geom_err(None))?
        }
        (None, None) => return Err(value_err("image: give a path or a 2-D array")),
    };
    Ok(m.to_json_pretty())
}

/// `trace_contours(path, pixel_size_um, deformed, out)`: `oocyte measure PATH --deformed
/// IMAGE@TIME_S ... --out OUT`: the free cell's measurement (JSON) and the contour files
/// written to `out` (`contour_outer_t<time>.csv`), every image read before anything is
/// written.
#[pyfunction]
#[pyo3(signature = (path, pixel_size_um, deformed, out))]
fn trace_contours(
    py: Python<'_>,
    path: PathBuf,
    pixel_size_um: f64,
    deformed: Vec<(PathBuf, f64)>,
    out: PathBuf,
) -> PyResult<(String, Vec<String>)> {
    if deformed.is_empty() {
        return Err(value_err("deformed: give at least one (image, time_s)"));
    }
    for (image, t) in &deformed {
        if !(t.is_finite() && *t >= 0.0) {
            return Err(value_err(format!(
                "deformed: {}: the time since contact must be finite and >= 0 s (got {t})",
                image.display()
            )));
        }
    }
    let (m, files) = run_detached(py, None, None, move || {
        calib::experiment::trace_contours(&path, pixel_size_um, &deformed)
    })?
    .map_err(|(file, e)| match e {
        GeomError::Io { .. } => value_err(e),
        e => value_err(format!("{}: {e}", file.display())),
    })?;
    let write = |e: FileError| PyOSError::new_err(one_line(e.to_string()));
    calib::files::create_dir(&out).map_err(write)?;
    let mut written = Vec::new();
    for (name, text) in &files {
        let p = out.join(name);
        calib::files::write_atomic(&p, text.as_bytes()).map_err(write)?;
        written.push(p.display().to_string());
    }
    Ok((m.to_json_pretty(), written))
}

/// One curve: a CSV file, or columns `(time_s, depth_or_position_um, force_nN, position)`.
type CurveArg = (
    Option<PathBuf>,
    Option<(Vec<f64>, Vec<f64>, Vec<f64>, bool)>,
);

/// Contours of the main curve: a folder of `contour_<name>_t<time>.csv` files, or
/// `(name, time_s, points)` triples.
type ContourArg = (Option<PathBuf>, Option<Vec<(String, f64, Vec<[f64; 2]>)>>);

fn columns((t, d, f, position): (Vec<f64>, Vec<f64>, Vec<f64>, bool)) -> Columns {
    Columns {
        time_s: t,
        depth_um: d,
        force_nn: f,
        reference: if position {
            DepthReference::Position
        } else {
            DepthReference::Contact
        },
    }
}

/// Metadata from a dict shaped like the sidecar TOML file.
fn metadata_from(dict: Option<&Bound<'_, PyAny>>, origin: &str) -> PyResult<Metadata> {
    match dict {
        None => Ok(Metadata::default()),
        Some(d) => {
            let value = to_toml(d, "")?;
            value
                .try_into::<Metadata>()
                .map_err(|e| value_err(format!("{origin}: {}", e.message().trim())))
        }
    }
}

/// `calibrate(...)`: `calibration.json` text and `samples` posterior draws (names, rows).
#[pyfunction]
#[pyo3(signature = (experiment, meta, name, sharp, contours, model, fix, refine,
    surrogate_only, radius_um, zona_thickness_um, indenter, image, pixel_size_um, mesh,
    sharp_mesh, max_simulations, drift_prior, contour_noise_um, contours_surrogate_only, samples,
    seed))]
#[allow(clippy::too_many_arguments)]
fn calibrate_experiment(
    py: Python<'_>,
    experiment: CurveArg,
    meta: Option<&Bound<'_, PyAny>>,
    name: String,
    sharp: CurveArg,
    contours: ContourArg,
    model: PathBuf,
    fix: BTreeMap<String, f64>,
    refine: Option<Vec<String>>,
    surrogate_only: bool,
    radius_um: Option<f64>,
    zona_thickness_um: Option<f64>,
    indenter: Option<String>,
    image: Option<PathBuf>,
    pixel_size_um: Option<f64>,
    mesh: String,
    sharp_mesh: String,
    max_simulations: Option<usize>,
    drift_prior: Option<f64>,
    contour_noise_um: Option<f64>,
    contours_surrogate_only: bool,
    samples: usize,
    seed: u64,
) -> PyResult<(String, Vec<String>, Vec<Vec<f64>>)> {
    // the flags' metadata, as `oocyte calibrate` builds it
    let mut over = match (&image, pixel_size_um) {
        (Some(img), Some(p)) => Metadata::from_image(img, p).map_err(value_err)?,
        (Some(_), None) => return Err(value_err("image needs pixel_size_um (um per pixel)")),
        (None, Some(_)) => return Err(value_err("pixel_size_um is only used with image")),
        (None, None) => Metadata::default(),
    };
    over.radius_um = radius_um.or(over.radius_um);
    over.zona_thickness_um = zona_thickness_um.or(over.zona_thickness_um);
    if let Some(i) = &indenter {
        over.indenter = Some(
            i.parse::<Indenter>()
                .map_err(|e| value_err(format!("indenter {e}")))?,
        );
    }
    let options = CalibrationOptions {
        fixed: fix,
        mesh_preset: mesh,
        sharp_mesh_preset: sharp_mesh,
        surrogate_only,
        refine,
        max_simulations,
        drift_prior_per_s: drift_prior.unwrap_or(calib::calibrate::DRIFT_PRIOR_PER_S),
        fit_contours: !contours_surrogate_only,
        contour_noise_um,
        ..CalibrationOptions::default()
    };
    // read and check everything before the long part
    let (origin, mut exp) = match experiment {
        (Some(csv), _) => {
            let with_sharp = Metadata {
                sharp: sharp.0.clone(),
                ..over.clone()
            };
            let e =
                Experiment::from_file(&csv, &with_sharp).map_err(|e| calib_err(Some(&csv), e))?;
            (Some(csv), e)
        }
        (None, Some(cols)) => {
            let meta = metadata_from(meta, &name)?.merge(&over);
            let mut e = Experiment::from_columns(&name, &columns(cols), &meta)
                .map_err(|e| calib_err(None, e))?;
            if let Some(s) = &sharp.0 {
                let text = std::fs::read_to_string(s)
                    .map_err(|e| value_err(format!("{}: cannot read: {e}", s.display())))?;
                e.add_sharp_csv(&text, s, &meta)
                    .map_err(|e| calib_err(None, e))?;
            }
            (None, e)
        }
        (None, None) => return Err(value_err("experiment: give a path or a dict of arrays")),
    };
    match contours {
        (Some(dir), _) => {
            exp.contours = calib::experiment::read_contours(&dir)
                .map_err(|e| calib_err(None, e.into()))?;
        }
        (None, Some(list)) => {
            exp.contours = list
                .into_iter()
                .map(|(name, time_s, points)| calib::experiment::ObservedContour {
                    path: PathBuf::from(format!("contours[{name:?}][{time_s}]")),
                    name,
                    time_s,
                    points,
                })
                .collect();
        }
        (None, None) => {}
    }
    if let (None, Some(cols)) = sharp {
        let sharp_name = format!("{}_sharp", exp.name);
        let text = columns(cols)
            .to_csv(Path::new(&sharp_name))
            .map_err(|e| calib_err(None, e.into()))?;
        exp.add_sharp_csv(&text, Path::new(&sharp_name), &over)
            .map_err(|e| calib_err(None, e))?;
    }
    let trained = load_model(&model).map_err(|e| calib_err(Some(&model), e))?;
    let cal = run_detached(py, None, None, move || calibrate(&exp, &trained, &options))?
        .map_err(|e| calib_err(origin.as_deref(), e))?;
    let json = cal.to_json().map_err(|e| calib_err(None, e))?;
    let (names, draws) = match cal.posterior_samples(samples, seed) {
        Some(s) => (s.names, s.values),
        None => (cal.parameters.keys().cloned().collect(), Vec::new()),
    };
    Ok((json, names, draws))
}

/// `dataset(spec, out, samples, shard, resume, threads, progress)`: `oocyte dataset`; the
/// run's summary as JSON.
#[pyfunction]
#[pyo3(signature = (spec, out, samples, shard, resume, threads, progress))]
#[allow(clippy::too_many_arguments)]
fn dataset(
    py: Python<'_>,
    spec: PathBuf,
    out: PathBuf,
    samples: Option<usize>,
    shard: Option<String>,
    resume: bool,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let sur = |e: calib::surrogate::Error| value_err(format!("{}: {e}", spec.display()));
    let parsed = DatasetSpec::from_toml_file(&spec).map_err(sur)?;
    let base = spec.parent().unwrap_or(Path::new(".")).to_path_buf();
    let templates =
        calib::dataset::spec_templates(&parsed, &base).map_err(|e| calib_err(Some(&spec), e))?;
    let shard = match shard {
        Some(s) => Some(s.parse::<Shard>().map_err(sur)?),
        None => None,
    };
    // the set records its templates' scenes for `train`, as `oocyte dataset` does
    calib::dataset::check_recorded_templates(&out, &templates)
        .map_err(|e| calib_err(Some(&out), e))?;
    let options = RunOptions {
        shard,
        resume,
        samples,
        threads,
        progress: calib::surrogate::dataset::Progress::Quiet,
        // Ctrl-C: the samples not yet started are skipped
        cancel: Some(Arc::new(AtomicBool::new(false))),
        ..RunOptions::default()
    };
    let origin = spec.clone();
    let cancel = options.cancel.clone();
    let out_dir = out.clone();
    let (summary, recorded) = run_detached(py, progress, cancel.as_ref(), move || {
        let outputs = parsed.outputs.clone();
        let summary = calib::surrogate::run_dataset(
            &parsed,
            &out,
            |p| calib::dataset::forward(&templates, &outputs, &parsed.space, p),
            &options,
        )?;
        Ok::<_, calib::surrogate::Error>((
            summary,
            calib::dataset::record_templates(&out, &templates),
        ))
    })?
    .map_err(|e| value_err(format!("{}: {e}", origin.display())))?;
    recorded.map_err(|e| calib_err(Some(&out_dir), e))?;
    serde_json::to_string(&summary).map_err(|e| PyRuntimeError::new_err(e.to_string()))
}

/// `(count, in_shard)` of a dataset spec: the design's size and, with `samples` and
/// `shard`, the ids a run covers (for a progress bar's total).
#[pyfunction]
#[pyo3(signature = (spec, samples, shard))]
fn dataset_size(
    spec: PathBuf,
    samples: Option<usize>,
    shard: Option<String>,
) -> PyResult<(usize, usize)> {
    let sur = |e: calib::surrogate::Error| value_err(format!("{}: {e}", spec.display()));
    let parsed = DatasetSpec::from_toml_file(&spec).map_err(sur)?;
    let shard = match shard {
        Some(s) => Some(s.parse::<Shard>().map_err(sur)?),
        None => None,
    };
    let n = samples.unwrap_or(parsed.count).min(parsed.count);
    let in_shard = (0..n as u64)
        .filter(|&id| shard.is_none_or(|s| s.contains(id)))
        .count();
    Ok((parsed.count, in_shard))
}

/// `train(dataset, out, preset, seed, measurement, mesh_pairs, histories, contours,
/// contour_noise_um, pca_components, progress)`:
/// `oocyte train`; saves the model, its report and the scene file of each history its
/// network reads into `out`, returns (report JSON, table).
#[pyfunction]
#[pyo3(signature = (dataset, out, preset, seed, measurement, mesh_pairs, histories, contours,
    contour_noise_um, pca_components, progress))]
#[allow(clippy::too_many_arguments)]
fn train(
    py: Python<'_>,
    dataset: PathBuf,
    out: PathBuf,
    preset: String,
    seed: u64,
    measurement: String,
    mesh_pairs: Option<PathBuf>,
    histories: Option<Vec<String>>,
    contours: bool,
    contour_noise_um: Option<[f64; 2]>,
    pca_components: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<(String, String)> {
    let preset = match preset.as_str() {
        "default" => Preset::Default,
        "paper" => Preset::Paper,
        other => {
            return Err(value_err(format!(
                "preset {other}: use \"default\" or \"paper\""
            )));
        }
    };
    let measurement = match measurement.as_str() {
        "default" => Some(MeasurementModel::default()),
        "none" => None,
        other => {
            return Err(value_err(format!(
                "measurement {other}: use \"default\" or \"none\""
            )));
        }
    };
    let mut measurement = measurement;
    if let Some(range) = contour_noise_um {
        calib::training::set_contour_noise(measurement.as_mut(), contours, range)
            .map_err(|e| value_err(format!("contour_noise_um {range:?}: {e}")))?;
    }
    let mut config = TrainConfig::preset(preset, seed);
    config.histories = histories;
    config.use_contours = contours;
    config.pca_components = pca_components;
    // the templates before the training, as `oocyte train` reads them
    let templates = calib::training::dataset_templates(&dataset)
        .map_err(|e| value_err(one_line(e.to_string())))?;
    let result = run_detached(py, progress, None, move || {
        let (model, report) = calib::training::train_model(
            &dataset,
            &config,
            measurement.as_ref(),
            mesh_pairs.as_deref(),
        )
        .map_err(|e| e.to_string())?;
        let scenes = calib::training::model_scenes(&dataset, &templates, model.card())
            .map_err(|e| e.to_string())?;
        let sur = |e: calib::surrogate::Error| format!("{}: {e}", out.display());
        model.save(&out).map_err(sur)?;
        calib::surrogate::write_report(&report, &out).map_err(sur)?;
        scenes
            .write(&out)
            .map_err(|e| format!("{}: {e}", out.display()))?;
        let json = serde_json::to_string(&report).map_err(|e| e.to_string())?;
        Ok::<_, String>((json, report.table()))
    })?;
    result.map_err(value_err)
}

/// The compiled module of the `oocyte` package.
#[pymodule]
fn _oocyte(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(measure_image, m)?)?;
    m.add_function(wrap_pyfunction!(trace_contours, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_experiment, m)?)?;
    m.add_function(wrap_pyfunction!(dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset_size, m)?)?;
    m.add_function(wrap_pyfunction!(train, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
