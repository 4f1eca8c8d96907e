"""Ring-buffer replay: contents, wrap-around, validation, .npz round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from psrab.learn.replay import ReplayBuffer


def _transitions(start: int, count: int) -> tuple[np.ndarray, ...]:
    """Transitions whose every field encodes their index i = start..start+count-1."""
    i = np.arange(start, start + count, dtype=np.float32)
    obs = np.stack([i, -i, 2 * i], axis=1)
    action = np.stack([i / 1000, -i / 1000], axis=1)
    return obs, action, 10 * i, obs + 0.5, (i % 3 == 0), 1 + i % 4


def _assert_consistent(batch) -> None:
    i = batch.obs[..., 0]
    np.testing.assert_allclose(batch.obs[..., 1], -i)
    np.testing.assert_allclose(batch.action[..., 0], i / 1000, rtol=1e-6)
    np.testing.assert_allclose(batch.reward, 10 * i)
    np.testing.assert_allclose(batch.next_obs, batch.obs + 0.5)
    np.testing.assert_array_equal(batch.terminated, (i % 3 == 0).astype(np.float32))
    np.testing.assert_array_equal(batch.horizon, 1 + i % 4)


def test_add_and_sample() -> None:
    buffer = ReplayBuffer(100, 3, 2)
    buffer.add_batch(*_transitions(0, 4))
    buffer.add_batch(*_transitions(4, 4))
    assert buffer.size == len(buffer) == 8
    batch = buffer.sample(np.random.default_rng(0), 256)
    assert batch.obs.shape == (256, 3) and batch.action.shape == (256, 2) and batch.reward.shape == (256,)
    assert batch.obs.dtype == np.float32
    _assert_consistent(batch)
    assert set(batch.obs[:, 0].astype(int)) == set(range(8))  # uniform over what is held
    stacked = buffer.sample(np.random.default_rng(0), 10, num_batches=3)
    assert stacked.obs.shape == (3, 10, 3) and stacked.terminated.shape == (3, 10)
    _assert_consistent(stacked)


def test_wrap_around_keeps_newest() -> None:
    buffer = ReplayBuffer(5, 3, 2)
    buffer.add_batch(*_transitions(0, 3))
    buffer.add_batch(*_transitions(3, 4))  # 7 added, capacity 5: 0 and 1 overwritten
    assert buffer.size == 5
    held = set(buffer.sample(np.random.default_rng(1), 500).obs[:, 0].astype(int))
    assert held == {2, 3, 4, 5, 6}
    buffer.add_batch(*_transitions(7, 12))  # more than capacity at once: newest 5 survive
    assert set(buffer.sample(np.random.default_rng(1), 500).obs[:, 0].astype(int)) == set(range(14, 19))


def test_rejects_bad_batches_without_change() -> None:
    buffer = ReplayBuffer(10, 3, 2)
    buffer.add_batch(*_transitions(0, 2))
    obs, action, reward, next_obs, terminated, _ = _transitions(2, 2)
    with pytest.raises(ValueError, match="action must have shape"):
        buffer.add_batch(obs, action[:, :1], reward, next_obs, terminated)
    bad = reward.copy()
    bad[1] = np.nan
    with pytest.raises(ValueError, match="reward contains non-finite"):
        buffer.add_batch(obs, action, bad, next_obs, terminated)
    with pytest.raises(ValueError, match=r"horizon must be >= 1 env step, got \[0.\]"):
        buffer.add_batch(obs, action, reward, next_obs, terminated, [1, 0])
    assert buffer.size == 2
    assert set(buffer.sample(np.random.default_rng(0), 100).obs[:, 0].astype(int)) == {0, 1}
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(3, 3, 2).sample(np.random.default_rng(0), 1)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(0, 3, 2)


@pytest.mark.parametrize("added", [3, 13])  # partly filled, and wrapped around
def test_state_dict_npz_round_trip(tmp_path: Path, added: int) -> None:
    buffer = ReplayBuffer(8, 3, 2)
    buffer.add_batch(*_transitions(0, added))
    state = buffer.state_dict()
    assert all(isinstance(v, np.ndarray | int) for v in state.values())
    path = tmp_path / "replay.npz"
    np.savez(path, **state)
    with np.load(path, allow_pickle=False) as data:
        restored = ReplayBuffer(8, 3, 2)
        restored.load_state_dict(dict(data))
    assert restored.size == buffer.size
    for a, b in zip(
        buffer.sample(np.random.default_rng(5), 64),
        restored.sample(np.random.default_rng(5), 64),
        strict=True,
    ):
        np.testing.assert_array_equal(a, b)
    # the write position is restored too: both overwrite the same slots next
    buffer.add_batch(*_transitions(100, 4))
    restored.add_batch(*_transitions(100, 4))
    for a, b in zip(buffer.state_dict().values(), restored.state_dict().values(), strict=True):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(9, 3, 2).load_state_dict(state)


def test_protected_head_survives_wrap_around_and_is_sampled_alone() -> None:
    buffer = ReplayBuffer(10, 3, 2, protected=4)
    for start in range(0, 31, 3):  # 33 transitions through 10 slots
        buffer.add_batch(*_transitions(start, 3))
    held = np.sort(buffer.state_dict()["obs"][:, 0].astype(int))
    np.testing.assert_array_equal(held, [0, 1, 2, 3, 27, 28, 29, 30, 31, 32])  # the head, then the newest 6
    demos = buffer.sample(np.random.default_rng(0), 200, num_batches=2, protected_only=True)
    _assert_consistent(demos)
    assert set(demos.obs[..., 0].astype(int).ravel()) == {0, 1, 2, 3}


def test_protected_head_round_trip_and_checks() -> None:
    buffer = ReplayBuffer(10, 3, 2, protected=4)
    buffer.add_batch(*_transitions(0, 13))
    restored = ReplayBuffer(10, 3, 2, protected=4)
    restored.load_state_dict(buffer.state_dict())
    restored.add_batch(*_transitions(13, 1))
    buffer.add_batch(*_transitions(13, 1))
    np.testing.assert_array_equal(restored.state_dict()["obs"], buffer.state_dict()["obs"])
    with pytest.raises(ValueError, match="protected 4"):
        ReplayBuffer(10, 3, 2).load_state_dict(buffer.state_dict())
    with pytest.raises(ValueError, match=r"protected must be an integer in \[0, capacity = 10\), got 10"):
        ReplayBuffer(10, 3, 2, protected=10)
    with pytest.raises(ValueError, match="protected head holds 2 of 4"):
        partial = ReplayBuffer(10, 3, 2, protected=4)
        partial.add_batch(*_transitions(0, 2))
        partial.sample(np.random.default_rng(0), 5, protected_only=True)


def test_transitions_without_a_horizon_are_one_step() -> None:
    buffer = ReplayBuffer(8, 3, 2)
    buffer.add_batch(*_transitions(0, 3)[:5])  # no horizon given
    np.testing.assert_array_equal(buffer.state_dict()["horizon"], [1, 1, 1])
    saved_before_n_step = {k: v for k, v in buffer.state_dict().items() if k != "horizon"}
    restored = ReplayBuffer(8, 3, 2)
    restored.load_state_dict(saved_before_n_step)
    np.testing.assert_array_equal(restored.sample(np.random.default_rng(0), 20).horizon, np.ones(20))
