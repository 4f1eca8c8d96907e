"""``psrab view RUN``: watch a run's greedy episodes live in a MuJoCo window, the bias switchable.

Episodes play in real time with the step, the secondary loss, L1, success and the bias's state written
in the window's corner. Keys (GLFW codes; MuJoCo's own shortcuts keep working): space pauses and
resumes, the right arrow steps once while paused, B switches the bias on and off (a run trained without
a bias gets the L1 reference-pose bias with the run's alpha). Closing the window ends the command.
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from psrab.envs.factory import BiasSwitch
from psrab.envs.live_viewer import LiveViewer
from psrab.run.config import TrainConfig, replace
from psrab.run.env_from_config import make_env
from psrab.run.evaluate import load_run
from psrab.run.policy import PolicyChoice
from psrab.run.seeds import VALIDATION_SEED

KEY_SPACE, KEY_RIGHT, KEY_B = 32, 262, 66
"""GLFW key codes of the viewer's keys: pause/resume, one step while paused, bias on/off."""


@dataclass
class ViewerControls:
    """What the keys have asked for; ``on_key`` runs on the window's thread, the episode loop reads it."""

    bias_on: bool
    paused: bool = False
    pending_steps: int = 0

    def on_key(self, key: int) -> None:
        if key == KEY_SPACE:
            self.paused = not self.paused
        elif key == KEY_RIGHT and self.paused:
            self.pending_steps += 1
        elif key == KEY_B:
            self.bias_on = not self.bias_on

    def may_step(self) -> bool:
        """Whether the episode may advance one step now (running, or a step asked for while paused)."""
        if not self.paused:
            return True
        if self.pending_steps:
            self.pending_steps -= 1
            return True
        return False


def switchable_bias_env(config: TrainConfig) -> tuple[gym.Env, BiasSwitch]:
    """The run's single env (``make_env``'s, unshaped) with its bias behind a switch, and the switch.

    A run trained without a bias gets the L1 reference-pose objective with the run's alpha; its switch starts off.
    """
    switch = BiasSwitch(on=config.bias.objective != "none")
    if not switch.on:
        config = replace(config, bias=dataclasses.replace(config.bias, objective="reference"))
    return make_env(config, None, shaped=False, bias_switch=switch), switch


def overlay(
    config: TrainConfig,
    episode: int,
    seed: int,
    step: int,
    info: dict[str, Any],
    objective: str,
    bias: str,
    reached: bool,
) -> dict[str, str]:
    """The text drawn in the window (label -> value); ``info`` is the last reset's or step's."""
    return {
        "run": f"{config.algorithm} {config.task}, trained with bias={config.bias.objective}",
        "episode": f"{episode + 1} (seed {seed})",
        "step": f"{step}",
        f"secondary loss ({objective})": f"{info['secondary_loss']:.3f}",
        "L1": f"{info['l1']:.3f}" if "l1" in info else "-",
        "success": ("yes" if info.get("is_success") else "no") + (", reached" if reached else ""),
        "bias": bias,
        "keys": "space pause, right arrow step, B bias",
    }


def view_run(
    run_dir: str | Path, episodes: int = 0, seed: int = VALIDATION_SEED, steps: int = 0, policy: PolicyChoice = "last"
) -> int:
    """Play greedy episodes of a finished run in a live window until it is closed (or ``episodes`` ran).

    Args:
        run_dir: the run's folder (``config.json`` and ``policy.npz``).
        episodes: how many episodes to play (0: until the window is closed); episode k uses ``seed + k``.
        seed: task seed of the first episode (default: the first validation episode's).
        steps: stop after this many control steps in all (0: no limit).
        policy: the run's ``last`` policy (``policy.npz``) or its ``best`` validated one (``policy_best.npz``).

    Returns:
        the number of control steps played.
    """
    if episodes < 0 or steps < 0:
        raise ValueError(f"episodes and steps must be >= 0 (0: no limit), got {episodes} and {steps}")
    config, greedy = load_run(run_dir, policy)
    env, switch = switchable_bias_env(config)
    controls = ViewerControls(bias_on=switch.on)
    objective, alpha, played, viewer = env.objective.name, config.bias.step_size, 0, None
    try:
        viewer = LiveViewer(env.unwrapped.model, fps=env.metadata["render_fps"], key_callback=controls.on_key)
        for episode in range(episodes) if episodes else itertools.count():
            obs, info = env.reset(seed=seed + episode)
            step, reached, done = 0, False, False
            while True:
                bias = f"on ({objective}, alpha {alpha:g})" if controls.bias_on else "off"
                text = overlay(config, episode, seed + episode, step, info, objective, bias, reached)
                if controls.paused:
                    text["step"] += " (paused)"
                viewer.show(env.unwrapped.scene_data(), text)
                if done or not viewer.is_running or played == steps:
                    break
                if controls.may_step():
                    switch.on = controls.bias_on
                    obs, _, terminated, truncated, info = env.step(greedy(obs))
                    reached |= bool(info["is_success"])
                    step, played, done = step + 1, played + 1, terminated or truncated
            if not viewer.is_running or played == steps:
                break
    finally:
        if viewer is not None:
            viewer.close()
        env.close()
    return played
