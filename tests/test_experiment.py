"""Experiment specs and reports: end to end on a tiny spec, resumption, malformed specs refused."""

from __future__ import annotations

import csv
import dataclasses
import importlib.util
import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from psrab.report.report import write_report
from psrab.run.experiment import load_spec, run_experiment, run_status

TINY_SPEC = """
name = "tiny"
description = "two short ES runs"
final_episodes = 6
[grid]
algorithm = ["es"]
task = ["reach"]
bias = ["none", "reference"]
seed = [0]
[budgets.quick]
total_episodes = 32
num_envs = 4
nthread = 0
validation = { interval_episodes = 16, episodes = 4 }
es = { population_size = 4, episodes_per_offspring = 2, hidden_sizes = [8, 8] }
"""


@pytest.fixture()
def spec_file(tmp_path):
    path = tmp_path / "tiny.toml"
    path.write_text(TINY_SPEC)
    return path


def test_tiny_spec_runs_end_to_end_and_the_report_matches_the_runs(tmp_path, spec_file):
    spec = load_spec(spec_file)
    run_dirs = run_experiment(spec, "quick", tmp_path / "experiments", show_progress=False)
    assert [d.name for d in run_dirs] == ["es-reach-none-pen0-seed0", "es-reach-reference-pen0-seed0"]
    report = write_report([tmp_path / "experiments" / "tiny"], tmp_path / "report", filmstrip_episodes=False)
    text = report.read_text()
    summary = json.loads((tmp_path / "report" / "report.json").read_text())["sections"]["es/reach"]["conditions"]
    for run_dir in run_dirs:
        with (run_dir / "metrics.csv").open() as file:
            last = list(csv.DictReader(file))[-1]
        label = "bias=none" if "-none-" in run_dir.name else "bias=reference"
        assert summary[label]["last_validation_success"] == pytest.approx(float(last["val_success_rate"]))
        assert summary[label]["last_validation_l1"] == pytest.approx(float(last["val_l1"]))
        assert f"{float(last['val_l1']):.3f} |" in text
        with np.load(run_dir / "final_episodes.npz") as final:
            assert final["returns"].shape == (6,)
            assert summary[label]["L1"]["mean"] == pytest.approx(final["final_l1"].mean())
    assert summary["bias=reference"]["vs_none"]["L1"]["ratio"] < 1  # the bias lowers L1 even untrained
    assert "final success: bias=none n/a (1 seed), bias=reference n/a (1 seed)." in text
    assert (tmp_path / "report" / "curves-es-reach.png").stat().st_size > 10_000


def test_an_interrupted_experiment_resumes_without_redoing_finished_runs(tmp_path, spec_file):
    spec = load_spec(spec_file)
    first, second = spec.runs("quick", tmp_path)
    from psrab.run.experiment import finish_run
    from psrab.run.train import train

    train(first, show_progress=False)
    finish_run(first, spec.final_episodes)
    train(second, show_progress=False, stop_after=1)  # interrupted after its first validation
    assert [run_status(c) for c in (first, second)] == ["finished", "interrupted"]
    finished_metrics = (tmp_path / "tiny" / first.name / "metrics.csv").stat().st_mtime_ns
    run_experiment(spec, "quick", tmp_path, show_progress=False)
    assert (tmp_path / "tiny" / first.name / "metrics.csv").stat().st_mtime_ns == finished_metrics
    assert run_status(second) == "finished"
    with (tmp_path / "tiny" / second.name / "metrics.csv").open() as file:
        episodes = [float(row["episodes"]) for row in csv.DictReader(file)]
    assert episodes == [0, 16, 32]  # resumed, each validation once


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ('colour = "red"\n', "unknown key 'colour'"),
        ("[grid.extra]\n", "unknown key 'grid.extra'"),
        ("[budgets.fast]\n", "unknown key 'budgets.fast'"),
        ("[budgets.paper]\nlearning_rate = 3\n", "unknown key 'budgets.paper.learning_rate'"),
        ("[budgets.paper.td3]\nsigma = 3\n", "unknown key 'budgets.paper.td3.sigma'"),
    ],
)
def test_malformed_specs_are_refused_naming_the_key(tmp_path, change, message):
    path = tmp_path / "bad.toml"
    head, _, tail = TINY_SPEC.partition("[grid]")
    path.write_text(
        textwrap.dedent(head + change + "[grid]" + tail) if not change.startswith("[") else TINY_SPEC + change
    )
    with pytest.raises(ValueError, match=message.replace("[", r"\[").replace(".", r"\.")):
        load_spec(path)


def test_every_shipped_spec_parses_for_both_budgets():
    from pathlib import Path

    specs = sorted((Path(__file__).parents[1] / "configs").glob("*.toml"))
    assert len(specs) >= 6
    for path in specs:
        if "robosuite:" in path.read_text() and importlib.util.find_spec("robosuite") is None:
            with pytest.raises(ValueError, match="needs robosuite: pip install 'psrab\\[robosuite\\]'"):
                load_spec(path)  # parsed in the robosuite venv (tests/integrations/test_robosuite_task.py)
            continue
        spec = load_spec(path)
        for budget in ("quick", "paper"):
            assert spec.runs(budget, "experiments")


def test_shards_split_an_experiment_between_processes(tmp_path, spec_file):
    from psrab.run.experiment import parse_shard

    spec = load_spec(spec_file)
    first = run_experiment(spec, "quick", tmp_path, show_progress=False, shard=parse_shard("0/2"))
    second = run_experiment(spec, "quick", tmp_path, show_progress=False, shard=(1, 2))
    assert [d.name for d in first] == ["es-reach-none-pen0-seed0"]
    assert [d.name for d in second] == ["es-reach-reference-pen0-seed0"]
    assert all(run_status(config) == "finished" for config in spec.runs("quick", tmp_path))
    for text in ("2/2", "1", "a/b", "-1/2"):
        with pytest.raises(ValueError, match=f"shard must be K/N with integers 0 <= K < N, got '{text}'"):
            parse_shard(text)


def runs_of_conditions(tmp_path, conditions: list[str], algorithm: str = "es", task: str = "reach") -> list:
    """The runs of the tiny spec for ``algorithm`` on ``task``, seed 0, with ``[[conditions]]`` tables (TOML bodies)."""
    head, _, _ = TINY_SPEC.partition("bias = ")
    head = head.replace('"es"', f'"{algorithm}"').replace('"reach"', f'"{task}"')
    body = "".join(f"[[conditions]]\n{condition}\n" for condition in conditions)
    path = tmp_path / "conditions.toml"
    path.write_text(f"{head}seed = [0]\n{body}[budgets.quick]\n")
    return load_spec(path).runs("quick", tmp_path)


def test_conditions_set_the_bias_step_size_log_loss_and_cap_and_name_their_runs(tmp_path):
    obstacle = 'bias = "obstacle"'
    conditions = [
        obstacle,
        f"{obstacle}\nstep_size = 0.1",
        f"{obstacle}\nlog_loss = true",
        f"{obstacle}\nmax_speed = 0.5",
    ]
    runs = runs_of_conditions(tmp_path, conditions, task="reach-obstacle")
    assert [(c.name, c.bias.step_size, c.bias.log_loss, c.bias.max_speed) for c in runs] == [
        ("es-reach-obstacle-obstacle-pen0-seed0", 1.0, False, None),
        ("es-reach-obstacle-obstacle-pen0-seed0-alpha0.1", 0.1, False, None),
        ("es-reach-obstacle-obstacle-pen0-seed0-log", 1.0, True, None),
        ("es-reach-obstacle-obstacle-pen0-seed0-cap0.5", 1.0, False, 0.5),
    ]


def test_conditions_set_the_task_space_and_the_critics_row_and_name_their_runs(tmp_path):
    reference = 'bias = "reference"'
    conditions = ['bias = "none"', reference, f'{reference}\ntask_space = "pose"']
    conditions.append(f'{reference}\ntask_space = "position-yaw"\ncritic = true')
    runs = runs_of_conditions(tmp_path, conditions, algorithm="td3")
    assert [(c.name, c.bias.task_space, c.bias.critic) for c in runs] == [
        ("td3-reach-none-pen0-seed0", "position", False),
        ("td3-reach-reference-pen0-seed0", "position", False),
        ("td3-reach-reference-pen0-seed0-pose", "pose", False),
        ("td3-reach-reference-pen0-seed0-position-yaw-critic", "position-yaw", True),
    ]


def test_a_ratio_over_a_zero_baseline_is_printed_as_not_available():
    from psrab.report.render import comparison_cells

    assert comparison_cells({"ratio": float("nan"), "t": 1.0, "df": 2.0, "p_value": 0.42}) == "n/a | 1.00 (2.0) | 0.42"
    assert (
        comparison_cells({"ratio": 0.5, "t": float("nan"), "df": 2.0, "p_value": float("nan")}) == "0.500 | n/a | n/a"
    )


def test_a_grid_over_robots_runs_each_robot_and_keeps_the_pandas_run_names(tmp_path):
    path = tmp_path / "robots.toml"
    path.write_text(TINY_SPEC.replace('task = ["reach"]', 'task = ["reach"]\nrobot = ["panda", "iiwa14"]'))
    runs = load_spec(path).runs("quick", tmp_path)
    assert [(c.name, c.robot, c.bias.objective) for c in runs] == [
        ("es-reach-none-pen0-seed0", "panda", "none"),  # the Panda's names are those of a spec without robots
        ("es-reach-iiwa14-none-pen0-seed0", "iiwa14", "none"),
        ("es-reach-reference-pen0-seed0", "panda", "reference"),
        ("es-reach-iiwa14-reference-pen0-seed0", "iiwa14", "reference"),
    ]
    without_robots = load_spec(_written(tmp_path, TINY_SPEC)).runs("quick", tmp_path)
    assert [c.name for c in without_robots] == [c.name for c in runs if c.robot == "panda"]


def test_a_robot_that_cannot_do_a_task_of_the_grid_is_refused(tmp_path):
    path = _written(tmp_path, TINY_SPEC.replace('task = ["reach"]', 'task = ["pick-and-lift"]\nrobot = ["iiwa14"]'))
    with pytest.raises(ValueError, match="robot 'iiwa14' cannot do task 'pick-and-lift'"):
        load_spec(path)


FROM_SCRATCH_SPEC = """
name = "scratch"
[grid]
algorithm = ["td3"]
task = ["pick-and-lift"]
bias = ["reference"]
[budgets.quick.td3]
demo_episodes = 0
demo_noise = 0.0
demo_tilt_gain = "none"
bc_weight = 0.0
[budgets.paper]
bias = { max_speed = "none" }
"""


def test_a_spec_unsets_a_field_that_may_be_none_with_the_string_none(tmp_path):
    from psrab.run.config import preset

    spec = load_spec(_written(tmp_path, FROM_SCRATCH_SPEC))
    (run,) = spec.runs("quick", tmp_path)
    assert preset("quick", "td3", "pick-and-lift").td3.demo_tilt_gain == 3.0  # what the spec unsets
    assert (run.td3.demo_episodes, run.td3.demo_noise, run.td3.demo_tilt_gain, run.td3.bc_weight) == (0, 0.0, None, 0.0)
    assert spec.runs("paper", tmp_path)[0].bias.max_speed is None


def test_the_string_none_for_a_field_that_cannot_be_none_is_refused_naming_it(tmp_path):
    path = _written(tmp_path, FROM_SCRATCH_SPEC.replace("demo_noise = 0.0", 'demo_noise = "none"'))
    message = r"'budgets\.quick\.td3\.demo_noise' = 'none': .* only a field that may be None.* is float"
    with pytest.raises(ValueError, match=message):
        load_spec(path)


def test_a_from_scratch_run_is_not_labelled_with_a_demonstrator():
    from pathlib import Path

    from psrab.report.conditions import Run, label_conditions

    configs = Path(__file__).parents[1] / "configs"
    scratch = load_spec(configs / "pick_and_lift_from_scratch.toml").runs("quick", "experiments")
    demonstrated = load_spec(configs / "pick_and_lift_64_64.toml").runs("quick", "experiments")
    assert {(c.td3.demo_episodes, c.td3.demo_tilt_gain, c.td3.bc_weight) for c in scratch} == {(0, None, 0.0)}
    runs = [Run(Path(c.runs_dir) / c.name, c, {}, {}) for c in (scratch[0], demonstrated[0])]
    labels = {run.config.td3.demo_episodes: run.condition for run in label_conditions(runs)}
    assert "demos steer the tilt" in labels[1000]
    assert "demos steer the tilt" not in labels[0]


def test_runs_on_a_namespaced_gymnasium_id_are_folders_of_the_experiment(tmp_path, monkeypatch):
    """``module:namespace/Id`` used to keep its ':' and '/' in the run names: the runs landed in nested folders,
    where ``psrab report`` found none."""
    import sys

    import gymnasium as gym

    module = tmp_path / "psrab_test_envs.py"
    module.write_text(
        'import gymnasium\ngymnasium.register("psrab-test/Pusher-v0", '
        'entry_point="gymnasium.envs.mujoco.pusher_v5:PusherEnv", max_episode_steps=100)\n'
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = TINY_SPEC.replace('task = ["reach"]', 'task = ["psrab_test_envs:psrab-test/Pusher-v0"]')
    try:
        (run,) = load_spec(_written(tmp_path, spec.replace('"none", "reference"', '"none"'))).runs("quick", tmp_path)
        plain = dataclasses.replace(run, run_name="")  # the name a run gets outside a spec: the same task part
    finally:
        gym.registry.pop("psrab-test/Pusher-v0", None)
        sys.modules.pop("psrab_test_envs", None)
    assert run.name == "es-psrab_test_envs-psrab-test-Pusher-v0-none-pen0-seed0"
    assert (Path(run.runs_dir) / run.name).parent == tmp_path / "tiny"
    assert plain.name == "es-psrab_test_envs-psrab-test-Pusher-v0-none-seed0"


def test_a_budget_sets_the_bias_penalty_and_seed_where_the_grid_does_not(tmp_path):
    """A budget's l1_penalty, bias.objective and seed used to be overwritten by the grid point's defaults (no
    penalty, no bias, seed 0) without a word."""
    head, _, _ = TINY_SPEC.partition("bias = ")
    spec = f'{head}[budgets.quick]\nl1_penalty = 0.5\nseed = 3\nbias = {{ objective = "reference", step_size = 0.5 }}\n'
    (run,) = load_spec(_written(tmp_path, spec)).runs("quick", tmp_path)
    assert (run.l1_penalty, run.seed, run.bias.objective, run.bias.step_size) == (0.5, 3, "reference", 0.5)
    assert run.name == "es-reach-reference-pen0.5-seed3"


@pytest.mark.parametrize(
    ("budget", "where"),
    [
        ('bias = { objective = "reference" }', "'budgets.quick.bias.objective' = 'reference' and 'grid.bias' = 'none'"),
        ("seed = 1", "'budgets.quick.seed' = 1 and 'grid.seed' = 0"),
        ("l1_penalty = 0.5", r"'budgets.quick.l1_penalty' = 0.5 and 'conditions\[1\].l1_penalty' = 0.1"),
        (
            "bias = { max_speed = 0.5 }",
            r"'budgets.quick.bias.max_speed' = 0.5 and 'conditions\[1\].max_speed' = 'none'",
        ),
    ],
)
def test_a_field_that_a_budget_and_the_grid_set_differently_is_refused_naming_both(tmp_path, budget, where):
    head, _, _ = TINY_SPEC.partition("seed = ")
    conditions = '[[conditions]]\n\n[[conditions]]\nl1_penalty = 0.1\nmax_speed = "none"\n'
    spec = f"{head}seed = [0]\n{conditions}[budgets.quick]\n{budget}\n"
    with pytest.raises(ValueError, match=where):
        load_spec(_written(tmp_path, spec))


@pytest.mark.parametrize("key", ["algorithm", "task", "preset", "run_name", "runs_dir"])
def test_a_budget_that_sets_what_the_experiment_sets_is_refused_naming_the_key(tmp_path, key):
    path = _written(tmp_path, TINY_SPEC + f'{key} = "es"\n')
    with pytest.raises(ValueError, match=rf"'budgets\.quick\.{key}' is set by the experiment"):
        load_spec(path)


def test_a_condition_unsets_the_cap_with_the_string_none(tmp_path):
    """max_speed = "none" used to fail with "could not convert string to float"."""
    obstacle = 'bias = "obstacle"'
    runs = runs_of_conditions(
        tmp_path, [f"{obstacle}\nmax_speed = 0.5", f'{obstacle}\nmax_speed = "none"'], task="reach-obstacle"
    )
    assert [(c.name, c.bias.max_speed) for c in runs] == [
        ("es-reach-obstacle-obstacle-pen0-seed0-cap0.5", 0.5),
        ("es-reach-obstacle-obstacle-pen0-seed0-nocap", None),
    ]
    with pytest.raises(ValueError, match=r"'conditions\[0\]\.step_size' = 'none': 'none' unsets only a field"):
        runs_of_conditions(tmp_path, [f'{obstacle}\nstep_size = "none"'], task="reach-obstacle")
    with pytest.raises(ValueError, match=r"'conditions\[0\]\.max_speed' must be a number, got 'fast'"):
        runs_of_conditions(tmp_path, [f'{obstacle}\nmax_speed = "fast"'], task="reach-obstacle")


def _written(tmp_path, text: str, name: str = "spec.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("count", ["0", "-3"])
def test_a_spec_without_final_episodes_is_refused_naming_the_key(tmp_path, count):
    path = tmp_path / "no-final.toml"
    path.write_text(TINY_SPEC.replace("final_episodes = 6", f"final_episodes = {count}"))
    with pytest.raises(ValueError, match=f"'final_episodes' must be >= 1, got {count}"):
        load_spec(path)
