"""Evaluate a finished run over greedy episodes, or record the frames of one of them (videos: ``psrab.run.video``)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from psrab.run.config import TrainConfig, read_run_config
from psrab.run.env_from_config import make_env
from psrab.run.policy import POLICY_FILES, Policy, PolicyChoice
from psrab.run.seeds import VALIDATION_SEED
from psrab.run.validation import validate


def load_run(run_dir: str | Path, policy: PolicyChoice = "last") -> tuple[TrainConfig, Policy]:
    """A run's configuration and its ``policy``: ``last`` (the final one, once the run finished) or ``best`` (the
    best validated one so far, :mod:`psrab.run.best_policy`)."""
    run_dir = Path(run_dir)
    config = read_run_config(run_dir)
    if policy not in POLICY_FILES:
        raise ValueError(f"policy must be one of {', '.join(POLICY_FILES)}, got {policy!r}")
    path = run_dir / POLICY_FILES[policy]
    if not path.is_file():
        if policy == "last":
            raise FileNotFoundError(f"{run_dir} has no {path.name} yet: finish it with psrab train --resume {run_dir}")
        raise FileNotFoundError(
            f"{run_dir} has no {path.name}: it was trained before psrab kept the best validated policy; "
            "use its last policy (--policy last)"
        )
    return config, Policy.load(path)[0]


def evaluate_run(run_dir: str | Path, episodes: int = 100, policy: PolicyChoice = "last") -> dict[str, float]:
    """Success, return, L1 and contact rates of the run's ``last`` or ``best`` policy over ``episodes`` greedy
    episodes on the validation seeds; also written to ``evaluation.json`` (``evaluation_best.json`` for ``best``)."""
    config, greedy = load_run(run_dir, policy)
    env = make_env(config, min(config.num_envs, episodes), shaped=False)
    metrics = {"episodes": episodes, **validate(env, greedy, episodes, config.bias.objective)}
    env.close()
    name = "evaluation.json" if policy == "last" else f"evaluation_{policy}.json"
    (Path(run_dir) / name).write_text(json.dumps(metrics, indent=2))
    return metrics


def greedy_episodes(
    config: TrainConfig,
    policy: Policy,
    episodes: int,
    on_step: Callable[[Any, dict[str, Any], np.ndarray], None],
    first_seed: int = VALIDATION_SEED,
) -> None:
    """Run ``episodes`` greedy episodes of the run's task and bias at once, episode i on task seed ``first_seed + i``
    (default: the validation seeds, the same layouts for every run). After every step,
    ``on_step(sim, info, ended)`` sees the batched ``ArmSimulation`` (in the state after the step), the step's
    ``info`` and which episodes ended at that step ((episodes,) bool)."""
    env = make_env(config, episodes, shaped=False)
    obs, _ = env.reset(seed=list(range(first_seed, first_seed + episodes)))
    done = np.zeros(episodes, bool)
    while not done.all():
        obs, _, terminated, truncated, info = env.step(policy(obs))
        ended = (np.asarray(terminated) | np.asarray(truncated)) & ~done
        on_step(env.unwrapped.sim, info, ended)
        done |= ended
    env.close()


def episode_env(config: TrainConfig, **make_kwargs: Any) -> gym.Env:
    """A single env of the run's task with the run's bias, for watching an episode (``make_kwargs``: ``ArmEnv``'s
    rendering options)."""
    return make_env(config, None, shaped=False, **make_kwargs)


def record_episode(
    config: TrainConfig, policy: Policy, seed: int = VALIDATION_SEED, width: int = 640, height: int = 480
) -> tuple[list[np.ndarray], list[dict[str, Any]]]:
    """One greedy episode: steps + 1 frames (H, W, 3) uint8, the reset state's first, and the steps' infos."""
    env = episode_env(config, render_mode="rgb_array", width=width, height=height)
    obs, _ = env.reset(seed=seed)
    frames, infos = [env.render()], []
    truncated = terminated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(policy(obs))
        frames.append(env.render())
        infos.append(info)
    env.close()
    return frames, infos
