"""Shared fixtures of the Python package's tests: the repository, fast scenes, the CLI."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def fast_scene_text(hold_s: float = 5.0) -> str:
    """The shipped flat oocyte scene on the fast mesh with a short hold (about a second)."""
    text = (ROOT / "examples/scenes/oocyte_flat.toml").read_text()
    text = text.replace('preset = "balanced"', 'preset = "fast"')
    return text.replace("hold_s = 50.0", f"hold_s = {hold_s}")


@pytest.fixture
def fast_scene(tmp_path: Path) -> Path:
    p = tmp_path / "fast_flat.toml"
    p.write_text(fast_scene_text())
    return p


@pytest.fixture
def fast_scene_dict() -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+
    return tomllib.loads(fast_scene_text())


def cli_binary() -> Path | None:
    """The `oocyte` CLI: $OOCYTE_BIN, else a binary the workspace's build left in target/."""
    env = os.environ.get("OOCYTE_BIN")
    if env:
        return Path(env)
    for p in (ROOT / "target/debug/oocyte", ROOT / "target/release/oocyte"):
        if p.is_file():
            return p
    found = shutil.which("oocyte")
    return Path(found) if found else None


@pytest.fixture
def sigint_raises():
    """Ctrl-C raises KeyboardInterrupt during the test, whatever the process inherited (a
    shell's background job starts with SIGINT ignored, and Python then installs no handler)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


@pytest.fixture
def cli():
    """Runs the CLI (skips the test when there is none): returns the CompletedProcess."""
    exe = cli_binary()
    if exe is None:
        pytest.skip("no oocyte CLI (set OOCYTE_BIN or build target/debug/oocyte)")

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([str(exe), *args], capture_output=True, text=True, timeout=600)

    return run


def read_csv(path: Path):
    import numpy as np

    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def python() -> str:
    return sys.executable
