"""``psrab train --backend ray`` starts Ray before JAX's threads: no "os.fork() was called" warning reaches the user.

Its own module, without ``tests/test_ray.py``'s cluster in this process: the CLI starts a local cluster of its own.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the Ray backend needs the [ray] extra: pip install -e '.[ray]'")


def test_a_ray_run_starts_ray_without_a_fork_after_jax(tmp_path: Path) -> None:
    command = [sys.executable, "-m", "psrab.cli", "train", "es", "reach", "--backend", "ray"]
    command += ["--total-episodes", "40", "--ray-workers", "2", "--runs-dir", str(tmp_path)]
    result = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=600, check=False)
    assert result.returncode == 0, result.stderr
    assert "fork()" not in result.stderr, result.stderr
    assert (tmp_path / "es-reach-none-seed0" / "policy.npz").exists(), sorted(p.name for p in tmp_path.iterdir())
