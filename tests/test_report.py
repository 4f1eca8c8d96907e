"""``psrab report`` on run folders written with real configs: conditions, labels, old columns, raw folders."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from psrab.bias import ReferencePose
from psrab.report.conditions import load_runs
from psrab.report.nullspace_minimum import nullspace_minimum
from psrab.report.report import render_report, write_report
from psrab.report.summary import summarise
from psrab.run.config import BiasConfig, TrainConfig, preset, replace, to_dict
from psrab.run.experiment import FINAL_EPISODES_FILE
from psrab.run.final_measures import FINAL_MEASURES_FILE
from psrab.run.seeds import VALIDATION_SEED

OLD_COLUMNS = [
    "episodes",
    "env_steps",
    "wall_time_s",
    "val_success_rate",
    "val_final_success_rate",
    "val_grasp_rate",
    "val_episode_return",
    "val_reward_per_step",
    "val_l1",
    "val_secondary_loss",
    "val_table_contact_rate",
    "val_arm_table_contact_rate",
    "val_obstacle_contact_rate",
    "train_success_rate",
    "train_grasp_rate",
    "train_episode_return",
    "train_l1",
]
"""The metrics.csv header of the published runs (before val_secondary_loss was split by quantity)."""


def conditions(folders: list[Path], section: str) -> dict[str, dict]:
    """The summary's conditions of one (algorithm, task) section of the runs under ``folders``."""
    return summarise(load_runs(folders), folders)["sections"][section]["conditions"]


def finished_run(
    folder: Path,
    config: TrainConfig,
    success: float,
    secondary_loss: float = 0.5,
    measures: dict[str, np.ndarray] | None = None,
) -> Path:
    """A finished-looking run folder: ``config.json``, two metrics.csv rows in the old columns, final episodes (10)
    and, if given, ``final_measures.npz`` with ``measures`` (the seeds are added)."""
    run = folder / config.name
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps(to_dict(config)))
    with (run / "metrics.csv").open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=OLD_COLUMNS)
        writer.writeheader()
        for episodes in (0, 100):
            row = dict.fromkeys(OLD_COLUMNS, 0.25)
            row.update(episodes=episodes, val_success_rate=success, val_secondary_loss=secondary_loss)
            writer.writerow(row)
    episodes = np.arange(10)
    np.savez(
        run / FINAL_EPISODES_FILE,
        returns=np.full(10, 50.0),
        lengths=np.full(10, 40),
        final_is_success=(episodes < 10 * success).astype(float),
        final_l1=np.full(10, 1.0 + success),
        final_secondary_loss=np.full(10, secondary_loss),
        any_is_success=(episodes < 10 * success).astype(float),
        any_table_contact=np.zeros(10),
        any_arm_table_contact=np.zeros(10),
    )
    if measures is not None:
        np.savez(run / FINAL_MEASURES_FILE, seeds=VALIDATION_SEED + episodes, **measures)
    return run


def test_runs_that_differ_in_a_learner_setting_are_two_conditions_named_by_it(tmp_path):
    """Two experiments that differ only in the networks (same bias, same seeds) used to be pooled into one
    condition with each seed twice."""
    base = replace(preset("quick", "td3", "pick-and-lift"), bias=BiasConfig("reference"))
    upright = BiasConfig("reference", reference_pose=tuple(base.robot_description.upright_pose))
    for folder, hidden in (("small", (64, 64)), ("large", (256, 256))):
        for seed in (0, 1):  # the upright q_ref given or left to the default: the same condition
            td3 = dataclasses.replace(base.td3, hidden_sizes=hidden)
            base = replace(base, bias=upright if seed else BiasConfig("reference"))
            config = replace(base, seed=seed, td3=td3, runs_dir=str(tmp_path / folder), nthread=1 + seed)
            finished_run(tmp_path / folder, config, success=0.3 + 0.2 * seed + (0.4 if hidden[0] == 64 else 0))
    entry = conditions([tmp_path / "small", tmp_path / "large"], "td3/pick-and-lift")
    assert sorted(entry) == ["bias=reference, td3.hidden_sizes (256, 256)", "bias=reference, td3.hidden_sizes (64, 64)"]
    assert [row["seeds"] for row in entry.values()] == [[0, 1], [0, 1]]  # nthread does not split a condition
    assert entry["bias=reference, td3.hidden_sizes (64, 64)"]["success"]["mean"] == pytest.approx(0.8)


def test_labels_name_the_bias_settings_in_which_conditions_differ(tmp_path):
    base = preset("quick", "td3", "reach")
    biases = {
        "bias=none": BiasConfig("none"),
        "bias=reference, alpha 1": BiasConfig("reference"),
        "bias=reference, alpha 0.5": BiasConfig("reference", step_size=0.5),
        "bias=reference, alpha 1, log L": BiasConfig("reference", log_loss=True),
        "bias=reference, alpha 1, cap 0.3 rad/s": BiasConfig("reference", max_speed=0.3),
        "bias=none, L1 penalty 0.1": None,
    }
    for index, bias in enumerate(biases.values()):
        config = replace(base, bias=bias or BiasConfig("none"), l1_penalty=0.0 if bias else 0.1)
        finished_run(tmp_path / "runs", replace(config, run_name=f"run{index}"), success=0.5)
    entry = conditions([tmp_path / "runs"], "td3/reach")
    assert sorted(entry) == sorted(biases)
    assert {label: row.get("baseline") for label, row in entry.items()} == {
        label: None if label == "bias=none" else "bias=none" for label in biases
    }


def test_runs_are_compared_with_the_no_bias_runs_of_their_own_demonstrator(tmp_path):
    base = preset("quick", "td3", "pick-and-lift")
    for gain, objective, successes in (
        (None, "none", (0.8, 0.9)),
        (None, "reference", (0.4, 0.5)),
        (3.0, "none", (0.6, 0.7)),
        (3.0, "reference", (0.9, 1.0)),
    ):
        td3 = dataclasses.replace(base.td3, demo_tilt_gain=gain)
        for seed, success in enumerate(successes):
            config = replace(
                base, seed=seed, bias=BiasConfig(objective), td3=td3, run_name=f"{gain}-{objective}-{seed}"
            )
            finished_run(tmp_path / "runs", config, success)
    entry = conditions([tmp_path / "runs"], "td3/pick-and-lift")
    free = ", demos steer the tilt at 3/s"
    assert sorted(entry) == sorted(["bias=none", "bias=reference", f"bias=none{free}", f"bias=reference{free}"])
    assert entry["bias=reference"]["vs_none"]["success"]["ratio"] == pytest.approx(0.45 / 0.85)
    assert entry[f"bias=reference{free}"]["baseline"] == f"bias=none{free}"
    assert entry[f"bias=reference{free}"]["vs_none"]["success"]["ratio"] == pytest.approx(0.95 / 0.65)
    assert "vs_none" not in entry[f"bias=none{free}"]


def test_the_same_condition_and_seed_twice_is_refused_naming_both_folders(tmp_path):
    config = preset("quick", "td3", "reach")
    first = finished_run(tmp_path / "a", config, 0.5)
    second = finished_run(tmp_path / "b", config, 0.6)
    with pytest.raises(ValueError, match=f"{first} and {second} are the same condition and seed"):
        load_runs([tmp_path / "a", tmp_path / "b"])


def test_old_metrics_columns_are_read_under_todays_names(tmp_path):
    """``val_secondary_loss`` held L1 without a bias and L2 with the obstacle bias: it becomes ``val_l2`` for the
    obstacle's runs and is dropped for others (their L1 is ``val_l1``)."""
    base = preset("quick", "td3", "reach-obstacle")
    for objective, loss in (("none", 1.5), ("obstacle", 7.0)):
        finished_run(tmp_path / "runs", replace(base, bias=BiasConfig(objective)), success=0.5, secondary_loss=loss)
    runs = {run.config.bias.objective: run for run in load_runs([tmp_path / "runs"])}
    assert "val_secondary_loss" not in runs["none"].curves and "val_l2" not in runs["none"].curves
    np.testing.assert_array_equal(runs["obstacle"].curves["val_l2"], [7.0, 7.0])


def test_the_report_names_its_raw_folders_and_keeps_rate_intervals_in_zero_one(tmp_path, make_run):
    """Each report names the folders it read (two published ones named the experiment, not the raw folder)."""
    raw = tmp_path / "raw" / "fig2-reach-cloning"
    for objective in ("none", "reference"):
        for seed, success in ((0, 1.0), (1, 0.9), (2, 0.2)):
            run = make_run(f"{objective}{seed}", objective, seed=seed)
            config = replace(
                json_config(run), bias=BiasConfig(objective), seed=seed, run_name=f"td3-{objective}-seed{seed}"
            )
            target = finished_run(raw, config, success)
            (run / "policy.npz").rename(target / "policy.npz")
    path = write_report([raw], tmp_path / "report", filmstrip_episodes=False)
    text = path.read_text()
    assert f"Raw runs: `{raw}`." in text
    assert json.loads((tmp_path / "report" / "report.json").read_text())["raw_folders"] == [str(raw)]
    assert "percentile bootstrap" in text and "Student" not in text
    assert "|" + "---|" * 15 in text.splitlines()  # the final table's 15 columns
    row = next(line for line in text.splitlines() if line.startswith("| bias=none | 0 | 3 |"))
    low, high = (float(x) for x in row.split("|")[6].split("[")[1].rstrip("] ").split(","))
    assert 0.0 <= low <= 0.7 <= high <= 1.0  # success 1.0, 0.9, 0.2: a t-interval reaches 1.69


def json_config(run: Path) -> TrainConfig:
    from psrab.run.config import read_run_config

    return read_run_config(run)


def test_the_report_renders_from_its_json_alone_and_prints_the_l1_gap_or_says_what_is_not_stored(tmp_path):
    """Seed 0 of each condition stored its final joint positions and hand angles, seed 1 did not (a published run
    without its policy): the gap and flip tables use seed 0, name seed 1 as not stored, and report.md is drawn again,
    the same, from report.json after the raw runs are gone."""
    base = preset("quick", "td3", "reach")
    robot = base.robot_description
    rng = np.random.default_rng(0)
    final_q = np.clip(robot.upright_pose + rng.uniform(-0.5, 0.5, (10, robot.dof)), robot.q_min, robot.q_max)
    angles = np.array([10.0, 20.0, 95.0, 30.0, 100.0, 40.0, 50.0, 60.0, 70.0, 80.0])  # 2 of 10 flipped
    raw = tmp_path / "raw"
    for objective in ("none", "reference"):
        for seed in (0, 1):
            config = replace(base, bias=BiasConfig(objective), seed=seed, run_name=f"{objective}-seed{seed}")
            measures = {"final_qpos": final_q, "final_down_angle": angles} if seed == 0 else None
            finished_run(raw, config, success=0.5, measures=measures)
    out = tmp_path / "report"
    text = write_report([raw], out, filmstrip_episodes=False).read_text()
    least = nullspace_minimum(robot, ReferencePose(robot=robot), final_q)
    ratio = least.start_loss.mean() / least.loss.mean()
    assert ratio > 1.2  # the start poses are not nullspace minima
    gap_row = f"| bias=reference | 1 | {least.start_loss.mean():.3f} | {least.loss.mean():.3f} | {ratio:.3f} |"
    assert gap_row + f" {ratio:.2f} |" in text.splitlines()
    assert "| bias=none | 1 | 10 | 0.200 | 0.20 | 55.000 |  |" in text.splitlines()  # median of the angles by hand
    assert "- final joint positions (L1 optimality gap): 2 runs (none-seed1, reference-seed1)" in text.splitlines()
    summary = json.loads((out / "report.json").read_text())
    assert summary["sections"]["td3/reach"]["conditions"]["bias=reference"]["l1_gap"]["seeds"] == [0]
    for run in raw.iterdir():
        for file in run.iterdir():
            file.unlink()
        run.rmdir()
    (out / "report.md").unlink()
    assert render_report(out / "report.json", out, filmstrip_episodes=False).read_text() == text


def test_the_distance_table_pools_the_stored_cube_distances_of_each_condition(tmp_path):
    base = preset("quick", "td3", "pick-and-lift")
    distances = np.array([0.30, 0.40, 0.45, 0.49, 0.50, 0.70, 0.60, 0.66, 0.20, 0.55])
    for seed in (0, 1):  # success: episodes 0-4 of 10 (success 0.5), no table contact
        finished_run(tmp_path / "runs", replace(base, seed=seed), 0.5, measures={"cube_distance": distances})
    text = write_report([tmp_path / "runs"], tmp_path / "report", filmstrip_episodes=False).read_text()
    lines = text.splitlines()
    assert "| condition | n seeds | 0-0.35 m | 0.35-0.5 m | 0.5-0.65 m | >= 0.65 m |" in lines
    # By hand, per seed: < 0.35 m: episodes 0 (success) and 8; 0.35-0.5: 1-3 (all success); 0.5-0.65: 4 (success),
    # 6, 9; >= 0.65: 5, 7.
    assert "| bias=none | 2 | 4: 0.50 / 0.00 | 6: 1.00 / 0.00 | 6: 0.33 / 0.00 | 4: 0.00 / 0.00 |" in lines
    assert "| bias=none | 0 | not stored | | | |" in lines  # no grasp tilts stored


def test_final_measures_of_other_task_seeds_are_refused(tmp_path):
    config = preset("quick", "td3", "reach")
    run = finished_run(tmp_path / "runs", config, 0.5)
    np.savez(run / FINAL_MEASURES_FILE, seeds=np.arange(10), final_down_angle=np.zeros(10))
    with pytest.raises(ValueError, match=r"holds task seeds 0\.\.9 \(10\), not the final episodes' 1000000000\.\."):
        write_report([tmp_path / "runs"], tmp_path / "report", filmstrip_episodes=False)


def test_a_gymnasium_task_is_reported_by_its_return_and_l1_without_psrabs_measures(tmp_path):
    """Pusher-v5 runs (someone else's env): no success, so no success panel or spread; no L1 gap or hand tables,
    a note says why instead; the return and L1 are compared with the plain agent."""
    from PIL import Image

    base = preset("quick", "td3", "Pusher-v5")
    raw = tmp_path / "raw"
    for objective in ("none", "reference"):
        for seed in (0, 1):
            bias = BiasConfig(objective, reference_pose=(0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3))
            run = finished_run(raw, replace(base, bias=bias, seed=seed, run_name=f"{objective}-seed{seed}"), np.nan)
            l1 = 2.0 + seed if objective == "none" else 1.0 + seed
            np.savez(
                run / FINAL_EPISODES_FILE,
                returns=np.full(10, -35.0),
                lengths=np.full(10, 100),
                final_l1=np.full(10, l1),
                final_secondary_loss=np.full(10, l1),
            )  # what Pusher's info holds
    out = tmp_path / "report"
    text = write_report([raw], out, filmstrip_episodes=False).read_text()
    assert "## TD3 on Pusher-v5" in text and "A Gymnasium env (someone else's" in text
    assert "L1 optimality gap: per run" not in text and "share flipped" not in text and "Seed-to-seed" not in text
    assert "| bias=reference | bias=none | n/a | n/a | n/a | 0.600 |" in text  # L1 ratio (1.5 / 2.5)
    width, _ = Image.open(out / "curves-td3-Pusher-v5.png").size
    assert width < 1000  # two panels (reward, L1), not three


def test_weights_given_as_ones_and_left_to_the_default_are_one_condition(tmp_path):
    base = preset("quick", "td3", "reach")
    given = replace(base, bias=BiasConfig("reference", weights=(1.0,) * 7), seed=0, run_name="given")
    default = replace(base, bias=BiasConfig("reference"), seed=1, run_name="default")
    other = replace(base, bias=BiasConfig("reference", weights=(2.0,) + (1.0,) * 6), seed=0, run_name="other")
    for config in (given, default, other):
        finished_run(tmp_path, config, success=0.5)
    labels = conditions([tmp_path], "td3/reach")
    assert [len(row["seeds"]) for row in labels.values()] == [2, 1], labels.keys()


def test_labels_read_the_critics_row_and_the_task_space_in_words_and_rows_sort_by_number(tmp_path):
    """Labels used to read "bias.critic False/True" and "bias.task_space pose", and rows sorted as text (alpha 10
    before alpha 2)."""
    base = preset("quick", "td3", "reach")
    biases = [
        BiasConfig("reference", step_size=10.0),
        BiasConfig("reference", step_size=2.0),
        BiasConfig("reference", step_size=0.5),
        BiasConfig("reference"),
        BiasConfig("reference", critic=True),
        BiasConfig("reference", task_space="position-yaw"),
        BiasConfig("none"),
    ]
    for index, bias in enumerate(biases):
        finished_run(tmp_path / "runs", replace(base, bias=bias, run_name=f"run{index}"), success=0.5)
    summary = summarise(load_runs([tmp_path / "runs"]), [tmp_path / "runs"])
    entry = summary["sections"]["td3/reach"]["conditions"]
    position = "task space position"
    assert list(entry) == [
        "bias=none",
        f"bias=reference, alpha 0.5, {position}",
        f"bias=reference, alpha 1, {position}",
        f"bias=reference, alpha 1, {position}, critic row",
        "bias=reference, alpha 1, task space position-yaw",
        f"bias=reference, alpha 2, {position}",
        f"bias=reference, alpha 10, {position}",
    ]
    (tmp_path / "report.json").write_text(json.dumps(summary))
    text = render_report(tmp_path / "report.json", tmp_path / "report", filmstrip_episodes=False).read_text()
    rows = [line.split(" | ")[0] for line in text.splitlines() if line.startswith("| bias=reference, alpha")]
    assert rows[: len(entry) - 1] == [f"| {label}" for label in list(entry)[1:]]


def test_a_task_with_a_control_cost_shows_the_return_without_it_and_the_cost_against_the_plain_agent(tmp_path):
    """Pusher-v5 runs whose final episodes carry sum_reward_ctrl (the control cost of the executed torque, as a
    reward): the final table and the comparison get the return less it and the cost itself; a condition whose runs
    lack it (written before psrab summed it) shows n/a there; psrab's own tasks get no such columns."""
    from scipy import stats

    base = preset("quick", "td3", "Pusher-v5")
    raw = tmp_path / "raw"
    # (objective, alpha, seed) -> (returns of the 10 episodes, reward_ctrl sums or None)
    episodes = {
        ("none", 1.0, 0): (-35.0, -5.0),
        ("none", 1.0, 1): (-36.0, -7.0),
        ("reference", 1.0, 0): (-37.0, -8.0),
        ("reference", 1.0, 1): (-39.0, -9.0),
        ("reference", 2.0, 0): (-38.0, None),
        ("reference", 2.0, 1): (-40.0, None),
    }
    for (objective, alpha, seed), (episode_return, ctrl) in episodes.items():
        bias = BiasConfig(objective, step_size=alpha, reference_pose=(0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3))
        name = f"{objective}-alpha{alpha:g}-seed{seed}"
        run = finished_run(raw, replace(base, bias=bias, seed=seed, run_name=name), np.nan)
        arrays = {"returns": np.full(10, episode_return), "lengths": np.full(10, 100), "final_l1": np.full(10, 2.0)}
        if ctrl is not None:
            arrays["sum_reward_ctrl"] = np.linspace(ctrl - 0.5, ctrl + 0.5, 10)  # mean ctrl
        np.savez(run / FINAL_EPISODES_FILE, **arrays)
    text = write_report([raw], tmp_path / "report", filmstrip_episodes=False).read_text()
    lines = text.splitlines()
    header = next(line for line in lines if line.startswith("| condition | L1 penalty |"))
    assert header.endswith("| return without control cost | control cost | last val. success | last val. L1 |")
    cells = [line.split(" | ") for line in lines if line.startswith("| bias=")]
    final_rows = {row[0][2:]: row for row in cells if len(row) == 17}  # the final table's 17 columns
    # by hand: none: -35 + 5 = -30, -36 + 7 = -29; reference alpha 1: -37 + 8 = -29, -39 + 9 = -30
    assert final_rows["bias=none"][13:15] == ["-29.500 [-30.000, -29.000]", "6.000 [5.000, 7.000]"]
    assert final_rows["bias=reference, alpha 1"][13:15] == ["-29.500 [-30.000, -29.000]", "8.500 [8.000, 9.000]"]
    assert final_rows["bias=reference, alpha 2"][13:15] == ["n/a", "n/a"]
    assert "Return without control cost: each episode's return less its sum of the env's `reward_ctrl`" in text
    comparison = next(line for line in lines if line.startswith("| condition | against |"))
    added = ("return", "return without control cost", "control cost")
    assert comparison.endswith("".join(f"| {name} ratio | t (df) | p " for name in added) + "|")
    cost = stats.ttest_ind([8.0, 9.0], [5.0, 7.0], equal_var=False)
    returns = stats.ttest_ind([-37.0, -39.0], [-35.0, -36.0], equal_var=False)
    against = next(line for line in lines if line.startswith("| bias=reference, alpha 1 | bias=none |"))
    assert against.endswith(
        f"| {38 / 35.5:.3f} | {returns.statistic:.2f} ({returns.df:.1f}) | {returns.pvalue:.2g} "
        f"| {29.5 / 29.5:.3f} | 0.00 (2.0) | 1 "
        f"| {8.5 / 6:.3f} | {cost.statistic:.2f} ({cost.df:.1f}) | {cost.pvalue:.2g} |"
    )
    lacking = next(line for line in lines if line.startswith("| bias=reference, alpha 2 | bias=none |"))
    assert lacking.endswith("| n/a | n/a | n/a | n/a | n/a | n/a |")
    summary = json.loads((tmp_path / "report" / "report.json").read_text())
    assert summary["sections"]["td3/Pusher-v5"]["control_cost"] is True


def test_a_task_without_a_control_cost_gets_no_such_columns(tmp_path):
    base = preset("quick", "td3", "reach")
    for objective in ("none", "reference"):
        for seed in (0, 1):
            config = replace(base, bias=BiasConfig(objective), seed=seed, run_name=f"{objective}-seed{seed}")
            finished_run(tmp_path / "raw", config, success=0.5 + 0.1 * seed)
    text = write_report([tmp_path / "raw"], tmp_path / "report", filmstrip_episodes=False).read_text()
    assert "control cost" not in text and "| return ratio |" not in text
    assert "|" + "---|" * 15 in text.splitlines()
