"""The second step of ``psrab report``: report.md and its plots from the summary (``report.json``,
:mod:`psrab.report.summary`) alone. Only the filmstrips and the side-by-side video replay policies: those of the
runs the summary names (``replayed``, ``compared``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from psrab.offscreen import INSTALL_HINT
from psrab.report.conditions import FINAL_COLUMNS
from psrab.report.cube_distance import bin_labels
from psrab.report.figures import critic_honesty, filmstrip, learning_curves, tilt_histogram, tradeoff
from psrab.report.grasp import SIDE_TILT
from psrab.report.hand_flip import FLIPPED_ANGLE
from psrab.report.stats import INTERVAL_TEXT, Estimate
from psrab.report.summary import CONTROL_COST_COLUMNS
from psrab.run.config import task_folder_part
from psrab.run.video import rendering_error

MEASURED_AT = "measured when each run was evaluated (final_measures.npz)"


def render(summary: dict[str, Any], out_dir: Path, filmstrip_episodes: bool = True) -> Path:
    """Write ``out_dir/report.md`` and its figures from ``summary``; return the report's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    machine = summary["machine"]
    packages = ", ".join(f"{name} {version}" for name, version in machine["packages"].items() if version)
    command = "psrab report " + " ".join(summary["raw_folders"]) + f" --out {out_dir}"
    lines = [
        "# psrab results",
        "",
        f"Raw runs: {', '.join(f'`{folder}`' for folder in summary['raw_folders'])}. Command: `{command}`. "
        f"Machine: {machine['machine']}, {machine['cores']} cores ({machine['cpu_model']}), Python "
        f"{machine['python']}; {packages}. Wall time = training time summed over seeds (validation excluded).",
        "",
    ]
    no_rendering = rendering_error() if filmstrip_episodes else None
    if no_rendering:
        print(f"psrab report: filmstrips and videos skipped ({no_rendering}); {INSTALL_HINT}", file=sys.stderr)
    for section in summary["sections"].values():
        lines += _section(section, out_dir, filmstrip_episodes, no_rendering)
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _section(section: dict[str, Any], out_dir: Path, filmstrip_episodes: bool, no_rendering: str | None) -> list[str]:
    algorithm, task, entry = section["algorithm"], section["task"], section["conditions"]
    title = f"{algorithm.upper()} {task}"
    files = f"{algorithm}-{task_folder_part(task)}"  # a Gymnasium id's ':' and '/' make no folders
    curves = {
        label: [{key: np.asarray(values) for key, values in run.items()} for run in runs]
        for label, runs in section["curves"].items()
    }
    figure = learning_curves(title, curves, section["reward_key"], out_dir / f"curves-{files}.png")
    lines = [f"## {algorithm.upper()} on {task}", "", f"![learning curves]({figure.name})", ""]
    checked = {
        label: [run for run in runs if "val_critic_over_return" in run]
        for label, runs in curves.items()
        if any("val_critic_over_return" in run for run in runs)
    }
    if checked:
        figure = critic_honesty(title, checked, out_dir / f"critic-{files}.png")
        lines += [f"![the critic against its policy's discounted return]({figure.name})", ""]
    lines += _final_table(entry, section.get("control_cost", False))
    lines += _per_run_table(entry, section["seeds"])
    lines += _comparison_table(entry)
    if section["shaping"]:
        points = {
            label: (
                row["L1"]["mean"],
                row["L1"]["high"] - row["L1"]["mean"],
                row["success"]["mean"],
                row["success"]["high"] - row["success"]["mean"],
            )
            for label, row in entry.items()
        }
        figure = tradeoff(points, f"{title}: bias vs reward shaping", out_dir / f"tradeoff-{files}.png")
        lines += ["", f"![success vs L1]({figure.name})"]
    if filmstrip_episodes and no_rendering:
        lines += ["", f"Filmstrips and video skipped: MuJoCo cannot render here ({no_rendering}); {INSTALL_HINT}."]
    elif filmstrip_episodes and section["replayed"]:
        figure = _filmstrip(section["replayed"], out_dir / f"episodes-{files}.png", title)
        lines += ["", f"![final episodes]({figure.name})"]
        if section["compared"] is not None:
            from psrab.run.video import render_runs

            left, right = section["compared"]["labels"]
            video = render_runs(section["compared"]["runs"], out_dir / f"compare-{files}.mp4", width=320, height=240)
            lines += ["", f"[Side-by-side video, same task seed: {left} (left) vs {right} (right)]({video.name})"]
    if not section.get("psrab_task", True):  # a report.json from before Gymnasium tasks: psrab tasks only
        lines += ["", GYMNASIUM_TASK_NOTE]
    elif task == "pick-and-lift":
        lines += ["", *_gap_table(entry)]
        lines += ["", *_tilt_table(entry, out_dir / f"tilt-{files}.png", title)]
        lines += ["", *_distance_table(entry)]
    else:
        lines += ["", *_gap_table(entry), "", *_flip_table(entry)]
    lines += _not_stored(section["not_stored"])
    lines.append("")
    return lines


GYMNASIUM_TASK_NOTE = (
    "A Gymnasium env (someone else's, biased by psrab.wrap): success and table contacts are shown where the env "
    "reports them in its info (a robosuite task: robosuite's own success check and the robot's contacts with the "
    "table at the end of each control step), the grasp is psrab's tasks' measure (n/a here), and the L1 optimality "
    "gap and the hand's angles need psrab's simulation of the arm, so they are not measured; the return is the env's "
    "own reward and L1 is to the spec's reference pose."
)
"""What a report says in place of the L1 gap and the hand's measures for a section on a Gymnasium task."""


CONTROL_COST_NOTE = (
    "Return without control cost: each episode's return less its sum of the env's `reward_ctrl`, the task's own "
    "reward terms (Pusher-v5: the distance terms); control cost: minus that sum (Pusher-v5: 0.1 |tau|^2 per step, "
    "of the torque the env executed, a bias's own torque included), reward per episode; n/a: a run whose "
    "final_episodes.npz has no `sum_reward_ctrl` (`psrab evaluate RUN --final` adds it)."
)
"""What a report says of the control-cost columns of a section whose runs carry them."""


def _final_table(entry: dict[str, Any], control_cost: bool) -> list[str]:
    names = [name for name, _ in FINAL_COLUMNS] + (list(CONTROL_COST_COLUMNS) if control_cost else [])
    lines = [
        "Final greedy evaluation over seeds: each run's mean over its final episodes is one value, the "
        f"table shows the mean of the n seeds' values [{INTERVAL_TEXT}]. "
        "Return is the task reward (a shaped run's L1 penalty is not in it; its weight is its own column). "
        + (f"{CONTROL_COST_NOTE} " if control_cost else "")
        + "Last validation from metrics.csv (mean over seeds).",
        "",
        "| condition | L1 penalty | n seeds | episodes | wall time (s) | "
        + " | ".join(names)
        + " | last val. success | last val. L1 |",
        "|" + "---|" * (5 + len(names) + 2),
    ]
    for label, row in entry.items():
        lines.append(
            f"| {label} | {row['l1_penalty']:g} | {len(row['seeds'])} | {row['episodes']} | "
            f"{row['wall_time_s']:.0f} | "
            + " | ".join(_estimate(row[name]) for name in names)
            + f" | {row['last_validation_success']:.3f} | {row['last_validation_l1']:.3f} |"
        )
    if all(math.isnan(row["success"]["mean"]) for row in entry.values()):
        return lines  # a task without success (a Gymnasium env's)
    stds = ", ".join(
        f"{label} " + ("n/a (1 seed)" if len(row["seeds"]) < 2 else f"{row['success_seed_std']:.3f}")
        for label, row in entry.items()
    )
    return [*lines, "", f"Seed-to-seed standard deviation of final success: {stds}."]


def _per_run_table(entry: dict[str, Any], seeds: list[int]) -> list[str]:
    lines = ["", "Per run (last validation): success / L1 / table contact.", ""]
    lines += ["| condition | " + " | ".join(f"seed {seed}" for seed in seeds) + " |", "|---|" + "---|" * len(seeds)]
    for label, row in entry.items():
        cells = {run["seed"]: " / ".join(f"{value:.2f}" for value in run["last_validation"]) for run in row["runs"]}
        lines.append(f"| {label} | " + " | ".join(cells.get(seed, "") for seed in seeds) + " |")
    return lines


def _comparison_table(entry: dict[str, Any]) -> list[str]:
    comparisons = [(label, row["vs_none"]) for label, row in entry.items() if "vs_none" in row]
    if not comparisons:
        return []
    names = list(comparisons[0][1])
    lines = [
        "",
        "Against the plain agent (no bias, no penalty, every other setting the same): ratio of the seed "
        "means; Welch's t-test over the per-seed values (t, Welch-Satterthwaite degrees of freedom, two-sided p).",
        "",
        "| condition | against | " + " | ".join(f"{name} ratio | t (df) | p" for name in names) + " |",
        "|---|---|" + "---|---|---|" * len(names),
    ]
    for label, test in comparisons:
        lines.append(
            f"| {label} | {entry[label]['baseline']} | "
            + " | ".join(comparison_cells(test[name]) for name in names)
            + " |"
        )
    return lines


def _gap_table(entry: dict[str, Any]) -> list[str]:
    lines = [
        "L1 optimality gap: per run, the mean final L1 over its final episodes against the mean of the least L1 "
        "that each episode's final tip position allows (projected descent in the nullspace from the final joint "
        f"positions, the tip held; see psrab.report.nullspace_minimum), {MEASURED_AT}; ratio: seed mean "
        "[95% bootstrap interval], then the per-seed ratios. 1: the bias reached the nullspace minimum.",
        "",
        "| condition | n seeds | final L1 | nullspace minimum L1 | ratio | per seed |",
        "|---|---|---|---|---|---|",
    ]
    for label, row in entry.items():
        gap = row.get("l1_gap")
        if gap is None:
            lines.append(f"| {label} | 0 | not stored | not stored | not stored | |")
            continue
        per_seed = gap["per_seed"]
        lines.append(
            f"| {label} | {len(per_seed)} | {np.mean([g['final_l1'] for g in per_seed]):.3f} | "
            f"{np.mean([g['nullspace_min_l1'] for g in per_seed]):.3f} | {_estimate(gap['ratio'])} | "
            + ", ".join(f"{g['ratio']:.2f}" for g in per_seed)
            + " |"
        )
    return lines


def _flip_table(entry: dict[str, Any]) -> list[str]:
    lines = [
        "The hand at the end of the final greedy episodes (the validation task seeds), "
        f"{MEASURED_AT}: share flipped (approach axis more than {FLIPPED_ANGLE:g} deg from straight down; the "
        "Panda's upright reference pose holds it at 24 deg) and median angle from straight down; seed means "
        "[95% bootstrap interval], then the per-seed values; p: Welch's test of the per-seed shares against the "
        "plain agent (see psrab.report.hand_flip).",
        "",
        "| condition | n seeds | episodes | share flipped | per seed | median angle (deg) | p vs none |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, row in entry.items():
        flip = row.get("hand_flip")
        if flip is None:
            lines.append(f"| {label} | 0 | | not stored | | not stored | |")
            continue
        p = flip.get("p_vs_none")
        p_text = "" if p is None else ("n/a" if not np.isfinite(p) else f"{p:.2g}")
        lines.append(
            f"| {label} | {len(flip['seeds'])} | {flip['episodes']} | {_estimate(flip['share'])} | "
            + ", ".join(f"{v:.2f}" for v in flip["per_seed"])
            + f" | {_estimate(flip['median_angle'])} | {p_text} |"
        )
    return lines


def _tilt_table(entry: dict[str, Any], out: Path, title: str) -> list[str]:
    tilted = {label: row["grasp_tilt"] for label, row in entry.items() if "grasp_tilt" in row}
    lines = [
        "Approach tilt of the hand at the first grasp (the final greedy episodes, all seeds pooled, "
        f"{MEASURED_AT}; > 0: the hand comes from the robot's right; see psrab.report.grasp):",
        "",
        f"| condition | n seeds | episodes grasped | median tilt (deg) | share from the left (< -{SIDE_TILT:g} deg) "
        f"| share from the right (> {SIDE_TILT:g} deg) |",
        "|---|---|---|---|---|---|",
    ]
    for label, row in entry.items():
        tilt = row.get("grasp_tilt")
        if tilt is None:
            lines.append(f"| {label} | 0 | not stored | | | |")
            continue
        lines.append(
            f"| {label} | {len(tilt['seeds'])} | {tilt['grasped']} of {tilt['episodes']} | {tilt['median']:.1f} | "
            f"{tilt['left_share']:.2f} | {tilt['right_share']:.2f} |"
        )
    if tilted:
        values = {label: np.asarray(tilt["tilts"], dtype=float) for label, tilt in tilted.items()}
        figure = tilt_histogram(values, f"{title}: side of the grasp", out)
        lines += ["", f"![grasp tilt]({figure.name})"]
    return lines


def _distance_table(entry: dict[str, Any]) -> list[str]:
    rows = {label: row["cube_distance"] for label, row in entry.items() if "cube_distance" in row}
    edges = tuple(next(iter(rows.values()))["edges"]) if rows else None
    labels = bin_labels(edges) if edges else bin_labels()
    lines = [
        "Final success / any table contact by the cube's horizontal distance from the robot base (final episodes, "
        "all seeds pooled; episodes in the bin: success rate / contact rate; see psrab.report.cube_distance):",
        "",
        "| condition | n seeds | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for label, row in entry.items():
        bins = row.get("cube_distance")
        if bins is None:
            lines.append(f"| {label} | 0 | " + " | ".join("not stored" for _ in labels) + " |")
            continue
        cells = [f"{count}: {rate:.2f} / {touch:.2f}" if count else "0: -" for count, rate, touch in bins["bins"]]
        lines.append(f"| {label} | {len(bins['seeds'])} | " + " | ".join(cells) + " |")
    return lines


NOT_STORED_NAMES = {
    "l1_gap": "final joint positions (L1 optimality gap)",
    "hand_flip": "final hand angles",
    "grasp_tilt": "grasp tilts",
    "cube_distance": "cube distances",
}


def _not_stored(missing: dict[str, list[str]]) -> list[str]:
    """A line per measure that some runs lack (their final_measures.npz was written without a policy, or not at
    all: published runs that kept few policies)."""
    if not missing:
        return []
    lines = [
        "",
        "Not stored, so not shown (the runs' policies were not kept; `psrab evaluate RUN --final` stores them):",
    ]
    for name, runs in missing.items():
        lines.append(f"- {NOT_STORED_NAMES[name]}: {len(runs)} runs ({', '.join(runs)})")
    return lines


def comparison_cells(test: dict[str, float]) -> str:
    """Ratio, t (df) and p of one comparison, as three table cells (a ratio over a zero baseline: n/a)."""
    ratio = f"{test['ratio']:.3f}" if np.isfinite(test["ratio"]) else "n/a"
    if not np.isfinite(test["p_value"]):
        return f"{ratio} | n/a | n/a"
    return f"{ratio} | {test['t']:.2f} ({test['df']:.1f}) | {test['p_value']:.2g}"


def _estimate(value: dict[str, float]) -> str:
    return str(Estimate(**value))


def _filmstrip(replayed: dict[str, str], out: Path, title: str) -> Path:
    """Frames of the first validation episode of each condition's replayed run."""
    from psrab.run.evaluate import load_run, record_episode

    rows = {}
    for label, path in replayed.items():
        config, policy = load_run(path)
        rows[label] = record_episode(config, policy, width=240, height=180)[0]
    return filmstrip(rows, title, out)
