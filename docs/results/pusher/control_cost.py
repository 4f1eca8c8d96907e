"""The control cost in the published Pusher-v5 runs' final returns: each run's final episodes run again, Pusher's
``reward_ctrl`` summed per episode (``-0.1 |tau|^2`` per step, of the torque the env executed: the policy's plus the
bias's) and stored as ``sum_reward_ctrl`` in the run's ``final_episodes.npz``, beside the arrays it had (kept as
they are), so that ``psrab report`` shows the return without it (issue 34, item 4). Then the same episodes, one env
at a time, split that cost into the policy's torque, the bias's and their cross term (:func:`torque_split`).

The runs were trained with the torque bias of their time (commit b1b34a2), not today's exact one, so their episodes
can only be run again with that psrab and the packages they name in ``environment.json`` (mujoco 4.1.0); ``psrab
evaluate RUN --final`` with today's psrab adds nothing to them, rightly (it warns that they no longer reproduce).
The numbers in README.md came from commit b1b34a2's tree with the sum aggregate of commit bda37cb laid over it
(``src/psrab/learn/{metrics,vector_env,population}.py``; between the two commits these files differ in nothing else
but ``episode_table``, which evaluation does not use), on mujoco 4.1.0::

    git archive b1b34a2 | tar -x -C /tmp/study
    git show bda37cb:src/psrab/learn/metrics.py > /tmp/study/src/psrab/learn/metrics.py   # and the other two
    PYTHONPATH=/tmp/study/src python docs/results/pusher/control_cost.py RAW_COPY

Each episode must reproduce its stored return (within :data:`TOLERANCE`), or the run is refused and its file left
as it was. About a minute per run on 2 cores.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from psrab.run.config import read_run_config
from psrab.run.evaluate import episode_env, load_run
from psrab.run.policy import Policy
from psrab.run.seeds import VALIDATION_SEED
from psrab.run.validation import validation_episodes

try:
    from psrab.run.env_from_config import make_env
except ImportError:  # the module's name at commit b1b34a2
    from psrab.run.environment import make_env

RAW = Path(__file__).parents[1] / "raw" / "pusher"
TOLERANCE = {"rtol": 1e-4, "atol": 1e-6}
"""How close each episode's return, run again, must come to the stored one (psrab.run.experiment.REPRODUCED)."""
EPISODES_SPLIT = 100
"""Episodes of :func:`torque_split` per run: all the final episodes."""


def add_control_cost(run: Path) -> tuple[float, float]:
    """Run the final episodes of ``run`` again and store their ``sum_reward_ctrl`` (episodes,) in its
    ``final_episodes.npz``; return the largest difference of a return from the stored one and the mean sum."""
    path = run / "final_episodes.npz"
    with np.load(path) as archive:
        stored = {key: archive[key] for key in archive.files}
    config = read_run_config(run)
    policy, _ = Policy.load(run / "policy.npz")
    episodes = len(stored["returns"])
    env = make_env(config, min(config.num_envs, episodes), shaped=False)  # as the run's finish_run did
    evaluation = validation_episodes(env, policy, episodes)
    env.close()
    if not hasattr(evaluation, "sum_info") or "reward_ctrl" not in evaluation.sum_info:
        raise RuntimeError("this psrab does not sum reward_ctrl over an episode: lay the sum aggregate over it")
    returns, ctrl = evaluation.returns[0], evaluation.sum_info["reward_ctrl"][0]
    difference = float(np.max(np.abs(returns - stored["returns"])))
    if not np.allclose(returns, stored["returns"], **TOLERANCE):
        raise ValueError(f"{run}: the returns run again differ from the stored ones by up to {difference:g}")
    np.savez(path, **{**stored, "sum_reward_ctrl": ctrl})
    return difference, float(ctrl.mean())


CTRL_COST_WEIGHT = 0.1
"""Pusher-v5's ``reward_ctrl`` per step: ``-0.1 |tau|^2``, tau (N m) the torque handed to the env."""
TORQUE_BOX = 2.0
"""N m per unit of the policy's action in [-1, 1] (Pusher's actuator range)."""


def torque_split(run: Path, episodes: int) -> np.ndarray:
    """Per episode of the final ones (one env, episode i on task seed VALIDATION_SEED + i), the control cost
    ``0.1 sum_t |tau_p + tau_b|^2`` split as ``0.1 sum |tau_p|^2`` (the policy's torque alone), ``0.2 sum tau_p .
    tau_b`` (cross term) and ``0.1 sum |tau_b|^2`` (the bias's torque alone); tau_p = 2 clip(a, -1, 1) N m, tau_b the
    bias's torque (``info["bias"]``, 0 without the bias). Shape (episodes, 3); each step checks that the three add up
    to the env's own ``-reward_ctrl`` (within 1e-6 per step)."""
    config, policy = load_run(run)
    env = episode_env(config)
    parts = np.zeros((episodes, 3))
    for episode in range(episodes):
        obs, _ = env.reset(seed=VALIDATION_SEED + episode)
        done = False
        while not done:
            action = policy(obs[None].astype(np.float32))[0]
            obs, _, terminated, truncated, info = env.step(action)
            policy_torque = TORQUE_BOX * np.clip(action, -1.0, 1.0)
            bias_torque = np.asarray(info.get("bias", np.zeros_like(policy_torque)))
            step = CTRL_COST_WEIGHT * np.array(
                [policy_torque @ policy_torque, 2.0 * policy_torque @ bias_torque, bias_torque @ bias_torque]
            )
            if abs(step.sum() + info["reward_ctrl"]) > 1e-6:  # the plain env hands Pusher float32 torques
                raise ValueError(f"{run}: reward_ctrl {info['reward_ctrl']} is not -0.1 |tau_p + tau_b|^2")
            parts[episode] += step
            done = terminated or truncated
    env.close()
    return parts


def main(raw: Path) -> None:
    print("run | returns reproduced within | control cost | policy's | cross | bias's (means over episodes)")
    for run in sorted(p for p in raw.iterdir() if (p / "final_episodes.npz").is_file()):
        difference, ctrl = add_control_cost(run)
        split = torque_split(run, EPISODES_SPLIT).mean(axis=0)
        print(
            f"{run.name} | {difference:.1e} | {-ctrl:.3f} | " + " | ".join(f"{value:.3f}" for value in split),
            flush=True,
        )


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else RAW)
