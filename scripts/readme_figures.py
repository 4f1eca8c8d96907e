"""The README's two pictures, from the published raw runs of Fig. 2 (TD3 reach, 5 seeds per condition).

- ``docs/readme-episode.png``: one task seed, the final frame of a greedy episode without and with the bias
  (seed 0's policies of each condition), L1 written on each.
- ``docs/readme-curves.png``: validation success and L1 against training episodes for the paper's two conditions
  only (bias none, bias reference): the mean over seeds and a band from the lowest to the highest seed.

Run from the repository root: ``MUJOCO_GL=egl python3 scripts/readme_figures.py`` (about a minute).
"""

from __future__ import annotations

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from psrab.run.evaluate import load_run, record_episode
from psrab.run.seeds import VALIDATION_SEED
from psrab.run.video import annotate

RAW = Path("docs/results/raw/fig2-reach")
CONDITIONS = {
    "no bias": "td3-reach-none-pen0-seed{}",
    "with the bias (L1, alpha = 1)": "td3-reach-reference-pen0-seed{}",
}
SEEDS = range(5)
CANDIDATE_SEEDS = 20
"""Validation seeds searched for the picture: the first where both policies succeed and the L1 ratio is nearest
the median ratio of those seeds."""


def read_metrics(run: Path) -> dict[str, np.ndarray]:
    """A run's metrics.csv as columns."""
    with (run / "metrics.csv").open() as file:
        rows = list(csv.DictReader(file))
    return {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}


def curves(out: Path) -> Path:
    """Success and L1 over training, mean and seed range per condition."""
    figure, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for (label, pattern), color in zip(CONDITIONS.items(), ("tab:gray", "tab:blue"), strict=True):
        runs = [read_metrics(RAW / pattern.format(seed)) for seed in SEEDS]
        episodes = runs[0]["episodes"]
        for axis, key in zip(axes, ("val_success_rate", "val_l1"), strict=True):
            values = np.stack([run[key] for run in runs])
            axis.plot(episodes, values.mean(0), color=color, label=f"{label} (mean of {len(runs)} seeds)")
            axis.fill_between(episodes, values.min(0), values.max(0), color=color, alpha=0.2, linewidth=0)
    axes[0].set(xlabel="training episodes", ylabel="validation success rate", ylim=(0, 1))
    axes[1].set(xlabel="training episodes", ylabel="L1 at episode end (rad$^2$)", yscale="log")
    axes[0].legend(loc="lower right", fontsize=8)
    figure.suptitle("TD3 reach: the task is learned as well, the posture loss L1 is lower (bands: seed range)")
    figure.tight_layout()
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def episode_picture(out: Path, width: int = 480, height: int = 360) -> Path:
    """The final frames of one task seed without and with the bias, side by side."""
    runs = [load_run(RAW / pattern.format(0)) for pattern in CONDITIONS.values()]
    episodes = {
        seed: [record_episode(config, policy, seed, width, height) for config, policy in runs]
        for seed in range(VALIDATION_SEED, VALIDATION_SEED + CANDIDATE_SEEDS)
    }
    both = {
        seed: [float(infos[-1]["l1"]) for _, infos in pair]
        for seed, pair in episodes.items()
        if all(infos[-1]["is_success"] for _, infos in pair)
    }
    ratios = {seed: plain / biased for seed, (plain, biased) in both.items()}
    median = np.median(list(ratios.values()))
    seed = min(ratios, key=lambda s: abs(ratios[s] - median))
    panels = [
        annotate(frames[-1], label, f"L1 {l1:.2f} rad^2   success yes")
        for (frames, _), label, l1 in zip(episodes[seed], CONDITIONS, both[seed], strict=True)
    ]
    gap = np.full((height, 8, 3), 255, np.uint8)
    matplotlib.image.imsave(out, np.concatenate([panels[0], gap, panels[1]], axis=1))
    print(f"task seed {seed}: L1 {both[seed][0]:.2f} without the bias, {both[seed][1]:.2f} with it")
    return out


if __name__ == "__main__":
    print(curves(Path("docs/readme-curves.png")))
    print(episode_picture(Path("docs/readme-episode.png")))
