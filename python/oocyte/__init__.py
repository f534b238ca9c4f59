"""Mechanical profiling of cells by indentation, from Python.

The engine is the Rust workspace's ``calib`` crate, the same code as the ``oocyte``
command-line tool; these functions take and return plain Python values and numpy arrays,
named as the CLI's commands and flags.

Units everywhere: length um, time s, stress and moduli kPa, force nN, rates 1/s.

Errors: bad input raises ``ValueError``, a simulation that fails ``RuntimeError``, an output
that cannot be written ``OSError``; each with the CLI's one-line message. Long calls release
the GIL and stop at Ctrl-C (``KeyboardInterrupt``).
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

# candle (the networks' tensors) reads RAYON_NUM_THREADS at every matrix product and, when it
# is unset, the CPU topology from /proc each time: about a quarter of a training's wall time.
# Set it, before the native module starts a thread, to what rayon would use anyway.
if "RAYON_NUM_THREADS" not in os.environ:
    _cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    os.environ["RAYON_NUM_THREADS"] = str(_cores or 1)

from . import _oocyte  # noqa: E402

__all__ = ["simulate", "calibrate", "measure", "dataset", "train", "__version__"]
__version__: str = _oocyte.__version__

PathLike = Union[str, "os.PathLike[str]"]

#: Mesh presets of the finite element model (``--mesh``, ``--sharp-mesh``).
MESH_PRESETS = ("fast", "balanced", "reference")


def _path(value: Any, what: str) -> Optional[str]:
    """``value`` as a path string if it is one (str or os.PathLike), else None."""
    if isinstance(value, (str, os.PathLike)):
        return os.fspath(value)
    return None


def _floats(value: Any, what: str) -> List[float]:
    """A 1-D array-like of numbers as a list of floats (ValueError otherwise)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{what}: not an array of numbers ({e})") from None
    if arr.ndim != 1:
        raise ValueError(f"{what}: expected a 1-D array, got shape {arr.shape}")
    return arr.tolist()


# ---------------------------------------------------------------------------------------
# simulate


def simulate(
    scene: Union[PathLike, Mapping[str, Any]],
    *,
    threads: int = 1,
    out: Optional[PathLike] = None,
) -> Dict[str, Any]:
    """Simulate an indentation scene (``oocyte simulate SCENE``).

    Parameters
    ----------
    scene:
        A scene file (TOML, ``docs/scene.md``) or a dict shaped like it, e.g.
        ``{"geometry": {"kind": "oocyte", "radius_um": 75.0, ...}, "material": [...], ...}``.
        ``None`` values are left out (the key's default).
    threads:
        Threads of the element loop (``--threads``, default 1).
    out:
        Optional output directory: also writes the CLI's files there (``force.csv``,
        ``summary.json``, contours, VTK when asked).

    Returns
    -------
    dict with
        ``time_s`` (s), ``depth_um`` (indenter travel beyond first contact, um) and
        ``force_nN`` (indentation force, nN): numpy arrays, one row per sample from t = 0,
        exactly the values of ``force.csv``;
        ``summary``: the dict of ``summary.json`` (dofs, steps, Newton iterations, timings in
        s, contact exactness in um and nN, ...);
        ``contours``: ``{name: {time_s: (n, 2) array of deformed (r_um, z_um)}}`` for the
        scene's ``output.contours_at_s`` (names ``outer``, ``interface``).

    Raises
    ------
    ValueError
        The scene is invalid (message as the CLI's, naming ``section.key``).
    RuntimeError
        The simulation failed (the solver's one-line message).
    """
    if not isinstance(threads, int) or isinstance(threads, bool) or threads < 1:
        raise ValueError(f"threads = {threads!r}: use a positive integer")
    path = _path(scene, "scene")
    if path is None and not isinstance(scene, Mapping):
        raise ValueError(
            f"scene: a {type(scene).__name__} is neither a path nor a dict shaped like the scene TOML"
        )
    (t, d, f), summary, contours = _oocyte.simulate(
        path, None if path is not None else dict(scene), threads, _path(out, "out")
    )
    shapes: Dict[str, Dict[float, np.ndarray]] = {}
    for name, time_s, points in contours:
        shapes.setdefault(name, {})[time_s] = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    return {
        "time_s": np.asarray(t, dtype=np.float64),
        "depth_um": np.asarray(d, dtype=np.float64),
        "force_nN": np.asarray(f, dtype=np.float64),
        "summary": json.loads(summary),
        "contours": shapes,
    }


# ---------------------------------------------------------------------------------------
# measure


def measure(
    image: Union[PathLike, np.ndarray],
    *,
    pixel_size_um: float,
    deformed: Optional[Dict[float, PathLike]] = None,
    out: Optional[PathLike] = None,
) -> Dict[str, Any]:
    """Measure a free oocyte in a bright-field image (``oocyte measure IMAGE``).

    Parameters
    ----------
    image:
        A grayscale image file (8- or 16-bit PNG or TIFF), or a 2-D numpy array (rows = y,
        down; columns = x, right): ``uint8`` or ``uint16`` read as those files are, floats
        as gray levels in [0, 1].
    pixel_size_um:
        Pixel size, um per pixel.
    deformed:
        Images of the same cell while indented, by their time since contact (s):
        ``{10.0: "pressed.png"}`` (``--deformed pressed.png@10``). The outer outline of each
        is traced about the free cell's centre and written to ``out`` as
        ``contour_outer_t<time>.csv``, the file ``calibrate(..., contours=out)`` reads. The
        free cell's ``image`` must then be a file.
    out:
        The folder of those contour files (needed with ``deformed``, refused without).

    Returns
    -------
    dict
        What ``oocyte measure`` prints: ``outer_radius_um``, ``inner_radius_um``,
        ``zona_thickness_um`` (um), ``center_px`` ([x, y], pixel centres at integers) and
        ``rms_residual_px``, among others; with ``deformed``, also ``contour_files``, the
        paths written.

    Raises
    ------
    ValueError
        Unreadable image, bad pixel size, no oocyte found, or ``deformed`` and ``out`` not
        given together.
    OSError
        A contour file cannot be written.
    """
    p = float(pixel_size_um)
    if (deformed is None) != (out is None):
        raise ValueError(
            "deformed and out go together: give the deformed images by time and the folder "
            "of their contour files"
        )
    if deformed is not None:
        free = _path(image, "image")
        if free is None:
            raise ValueError("image: with deformed, give the free cell as an image file")
        if not isinstance(deformed, dict) or not deformed:
            raise ValueError("deformed: give a dict {time_s: image file}, e.g. {10.0: 'pressed.png'}")
        pairs = []
        for t, img in deformed.items():
            path = _path(img, "deformed image")
            if path is None:
                raise ValueError(f"deformed[{t}]: give an image file")
            pairs.append((path, float(t)))
        text, files = _oocyte.trace_contours(free, p, pairs, os.fspath(out))
        result = json.loads(text)
        result["contour_files"] = files
        return result
    path = _path(image, "image")
    if path is not None:
        return json.loads(_oocyte.measure_image(path, None, p))
    arr = np.asarray(image)
    if arr.ndim != 2:
        raise ValueError(f"image: expected a 2-D grayscale array, got shape {arr.shape}")
    if arr.dtype == np.uint8:
        raw, dtype = np.ascontiguousarray(arr).tobytes(), "u8"
    elif arr.dtype == np.uint16:
        raw, dtype = np.ascontiguousarray(arr, dtype="<u2").tobytes(), "u16"
    elif np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.bool_):
        raw, dtype = np.ascontiguousarray(arr, dtype="<f4").tobytes(), "f32"
    else:
        raise ValueError(f"image: dtype {arr.dtype}: use uint8, uint16 or float (0 to 1)")
    h, w = arr.shape
    return json.loads(_oocyte.measure_image(None, (raw, w, h, dtype), p))


# ---------------------------------------------------------------------------------------
# calibrate

_COLUMNS = ("time_s", "force_nN")


def _curve(value: Any, what: str) -> Tuple[Optional[str], Optional[tuple], Dict[str, Any]]:
    """A curve argument: (path, columns, metadata) from a path or a dict of arrays."""
    path = _path(value, what)
    if path is not None:
        return path, None, {}
    if not isinstance(value, Mapping):
        raise ValueError(
            f"{what}: a {type(value).__name__} is neither a CSV path nor a dict of arrays"
            " (time_s, depth_um or position_um, force_nN)"
        )
    d = dict(value)
    missing = [k for k in _COLUMNS if k not in d]
    has_depth, has_pos = "depth_um" in d, "position_um" in d
    if missing or has_depth == has_pos:
        raise ValueError(
            f"{what}: needs arrays time_s, force_nN and one of depth_um (beyond contact) or"
            f" position_um (raw indenter position); got keys {sorted(d)}"
        )
    second = "position_um" if has_pos else "depth_um"
    cols = (
        _floats(d.pop("time_s"), f"{what}.time_s"),
        _floats(d.pop(second), f"{what}.{second}"),
        _floats(d.pop("force_nN"), f"{what}.force_nN"),
        has_pos,
    )
    return None, cols, d


def calibrate(
    experiment: Union[PathLike, Mapping[str, Any]],
    *,
    model: PathLike,
    sharp: Union[None, PathLike, Mapping[str, Any]] = None,
    contours: Union[None, PathLike, Mapping[str, Mapping[float, Any]]] = None,
    contour_noise_um: Optional[float] = None,
    contours_surrogate_only: bool = False,
    fix: Optional[Mapping[str, float]] = None,
    surrogate_only: bool = False,
    refine: Optional[Sequence[str]] = None,
    radius_um: Optional[float] = None,
    zona_thickness_um: Optional[float] = None,
    indenter: Optional[str] = None,
    image: Optional[PathLike] = None,
    pixel_size_um: Optional[float] = None,
    mesh: str = "fast",
    sharp_mesh: str = "fast",
    max_simulations: Optional[int] = None,
    drift_prior: Optional[float] = None,
    samples: int = 2000,
    seed: int = 0,
) -> Dict[str, Any]:
    """Calibrate an experiment (``oocyte calibrate EXPERIMENT --model MODEL_DIR``).

    The surrogate network's posterior over every parameter, then a maximum a posteriori fit
    of the finite element model with that posterior as the prior (``docs/calibration.md``).

    Parameters
    ----------
    experiment:
        A CSV file (``time_s,depth_um,force_nN`` or ``time_s,position_um,force_nN``, with its
        sidecar ``<name>.toml`` if any), or a dict with arrays ``time_s`` (s), ``depth_um``
        (travel beyond first contact, um; < 0 before contact) or ``position_um`` (raw
        indenter position, um), ``force_nN`` (nN), optionally ``name`` and the sidecar's
        keys: ``radius_um``, ``zona_thickness_um`` (um), ``indenter`` (``"flat"`` or
        ``"sharp"``), protocol overrides ``depth_um`` (um), ``rate_um_per_s`` (um/s),
        ``hold_s`` (s), and ``truth`` (``{name: value}``, synthetic data). Cleaned exactly as
        a file (baseline offset and drift removed, contact found); in messages row ``i``
        (from 0) is line ``i + 2`` of the equivalent CSV file.
    model:
        Trained model directory (e.g. ``models/oocyte-flat``).
    sharp:
        A sharp-indenter curve of the same cell (CSV path or dict of arrays), fitted jointly.
    contours:
        Deformed contours of the main curve, for a model trained with contours (``oocyte
        train --contours``): a folder of ``contour_<name>_t<time>.csv`` files as ``oocyte
        simulate`` writes them (``--contours DIR``), or ``{name: {time_s: (n, 2) array of
        (r_um, z_um)}}``, the shape ``simulate`` returns (the cell's centre at the origin,
        from the top pole, time since contact). The finite element refinement fits them with
        the force, whether the model reads them or not.
    contour_noise_um:
        Pixel noise of the contours in the refinement, um (``--contour-noise-um``; default:
        estimated from the contours); the mesh's contour error is added to it.
    contours_surrogate_only:
        Give the contours to the surrogate only; the refinement fits the force alone
        (``--contours-surrogate-only``).
    fix:
        Parameters known beforehand, ``{name: value}`` (``--fix``), in the model's units.
    surrogate_only:
        Skip the finite element refinement (``--surrogate-only``).
    refine:
        Parameters to refine (``--refine``; default: every parameter not fixed).
    radius_um, zona_thickness_um:
        Cell geometry, um (``--radius-um``, ``--zona-thickness-um``; default: the sidecar's,
        else the model's cell, else 75 and 15).
    indenter:
        ``"flat"`` (default) or ``"sharp"``: the indenter of the main curve.
    image, pixel_size_um:
        A bright-field image and its pixel size (um per pixel): geometry measured from it.
    mesh, sharp_mesh:
        Mesh presets of flat and sharp curves: ``"fast"``, ``"balanced"``, ``"reference"``
        (sharp curves are refined under the tip to 0.2 of its radius whatever the preset).
    max_simulations:
        Largest number of simulations of the refinement (default 92 for one curve, 48 for a
        flat + sharp pair).
    drift_prior:
        Standard deviation of the instrument's baseline drift, as a fraction of each curve's
        peak force per second: the prior of the drift nuisance the refinement carries per
        curve (``--drift-prior``; default 0.00029; a drift measured before contact narrows
        it; 0: no drift in the fit).
    samples:
        Number of posterior draws returned in ``posterior_samples`` (0: none).
    seed:
        Seed of those draws.

    Returns
    -------
    dict
        The content of ``calibration.json``: ``parameters`` (estimate per parameter, units in
        ``units``: kPa, 1/s), ``posterior`` (per parameter ``median``, ``q05``, ``q95``,
        ``contraction``), ``noise_nN`` (nN), ``uncertainty``, ``identifiable``,
        ``relative_error``, ``curves`` (``time_s``, ``measured_nn``, ``fitted_nn``... as
        lists), ``diagnostics``, ``notes``; plus ``posterior_samples``: ``{name: array of
        draws}`` of the final posterior (physical units), for corner plots, ArviZ
        (``az.from_dict(posterior={k: v[None] for k, v in ...})``) or sbi's diagnostics.

    Raises
    ------
    ValueError
        Bad experiment, metadata, model or option (the CLI's one-line message).
    RuntimeError
        A simulation of the fit failed.
    """
    contour_dir, contour_list = None, None
    if isinstance(contours, Mapping):
        contour_list = []
        for cname, by_time in contours.items():
            if not isinstance(by_time, Mapping):
                raise ValueError(
                    f"contours[{cname!r}]: give {{time_s: (n, 2) array}}, as simulate returns"
                )
            for t, pts in by_time.items():
                a = np.asarray(pts, dtype=np.float64)
                if a.ndim != 2 or a.shape[1] != 2 or a.shape[0] < 3 or not np.isfinite(a).all():
                    raise ValueError(
                        f"contours[{cname!r}][{t!r}]: an (n, 2) array of finite (r_um, z_um),"
                        f" n >= 3 (got shape {a.shape})"
                    )
                contour_list.append((str(cname), float(t), a.tolist()))
    elif contours is not None:
        contour_dir = _path(contours, "contours")
        if contour_dir is None:
            raise ValueError(
                f"contours: a {type(contours).__name__} is neither a folder nor a dict of contours"
            )
    for flag, value in (("mesh", mesh), ("sharp_mesh", sharp_mesh)):
        if value not in MESH_PRESETS:
            raise ValueError(f'{flag} {value}: use "fast", "balanced" or "reference"')
    if max_simulations is not None and (not isinstance(max_simulations, int) or max_simulations < 1):
        raise ValueError(f"max_simulations {max_simulations!r}: use at least 1")
    if not isinstance(samples, int) or samples < 0:
        raise ValueError(f"samples {samples!r}: use a non-negative integer")
    model_path = _path(model, "model")
    if model_path is None:
        raise ValueError(f"model: a {type(model).__name__} is not a path to a model directory")
    exp_path, exp_cols, meta = _curve(experiment, "experiment")
    name = str(meta.pop("name", "experiment"))
    if "sharp" in meta:
        raise ValueError("experiment: give the sharp curve with sharp=, not as a key of the dict")
    sharp_path, sharp_cols = None, None
    if sharp is not None:
        sharp_path, sharp_cols, extra = _curve(sharp, "sharp")
        if extra:
            raise ValueError(f"sharp: unexpected keys {sorted(extra)} (only the three arrays)")
    fixed = {}
    for k, v in dict(fix or {}).items():
        try:
            fixed[str(k)] = float(v)
        except (TypeError, ValueError):
            raise ValueError(f"fix {k}={v!r}: use name=value with a number") from None
    text, names, draws = _oocyte.calibrate_experiment(
        (exp_path, exp_cols),
        meta or None,
        name,
        (sharp_path, sharp_cols),
        (contour_dir, contour_list),
        model_path,
        fixed,
        None if refine is None else [str(r) for r in refine],
        bool(surrogate_only),
        None if radius_um is None else float(radius_um),
        None if zona_thickness_um is None else float(zona_thickness_um),
        indenter,
        _path(image, "image"),
        None if pixel_size_um is None else float(pixel_size_um),
        mesh,
        sharp_mesh,
        max_simulations,
        None if drift_prior is None else float(drift_prior),
        None if contour_noise_um is None else float(contour_noise_um),
        bool(contours_surrogate_only),
        samples,
        int(seed),
    )
    result = json.loads(text)
    arr = np.asarray(draws, dtype=np.float64).reshape(len(draws), len(names))
    result["posterior_samples"] = {n: arr[:, j].copy() for j, n in enumerate(names)}
    return result


# ---------------------------------------------------------------------------------------
# progress


class _Progress:
    """A progress display: tqdm (``tqdm.auto``: a widget in a notebook, a bar in a terminal)
    when installed, else one plain line on stderr rewritten in place."""

    def __init__(self, total: Optional[int], desc: str, unit: str, enabled: bool) -> None:
        self.total, self.desc, self.unit = total, desc, unit
        self.n, self.start, self.last = 0, time.monotonic(), 0.0
        self.bar = None
        self.enabled = enabled
        if not enabled:
            return
        try:
            from tqdm.auto import tqdm
        except ImportError:
            return
        self.bar = tqdm(total=total, desc=desc, unit=unit)

    def update(self, n: int) -> None:
        """Sets the count to ``n`` (and refreshes the elapsed time)."""
        if not self.enabled:
            return
        if self.bar is not None:
            if n > self.n:
                self.bar.update(n - self.n)
            else:
                self.bar.refresh()
            self.n = n
            return
        self.n = n
        now = time.monotonic()
        if now - self.last < 0.5 and n != self.total:
            return
        self.last = now
        el = now - self.start
        count = f"{n}/{self.total} {self.unit}" if self.total is not None else f"{n} {self.unit}"
        sys.stderr.write(f"\r{self.desc}: {count}, {el:.0f} s")
        sys.stderr.flush()

    def close(self) -> None:
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.close()
        else:
            sys.stderr.write("\n")
            sys.stderr.flush()


def _count_lines(path: Path) -> int:
    try:
        with open(path, "rb") as f:
            return sum(chunk.count(b"\n") for chunk in iter(lambda: f.read(1 << 20), b""))
    except OSError:
        return 0


class _LineCounter:
    """Counts the lines appended to a file since it was created, reading only what is new."""

    def __init__(self, path: Path) -> None:
        self.path, self.offset, self.lines = path, 0, 0
        try:
            self.offset = path.stat().st_size
        except OSError:
            pass

    def __call__(self) -> int:
        try:
            with open(self.path, "rb") as f:
                f.seek(self.offset)
                data = f.read()
        except OSError:
            return self.lines
        self.offset += len(data)
        self.lines += data.count(b"\n")
        return self.lines


# ---------------------------------------------------------------------------------------
# dataset, train


def dataset(
    spec: PathLike,
    *,
    out: PathLike,
    samples: Optional[int] = None,
    shard: Optional[str] = None,
    resume: bool = False,
    threads: Optional[int] = None,
    progress: bool = True,
) -> Dict[str, Any]:
    """Generate a training set (``oocyte dataset SPEC --out DIR``).

    Samples the spec's parameter space and simulates each point on each scene template,
    appending one JSON line per sample to ``out/samples.jsonl``.

    Parameters
    ----------
    spec:
        Dataset spec (TOML, e.g. ``examples/datasets/oocyte_flat_fast.toml``).
    out:
        Output directory.
    samples:
        Only the first N samples of the design (``--samples``).
    shard:
        ``"i/n"``: run the ids with ``id % n == i`` (``--shard``).
    resume:
        Skip samples already in ``out/samples.jsonl`` (``--resume``).
    threads:
        Simulations in parallel (``--threads``; default all cores).
    progress:
        Show a progress bar (tqdm when installed, else a line on stderr).

    Returns
    -------
    dict
        The run's summary: ``design``, ``in_shard``, ``skipped``, ``ran``, ``ok``,
        ``failed`` (counts), ``wall_s`` (s), ``per_minute`` (simulations per minute).
    """
    spec_path, out_path = _path(spec, "spec"), _path(out, "out")
    if spec_path is None or out_path is None:
        raise ValueError("dataset: spec and out must be paths")
    if samples is not None and (not isinstance(samples, int) or samples < 1):
        raise ValueError(f"samples {samples!r}: use at least 1")
    _, in_shard = _oocyte.dataset_size(spec_path, samples, shard)
    jsonl = Path(out_path) / "samples.jsonl"
    before = _count_lines(jsonl) if resume else 0
    total = max(in_shard - before, 0) if resume else in_shard
    bar = _Progress(total, "dataset", "samples", progress)
    written = _LineCounter(jsonl)
    try:
        summary = _oocyte.dataset(
            spec_path,
            out_path,
            samples,
            shard,
            bool(resume),
            threads,
            lambda: bar.update(written()),
        )
    finally:
        bar.close()
    return json.loads(summary)


def train(
    dataset: PathLike,
    *,
    out: PathLike,
    preset: str = "default",
    seed: int = 0,
    measurement: str = "default",
    mesh_pairs: Optional[PathLike] = None,
    histories: Optional[Sequence[str]] = None,
    contours: bool = False,
    contour_noise_um: Union[None, float, Sequence[float]] = None,
    pca_components: Optional[int] = None,
    progress: bool = True,
) -> Dict[str, Any]:
    """Train the inverse network on a dataset (``oocyte train DIR --out MODEL_DIR``).

    Writes ``out/model.safetensors``, ``model.json``, ``report.json`` and the
    predicted-vs-true plots.

    Parameters
    ----------
    dataset:
        Dataset directory (with ``samples.jsonl``).
    out:
        Model directory.
    preset:
        ``"default"`` or ``"paper"`` (the paper's architecture).
    seed:
        Seed.
    measurement:
        ``"default"`` (inputs made through the measurement model, as experiments are
        cleaned) or ``"none"`` (clean simulated histories).
    mesh_pairs:
        A set of the same design on a finer mesh (mesh discrepancy of the measurement model).
    histories:
        Histories the network reads (default: all of the set's), e.g. ``["flat:fast"]``.
    contours:
        Also read the set's contours, with the measurement model's pixel noise
        (``--contours``).
    contour_noise_um:
        That pixel noise, um: ``(low, high)`` (a standard deviation per sample drawn
        uniform between them) or one number (default 0-0.6; ``--contour-noise-um``).
    pca_components:
        Whiten the inputs to at most this many principal components (``--pca-components``).
    progress:
        Show a progress display while training (the engine reports no epochs: it shows the
        elapsed time).

    Returns
    -------
    dict
        The training report (``report.json``), with ``table`` the text the CLI prints.
    """
    data_path, out_path = _path(dataset, "dataset"), _path(out, "out")
    if data_path is None or out_path is None:
        raise ValueError("train: dataset and out must be paths")
    if histories is not None:
        histories = [str(h).strip() for h in histories if str(h).strip()]
        if not histories:
            raise ValueError("histories: give history names, e.g. ['flat:fast', 'sharp:fast']")
    noise = None
    if contour_noise_um is not None:
        lo_hi = np.atleast_1d(np.asarray(contour_noise_um, dtype=np.float64))
        if lo_hi.shape not in ((1,), (2,)) or not np.isfinite(lo_hi).all() or lo_hi.min() < 0 or lo_hi[0] > lo_hi[-1]:
            raise ValueError(
                f"contour_noise_um {contour_noise_um!r}: (low, high) or one number, um, finite, >= 0, low <= high"
            )
        noise = [float(lo_hi[0]), float(lo_hi[-1])]
    if pca_components is not None and (not isinstance(pca_components, int) or pca_components < 1):
        raise ValueError(f"pca_components {pca_components!r}: use a positive integer")
    bar = _Progress(None, "train", "s", progress)
    start = time.monotonic()
    try:
        report, table = _oocyte.train(
            data_path,
            out_path,
            preset,
            int(seed),
            measurement,
            _path(mesh_pairs, "mesh_pairs"),
            histories,
            bool(contours),
            noise,
            pca_components,
            lambda: bar.update(int(time.monotonic() - start)),
        )
    finally:
        bar.close()
    result = json.loads(report)
    result["table"] = table
    return result
