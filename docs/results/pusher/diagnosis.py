"""Why the bias trained with TD3 on Pusher-v5 does not lower L1: each trained policy run with and without the bias.

Each run's last policy (``docs/results/raw/pusher/<run>/policy.npz``) plays 20 greedy episodes (task seeds from the
validation seed on) under psrab.wrap's torque bias at several step sizes alpha (1/s) and velocity gains k (1/s, of
``JointTorque``; alpha 0: no bias, L1 still measured), and the mean return, final L1 and mean |torque| of the policy
and of the bias are printed. Usage: ``python docs/results/pusher/diagnosis.py [RUNS_DIR]`` (default: the published
runs; about a minute per run on 2 cores).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import psrab
from psrab.bias.wrapper import ArmLosses
from psrab.integrations.gymnasium_mujoco import PUSHER
from psrab.robot.arm import JointTorque
from psrab.run.evaluate import load_run
from psrab.run.seeds import VALIDATION_SEED

RAW = Path(__file__).parents[1] / "raw" / "pusher"
EPISODES = 20
BIASES = ((0.0, 5.0), (1.0, 5.0), (1.0, 20.0), (4.0, 5.0), (4.0, 20.0))
"""(alpha, k) pairs; (1, 5) is the bias the runs trained with."""


def pusher(q_ref: np.ndarray, alpha: float, gain: float) -> gym.Env:
    """Pusher-v5 with the torque bias (alpha, k), or measured only (alpha 0), its actions in [-1, 1]."""
    env = gym.make("Pusher-v5")
    if alpha == 0:
        env = ArmLosses(env, PUSHER, "reference", q_ref)
    else:
        arm = dataclasses.replace(PUSHER, control=JointTorque(velocity_gain=gain))
        env = psrab.wrap(env, "reference", step_size=alpha, reference_pose=q_ref, arm=arm)
    unit = np.ones(7, np.float32)
    return gym.wrappers.RescaleAction(env, -unit, unit)


def measure(run: Path, alpha: float, gain: float) -> tuple[float, float, float, float]:
    """Mean return, final L1 (rad^2), |policy torque| and |bias torque| (N m, per joint and step)."""
    config, policy = load_run(run)
    env = pusher(np.array(config.bias.reference_pose), alpha, gain)
    returns, final_l1, policy_torque, bias_torque = [], [], [], []
    for episode in range(EPISODES):
        obs, _ = env.reset(seed=VALIDATION_SEED + episode)
        done, total = False, 0.0
        while not done:
            action = policy(obs[None].astype(np.float32))[0]
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            policy_torque.append(np.abs(2.0 * np.clip(action, -1, 1)).mean())  # Pusher's box: +-2 N m
            bias_torque.append(np.abs(info.get("bias", np.zeros(7))).mean())
            done = terminated or truncated
        returns.append(total)
        final_l1.append(info["l1"])
    env.close()
    return float(np.mean(returns)), float(np.mean(final_l1)), float(np.mean(policy_torque)), float(np.mean(bias_torque))


def main(raw: Path = RAW) -> None:
    print("| run (trained with) | alpha | k | return | final L1 | policy torque (N m) | bias torque (N m) |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for run in sorted(raw.iterdir()):
        for alpha, gain in BIASES:
            values = measure(run, alpha, gain)
            print(f"| {run.name} | {alpha:g} | {gain:g} | " + " | ".join(f"{v:.2f}" for v in values) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else RAW)
