"""The `oocyte` Python package: results equal to the CLI's files, dict scenes and
experiments, bad input, interruption, the notebook-style example."""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

import oocyte
from conftest import ROOT, cli_binary, fast_scene_text, read_csv

MODEL = ROOT / "models/oocyte-flat"
EXPERIMENT = ROOT / "examples/experiments/oocyte1.csv"


# ---------------------------------------------------------------------------------------
# simulate


def test_simulate_equals_the_files_it_writes(fast_scene: Path, tmp_path: Path):
    out = tmp_path / "out"
    r = oocyte.simulate(fast_scene, out=out)
    csv = read_csv(out / "force.csv")
    for j, key in enumerate(("time_s", "depth_um", "force_nN")):
        assert isinstance(r[key], np.ndarray) and r[key].dtype == np.float64
        assert np.max(np.abs(r[key] - csv[:, j])) <= 1e-9
    assert r["summary"] == json.loads((out / "summary.json").read_text())
    assert r["summary"]["steps"] > 0 and r["summary"]["dofs"] > 0
    assert set(r["contours"]) == {"outer", "interface"}
    for name, by_time in r["contours"].items():
        for t, pts in by_time.items():
            assert pts.ndim == 2 and pts.shape[1] == 2 and len(pts) > 10
            file = out / f"contour_{name}_t{t:g}.csv"
            assert np.max(np.abs(pts - read_csv(file))) <= 1e-9


def test_simulate_equals_cli_force_csv(fast_scene: Path, tmp_path: Path, cli):
    """The acceptance check: simulate equals `oocyte simulate`'s force.csv to 1e-9."""
    r = oocyte.simulate(fast_scene)
    p = cli("simulate", str(fast_scene), "--out", str(tmp_path / "cli"))
    assert p.returncode == 0, p.stderr
    csv = read_csv(tmp_path / "cli/force.csv")
    assert len(csv) == len(r["force_nN"]) > 10
    diff = max(
        np.max(np.abs(r[k] - csv[:, j]))
        for j, k in enumerate(("time_s", "depth_um", "force_nN"))
    )
    print(f"max |simulate - CLI force.csv| = {diff:.3e}")
    assert diff <= 1e-9
    cli_summary = json.loads((tmp_path / "cli/summary.json").read_text())
    for k in ("dofs", "steps", "newton_iterations", "elements"):
        assert r["summary"][k] == cli_summary[k]


def test_dict_scene_equals_file_scene(fast_scene: Path, fast_scene_dict: dict):
    a = oocyte.simulate(fast_scene)
    b = oocyte.simulate(fast_scene_dict)
    for k in ("time_s", "depth_um", "force_nN"):
        np.testing.assert_array_equal(a[k], b[k])
    # numpy numbers and None (= the default) are accepted in dicts
    d = dict(fast_scene_dict)
    d["protocol"] = {**d["protocol"], "depth_um": np.float64(10.0), "hold_s": None}
    d["output"] = {"contours_at_s": np.array([10.0])}
    c = oocyte.simulate(d)
    assert c["time_s"][-1] == pytest.approx(10.0)  # hold_s defaults to 0 s
    assert list(c["contours"]["outer"]) == [10.0]


def test_threads_give_the_same_force(fast_scene: Path):
    a = oocyte.simulate(fast_scene)
    b = oocyte.simulate(fast_scene, threads=2)
    assert np.max(np.abs(a["force_nN"] - b["force_nN"])) <= 1e-9 * max(1.0, a["force_nN"].max())


# ---------------------------------------------------------------------------------------
# bad input


def one_line_value_error(call, *needles: str) -> str:
    with pytest.raises(ValueError) as e:
        call()
    msg = str(e.value)
    assert "\n" not in msg, msg
    for n in needles:
        assert n in msg, msg
    return msg


def test_bad_scenes_raise_one_line_value_errors(fast_scene_dict: dict, tmp_path: Path):
    d = json.loads(json.dumps(fast_scene_dict))
    d["protocol"]["rate_um_per_s"] = 0.0
    one_line_value_error(lambda: oocyte.simulate(d), "protocol.rate_um_per_s = 0")
    d = json.loads(json.dumps(fast_scene_dict))
    d["protocol"]["foo"] = 1
    one_line_value_error(lambda: oocyte.simulate(d), "unknown field `foo`")
    d = json.loads(json.dumps(fast_scene_dict))
    d["indenter"]["radius_um"] = 5.0
    one_line_value_error(lambda: oocyte.simulate(d), 'only kind = "sphere" takes a radius')
    d = json.loads(json.dumps(fast_scene_dict))
    d["geometry"]["radius_um"] = object()
    one_line_value_error(lambda: oocyte.simulate(d), "geometry.radius_um")
    one_line_value_error(lambda: oocyte.simulate(tmp_path / "missing.toml"), "missing.toml", "cannot read")
    one_line_value_error(lambda: oocyte.simulate(42), "neither a path nor a dict")
    one_line_value_error(lambda: oocyte.simulate(fast_scene_dict, threads=0), "threads")


def test_bad_scene_file_message_is_the_clis(tmp_path: Path, cli):
    bad = tmp_path / "bad.toml"
    bad.write_text(fast_scene_text().replace("[indenter]\n", "[indenter]\nradius_um = 5.0\n"))
    msg = one_line_value_error(lambda: oocyte.simulate(bad), "bad.toml")
    p = cli("simulate", str(bad), "--out", str(tmp_path / "o"))
    assert p.returncode != 0
    assert p.stderr.strip() == f"error: {msg}"
    assert not (tmp_path / "o").exists()


def test_failing_simulation_raises_runtime_error(fast_scene_dict: dict):
    """A 1 um sphere pressed 10 um into a coarse mesh: the solver gives up (or the tip
    passes through the surface), a RuntimeError with one line."""
    d = json.loads(json.dumps(fast_scene_dict))
    d["indenter"] = {"kind": "sphere", "radius_um": 1.0}
    d["protocol"].update(hold_s=0.0)
    d["output"] = {}
    with pytest.raises(RuntimeError) as e:
        oocyte.simulate(d)
    assert "\n" not in str(e.value) and str(e.value)


# ---------------------------------------------------------------------------------------
# interruption


def test_ctrl_c_interrupts_a_long_simulation(fast_scene_dict: dict, sigint_raises):
    # several seconds on the reference mesh (the abandoned worker finishes it meanwhile)
    long = json.loads(json.dumps(fast_scene_dict))
    long["mesh"] = {"preset": "reference"}
    long["protocol"].update(hold_s=60.0)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        oocyte.simulate(long)
    waited = time.monotonic() - t0
    timer.join()
    assert waited < 2.5, f"KeyboardInterrupt after {waited:.2f} s"
    # the interpreter (and the engine) are fine afterwards
    r = oocyte.simulate(fast_scene_dict)
    assert r["force_nN"].max() > 0


# ---------------------------------------------------------------------------------------
# measure


def ring(width=240, height=230, cx=120.3, cy=110.6, ro=90.0, ri=70.0, depth=0.0) -> np.ndarray:
    """The CLI test's blurred-edge ring: background 200, zona 110, cytoplasm 150 (uint8);
    pressed ``depth`` px by a flat punch from the top (all above the line ``depth`` px below
    the top pole is background)."""
    sub = (np.arange(4) + 0.5) / 4.0 - 0.5
    y, x = np.mgrid[0:height, 0:width].astype(float)
    acc = np.zeros((height, width))
    for j in sub:
        for i in sub:
            d = np.hypot(x + i - cx, y + j - cy)
            outside = (d > ro) | (y + j < cy - ro + depth)
            acc += np.where(outside, 200.0, np.where(d > ri, 110.0, 150.0))
    return np.round(acc / 16.0).astype(np.uint8)


def write_png(path: Path, img: np.ndarray) -> None:
    """An 8-bit grayscale PNG (no imaging library needed)."""
    h, w = img.shape
    raw = b"".join(b"\x00" + img[r].tobytes() for r in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def test_measure_array_and_file_agree(tmp_path: Path):
    img = ring()
    m = oocyte.measure(img, pixel_size_um=0.5)
    assert abs(m["outer_radius_um"] - 45.0) < 0.25
    assert abs(m["zona_thickness_um"] - 10.0) < 0.5
    png = tmp_path / "cell.png"
    write_png(png, img)
    assert oocyte.measure(png, pixel_size_um=0.5) == m
    assert oocyte.measure(str(png), pixel_size_um=0.5) == m
    f = oocyte.measure(img.astype(np.float64) / 255.0, pixel_size_um=0.5)
    assert abs(f["outer_radius_um"] - m["outer_radius_um"]) < 0.05
    assert oocyte.measure(img.astype(np.uint16) * 257, pixel_size_um=0.5) == m


def test_measure_equals_cli(tmp_path: Path, cli):
    png = tmp_path / "cell.png"
    write_png(png, ring())
    p = cli("measure", str(png), "--pixel-size-um", "0.5")
    assert p.returncode == 0, p.stderr
    assert oocyte.measure(png, pixel_size_um=0.5) == json.loads(p.stdout)


def test_measure_traces_deformed_contours_as_the_cli(tmp_path: Path, cli):
    free, pressed = tmp_path / "free.png", tmp_path / "pressed.png"
    write_png(free, ring())
    write_png(pressed, ring(depth=14.0))
    m = oocyte.measure(free, pixel_size_um=0.5, deformed={10.0: pressed}, out=tmp_path / "py")
    (written,) = m.pop("contour_files")
    assert Path(written) == tmp_path / "py" / "contour_outer_t10.csv"
    assert m == oocyte.measure(free, pixel_size_um=0.5)
    rows = np.loadtxt(written, delimiter=",", skiprows=1)
    # the top pole 14 px = 7 um down from the free one (45 um), flat under the punch
    assert abs(rows[0, 1] - (45.0 - 7.0)) < 0.5, rows[:3]
    p = cli("measure", str(free), "--pixel-size-um", "0.5", "--deformed", f"{pressed}@10",
            "--out", str(tmp_path / "cli"))
    assert p.returncode == 0, p.stderr
    assert Path(written).read_text() == (tmp_path / "cli" / "contour_outer_t10.csv").read_text()
    for bad, text in [
        (dict(deformed={10.0: pressed}), "go together"),
        (dict(out=tmp_path / "x"), "go together"),
        (dict(deformed={-1.0: pressed}, out=tmp_path / "x"), "time since contact"),
        (dict(deformed={10.0: tmp_path / "none.png"}, out=tmp_path / "x"), "none.png"),
    ]:
        one_line_value_error(lambda: oocyte.measure(free, pixel_size_um=0.5, **bad), text)
    assert not (tmp_path / "x").exists()
    one_line_value_error(
        lambda: oocyte.measure(ring(), pixel_size_um=0.5, deformed={1.0: pressed}, out=tmp_path / "x"),
        "image file",
    )


def test_measure_bad_input(tmp_path: Path):
    one_line_value_error(lambda: oocyte.measure(ring(), pixel_size_um=-1.0), "pixel_size_um")
    one_line_value_error(lambda: oocyte.measure(np.zeros((3, 4, 5)), pixel_size_um=1.0), "2-D")
    one_line_value_error(lambda: oocyte.measure(tmp_path / "none.png", pixel_size_um=1.0), "none.png")
    one_line_value_error(lambda: oocyte.measure(np.full((64, 64), 7, np.uint8), pixel_size_um=1.0))


# ---------------------------------------------------------------------------------------
# calibrate

TIMINGS = ("surrogate_seconds", "refinement_seconds")


def comparable(cal: dict) -> dict:
    c = json.loads(json.dumps({k: v for k, v in cal.items() if k != "posterior_samples"}))
    for k in TIMINGS:
        c["diagnostics"].pop(k, None)
    return c


def experiment_dict(csv: Path) -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    data = np.loadtxt(csv, delimiter=",", comments="#", skiprows=2)
    header = [l for l in csv.read_text().splitlines() if not l.startswith("#")][0].split(",")
    d = {"name": csv.stem, **{h: data[:, j] for j, h in enumerate(header)}}
    side = csv.with_suffix(".toml")
    if side.exists():
        d.update(tomllib.loads(side.read_text()))
    return d


@pytest.fixture(scope="module")
def surrogate_cal() -> dict:
    return oocyte.calibrate(EXPERIMENT, model=MODEL, surrogate_only=True)


def test_calibrate_surrogate_only_equals_cli(surrogate_cal: dict, tmp_path: Path, cli):
    p = cli("calibrate", str(EXPERIMENT), "--model", str(MODEL), "--out", str(tmp_path / "c"), "--surrogate-only")
    assert p.returncode == 0, p.stderr
    ref = json.loads((tmp_path / "c/calibration.json").read_text())
    assert comparable(surrogate_cal) == comparable(ref)


def test_calibrate_dict_of_arrays_equals_file(surrogate_cal: dict):
    d = experiment_dict(EXPERIMENT)
    cal = oocyte.calibrate(d, model=MODEL, surrogate_only=True)
    assert comparable(cal) == comparable(surrogate_cal)


def test_posterior_samples_are_arrays(surrogate_cal: dict):
    s = surrogate_cal["posterior_samples"]
    assert set(s) == set(surrogate_cal["parameters"])
    for name, v in s.items():
        assert isinstance(v, np.ndarray) and v.shape == (2000,)
        q = surrogate_cal["posterior"][name]
        assert q["q05"] - 1e-9 <= np.median(v) <= q["q95"] + 1e-9
        # the draws follow the marginal calibration.json summarises: the fraction of draws
        # below q05, the median and q95 is 5 %, 50 %, 95 % (3 standard errors of 2000 draws)
        for level, key in ((0.05, "q05"), (0.5, "median"), (0.95, "q95")):
            frac = np.mean(v <= q[key])
            assert abs(frac - level) < 3 * np.sqrt(level * (1 - level) / len(v)) + 1e-3, (name, key, frac)
    fixed = oocyte.calibrate(EXPERIMENT, model=MODEL, surrogate_only=True, fix={"kappa_z": 40.0}, samples=50)
    assert np.all(fixed["posterior_samples"]["kappa_z"] == 40.0)
    assert fixed["fixed"] == {"kappa_z": 40.0}


SPHERE_MODEL = ROOT / "models/sphere-contours"
SPHERE_SCENE = ROOT / "examples/datasets/sphere61.toml"


def test_calibrate_reads_contours_as_the_cli_does(tmp_path: Path, cli):
    """A sphere pressed to its radius (G = kappa = 1 kPa): the contours simulate returns, or
    the folder it writes, feed the contour model exactly as `oocyte calibrate --contours`;
    without them the model says which file it needs."""
    sim = oocyte.simulate(SPHERE_SCENE, out=tmp_path / "sim")
    force = tmp_path / "sim/force.csv"
    by_dict = oocyte.calibrate(force, model=SPHERE_MODEL, indenter="sharp", contours=sim["contours"],
                               surrogate_only=True, samples=0)
    by_dir = oocyte.calibrate(force, model=SPHERE_MODEL, indenter="sharp", contours=tmp_path / "sim",
                              surrogate_only=True, samples=0)
    p = cli("calibrate", str(force), "--model", str(SPHERE_MODEL), "--indenter", "sharp", "--contours",
            str(tmp_path / "sim"), "--surrogate-only", "--out", str(tmp_path / "c"))
    assert p.returncode == 0, p.stderr
    ref = json.loads((tmp_path / "c/calibration.json").read_text())
    assert comparable(by_dir) == comparable(ref)
    assert by_dict["posterior"] == by_dir["posterior"]
    for name in ("G", "kappa"):
        q = by_dir["posterior"][name]
        assert q["q05"] <= 1.0 <= q["q95"], (name, q)
    assert abs(by_dir["parameters"]["G"] - 1.0) < 0.1, by_dir["parameters"]
    one_line_value_error(
        lambda: oocyte.calibrate(force, model=SPHERE_MODEL, indenter="sharp", surrogate_only=True),
        "contour_outer_t10.csv", "--contours",
    )


def test_calibrate_bad_input(tmp_path: Path):
    one_line_value_error(
        lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, contours={"outer": np.zeros((3, 2))}),
        "contours['outer']", "time_s",
    )
    one_line_value_error(
        lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, contours={"outer": {10.0: np.zeros((2, 2))}}),
        "contours['outer'][10.0]", "n >= 3",
    )
    one_line_value_error(
        lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, contours=tmp_path, surrogate_only=True),
        "no contour_<name>_t<time>.csv",
    )
    one_line_value_error(lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, fix={"nope": 1.0}, surrogate_only=True), "nope")
    one_line_value_error(lambda: oocyte.calibrate(EXPERIMENT, model=tmp_path, surrogate_only=True))
    one_line_value_error(lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, mesh="coarse"), "mesh coarse")
    one_line_value_error(
        lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, contour_noise_um=-0.3), "--contour-noise-um", "[0, 10] um",
    )
    one_line_value_error(
        lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, drift_prior=-0.001), "--drift-prior", "[0, 0.1]",
    )
    one_line_value_error(lambda: oocyte.calibrate({"time_s": [0, 1]}, model=MODEL), "depth_um")
    d = experiment_dict(EXPERIMENT)
    d["time_s"] = d["time_s"].copy()
    d["time_s"][5] = d["time_s"][4]
    one_line_value_error(lambda: oocyte.calibrate(d, model=MODEL), "oocyte1:7:", "strictly increasing")
    d = experiment_dict(EXPERIMENT)
    d["force_nN"] = d["force_nN"] * 1e-9  # newtons
    one_line_value_error(lambda: oocyte.calibrate(d, model=MODEL), "nanonewtons")
    d = experiment_dict(EXPERIMENT)
    d["colour"] = "blue"
    one_line_value_error(lambda: oocyte.calibrate(d, model=MODEL), "colour")
    one_line_value_error(lambda: oocyte.calibrate(EXPERIMENT, model=MODEL, indenter="round"), "indenter")


# ---------------------------------------------------------------------------------------
# dataset, train


def test_dataset_runs_with_progress(tmp_path: Path, capsys):
    spec = tmp_path / "tiny.toml"
    spec.write_text((ROOT / "examples/datasets/oocyte_flat_fast.toml").read_text())
    s = oocyte.dataset(spec, out=tmp_path / "set", samples=2, threads=2)
    assert s["ran"] == 2 and s["ok"] + s["failed"] == 2
    lines = (tmp_path / "set/samples.jsonl").read_text().splitlines()
    assert len(lines) == 2
    assert "dataset" in capsys.readouterr().err  # the progress display
    again = oocyte.dataset(spec, out=tmp_path / "set", samples=2, resume=True, progress=False)
    assert again["skipped"] == 2 and again["ran"] == 0


def test_ctrl_c_stops_a_dataset_run(tmp_path: Path, sigint_raises):
    """An interrupted dataset run starts no further samples; resume continues it."""
    spec = tmp_path / "tiny.toml"
    spec.write_text((ROOT / "examples/datasets/oocyte_flat_fast.toml").read_text())
    out = tmp_path / "set"
    timer = threading.Timer(1.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    t0 = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        oocyte.dataset(spec, out=out, samples=40, threads=1, progress=False)
    assert time.monotonic() - t0 < 3.5
    timer.join()
    jsonl = out / "samples.jsonl"
    # the sample in flight finishes (a few seconds at most), then nothing more
    deadline = time.monotonic() + 30
    n = -1
    while time.monotonic() < deadline:
        time.sleep(3.0)
        m = len(jsonl.read_text().splitlines()) if jsonl.exists() else 0
        if m == n:
            break
        n = m
    assert n < 40
    again = oocyte.dataset(spec, out=out, samples=n + 1, resume=True, progress=False)
    assert again["skipped"] == n and again["ran"] == 1


def test_dataset_and_train_bad_input(tmp_path: Path):
    one_line_value_error(lambda: oocyte.dataset(tmp_path / "none.toml", out=tmp_path / "o"), "none.toml")
    spec = tmp_path / "tiny.toml"
    spec.write_text((ROOT / "examples/datasets/oocyte_flat_fast.toml").read_text())
    one_line_value_error(lambda: oocyte.dataset(spec, out=tmp_path / "o", shard="3/2"), "3/2")
    # a spec that could only fail (a parameter no template has) is refused, writing nothing
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'templates = ["flat:fast"]\ncount = 4\n[[space.parameters]]\n'
        'name = "g_zz"\nlow = 0.5\nhigh = 2.0\nscale = "log"\n'
    )
    one_line_value_error(
        lambda: oocyte.dataset(bad, out=tmp_path / "never", progress=False), "unknown parameter `g_zz`"
    )
    assert not (tmp_path / "never").exists()
    one_line_value_error(lambda: oocyte.train(tmp_path, out=tmp_path / "m", preset="huge"), "preset huge")
    one_line_value_error(lambda: oocyte.train(tmp_path / "nothing", out=tmp_path / "m", progress=False), "nothing")


# ---------------------------------------------------------------------------------------
# the notebook-style example


def test_example_runs_end_to_end(tmp_path: Path):
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples/python/calibrate_oocyte.py")],
        capture_output=True, text=True, timeout=900, cwd=tmp_path,
    )
    assert p.returncode == 0, p.stdout + p.stderr
    assert "g_zs" in p.stdout and "90 %" in p.stdout


def test_calibrate_refined_equals_cli(tmp_path: Path, cli):
    """A short finite element refinement (one parameter, a small budget, a wider drift
    prior than the default): the same calibration.json as the CLI's, timings aside."""
    cal = oocyte.calibrate(EXPERIMENT, model=MODEL, refine=["g_zs"], max_simulations=8, drift_prior=0.001)
    p = cli(
        "calibrate", str(EXPERIMENT), "--model", str(MODEL), "--out", str(tmp_path / "c"),
        "--refine", "g_zs", "--max-simulations", "8", "--drift-prior", "0.001",
    )
    assert p.returncode == 0, p.stderr
    ref = json.loads((tmp_path / "c/calibration.json").read_text())
    assert cal["refined"] == ["g_zs"] and cal["diagnostics"]["simulations"] > 1
    assert comparable(cal) == comparable(ref)
    s = cal["posterior_samples"]["g_zs"]
    assert s.std() > 0 and np.all(cal["posterior_samples"]["kappa_z"] == cal["parameters"]["kappa_z"])
