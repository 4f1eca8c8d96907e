"""Training configuration: one dataclass tree, the ``paper`` and ``quick`` presets.

``paper`` holds every value METHOD.md gives (the authors' code where the paper is silent, *ours*
where both are). ``quick`` learns the reach task on 2 CPU cores in minutes; each field it changes is
listed in ``QUICK_CHANGES`` (and, for TD3 on some tasks, in ``QUICK_TASK_CHANGES``) with its reason, and the
README prints those tables.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from psrab.bias.objectives import OBJECTIVES
from psrab.envs.pick_and_lift import FRICTION_GRASP, GRASPS
from psrab.envs.registration import TASKS, robot_tasks
from psrab.learn.openai_es import ESConfig
from psrab.learn.td3 import TD3Config
from psrab.robot import ROBOTS, Robot, get_robot
from psrab.run.demonstrations import check_demonstration_task
from psrab.run.seeds import check_config_seeds

# The names of tasks, robots, objectives and grasps are defined once, where they live (the registered tasks, the
# shipped robots, the bias's objectives, pick-and-lift's grasps); these Literals are built from them so that tyro
# lists them as choices.
Algorithm = Literal["td3", "es"]
TaskName = Literal[*TASKS]
RobotName = Literal[*ROBOTS]
BiasName = Literal["none", *OBJECTIVES]
PresetName = Literal["paper", "quick"]
GraspName = Literal[*GRASPS]
Backend = Literal["local", "ray"]


@dataclass(frozen=True)
class BiasConfig:
    """The redundant action bias (paper eq. 8-12)."""

    objective: BiasName = "none"
    """Secondary objective the bias descends: none (plain agent), reference (L1), obstacle (L2), joint-limits."""
    step_size: float = 1.0
    """alpha, the gradient step of the bias (authors: 1.0)."""
    log_loss: bool = False
    """Descend log L instead of L (ours): the bias -alpha N grad L / L is the same for L scaled by any constant."""
    max_speed: float | None = None
    """Largest joint speed (rad/s) of the executed bias (ours): a faster bias is shortened as a whole, so it stays
    in the nullspace and leaves the policy room to act; None: no cap (the paper)."""
    reference_pose: tuple[float, ...] = ()
    """q_ref of L1 (rad), for the bias and for the L1 every run reports; empty: the robot's upright pose
    (Panda: the authors')."""
    weights: tuple[float, ...] = ()
    """Diagonal of W in L1, one weight per joint; empty: 1 for every joint of the robot (authors: identity)."""


@dataclass(frozen=True)
class ValidationConfig:
    """Greedy validation during training (paper Fig. 2)."""

    interval_episodes: int = 2500
    """Training episodes between validations (paper: 2500)."""
    episodes: int = 1000
    """Validation episodes, no exploration, bias still on for biased agents (paper: 1000)."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run: ``psrab train ALGORITHM TASK [--options]``."""

    algorithm: Algorithm = "td3"
    """Learner: td3 or es (OpenAI-ES)."""
    task: TaskName = "reach"
    """Environment (the task)."""
    robot: RobotName = "panda"
    """Arm: panda, or iiwa14 (KUKA LBR iiwa 14 R820, no gripper: reach and reach-obstacle)."""
    preset: PresetName = "paper"
    """Which preset the defaults came from (recorded in the run's config)."""
    grasp: GraspName = FRICTION_GRASP
    """pick-and-lift only: friction (the pads hold the cube) or attach (RLBench's weld while the gripper holds it)."""
    seed: int = 0
    """Seeds networks, exploration, offspring noise and task layouts."""
    total_episodes: int = 100_000
    """Training episodes in all (ours: the paper's Fig. 2 axis is not legible in the extracted text)."""
    num_envs: int = 20
    """Environments stepped together (TD3 actor workers, or the ES evaluation batch)."""
    nthread: int = 2
    """Physics threads of the batched environment."""
    bias: BiasConfig = field(default_factory=BiasConfig)
    validation: ValidationConfig = field(default_factory=ValidationConfig)
    td3: TD3Config = field(default_factory=TD3Config)
    es: ESConfig = field(default_factory=ESConfig)
    l1_penalty: float = 0.0
    """Reward shaping baseline: subtract l1_penalty * L1 from every reward (0: the paper's agents)."""
    run_name: str = ""
    """Folder name under runs_dir (default: ALGORITHM-TASK-BIAS-seedN)."""
    runs_dir: str = "runs"
    """Where runs are written."""
    backend: Backend = "local"
    """local (this process) or ray (ES offspring / TD3 experience on Ray actors)."""
    ray_address: str = ""
    """Address of a running Ray cluster (empty: start a local one)."""
    ray_workers: int = 2
    """Ray actors, each owning a batched environment."""

    def __post_init__(self) -> None:
        robot = self.robot_description
        if self.task not in robot_tasks(robot):
            raise ValueError(f"robot {self.robot!r} cannot do task {self.task!r}; its tasks are {robot_tasks(robot)}")
        if self.bias.reference_pose:
            robot.check_joint_positions(self.bias.reference_pose, "bias.reference_pose")
        if self.bias.max_speed is not None and not self.bias.max_speed > 0:
            raise ValueError(f"bias.max_speed must be > 0 rad/s (or unset: no cap), got {self.bias.max_speed}")
        if self.bias.weights and (len(self.bias.weights) != robot.dof or min(self.bias.weights) < 0):
            raise ValueError(f"bias.weights must be {robot.dof} values >= 0 (or empty: all 1), got {self.bias.weights}")
        for name in ("total_episodes", "num_envs"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.validation.interval_episodes < 1 or self.validation.episodes < 0:
            raise ValueError(
                "validation.interval_episodes must be >= 1 and validation.episodes >= 0, got "
                f"{self.validation.interval_episodes} and {self.validation.episodes}"
            )
        if self.algorithm == "td3" and self.td3.demo_episodes:
            check_demonstration_task(self.task)
        if self.td3.demo_tilt_gain is not None and self.task != "pick-and-lift":
            raise ValueError(f"td3.demo_tilt_gain applies to pick-and-lift's demonstrator only, not to {self.task!r}")
        if self.grasp != FRICTION_GRASP and self.task != "pick-and-lift":
            raise ValueError(f"grasp = {self.grasp!r} applies to pick-and-lift only, not to {self.task!r}")
        if self.bias.objective == "obstacle" and self.task != "reach-obstacle":
            raise ValueError(f"the obstacle objective needs the reach-obstacle task, not {self.task!r}")
        if self.l1_penalty < 0:
            raise ValueError(f"l1_penalty must be >= 0, got {self.l1_penalty}")
        for name in ("validation.interval_episodes", "total_episodes"):
            value = self.validation.interval_episodes if name.startswith("validation") else self.total_episodes
            if self.algorithm == "td3" and value % self.num_envs:
                raise ValueError(
                    f"TD3 runs its {self.num_envs} workers in whole rounds of episodes: {name} ({value}) "
                    "must be a multiple of num_envs"
                )
        check_config_seeds(self)

    @property
    def name(self) -> str:
        """The run's folder name (the robot is named when it is not the Panda)."""
        robot = "" if self.robot == "panda" else f"{self.robot}-"
        return self.run_name or f"{self.algorithm}-{robot}{self.task}-{self.bias.objective}-seed{self.seed}"

    @property
    def robot_description(self) -> Robot:
        """The description of ``robot``."""
        return get_robot(self.robot)

    @property
    def reference_pose(self) -> np.ndarray:
        """q_ref of L1 (rad), shape (n,): ``bias.reference_pose``, or the robot's upright pose when that is empty."""
        pose = self.bias.reference_pose
        return np.array(pose, dtype=float) if pose else self.robot_description.upright_pose.copy()


def _paper_td3(task: str) -> TD3Config:
    return TD3Config(policy_delay=20 if task == "pick-and-lift" else 2)


QUICK_CHANGES: dict[str, tuple[Any, str]] = {
    "total_episodes": (None, "a few CPU minutes instead of days"),
    "validation.interval_episodes": (None, "a curve of ~10 points over the short run"),
    "validation.episodes": (100, "1000 greedy episodes would cost more than the training"),
    "td3.hidden_sizes": ((256, 256), "cheaper updates on 2 cores"),
    "td3.buffer_capacity": (200_000, "holds the whole quick run"),
    "td3.warmup_steps": (4_000, "half the buffer (1e6 / 2) would exceed the whole quick run"),
    "td3.tau": (0.005, "Fujimoto's default: targets follow faster in a short run"),
    "td3.epsilon_start": (
        0.5,
        "a short run must act on its own policy sooner (0.9: 5% success after 640 episodes, 0.5: 35-60%)",
    ),
    "td3.epsilon_end": (0.05, "as above"),
    "es.population_size": (32, "a generation in about a second"),
    "es.episodes_per_offspring": (2, "keeps N > 1 (the paper's fix) at half the cost"),
    "es.hidden_sizes": ((64, 64), "fewer parameters: ES gradients converge faster in a short run"),
    "es.normalize_observations": (
        True,
        "reach, seed 0 with the bias: validation success 0.48 after 12800 episodes and 0.58 after 25600 (best 0.74), "
        "against 0.10 after 12800 without; the target is observed in metres (docs/results/es-reach)",
    ),
}
"""Every field ``quick`` changes from ``paper`` (None: depends on the algorithm), and why."""

_QUICK_EPISODES = {"td3": (1_600, 160), "es": (12_800, 1_280)}
"""(total_episodes, validation interval) of ``quick`` per algorithm."""

QUICK_REACH_CHANGES: dict[str, tuple[Any, str]] = {
    "td3.hidden_sizes": (
        (64, 64),
        "with the three below, validation success first reached 0.9 after 29-42 s of training (5 seeds, the bias on) "
        "against 123 s with 256-256 at batch 100 and gamma 0.99 (seed 0): a step costs 0.9-1.1 ms against 2.25 and "
        "0.9 comes after 32-38k steps against 58k (docs/results/td3-time-to-result.md)",
    ),
    "td3.batch_size": (256, "64-64 at batch 100 levelled off at 0.7-0.8 success (seed 0)"),
    "td3.gamma": (
        0.95,
        "64-64 at batch 256 with gamma 0.99 ended at 0.91, 0.80 and 0.34 success (seeds 0-2); with 0.95 and the "
        "shorter warm-up at 0.98-1.00",
    ),
    "td3.warmup_steps": (
        1_000,
        "with gamma 0.95 (256-256, seed 0), 0.9 success after 35k steps against 42k with the 4000-step warm-up",
    ),
}
"""What ``quick`` changes on top of ``QUICK_CHANGES`` for TD3 on reach (the README's first command), and why."""

QUICK_PICK_AND_LIFT_CHANGES: dict[str, tuple[Any, str]] = {
    "total_episodes": (
        6_000,
        "600k env steps, ~20-35 min per run beside a second one on 2 cores (300k: 627-1028 s; success from 30-60k)",
    ),
    "validation.interval_episodes": (300, "a curve of 20 points"),
    "validation.episodes": (50, "100-step episodes: 50 greedy episodes cost 5k steps per point"),
    "td3.policy_delay": (
        2,
        "one seed each, 120-140k steps: best greedy reward per step 0.53 with d = 20, 0.83-1.31 with d = 2",
    ),
    "td3.gamma": (
        0.95,
        "measured: with 0.99 the critic overestimated 85x (Q 3400 for returns ~40 after 110k steps), with 0.95 6x",
    ),
    "td3.hidden_sizes": (
        (64, 64),
        "with batch 256: a step costs 1.93 ms against 4.27 ms with 256-256 at batch 100; 3 seeds per condition at "
        "300k steps, with the bias validation success 0.9 first after 120-270k steps (327-867 s) against 90-270k "
        "(448-1611 s); final success 0.83 with the bias and 0.74 without against 0.75 and 0.77, table contact 1% "
        "and 43% against 3% and 15% (docs/results/pick-and-lift)",
    ),
    "td3.batch_size": (256, "as on reach: 64-64 networks learn at batch 256, not at 100"),
    "td3.buffer_capacity": (
        500_000,
        "the 100k demonstration transitions, kept for good, and the agent's newest 400k",
    ),
    "td3.demo_episodes": (
        1000,
        "ours: 1000 successful scripted episodes in the warm-up buffer, the same layouts with and without the bias "
        "(pure behaviour cloning, 40 greedy episodes: 200 clean ones 0-0.05 success, 1000 noisy ones 0.28-0.50)",
    ),
    "td3.demo_noise": (0.1, "ours (DART): the demonstrations also show recoveries (pure cloning: 0.25 against 0-0.05)"),
    "td3.demo_tilt_gain": (
        3.0,
        "ours: the demonstrator steers position and yaw, and the tilt weakly, so the bias tilts the hand instead of "
        "fighting it (scripted success under the paper's bias 0.98 against 0.47; TD3 seed 0 at 300k steps: 0.81 "
        "with the bias, 0.73 without, against 0.40 and 0.81 with the whole orientation steered at 600k)",
    ),
    "td3.bc_weight": (
        2.5,
        "ours: the actor also clones the demonstrations; seed 0, greedy success 0.68 (bias none, 60k steps) and 0.44 "
        "(reference, 150k) against 0.01 and 0.05 after 600k steps without cloning",
    ),
    "td3.bc_q_filter": (
        False,
        "measured: the critic overrates the actor (Q1 349 against the demonstrations' 250 and their return 158), so "
        "Nair's Q-filter passed 3% of the demonstrations and the agent did not imitate them",
    ),
}
"""What ``quick`` changes on top of ``QUICK_CHANGES`` for TD3 on pick-and-lift, and why."""

QUICK_TASK_CHANGES: dict[str, dict[str, tuple[Any, str]]] = {
    "reach": QUICK_REACH_CHANGES,
    "pick-and-lift": QUICK_PICK_AND_LIFT_CHANGES,
}
"""The TD3 changes of ``quick`` on top of ``QUICK_CHANGES`` per task (none on the others)."""


def preset(name: str, algorithm: str, task: str) -> TrainConfig:
    """The defaults of preset ``name`` (``paper`` or ``quick``) for an algorithm and task."""
    for kind, value, names in (
        ("preset", name, get_args(PresetName)),
        ("algorithm", algorithm, get_args(Algorithm)),
        ("task", task, get_args(TaskName)),
    ):
        if value not in names:
            raise ValueError(f"unknown {kind} {value!r}; choose {_phrase(names)}")
    paper = TrainConfig(
        algorithm=algorithm,  # type: ignore[arg-type]
        task=task,  # type: ignore[arg-type]
        preset="paper",
        total_episodes=100_000 if algorithm == "td3" else 1_024_000,
        num_envs=20 if algorithm == "td3" else 64,
        td3=_paper_td3(task),
        grasp="attach" if task == "pick-and-lift" else "friction",  # RLBench attaches a grasped object
    )
    if name == "paper":
        return paper
    total, interval = _QUICK_EPISODES[algorithm]
    changes = {**QUICK_CHANGES, "total_episodes": (total, ""), "validation.interval_episodes": (interval, "")}
    if algorithm == "td3":
        changes.update(QUICK_TASK_CHANGES.get(task, {}))
    return replace(
        paper,
        preset="quick",
        validation=ValidationConfig(**_quick_changes(changes, "validation.")),
        td3=dataclasses.replace(paper.td3, **_quick_changes(changes, "td3.")),
        es=dataclasses.replace(paper.es, **_quick_changes(changes, "es.")),
        **_quick_changes(changes, ""),
    )


def _phrase(names: tuple[str, ...]) -> str:
    """``names`` as a phrase: ``"a, b or c"``."""
    return " or ".join(filter(None, [", ".join(names[:-1]), names[-1]]))


def _quick_changes(changes: dict[str, tuple[Any, str]], prefix: str) -> dict[str, Any]:
    """The values of ``changes`` of the fields under ``prefix`` (e.g. ``td3.``; "" for top-level fields), by name."""
    return {
        key[len(prefix) :]: value
        for key, (value, _) in changes.items()
        if key.startswith(prefix) and "." not in key[len(prefix) :]
    }


def replace(config: TrainConfig, **changes: Any) -> TrainConfig:
    """``dataclasses.replace`` that re-runs the checks."""
    return dataclasses.replace(config, **changes)


def to_dict(config: TrainConfig) -> dict[str, Any]:
    """The resolved configuration as plain JSON-able data."""
    return json_ready(dataclasses.asdict(config))


def from_dict(data: dict[str, Any]) -> TrainConfig:
    """Rebuild a config from :func:`to_dict` output (e.g. a run's ``config.json``)."""
    data = dict(data)
    return TrainConfig(
        **{k: v for k, v in data.items() if k not in ("bias", "validation", "td3", "es")},
        bias=BiasConfig(**_tuples(data["bias"])),
        validation=ValidationConfig(**data["validation"]),
        td3=TD3Config(**_tuples(data["td3"])),
        es=ESConfig(**_tuples(data["es"])),
    )


def read_run_config(run_dir: str | Path) -> TrainConfig:
    """The configuration of the run in ``run_dir`` (its ``config.json``).

    Raises:
        ValueError: naming the folder or file when the folder or its config.json is missing, is not valid JSON,
            or does not describe a psrab run (missing or unknown fields, values out of range).
    """
    path = Path(run_dir) / "config.json"
    if not Path(run_dir).is_dir():
        raise ValueError(f"run folder {run_dir} does not exist")
    if not path.is_file():
        raise ValueError(f"{run_dir} has no config.json: not a psrab run folder")
    try:
        return from_dict(json.loads(path.read_text()))
    except json.JSONDecodeError as error:
        raise ValueError(f"{path} is not valid JSON ({error})") from error
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path} does not describe a psrab run ({error})") from error


def json_ready(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value


def _tuples(data: dict[str, Any]) -> dict[str, Any]:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
