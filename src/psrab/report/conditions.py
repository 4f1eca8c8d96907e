"""The runs of a report and their conditions.

Runs are grouped into conditions by their whole configuration less the fields that do not change a run
(:data:`IGNORED_FIELDS`), so runs that differ in any learner, robot, grasp, demonstration or bias setting are
never pooled; each condition's label names the fields in which the conditions of its (algorithm, task) differ.
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from psrab.learn.metrics import METRICS, RENAMED_COLUMNS
from psrab.run.config import TrainConfig, read_run_config, to_dict
from psrab.run.experiment import FINAL_EPISODES_FILE
from psrab.run.final_measures import FINAL_MEASURES_FILE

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
    """One finished run: its configuration, its metrics.csv columns, its final episodes, what was measured of them
    (``final_measures.npz``, :mod:`psrab.run.final_measures`; empty where the run has none), and the label of its
    condition (set by :func:`label_conditions`)."""

    path: Path
    config: TrainConfig
    curves: dict[str, np.ndarray]
    final: dict[str, np.ndarray]
    measures: dict[str, np.ndarray] = field(default_factory=dict)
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
    if all(weight == 1.0 for weight in config.bias.weights):
        data["bias"]["weights"] = []  # W = I, whether given as ones or left to the default
    if config.bias.objective == "none":
        data["bias"] = {name: data["bias"][name] for name in ("objective", "reference_pose", "weights")}
    flat: dict[str, Any] = {}
    for name, value in data.items():
        items = value.items() if isinstance(value, dict) else [("", value)]
        for part, entry in items:
            flat[f"{name}.{part}" if part else name] = tuple(entry) if isinstance(entry, list) else entry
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
    if name == "bias.task_space":
        return f"task space {value}"
    if name == "bias.critic":
        return "critic row" if value else ""
    if name == "bias.reference_pose":
        return "q_ref (" + ", ".join(f"{q:g}" for q in value) + ")" if value else ""
    if name == "l1_penalty":
        return f"L1 penalty {value:g}" if value else ""
    if name == "td3.demo_tilt_gain":
        return "" if value is None else f"demos steer the tilt at {value:g}/s"
    return f"{name} {value}"


def label_order(label: str) -> tuple[tuple[str, float], ...]:
    """The key that sorts condition labels as text but for their numbers, which sort as numbers ("alpha 2" before
    "alpha 10", "alpha 0.25" before "alpha 0.5"): one item per character, (character, 0), and one per number,
    ("0", value), so that a number sorts among the other characters where a digit would."""
    key: list[tuple[str, float]] = []
    for index, part in enumerate(_NUMBER.split(label)):
        key.extend([("0", float(part))] if index % 2 else [(character, 0.0) for character in part])
    return tuple(key)


_NUMBER = re.compile(r"(-?\d+(?:\.\d+)?(?:e[-+]?\d+)?)")
"""A number of a label as :func:`_describe` writes it (``:g`` or a field's repr): 10, 0.25, -0.3, 1e-05."""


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
            final, measures = _arrays(path / FINAL_EPISODES_FILE), _arrays(path / FINAL_MEASURES_FILE)
            runs.append(Run(path, config, read_curves(path / "metrics.csv", config), final, measures))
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


def _arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of an ``.npz`` file (empty where there is none)."""
    if not path.is_file():
        return {}
    with np.load(path) as archive:
        return {key: archive[key] for key in archive.files}
