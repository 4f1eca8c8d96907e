"""TD3's levers against a critic that leaves its policy's returns (issue 33, item 1; all off by default):
layer-normalised critic layers, bootstrap targets clipped to the reward's bound, gradient-norm clipping, a target
that weights the twins' minimum against their mean, an ensemble of more than two critics, a conservative term at
the actor's actions, and critics that regress symlog(Q)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from psrab.learn.networks import actor_apply, mlp_apply, mlp_init
from psrab.learn.replay import Batch
from psrab.learn.td3 import (
    TD3Config,
    actor_value,
    critic_action_gradient,
    critic_apply,
    symexp,
    symlog,
    td3_init,
    td3_state_from_arrays,
    td3_state_to_arrays,
    td3_target,
    td3_update,
)

OBS, ACT = 3, 2
SMALL = TD3Config(hidden_sizes=(16, 16), warmup_steps=0, buffer_capacity=1000, gamma=0.9)


def _batch(rng: np.random.Generator, size: int = 32, reward_scale: float = 1.0) -> Batch:
    return Batch(
        obs=rng.normal(size=(size, OBS)).astype(np.float32),
        action=rng.uniform(-1, 1, (size, ACT)).astype(np.float32),
        reward=(reward_scale * rng.normal(size=size)).astype(np.float32),
        next_obs=rng.normal(size=(size, OBS)).astype(np.float32),
        terminated=np.zeros(size, np.float32),
        horizon=np.ones(size, np.float32),
    )


def _target_inputs(reward: jax.Array, next_obs: jax.Array, terminated: jax.Array | None = None) -> dict:
    """td3_target's keyword inputs for these transitions: one-step, no smoothing noise drawn, gamma 0.9."""
    size = reward.shape[0]
    return dict(
        reward=reward,
        next_obs=next_obs,
        terminated=jnp.zeros(size) if terminated is None else terminated,
        horizon=jnp.ones(size),
        noise=jnp.zeros((size, ACT)),
        gamma=0.9,
        target_noise=0.1,
        target_noise_clip=0.5,
    )


def test_a_layer_normalised_hidden_layer_is_hand_computed():
    params = mlp_init(jax.random.PRNGKey(0), (2, 3, 1), layer_norm=True)
    params[0] = {"W": jnp.eye(2, 3), "b": jnp.array([0.0, 0.0, 3.0]), "gain": jnp.array([1.0, 2.0, 1.0])}
    params[1] = {"W": jnp.ones((3, 1)), "b": jnp.zeros(1)}
    z = np.array([1.0, 2.0, 3.0])  # x = (1, 2): pre-activations x W + b
    normalised = (z - z.mean()) / np.sqrt(z.var() + 1e-5)
    expected = np.maximum(np.array([1.0, 2.0, 1.0]) * normalised, 0).sum()
    np.testing.assert_allclose(mlp_apply(params, jnp.array([1.0, 2.0])), [expected], rtol=1e-6)


def test_layer_norm_keeps_the_drawn_weights_and_makes_the_critic_blind_to_a_scaled_first_layer():
    plain = mlp_init(jax.random.PRNGKey(3), (5, 8, 8, 1))
    normed = mlp_init(jax.random.PRNGKey(3), (5, 8, 8, 1), layer_norm=True)
    for a, b in zip(plain, normed, strict=True):
        np.testing.assert_array_equal(a["W"], b["W"])
    assert [sorted(layer) for layer in normed] == [["W", "b", "gain"]] * 2 + [["W", "b"]]
    x = jax.random.normal(jax.random.PRNGKey(4), (10, 5))
    grown = [{**normed[0], "W": 100 * normed[0]["W"], "b": 100 * normed[0]["b"]}, *normed[1:]]
    np.testing.assert_allclose(mlp_apply(grown, x), mlp_apply(normed, x), rtol=1e-4, atol=1e-5)
    grown_plain = [{**plain[0], "W": 100 * plain[0]["W"], "b": 100 * plain[0]["b"]}, *plain[1:]]
    assert np.abs(mlp_apply(grown_plain, x) - mlp_apply(plain, x)).max() > 1.0  # without it, 100x scales through


@settings(deadline=None, max_examples=20)
@given(reward=st.floats(-1e3, 1e3), q_scale=st.floats(0.0, 1e4))
def test_clipped_targets_never_leave_the_rewards_bound(reward, q_scale):
    bound = 2.0 / (1 - 0.9)  # r_max 2, gamma 0.9
    key = jax.random.PRNGKey(0)
    actor = mlp_init(key, (OBS, 4, ACT))
    critic = mlp_init(key, (OBS + ACT, 4, 1))
    critic[-1] = {"W": critic[-1]["W"], "b": jnp.full((1,), q_scale)}  # a critic that says q_scale everywhere-ish
    common = _target_inputs(jnp.full((4,), reward), jnp.ones((4, OBS)))
    free = td3_target(actor, (critic, critic), **common)
    clipped = td3_target(actor, (critic, critic), **common, value_bound=bound)
    np.testing.assert_allclose(clipped, np.clip(free, -bound, bound), rtol=1e-6)
    assert np.all(np.abs(clipped) <= bound * (1 + 1e-6))


@settings(deadline=None, max_examples=20)
@given(weight=st.floats(0.0, 1.0), bias=st.floats(-50.0, 50.0))
def test_the_weighted_target_mixes_the_twins_minimum_and_mean_as_hand_computed(weight, bias):
    key = jax.random.PRNGKey(0)
    actor = mlp_init(key, (OBS, 4, ACT))
    low, high = mlp_init(jax.random.PRNGKey(1), (OBS + ACT, 4, 1)), mlp_init(jax.random.PRNGKey(2), (OBS + ACT, 4, 1))
    high[-1] = {"W": high[-1]["W"], "b": high[-1]["b"] + bias}  # the twins disagree by about `bias`
    common = _target_inputs(
        jnp.array([1.0, -2.0, 0.5]), jnp.arange(9.0).reshape(3, OBS) / 9, terminated=jnp.array([0.0, 0.0, 1.0])
    )
    next_action = actor_apply(actor, common["next_obs"])  # no noise drawn
    q1, q2 = (np.asarray(critic_apply(twin, common["next_obs"], next_action)) for twin in (low, high))
    twins = weight * np.minimum(q1, q2) + (1 - weight) * (q1 + q2) / 2
    expected = np.asarray(common["reward"]) + 0.9 * (1 - np.asarray(common["terminated"])) * twins
    got = td3_target(actor, (low, high), **common, min_weight=weight)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-4)
    plain = td3_target(actor, (low, high), **common)  # TD3's target, bit for bit at weight 1
    np.testing.assert_array_equal(td3_target(actor, (low, high), **common, min_weight=1.0), plain)


def test_a_critic_taught_rewards_beyond_its_bound_stays_within_it():
    rng = np.random.default_rng(0)
    config = dataclasses.replace(SMALL, critic_learning_rate=3e-2, tau=1.0, policy_delay=1)
    states = {
        bound: td3_init(jax.random.PRNGKey(1), OBS, ACT, dataclasses.replace(config, reward_bound=bound))
        for bound in (None, 1.0)
    }
    batch = _batch(rng, reward_scale=0.0)
    batch = batch._replace(reward=np.full(32, 5.0, np.float32))  # |r| = 5 > r_max = 1
    for bound, state in states.items():
        cfg = dataclasses.replace(config, reward_bound=bound)
        for _ in range(300):
            state, _ = td3_update(state, batch, cfg)
        states[bound] = state
    q = {bound: float(np.max(critic_apply(s.critics[0], batch.obs, batch.action))) for bound, s in states.items()}
    assert q[1.0] <= 1.0 / (1 - 0.9) * 1.05  # the bound r_max / (1 - gamma) = 10
    assert q[None] > 15.0  # unbounded, the same updates go towards 5 / (1 - 0.9) = 50


def test_gradient_clipping_bounds_each_step_of_the_critics():
    rng = np.random.default_rng(1)
    batch = _batch(rng, reward_scale=1e3)  # huge TD errors: huge gradients
    config = dataclasses.replace(SMALL, critic_learning_rate=1.0)

    def first_adam_input(cfg: TD3Config) -> float:
        """The global norm of the critics' change in one step of plain SGD-like size: Adam normalises per
        coordinate, so compare the clipped gradients through optax's state (its first moment, 1 - b1 of them)."""
        state, _ = td3_update(td3_init(jax.random.PRNGKey(2), OBS, ACT, cfg), batch, cfg)
        adam = state.critic_opt_state if cfg.max_grad_norm is None else state.critic_opt_state[1]
        leaves = jax.tree_util.tree_leaves(adam[0].mu)
        return float(jnp.sqrt(sum(jnp.sum(leaf**2) for leaf in leaves)) / 0.1)  # mu = (1 - 0.9) g after one step

    assert first_adam_input(config) > 100.0
    assert first_adam_input(dataclasses.replace(config, max_grad_norm=1.0)) == pytest.approx(1.0, rel=1e-4)


def test_an_ensembles_target_takes_the_drawn_pair_and_its_actor_the_ensembles_mean():
    actor = mlp_init(jax.random.PRNGKey(0), (OBS, 8, ACT))
    critics = tuple(mlp_init(jax.random.PRNGKey(10 + i), (OBS + ACT, 8, 1)) for i in range(4))
    rng = np.random.default_rng(7)
    common = _target_inputs(
        jnp.asarray(rng.normal(size=5), jnp.float32), jnp.asarray(rng.normal(size=(5, OBS)), jnp.float32)
    )
    next_action = actor_apply(actor, common["next_obs"])
    q = [np.asarray(critic_apply(critic, common["next_obs"], next_action)) for critic in critics]
    got = td3_target(actor, critics, **common, min_weight=0.75, pair=jnp.array([3, 1]))
    twins = 0.75 * np.minimum(q[3], q[1]) + 0.25 * (q[3] + q[1]) / 2
    np.testing.assert_allclose(got, np.asarray(common["reward"]) + 0.9 * twins, rtol=1e-5, atol=1e-5)
    with pytest.raises(ValueError, match="4 target critics: td3_target needs the pair"):
        td3_target(actor, critics, **common)
    obs, action = common["next_obs"], next_action
    np.testing.assert_allclose(actor_value(critics, obs, action), np.mean(q, axis=0), rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(actor_value(critics[:2], obs, action), q[0])  # the twins: Q1, as TD3


def test_every_critic_of_an_ensemble_learns_and_the_twins_draw_no_pair():
    config = dataclasses.replace(SMALL, critics=3, policy_delay=1)
    state = td3_init(jax.random.PRNGKey(2), OBS, ACT, config)
    assert len(state.critics) == 3
    twins = td3_init(jax.random.PRNGKey(2), OBS, ACT, SMALL)
    for member, twin in zip(state.critics[:2], twins.critics, strict=True):  # the first two are the twins' draws
        np.testing.assert_array_equal(member[0]["W"], twin[0]["W"])
    updated, _ = td3_update(state, _batch(np.random.default_rng(3)), config)
    for before, after in zip(state.critics, updated.critics, strict=True):
        assert not np.array_equal(before[0]["W"], after[0]["W"])
    assert not np.array_equal(state.actor[0]["W"], updated.actor[0]["W"])


def test_the_conservative_term_adds_beta_times_each_critics_gap_at_the_actors_action():
    state = td3_init(jax.random.PRNGKey(4), OBS, ACT, SMALL)
    batch = _batch(np.random.default_rng(5))
    policy_action = actor_apply(state.actor, jnp.asarray(batch.obs))
    gaps = [
        float(jnp.mean(critic_apply(c, batch.obs, policy_action) - critic_apply(c, batch.obs, batch.action)))
        for c in state.critics
    ]
    plain = float(td3_update(state, batch, SMALL)[1]["critic_loss"])
    conservative = dataclasses.replace(SMALL, conservative_weight=100.0)  # gaps of ~1e-3 at the initial weights
    got = float(td3_update(state, batch, conservative)[1]["critic_loss"])  # the same target: it has no beta in it
    assert got == pytest.approx(plain + 100.0 * sum(gaps), rel=1e-5)
    assert abs(got - plain) > 0.1


def test_a_conservative_critic_values_the_actors_actions_below_the_datas():
    rng = np.random.default_rng(6)
    batch = _batch(rng)
    config = dataclasses.replace(SMALL, policy_delay=10_000)  # the actor stays at its initial weights

    def gap_after_training(beta: float) -> float:
        cfg = dataclasses.replace(config, conservative_weight=beta)
        state = td3_init(jax.random.PRNGKey(7), OBS, ACT, cfg)
        for _ in range(200):
            state, _ = td3_update(state, batch, cfg)
        policy_action = actor_apply(state.actor, jnp.asarray(batch.obs))
        q1 = state.critics[0]
        return float(jnp.mean(critic_apply(q1, batch.obs, policy_action) - critic_apply(q1, batch.obs, batch.action)))

    plain, conservative = gap_after_training(0.0), gap_after_training(1.0)
    assert conservative < plain - 0.5, (plain, conservative)


@settings(deadline=None, max_examples=50)
@given(x=st.floats(-1e4, 1e4))
def test_symexp_inverts_symlog_which_is_odd_and_grows_as_the_log(x):
    value = jnp.float32(x)
    assert float(symexp(symlog(value))) == pytest.approx(x, rel=1e-5, abs=1e-5)
    assert float(symlog(-value)) == -float(symlog(value))
    assert float(symlog(value)) == pytest.approx(np.sign(x) * np.log1p(abs(x)), rel=1e-5, abs=1e-6)


def test_a_symlog_critic_is_read_in_reward_units_by_the_target_the_actor_and_the_critic_row():
    actor = mlp_init(jax.random.PRNGKey(0), (OBS, 8, ACT))
    low, high = (mlp_init(jax.random.PRNGKey(k), (OBS + ACT, 8, 1)) for k in (1, 2))
    high[-1] = {"W": high[-1]["W"], "b": high[-1]["b"] + 3.0}  # outputs ~3 above: values ~e^3 times the other's
    rng = np.random.default_rng(8)
    common = _target_inputs(
        jnp.asarray(rng.normal(size=5), jnp.float32), jnp.asarray(rng.normal(size=(5, OBS)), jnp.float32)
    )
    obs, action = common["next_obs"], actor_apply(actor, common["next_obs"])
    outputs = [np.asarray(critic_apply(c, obs, action)) for c in (low, high)]
    values = [np.sign(o) * np.expm1(np.abs(o)) for o in outputs]
    np.testing.assert_allclose(critic_apply(low, obs, action, symlog_output=True), values[0], rtol=1e-5, atol=1e-6)
    expected = np.asarray(common["reward"]) + 0.9 * (0.75 * np.minimum(*values) + 0.25 * (values[0] + values[1]) / 2)
    got = td3_target(actor, (low, high), **common, min_weight=0.75, symlog_output=True)
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)  # in reward units, not in the outputs' log units
    np.testing.assert_allclose(actor_value((low, high), obs, action, True), values[0], rtol=1e-5, atol=1e-6)
    slope = np.exp(np.abs(outputs[0]))[:, None]  # d symexp(y) / dy = e^|y|
    np.testing.assert_allclose(
        critic_action_gradient(low, obs, action, True), slope * critic_action_gradient(low, obs, action), rtol=1e-4
    )


def test_a_symlog_critic_regresses_on_the_symlog_of_its_target():
    config = dataclasses.replace(SMALL, critic_symlog=True)
    state = td3_init(jax.random.PRNGKey(4), OBS, ACT, config)
    batch = _batch(np.random.default_rng(5), reward_scale=20.0)
    _, noise_key = jax.random.split(state.key)  # the update's own smoothing-noise draw
    target = td3_target(
        state.actor_target,
        state.critics_target,
        jnp.asarray(batch.reward),
        jnp.asarray(batch.next_obs),
        jnp.asarray(batch.terminated),
        jnp.asarray(batch.horizon),
        jax.random.normal(noise_key, batch.action.shape),
        gamma=config.gamma,
        target_noise=config.target_noise,
        target_noise_clip=config.target_noise_clip,
        symlog_output=True,
    )
    outputs = [np.asarray(critic_apply(c, batch.obs, batch.action)) for c in state.critics]
    in_log_units = sum(np.mean((o - np.sign(target) * np.log1p(np.abs(target))) ** 2) for o in outputs)
    in_reward_units = sum(np.mean((np.sign(o) * np.expm1(np.abs(o)) - target) ** 2) for o in outputs)
    metrics = td3_update(state, batch, config)[1]
    assert float(metrics["critic_loss"]) == pytest.approx(in_log_units, rel=1e-5)
    assert abs(in_reward_units - in_log_units) > 10.0  # rewards ~20: the two losses are far apart
    assert float(metrics["target_mean"]) == pytest.approx(float(np.mean(target)), rel=1e-5)


def test_a_symlog_critic_fits_small_and_large_values_to_the_same_relative_error():
    """Terminal transitions (the target is the reward itself) with rewards from 1 to ~400 at random inputs, more than
    a small critic can fit: the plain critic's squared error is set by the large values, so it misses the small ones
    by many times what they are worth; the symlog critic's error is relative, about alike for small and large."""
    rng = np.random.default_rng(9)
    batch = _batch(rng, size=256)
    reward = np.exp(rng.uniform(0.0, 6.0, 256)).astype(np.float32)
    batch = batch._replace(reward=reward, terminated=np.ones(256, np.float32))
    small = reward < 5.0

    def relative_errors(symlog_critic: bool) -> tuple[float, float]:
        """Median |Q - r| / r over the small rewards (< 5) and over the others."""
        cfg = dataclasses.replace(
            SMALL, hidden_sizes=(32, 32), critic_symlog=symlog_critic, critic_learning_rate=3e-3, batch_size=256
        )
        state = td3_init(jax.random.PRNGKey(10), OBS, ACT, cfg)
        for _ in range(1000):
            state, _ = td3_update(state, batch, cfg)
        error = np.abs(np.asarray(critic_apply(state.critics[0], batch.obs, batch.action, symlog_critic)) - reward)
        return float(np.median(error[small] / reward[small])), float(np.median(error[~small] / reward[~small]))

    (plain_small, plain_large), (symlog_small, symlog_large) = relative_errors(False), relative_errors(True)
    assert plain_small > 10 * plain_large, (plain_small, plain_large)  # measured: 13.7 against 0.59
    assert symlog_small < 3 * symlog_large, (symlog_small, symlog_large)  # 0.46 against 0.28
    assert symlog_small < plain_small / 5


@pytest.mark.parametrize(
    "change",
    [
        {"critic_layer_norm": True},
        {"max_grad_norm": 0.5},
        {"reward_bound": 1.0},
        {"critics": 4},
        {"critic_symlog": True},
    ],
    ids=lambda c: next(iter(c)),
)
def test_a_state_with_a_lever_round_trips_through_its_arrays(change):
    config = dataclasses.replace(SMALL, **change)
    state, _ = td3_update(td3_init(jax.random.PRNGKey(5), OBS, ACT, config), _batch(np.random.default_rng(2)), config)
    restored = td3_state_from_arrays(td3_state_to_arrays(state), OBS, ACT, config)
    for a, b in zip(jax.tree_util.tree_leaves(state), jax.tree_util.tree_leaves(restored), strict=True):
        np.testing.assert_array_equal(a, b)
    if change in ({"critic_layer_norm": True}, {"critics": 4}):
        with pytest.raises(ValueError):  # such a checkpoint does not load into the paper's critics
            td3_state_from_arrays(td3_state_to_arrays(state), OBS, ACT, SMALL)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"reward_bound": 0.0}, "reward_bound must be finite and > 0 .or unset., got 0.0"),
        ({"max_grad_norm": float("nan")}, "max_grad_norm must be finite and > 0 .or unset., got nan"),
        ({"reward_bound": 1.0, "gamma": 1.0}, "reward_bound .* needs gamma < 1, got 1.0"),
        ({"target_min_weight": 1.5}, r"target_min_weight must be in \[0, 1\], got 1.5"),
        ({"critics": 1}, r"critics must be >= 2 .the twins' minimum needs a pair., got 1"),
        ({"conservative_weight": -1.0}, "conservative_weight must be finite and >= 0, got -1.0"),
        ({"conservative_weight": float("inf")}, "conservative_weight must be finite and >= 0, got inf"),
    ],
)
def test_bad_lever_values_are_refused_by_name(change, message):
    with pytest.raises(ValueError, match=message):
        dataclasses.replace(SMALL, **change)


def test_the_levers_are_off_by_default():
    config = TD3Config()
    assert (config.critic_layer_norm, config.reward_bound, config.max_grad_norm) == (False, None, None)
    assert config.target_min_weight == 1.0  # TD3's clipped double Q
    assert config.critics == 2  # TD3's twins
    assert config.conservative_weight == 0.0
    assert not config.critic_symlog  # the critics output Q
