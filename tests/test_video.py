"""``psrab render``: annotated episode videos, one run alone or two side by side on the same task seeds."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from psrab.cli import main
from psrab.report.conditions import Run, label_conditions
from psrab.report.summary import compared_runs
from psrab.run.config import replace
from psrab.run.evaluate import load_run
from psrab.run.video import PANEL_GAP, annotate, render_runs, side_by_side, status_line, write_mp4

WIDTH, HEIGHT = 160, 120
STEPS = 40  # PandaReach


def read_frames(path: Path) -> np.ndarray:
    """The frames of the video at ``path``, (frames, height, width, 3) uint8, decoded by imageio (independently of
    psrab's writer). imageio's reader starts ffmpeg by a fork, which JAX, up in this test process, warns of: that
    warning is the reader's, not psrab's, and is not shown."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "os.fork", RuntimeWarning)
        return np.stack(imageio.mimread(str(path), memtest=False))


def test_two_runs_side_by_side_on_the_same_seeds(make_run, tmp_path, capsys):
    plain, biased = make_run("plain", "none"), make_run("biased", "reference", seed=1)
    out = tmp_path / "compare.mp4"
    main(["render", str(plain), str(biased), "--out", str(out), "--episodes", "2", "--width", "160", "--height", "120"])
    assert f"wrote {out}" in capsys.readouterr().out
    frames = read_frames(out)
    assert frames.shape == (2 * (STEPS + 1), HEIGHT, 2 * WIDTH + PANEL_GAP, 3)
    left, gap, right = frames[:, :, :WIDTH], frames[:, :, WIDTH : WIDTH + PANEL_GAP], frames[:, :, -WIDTH:]
    assert gap[:, :, 2:-2].mean() < 60  # the dark strip between the panels
    middle = slice(20, HEIGHT - 20)  # between the text bands
    difference = np.abs(left[:, middle].astype(int) - right[:, middle].astype(int)).mean(axis=(1, 2, 3))
    assert difference[0] < 4 and difference[STEPS + 1] < 4  # each episode: same task seed, same start (mp4 noise)
    assert difference[STEPS] > 2 * max(difference[0], difference[STEPS + 1])  # other policies, other end poses
    for panel in (left, right):
        band = panel[:, :12].astype(int)  # the label band: dark with white letters
        assert (band.min(axis=-1) > 200).any() and np.median(band) < 100


def test_the_encoder_is_started_without_a_fork_after_jax(make_run, tmp_path):
    """``psrab render`` in a process whose JAX backends are up (as the CLI's are once it loads a policy) starts ffmpeg
    without forking the process: no JAX warning "os.fork() was called ... will likely lead to a deadlock"."""
    plain, biased = make_run("plain", "none"), make_run("biased", "reference", seed=1)
    out = tmp_path / "compare.mp4"
    cli = "import sys, jax; jax.devices(); from psrab.cli import main; main(sys.argv[1:])"
    size = ["--width", str(WIDTH), "--height", str(HEIGHT)]
    result = subprocess.run(
        [sys.executable, "-c", cli, "render", str(plain), str(biased), "--out", str(out), *size],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "egl"},
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert f"wrote {out}" in result.stdout
    assert "fork()" not in result.stderr, result.stderr
    frames = read_frames(out)
    assert frames.shape == (STEPS + 1, HEIGHT, 2 * WIDTH + PANEL_GAP, 3)
    left, right = frames[:, 20:-20, :WIDTH].astype(int), frames[:, 20:-20, -WIDTH:].astype(int)
    assert np.abs(left[0] - right[0]).mean() < 4 < np.abs(left[-1] - right[-1]).mean()  # same start, other ends


def test_the_writer_encodes_frames_and_refuses_bad_ones(tmp_path):
    shades = np.array([0, 60, 120, 180, 240])
    frames = [np.full((48, 64, 3), shade, np.uint8) for shade in shades]
    video = write_mp4(iter(frames), tmp_path / "grey.mp4")
    decoded = read_frames(video)
    assert decoded.shape == (5, 48, 64, 3)
    np.testing.assert_allclose(decoded.mean(axis=(1, 2, 3)), shades, atol=3)  # each frame its shade, up to mp4 noise
    bad = tmp_path / "bad.mp4"
    with pytest.raises(ValueError, match="no frames to write to"):
        write_mp4([], bad)
    with pytest.raises(ValueError, match=r"even sides, got \(48, 63, 3\) uint8"):
        write_mp4([np.zeros((48, 63, 3), np.uint8)], bad)
    with pytest.raises(
        ValueError, match=r"every frame must be \(48, 64, 3\) uint8 as the first, got \(48, 64, 3\) float"
    ):
        write_mp4([frames[0], frames[1].astype(float)], bad)
    assert not bad.exists()  # ffmpeg stopped and its partial file removed


def test_one_run_alone(make_run, tmp_path):
    out = render_runs([make_run("plain")], tmp_path / "episode.mp4", width=WIDTH, height=HEIGHT)
    assert read_frames(out).shape == (STEPS + 1, HEIGHT, WIDTH, 3)


def test_bad_requests_are_refused(make_run, tmp_path):
    reach, pick = make_run("reach"), make_run("pick", task="pick-and-lift")
    with pytest.raises(ValueError, match="same task"):
        render_runs([reach, pick], tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="one run, or two"):
        render_runs([reach] * 3, tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="even"):
        render_runs([reach], tmp_path / "x.mp4", width=161)
    with pytest.raises(ValueError, match=r"run folder .*missing does not exist"):
        render_runs([tmp_path / "missing"], tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_annotation_writes_on_bands_and_leaves_the_middle():
    frame = np.full((HEIGHT, WIDTH, 3), 128, np.uint8)
    marked = annotate(frame, "A: run", status_line(3, {"l1": 0.25, "is_success": True}, True))
    assert (marked[:15] != 128).any() and (marked[-15:] != 128).any()
    np.testing.assert_array_equal(marked[40:80], frame[40:80])
    assert status_line(3, {"l1": 0.25, "is_success": False}, True) == "step 3   L1 0.250   success reached"
    with pytest.raises(ValueError, match="as many frames"):
        side_by_side([[frame], [frame, frame]])


def test_report_video_compares_the_plain_agent_with_the_next_condition(make_run, tmp_path):
    runs = [make_run("b1", "reference", seed=1), make_run("n0", "none", seed=0)]
    members = [Run(path, load_run(path)[0], {}, {}) for path in runs]

    def by_condition(labelled: list[Run]) -> dict[str, list[Run]]:
        return {run.condition: [other for other in labelled if other.condition == run.condition] for run in labelled}

    assert compared_runs(by_condition(label_conditions(members[:1]))) is None
    shaped = Run(runs[1], replace(members[1].config, l1_penalty=0.1), {}, {})  # a reward-shaping baseline beside them
    compared = compared_runs(by_condition(label_conditions([shaped, *members])))
    assert compared == {"labels": ["bias=none", "bias=reference"], "runs": [str(runs[1]), str(runs[0])]}
    video = render_runs(compared["runs"], tmp_path / "compare.mp4", width=320, height=240)
    assert read_frames(video)[0].shape == (240, 2 * 320 + PANEL_GAP, 3)
