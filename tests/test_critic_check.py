"""The critic's honesty check (issue 33, item 1; ``validation.critic_check``, off by default): at each validation,
what TD3's critic says its greedy policy earns from each episode's first state, against the discounted return the
policy measured there."""

from __future__ import annotations

from dataclasses import replace

import jax.numpy as jnp
import numpy as np
import pytest

from psrab.learn.population import evaluate_population
from psrab.run.checkpoint import load_checkpoint, split_parts
from psrab.run.config import ValidationConfig
from psrab.run.env_from_config import make_env
from psrab.run.seeds import VALIDATION_SEED
from psrab.run.train import train
from psrab.run.validation import critic_against_returns
from tests.learn.toy_envs import point_reach_vector_env
from tests.test_train import rows, tiny

GAMMA = 0.9


def test_discounted_returns_and_first_observations_are_hand_computed():
    # a policy of zeros acts 0: the point stays at the origin, every reward is -|target|, 25 steps (truncated), or
    # fewer where the target lies within the reach radius of 0.6 of the origin (terminated at the first step)
    sizes = (4, 3, 2)
    zeros = jnp.zeros((1, 4 * 3 + 3 + 3 * 2 + 2))
    seeds = [3, 4, 5, 6, 7]
    result = evaluate_population(point_reach_vector_env(2, reach_radius=0.6), zeros, seeds, sizes, discount=GAMMA)
    reference = point_reach_vector_env(1, reach_radius=0.6)
    for n, seed in enumerate(seeds):
        first, _ = reference.reset(seed=[seed])
        distance = float(np.linalg.norm(first[0, 2:]))
        steps = 1 if distance < 0.6 else 25
        assert result.lengths[0, n] == steps
        np.testing.assert_array_equal(result.start_observations[0, n], first[0])
        expected = -distance * sum(GAMMA**t for t in range(steps))
        assert result.discounted_returns[0, n] == pytest.approx(expected, rel=1e-6)
    assert len(set(result.lengths[0])) == 2  # both kinds of episode were there
    plain = evaluate_population(point_reach_vector_env(2, reach_radius=0.6), zeros, seeds, sizes)
    assert plain.start_observations is None and plain.discounted_returns is None
    np.testing.assert_array_equal(plain.returns, result.returns)  # the discount changes nothing else


def test_the_critic_is_held_against_the_measured_returns():
    sizes = (4, 3, 2)
    zeros = jnp.zeros((1, 4 * 3 + 3 + 3 * 2 + 2))
    result = evaluate_population(point_reach_vector_env(2), zeros, [1, 2], sizes, discount=GAMMA)
    critic = lambda obs: 2.0 * obs[:, 2]  # noqa: E731  (a "critic" of the target's x, to hand-compute against)
    check = critic_against_returns(result, critic)
    estimate = 2.0 * result.start_observations[0, :, 2].mean()
    assert check["critic_start_value"] == pytest.approx(estimate, rel=1e-6)
    assert check["discounted_return"] == pytest.approx(result.discounted_returns.mean())
    assert check["critic_over_return"] == pytest.approx(estimate / result.discounted_returns.mean(), rel=1e-6)
    without = evaluate_population(point_reach_vector_env(2), zeros, [1, 2], sizes)
    with pytest.raises(ValueError, match="run without a discount"):
        critic_against_returns(without, critic)


@pytest.mark.parametrize("symlog", [False, True], ids=["Q", "symlog-Q"])
def test_a_td3_run_logs_its_critics_value_of_the_validation_starts(tmp_path, symlog):
    config = tiny("td3", tmp_path, validation=ValidationConfig(interval_episodes=8, episodes=4, critic_check=True))
    config = replace(config, td3=replace(config.td3, critic_symlog=symlog))
    run_dir = train(config, show_progress=False)
    table = rows(run_dir)
    columns = ("val_critic_start_value", "val_discounted_return", "val_critic_over_return")
    assert all(np.isfinite(float(row[column])) for row in table for column in columns)

    # the last row's estimate is the checkpointed critic's on the validation episodes' first states
    from psrab.learn.td3 import act, critic_apply, td3_state_from_arrays

    arrays, _ = load_checkpoint(run_dir / "checkpoint.npz")
    env = make_env(config, 4, shaped=False)
    state_arrays = split_parts(arrays)["td3"]
    obs_dim, act_dim = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    state = td3_state_from_arrays(state_arrays, obs_dim, act_dim, config.td3)
    starts, _ = env.reset(seed=list(range(VALIDATION_SEED, VALIDATION_SEED + 4)))
    starts = jnp.asarray(starts, jnp.float32)
    outputs = critic_apply(state.critics[0], starts, act(state.actor, starts))
    estimate = float(np.mean(critic_apply(state.critics[0], starts, act(state.actor, starts), symlog)))
    assert float(table[-1]["val_critic_start_value"]) == pytest.approx(estimate, rel=1e-5)  # in reward units
    if symlog:
        assert estimate == pytest.approx(float(np.mean(np.sign(outputs) * np.expm1(np.abs(outputs)))), rel=1e-5)
        assert abs(estimate - float(np.mean(outputs))) > 1e-3  # not the network's own output
    env.close()


def test_without_the_check_the_metrics_are_those_of_before(tmp_path):
    run_dir = train(tiny("td3", tmp_path), show_progress=False)
    assert not any(column.startswith("val_critic") for column in rows(run_dir)[0])


def test_the_check_is_refused_for_es(tmp_path):
    with pytest.raises(ValueError, match=r"validation.critic_check needs TD3's critic, and 'es' has none"):
        tiny("es", tmp_path, validation=ValidationConfig(interval_episodes=16, episodes=4, critic_check=True))


def test_the_report_draws_the_critic_against_its_returns_where_it_was_logged(tmp_path):
    from psrab.report.report import write_report
    from psrab.run.experiment import finish_run

    checked = tiny(
        "td3", tmp_path / "runs", validation=ValidationConfig(interval_episodes=8, episodes=4, critic_check=True)
    )
    train(checked, show_progress=False)
    finish_run(checked, 2)
    report = write_report([tmp_path / "runs"], tmp_path / "report", filmstrip_episodes=False).read_text()
    assert "![the critic against its policy's discounted return](critic-td3-reach.png)" in report
    assert (tmp_path / "report" / "critic-td3-reach.png").stat().st_size > 10_000
