"""Rendering on a machine without a display: an offscreen backend is chosen, or the report is written without
its pictures. Each case runs in a fresh interpreter, since MuJoCo reads MUJOCO_GL once, at its import."""

from __future__ import annotations

import os
import subprocess
import sys

from psrab.run.config import BiasConfig, read_run_config, replace
from tests.test_report import finished_run


def run_python(code: str, **env: str) -> subprocess.CompletedProcess:
    """``code`` in a fresh interpreter, without DISPLAY, WAYLAND_DISPLAY, MUJOCO_GL and PYOPENGL_PLATFORM but with
    ``env``."""
    names = ("DISPLAY", "WAYLAND_DISPLAY", "MUJOCO_GL", "PYOPENGL_PLATFORM")
    clean = {key: value for key, value in os.environ.items() if key not in names}
    return subprocess.run(
        [sys.executable, "-c", code], env={**clean, **env}, capture_output=True, text=True, timeout=300, check=True
    )


def test_without_a_display_psrab_picks_an_offscreen_backend_that_renders():
    result = run_python(
        "import os, psrab; from psrab.run.video import rendering_error; "
        "print(os.environ['MUJOCO_GL'], os.environ['PYOPENGL_PLATFORM'], rendering_error())"
    )
    backend, platform, error = result.stdout.split()
    assert backend in ("egl", "osmesa") and platform == backend and error == "None", result.stdout


def test_a_users_choice_is_kept():
    assert run_python("import os, psrab; print(os.environ['MUJOCO_GL'])", MUJOCO_GL="glfw").stdout.strip() == "glfw"


def test_where_nothing_renders_the_report_is_written_and_says_what_it_skipped(tmp_path, make_run):
    raw = tmp_path / "raw"
    for objective in ("none", "reference"):
        run = make_run(objective, objective)
        target = finished_run(raw, replace(read_run_config(run), bias=BiasConfig(objective)), 0.5)
        (run / "policy.npz").rename(target / "policy.npz")
    out = tmp_path / "report"
    code = f"from pathlib import Path; from psrab.report.report import write_report; write_report([{str(raw)!r}], "
    code += f"Path({str(out)!r}))"
    result = run_python(code, MUJOCO_GL="glfw")  # GLFW needs a display: nothing can render
    text = (out / "report.md").read_text()
    assert "Filmstrips and video skipped: MuJoCo cannot render here" in text and "libegl1" in text
    assert "filmstrips and videos skipped" in result.stderr
    assert (out / "curves-td3-reach.png").exists() and not list(out.glob("*.mp4"))
