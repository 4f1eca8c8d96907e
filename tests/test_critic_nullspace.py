"""The critic-nullspace bias (``bias.critic``): with the critic's row the bias changes Q only to second order."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from psrab.bias import BatchedRedundantActionBias, bias_action
from psrab.bias.wrapper import bias_wrapper_of
from psrab.envs import BatchedArmEnv
from psrab.learn.critic_probe import log_log_slope, value_changes
from psrab.learn.td3 import TD3Config, critic_action_gradient, td3_init
from psrab.robot import PANDA
from psrab.run.agents.td3 import TD3Learner
from psrab.run.config import TrainConfig
from psrab.run.env_from_config import make_env

SCALES = np.logspace(-3, -0.5, 8)
"""eps, the bias's length in action units."""


@pytest.mark.parametrize("task_space", ["position", "position-yaw"])
def test_with_the_critic_row_q_changes_to_second_order_along_the_bias_and_to_first_without(task_space):
    """Real reach states after random steps, random actions and an untrained critic (the property holds for any
    differentiable critic): mean |Q(s, a + eps b/|b|) - Q(s, a)| grows as eps (slope 1) along the kinematic bias and
    as eps^2 (slope 2) along the bias with the critic's row, whose first-order change g . b is 0."""
    from psrab.bias.readout import task_jacobian

    env = BatchedRedundantActionBias(BatchedArmEnv("reach", 32), "reference", task_space=task_space)
    obs, _ = env.reset(seed=list(range(32)))
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs = env.step(rng.uniform(-1, 1, (32, 8)))[0]
    critic = td3_init(jax.random.PRNGKey(0), 27, 8, TD3Config(hidden_sizes=(64, 64))).critics[0]
    sim, action = env.unwrapped.sim, rng.uniform(-1, 1, (32, 8)).astype(np.float32)
    gradient = np.asarray(critic_action_gradient(critic, obs, action), dtype=float)
    jacobian = task_jacobian(sim.jacobian, sim.angular_jacobian, task_space)
    slopes = {}
    for name, rows in (("kinematic", None), ("critic", gradient[:, None, :])):
        bias = bias_action(jacobian, env.objective(sim.arm_q)[1], PANDA, constraint_rows=rows)
        np.testing.assert_allclose(np.einsum("bkn,bn->bk", jacobian, bias[:, :7]), 0.0, atol=1e-9)
        direction = bias / np.linalg.norm(bias, axis=1, keepdims=True)
        slopes[name] = log_log_slope(SCALES, value_changes(critic, obs, action, direction, SCALES))
    print(f"{task_space}: log-log slope of |dQ| against |b|: {slopes}")
    assert 0.9 < slopes["kinematic"] < 1.2
    # A ReLU critic is piecewise linear in a: along g's nullspace Q changes only where the step crosses a kink, a share
    # of the states that grows with eps, so the slope is 2 or (few crossings at the smallest eps) steeper.
    assert slopes["critic"] > 1.8


def test_the_td3_learner_hands_the_bias_the_critics_gradient_at_the_action_stepped():
    """With ``bias.critic`` the collector's hook sets the online critic's grad_a Q1(s, a) as the next step's
    constraint row: that step's executed bias is orthogonal to it; without the option there is no hook."""
    config = TrainConfig()
    config = dataclasses.replace(
        config, num_envs=4, bias=dataclasses.replace(config.bias, objective="reference", critic=True)
    )
    env = make_env(config, config.num_envs)
    learner = TD3Learner(config, env)
    obs, _ = env.reset(seed=[0, 1, 2, 3])
    action = np.random.default_rng(1).uniform(-1, 1, (4, 8)).astype(np.float32)
    learner.collector.action_hook(obs, action)
    gradient = np.asarray(critic_action_gradient(learner.state.critics[0], obs, action), dtype=float)
    np.testing.assert_array_equal(bias_wrapper_of(env).bias.constraint_rows[:, 0], gradient)
    bias = env.step(action)[4]["bias"]
    assert np.all(np.abs(np.einsum("bn,bn->b", gradient[:, :7], bias[:, :7])) < 1e-9 * np.linalg.norm(gradient))
    assert np.abs(bias).max() > 1e-3
    env.close()
    plain = dataclasses.replace(config, bias=dataclasses.replace(config.bias, critic=False))
    env = make_env(plain, plain.num_envs)
    assert TD3Learner(plain, env).collector.action_hook is None
    env.close()
