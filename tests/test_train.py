"""Training runs end to end: determinism, kill-and-resume, refused checkpoints, learning on PandaReach."""

from __future__ import annotations

import csv
import dataclasses
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from psrab.run.checkpoint import CheckpointError, load_checkpoint
from psrab.run.config import TrainConfig, ValidationConfig, preset, replace
from psrab.run.policy import Policy
from psrab.run.train import train


def tiny(algorithm: str, runs_dir, **changes) -> TrainConfig:
    """A run of a few seconds: small networks, few episodes, validation every round."""
    config = preset("quick", algorithm, "reach")
    config = replace(
        config,
        runs_dir=str(runs_dir),
        num_envs=4,
        nthread=0,
        total_episodes=24 if algorithm == "td3" else 48,
        validation=ValidationConfig(interval_episodes=8 if algorithm == "td3" else 16, episodes=4),
        td3=dataclasses.replace(config.td3, hidden_sizes=(16, 16), warmup_steps=200, buffer_capacity=2000),
        es=dataclasses.replace(config.es, hidden_sizes=(8, 8), population_size=4, episodes_per_offspring=2),
        bias=dataclasses.replace(config.bias, objective="reference"),
    )
    return replace(config, **changes)


def rows(run_dir) -> list[dict[str, str]]:
    with (run_dir / "metrics.csv").open() as file:
        return list(csv.DictReader(file))


def without_time(table: list[dict[str, str]]) -> list[dict[str, str]]:
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in table]


@pytest.mark.parametrize("algorithm", ["td3", "es"])
def test_same_seed_same_run(tmp_path, algorithm):
    first = train(tiny(algorithm, tmp_path / "a"), show_progress=False)
    second = train(tiny(algorithm, tmp_path / "b"), show_progress=False)
    np.testing.assert_array_equal(Policy.load(first / "policy.npz")[0].flat, Policy.load(second / "policy.npz")[0].flat)
    assert without_time(rows(first)) == without_time(rows(second))
    other = train(tiny(algorithm, tmp_path / "c", seed=1), show_progress=False)
    assert not np.array_equal(Policy.load(first / "policy.npz")[0].flat, Policy.load(other / "policy.npz")[0].flat)
    assert len(rows(first)) == 4  # validation at 0 and after each interval


@pytest.mark.parametrize("algorithm", ["td3", "es"])
def test_interrupted_and_resumed_run_ends_bit_identical(tmp_path, algorithm):
    reference = train(tiny(algorithm, tmp_path / "whole"), show_progress=False)
    interrupted = tiny(algorithm, tmp_path / "cut")
    train(interrupted, show_progress=False, stop_after=1)
    assert not (tmp_path / "cut" / interrupted.name / "policy.npz").exists()
    resumed = train(interrupted, resume=True, show_progress=False)
    np.testing.assert_array_equal(
        Policy.load(reference / "policy.npz")[0].flat, Policy.load(resumed / "policy.npz")[0].flat
    )
    reference_arrays, _ = load_checkpoint(reference / "checkpoint.npz")
    resumed_arrays, _ = load_checkpoint(resumed / "checkpoint.npz")
    for name, value in reference_arrays.items():  # optimiser states, buffer, RNG keys too
        np.testing.assert_array_equal(value, resumed_arrays[name], err_msg=name)
    assert without_time(rows(reference)) == without_time(rows(resumed))


def resumes_bit_identical(config_of, tmp_path) -> tuple[Path, dict[str, np.ndarray]]:
    """Train ``config_of(runs_dir)`` whole, and again killed after its first round and resumed; assert that every
    checkpoint array (networks, optimisers, buffer, RNG keys), the last policy and the metrics (but their wall times)
    of the two are equal, and return the whole run's folder and checkpoint arrays."""
    reference = train(config_of(tmp_path / "whole"), show_progress=False)
    interrupted = config_of(tmp_path / "cut")
    train(interrupted, show_progress=False, stop_after=1)
    resumed = train(interrupted, resume=True, show_progress=False)
    reference_arrays, _ = load_checkpoint(reference / "checkpoint.npz")
    resumed_arrays, _ = load_checkpoint(resumed / "checkpoint.npz")
    for name, value in reference_arrays.items():
        np.testing.assert_array_equal(value, resumed_arrays[name], err_msg=name)
    np.testing.assert_array_equal(
        Policy.load(reference / "policy.npz")[0].flat, Policy.load(resumed / "policy.npz")[0].flat
    )
    assert without_time(rows(reference)) == without_time(rows(resumed))
    return reference, reference_arrays


def test_an_n_step_run_resumes_bit_identical_and_stores_n_step_transitions(tmp_path):
    def config(runs_dir):
        base = tiny("td3", runs_dir)
        return replace(base, td3=dataclasses.replace(base.td3, n_step=3))

    horizon = resumes_bit_identical(config, tmp_path)[1]["buffer.horizon"]
    # 40-step episodes run full length: 38 transitions of 3 steps in each, then one of 2 and one of 1
    assert len(horizon) == 24 * 40 and np.mean(horizon == 3) == 38 / 40 and np.sum(horizon == 1) == 24


def test_a_run_with_hindsight_goals_resumes_bit_identical_and_stores_the_copies(tmp_path):
    """TD3 on pick-and-lift without demonstrations, 2 relabelled goals per transition (``td3.hindsight_goals``)."""

    def config(runs_dir):
        base = tiny_pick_and_lift(runs_dir)
        td3 = dataclasses.replace(base.td3, demo_episodes=0, demo_noise=0.0, demo_tilt_gain=None, bc_weight=0.0,
                                  hindsight_goals=2, buffer_capacity=4000)  # fmt: skip
        return replace(base, td3=td3)

    assert int(resumes_bit_identical(config, tmp_path)[1]["buffer.size"]) == 8 * 100 * (1 + 2)


def tiny_pick_and_lift(runs_dir) -> TrainConfig:
    """TD3 on pick-and-lift with 4 scripted demonstrations at the head of the buffer; two rounds of 4 episodes."""
    config = preset("quick", "td3", "pick-and-lift")
    td3 = dataclasses.replace(
        config.td3, hidden_sizes=(16, 16), warmup_steps=100, buffer_capacity=2000, batch_size=32, demo_episodes=4
    )
    return replace(
        config,
        runs_dir=str(runs_dir),
        num_envs=4,
        nthread=0,
        total_episodes=8,
        validation=ValidationConfig(interval_episodes=4, episodes=4),
        td3=td3,
    )


def test_a_run_killed_between_its_first_validation_and_its_first_checkpoint_resumes_with_its_demonstrations(
    tmp_path,
):
    reference = train(tiny_pick_and_lift(tmp_path / "whole"), show_progress=False)
    killed = train(tiny_pick_and_lift(tmp_path / "cut"), show_progress=False, stop_after=1)
    (killed / "checkpoint.npz").unlink()  # as if killed after the row at 0 episodes, before the checkpoint
    header, first_row, *_ = (killed / "metrics.csv").read_text().splitlines(keepends=True)
    (killed / "metrics.csv").write_text(header + first_row)
    resumed = train(tiny_pick_and_lift(tmp_path / "cut"), resume=True, show_progress=False)
    reference_arrays, _ = load_checkpoint(reference / "checkpoint.npz")
    resumed_arrays, _ = load_checkpoint(resumed / "checkpoint.npz")
    assert reference_arrays.keys() == resumed_arrays.keys()
    for name, value in reference_arrays.items():  # the demonstrations at the head of the buffer above all
        np.testing.assert_array_equal(value, resumed_arrays[name], err_msg=name)
    np.testing.assert_array_equal(
        Policy.load(reference / "policy.npz")[0].flat, Policy.load(resumed / "policy.npz")[0].flat
    )
    assert without_time(rows(reference)) == without_time(rows(resumed))


def test_sigkill_at_a_random_point_then_resume_matches(tmp_path):
    config = tiny("es", tmp_path / "whole", total_episodes=96)
    reference = train(config, show_progress=False)
    command = [sys.executable, "-m", "psrab.cli", "train", "es", "reach", "--bias", "reference", "--no-progress"]
    command += ["--runs-dir", str(tmp_path / "killed"), "--num-envs", "4", "--nthread", "0", "--total-episodes", "96"]
    command += ["--validation.interval-episodes", "16", "--validation.episodes", "4", "--es.hidden-sizes", "8", "8"]
    command += ["--es.population-size", "4", "--es.episodes-per-offspring", "2"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    run_dir = tmp_path / "killed" / config.name
    deadline = time.time() + 120
    while not (run_dir / "metrics.csv").exists() or len(rows(run_dir)) < 3:  # killed mid-run, after a checkpoint
        assert process.poll() is None, process.stderr.read().decode()
        assert time.time() < deadline
        time.sleep(0.05)
    time.sleep(float(np.random.default_rng(0).uniform(0, 0.5)))
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (run_dir / "policy.npz").exists(), "the run finished before the kill"
    resume = subprocess.run(
        [sys.executable, "-m", "psrab.cli", "train", "--resume", str(run_dir), "--no-progress"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert resume.returncode == 0, resume.stderr
    np.testing.assert_array_equal(
        Policy.load(reference / "policy.npz")[0].flat, Policy.load(run_dir / "policy.npz")[0].flat
    )
    assert without_time(rows(reference)) == without_time(rows(run_dir))


def test_corrupt_or_foreign_checkpoints_are_refused(tmp_path):
    es_run = train(tiny("es", tmp_path), show_progress=False, stop_after=1)
    td3_config = tiny("td3", tmp_path)
    td3_run = train(td3_config, show_progress=False, stop_after=1)
    shutil.copy(es_run / "checkpoint.npz", td3_run / "checkpoint.npz")
    with pytest.raises(CheckpointError, match="made for algorithm = 'es', but this run has algorithm = 'td3'"):
        train(td3_config, resume=True, show_progress=False)
    data = (es_run / "checkpoint.npz").read_bytes()
    (es_run / "checkpoint.npz").write_bytes(data[: len(data) // 3])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        train(tiny("es", tmp_path), resume=True, show_progress=False)


def test_a_checkpoint_with_other_observation_normalisation_is_refused(tmp_path):
    normalising = tiny("es", tmp_path / "a")
    assert normalising.es.normalize_observations  # the quick preset's
    run = train(normalising, show_progress=False, stop_after=1)
    plain = tiny("es", tmp_path / "b", es=dataclasses.replace(normalising.es, normalize_observations=False))
    other = train(plain, show_progress=False, stop_after=1)
    before = (other / "checkpoint.npz").read_bytes()
    shutil.copy(run / "checkpoint.npz", other / "checkpoint.npz")
    with pytest.raises(CheckpointError, match=r"checkpoint does normalise observations, this run's config .* does not"):
        train(plain, resume=True, show_progress=False)
    (other / "checkpoint.npz").write_bytes(before)
    shutil.copy(other / "checkpoint.npz", run / "checkpoint.npz")
    with pytest.raises(CheckpointError, match=r"checkpoint does not normalise observations, this run's config"):
        train(normalising, resume=True, show_progress=False)


def test_an_existing_run_is_never_overwritten(tmp_path):
    config = tiny("es", tmp_path)
    first = train(config, show_progress=False, stop_after=1)
    second = train(config, show_progress=False, stop_after=1)
    assert second == first.with_name(first.name + "-2") and (first / "checkpoint.npz").exists()
    named = replace(config, run_name="mine")
    train(named, show_progress=False, stop_after=1)
    with pytest.raises(FileExistsError, match="--resume"):
        train(named, show_progress=False)


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"total_episodes": 0}, "total_episodes must be >= 1"),
        ({"num_envs": 3}, "must be a multiple of num_envs"),
        ({"bias": dataclasses.replace(TrainConfig().bias, objective="obstacle")}, "needs the reach-obstacle task"),
        ({"bias": dataclasses.replace(TrainConfig().bias, reference_pose=(0, 0, 0, 0.5, 0, 1, 0))}, "joint4"),
        ({"l1_penalty": -1.0}, "l1_penalty must be >= 0"),
    ],
)
def test_impossible_configs_are_refused(tmp_path, changes, message):
    with pytest.raises(ValueError, match=message):
        replace(tiny("td3", tmp_path), **changes)


def test_td3_quick_preset_improves_reach_success(tmp_path):
    config = preset("quick", "td3", "reach")
    config = replace(
        config,
        runs_dir=str(tmp_path),
        total_episodes=640,
        validation=ValidationConfig(interval_episodes=640, episodes=40),
    )
    table = rows(train(config, show_progress=False))
    start, end = float(table[0]["val_success_rate"]), float(table[-1]["val_success_rate"])
    print(f"TD3 quick, reach: validation success {start:.2f} -> {end:.2f} after 640 episodes")
    assert end >= start + 0.15


def test_es_quick_preset_improves_reach_success(tmp_path):
    config = preset("quick", "es", "reach")
    config = replace(
        config,
        runs_dir=str(tmp_path),
        total_episodes=config.es.population_size * config.es.episodes_per_offspring * 40,
        validation=ValidationConfig(interval_episodes=10**6, episodes=40),
    )
    table = rows(train(config, show_progress=False))
    start, end = float(table[0]["val_success_rate"]), float(table[-1]["val_success_rate"])
    reward_start, reward_end = float(table[0]["val_reward_per_step"]), float(table[-1]["val_reward_per_step"])
    print(f"ES quick, reach: validation success {start:.2f} -> {end:.2f}, ", end="")
    print(f"reward/step {reward_start:.3f} -> {reward_end:.3f}")
    assert end > start  # success is still rare this early (1-4 of 40); the reward shows the learning
    assert reward_end > 1.5 * reward_start


def test_a_shaped_run_is_validated_on_the_task_reward(tmp_path):
    """The L1 penalty shapes what the learner is trained on; validation returns are the task reward alone."""
    from psrab.run.env_from_config import make_env
    from psrab.run.validation import validate

    config = tiny("td3", tmp_path, l1_penalty=1.0, total_episodes=8)
    run_dir = train(config, show_progress=False)
    policy, _ = Policy.load(run_dir / "policy.npz")
    last = rows(run_dir)[-1]
    task_reward = validate(make_env(replace(config, l1_penalty=0.0), 4), policy, 4, config.bias.objective)
    shaped = validate(make_env(config, 4), policy, 4, config.bias.objective)
    assert float(last["val_episode_return"]) == pytest.approx(task_reward["episode_return"])
    # the shaped return is lower by the summed penalty (L1 > 0 at every step)
    assert shaped["episode_return"] < task_reward["episode_return"] - 1.0


def test_a_finished_run_extended_matches_a_longer_run_until_the_first_cut(tmp_path):
    """``train(resume=True, extend_to=N)`` continues a finished run; its earlier rows stay as they were."""
    short = train(tiny("es", tmp_path / "a", total_episodes=32), show_progress=False)
    extended = train(tiny("es", tmp_path / "a", total_episodes=32), resume=True, show_progress=False, extend_to=64)
    assert extended == short
    table = rows(extended)
    assert [float(row["episodes"]) for row in table] == [0, 16, 32, 48, 64]
    assert '"total_episodes": 64' in (extended / "config.json").read_text()
    with pytest.raises(ValueError, match="a run can be extended, not shortened: 16 < 64 episodes"):
        train(tiny("es", tmp_path / "a"), resume=True, show_progress=False, extend_to=16)


def test_an_extended_run_is_not_finished_until_its_new_final_episodes_are_written(tmp_path):
    """A finished run's final episodes are its last policy's: extending it drops them when it starts training
    again, so a run killed while extending is interrupted (psrab experiment resumes it and measures them anew),
    never finished with the shorter run's episodes. A refused extension keeps them."""
    from psrab.run.experiment import FINAL_EPISODES_FILE, finish_run, run_status
    from psrab.run.final_measures import FINAL_MEASURES_FILE

    config = tiny("es", tmp_path, total_episodes=32)
    run = train(config, show_progress=False)
    finish_run(config, 2)
    assert run_status(config) == "finished"
    with pytest.raises(ValueError, match="a run can be extended, not shortened"):
        train(config, resume=True, show_progress=False, extend_to=16)
    assert run_status(config) == "finished"
    train(config, resume=True, show_progress=False, extend_to=64, stop_after=1)
    assert run_status(config) == "interrupted"
    assert not (run / FINAL_EPISODES_FILE).exists() and not (run / FINAL_MEASURES_FILE).exists()


def test_acting_while_updating_uses_the_actor_of_one_update_earlier_and_resumes_bit_identical(tmp_path):
    from psrab.learn.networks import flatten_mlp
    from psrab.run.agents.td3 import TD3Learner
    from psrab.run.env_from_config import make_env

    config = tiny("td3", tmp_path / "whole")
    td3 = dataclasses.replace(config.td3, act_while_updating=True, warmup_steps=40, batch_size=16)
    config = replace(config, td3=td3)
    learner = TD3Learner(config, make_env(config, config.num_envs))
    acted, settled = [], []
    step = learner.collector.step
    learner.collector.step = lambda actor, epsilon: acted.append(np.asarray(flatten_mlp(actor))) or step(actor, epsilon)
    for _ in range(20):  # 10 rounds of the random warm-up (40 transitions in 4 workers), then 10 with updates
        learner.advance()
        settled.append(np.asarray(flatten_mlp(learner._settle().actor)))
    for k in range(12, 20):  # from the second update on, each step acts with the actor of the update before last
        np.testing.assert_array_equal(acted[k], settled[k - 2])
    assert not np.array_equal(settled[18], settled[19])

    reference = train(config, show_progress=False)
    interrupted = replace(config, runs_dir=str(tmp_path / "cut"))
    train(interrupted, show_progress=False, stop_after=1)
    resumed = train(interrupted, resume=True, show_progress=False)
    reference_arrays, _ = load_checkpoint(reference / "checkpoint.npz")
    resumed_arrays, _ = load_checkpoint(resumed / "checkpoint.npz")
    assert any(name.startswith("acting_actor.") for name in reference_arrays)
    for name, value in reference_arrays.items():
        np.testing.assert_array_equal(value, resumed_arrays[name], err_msg=name)
    assert without_time(rows(reference)) == without_time(rows(resumed))


@pytest.mark.parametrize(("ratio", "per_advance"), [(0.25, [1, 1, 1]), (0.3, [2, 1, 1]), (1.5, [6, 6, 6])])
def test_updates_per_transition_sets_the_updates_of_each_step(tmp_path, ratio, per_advance):
    from psrab.run.agents.td3 import TD3Learner
    from psrab.run.env_from_config import make_env

    config = tiny("td3", tmp_path)
    config = replace(
        config, td3=dataclasses.replace(config.td3, warmup_steps=40, batch_size=16, updates_per_transition=ratio)
    )
    learner = TD3Learner(config, make_env(config, config.num_envs))
    for _ in range(9):  # 36 transitions of the random warm-up: no updates
        learner.advance()
    assert int(learner.state.step) == 0
    counts = []
    for _ in per_advance:  # 4 workers at 40, 44, 48 steps: floor(r * steps) - floor(r * (steps - 4)) updates
        before = int(learner.state.step)
        learner.advance()
        counts.append(int(learner.state.step) - before)
    assert counts == per_advance


@pytest.mark.parametrize("ratio", [0.0, -1.0, float("nan"), float("inf")])
def test_an_impossible_replay_ratio_is_refused(ratio):
    from psrab.learn.td3 import TD3Config

    with pytest.raises(ValueError, match=f"updates_per_transition must be finite and > 0, got {ratio}"):
        TD3Config(updates_per_transition=ratio)


def test_the_best_validated_policy_is_kept_beside_the_last_and_survives_a_resume(tmp_path):
    from psrab.run.evaluate import evaluate_run

    reference = train(tiny("td3", tmp_path / "whole"), show_progress=False)
    table = rows(reference)
    ranks = [(float(row["val_success_rate"]), float(row["val_episode_return"]), -k) for k, row in enumerate(table)]
    best_row = table[ranks.index(max(ranks))]  # highest success, then highest return, then the earliest
    best, header = Policy.load(reference / "policy_best.npz")
    assert header["policy"] == "best" and header["ranked_from_episodes"] == 0
    assert header["validation"] == {
        "episodes": int(float(best_row["episodes"])),
        "env_steps": int(float(best_row["env_steps"])),
        "wall_time_s": float(best_row["wall_time_s"]),
        "val_success_rate": float(best_row["val_success_rate"]),
        "val_episode_return": float(best_row["val_episode_return"]),
    }
    assert Policy.load(reference / "policy.npz")[1]["validation"]["episodes"] == int(float(table[-1]["episodes"]))
    # the parameters kept are the ones validated then: greedy episodes on the validation seeds repeat that row
    again = evaluate_run(reference, episodes=4, policy="best")
    assert again["episode_return"] == float(best_row["val_episode_return"])
    assert (reference / "evaluation_best.json").exists() and not (reference / "evaluation.json").exists()

    cut = tiny("td3", tmp_path / "cut")
    train(cut, show_progress=False, stop_after=2)  # the checkpoint at 16 episodes
    assert header["validation"]["episodes"] <= 16 < int(float(table[-1]["episodes"]))  # the best precedes the cut
    resumed = train(cut, resume=True, show_progress=False)
    resumed_best, resumed_header = Policy.load(resumed / "policy_best.npz")
    np.testing.assert_array_equal(best.flat, resumed_best.flat)
    assert {k: v for k, v in resumed_header["validation"].items() if k != "wall_time_s"} == {
        k: v for k, v in header["validation"].items() if k != "wall_time_s"
    }


def test_a_checkpoint_from_before_best_policies_resumes_ranking_from_the_next_validation(tmp_path):
    from psrab.run.checkpoint import save_checkpoint

    config = tiny("es", tmp_path)
    run_dir = train(config, show_progress=False, stop_after=1)
    arrays, header = load_checkpoint(run_dir / "checkpoint.npz")
    old_header = {k: v for k, v in header.items() if k not in ("best_validation", "ranked_from_episodes")}
    save_checkpoint(run_dir / "checkpoint.npz", arrays, old_header)
    (run_dir / "policy_best.npz").unlink()
    train(config, resume=True, show_progress=False)
    _, best_header = Policy.load(run_dir / "policy_best.npz")
    assert best_header["ranked_from_episodes"] == 32  # the first validation after the checkpoint at 16 episodes
    assert best_header["validation"]["episodes"] >= 32


@pytest.mark.parametrize(
    ("candidate", "best", "above"),
    [
        ((0.5, 10.0), None, True),
        ((0.5, 10.0), (0.4, 20.0), True),  # success first
        ((0.4, 20.0), (0.5, 10.0), False),
        ((0.5, 12.0), (0.5, 10.0), True),  # at equal success, the return
        ((0.5, 10.0), (0.5, 10.0), False),  # at equal both, the earlier stays
        ((np.nan, -40.0), (np.nan, -50.0), True),  # no success (a Gymnasium task): the return alone
        ((np.nan, -50.0), (np.nan, -40.0), False),
        ((np.nan, 10.0), (0.0, -50.0), False),  # NaN ranks below every number
    ],
)
def test_validations_rank_by_success_then_return_and_a_tie_keeps_the_earlier(candidate, best, above):
    from psrab.run.best_policy import ranks_above

    def record(values):
        return None if values is None else {"val_success_rate": values[0], "val_episode_return": values[1]}

    assert ranks_above(record(candidate), record(best)) is above


def test_every_call_that_trains_a_run_records_the_package_versions_and_the_cpu(tmp_path):
    import importlib.metadata
    import json

    import jax

    config = tiny("es", tmp_path)
    run_dir = train(config, show_progress=False, stop_after=1)
    before = (run_dir / "config.json").read_text()
    train(config, resume=True, show_progress=False)
    assert (run_dir / "config.json").read_text() == before  # the environment is recorded beside it, not in it
    sessions = json.loads((run_dir / "environment.json").read_text())["sessions"]
    assert [session["episodes_at_start"] for session in sessions] == [0, 16]
    for session in sessions:
        assert session["packages"] == {
            name: importlib.metadata.version(name)
            for name in ("mujoco", "jax", "jaxlib", "numpy", "gymnasium", "optax", "psrab")
        }
        assert session["cpu_model"] and session["python"].count(".") == 2
        assert session["jax_backend"] == jax.default_backend()


def test_the_constraints_file_pins_every_dependency_and_every_recorded_package():
    import tomllib
    from pathlib import Path

    from psrab.run.machine_record import PACKAGES

    root = Path(__file__).parents[1]
    lines = [line for line in (root / "constraints.txt").read_text().splitlines() if line and not line.startswith("#")]
    pins = dict(line.split("==") for line in lines)
    project = tomllib.loads((root / "pyproject.toml").read_text())["project"]
    required = [dependency.split(">")[0].split("=")[0].split("<")[0] for dependency in project["dependencies"]]
    optional = [d.split(">")[0] for group in ("dev", "ray") for d in project["optional-dependencies"][group]]
    assert set(required) | set(optional) <= set(pins)
    assert set(PACKAGES) - {"psrab"} <= set(pins)
    assert all(version.count(".") >= 1 for version in pins.values())
