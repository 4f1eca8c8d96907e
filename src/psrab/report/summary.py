"""The first step of ``psrab report``: every number (and every curve) the report shows, from the runs' stored files
alone, as one JSON-ready dict (written as ``report.json``; :mod:`psrab.report.render` draws the report from it).

Nothing here simulates: the hand flip, grasp tilt, cube distances and final joint positions come from each run's
``final_measures.npz`` (written when the run is evaluated, :mod:`psrab.run.final_measures`); a run without one (a
published run that kept no policy) is listed under ``not_stored`` of the measures it lacks. The L1 optimality gap
is computed from the stored final joint positions by kinematics only (:mod:`psrab.report.l1_gap`). Where the runs'
final episodes carry an env's summed control cost (``sum_reward_ctrl``: Gymnasium's MuJoCo envs), a section also
shows the return without it and the cost itself (:data:`CONTROL_COST_COLUMNS`), each tested against the plain agent.
"""

from __future__ import annotations

import os
import platform
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from psrab.integrations.gymnasium_task import is_gymnasium_task
from psrab.learn.metrics import SUM_INFO_KEYS
from psrab.report.conditions import COMPARED, FINAL_COLUMNS, Run, label_order, per_seed, plain_condition
from psrab.report.cube_distance import DISTANCE_EDGES, means_by_distance
from psrab.report.grasp import tilt_numbers
from psrab.report.hand_flip import flip_numbers
from psrab.report.l1_gap import run_gap
from psrab.report.stats import seed_estimate, welch_test
from psrab.run.machine_record import PACKAGES, cpu_model, package_version
from psrab.run.seeds import VALIDATION_SEED

CONTROL_COST_KEY = f"sum_{SUM_INFO_KEYS[0]}"
"""The per-episode array of ``final_episodes.npz`` that holds an env's control cost as a reward (its ``reward_ctrl``
summed over the episode; <= 0), where the env reports one (Gymnasium's MuJoCo envs; not psrab's or robosuite's)."""
CONTROL_COST_COLUMNS: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "return without control cost": lambda returns, ctrl: returns - ctrl,
    "control cost": lambda returns, ctrl: -ctrl,
}
"""The columns a section gets where its runs' final episodes carry :data:`CONTROL_COST_KEY`: per episode, the return
less the summed ``reward_ctrl`` (the task's own reward terms: Pusher's distance terms), and the control cost itself
(minus that sum, >= 0), both in reward per episode; a run without the key has n/a."""

CURVE_COLUMNS = (
    "episodes",
    "val_success_rate",
    "val_l1",
    "val_reward_per_step",
    "val_episode_return",
    "val_critic_over_return",
)
"""The metrics.csv columns the learning curves draw (the last only where ``validation.critic_check`` logged it)."""


def machine() -> dict[str, Any]:
    """The machine the report's numbers were computed on: platform, cores, CPU, Python, package versions."""
    return {
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "cpu_model": cpu_model(),
        "python": platform.python_version(),
        "packages": {name: package_version(name) for name in PACKAGES},
    }


def summarise(runs: list[Run], experiment_dirs: list[Path]) -> dict[str, Any]:
    """The report's numbers: ``raw_folders``, ``machine`` and per (algorithm, task) ``sections``: per condition the
    final-episode estimates, tests against the plain agent, the runs' last validations, the stored measures and the
    L1 optimality gap; the learning curves; and which runs (the lowest seed with a policy) the filmstrips and video
    replay."""
    groups: dict[tuple[str, str], dict[str, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for run in sorted(runs, key=lambda r: (r.condition, r.config.seed)):
        groups[run.config.algorithm, run.config.task][run.condition].append(run)
    sections = {
        f"{algorithm}/{task}": _section(
            algorithm, task, dict(sorted(conditions.items(), key=lambda item: label_order(item[0])))
        )
        for (algorithm, task), conditions in sorted(groups.items())
    }
    return {"raw_folders": [str(Path(d)) for d in experiment_dirs], "machine": machine(), "sections": sections}


def _section(algorithm: str, task: str, conditions: dict[str, list[Run]]) -> dict[str, Any]:
    control_cost = any(CONTROL_COST_KEY in run.final for runs in conditions.values() for run in runs)
    compared = {name: key for name, key in FINAL_COLUMNS if name in COMPARED}
    if control_cost:
        compared.update({"return": "returns", **dict.fromkeys(CONTROL_COST_COLUMNS)})
    entry = {label: _condition(members, control_cost) for label, members in conditions.items()}
    for label, members in conditions.items():
        plain = plain_condition(members, conditions)
        if plain is not None:
            entry[label]["baseline"] = plain
            entry[label]["vs_none"] = {
                name: {
                    "ratio": entry[label][name]["mean"] / entry[plain][name]["mean"]
                    if entry[plain][name]["mean"]
                    else float("nan"),
                    **vars(welch_test(_per_seed(members, name, key), _per_seed(conditions[plain], name, key))),
                }
                for name, key in compared.items()
            }
            if "hand_flip" in entry[label] and "hand_flip" in entry[plain]:
                test = welch_test(
                    np.array(entry[label]["hand_flip"]["per_seed"]), np.array(entry[plain]["hand_flip"]["per_seed"])
                )
                entry[label]["hand_flip"]["p_vs_none"] = test.p_value
    members = [run for runs in conditions.values() for run in runs]
    return {
        "algorithm": algorithm,
        "task": task,
        "reward_key": "val_reward_per_step" if algorithm == "td3" else "val_episode_return",
        "seeds": sorted({run.config.seed for run in members}),
        "shaping": any(run.config.l1_penalty for run in members),
        "conditions": entry,
        "curves": {
            label: [{key: run.curves[key].tolist() for key in CURVE_COLUMNS if key in run.curves} for run in runs]
            for label, runs in conditions.items()
        },
        "replayed": {
            label: str(replayable[0].path)
            for label, runs in conditions.items()
            if (replayable := [run for run in runs if (run.path / "policy.npz").is_file()])
        },
        "compared": compared_runs(conditions),
        "not_stored": _not_stored(task, conditions),
        "psrab_task": not is_gymnasium_task(task),
        "control_cost": control_cost,
    }


def _per_seed(runs: list[Run], name: str, key: str | None) -> np.ndarray:
    """One value per run of the column ``name``: the mean over its final episodes of the array ``key``, or for a
    column of :data:`CONTROL_COST_COLUMNS` (``key`` None) of its per-episode value (NaN where the run lacks it)."""
    if key is not None:
        return per_seed(runs, key)
    value = CONTROL_COST_COLUMNS[name]
    return np.array(
        [
            np.nanmean(value(run.final["returns"], run.final[CONTROL_COST_KEY]))
            if CONTROL_COST_KEY in run.final
            else np.nan
            for run in runs
        ]
    )


def _condition(members: list[Run], control_cost: bool) -> dict[str, Any]:
    """One condition's numbers (``members``: its runs, by seed; ``control_cost``: with the estimates of
    :data:`CONTROL_COST_COLUMNS`)."""
    last = [run.curves for run in members]
    row: dict[str, Any] = {
        "seeds": [run.config.seed for run in members],
        "l1_penalty": members[0].config.l1_penalty,
        "episodes": int(members[0].curves["episodes"][-1]),
        "wall_time_s": float(sum(run.curves["wall_time_s"][-1] for run in members)),
        "last_validation_success": float(np.mean([c["val_success_rate"][-1] for c in last])),
        "last_validation_l1": float(np.mean([c["val_l1"][-1] for c in last])),
        "success_seed_std": float(np.std(per_seed(members, "any_is_success"), ddof=1))
        if len(members) > 1
        else float("nan"),
        **{name: vars(seed_estimate(per_seed(members, key))) for name, key in FINAL_COLUMNS},
        **{name: vars(seed_estimate(_per_seed(members, name, None))) for name in CONTROL_COST_COLUMNS if control_cost},
        "runs": [
            {
                "seed": run.config.seed,
                "path": str(run.path),
                "last_validation": [float(run.curves[key][-1]) for key in _LAST_VALIDATION],
            }
            for run in members
        ],
    }
    measured = [run for run in members if _has(run, "final_qpos")]
    if measured:
        gaps = [run_gap(run.config, run.measures["final_qpos"]) for run in measured]
        row["l1_gap"] = {
            "seeds": [run.config.seed for run in measured],
            "ratio": vars(seed_estimate(np.array([gap["ratio"] for gap in gaps]))),
            "per_seed": gaps,
        }
    flipped = [run for run in members if _has(run, "final_down_angle")]
    if flipped and members[0].config.task != "pick-and-lift":
        numbers = np.array([flip_numbers(run.measures["final_down_angle"]) for run in flipped])
        row["hand_flip"] = {
            "seeds": [run.config.seed for run in flipped],
            "episodes": int(sum(run.measures["final_down_angle"].size for run in flipped)),
            "share": vars(seed_estimate(numbers[:, 0])),
            "per_seed": numbers[:, 0].tolist(),
            "median_angle": vars(seed_estimate(numbers[:, 1])),
        }
    tilted = [run for run in members if _has(run, "grasp_tilt")]
    if tilted:
        tilts = np.concatenate([run.measures["grasp_tilt"] for run in tilted])
        row["grasp_tilt"] = {
            "seeds": [run.config.seed for run in tilted],
            "tilts": tilts.tolist(),
            **tilt_numbers(tilts),
        }
    placed = [run for run in members if _has(run, "cube_distance")]
    if placed:
        distances = np.concatenate([run.measures["cube_distance"] for run in placed])
        success = np.concatenate([run.final["any_is_success"] for run in placed])
        contact = np.concatenate([run.final["any_table_contact"] for run in placed])
        row["cube_distance"] = {
            "seeds": [run.config.seed for run in placed],
            "edges": list(DISTANCE_EDGES),
            "bins": [
                [count, rate, touch]
                for (count, rate), (_, touch) in zip(
                    means_by_distance(distances, success), means_by_distance(distances, contact), strict=True
                )
            ],
        }
    return row


_LAST_VALIDATION = ("val_success_rate", "val_l1", "val_table_contact_rate")
"""The last validation's numbers each run shows: success, L1, table contact."""
MEASURES = {"l1_gap": "final_qpos", "hand_flip": "final_down_angle", "grasp_tilt": "grasp_tilt"}
"""The report's stored measures (name -> key of final_measures.npz) that a run may lack."""


def _has(run: Run, key: str) -> bool:
    """Whether the run stores ``key`` for its final episodes (the same task seeds as final_episodes.npz)."""
    if key not in run.measures:
        return False
    episodes = len(run.final["returns"])
    seeds = run.measures["seeds"]
    if not np.array_equal(seeds, VALIDATION_SEED + np.arange(episodes)):
        raise ValueError(
            f"{run.path}: final_measures.npz holds task seeds {seeds[0]}..{seeds[-1]} ({len(seeds)}), "
            f"not the final episodes' {VALIDATION_SEED}..{VALIDATION_SEED + episodes - 1}: re-measure it with "
            f"psrab evaluate {run.path} --final"
        )
    return True


def _not_stored(task: str, conditions: dict[str, list[Run]]) -> dict[str, list[str]]:
    """Per measure the section shows, the runs (folder names) that lack it (a Gymnasium task shows none)."""
    if is_gymnasium_task(task):
        return {}
    names = ["l1_gap", "grasp_tilt", "cube_distance"] if task == "pick-and-lift" else ["l1_gap", "hand_flip"]
    keys = {**MEASURES, "cube_distance": "cube_distance"}
    missing = {
        name: [run.path.name for runs in conditions.values() for run in runs if keys[name] not in run.measures]
        for name in names
    }
    return {name: runs for name, runs in missing.items() if runs}


def compared_runs(conditions: dict[str, list[Run]]) -> dict[str, Any] | None:
    """The two runs of the side-by-side video: the lowest-seed runs (with a policy) of the plain agent (or the first
    condition) and of the next condition (unshaped ones first: the bias against no bias); None with one condition."""
    first: dict[str, Run] = {}
    for run in sorted(
        (run for runs in conditions.values() for run in runs if (run.path / "policy.npz").is_file()),
        key=lambda r: (
            r.config.l1_penalty > 0,
            r.config.bias.objective != "none",
            label_order(r.condition),
            r.config.seed,
        ),
    ):
        first.setdefault(run.condition, run)
    if len(first) < 2:
        return None
    (left, a), (right, b) = list(first.items())[:2]
    return {"labels": [left, right], "runs": [str(a.path), str(b.path)]}
