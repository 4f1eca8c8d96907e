"""The alpha sweep's figure (issue 23, item 4): success, final L1, table contact and the L1 optimality gap of the
final greedy episodes against the bias's step size alpha, from a ``psrab report``'s ``report.json`` alone.

Each point is a condition's mean over seeds with its 95% bootstrap interval over seeds (the report's own
estimates); the condition without the bias is drawn as a horizontal line with its interval as a band. The step
size of each condition is read from its runs' ``config.json`` (the paths the report names).

Run from the repository root::

    python3 scripts/alpha_sweep_figure.py docs/results/reach/alpha/report.json \
        docs/results/reach/alpha/alpha-td3-reach.png
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

PANELS = (
    ("success", "success (share of episodes)"),
    ("L1", "final L1 (rad$^2$)"),
    ("table contact", "table contact (share of episodes)"),
    ("l1_gap", "L1 optimality gap (final L1 / nullspace minimum)"),
)
"""(estimate of a condition in report.json, axis label) per panel; ``l1_gap`` is the condition's gap ratio."""
GAP_TARGET = 1.2
"""The gap issue 23 asks an alpha to reach (item 3), drawn on its panel."""


def estimate(condition: dict[str, Any], name: str) -> dict[str, float]:
    """A condition's mean, low and high (its 95% bootstrap interval over seeds) of ``name``."""
    return condition["l1_gap"]["ratio"] if name == "l1_gap" else condition[name]


def bias_config(condition: dict[str, Any]) -> dict[str, Any]:
    """The bias settings of a condition's first run (its ``config.json``)."""
    path = Path(condition["runs"][0]["path"]) / "config.json"
    return json.loads(path.read_text())["bias"]


def draw(report: dict[str, Any], section: str, out: Path) -> None:
    """Draw the four panels of ``section`` (``td3/reach``) of ``report`` into ``out`` (PNG)."""
    if section not in report["sections"]:
        raise ValueError(f"report has no section {section!r}; it has {sorted(report['sections'])}")
    conditions = report["sections"][section]["conditions"]
    swept, plain = [], None
    for label, condition in conditions.items():
        bias = bias_config(condition)
        if bias["objective"] == "none":
            plain = (label, condition)
        elif not bias.get("critic", False):
            swept.append((float(bias["step_size"]), condition))
    if not swept:
        raise ValueError(f"section {section!r} has no biased condition to sweep; its conditions: {sorted(conditions)}")
    swept.sort(key=lambda item: item[0])
    alphas = [alpha for alpha, _ in swept]
    figure, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.6), constrained_layout=True)
    for axis, (name, ylabel) in zip(axes, PANELS, strict=True):
        points = [estimate(condition, name) for _, condition in swept]
        means = [point["mean"] for point in points]
        below = [point["mean"] - point["low"] if point["n"] > 1 else 0.0 for point in points]
        above = [point["high"] - point["mean"] if point["n"] > 1 else 0.0 for point in points]
        axis.errorbar(alphas, means, yerr=[below, above], marker="o", capsize=3, label="bias=reference (L1)")
        for alpha, point in zip(alphas, points, strict=True):
            axis.annotate(f"n={point['n']}", (alpha, point["mean"]), textcoords="offset points", xytext=(4, 4), size=7)
        if plain is not None:
            point = estimate(plain[1], name)
            axis.axhline(point["mean"], color="grey", linestyle="--", label=f"{plain[0]} (n={point['n']})")
            if point["n"] > 1:
                axis.axhspan(point["low"], point["high"], color="grey", alpha=0.2)
        if name == "l1_gap":
            axis.axhline(GAP_TARGET, color="tab:red", linestyle=":", label=f"gap {GAP_TARGET}")
        axis.set_xscale("log")
        axis.minorticks_off()
        axis.set_xticks(alphas, [f"{alpha:g}" for alpha in alphas])
        axis.set_xlabel("alpha (1/s)")
        axis.set_ylabel(ylabel)
    axes[0].legend(fontsize=7)
    axes[-1].legend(fontsize=7)
    figure.suptitle(f"{section}: the bias's step size alpha, final greedy episodes (mean, 95% bootstrap over seeds)")
    figure.savefig(out, dpi=120)
    plt.close(figure)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", type=Path, help="report.json written by psrab report")
    parser.add_argument("out", type=Path, help="the figure (PNG)")
    parser.add_argument("--section", default="td3/reach", help="the report's (algorithm/task) section")
    args = parser.parse_args()
    draw(json.loads(args.report.read_text()), args.section, args.out)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
