"""What the scripted pick-and-lift demonstrator achieves through a run's env and bias.

A run with ``td3.demo_episodes`` keeps only the demonstrator's successful episodes, so where the bias defeats
the demonstrator the agent gets no demonstrations. ``demonstrator_outcomes`` runs it, with the run's action
noise and ``td3.demo_tilt_gain``, on fixed task seeds and returns per-episode results, for
``benchmarks/demonstrator_under_bias.py`` and the tests.
"""

from __future__ import annotations

import numpy as np

from psrab.learn.vector_env import reset_ended
from psrab.run.config import TrainConfig, replace
from psrab.run.demonstrations import make_controller, perturb_joint_actions
from psrab.run.env_from_config import make_env
from psrab.run.final_measures import distances_from_base, note_first_grasp_tilts
from psrab.run.seeds import DEMONSTRATOR_SEED


def demonstrator_outcomes(
    config: TrainConfig, episodes: int, first_seed: int = DEMONSTRATOR_SEED, batch: int = 50
) -> dict[str, np.ndarray]:
    """Run the pick-and-lift demonstrator for ``episodes`` episodes (task seeds ``first_seed + i``; by default the
    demonstrator's own, :func:`psrab.run.seeds.demonstrator_seeds`, apart from every run's) through
    ``config``'s env and bias, ``batch`` at a time, with ``config.td3.demo_noise`` and ``demo_tilt_gain``.

    Returns:
        ``success`` (episodes,) bool; ``distance`` (episodes,) m, the cube's from the base; ``l1`` (episodes,),
        at the end; ``tilt`` (episodes,) degrees, the hand's approach tilt at the first grasp
        (:func:`psrab.run.final_measures.approach_tilt`; NaN without a grasp); ``largest_bias`` (steps x batch,) rad/s,
        the executed bias's largest joint entry per step (empty without a bias).
    """
    if config.task != "pick-and-lift":
        raise ValueError(f"the demonstrator outcomes need the pick-and-lift task, not {config.task!r}")
    controller = make_controller(config.task, config.td3.demo_tilt_gain)
    env = make_env(replace(config, num_envs=batch, nthread=0), batch)
    sim, rng = env.unwrapped.sim, np.random.default_rng(0)
    results: dict[str, list[np.ndarray]] = {key: [] for key in ("success", "distance", "l1", "tilt", "largest_bias")}
    for first in range(first_seed, first_seed + episodes, batch):
        reset_ended(env, np.ones(batch, bool), first + np.arange(batch))
        results["distance"].append(distances_from_base(sim))
        success, truncated, tilt = np.zeros(batch, bool), np.zeros(batch, bool), np.full(batch, np.nan)
        while not truncated.all():
            action = perturb_joint_actions(controller(env.unwrapped), config.td3.demo_noise, rng, sim.robot.dof)
            _, _, _, truncated, info = env.step(action)
            success |= np.asarray(info["is_success"], bool)
            note_first_grasp_tilts(sim, info["grasped"], tilt)
            if "bias" in info:
                results["largest_bias"].append(np.abs(info["bias"][:, : sim.robot.dof]).max(axis=1))
        results["success"].append(success)
        results["tilt"].append(tilt)
        results["l1"].append(np.asarray(info["l1"]))
    env.close()
    outcomes = {key: np.concatenate(values)[:episodes] for key, values in results.items() if key != "largest_bias"}
    bias = results["largest_bias"]
    outcomes["largest_bias"] = np.concatenate(bias) * sim.robot.action_scale if bias else np.zeros(0)
    return outcomes
