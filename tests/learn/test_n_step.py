"""n-step transitions: hand-computed returns, every stream against a brute-force reference, episode ends, refusals."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from psrab.learn.replay import NStepWriter, ReplayBuffer
from psrab.learn.td3 import TD3Config


def _contents(buffer: ReplayBuffer) -> dict[str, np.ndarray]:
    return {k: np.asarray(v) for k, v in buffer.state_dict().items() if k not in ("capacity", "position", "size")}


def _step(t: int, workers: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observation (B, 2) and action (B, 1) of step t, encoding (t, worker), and the next observation."""
    obs = np.stack([np.full(workers, t), np.arange(workers)], axis=1).astype(np.float32)
    return obs, obs[:, :1] / 100, obs + np.array([1, 0], np.float32)


def test_hand_computed_returns_and_the_episode_end() -> None:
    buffer = ReplayBuffer(100, 2, 1)
    writer = NStepWriter(buffer, 1, n_step=3, gamma=0.5)
    rewards = [1.0, 2.0, 4.0, 8.0, 16.0]  # a 5-step episode, truncated
    for t, r in enumerate(rewards):
        obs, action, next_obs = _step(t)
        writer.add(obs, action, [r], next_obs, [False], [t == 4])
        assert buffer.size == (0, 0, 1, 2, 5)[t]  # two steps wait for a full horizon; the end writes them all
    data = _contents(buffer)
    np.testing.assert_array_equal(data["obs"][:, 0], [0, 1, 2, 3, 4])
    # R_t = r_t + 0.5 r_{t+1} + 0.25 r_{t+2}, fewer terms at the end; s' is the observation `horizon` steps on
    np.testing.assert_allclose(data["reward"], [1 + 1 + 1, 2 + 2 + 2, 4 + 4 + 4, 8 + 8, 16])
    np.testing.assert_array_equal(data["horizon"], [3, 3, 3, 2, 1])
    np.testing.assert_array_equal(data["next_obs"][:, 0], [3, 4, 5, 5, 5])
    assert not data["terminated"].any()  # truncation: every one of them bootstraps


def test_a_terminated_episode_cuts_every_waiting_transition() -> None:
    buffer = ReplayBuffer(100, 2, 1)
    writer = NStepWriter(buffer, 1, n_step=4, gamma=0.9)
    for t in range(3):
        obs, action, next_obs = _step(t)
        writer.add(obs, action, [1.0], next_obs, [t == 2], [t == 2])
    data = _contents(buffer)
    np.testing.assert_allclose(data["reward"], [1 + 0.9 + 0.81, 1 + 0.9, 1])
    np.testing.assert_array_equal(data["terminated"], [1, 1, 1])
    np.testing.assert_array_equal(data["horizon"], [3, 2, 1])


def _reference(
    rewards: np.ndarray, terminated: np.ndarray, ended: np.ndarray, n: int, gamma: float
) -> dict[tuple[int, int], tuple[float, ...]]:
    """Every n-step transition of the streams (T, B), computed episode by episode from the definition:
    (t, worker) -> (return, t of s', terminated, horizon)."""
    out = {}
    steps, workers = rewards.shape
    for b in range(workers):
        start = 0
        for t in range(steps):
            if not ended[t, b] and t < steps - 1:
                continue
            if ended[t, b]:  # episode [start, t]; the stream's unfinished tail is still waiting
                for s in range(start, t + 1):
                    m = min(n, t + 1 - s)
                    ret = sum(gamma**k * rewards[s + k, b] for k in range(m))
                    out[s, b] = (ret, s + m, float(terminated[s + m - 1, b]), m)
            else:
                for s in range(start, t + 2 - n):  # full horizons of the unfinished tail
                    ret = sum(gamma**k * rewards[s + k, b] for k in range(n))
                    out[s, b] = (ret, s + n, 0.0, n)
            start = t + 1
    return out


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(1, 5),
    workers=st.integers(1, 3),
    gamma=st.sampled_from([0.0, 0.5, 0.95, 1.0]),
    data=st.data(),
)
def test_every_stream_matches_the_definition(n: int, workers: int, gamma: float, data: st.DataObject) -> None:
    steps = data.draw(st.integers(1, 12))

    def draw(values: st.SearchStrategy) -> np.ndarray:
        return np.array(data.draw(st.lists(values, min_size=steps * workers, max_size=steps * workers))).reshape(
            steps, workers
        )

    rewards, ended = draw(st.integers(-3, 3)).astype(float), draw(st.booleans())
    terminated = ended & draw(st.booleans())
    buffer = ReplayBuffer(1000, 2, 1)
    writer = NStepWriter(buffer, workers, n, gamma)
    for t in range(steps):
        obs, action, next_obs = _step(t, workers)
        writer.add(obs, action, rewards[t], next_obs, terminated[t], ended[t])
    got = _contents(buffer)
    fields = zip(got["obs"], got["reward"], got["next_obs"], got["terminated"], got["horizon"], strict=True)
    written = {(int(o[0]), int(o[1])): (r, int(s[0]), float(d), int(h)) for o, r, s, d, h in fields}
    assert buffer.size == len(written)  # no transition written twice
    expected = _reference(rewards, terminated, ended, n, gamma)
    assert written.keys() == expected.keys()
    for key, (ret, *rest) in expected.items():
        assert written[key][0] == pytest.approx(ret, rel=1e-6, abs=1e-6) and list(written[key][1:]) == rest, key


def test_one_step_writes_exactly_what_it_is_given() -> None:
    direct, through = ReplayBuffer(50, 2, 1), ReplayBuffer(50, 2, 1)
    writer = NStepWriter(through, 2, n_step=1, gamma=0.99)
    rng = np.random.default_rng(0)
    for t in range(7):
        obs, action, next_obs = _step(t, 2)
        reward, ended = rng.normal(size=2), rng.random(2) < 0.3
        direct.add_batch(obs, action, reward, next_obs, ended & (t % 2 == 0))
        writer.add(obs, action, reward, next_obs, ended & (t % 2 == 0), ended)
    for name, value in _contents(direct).items():
        np.testing.assert_array_equal(_contents(through)[name], value)


BAD_STEPS = [  # (what is wrong, the step's arrays (B = 2, obs_dim 2, act_dim 1) with it, the refusal)
    (
        "reward of 3 workers",
        {"reward": [1.0, 2.0, 3.0]},
        r"reward must have shape \(2,\) \(B = 2 workers\), got \(3,\)",
    ),
    ("a NaN reward", {"reward": [1.0, np.nan]}, "reward contains non-finite values"),
    (
        "observations too wide",
        {"obs": np.zeros((2, 3))},
        r"obs must have shape \(2, 2\) \(B = 2 workers\), got \(2, 3\)",
    ),
    (
        "flat observations",
        {"next_obs": np.zeros(2)},
        r"next_obs must have shape \(2, 2\) \(B = 2 workers\), got \(2,\)",
    ),
    (
        "actions too wide",
        {"action": np.zeros((2, 2))},
        r"action must have shape \(2, 1\) \(B = 2 workers\), got \(2, 2\)",
    ),
    (
        "a column of rewards",
        {"reward": [[1.0], [2.0]]},
        r"reward must have shape \(2,\) \(B = 2 workers\), got \(2, 1\)",
    ),
    ("ended of 1 worker", {"ended": [True]}, r"ended must have shape \(2,\) \(B = 2 workers\), got \(1,\)"),
    (
        "terminated without its episode ending",
        {"terminated": [False, True]},
        r"terminated without ended at worker\(s\) \[1\]: a terminal state ends the episode",
    ),
]


@pytest.mark.parametrize("n_step", [1, 3])
@pytest.mark.parametrize(("what", "bad", "message"), BAD_STEPS, ids=[case[0] for case in BAD_STEPS])
def test_bad_input_is_refused_and_changes_nothing(n_step: int, what: str, bad: dict, message: str) -> None:
    """A refused step, at the start of an episode or in its middle, keeps nothing: the writer then writes exactly
    what one that never saw it writes."""
    buffer, fresh = ReplayBuffer(50, 2, 1), ReplayBuffer(50, 2, 1)
    writer, reference = NStepWriter(buffer, 2, n_step, 0.9), NStepWriter(fresh, 2, n_step, 0.9)
    for t in range(4):
        obs, action, next_obs = _step(t, 2)
        good = {"obs": obs, "action": action, "reward": [t, -t], "next_obs": next_obs,
                "terminated": [False] * 2, "ended": [t == 3] * 2}  # fmt: skip
        if t in (0, 2):
            with pytest.raises(ValueError, match=message):
                writer.add(**{**good, **bad})
        for w in (writer, reference):
            w.add(**good)
    assert buffer.size == fresh.size == 8
    for name, value in _contents(fresh).items():
        np.testing.assert_array_equal(_contents(buffer)[name], value)


def test_bad_settings_are_refused() -> None:
    buffer = ReplayBuffer(50, 2, 1)
    with pytest.raises(ValueError, match="n_step must be an integer >= 1 env step, got 0"):
        NStepWriter(buffer, 2, 0, 0.9)
    with pytest.raises(ValueError, match="gamma must be in"):
        NStepWriter(buffer, 2, 3, 1.5)
    with pytest.raises(ValueError, match="n_step must be >= 1 env step, got 0"):
        TD3Config(n_step=0)


def test_clear_drops_the_waiting_transitions() -> None:
    buffer = ReplayBuffer(50, 2, 1)
    writer = NStepWriter(buffer, 1, 3, 0.9)
    for t in range(2):
        writer.add(*_step(t)[:2], [1.0], _step(t)[2], [False], [False])
    writer.clear()
    writer.add(*_step(5)[:2], [1.0], _step(5)[2], [False], [True])
    np.testing.assert_array_equal(_contents(buffer)["obs"][:, 0], [5])  # steps 0 and 1 are gone
