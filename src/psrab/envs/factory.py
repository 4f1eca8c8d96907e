"""The one env builder: a psrab task on a robot or a Gymnasium id (someone else's MuJoCo arm env), single or
batched, with the redundant action bias and the reward-shaping baseline when asked for.

Training, validation, evaluation, videos, Ray workers and ``psrab view`` (through
``psrab.run.env_from_config.make_env``, which reads a run's config) and ``gymnasium.make_vec`` of psrab's ids (the
vector entry points of ``psrab.envs.make_vec``) all build their envs here, so an env of a run is the same wherever it
is made. This module imports only the envs, the integrations, the bias and the robots: nothing of ``run`` or
``scale`` (the leaf env factory of the layout in docs/guide.md).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv

from psrab.bias import (
    BatchedRedundantActionBias,
    RedundantActionBias,
    ReferencePose,
    SecondaryObjective,
    make_objective,
)
from psrab.envs.batched import BatchedArmEnv
from psrab.envs.registration import ENV_IDS, make_task
from psrab.envs.reward_shaping import L1RewardPenalty
from psrab.integrations.gymnasium_task import gymnasium_env, gymnasium_spec, is_gymnasium_task
from psrab.robot import Robot, get_robot


class BiasSwitch:
    """Turns the bias of one env built with ``make_arm_env(..., bias_switch=switch)`` on and off between steps
    (``psrab view``'s key B): off, the bias's alpha is 0, so its bias is exactly zero and the env executes the
    policy's action as an unbiased env does (``info["secondary_loss"]`` still the objective's loss); on, alpha is the
    ``bias_step_size`` the env was built with. Each step reads the switch as it is when the step starts.

    Args:
        on: whether the bias starts on.
    """

    def __init__(self, on: bool = True):
        self._on = bool(on)
        self._wrapper: RedundantActionBias | BatchedRedundantActionBias | None = None
        self._step_size = 0.0

    @property
    def on(self) -> bool:
        return self._on

    @on.setter
    def on(self, on: bool) -> None:
        self._on = bool(on)
        self._apply()

    def _attach(self, wrapper: RedundantActionBias | BatchedRedundantActionBias, step_size: float) -> None:
        """Switch ``wrapper``'s bias, of alpha ``step_size`` when on."""
        if self._wrapper is not None:
            raise ValueError("a BiasSwitch switches the bias of one env; it already switches another's")
        self._wrapper, self._step_size = wrapper, step_size
        self._apply()

    def _apply(self) -> None:
        if self._wrapper is not None:
            self._wrapper.step_size = self._step_size if self._on else 0.0


def _bias_objective(
    bias: str | SecondaryObjective,
    reference_pose: np.ndarray | None,
    weights: float | np.ndarray,
    model: mujoco.MjModel | None = None,
    robot: Robot | None = None,
) -> str | SecondaryObjective:
    """What the bias wrapper gets for ``bias``: ``reference`` is L1 to ``reference_pose`` (rad, (n,); None: the arm's
    upright pose) with the diagonal ``weights`` of W (a scalar or (n,)), built for ``robot`` (None: unbound, bound by
    the wrapper to its env's arm); another name (``obstacle``, ``joint-limits``) is built for the scene ``model``
    holding ``robot``, or left a name for ``psrab.wrap`` to build for its arm when ``model`` is None; an objective is
    itself."""
    if not isinstance(bias, str):
        return bias
    if bias == "reference":
        return ReferencePose(reference_pose, weights, robot=robot)
    return bias if model is None else make_objective(bias, model, robot)


def make_arm_env(
    task: str,
    num_envs: int | None = None,
    *,
    robot: str | Robot | None = None,
    nthread: int = 0,
    reference_pose: np.ndarray | None = None,
    bias: str | SecondaryObjective | None = None,
    bias_weights: float | np.ndarray = 1.0,
    bias_step_size: float = 1.0,
    bias_log_loss: bool = False,
    bias_max_speed: float = np.inf,
    bias_task_space: str = "position",
    bias_limit_margin: float | None = None,
    bias_delivery_check: bool = False,
    l1_penalty: float = 0.0,
    bias_switch: BiasSwitch | None = None,
    **options: Any,
) -> gym.Env | VectorEnv:
    """``task``'s env: one (``num_envs`` None) or B = ``num_envs`` episodes stepped together.

    Args:
        task: a psrab task (``reach``, ``pick-and-lift``, ``reach-obstacle``), or a registered Gymnasium id of a MuJoCo
            arm env (``Pusher-v5``; ``module:Id`` imports ``module`` first), built as
            ``psrab.integrations.gymnasium_task`` describes (its observation flattened when a Dict, its actions
            rescaled to [-1, 1], biased by ``psrab.wrap``).
        num_envs: None for a single env (a psrab task: ``ArmEnv`` inside Gymnasium's wrappers), else the batch size
            B (a psrab task: a ``BatchedArmEnv``; a Gymnasium id: B envs in a ``SyncVectorEnv``, autoreset
            disabled).
        robot: the arm of a psrab task, a name in ``psrab.robot.ROBOTS`` or a ``Robot`` (None: the Panda).
        nthread: physics threads of a psrab task's batch (0: the calling thread).
        reference_pose: q_ref (n,) in rad of the L1 every step reports, and of the bias ``"reference"`` (None: the
            arm's upright pose; a Gymnasium id's arm needs one where psrab knows none).
        bias: None or ``"none"`` (no bias; a Gymnasium id's env still reports L1), an objective's name
            (``reference``, ``obstacle``, ``joint-limits``) or an objective.
        bias_weights: diagonal of W of the bias ``"reference"`` (a scalar or (n,)).
        bias_step_size: alpha of the bias (rad/s per unit gradient).
        bias_log_loss: the bias descends log L instead of L (see ``psrab.bias.wrapper``).
        bias_max_speed: the largest joint speed (rad/s) of the executed bias (inf: no cap).
        bias_task_space: the hand's velocities the bias leaves unchanged: ``position`` (the paper's), ``position-yaw``
            or ``pose`` (see ``psrab.bias.readout``).
        bias_limit_margin: m (rad), the bias's joint-limit guard (``RedundantActionBias``'s ``limit_margin``: the
            bias takes no joint within m of a limit); None (the default here, unlike the wrapper's): no guard, the
            published envs and runs bit for bit.
        bias_delivery_check: leave the joints that did not deliver their commanded velocity out of the next step's
            bias (``RedundantActionBias``'s ``delivery_check``); False (the default here, unlike the wrapper's): the
            published envs and runs bit for bit.
        l1_penalty: the reward-shaping baseline's weight of L1 in the reward (a psrab task's batch only; 0: none).
        bias_switch: turns the bias on and off between steps (a psrab task's; None: always on).
        options: a psrab task's own options (pick-and-lift's ``grasp``) and, for a single env, ``ArmEnv``'s
            (``render_mode``, ``width``, ``height``, ``camera``); a Gymnasium id's: ``gym.make``'s.

    Returns:
        the env, inside the bias wrapper when biased (``RedundantActionBias`` or ``BatchedRedundantActionBias``; a
        Gymnasium id's: ``psrab.wrap``'s) and, batched, inside ``L1RewardPenalty`` when ``l1_penalty`` > 0.

    Raises:
        ValueError: an unknown task or id, a Gymnasium id given options of psrab's own tasks (naming them), the L1
            penalty on a single env, and every refusal of the env and the bias (each naming the value).
    """
    unbiased = bias is None or bias == "none"
    if bias_switch is not None and unbiased:
        raise ValueError(f"a bias switch needs a bias to switch; got bias={bias!r}")
    bias_options = {
        "step_size": bias_step_size,
        "log_loss": bias_log_loss,
        "max_speed": bias_max_speed,
        "task_space": bias_task_space,
        "limit_margin": bias_limit_margin,
        "delivery_check": bias_delivery_check,
    }
    if is_gymnasium_task(task):
        gymnasium_spec(task)
        psrab_only = {
            "robot": robot is not None,
            "nthread": nthread != 0,
            "l1_penalty": l1_penalty != 0.0,
            "bias_switch": bias_switch is not None,
        }
        if given := [name for name, set_ in psrab_only.items() if set_]:
            raise ValueError(
                f"{', '.join(given)}: psrab's own tasks only; the Gymnasium env {task!r} brings its own arm and "
                "takes the bias of psrab.wrap (objective, step size, log loss, max speed, task space, reference "
                "pose, weights)"
            )
        objective = None if unbiased else _bias_objective(bias, reference_pose, bias_weights)

        def make() -> gym.Env:
            return gymnasium_env(task, objective, reference_pose, bias_options, options)

        if num_envs is None:
            return make()
        return SyncVectorEnv([make] * num_envs, autoreset_mode=AutoresetMode.DISABLED)

    robot = get_robot("panda" if robot is None else robot)
    if num_envs is None:
        if l1_penalty:
            raise ValueError(f"the L1 reward penalty wraps batched envs only; got l1_penalty={l1_penalty} for one env")
        env: Any = gym.make(ENV_IDS[task], robot=robot, reference_pose=reference_pose, **options)
    else:
        env = BatchedArmEnv(make_task(task, robot, **options), num_envs, nthread=nthread, reference_pose=reference_pose)
    try:
        if not unbiased:
            objective = _bias_objective(bias, reference_pose, bias_weights, env.unwrapped.sim.model, robot)
            wrapper = RedundantActionBias if num_envs is None else BatchedRedundantActionBias
            env = wrapper(env, objective, **bias_options)
            if bias_switch is not None:
                bias_switch._attach(env, bias_step_size)
        if l1_penalty > 0:
            env = L1RewardPenalty(env, l1_penalty)
    except (TypeError, ValueError):
        env.close()  # stop its physics threads before the error leaves
        raise
    return env
