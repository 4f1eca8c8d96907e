"""Experiment specs (``configs/*.toml``): a grid of training runs with a ``quick`` and a ``paper`` budget.

A spec names the runs of one paper figure (or of our reward-shaping baseline)::

    name = "fig2-reach"
    description = "..."
    figure = "learning-curves"          # how `psrab report` shows it: learning-curves, behaviour, shaping
    [grid]                              # every combination is one run
    algorithm = ["td3", "es"]
    task = ["reach"]
    robot = ["panda", "iiwa14"]         # optional (default: the Panda); every robot must do every task
    bias = ["none", "reference"]
    seed = [0, 1, 2]
    [budgets.quick]                     # TrainConfig fields over the `quick` preset (tables for nested ones)
    total_episodes = 1600
    [budgets.paper]                     # ... over the `paper` preset

TOML has no null: a field that may be None (``td3.demo_tilt_gain``, ``bias.max_speed``) is unset with the string
``"none"`` (``demo_tilt_gain = "none"``, ``max_speed = "none"`` in the grid or a condition), so that a spec can take
back a preset's value. A field that takes the string itself keeps it (``bias.objective``: the plain agent); for any
other field ``"none"`` is refused.

A budget sets any TrainConfig field but those the experiment sets (:data:`SET_BY_THE_EXPERIMENT`: the algorithm,
task, preset, run name and folder). The fields of the grid's and the conditions' keys (:data:`POINT_FIELDS`: the
bias's objective, ``l1_penalty``, ``seed``, ...) and the spec's ``reference_pose`` a budget may set too: then they
hold for every run, and a grid point or condition that sets one of them to another value is refused, naming both.

Instead of spanning ``bias`` and ``l1_penalty`` in the grid, a spec may list ``[[conditions]]`` (tables
of ``bias``, ``l1_penalty``, ``step_size``, ``log_loss``, ``max_speed``, ``task_space`` and ``critic``), each combined
with every grid point: the reward-shaping baseline's "no bias, penalty w" conditions beside "bias, no penalty", an
alpha sweep, or the task spaces. A run's name is ``<algorithm>-<task>-<bias>-pen<penalty>-seed<seed>``, with
``-alpha<step size>``, ``-log``, ``-cap<max speed>`` (``-nocap`` for ``"none"``), ``-<task space>`` and ``-critic``
added where the point sets them, and the robot after the task when it is not the Panda
(``td3-reach-iiwa14-reference-pen0-seed0``); a Gymnasium id's ``:`` and ``/`` are written ``-``. The Panda's
runs keep the names they had before robots were part of the grid, so finished and interrupted experiments are still
found and resumed.

``run_experiment`` runs every run of a spec; finished runs are skipped and interrupted ones resumed, so
the same command continues an experiment after any interruption. Each finished run also gets
``final_episodes.npz``: per-episode results of ``final_episodes`` greedy episodes, for the report's
confidence intervals and tests, and ``final_measures.npz``: the final joint positions, hand angles and layouts of the
same episodes (:mod:`psrab.run.final_measures`), so that the report does not simulate.
"""

from __future__ import annotations

import dataclasses
import itertools
import shutil
import tomllib
import typing
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from psrab.run.config import TrainConfig, preset, read_run_config, replace, task_folder_part
from psrab.run.env_from_config import make_env
from psrab.run.final_measures import FINAL_EPISODES_FILE, FINAL_MEASURES_FILE, is_finished, measure_final_episodes
from psrab.run.policy import Policy
from psrab.run.presets import PRESET_NAMES
from psrab.run.train import train
from psrab.run.validation import validation_episodes

SPEC_KEYS = {
    "name",
    "description",
    "figure",
    "grid",
    "conditions",
    "budgets",
    "final_episodes",
    "reference_pose",
    "filmstrip",
}
CONDITION_KEYS = {"bias", "l1_penalty", "step_size", "log_loss", "max_speed", "task_space", "critic"}
GRID_KEYS = {"algorithm", "task", "robot", "bias", "seed", "l1_penalty", "step_size", "max_speed"}
POINT_FIELDS = {
    "robot": ("robot", str),
    "seed": ("seed", int),
    "l1_penalty": ("l1_penalty", float),
    "bias": ("bias.objective", str),
    "step_size": ("bias.step_size", float),
    "log_loss": ("bias.log_loss", bool),
    "max_speed": ("bias.max_speed", float),
    "task_space": ("bias.task_space", str),
    "critic": ("bias.critic", bool),
}
"""What a grid point's (or a condition's) key sets: the TrainConfig field (a dotted path) and the kind of its value.
A budget may set these fields too where the grid and the conditions do not, or to the same value."""
SET_BY_THE_EXPERIMENT = ("algorithm", "task", "preset", "run_name", "runs_dir")
"""TrainConfig fields that no budget sets: the grid's algorithm and task, the budget's preset, the run's name and
folder."""
NAMELESS_ROBOT = "panda"
"""The robot whose run names leave the robot out (every run was the Panda's before robots joined the grid)."""
FIGURES = {"learning-curves", "behaviour", "shaping"}
BUDGETS = set(PRESET_NAMES)
"""A spec's budgets: one per preset, each a set of TrainConfig fields over that preset (which holds the rest)."""
UNSET = "none"
"""A spec's value for None (TOML has none): it unsets a field that may be None, e.g. ``td3.demo_tilt_gain``."""


@dataclass(frozen=True)
class ExperimentSpec:
    """A parsed spec. ``runs(budget)`` gives the TrainConfig of every run."""

    name: str
    description: str
    figure: str
    grid: dict[str, list[Any]]
    budgets: dict[str, dict[str, Any]]
    conditions: tuple[dict[str, Any], ...] = ({},)
    final_episodes: int = 200
    reference_pose: tuple[float, ...] | None = None
    filmstrip: bool = False

    def __post_init__(self) -> None:
        if self.final_episodes < 1:  # a run would train, then fail to measure its final episodes
            raise ValueError(f"spec {self.name!r}: 'final_episodes' must be >= 1, got {self.final_episodes}")

    def runs(self, budget: str, out_dir: str | Path) -> list[TrainConfig]:
        """One configuration per grid point, written under ``out_dir/<spec name>/``.

        Raises:
            ValueError: naming the key, for an unknown budget, a budget that sets what the experiment sets
                (:data:`SET_BY_THE_EXPERIMENT`), a field that the budget and the grid point set to different values,
                or a value of the wrong kind.
        """
        if budget not in self.budgets:
            raise ValueError(f"spec {self.name!r} has no budget {budget!r}; it has {sorted(self.budgets)}")
        overrides, where = self.budgets[budget], f"budgets.{budget}"
        for key in SET_BY_THE_EXPERIMENT:
            if key in overrides:
                raise ValueError(
                    f"'{where}.{key}' is set by the experiment (the grid's algorithm and task, the budget's preset, "
                    "the run's name and folder), not by a budget"
                )
        keys = sorted(self.grid, key=lambda key: (key != "seed", key))  # seed by seed: all conditions of seed 0 first
        configs = []
        for values, (index, condition) in itertools.product(
            itertools.product(*(self.grid[k] for k in keys)), enumerate(self.conditions)
        ):
            point = {**dict(zip(keys, values, strict=True)), **condition}
            sources = {
                **{key: f"grid.{key}" for key in keys},
                **{key: f"conditions[{index}].{key}" for key in condition},
            }
            changes = {
                POINT_FIELDS[key][0]: (point[key], sources[key], POINT_FIELDS[key][1])
                for key in point
                if key in POINT_FIELDS
            }
            if self.reference_pose is not None:
                changes["bias.reference_pose"] = (self.reference_pose, "reference_pose", tuple)
            config = _apply(
                preset(budget, point["algorithm"], point["task"]), _merged(overrides, changes, where), where
            )
            bias = config.bias
            robot_part = "" if config.robot == NAMELESS_ROBOT else f"-{config.robot}"
            name = f"{config.algorithm}-{task_folder_part(config.task)}{robot_part}-{bias.objective}"
            name += f"-pen{config.l1_penalty:g}-seed{config.seed}"
            name += f"-alpha{bias.step_size:g}" if "step_size" in point else ""
            name += "-log" if point.get("log_loss") else ""
            name += ("-nocap" if bias.max_speed is None else f"-cap{bias.max_speed:g}") if "max_speed" in point else ""
            name += f"-{bias.task_space}" if "task_space" in point else ""
            name += "-critic" if point.get("critic") else ""
            configs.append(replace(config, run_name=name, runs_dir=str(Path(out_dir) / self.name)))
        return configs


def load_spec(path: str | Path) -> ExperimentSpec:
    """Parse and check a spec file; a malformed one is refused with the offending key named."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"{path}: not valid TOML ({error})") from error
    for key in data:
        if key not in SPEC_KEYS:
            raise ValueError(f"{path}: unknown key {key!r}; a spec has {sorted(SPEC_KEYS)}")
    for key in ("name", "grid", "budgets"):
        if key not in data:
            raise ValueError(f"{path}: missing key {key!r}")
    figure = data.get("figure", "learning-curves")
    if figure not in FIGURES:
        raise ValueError(f"{path}: figure = {figure!r} is not one of {sorted(FIGURES)}")
    grid = data["grid"]
    for key, values in grid.items():
        if key not in GRID_KEYS:
            raise ValueError(f"{path}: unknown key 'grid.{key}'; the grid spans {sorted(GRID_KEYS)}")
        if not isinstance(values, list) or not values:
            raise ValueError(f"{path}: grid.{key} must be a non-empty list, got {values!r}")
    for key in ("algorithm", "task"):
        if key not in grid:
            raise ValueError(f"{path}: missing key 'grid.{key}'")
    conditions = data.get("conditions", [{}])
    for index, condition in enumerate(conditions):
        for key in condition:
            if key not in CONDITION_KEYS or key in grid:
                allowed = sorted(CONDITION_KEYS - set(grid))
                raise ValueError(f"{path}: unknown key 'conditions[{index}].{key}'; a condition sets {allowed}")
    for budget in data["budgets"]:
        if budget not in BUDGETS:
            raise ValueError(f"{path}: unknown key 'budgets.{budget}'; budgets are {sorted(BUDGETS)}")
    spec = ExperimentSpec(
        name=data["name"],
        description=data.get("description", ""),
        figure=figure,
        grid=grid,
        budgets=data["budgets"],
        conditions=tuple(conditions),
        final_episodes=int(data.get("final_episodes", 200)),
        reference_pose=tuple(data["reference_pose"]) if "reference_pose" in data else None,
        filmstrip=bool(data.get("filmstrip", False)),
    )
    for budget in spec.budgets:
        try:
            spec.runs(budget, ".")
        except (TypeError, ValueError) as error:
            raise ValueError(f"{path}: {error}") from error
    return spec


def _merged(overrides: dict[str, Any], changes: dict[str, tuple[Any, str, type]], where: str) -> dict[str, Any]:
    """A budget's ``overrides`` (nested tables) with the grid point's ``changes`` (field path -> value, where it is
    set, its kind) over them: a field that both set must be equal in both.

    Raises:
        ValueError: naming both keys where the budget and the point set one field to different values, or the key
            of a value of the wrong kind.
    """
    merged = dict(overrides)
    for path, (raw, source, kind) in changes.items():
        *tables, key = path.split(".")
        owner: type = TrainConfig
        table = merged
        for name in tables:
            owner = typing.get_type_hints(owner)[name]
            inner = table.get(name, {})
            if not isinstance(inner, dict):
                break  # not a table: _apply names it
            table[name] = dict(inner)
            table = table[name]
        else:
            value = _typed(_field_value(owner, key, raw, source), kind, source)
            if key in table:
                given = _typed(_field_value(owner, key, table[key], f"{where}.{path}"), kind, f"{where}.{path}")
                if given != value:
                    raise ValueError(
                        f"'{where}.{path}' = {table[key]!r} and '{source}' = {raw!r} both set {path}: set it in one "
                        "place"
                    )
            table[key] = value
    return merged


def _typed(value: Any, kind: type, where: str) -> Any:
    """``value`` (None: unset) as a ``kind`` (an int for a float too, as a float); a ``ValueError`` naming ``where``
    for a value of another kind."""
    counted_truth = isinstance(value, bool) and kind is not bool  # true is an int to Python, not to a spec
    if value is None or (isinstance(value, kind) and not counted_truth):
        return value
    if kind is float and isinstance(value, int) and not counted_truth:
        return float(value)
    expected = {float: "a number", int: "an integer", bool: "true or false", str: "a string", tuple: "a list"}[kind]
    raise ValueError(f"'{where}' must be {expected}, got {value!r}")


def _apply(config: Any, overrides: dict[str, Any], where: str) -> Any:
    """``config`` with ``overrides`` (nested dicts for nested dataclasses); unknown fields are named."""
    fields = {f.name: f for f in dataclasses.fields(config)}
    changes = {}
    for key, value in overrides.items():
        if key not in fields:
            raise ValueError(f"unknown key '{where}.{key}'; {type(config).__name__} has {sorted(fields)}")
        current = getattr(config, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise ValueError(f"'{where}.{key}' must be a table of {type(current).__name__} fields")
            changes[key] = _apply(current, value, f"{where}.{key}")
        else:
            changes[key] = _field_value(type(config), key, value, f"{where}.{key}")
    return dataclasses.replace(config, **changes)


def _field_value(owner: type, key: str, value: Any, where: str) -> Any:
    """``value`` of a spec as field ``key`` of dataclass ``owner`` takes it: None for ``"none"`` where the field may
    be None and takes no string (``bias.objective = "none"`` is the plain agent, not None), a list as a tuple.

    Raises:
        ValueError: naming ``where`` for ``"none"`` where the field cannot be None.
    """
    hint = typing.get_type_hints(owner)[key]
    takes_the_string = hint is str or (typing.get_origin(hint) is typing.Literal and UNSET in typing.get_args(hint))
    if value == UNSET and not takes_the_string:
        if type(None) not in typing.get_args(hint):
            raise ValueError(
                f"'{where}' = {UNSET!r}: {UNSET!r} unsets only a field that may be None, and "
                f"{owner.__name__}.{key} is {getattr(hint, '__name__', hint)}"
            )
        return None
    return tuple(value) if isinstance(value, list) else value


def run_status(config: TrainConfig) -> str:
    """``finished``, ``interrupted`` (has a checkpoint) or ``new``."""
    run_dir = Path(config.runs_dir) / config.name
    if is_finished(run_dir):
        return "finished"
    if (run_dir / "checkpoint.npz").exists():
        return "interrupted"
    return "new"


def finish_run(config: TrainConfig, episodes: int) -> Path:
    """Write ``final_episodes.npz``, per-episode results of the final policy over the validation seeds
    (:func:`final_episode_arrays`), and ``final_measures.npz``, what the report shows of the same episodes
    (:mod:`psrab.run.final_measures`)."""
    run_dir = Path(config.runs_dir) / config.name
    policy, _ = Policy.load(run_dir / "policy.npz")
    np.savez(run_dir / FINAL_EPISODES_FILE, **final_episode_arrays(config, policy, episodes))
    np.savez(run_dir / FINAL_MEASURES_FILE, **measure_final_episodes(config, policy, episodes))
    return run_dir


def final_episode_arrays(config: TrainConfig, policy: Policy, episodes: int) -> dict[str, np.ndarray]:
    """The arrays of ``final_episodes.npz``: ``episodes`` greedy episodes of ``policy`` on the run's unshaped env,
    episode i on the validation seed ``VALIDATION_SEED + i``, each array ``(episodes,)``: ``returns`` (the task
    reward), ``lengths`` (steps) and the info aggregates the env reports, ``final_<key>``, ``any_<key>`` and
    ``sum_<key>`` (:mod:`psrab.learn.metrics`; e.g. a Gymnasium env's ``sum_reward_ctrl``, its control cost summed
    over the episode)."""
    env = make_env(config, min(config.num_envs, max(episodes, 1)), shaped=False)
    evaluation = validation_episodes(env, policy, episodes)
    env.close()
    arrays = {"returns": evaluation.returns[0], "lengths": evaluation.lengths[0]}
    for prefix, table in (("final", evaluation.final_info), ("any", evaluation.any_info), ("sum", evaluation.sum_info)):
        arrays.update({f"{prefix}_{key}": values[0] for key, values in table.items()})
    return arrays


REPRODUCED = {"rtol": 1e-4, "atol": 1e-6}
"""How close a finished run's final episodes, run again, must come to the stored ones (``np.allclose``) for
:func:`measure_finished_run` to add to them: the published Pusher-v5 runs, run again on this machine with the psrab
and mujoco they were trained with, give their returns (about -35) within 1.3e-3 (4 of 6 runs within 3e-5), not bit
for bit; mujoco 4.2 for 4.1 moves them by up to 0.06, the exact torque bias for the old one by up to 7."""


def measure_finished_run(run_dir: str | Path) -> Path:
    """(Re)measure a finished run's final episodes (``psrab evaluate RUN --final``) over as many episodes as its
    ``final_episodes.npz`` holds, with its last policy (``policy.npz``); return the path of ``final_measures.npz``.

    With the policy, ``final_measures.npz`` is written anew, and the episodes are run again
    (:func:`final_episode_arrays`) for the aggregates that a run written by an older psrab lacks
    (``sum_reward_ctrl``): they are added to ``final_episodes.npz``, its stored arrays kept as they are, only where
    the run again reproduces every stored array within :data:`REPRODUCED`. Where it does not (the run's env or
    bias changed since it was trained: they would belong to other episodes), ``final_episodes.npz`` is left as it was
    and a ``UserWarning`` names the arrays that differ. Without the policy (published runs that kept only a few
    policies) only the layouts' measures are written."""
    run_dir = Path(run_dir)
    final = run_dir / FINAL_EPISODES_FILE
    if not final.is_file():
        raise FileNotFoundError(f"{run_dir} has no {FINAL_EPISODES_FILE}: it is not a finished run")
    with np.load(final) as archive:
        stored = {key: archive[key] for key in archive.files}
    episodes = len(stored["returns"])
    config = read_run_config(run_dir)
    policy_path = run_dir / "policy.npz"
    policy = Policy.load(policy_path)[0] if policy_path.is_file() else None
    path = run_dir / FINAL_MEASURES_FILE
    np.savez(path, **measure_final_episodes(config, policy, episodes))
    if policy is None:
        return path
    arrays = final_episode_arrays(config, policy, episodes)
    differing = [
        f"{key} differs from the stored one by up to {np.nanmax(np.abs(arrays[key] - value)):g}"
        if key in arrays
        else f"{key} is no longer reported"
        for key, value in stored.items()
        if key not in arrays or not np.allclose(arrays[key], value, equal_nan=True, **REPRODUCED)
    ]
    if differing:
        warnings.warn(
            f"{run_dir}: its final episodes no longer reproduce with its policy ({'; '.join(differing)}): its env or "
            f"its bias changed since it was trained; {FINAL_EPISODES_FILE} left as it was, without "
            f"{', '.join(sorted(set(arrays) - set(stored))) or 'new arrays'}",
            stacklevel=2,
        )
    elif set(arrays) - set(stored):
        np.savez(final, **{**arrays, **stored})
    return path


def parse_shard(text: str) -> tuple[int, int]:
    """``"K/N"`` as (K, N), 0 <= K < N; a ``ValueError`` names the text otherwise."""
    try:
        index, count = (int(part) for part in text.split("/"))
    except ValueError:
        raise ValueError(f"shard must be K/N with integers 0 <= K < N, got {text!r}") from None
    if not 0 <= index < count:
        raise ValueError(f"shard must be K/N with integers 0 <= K < N, got {text!r}")
    return index, count


def run_experiment(
    spec: ExperimentSpec,
    budget: str,
    out_dir: str | Path,
    show_progress: bool = True,
    shard: tuple[int, int] = (0, 1),
) -> list[Path]:
    """Run every run of ``spec`` under ``out_dir/<name>/``: skip finished ones, resume interrupted ones.

    ``shard`` (K, N) runs only the runs K, K + N, K + 2N, ... of the spec's list, so that N processes (one per
    core, say) share one experiment without running the same run twice.
    """
    run_dirs = []
    configs = spec.runs(budget, out_dir)
    for index, config in enumerate(configs, 1):
        if (index - 1) % shard[1] != shard[0]:
            continue
        status = run_status(config)
        run_dir = Path(config.runs_dir) / config.name
        print(f"[{index}/{len(configs)}] {config.name}: {status}", flush=True)
        if status == "new" and run_dir.exists():
            shutil.rmtree(run_dir)  # stopped before its first checkpoint: nothing was trained yet
        if status != "finished":
            train(config, resume=status == "interrupted", show_progress=show_progress)
            finish_run(config, spec.final_episodes)
        run_dirs.append(Path(config.runs_dir) / config.name)
    return run_dirs
