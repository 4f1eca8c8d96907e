"""The update cost of TD3's critic levers against its twins: an ensemble of N critics (``td3.critics``), the
conservative term (``td3.conservative_weight``) and critics in log units (``td3.critic_symlog``), at the pick-and-lift
recipe's sizes (35 observations, 8 actions, 64-64 networks, batch 256, layer-normalised critics, the reward bound),
measured side by side in one run (issue 33).

Each round times ``--calls`` jitted calls of ``td3_update_steps`` with 10 updates each, per condition, interleaved
round by round; each condition keeps its best round, so a load spike on this (shared) machine hits them alike and
compilation is not counted. Ratios matter, not the absolute numbers. Prints a markdown table.

    python benchmarks/critic_levers_cost.py [--calls 30] [--rounds 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import jax
import numpy as np

from psrab.learn.replay import Batch
from psrab.learn.td3 import TD3Config, td3_init, td3_update_steps

OBS, ACT, BATCH, UPDATES = 35, 8, 256, 10
RECIPE = TD3Config(
    hidden_sizes=(64, 64),
    batch_size=BATCH,
    critic_layer_norm=True,
    reward_bound=26.0,
    target_min_weight=0.75,
    target_noise=0.2,
    warmup_steps=0,
)
"""The weighted pick-and-lift spec's TD3 (``configs/pick_and_lift_carry_weighted.toml``)."""
CONDITIONS = {
    "twins (the spec)": {},
    "twins in log units (symlog)": {"critic_symlog": True},
    "twins + conservative term": {"conservative_weight": 0.1},
    "ensemble of 5": {"critics": 5},
    "ensemble of 10": {"critics": 10},
}
"""Label -> TD3Config fields over the recipe's."""


def batches(rng: np.random.Generator) -> Batch:
    """``(UPDATES, BATCH)`` random transitions."""
    shape = (UPDATES, BATCH)
    return Batch(
        obs=rng.normal(size=(*shape, OBS)).astype(np.float32),
        action=rng.uniform(-1, 1, (*shape, ACT)).astype(np.float32),
        reward=rng.normal(size=shape).astype(np.float32),
        next_obs=rng.normal(size=(*shape, OBS)).astype(np.float32),
        terminated=np.zeros(shape, np.float32),
        horizon=np.ones(shape, np.float32),
    )


def ms_per_update(config: TD3Config, batch: Batch, calls: int) -> float:
    """Wall time per update (ms) over ``calls`` calls of ``UPDATES`` updates, after one compiling call."""
    state = td3_init(jax.random.PRNGKey(0), OBS, ACT, config)
    state, _ = td3_update_steps(state, batch, config)
    jax.block_until_ready(state)
    start = time.perf_counter()
    for _ in range(calls):
        state, _ = td3_update_steps(state, batch, config)
    jax.block_until_ready(state)
    return 1000.0 * (time.perf_counter() - start) / (calls * UPDATES)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=30, help="timed calls of 10 updates per condition and round")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds; each condition keeps its best")
    args = parser.parse_args()
    batch = batches(np.random.default_rng(0))
    configs = {label: dataclasses.replace(RECIPE, **fields) for label, fields in CONDITIONS.items()}
    times: dict[str, list[float]] = {label: [] for label in CONDITIONS}
    for _ in range(args.rounds):
        for label, config in configs.items():
            times[label].append(ms_per_update(config, batch, args.calls))
    twins = min(times["twins (the spec)"])
    print(f"TD3 update, pick-and-lift recipe sizes, {args.calls} x {UPDATES} updates, {args.rounds} rounds\n")
    print("| critics | best ms per update | every round | best / twins' best |")
    print("|---|---:|---|---:|")
    for label, values in times.items():
        rounds = ", ".join(f"{value:.3f}" for value in values)
        print(f"| {label} | {min(values):.3f} | {rounds} | {min(values) / twins:.2f} |")


if __name__ == "__main__":
    main()
