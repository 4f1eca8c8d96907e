"""What the report shows of a run's final greedy episodes beyond ``final_episodes.npz``, measured when the run is
evaluated and stored beside it in ``final_measures.npz``, so that ``psrab report`` never simulates.

The episodes are the final episodes' own: greedy, on the validation task seeds ``VALIDATION_SEED + i``. Per episode:

- ``final_qpos`` (E, n) rad: the arm's joint positions at the last step (the L1 optimality gap,
  :mod:`psrab.report.nullspace_minimum`);
- ``final_down_angle`` (E,) deg: the hand's *down angle* at the last step, the angle between its approach axis
  (its z axis, wrist to fingertips) and straight down (paper Fig. 3: a flipped gripper points its fingertips up);
- ``grasp_tilt`` (E,) deg, pick-and-lift: the hand's *approach tilt* at the first grasped step (NaN: no grasp), the
  angle of the approach axis from straight down about the world x axis (the robot looks along +x); > 0: the axis
  points towards +y, the hand comes from the robot's right (paper Fig. 5);
- ``cube_distance`` (E,) m, pick-and-lift: the cube's horizontal distance from the robot base at the start.

``seeds`` (E,) names the task seeds. A run without its policy gets the layout's ``cube_distance`` only; a run on a
Gymnasium task (someone else's env, no psrab simulation to read) gets the seeds only.

A run is *finished* once it has ``final_episodes.npz`` (:func:`is_finished`), for every command: ``psrab experiment``
skips it, ``psrab report`` and ``psrab evaluate --final`` take it. Both ``psrab train`` and ``psrab experiment`` write
the final episodes when the training ends (``psrab.run.experiment.finish_run``); a run extended by a resume drops
them as it trains on (:func:`drop_final_episodes`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from psrab.run.config import TrainConfig
from psrab.run.env_from_config import make_env
from psrab.run.evaluate import greedy_episodes
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED

FINAL_EPISODES_FILE = "final_episodes.npz"
FINAL_MEASURES_FILE = "final_measures.npz"
POLICY_MEASURES = ("final_qpos", "final_down_angle", "grasp_tilt")
"""The measures that need the policy (the others need the task layout only)."""


def is_finished(run_dir: str | Path) -> bool:
    """Whether the run in ``run_dir`` is finished: trained to its total, its final episodes written."""
    return (Path(run_dir) / FINAL_EPISODES_FILE).is_file()


def drop_final_episodes(run_dir: str | Path) -> None:
    """Delete the run's final episodes (``final_episodes.npz`` first: the run is then no longer finished) and their
    measures, if it has them: they belong to a policy that further training replaces."""
    for name in (FINAL_EPISODES_FILE, FINAL_MEASURES_FILE):
        (Path(run_dir) / name).unlink(missing_ok=True)


def down_angle(rotation: np.ndarray) -> np.ndarray:
    """Down angles (degrees, (...)) of hand rotations (..., 3, 3) (columns: the hand's axes in the world)."""
    approach_z = np.asarray(rotation)[..., 2, 2]
    return np.degrees(np.arccos(np.clip(-approach_z, -1.0, 1.0)))


def approach_tilt(rotation: np.ndarray) -> np.ndarray:
    """Approach tilts (degrees, (...)) of hand rotations (..., 3, 3) (columns: the hand's axes in the world)."""
    approach = np.asarray(rotation)[..., :, 2]
    return np.degrees(np.arctan2(approach[..., 1], -approach[..., 2]))


def note_first_grasp_tilts(sim: Any, grasped: np.ndarray, tilts: np.ndarray) -> None:
    """Fill ``tilts[i]`` (degrees; NaN while env i has not grasped) with env i's approach tilt where it grasps for
    the first time at this step (``grasped``: (B,) bool, ``info["grasped"]``) of a pick-and-lift ``ArmSimulation``."""
    for i in np.flatnonzero(np.asarray(grasped) & np.isnan(tilts)):
        tilts[i] = approach_tilt(sim.tip_rotation(i))


def distances_from_base(sim: Any) -> np.ndarray:
    """Horizontal distances (m, shape (B,)) of each env's cube from the robot base, in the current layouts of a
    pick-and-lift ``ArmSimulation`` (the base stands at the world origin)."""
    return np.linalg.norm(np.asarray(sim.layout["cube"])[:, :2], axis=1)


def measure_final_episodes(
    config: TrainConfig, policy: Policy | None, episodes: int, first_seed: int = VALIDATION_SEED
) -> dict[str, np.ndarray]:
    """The measures of ``episodes`` greedy episodes of ``policy`` (task seeds ``first_seed + i``); with no policy, the
    layout's measures only. Keys and shapes: see the module docstring."""
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    seeds = np.arange(first_seed, first_seed + episodes)
    measures: dict[str, np.ndarray] = {"seeds": seeds}
    pick = config.task == "pick-and-lift"
    if config.gymnasium_task:
        return measures
    if policy is None:
        if pick:
            env = make_env(config, episodes, shaped=False)
            env.reset(seed=seeds.tolist())
            measures["cube_distance"] = distances_from_base(env.unwrapped.sim)
            env.close()
        return measures
    qpos = np.full((episodes, config.robot_description.dof), np.nan)
    angles, tilts = np.full(episodes, np.nan), np.full(episodes, np.nan)
    distances = np.full(episodes, np.nan)

    def note(sim: Any, info: dict[str, Any], ended: np.ndarray) -> None:
        if pick:
            distances[:] = distances_from_base(sim)
            note_first_grasp_tilts(sim, info["grasped"], tilts)
        for i in np.flatnonzero(ended):
            qpos[i] = sim.arm_q[i]
            angles[i] = down_angle(sim.tip_rotation(i))

    greedy_episodes(config, policy, episodes, note, first_seed)
    measures.update(final_qpos=qpos, final_down_angle=angles)
    if pick:
        measures.update(grasp_tilt=tilts, cube_distance=distances)
    return measures
