"""Two conditions of a report side by side (issue 23, item 2: the critic's row against the kinematic bias): each
final-episode column of the report (success, L1, table contact, ...) as the mean over seeds with its 95% bootstrap
interval, Welch's test between the two over the per-seed values, and the training cost per env step.

The conditions are the labels ``psrab report`` gives (``psrab.report.conditions``); the statistics are the report's
own (``psrab.report.stats``). The cost per step of a run is its training wall time (``wall_time_s``, collection,
updates and demonstrations, no validation) over its env steps, from the last row of its ``metrics.csv``, in ms.

Run from the repository root::

    python3 scripts/compare_conditions.py docs/results/raw/alpha-reach docs/results/raw/critic-reach \\
        --a "bias=reference, alpha 1" --b "bias=reference, bias.critic True"
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from psrab.report.conditions import FINAL_COLUMNS, Run, load_runs, per_seed
from psrab.report.stats import seed_estimate, welch_test


def cost_per_step_ms(run: Run) -> float:
    """Training wall time per env step of a finished run (ms): the last metrics row's wall_time_s / env_steps."""
    return 1000.0 * float(run.curves["wall_time_s"][-1]) / float(run.curves["env_steps"][-1])


def compare(runs: list[Run], a: str, b: str) -> str:
    """A markdown table: per column the estimates of conditions ``a`` and ``b`` and Welch's p between them."""
    members = {label: [run for run in runs if run.condition == label] for label in (a, b)}
    for label, chosen in members.items():
        if not chosen:
            raise ValueError(f"no condition labelled {label!r}; the labels are {sorted({r.condition for r in runs})}")
    lines = [
        f"| column | {a} (seeds {[r.config.seed for r in members[a]]}) | "
        f"{b} (seeds {[r.config.seed for r in members[b]]}) | ratio b/a | Welch p |",
        "|---|---|---|---:|---:|",
    ]
    columns = [(name, lambda chosen, key=key: per_seed(chosen, key)) for name, key in FINAL_COLUMNS]
    columns.append(("ms of training per env step", lambda chosen: np.array([cost_per_step_ms(r) for r in chosen])))
    for name, values in columns:
        first, second = values(members[a]), values(members[b])
        if not np.isfinite(first).any() or not np.isfinite(second).any():
            continue
        estimate_a, estimate_b = seed_estimate(first), seed_estimate(second)
        ratio = estimate_b.mean / estimate_a.mean if estimate_a.mean else float("nan")
        lines.append(
            f"| {name} | {estimate_a} | {estimate_b} | {ratio:.2f} | {welch_test(second, first).p_value:.3g} |"
        )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiments", type=Path, nargs="+", help="experiment folders (as psrab report takes)")
    parser.add_argument("--a", required=True, help="the first condition's label (the reference)")
    parser.add_argument("--b", required=True, help="the second condition's label")
    args = parser.parse_args()
    print(compare(load_runs(args.experiments), args.a, args.b))


if __name__ == "__main__":
    main()
