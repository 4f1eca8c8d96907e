"""What ``psrab.wrap`` costs on someone else's env: control steps per second of Gymnasium's Pusher-v5 as it is,
measured only (``ArmLosses``: L1 in ``info``) and with the torque bias (``psrab.wrap``), side by side in one run,
interleaved rounds, the best of each. Ratios matter, not the absolute numbers: machines are noisy.

    python benchmarks/wrap_overhead.py [--seconds 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np

import psrab
from psrab.bias.wrapper import ArmLosses
from psrab.integrations.gymnasium_mujoco import PUSHER

Q_REF = np.array([0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3])
"""The reference pose of configs/pusher.toml (rad)."""
ENVS: dict[str, Callable[[], gym.Env]] = {
    "Pusher-v5 as it is": lambda: gym.make("Pusher-v5"),
    "+ ArmLosses (L1 measured)": lambda: ArmLosses(gym.make("Pusher-v5"), PUSHER, "reference", Q_REF),
    "+ psrab.wrap (torque bias)": lambda: psrab.wrap(gym.make("Pusher-v5"), reference_pose=Q_REF),
}


def steps_per_second(env: gym.Env, seconds: float) -> float:
    """Control steps per second over about ``seconds``, with small random torques, resetting at the time limit."""
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (1000, 7)).astype(np.float32)
    env.reset(seed=0)
    steps, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        _, _, terminated, truncated, _ = env.step(actions[steps % len(actions)])
        steps += 1
        if terminated or truncated:
            env.reset(seed=steps)
    return steps / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    envs = {name: make() for name, make in ENVS.items()}
    best = dict.fromkeys(envs, 0.0)
    for _ in range(args.rounds):
        for name, env in envs.items():
            best[name] = max(best[name], steps_per_second(env, args.seconds))
    plain = best["Pusher-v5 as it is"]
    print("| env | steps/s | relative | us per step over the plain env |")
    print("|---|---:|---:|---:|")
    for name, rate in best.items():
        print(f"| {name} | {rate:.0f} | {rate / plain:.2f} | {1e6 / rate - 1e6 / plain:.0f} |")


if __name__ == "__main__":
    main()
