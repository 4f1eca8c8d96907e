"""The training cost of ``--bias.critic`` against the kinematic bias and no bias: TD3 on reach with the ``quick``
preset, measured side by side in one run (issue 23, item 2).

Each round trains every condition once for ``--episodes`` episodes (the warm-up included, so the critic's row acts
on all steps after it) in a fresh run folder, one physics thread, and reads the training wall time (collection,
updates; validation excluded: ``wall_time_s`` of the run's last ``metrics.csv`` row) per env step. Conditions are
interleaved round by round and each keeps its best round, so a load spike on this (shared) machine hits them alike,
and the first round's JIT compilation is not counted against any one of them; ratios matter, not the absolute
numbers. Prints a markdown table.

    python benchmarks/critic_cost.py [--episodes 400] [--rounds 3]
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import tempfile
from pathlib import Path

import psrab  # noqa: F401  (registers the environments)
from psrab.run.config import TrainConfig, preset, replace
from psrab.run.train import train

CONDITIONS = {
    "no bias": {"objective": "none"},
    "kinematic bias (alpha 1)": {"objective": "reference"},
    "kinematic + critic row (alpha 1)": {"objective": "reference", "critic": True},
}
"""Label -> BiasConfig fields over the preset's."""


def condition_config(bias: dict[str, object], episodes: int, runs_dir: Path, name: str) -> TrainConfig:
    """The quick TD3 reach preset with ``bias`` for ``episodes`` episodes, one validation at the end."""
    config = preset("quick", "td3", "reach")
    return replace(
        config,
        total_episodes=episodes,
        nthread=1,
        bias=dataclasses.replace(config.bias, **bias),
        validation=dataclasses.replace(config.validation, interval_episodes=episodes),
        run_name=name,
        runs_dir=str(runs_dir),
    )


def ms_per_step(run_dir: Path) -> float:
    """Training wall time per env step (ms) from the last row of the run's metrics.csv."""
    with (run_dir / "metrics.csv").open() as file:
        last = list(csv.DictReader(file))[-1]
    return 1000.0 * float(last["wall_time_s"]) / float(last["env_steps"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=400, help="episodes per training (40 steps each)")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds; each condition keeps its best")
    args = parser.parse_args()
    times: dict[str, list[float]] = {label: [] for label in CONDITIONS}
    with tempfile.TemporaryDirectory() as folder:
        for round_index in range(args.rounds):
            for index, (label, bias) in enumerate(CONDITIONS.items()):
                config = condition_config(bias, args.episodes, Path(folder), f"round{round_index}-condition{index}")
                times[label].append(ms_per_step(train(config, show_progress=False)))
    best_kinematic = min(times["kinematic bias (alpha 1)"])
    print(f"TD3 reach, quick preset, {args.episodes} episodes per training, {args.rounds} interleaved rounds\n")
    print("| condition | best ms of training per env step | every round | best / kinematic bias's best |")
    print("|---|---:|---|---:|")
    for label, values in times.items():
        rounds = ", ".join(f"{value:.3f}" for value in values)
        print(f"| {label} | {min(values):.3f} | {rounds} | {min(values) / best_kinematic:.2f} |")


if __name__ == "__main__":
    main()
