"""What a run was trained with, recorded in its folder as ``environment.json`` beside ``config.json``.

The same configuration and seed give bit-identical runs on one machine and one set of package versions; another
CPU or another version of a numerical package may move the floats (issue 25: a run's step-0 validation L1 differed
at 1e-11 between two machines). So every call of :func:`psrab.run.train.train` that trains a run adds a session:
the training episodes it started from, when, the Python version, the platform, the CPU and the versions of the
packages behind the numbers. A run that starts over (no checkpoint yet) starts the file over.

``environment.json``::

    {"sessions": [{"episodes_at_start": 0, "started": "2026-12-17T10:00:00+00:00", "python": "3.11.7",
                   "platform": "Linux-...", "machine": "x86_64", "processor": "", "cpu_model": "AMD EPYC",
                   "cpu_count": 2, "jax_backend": "cpu", "packages": {"mujoco": "4.1.0", ...}}, ...]}

``processor`` is ``platform.processor()`` (often empty on Linux); ``cpu_model`` is /proc/cpuinfo's first
``model name`` where it exists, else ``processor``. A package that is not installed is recorded as null.
"""

from __future__ import annotations

import datetime
import importlib.metadata
import json
import os
import platform
from pathlib import Path
from typing import Any

import jax

ENVIRONMENT_FILE = "environment.json"
PACKAGES = ("mujoco", "jax", "jaxlib", "numpy", "gymnasium", "optax", "psrab")
"""The packages whose versions a run records: the simulator, the learners' numerics, the env API and psrab."""


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo's ``model name`` on Linux, else ``platform.processor()``)."""
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name":
                return value.strip()
    return platform.processor()


def package_version(name: str) -> str | None:
    """The installed version of distribution ``name`` (None where it is not installed)."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def environment_session(episodes_at_start: int) -> dict[str, Any]:
    """This process's environment as one session of ``environment.json``, starting at ``episodes_at_start``."""
    return {
        "episodes_at_start": episodes_at_start,
        "started": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "cpu_model": cpu_model(),
        "cpu_count": os.cpu_count(),
        "jax_backend": jax.default_backend(),
        "packages": {name: package_version(name) for name in PACKAGES},
    }


def record_environment(run_dir: str | Path, episodes_at_start: int, continued: bool) -> Path:
    """Add this process's session to ``run_dir/environment.json`` (``continued``: the run goes on from a checkpoint;
    else the file starts over); return the file's path."""
    path = Path(run_dir) / ENVIRONMENT_FILE
    sessions = json.loads(path.read_text())["sessions"] if continued and path.is_file() else []
    sessions.append(environment_session(episodes_at_start))
    path.write_text(json.dumps({"sessions": sessions}, indent=2))
    return path
