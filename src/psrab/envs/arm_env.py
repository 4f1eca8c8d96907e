"""The single Gymnasium environment of a task on a robot (the Panda or another): one ``ArmSimulation``."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

from psrab.envs.live_viewer import LiveViewer
from psrab.envs.simulation import ArmSimulation, step_info
from psrab.envs.task import Task
from psrab.robot.description import check_actions


class ArmEnv(gym.Env):
    """A task on its robot (``task.robot``) as a Gymnasium environment; see the task classes' docstrings.

    ``model`` and ``data`` are MuJoCo's (``data`` holds the current qpos/qvel; its derived quantities
    are those of the last physics substep, as in Gymnasium's MuJoCo environments).
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        task: Task,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        camera: str = "front",
        reference_pose: np.ndarray | None = None,
    ):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.task = task
        self.sim = ArmSimulation(task, num_envs=1, reference_pose=reference_pose)
        self.render_mode = render_mode
        self.width, self.height, self.camera = width, height, camera
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (self.sim.observation_size,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (task.robot.action_size,), np.float32)
        self._renderer: mujoco.Renderer | None = None
        self._viewer: LiveViewer | None = None
        self._steps = 0
        self._layout: dict[str, np.ndarray] = {}

    @property
    def model(self) -> mujoco.MjModel:
        return self.sim.model

    @property
    def data(self) -> mujoco.MjData:
        return self.sim.datas[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._layout = self.task.sample(self.np_random)
        self.sim.reset([self._layout])
        self.sim.sync_data()
        self._steps = 0
        outcome = self.sim.initial_outcome()
        if self.render_mode == "human":
            self.render()
        return self.sim.observe(outcome.observation)[0], {"tip_position": self.sim.tip[0].copy()}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        outcome, readings = self.sim.step_checked(
            check_actions(action, self.action_space.shape, self.sim.action_holds)[None]
        )
        self._steps += 1
        info = step_info(outcome, readings)
        truncated = bool(self._steps >= self.task.episode_steps or info["sim_unstable"])
        if self.render_mode == "human":
            self.render()
        return self.sim.observe(outcome.observation)[0], float(outcome.reward[0]), False, truncated, info

    def scene_data(self) -> mujoco.MjData:
        """``data`` holding the current state, forward-computed, with the task's markers placed: what is drawn."""
        self.task.show(self.data, self._layout)
        return self.sim.sync_data()

    def render(self) -> np.ndarray | None:
        data = self.scene_data()
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                self._renderer = mujoco.Renderer(self.model, self.height, self.width)
            self._renderer.update_scene(data, camera=self.camera)
            return self._renderer.render()
        if self.render_mode == "human":
            if self._viewer is None:
                self._viewer = LiveViewer(self.model, fps=self.metadata["render_fps"])
            self._viewer.show(data)
        return None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self.sim.close()
