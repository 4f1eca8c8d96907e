"""``psrab report``: one markdown report with figures from the runs of one or more experiments.

Runs are grouped into conditions by their whole configuration less the fields that do not change a run
(:data:`IGNORED_FIELDS`), so runs that differ in any learner, robot, grasp, demonstration or bias setting are
never pooled; each condition's label names the fields in which the conditions of its (algorithm, task) differ.

For every (algorithm, task) it draws the paper's Fig. 2 layout from the runs' ``metrics.csv``, tabulates the
final greedy evaluation of each condition (``final_episodes.npz``: 95% intervals, and each biased or
shaped condition tested against the plain agent), plots the success-vs-L1 trade-off where a spec sweeps
the L1 penalty, and adds filmstrips of final episodes and a side-by-side video of two conditions on the same
task seed. ``report.json`` holds the same numbers for machines, and both name the raw folders they were made from.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
from collections import defaultdict
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from psrab.learn.metrics import METRICS, RENAMED_COLUMNS
from psrab.offscreen import INSTALL_HINT
from psrab.report.cube_distance import DISTANCE_EDGES, bin_labels, cube_distances, means_by_distance
from psrab.report.figures import filmstrip, learning_curves, tilt_histogram, tradeoff
from psrab.report.grasp import grasp_tilts
from psrab.report.hand_flip import FLIPPED_ANGLE, final_down_angles
from psrab.report.stats import INTERVAL_TEXT, Estimate, seed_estimate, welch_test
from psrab.run.config import TrainConfig, read_run_config, to_dict
from psrab.run.experiment import FINAL_EPISODES_FILE
from psrab.run.policy import Policy
from psrab.run.video import rendering_error

FINAL_COLUMNS = tuple((entry.label, entry.key) for entry in METRICS if entry.final_table)
"""The table of final greedy episodes: (heading, per-episode array of ``final_episodes.npz``) per column."""
COMPARED = ("success", "L1", "table contact", "hand/link table contact")
"""The columns tested against the plain agent."""

IGNORED_FIELDS = ("seed", "run_name", "runs_dir", "nthread", "preset", "ray_address")
"""Config fields that do not change what a run learns, left out when runs are grouped: the seed (the replicate),
where the run is written, the physics threads (they step independent envs: the same results), the preset's
name (its values are in the other fields) and the Ray cluster's address. Also left out: the other algorithm's
settings, ``ray_workers`` with the local backend, and the bias's settings other than the reported L1's
``reference_pose`` and ``weights`` when there is no bias."""


@dataclass(frozen=True)
class Run:
    """One finished run: its configuration, its metrics.csv columns, its final episodes, and the label of its
    condition (set by :func:`label_conditions`)."""

    path: Path
    config: TrainConfig
    curves: dict[str, np.ndarray]
    final: dict[str, np.ndarray]
    condition: str = ""


def condition_key(config: TrainConfig) -> dict[str, Any]:
    """The fields that define a run's condition: its config as dotted names (``bias.step_size``) and JSON values
    (lists as tuples), less :data:`IGNORED_FIELDS`."""
    data = to_dict(config)
    for name in (*IGNORED_FIELDS, "es" if config.algorithm == "td3" else "td3"):
        data.pop(name)
    if config.backend == "local":
        data.pop("ray_workers")
    if np.array_equal(config.reference_pose, config.robot_description.upright_pose):
        data["bias"]["reference_pose"] = []  # the upright pose, whether given or left to the default
    if config.bias.objective == "none":
        data["bias"] = {name: data["bias"][name] for name in ("objective", "reference_pose", "weights")}
    flat: dict[str, Any] = {}
    for name, value in data.items():
        items = value.items() if isinstance(value, dict) else [("", value)]
        for field, entry in items:
            flat[f"{name}.{field}" if field else name] = tuple(entry) if isinstance(entry, list) else entry
    return flat


def _describe(name: str, value: Any) -> str:
    """One field of a label, in the report's words (empty for a field at its 'off' value: no cap, no log L)."""
    if name == "bias.objective":
        return f"bias={value}"
    if name == "bias.step_size":
        return f"alpha {value:g}"
    if name == "bias.log_loss":
        return "log L" if value else ""
    if name == "bias.max_speed":
        return "" if value is None else f"cap {value:g} rad/s"
    if name == "bias.reference_pose":
        return "q_ref (" + ", ".join(f"{q:g}" for q in value) + ")" if value else ""
    if name == "l1_penalty":
        return f"L1 penalty {value:g}" if value else ""
    if name == "td3.demo_tilt_gain":
        return "" if value is None else f"demos steer the tilt at {value:g}/s"
    return f"{name} {value}"


def label_conditions(runs: list[Run]) -> list[Run]:
    """The runs with their condition labels: per (algorithm, task), runs with equal :func:`condition_key` form one
    condition, labelled by ``bias=...`` and each field in which that section's conditions differ.

    Raises:
        ValueError: when two runs of one condition have the same seed (the same run twice), naming both.
    """
    labelled = []
    for section in {(run.config.algorithm, run.config.task) for run in runs}:
        members = [run for run in runs if (run.config.algorithm, run.config.task) == section]
        keys = [condition_key(run.config) for run in members]
        fullest = max(keys, key=len)  # field order: the config's
        names = list(dict.fromkeys([*fullest, *(name for key in keys for name in key)]))
        differing = [name for name in names if len({repr(key[name]) for key in keys if name in key}) > 1]
        seen: dict[tuple[str, int], Path] = {}
        for run, key in zip(members, keys, strict=True):
            parts = [_describe("bias.objective", key["bias.objective"])]
            parts += [_describe(name, key[name]) for name in differing if name != "bias.objective" and name in key]
            label = ", ".join(part for part in parts if part)
            other = seen.setdefault((repr(sorted(key.items())), run.config.seed), run.path)
            if other != run.path:
                raise ValueError(f"{other} and {run.path} are the same condition and seed ({run.config.seed})")
            labelled.append(replace(run, condition=label))
    return sorted(labelled, key=lambda run: str(run.path))


def read_curves(path: Path, config: TrainConfig) -> dict[str, np.ndarray]:
    """A run's ``metrics.csv`` as columns, older column names mapped to today's (:data:`RENAMED_COLUMNS`)."""
    with path.open() as file:
        table = list(csv.DictReader(file))
    curves = {key: np.array([float(row[key]) for row in table]) for key in table[0]}
    for old, new_names in RENAMED_COLUMNS.items():
        if old in curves:
            values = curves.pop(old)
            if config.bias.objective in new_names:
                curves[new_names[config.bias.objective]] = values
    return curves


def load_runs(experiment_dirs: list[Path]) -> list[Run]:
    """Every finished run (it has ``final_episodes.npz``) under the experiment folders, labelled."""
    runs = []
    for folder in experiment_dirs:
        for path in sorted(p for p in Path(folder).iterdir() if (p / FINAL_EPISODES_FILE).exists()):
            config = read_run_config(path)
            with np.load(path / FINAL_EPISODES_FILE) as archive:
                final = {key: archive[key] for key in archive.files}
            runs.append(Run(path, config, read_curves(path / "metrics.csv", config), final))
    if not runs:
        raise FileNotFoundError(f"no finished runs under {[str(d) for d in experiment_dirs]}")
    return label_conditions(runs)


def per_seed(runs: list[Run], key: str) -> np.ndarray:
    """One value per run: the mean of ``key`` over its final episodes (NaN where the run lacks the key)."""
    return np.array([np.nanmean(run.final[key]) if key in run.final else np.nan for run in runs])


def plain_condition(members: list[Run], conditions: dict[str, list[Run]]) -> str | None:
    """The label of the condition that the condition of ``members`` is tested against: without bias and penalty,
    equal in every other field of :func:`condition_key` (preferring the same L1 reference pose) among
    ``conditions`` (label -> runs); None if there is none, or ``members`` are plain themselves."""

    def rest(run: Run) -> dict[str, Any]:
        key = condition_key(run.config)
        return {name: value for name, value in key.items() if not name.startswith("bias.") and name != "l1_penalty"}

    config = members[0].config
    if config.bias.objective == "none" and not config.l1_penalty:
        return None
    candidates = [
        other
        for other, runs in sorted(conditions.items())
        if runs[0].config.bias.objective == "none"
        and not runs[0].config.l1_penalty
        and rest(runs[0]) == rest(members[0])
    ]
    same_pose = [
        other for other in candidates if conditions[other][0].config.bias.reference_pose == config.bias.reference_pose
    ]
    return (same_pose or candidates or [None])[0]


def summarise(runs: list[Run]) -> dict[str, Any]:
    """The report's numbers: per (algorithm, task, condition) estimates, and tests against the plain agent."""
    groups: dict[tuple[str, str], dict[str, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for run in runs:
        groups[run.config.algorithm, run.config.task][run.condition].append(run)
    summary: dict[str, Any] = {}
    for (algorithm, task), conditions in sorted(groups.items()):
        entry: dict[str, Any] = {}
        for label, members in sorted(conditions.items()):
            last = [run.curves for run in members]
            entry[label] = {
                "seeds": sorted(run.config.seed for run in members),
                "l1_penalty": members[0].config.l1_penalty,
                "episodes": int(members[0].curves["episodes"][-1]),
                "wall_time_s": float(sum(run.curves["wall_time_s"][-1] for run in members)),
                "last_validation_success": float(np.mean([c["val_success_rate"][-1] for c in last])),
                "last_validation_l1": float(np.mean([c["val_l1"][-1] for c in last])),
                "success_seed_std": float(np.std(per_seed(members, "any_is_success"), ddof=1))
                if len(members) > 1
                else float("nan"),
                **{name: vars(seed_estimate(per_seed(members, key))) for name, key in FINAL_COLUMNS},
            }
        for label, members in conditions.items():
            plain = plain_condition(members, conditions)
            if plain is None:
                continue
            baseline = conditions[plain]
            entry[label]["baseline"] = plain
            entry[label]["vs_none"] = {
                name: {
                    "ratio": entry[label][name]["mean"] / entry[plain][name]["mean"]
                    if entry[plain][name]["mean"]
                    else float("nan"),
                    **vars(welch_test(per_seed(members, key), per_seed(baseline, key))),
                }
                for name, key in FINAL_COLUMNS
                if name in COMPARED
            }
        summary[f"{algorithm}/{task}"] = entry
    return summary


def _format(value: dict[str, float]) -> str:
    return str(Estimate(**value))


def write_report(experiment_dirs: list[Path], out_dir: Path, filmstrip_episodes: bool = True) -> Path:
    """Write ``out_dir/report.md``, ``report.json`` and the figures; return the report's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = load_runs(experiment_dirs)
    summary = summarise(runs)
    lines = [
        "# psrab results",
        "",
        f"Raw runs: {', '.join(f'`{Path(d)}`' for d in experiment_dirs)}. Machine: {platform.machine()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}. Wall time = training time summed over "
        "seeds (validation excluded).",
        "",
    ]
    no_rendering = rendering_error() if filmstrip_episodes else None
    if no_rendering:
        print(f"psrab report: filmstrips and videos skipped ({no_rendering}); {INSTALL_HINT}", file=sys.stderr)
    tilt_numbers: dict[str, dict[str, dict[str, float]]] = {}
    for key, entry in summary.items():
        algorithm, task = key.split("/")
        members = [run for run in runs if (run.config.algorithm, run.config.task) == (algorithm, task)]
        by_condition: dict[str, list[dict[str, np.ndarray]]] = defaultdict(list)
        for run in members:
            by_condition[run.condition].append(run.curves)
        reward_key = "val_reward_per_step" if algorithm == "td3" else "val_episode_return"
        figure = learning_curves(
            f"{algorithm.upper()} {task}",
            dict(sorted(by_condition.items())),
            reward_key,
            out_dir / f"curves-{algorithm}-{task}.png",
        )
        lines += [f"## {algorithm.upper()} on {task}", "", f"![learning curves]({figure.name})", ""]
        lines += [
            "Final greedy evaluation over seeds: each run's mean over its final episodes is one value, the "
            f"table shows the mean of the n seeds' values [{INTERVAL_TEXT}]. "
            "Return is the task reward (a shaped run's L1 penalty is not in it; its weight is its own column). "
            "Last validation from metrics.csv (mean over seeds).",
            "",
            "| condition | L1 penalty | n seeds | episodes | wall time (s) | "
            + " | ".join(name for name, _ in FINAL_COLUMNS)
            + " | last val. success | last val. L1 |",
            "|" + "---|" * (5 + len(FINAL_COLUMNS) + 2),
        ]
        for label, row in entry.items():
            lines.append(
                f"| {label} | {row['l1_penalty']:g} | {len(row['seeds'])} | {row['episodes']} | "
                f"{row['wall_time_s']:.0f} | "
                + " | ".join(_format(row[name]) for name, _ in FINAL_COLUMNS)
                + f" | {row['last_validation_success']:.3f} | {row['last_validation_l1']:.3f} |"
            )
        lines += [
            "",
            "Seed-to-seed standard deviation of final success: "
            + ", ".join(f"{label} {_seed_std(row)}" for label, row in entry.items())
            + ".",
        ]
        lines += ["", "Per run (last validation): success / L1 / table contact.", ""]
        lines += ["| condition | " + " | ".join(f"seed {seed}" for seed in _seeds(members)) + " |"]
        lines += ["|---|" + "---|" * len(_seeds(members))]
        for label in entry:
            cells = {
                run.config.seed: f"{run.curves['val_success_rate'][-1]:.2f} / {run.curves['val_l1'][-1]:.2f} / "
                f"{run.curves['val_table_contact_rate'][-1]:.2f}"
                for run in members
                if run.condition == label
            }
            lines.append(f"| {label} | " + " | ".join(cells.get(seed, "") for seed in _seeds(members)) + " |")
        comparisons = [(label, row["vs_none"]) for label, row in entry.items() if "vs_none" in row]
        if comparisons:
            lines += [
                "",
                "Against the plain agent (no bias, no penalty, every other setting the same): ratio of the seed "
                "means; Welch's t-test over the per-seed values (t, Welch-Satterthwaite degrees of freedom, "
                "two-sided p).",
                "",
                "| condition | against | "
                + " | ".join(f"{name} ratio | t (df) | p" for name in comparisons[0][1])
                + " |",
                "|---|---|" + "---|---|---|" * len(comparisons[0][1]),
            ]
            for label, test in comparisons:
                lines.append(
                    f"| {label} | {entry[label]['baseline']} | "
                    + " | ".join(_test_cells(test[name]) for name in test)
                    + " |"
                )
        if any(run.config.l1_penalty for run in members):
            points = {
                label: (
                    row["L1"]["mean"],
                    row["L1"]["high"] - row["L1"]["mean"],
                    row["success"]["mean"],
                    row["success"]["high"] - row["success"]["mean"],
                )
                for label, row in entry.items()
            }
            figure = tradeoff(
                points,
                f"{algorithm.upper()} {task}: bias vs reward shaping",
                out_dir / f"tradeoff-{algorithm}-{task}.png",
            )
            lines += ["", f"![success vs L1]({figure.name})"]
        if filmstrip_episodes and no_rendering:
            lines += ["", f"Filmstrips and video skipped: MuJoCo cannot render here ({no_rendering}); {INSTALL_HINT}."]
        elif filmstrip_episodes:
            figure = _filmstrip(members, out_dir / f"episodes-{algorithm}-{task}.png", f"{algorithm.upper()} {task}")
            lines += ["", f"![final episodes]({figure.name})"]
            compared = _comparison_video(members, out_dir / f"compare-{algorithm}-{task}.mp4")
            if compared is not None:
                video, (left, right) = compared
                lines += ["", f"[Side-by-side video, same task seed: {left} (left) vs {right} (right)]({video.name})"]
        if task == "pick-and-lift":
            tilts = grasp_tilt_summary(members)
            tilt_numbers[key] = {label: _tilt_numbers(values) for label, values in tilts.items()}
            figure = tilt_histogram(
                tilts, f"{algorithm.upper()} pick-and-lift: side of the grasp", out_dir / f"tilt-{algorithm}-{task}.png"
            )
            lines += [
                "",
                f"Approach tilt of the hand at the first grasp ({TILT_EPISODES} greedy episodes per run, all seeds "
                "pooled; > 0: the hand comes from the robot's right; see psrab.report.grasp):",
                "",
                "| condition | episodes grasped | median tilt (deg) | share from the left (< -10 deg) "
                "| share from the right (> 10 deg) |",
                "|---|---|---|---|---|",
            ]
            for label, numbers in tilt_numbers[key].items():
                lines.append(
                    f"| {label} | {numbers['grasped']} of {numbers['episodes']} | {numbers['median']:.1f} | "
                    f"{numbers['left_share']:.2f} | {numbers['right_share']:.2f} |"
                )
            lines += ["", f"![grasp tilt]({figure.name})", "", *distance_table(members)]
        if task in ("reach", "reach-obstacle"):
            lines += ["", *flip_table(members)]
        lines.append("")
    (out_dir / "report.json").write_text(
        json.dumps(
            {"raw_folders": [str(Path(d)) for d in experiment_dirs], **summary, "grasp_tilt_deg": tilt_numbers},
            indent=2,
        )
    )
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


TILT_EPISODES = 50
"""Greedy episodes per pick-and-lift run whose grasp tilt the report measures."""


def grasp_tilt_summary(members: list[Run]) -> dict[str, np.ndarray]:
    """Per condition, the approach tilts (degrees; NaN: no grasp) of ``TILT_EPISODES`` episodes of each run."""
    tilts: dict[str, list[np.ndarray]] = defaultdict(list)
    for run in sorted(members, key=lambda r: (r.condition, r.config.seed)):
        policy, _ = Policy.load(run.path / "policy.npz")
        tilts[run.condition].append(grasp_tilts(run.config, policy, TILT_EPISODES))
    return {label: np.concatenate(values) for label, values in tilts.items()}


FLIP_EPISODES = 100
"""Greedy episodes per reach run whose final hand orientation the report measures."""


def flip_table(members: list[Run]) -> list[str]:
    """Markdown lines: per condition, the share of greedy episodes that end with the hand flipped and the median
    down angle (seed means [95% bootstrap interval], per-seed values; Welch's test against the plain agent)."""
    shares: dict[str, list[float]] = defaultdict(list)
    medians: dict[str, list[float]] = defaultdict(list)
    conditions: dict[str, list[Run]] = defaultdict(list)
    for run in sorted(members, key=lambda r: (r.condition, r.config.seed)):
        conditions[run.condition].append(run)
        policy, _ = Policy.load(run.path / "policy.npz")
        angles = final_down_angles(run.config, policy, FLIP_EPISODES)
        shares[run.condition].append(float(np.mean(angles > FLIPPED_ANGLE)))
        medians[run.condition].append(float(np.median(angles)))
    lines = [
        f"The hand at the end of {FLIP_EPISODES} greedy episodes per run (the validation task seeds): share "
        f"flipped (approach axis more than {FLIPPED_ANGLE:g} deg from straight down; the Panda's upright reference "
        "pose holds it at 24 deg) and median angle from straight down; seed means [95% bootstrap interval], then the "
        "per-seed values; p: Welch's test of the per-seed shares against the plain agent (see psrab.report.hand_flip).",
        "",
        "| condition | n seeds | share flipped | per seed | median angle (deg) | p vs none |",
        "|---|---|---|---|---|---|",
    ]
    for label, values in shares.items():
        plain = plain_condition(conditions[label], conditions)
        test = None if plain is None else welch_test(np.array(values), np.array(shares[plain]))
        p = "" if test is None else ("n/a" if not np.isfinite(test.p_value) else f"{test.p_value:.2g}")
        lines.append(
            f"| {label} | {len(values)} | {seed_estimate(np.array(values))} | "
            + ", ".join(f"{v:.2f}" for v in values)
            + f" | {seed_estimate(np.array(medians[label]))} | {p} |"
        )
    return lines


def distance_table(members: list[Run]) -> list[str]:
    """Markdown lines: each condition's final success and table contact by the cube's distance from the base
    (all seeds pooled)."""
    lines = [
        "Final success / any table contact by the cube's horizontal distance from the robot base (final episodes, "
        "all seeds pooled; episodes in the bin: success rate / contact rate; see psrab.report.cube_distance):",
        "",
        "| condition | " + " | ".join(bin_labels()) + " |",
        "|---|" + "---|" * (len(DISTANCE_EDGES) - 1),
    ]
    columns: dict[str, list[tuple[np.ndarray, ...]]] = defaultdict(list)
    for run in members:
        success, contact = run.final["any_is_success"], run.final["any_table_contact"]
        columns[run.condition].append((cube_distances(run.config, len(success)), success, contact))
    for label, pairs in sorted(columns.items()):
        distances, success, contact = (np.concatenate(column) for column in zip(*pairs, strict=True))
        cells = [
            f"{count}: {rate:.2f} / {touch:.2f}" if count else "0: -"
            for (count, rate), (_, touch) in zip(
                means_by_distance(distances, success), means_by_distance(distances, contact), strict=True
            )
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _seed_std(row: dict[str, Any]) -> str:
    """The seed-to-seed standard deviation of final success, or why there is none (one seed)."""
    return "n/a (1 seed)" if len(row["seeds"]) < 2 else f"{row['success_seed_std']:.3f}"


def _tilt_numbers(values: np.ndarray) -> dict[str, float]:
    grasped = values[np.isfinite(values)]
    return {
        "episodes": int(values.size),
        "grasped": int(grasped.size),
        "median": float(np.median(grasped)) if grasped.size else float("nan"),
        "left_share": float(np.mean(grasped < -10)) if grasped.size else float("nan"),
        "right_share": float(np.mean(grasped > 10)) if grasped.size else float("nan"),
    }


def _test_cells(test: dict[str, float]) -> str:
    """Ratio, t (df) and p of one comparison, as three table cells (a ratio over a zero baseline: n/a)."""
    ratio = f"{test['ratio']:.3f}" if np.isfinite(test["ratio"]) else "n/a"
    if not np.isfinite(test["p_value"]):
        return f"{ratio} | n/a | n/a"
    return f"{ratio} | {test['t']:.2f} ({test['df']:.1f}) | {test['p_value']:.2g}"


def _seeds(members: list[Run]) -> list[int]:
    return sorted({run.config.seed for run in members})


def _filmstrip(members: list[Run], out: Path, title: str) -> Path:
    """Frames of the first validation episode of the lowest-seed run of each condition."""
    from psrab.run.evaluate import record_episode

    rows = {}
    for run in sorted(members, key=lambda r: (r.condition, r.config.seed)):
        if run.condition in rows:
            continue
        policy, _ = Policy.load(run.path / "policy.npz")
        frames, _ = record_episode(run.config, policy, width=240, height=180)
        rows[run.condition] = frames
    return filmstrip(rows, title, out)


def _comparison_video(members: list[Run], out: Path) -> tuple[Path, tuple[str, str]] | None:
    """The first validation episode of the lowest-seed run of the plain agent (or the first condition) and of
    the next condition (unshaped ones first: the bias against no bias), side by side; None when there is one
    condition only."""
    from psrab.run.video import render_runs

    first: dict[str, Run] = {}
    for run in sorted(
        members, key=lambda r: (r.config.l1_penalty > 0, r.config.bias.objective != "none", r.condition, r.config.seed)
    ):
        first.setdefault(run.condition, run)
    if len(first) < 2:
        return None
    (left, a), (right, b) = list(first.items())[:2]
    return render_runs([a.path, b.path], out, width=320, height=240), (left, right)
