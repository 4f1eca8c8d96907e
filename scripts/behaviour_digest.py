"""A digest of what psrab does, to show that a refactor changes none of its numbers (issue 32, part B, item 5).

Each *case* is one seeded piece of behaviour, reduced to a sha256 of every number it produced:

- ``env/<robot>/<task>/<objective>/<single|batched>[/<task space>/ms=<max speed>]``: an env built by
  ``psrab.envs.factory.make_arm_env`` (single: ``num_envs=None``; batched: B = 3) for every robot x task x bias
  objective (``none`` and every shipped objective) x single/batched x task space x bias max speed (inf, 0.3 rad/s);
  ``env-option/...``: a few more of its options (log loss, step size, weights, reference pose, the L1 reward
  penalty, the attach grasp, physics threads), ``episode/...``: whole episodes, stepped until every one ended.
  Each case resets with a seed, takes 20 seeded random actions (a numpy Generator seeded from the case's name,
  joint entries up to 1.25 x the action bounds so that the clipping is exercised), resets again without a seed and
  takes 5 more. Hashed: the spaces, every observation, reward, terminated, truncated and every info key's value.
- ``gym.make/<id>``, ``gym.make_vec/<id>[/...]``: the same through the Gymnasium ids ``import psrab`` registers.
- ``train/<name>/...``: a few hundred env steps of ``psrab train`` (TD3 on reach, plain, with the critic bias and
  n-step returns, resumed; TD3 on pick-and-lift with hindsight goals, demonstrations and behaviour cloning; TD3 on
  reach-obstacle on the iiwa; OpenAI-ES on reach) in a temporary folder, through the command line: every array of
  ``checkpoint.npz``, ``policy.npz`` and ``policy_best.npz`` (sorted by name, their JSON headers without wall times)
  and ``metrics.csv`` without its wall-time column.
- ``spec/<spec>/<budget>``: every run configuration each shipped ``configs/*.toml`` expands to (run names included).
- ``evaluate/<published run>/...``: committed runs of ``docs/results/raw`` (config.json + policy.npz, copied to a
  temporary folder) evaluated greedily by ``psrab.run.evaluate``: ``evaluate_run``'s means, and through
  ``greedy_episodes`` every step's info and each episode's length and final info.

A combination the code refuses (``TypeError``/``ValueError`` while building the env, e.g. the obstacle objective
in a scene without obstacles, or pick-and-lift on the gripperless iiwa) is a case too: its digest is that of the
error's type and message. Any other exception is recorded the same way and listed in the header as an error.

Arrays are hashed with their dtype and shape (an observation turned from float32 into float64 is a change), dicts
by sorted key. The digests are only comparable on one machine with the same package versions (MuJoCo, numpy and
JAX round differently across CPUs and versions): the JSON's ``__header__`` names the commit and the machine.

Usage (``MUJOCO_GL=egl`` is not needed: nothing is rendered)::

    python3 scripts/behaviour_digest.py --out digest.json          # the digest of the code python3 imports
    python3 scripts/behaviour_digest.py --check scripts/behaviour_digest.base.json   # exit 1 listing every change
    python3 scripts/behaviour_digest.py --only env/panda/reach/ --check FILE         # only the cases named so

To check a commit without touching the working tree, check it out in a detached worktree and import psrab from
there (the script itself can be this one, newer than the commit)::

    git worktree add --detach /tmp/digest-at <commit>
    PYTHONPATH=/tmp/digest-at/src python3 -c "import psrab; print(psrab.__file__)"   # must print /tmp/digest-at/...
    PYTHONPATH=/tmp/digest-at/src python3 /work/main/scripts/behaviour_digest.py \\
        --check /work/main/scripts/behaviour_digest.base.json
    git worktree remove /tmp/digest-at

The training runs start ``python3 -m psrab.cli`` with the same ``PYTHONPATH``, and the published runs are read from
the ``docs/results/raw`` beside the imported ``src/psrab`` (the commit's own), else beside this script.
"""

from __future__ import annotations

import argparse
import csv
import datetime
import hashlib
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

HEADER = "__header__"
"""The JSON key of the header (commit, machine, date, refused cases and errors); every other key is a case."""
PREFIX = 16
"""Hex digits of a digest printed per case (the JSON keeps all 64)."""
STEPS = 20
"""Seeded random actions of an env case after its seeded reset."""
STEPS_AFTER_RESET = 5
"""Further actions after the second, unseeded reset."""
BATCH = 3
"""B of the batched envs."""
ACTION_REACH = 1.25
"""Random actions are drawn uniformly in ``ACTION_REACH`` times the action bounds (beyond them: clipped)."""
ROBOT_TASKS: dict[str, tuple[str, ...]] = {
    "panda": ("reach", "pick-and-lift", "reach-obstacle"),
    "iiwa14": ("reach", "pick-and-lift", "reach-obstacle"),
}
"""Every robot with every task; the code refuses pick-and-lift on the iiwa (no gripper), which is a case too."""
OBJECTIVES = ("none", "reference", "obstacle", "joint-limits")
"""``none`` and the names of ``psrab.bias.objectives.OBJECTIVES`` at the merge base (a new one: see
:func:`unlisted_names`)."""
TASK_SPACES = ("position", "position-yaw", "pose")
"""The keys of ``TASK_ROWS`` at the merge base (then in ``psrab.bias.task_space``, now ``psrab.bias.readout``)."""
MAX_SPEEDS = (math.inf, 0.3)
"""Bias max speeds (rad/s): none, and a cap that binds."""
REFUSALS = (TypeError, ValueError)
"""What ``make_arm_env`` raises for a combination it does not build."""
RUNS_DIR = Path("docs/results/raw")
PUBLISHED_RUNS = (
    "fig2-reach/td3-reach-reference-pen0-seed0",
    "fig2-reach/es-reach-reference-pen0-seed0",
    "fig2-pick-and-lift/td3-pick-and-lift-reference-pen0-seed0",
)
"""Committed runs evaluated: TD3 and ES on reach (an old config.json, from before several options existed) and TD3
on pick-and-lift."""
EVALUATION_EPISODES = 8
WALL_TIME = "wall_time"
"""Keys and columns holding this are wall times: left out of the digest."""
TRAIN_COMMON = ["--seed", "0", "--nthread", "1", "--validation.episodes", "2", "--no-progress"]
TD3_SMALL = ["--td3.warmup-steps", "100", "--td3.batch-size", "32", "--td3.buffer-capacity", "2000"]
TD3_SMALL = [*TD3_SMALL, "--td3.hidden-sizes", "16", "16"]
TRAIN_RUNS: dict[str, list[str]] = {
    "td3-reach-none": [
        *("td3", "reach", "--total-episodes", "10", "--num-envs", "2", "--validation.interval-episodes", "6"),
        *TD3_SMALL,
    ],
    "td3-reach-reference-critic-nstep": [
        *("td3", "reach", "--bias", "reference", "--bias.critic", "--bias.task-space", "position-yaw"),
        *("--bias.max-speed", "0.3", "--td3.n-step", "3"),
        *("--total-episodes", "10", "--num-envs", "2", "--validation.interval-episodes", "6"),
        *TD3_SMALL,
    ],
    "td3-pick-and-lift-hindsight-demos": [
        *("td3", "pick-and-lift", "--bias", "reference"),
        *("--td3.hindsight-goals", "2", "--td3.demo-episodes", "2", "--td3.bc-weight", "1.0"),
        *("--total-episodes", "4", "--num-envs", "2", "--validation.interval-episodes", "2"),
        *TD3_SMALL,
    ],
    "td3-iiwa14-reach-obstacle-log-penalty": [
        *("td3", "reach-obstacle", "--robot", "iiwa14", "--bias", "obstacle", "--bias.log-loss"),
        *("--bias.step-size", "0.1", "--l1-penalty", "0.5", "--td3.random-action-hold", "3"),
        *("--total-episodes", "8", "--num-envs", "2", "--validation.interval-episodes", "4"),
        *TD3_SMALL,
    ],
    "es-reach-reference": [
        *("es", "reach", "--bias", "reference", "--total-episodes", "16", "--num-envs", "4"),
        *("--es.population-size", "4", "--es.episodes-per-offspring", "1", "--es.hidden-sizes", "16", "16"),
        *("--validation.interval-episodes", "8"),
    ],
}
"""``psrab train`` arguments (with ``TRAIN_COMMON``) of each training case."""
RESUMED_RUN, RESUMED_TOTAL = "td3-reach-none", 14
"""This run is then resumed (``psrab train --resume``) and extended to ``RESUMED_TOTAL`` episodes."""


class Digest:
    """A sha256 over a sequence of values, each fed with its type, dtype and shape so that no two different
    sequences feed the same bytes (a float32 0.5 and a float64 0.5 differ, as do shapes (2,) and (1, 2))."""

    def __init__(self) -> None:
        self._hash = hashlib.sha256()

    def add(self, *values: Any) -> Digest:
        """Feed ``values`` in order; returns self."""
        for value in values:
            self._feed(value)
        return self

    def hexdigest(self) -> str:
        """The 64 hex digits of everything fed so far."""
        return self._hash.hexdigest()

    def _bytes(self, tag: bytes, payload: bytes) -> None:
        self._hash.update(tag + len(payload).to_bytes(8, "little") + payload)

    def _feed(self, value: Any) -> None:
        if value is None:
            self._bytes(b"N", b"")
        elif isinstance(value, str):
            self._bytes(b"S", value.encode())
        elif isinstance(value, Mapping):
            keys = sorted(value, key=str)
            self._bytes(b"D", str(len(keys)).encode())
            for key in keys:
                self._feed(str(key))
                self._feed(value[key])
        elif isinstance(value, list | tuple):
            self._bytes(b"L", str(len(value)).encode())
            for item in value:
                self._feed(item)
        elif _is_space(value):
            self._feed_space(value)
        elif isinstance(value, int) and not isinstance(value, bool) and not -(2**63) <= value < 2**63:
            self._bytes(b"I", str(value).encode())  # beyond int64 (a PCG64 state in a JSON header)
        else:
            array = np.asarray(value)
            if array.dtype == object:
                self._feed(array.tolist())
                return
            self._bytes(b"A", f"{array.dtype.str}{array.shape}".encode())
            self._bytes(b"B", np.ascontiguousarray(array).tobytes())

    def _feed_space(self, space: Any) -> None:
        """A Gymnasium space: its class and, for a box, its bounds and dtype; any other space by its text."""
        self._feed(type(space).__name__)
        if hasattr(space, "low") and hasattr(space, "high"):
            self._feed(str(space.dtype))
            self._feed(np.asarray(space.low))
            self._feed(np.asarray(space.high))
        elif hasattr(space, "spaces"):
            self._feed(space.spaces)
        else:
            self._feed(str(space))


def _is_space(value: Any) -> bool:
    import gymnasium as gym

    return isinstance(value, gym.spaces.Space)


def refusal(error: BaseException) -> str:
    """The digest of a refused case: the error's type and message."""
    return Digest().add("refused", type(error).__name__, str(error)).hexdigest()


@dataclass
class Outcome:
    """A case's digest and how it ended: ``ok``, ``refused`` (the code refused to build it) or ``error``."""

    digest: str
    status: str = "ok"
    message: str = ""


def _close(env: Any) -> None:
    close = getattr(env, "close", None)
    if close is not None:
        close()


def step_env(make: Callable[[], Any], seed: int, steps: int = STEPS, until_done: bool = False) -> Outcome:
    """Build an env with ``make`` and digest a seeded run of it.

    Args:
        make: builds the env (single: ``gym.Env``; batched: a ``VectorEnv`` with ``num_envs``).
        seed: seeds the first reset (env i of a batch: ``seed + i``) and the random actions.
        steps: actions after the seeded reset (then an unseeded reset and ``STEPS_AFTER_RESET`` more).
        until_done: instead step until every episode has ended (at most 1000 steps), with no second reset.
    Returns:
        the digest of the spaces, the reset's observation and info, then each step's observation, reward,
        terminated, truncated and info; a refused build gives :func:`refusal`'s digest.
    """
    try:
        env = make()
    except REFUSALS as error:
        return Outcome(refusal(error), "refused", f"{type(error).__name__}: {error}")
    try:
        return Outcome(_digest_steps(env, seed, steps, until_done))
    except Exception as error:  # a case that breaks mid-run is recorded as such, never hidden
        return Outcome(Digest().add("error", type(error).__name__, str(error)).hexdigest(), "error", repr(error))
    finally:
        _close(env)


def _digest_steps(env: Any, seed: int, steps: int, until_done: bool) -> str:
    digest = Digest().add("spaces", env.observation_space, env.action_space)
    batch = getattr(env, "num_envs", None)
    rng = np.random.default_rng(seed)
    action_space = getattr(env, "single_action_space", env.action_space) if batch else env.action_space
    low, high = ACTION_REACH * np.asarray(action_space.low, float), ACTION_REACH * np.asarray(action_space.high, float)
    shape = (batch, *action_space.shape) if batch else action_space.shape
    seeds: int | list[int] = seed if batch is None else [seed + i for i in range(batch)]

    def run(count: int, reset_seed: int | list[int] | None) -> None:
        obs, info = env.reset(seed=reset_seed)
        digest.add("reset", obs, info)
        ended = np.zeros(batch or 1, bool)
        for t in range(count):
            obs, reward, terminated, truncated, info = env.step(rng.uniform(low, high, size=shape))
            digest.add("step", t, obs, reward, terminated, truncated, info)
            ended |= np.asarray(terminated).reshape(-1) | np.asarray(truncated).reshape(-1)
            if until_done and ended.all():
                return

    if until_done:
        run(1000, seeds)
    else:
        run(steps, seeds)
        run(STEPS_AFTER_RESET, None)
    return digest.hexdigest()


def case_seed(name: str) -> int:
    """The seed of a case, from its name (so a case's numbers do not depend on which other cases run)."""
    return zlib.crc32(name.encode())


def _speed_name(speed: float) -> str:
    return "inf" if math.isinf(speed) else f"{speed:g}"


def env_cases() -> Iterator[tuple[str, Callable[[], Any], bool]]:
    """Every env case: (name, builder, step until done)."""
    from psrab.envs.factory import make_arm_env

    for robot, tasks in ROBOT_TASKS.items():
        for task in tasks:
            for mode, num_envs in (("single", None), ("batched", BATCH)):
                base = f"env/{robot}/{task}"
                yield (f"{base}/none/{mode}", _maker(make_arm_env, task, num_envs, robot=robot), False)
                for objective in OBJECTIVES[1:]:
                    for space in TASK_SPACES:
                        for speed in MAX_SPEEDS:
                            name = f"{base}/{objective}/{mode}/{space}/ms={_speed_name(speed)}"
                            options = {"bias": objective, "bias_task_space": space, "bias_max_speed": speed}
                            yield (name, _maker(make_arm_env, task, num_envs, robot=robot, **options), False)
                yield (f"episode/{robot}/{task}/none/{mode}", _maker(make_arm_env, task, num_envs, robot=robot), True)
                episode_bias = "obstacle" if task == "reach-obstacle" else "reference"
                yield (
                    f"episode/{robot}/{task}/{episode_bias}/{mode}",
                    _maker(make_arm_env, task, num_envs, robot=robot, bias=episode_bias, bias_max_speed=0.3),
                    True,
                )
    weights = np.linspace(0.5, 2.0, 7)
    pose = np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.8, 0.6])
    options: dict[str, dict[str, Any]] = {
        "log-loss": {"bias": "reference", "bias_log_loss": True},
        "step-size-0.25": {"bias": "reference", "bias_step_size": 0.25},
        "weights": {"bias": "reference", "bias_weights": weights},
        "reference-pose": {"bias": "reference", "reference_pose": pose},
        "reference-pose-unbiased": {"reference_pose": pose},
        "joint-limits-log-loss": {"bias": "joint-limits", "bias_log_loss": True, "bias_step_size": 3.0},
    }
    for name, kwargs in options.items():
        for mode, num_envs in (("single", None), ("batched", BATCH)):
            yield (f"env-option/panda/reach/{name}/{mode}", _maker(make_arm_env, "reach", num_envs, **kwargs), False)
    for objective in ("none", "reference"):
        yield (
            f"env-option/panda/reach/l1-penalty-0.5/{objective}/batched",
            _maker(make_arm_env, "reach", BATCH, bias=objective, l1_penalty=0.5),
            False,
        )
    yield (
        "env-option/panda/reach/l1-penalty-0.5/single",
        _maker(make_arm_env, "reach", None, l1_penalty=0.5),
        False,
    )
    yield (
        "env-option/panda/reach-obstacle/obstacle-log-loss/batched",
        _maker(make_arm_env, "reach-obstacle", BATCH, bias="obstacle", bias_log_loss=True, bias_step_size=0.1),
        False,
    )
    for mode, num_envs in (("single", None), ("batched", BATCH)):
        yield (
            f"env-option/panda/pick-and-lift/attach/{mode}",
            _maker(make_arm_env, "pick-and-lift", num_envs, grasp="attach", bias="reference"),
            False,
        )
    yield (
        "env-option/panda/pick-and-lift/nthread-2/batched",
        _maker(make_arm_env, "pick-and-lift", BATCH, nthread=2, bias="reference", bias_task_space="pose"),
        False,
    )


def gym_cases() -> Iterator[tuple[str, Callable[[], Any], bool]]:
    """The Gymnasium ids of ``import psrab``: ``gym.make`` and ``gym.make_vec``, plain and biased."""
    import gymnasium as gym

    import psrab  # noqa: F401  (registers the ids)

    ids = sorted(id_ for id_ in gym.registry if id_.startswith("psrab/"))
    for id_ in ids:
        yield (f"gym.make/{id_}", _maker(gym.make, id_), False)
        yield (f"gym.make_vec/{id_}", _maker(gym.make_vec, id_, num_envs=BATCH), False)
        biased = {"bias": "reference", "bias_task_space": "pose", "bias_max_speed": 0.3}
        yield (f"gym.make_vec/{id_}/reference-pose-ms0.3", _maker(gym.make_vec, id_, num_envs=BATCH, **biased), False)


def _maker(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Callable[[], Any]:
    return lambda: function(*args, **kwargs)


def unlisted_names() -> list[str]:
    """Objectives, task spaces or tasks the imported psrab has beyond this script's lists (they get no case)."""
    found = []
    try:
        from psrab.bias.objectives import OBJECTIVES as SHIPPED
        from psrab.envs.registration import TASKS

        try:
            from psrab.bias.readout import TASK_ROWS
        except ImportError:  # the merge base
            from psrab.bias.task_space import TASK_ROWS
    except ImportError as error:
        return [f"(could not read psrab's lists: {error})"]
    found += [f"objective {name}" for name in SHIPPED if name not in OBJECTIVES]
    found += [f"task space {name}" for name in TASK_ROWS if name not in TASK_SPACES]
    found += [f"task {name}" for name in TASKS if name not in ROBOT_TASKS["panda"]]
    return found


def npz_digest(path: Path) -> str:
    """Every array of an ``.npz`` sorted by name; a JSON header (``__header__``) as its data, less wall times."""
    digest = Digest()
    with np.load(path, allow_pickle=False) as archive:
        for name in sorted(archive.files):
            value: Any = archive[name]
            if name == HEADER:
                value = without_wall_times(json.loads(str(value)))
            digest.add(name, value)
    return digest.hexdigest()


def without_wall_times(value: Any) -> Any:
    """``value`` with every mapping entry whose key holds ``wall_time`` removed, at any depth."""
    if isinstance(value, Mapping):
        return {key: without_wall_times(item) for key, item in value.items() if WALL_TIME not in str(key)}
    if isinstance(value, list):
        return [without_wall_times(item) for item in value]
    return value


def metrics_digest(path: Path) -> str:
    """``metrics.csv`` as text, every column but the wall times (the values as written, row by row)."""
    with path.open(newline="") as file:
        rows = list(csv.reader(file))
    keep = [i for i, column in enumerate(rows[0]) if WALL_TIME not in column]
    return Digest().add([[row[i] for i in keep] for row in rows]).hexdigest()


def run_folder_cases(prefix: str, run_dir: Path) -> dict[str, Outcome]:
    """The digests of a training run's folder: checkpoint, policies and metrics."""
    outcomes = {}
    for name in ("checkpoint.npz", "policy.npz", "policy_best.npz"):
        path = run_dir / name
        outcomes[f"{prefix}/{name}"] = Outcome(npz_digest(path)) if path.is_file() else _missing(path)
    path = run_dir / "metrics.csv"
    outcomes[f"{prefix}/metrics.csv"] = Outcome(metrics_digest(path)) if path.is_file() else _missing(path)
    return outcomes


def _missing(path: Path) -> Outcome:
    return Outcome(Digest().add("missing", path.name).hexdigest(), "error", f"{path.name} not written")


def _psrab_command(*args: str) -> subprocess.CompletedProcess[str]:
    """``python3 -m psrab.cli ARGS`` in a child with this process's environment (its ``PYTHONPATH``)."""
    return subprocess.run([sys.executable, "-m", "psrab.cli", *args], capture_output=True, text=True, check=False)


def train_cases(only: str, folder: Path) -> Iterator[tuple[str, Outcome]]:
    """Each training run of ``TRAIN_RUNS`` (whose case names contain ``only``) in ``folder``, and the resumed one."""
    for run, arguments in TRAIN_RUNS.items():
        prefix = f"train/{run}"
        resumed = f"train/{run}-resumed-{RESUMED_TOTAL}"
        wanted = [p for p in (prefix, resumed if run == RESUMED_RUN else None) if p and _selected(p + "/", only)]
        if not wanted:
            continue
        done = _psrab_command("train", *arguments, *TRAIN_COMMON, "--runs-dir", str(folder), "--run-name", run)
        if done.returncode != 0:
            yield from _failed_run(prefix, done)
            continue
        yield from run_folder_cases(prefix, folder / run).items()
        if run == RESUMED_RUN and resumed in wanted:
            done = _psrab_command(
                "train", "--resume", str(folder / run), "--total-episodes", str(RESUMED_TOTAL), "--no-progress"
            )
            if done.returncode != 0:
                yield from _failed_run(resumed, done)
                continue
            yield from run_folder_cases(resumed, folder / run).items()


def _failed_run(prefix: str, done: subprocess.CompletedProcess[str]) -> Iterator[tuple[str, Outcome]]:
    last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
    yield f"{prefix}/run", Outcome(Digest().add("failed", last).hexdigest(), "error", last)


def published_runs_root() -> Path:
    """``docs/results/raw`` of the imported psrab's repository (``src/psrab`` two levels below it), else this
    script's."""
    import psrab

    for root in (Path(psrab.__file__).resolve().parents[2], Path(__file__).resolve().parents[1]):
        if (root / RUNS_DIR).is_dir():
            return root / RUNS_DIR
    raise FileNotFoundError(f"no {RUNS_DIR} beside {psrab.__file__} or {__file__}")


def evaluation_cases(only: str, folder: Path) -> Iterator[tuple[str, Outcome]]:
    """Each published run of ``PUBLISHED_RUNS`` (whose case names contain ``only``), copied into ``folder`` (so that
    ``evaluation.json`` is written there) and evaluated greedily."""
    from psrab.run.evaluate import evaluate_run

    root = published_runs_root()
    for run in PUBLISHED_RUNS:
        prefix = f"evaluate/{run}"
        if not _selected(prefix + "/", only):
            continue
        copy = folder / run
        copy.mkdir(parents=True)
        for name in ("config.json", "policy.npz"):
            shutil.copy2(root / run / name, copy / name)
        metrics = evaluate_run(copy, EVALUATION_EPISODES)
        yield f"{prefix}/evaluate_run", Outcome(Digest().add(metrics).hexdigest())
        steps, episodes = greedy_digests(copy, EVALUATION_EPISODES)
        yield f"{prefix}/greedy_steps", Outcome(steps)
        yield f"{prefix}/greedy_episodes", Outcome(episodes)


def greedy_digests(run_dir: Path, episodes: int) -> tuple[str, str]:
    """Greedy episodes of a run's last policy on the validation seeds (``psrab.run.evaluate.greedy_episodes``): the
    digest of every step's info and ended mask, and that of each episode's length (steps) and final info."""
    from psrab.run.evaluate import greedy_episodes, load_run

    config, policy = load_run(run_dir)
    steps = Digest()
    lengths = np.zeros(episodes, int)
    finals: list[dict[str, np.ndarray] | None] = [None] * episodes
    count = 0

    def on_step(sim: Any, info: dict[str, Any], ended: np.ndarray) -> None:
        nonlocal count
        count += 1
        steps.add(count, info, ended)
        for i in np.flatnonzero(ended):
            lengths[i] = count
            finals[i] = {key: np.asarray(value)[i] for key, value in info.items() if not key.startswith("_")}

    greedy_episodes(config, policy, episodes, on_step)
    return steps.hexdigest(), Digest().add(lengths, finals).hexdigest()


ADDED_FIELDS: dict[str, Any] = {
    "td3.critic_layer_norm": False,
    "td3.reward_bound": None,
    "td3.max_grad_norm": None,
    "validation.critic_check": False,
    "grasped_start_share": 0.0,
    "td3.hindsight_goal_rewarded_only": False,
    "td3.target_min_weight": 1.0,
    "td3.critics": 2,
    "td3.conservative_weight": 0.0,
    "td3.critic_symlog": False,
}
"""Run configuration fields added since the stored digest's commit, each with the value that keeps the old behaviour
(issue 33's critic levers, critic check and pick-and-lift's grasped starts; a name without a dot is a top-level
field). A spec case drops such a field where it holds that value, so a spec
expands to the same configurations as before exactly when every new field is off; set to anything else, the field
stays and the case differs, as it should."""


def as_before_added_fields(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` (``to_dict``'s nested form) without the :data:`ADDED_FIELDS` that hold their old-behaviour value."""
    config = {key: dict(value) if isinstance(value, dict) else value for key, value in config.items()}
    for dotted, value in ADDED_FIELDS.items():
        *section, name = dotted.split(".")
        fields = config[section[0]] if section else config
        if name in fields and fields[name] == value:
            del fields[name]
    return config


def spec_cases(only: str) -> Iterator[tuple[str, Outcome]]:
    """``spec/<spec>/<budget>``: every run configuration (``psrab.run.config.to_dict``, run names included; without
    the :data:`ADDED_FIELDS` at their old values) that each ``configs/*.toml`` beside the imported psrab expands to, per
    budget."""
    import psrab
    from psrab.run.config import to_dict
    from psrab.run.experiment import load_spec

    for path in sorted((Path(psrab.__file__).resolve().parents[2] / "configs").glob("*.toml")):
        try:
            spec = load_spec(path)
        except ValueError as error:  # a spec of an extra's env (robosuite) where the extra is not installed
            if _selected(f"spec/{path.stem}", only):
                yield f"spec/{path.stem}", Outcome(refusal(error), "refused", f"{type(error).__name__}: {error}")
            continue
        for budget in sorted(spec.budgets):
            name = f"spec/{path.stem}/{budget}"
            if _selected(name, only):
                configs = [as_before_added_fields(to_dict(config)) for config in spec.runs(budget, "experiments")]
                yield name, Outcome(Digest().add(json.dumps(configs, sort_keys=True)).hexdigest())


def _selected(name: str, only: str) -> bool:
    return only in name


def machine() -> dict[str, Any]:
    """Where the digest was made: platform, CPU, Python and the package versions that change the numbers."""
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {}
    for package in ("numpy", "mujoco", "jax", "jaxlib", "gymnasium", "optax", "scipy"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "packages": versions,
    }


def source() -> dict[str, Any]:
    """The imported psrab: its path, and the commit and changed files of the git tree holding it."""
    import psrab

    where = Path(psrab.__file__).resolve().parent

    def git(*args: str) -> str:
        done = subprocess.run(["git", "-C", str(where), *args], capture_output=True, text=True, check=False)
        return done.stdout.strip() if done.returncode == 0 else ""

    changed = git("status", "--porcelain", "--untracked-files=no", "--", ".").splitlines()
    return {"psrab": str(where), "commit": git("rev-parse", "HEAD"), "modified_files_under_psrab": changed}


def compute(only: str = "", report: Callable[[str], None] = print) -> dict[str, Any]:
    """Every case whose name contains ``only``: ``{HEADER: {...}, case: digest, ...}``; ``report`` gets one line per
    case (``<name> <digest prefix>``, with ``REFUSED``/``ERROR`` and the message where it was not ``ok``)."""
    started = time.perf_counter()
    digests: dict[str, str] = {}
    refused, errors = {}, {}

    def record(name: str, outcome: Outcome) -> None:
        digests[name] = outcome.digest
        note = "" if outcome.status == "ok" else f"  {outcome.status.upper()}: {outcome.message}"
        if outcome.status == "refused":
            refused[name] = outcome.message
        elif outcome.status == "error":
            errors[name] = outcome.message
        report(f"{name} {outcome.digest[:PREFIX]}{note}")

    for generate in (env_cases, gym_cases):
        for name, make, until_done in generate():
            if _selected(name, only):
                record(name, step_env(make, case_seed(name), until_done=until_done))
    for name, outcome in spec_cases(only):
        record(name, outcome)
    with tempfile.TemporaryDirectory(prefix="behaviour-digest-") as folder:
        for name, outcome in train_cases(only, Path(folder) / "runs"):
            record(name, outcome)
        for name, outcome in evaluation_cases(only, Path(folder) / "published"):
            record(name, outcome)
    header = {
        "source": source(),
        "machine": machine(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "only": only,
        "seconds": round(time.perf_counter() - started, 1),
        "cases": len(digests),
        "refused": refused,
        "errors": errors,
        "unlisted": unlisted_names(),
    }
    return {HEADER: header, **digests}


def compare(stored: Mapping[str, Any], current: Mapping[str, Any], only: str = "") -> list[str]:
    """One line per case of ``stored`` (those whose name contains ``only``) that ``current`` lacks or digests
    differently; empty when all agree. Cases only ``current`` has are not differences (see :func:`new_cases`)."""
    lines = []
    for name, digest in stored.items():
        if name == HEADER or not _selected(name, only):
            continue
        if name not in current:
            lines.append(f"missing  {name}")
        elif current[name] != digest:
            lines.append(f"differs  {name} {digest[:PREFIX]} -> {current[name][:PREFIX]}")
    return lines


def new_cases(stored: Mapping[str, Any], current: Mapping[str, Any]) -> list[str]:
    """Cases ``current`` has and ``stored`` lacks."""
    return [name for name in current if name != HEADER and name not in stored]


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); returns the exit status (1: ``--check`` found differences)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, help="write the digests as JSON here")
    parser.add_argument("--check", type=Path, help="compare with this stored JSON; exit 1 listing every difference")
    parser.add_argument("--only", default="", help="only the cases whose name contains this")
    args = parser.parse_args(argv)
    stored = json.loads(args.check.read_text()) if args.check else None
    if stored is not None and HEADER not in stored:
        parser.error(f"{args.check} is not a behaviour digest (no {HEADER!r} key)")
    import psrab

    print(f"psrab from {Path(psrab.__file__).resolve().parent}", flush=True)
    current = compute(args.only, lambda line: print(line, flush=True))
    header = current[HEADER]
    print(
        f"{header['cases']} cases in {header['seconds']} s; {len(header['refused'])} refused, "
        f"{len(header['errors'])} errors",
        flush=True,
    )
    if header["unlisted"]:
        print(f"psrab has names this script makes no case of: {', '.join(header['unlisted'])}", flush=True)
    if args.out:
        args.out.write_text(json.dumps(current, indent=1, sort_keys=False) + "\n")
        print(f"wrote {args.out}")
    if stored is None:
        return 0
    if stored[HEADER].get("machine") != header["machine"]:
        print("warning: the stored digest was made on another machine or with other versions:", file=sys.stderr)
        print(json.dumps(stored[HEADER].get("machine"), indent=1), file=sys.stderr)
    differences = compare(stored, current, args.only)
    for name in new_cases(stored, current):
        print(f"new (not stored) {name}")
    if differences:
        print(f"{len(differences)} cases differ from {args.check}:")
        print("\n".join(differences))
        return 1
    print(f"all {len(current) - 1} cases equal to {args.check}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
