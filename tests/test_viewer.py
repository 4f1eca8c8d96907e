"""The live viewer and ``render_mode="human"`` open real windows, here on a virtual X display (Xvfb).

The windows are opened in child processes: GLFW stays connected to the display until its process ends,
and the display is stopped after these tests. Screenshots are read from the X server (PIL's ImageGrab),
so they show what a person would see on the screen, not what MuJoCo rendered offscreen.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from psrab.run.config import TrainConfig, preset, replace
from psrab.run.env_from_config import make_env
from psrab.run.view import KEY_B, KEY_RIGHT, KEY_SPACE, ViewerControls, switchable_bias_env, view_run

SRC = Path(__file__).resolve().parents[1] / "src"
BLANK_STD = 5.0
"""A screen whose pixel values spread less than this is blank (an empty Xvfb screen is uniformly black)."""


def screenshot(display: str) -> np.ndarray:
    """The whole X screen (H, W, 3) uint8 (retried: reading it can fail while a window is being mapped)."""
    from PIL import ImageGrab

    for _ in range(10):
        try:
            return np.asarray(ImageGrab.grab(xdisplay=display))
        except OSError:
            time.sleep(0.1)
    return np.asarray(ImageGrab.grab(xdisplay=display))


@pytest.fixture(scope="module")
def display():
    """A fresh virtual X display (its name, e.g. ':3'), stopped after the module's tests."""
    if shutil.which("Xvfb") is None:
        pytest.skip("no Xvfb here (Debian: apt-get install xvfb; .ci/run installs it)")
    read, write = os.pipe()
    server = subprocess.Popen(
        ["Xvfb", "-displayfd", str(write), "-screen", "0", "640x480x24", "-nolisten", "tcp"], pass_fds=(write,)
    )
    os.close(write)
    number = b""
    while not number.endswith(b"\n"):
        chunk = os.read(read, 16)
        if not chunk:
            raise RuntimeError(f"Xvfb exited with {server.wait()} before naming its display")
        number += chunk
    os.close(read)
    yield f":{number.decode().strip()}"
    server.terminate()
    server.wait()


def child_env(display: str) -> dict[str, str]:
    return {
        **os.environ,
        "DISPLAY": display,
        "PYTHONPATH": os.pathsep.join([str(SRC), os.environ.get("PYTHONPATH", "")]),
    }


def test_human_rendering_opens_a_window_and_closes_it(display, tmp_path):
    assert screenshot(display).std() < BLANK_STD  # nothing on the screen yet
    script = textwrap.dedent(
        f"""
        import time, numpy as np, gymnasium as gym, psrab
        from PIL import ImageGrab
        grab = lambda: np.asarray(ImageGrab.grab(xdisplay={display!r}))
        env = gym.make("psrab/PandaReach-v0", render_mode="human")
        env.reset(seed=0)
        start = time.perf_counter()
        for _ in range(4):
            env.step(np.full(8, 0.5))
        steps_s = time.perf_counter() - start
        shot, deadline = grab(), time.time() + 20
        while shot.std() < {BLANK_STD} and time.time() < deadline:  # the window draws on its own thread
            env.step(np.zeros(8))
            shot = grab()
        np.save({str(tmp_path / "open.npy")!r}, shot)
        env.close()
        np.save({str(tmp_path / "closed.npy")!r}, grab())
        print(f"4 steps in {{steps_s:.2f}} s")
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], env=child_env(display), capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-3000:]
    opened, closed = np.load(tmp_path / "open.npy"), np.load(tmp_path / "closed.npy")
    assert opened.std() > BLANK_STD, "the window never showed a picture"
    assert closed.std() < BLANK_STD, "the window stayed on the screen after env.close()"
    seconds = float(done.stdout.split()[-2])
    assert seconds >= 3 / 20  # human rendering plays at render_fps (20 Hz), not as fast as it can


def test_view_plays_an_episode_in_a_window(display, make_run, tmp_path):
    run = make_run("biased", objective="reference")
    assert screenshot(display).std() < BLANK_STD
    command = [sys.executable, "-m", "psrab.cli", "view", str(run), "--episodes", "1", "--steps", "12"]
    viewer = subprocess.Popen(
        command, env=child_env(display), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    best, deadline = None, time.time() + 120
    while viewer.poll() is None and time.time() < deadline:
        shot = screenshot(display)
        if best is None or shot.std() > best.std():
            best = shot
        time.sleep(0.2)
    out, err = viewer.communicate(timeout=10)
    assert viewer.returncode == 0, err[-3000:]
    assert "played 12 steps" in out
    assert best is not None and best.std() > BLANK_STD, "no window appeared while the episode played"
    pixels = best.reshape(-1, 3).astype(int)
    sky = (pixels[:, 2] > pixels[:, 0] + 15) & (pixels.mean(axis=1) > 150)
    assert sky.mean() > 0.003, "no light-blue sky on the screen: the scene was not drawn"
    assert screenshot(display).std() < BLANK_STD  # the window is gone when the command ends


def test_view_refuses_without_display_or_run(make_run, monkeypatch):
    run = make_run("plain")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        with pytest.raises(OSError, match="needs a display"):
            view_run(run, episodes=1)
    with pytest.raises(ValueError, match=r"run folder .*missing does not exist"):
        view_run(run.parent / "missing", episodes=1)
    with pytest.raises(ValueError, match="episodes and steps must be >= 0"):
        view_run(run, episodes=-1)


def test_viewer_keys_pause_step_and_switch_the_bias():
    controls = ViewerControls(bias_on=True)
    assert controls.may_step()
    controls.on_key(KEY_SPACE)
    assert not controls.may_step()
    controls.on_key(KEY_RIGHT)
    controls.on_key(KEY_RIGHT)
    assert controls.may_step() and controls.may_step() and not controls.may_step()
    controls.on_key(KEY_B)
    assert not controls.bias_on
    controls.on_key(KEY_SPACE)
    assert controls.may_step()


def _reach(objective: str) -> TrainConfig:
    config = preset("quick", "td3", "reach")
    return replace(config, bias=dataclasses.replace(config.bias, objective=objective, step_size=0.5))


def _steps(env, actions: np.ndarray) -> list[tuple]:
    """``env`` reset with seed 11, then stepped with ``actions`` (steps, action_size): every step's result."""
    env.reset(seed=11)
    return [env.step(action) for action in actions]


@pytest.mark.parametrize("objective", ["none", "reference"])
def test_views_env_switched_on_or_off_all_along_is_the_biased_or_the_unbiased_runs_env(objective):
    """``psrab view``'s env (the one builder's): a run trained without a bias gets the reference-pose bias with the
    run's alpha, switched off at first; switched on all along it steps as the biased run's env, off as the unbiased
    run's (bit for bit), still reporting the objective's loss."""
    actions = np.random.default_rng(3).uniform(-1, 1, (12, 8))
    twins = {on: make_env(_reach("reference" if on else "none"), None, shaped=False) for on in (True, False)}
    expected = {on: _steps(env, actions) for on, env in twins.items()}
    for on in (True, False):
        env, switch = switchable_bias_env(_reach(objective))
        assert switch.on is (objective != "none") and env.objective.name == "reference"
        switch.on = on
        for step, twin_step in zip(_steps(env, actions), expected[on], strict=True):
            for value, twin_value in zip(step[:4], twin_step[:4], strict=True):
                np.testing.assert_array_equal(value, twin_value)
            np.testing.assert_array_equal(step[4]["l1"], twin_step[4]["l1"])
            assert step[4]["secondary_loss"] == step[4]["l1"]  # the objective's loss: L1 to the upright pose
            assert bool(np.any(step[4]["bias"])) is on
        env.close()
    for env in twins.values():
        env.close()


def test_the_bias_switch_acts_from_the_step_after_it_is_flipped():
    """Flipped between steps, the switch holds for the next step already: off, that step is the unbiased env's from
    the same state; on, the bias acts at once."""
    env, switch = switchable_bias_env(_reach("reference"))
    unbiased = make_env(_reach("none"), None, shaped=False)
    env.reset(seed=11)
    unbiased.reset(seed=11)
    rng = np.random.default_rng(4)
    for step in range(12):
        switch.on = step % 4 < 2  # on for 2 steps, off for 2
        unbiased.unwrapped.sim.restore(env.unwrapped.sim.state.copy())
        action = rng.uniform(-1, 1, 8)
        obs, _, _, _, info = env.step(action)
        unbiased_obs = unbiased.step(action)[0]
        assert bool(np.array_equal(obs, unbiased_obs)) is not switch.on
        assert bool(np.any(info["bias"])) is switch.on
    env.close()
    unbiased.close()
