"""``psrab report`` on run folders written with real configs: conditions, labels, old columns, raw folders."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from psrab.report.report import load_runs, summarise, write_report
from psrab.run.config import BiasConfig, TrainConfig, preset, replace, to_dict
from psrab.run.experiment import FINAL_EPISODES_FILE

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


def finished_run(folder: Path, config: TrainConfig, success: float, secondary_loss: float = 0.5) -> Path:
    """A finished-looking run folder: ``config.json``, two metrics.csv rows in the old columns, final episodes."""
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
    entry = summarise(load_runs([tmp_path / "small", tmp_path / "large"]))["td3/pick-and-lift"]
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
    entry = summarise(load_runs([tmp_path / "runs"]))["td3/reach"]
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
    entry = summarise(load_runs([tmp_path / "runs"]))["td3/pick-and-lift"]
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
