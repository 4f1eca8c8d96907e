"""Paper-style figures: learning curves (Fig. 2 layout), the critic against its returns, the shaping trade-off, episode
filmstrips."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

CURVE_PANELS = (("val_success_rate", "success rate"), ("reward", "reward"), ("val_l1", "L1 at episode end"))


def learning_curves(title: str, conditions: dict[str, list[dict[str, np.ndarray]]], reward_key: str, out: Path) -> Path:
    """Success, reward and L1 against training episodes; mean and min-max band over seeds per condition (a task
    without success, a Gymnasium env's, gets the reward and L1 panels only).

    Args:
        conditions: label -> one dict of metrics.csv columns (arrays) per seed.
        reward_key: ``val_reward_per_step`` (TD3, as the paper) or ``val_episode_return`` (ES).
    """
    has_success = any(np.isfinite(s["val_success_rate"]).any() for seeds in conditions.values() for s in seeds)
    panels = CURVE_PANELS if has_success else CURVE_PANELS[1:]
    figure, axes = plt.subplots(1, len(panels), figsize=(13 * len(panels) / 3, 3.6), constrained_layout=True)
    for label, seeds in conditions.items():
        length = min(len(s["episodes"]) for s in seeds)
        episodes = seeds[0]["episodes"][:length]
        for axis, (key, name) in zip(axes, panels, strict=True):
            column = reward_key if key == "reward" else key
            values = np.stack([s[column][:length] for s in seeds])
            (line,) = axis.plot(episodes, values.mean(axis=0), label=f"{label} (n={len(seeds)})")
            axis.fill_between(episodes, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.2)
            axis.set_xlabel("training episodes")
            axis.set_ylabel(name if key != "reward" else reward_key.removeprefix("val_").replace("_", " "))
    axes[-1].set_yscale("log")
    if has_success:
        axes[0].set_ylim(-0.02, 1.02)
    axes[0].legend(fontsize=8)
    figure.suptitle(title)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


CRITIC_BAND = 2.0
"""The factor within which an honest critic's estimate of its greedy policy stays of the measured return (issue 33)."""


def critic_honesty(title: str, conditions: dict[str, list[dict[str, np.ndarray]]], out: Path) -> Path:
    """The critic's estimate of its greedy policy over the policy's measured discounted return, from the validation
    episodes' first states (``val_critic_over_return``, ``validation.critic_check``), against training episodes: one
    line per seed, the band [1/2, 2] shaded, log scale, the conditions named below the axes.

    Args:
        conditions: label -> one dict of metrics.csv columns (arrays) per seed, those with the column.
    """
    figure, axis = plt.subplots(figsize=(7.5, 3.6 + 0.3 * len(conditions)), layout="constrained")
    axis.axhspan(1 / CRITIC_BAND, CRITIC_BAND, color="0.9", label=f"within {CRITIC_BAND:g}x")
    for label, seeds in conditions.items():
        color = None
        for i, seed in enumerate(seeds):
            ratio = np.abs(seed["val_critic_over_return"])
            name = textwrap.fill(f"{label} (n={len(seeds)})", 100) if i == 0 else None
            (line,) = axis.plot(seed["episodes"], ratio, color=color, label=name)
            color = line.get_color()
    axis.axhline(1.0, color="0.5", linewidth=0.8)
    axis.set_yscale("log")
    axis.set_xlabel("training episodes")
    axis.set_ylabel("|critic estimate / measured return|")
    figure.legend(loc="outside lower center", fontsize=7)
    figure.suptitle(f"{title}: the critic against its policy's discounted return")
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def tradeoff(points: dict[str, tuple[float, float, float, float]], title: str, out: Path) -> Path:
    """Final success against final L1 per condition: label -> (L1, L1 half-width, success, half-width)."""
    figure, axis = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    for label, (l1, l1_err, success, success_err) in points.items():
        axis.errorbar(l1, success, xerr=l1_err, yerr=success_err, fmt="o", capsize=3, label=label)
    axis.set_xlabel("final L1 (lower is better)")
    axis.set_ylabel("final success rate (higher is better)")
    axis.set_xscale("log")
    axis.legend(fontsize=8)
    axis.set_title(title)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out


def filmstrip(rows: dict[str, Sequence[np.ndarray]], title: str, out: Path, frames: int = 6) -> Path:
    """One row of ``frames`` evenly spaced frames per labelled episode."""
    figure, axes = plt.subplots(len(rows), frames, figsize=(2.2 * frames, 1.9 * len(rows)), squeeze=False)
    for r, (label, episode) in enumerate(rows.items()):
        picks = np.linspace(0, len(episode) - 1, frames).round().astype(int)
        for c, index in enumerate(picks):
            axis = axes[r, c]
            axis.imshow(episode[index])
            axis.set_xticks([])
            axis.set_yticks([])
            if c == 0:
                axis.set_ylabel(textwrap.fill(label, 24), fontsize=7)
            if r == 0:
                axis.set_title(f"step {index}", fontsize=8)
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(out, dpi=100)
    plt.close(figure)
    return out


def tilt_histogram(tilts: dict[str, np.ndarray], title: str, out: Path) -> Path:
    """Histograms of the hand's approach tilt at the grasp (degrees; NaN entries, episodes without a grasp,
    are left out and counted in the legend), one per condition, on shared bins."""
    figure, axis = plt.subplots(figsize=(6.5, 3.6), constrained_layout=True)
    bins = np.linspace(-60, 60, 25)
    for label, values in tilts.items():
        grasped = values[np.isfinite(values)]
        axis.hist(
            np.clip(grasped, bins[0], bins[-1]),
            bins=bins,
            alpha=0.5,
            label=f"{label}: {grasped.size} of {values.size} episodes grasped, median {np.median(grasped):.0f} deg"
            if grasped.size
            else f"{label}: no grasp in {values.size} episodes",
        )
    axis.axvline(0, color="k", lw=0.8)
    axis.set_xlabel("approach tilt at the grasp (deg; > 0: from the robot's right)")
    axis.set_ylabel("episodes")
    axis.legend(fontsize=7)
    axis.set_title(title)
    figure.savefig(out, dpi=110)
    plt.close(figure)
    return out
