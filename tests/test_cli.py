"""The ``psrab`` command: a user's mistakes end in one ``psrab: error:`` line, no traceback, files untouched."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from test_train import tiny

from psrab.cli import main
from psrab.run.config import read_run_config, replace
from psrab.run.experiment import FINAL_EPISODES_FILE, finish_run, run_status
from psrab.run.final_measures import FINAL_MEASURES_FILE
from psrab.run.policy import Policy
from psrab.run.train import train


def fails(capsys, argv: list[str]) -> str:
    """Run ``psrab argv``; check it exits non-zero with a one-line error and no traceback; return that line."""
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code not in (0, None)
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err
    assert len(err.splitlines()) == 1 and err.startswith("psrab: error: "), err
    return err


@pytest.fixture(scope="module")
def interrupted_run(tmp_path_factory):
    return train(tiny("td3", tmp_path_factory.mktemp("runs")), show_progress=False, stop_after=1)


@pytest.mark.parametrize("damage", ["truncated", "empty"])
def test_resume_from_a_damaged_checkpoint(capsys, tmp_path, interrupted_run, damage):
    run = tmp_path / interrupted_run.name
    run.mkdir()
    for name in ("config.json", "metrics.csv"):
        (run / name).write_bytes((interrupted_run / name).read_bytes())
    data = (interrupted_run / "checkpoint.npz").read_bytes()
    (run / "checkpoint.npz").write_bytes(data[: len(data) // 2] if damage == "truncated" else b"")
    before = {path.name: path.read_bytes() for path in run.iterdir()}
    line = fails(capsys, ["train", "--resume", str(run), "--no-progress"])
    assert line.startswith("psrab: error: checkpoint ") and "corrupt or truncated" in line
    assert str(run / "checkpoint.npz") in line
    assert {path.name: path.read_bytes() for path in run.iterdir()} == before


def test_missing_and_foreign_run_folders(capsys, tmp_path):
    line = fails(capsys, ["evaluate", str(tmp_path / "nope")])
    assert line == f"psrab: error: run folder {tmp_path / 'nope'} does not exist"
    line = fails(capsys, ["train", "--resume", str(tmp_path)])
    assert line == f"psrab: error: {tmp_path} has no config.json: not a psrab run folder"
    (tmp_path / "config.json").write_text("{not json")
    assert "config.json is not valid JSON" in fails(capsys, ["render", str(tmp_path)])
    (tmp_path / "config.json").write_text('{"algorithm": "td3"}')
    assert "config.json does not describe a psrab run" in fails(capsys, ["evaluate", str(tmp_path)])


def test_bad_config_values_and_names(capsys, tmp_path):
    # Option values are parsed by tyro, which reports a value the config refuses in its own short box.
    for option, value, message in [
        ("--total-episodes", "0", "total_episodes must be >= 1, got 0"),
        ("--td3.demo-episodes", "5", "task 'reach' has none"),
    ]:
        task = "reach-obstacle" if "demo" in option else "reach"
        with pytest.raises(SystemExit) as stop:
            main(["train", "td3", task, option, value, "--runs-dir", str(tmp_path)])
        err = capsys.readouterr().err
        assert stop.value.code == 2 and "Traceback" not in err
        assert message.replace("'reach'", f"'{task}'") in " ".join(err.split())
    assert (
        "task 'push' is neither a psrab task (reach, pick-and-lift, reach-obstacle) nor a registered Gymnasium id"
        in (" ".join(fails(capsys, ["train", "td3", "push"]).split()))
    )
    assert not any(tmp_path.iterdir())  # nothing was written


def test_malformed_spec(capsys, tmp_path):
    spec = tmp_path / "bad.toml"
    spec.write_text("name = [unclosed")
    assert fails(capsys, ["experiment", str(spec)]).startswith(f"psrab: error: {spec}: not valid TOML")
    spec.write_text('name = "x"\nbudgets = {}\n[grid]\nalgorithm = ["td3"]\ntask = ["reach"]\ncolour = ["red"]\n')
    assert "unknown key 'grid.colour'" in fails(capsys, ["experiment", str(spec)])


def test_the_end_of_a_run_prints_a_labelled_summary(interrupted_run):
    from psrab.cli import run_summary

    summary = run_summary(interrupted_run)
    assert summary.startswith("last validation after 8 episodes (")
    for label in ("success", "final-step success", "L1", "table contact", "s of training"):
        assert label in summary


def test_resume_takes_no_other_options_and_extends_a_run(capsys, tmp_path, interrupted_run):
    line = fails(capsys, ["train", "--resume", str(interrupted_run), "--seed=3"])
    assert line == "psrab: error: with --resume, only --total-episodes may be given, got --seed=3"
    run = tmp_path / interrupted_run.name
    shutil.copytree(interrupted_run, run)
    main(["train", "--resume", str(run), "--total-episodes", "32", "--no-progress"])
    assert capsys.readouterr().out.splitlines()[-1].startswith("last validation after 32 episodes")


def test_a_copied_run_resumes_in_the_copy_and_leaves_the_original_alone(capsys, tmp_path, interrupted_run):
    original = tmp_path / interrupted_run.name
    shutil.copytree(interrupted_run, original)
    copy = tmp_path / "extended-copy"
    shutil.copytree(original, copy)
    before = {path.name: path.read_bytes() for path in original.iterdir() if path.is_file()}
    main(["train", "--resume", str(copy), "--total-episodes", "32", "--no-progress"])
    assert f"run written to {copy}\n" in capsys.readouterr().out
    assert (copy / "policy.npz").exists() and not (original / "policy.npz").exists()
    assert {path.name: path.read_bytes() for path in original.iterdir() if path.is_file()} == before


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["train", "td3", "reach", "--td3.gamma", "2"], "td3: gamma must be in [0, 1], got 2.0"),
        (["train", "td3", "reach", "--td3.gamma", "abc"], "--td3.gamma: could not convert string to float: 'abc'"),
        (["train", "td3", "reach", "--td3.gama", "0.9"], "Unrecognized options: --td3.gama, 0.9"),
        (["train", "td3", "reach", "--bias", "reference", "--bias.reference-pose", *["9"] * 7], "joint1 = 9.0000"),
        (["train", "td3", "reach", "--td3.hidden-sizes"], "td3.hidden_sizes must be one or more layer widths >= 1"),
        (["train", "es", "reach", "--es.hidden-sizes", "0", "4"], "es.hidden_sizes must be one or more layer widths"),
        (["train", "td3", "reach", "--bias.max-speed", "-1"], "bias.max_speed must be > 0 rad/s (or unset: no cap)"),
        (["train", "td3", "reachx"], "did you mean psrab's 'reach'?"),
        (["train", "td3", "reach", "--bias", "bogus"], "argument --bias: invalid choice: 'bogus'"),
        (["train"], "give ALGORITHM (td3, es) and TASK"),
        (["evaluate"], "the following arguments are required: run"),
        (["trian"], "unknown command 'trian'; choose one of train, evaluate"),
    ],
)
def test_bad_options_and_values_end_in_one_line(capsys, tmp_path, monkeypatch, argv, message):
    monkeypatch.chdir(tmp_path)
    line = fails(capsys, argv)
    assert message in line
    assert list(tmp_path.iterdir()) == []  # nothing was written


def test_evaluate_render_and_view_take_the_last_or_the_best_policy(capsys, tmp_path, interrupted_run):
    run = tmp_path / interrupted_run.name
    shutil.copytree(interrupted_run, run)
    assert f"{run} has no policy.npz yet: finish it with psrab train --resume" in fails(capsys, ["evaluate", str(run)])
    main(["evaluate", str(run), "--episodes", "4", "--policy", "best"])
    printed = json.loads(capsys.readouterr().out)
    best_validation = Policy.load(run / "policy_best.npz")[1]["validation"]
    assert printed["success_rate"] == best_validation["val_success_rate"]
    assert printed["episode_return"] == best_validation["val_episode_return"]  # the validation seeds again
    assert json.loads((run / "evaluation_best.json").read_text()) == printed
    main(
        ["render", str(run), "--policy", "best", "--out", str(tmp_path / "best.mp4"), "--width", "64", "--height", "48"]
    )
    assert (tmp_path / "best.mp4").stat().st_size > 0
    (run / "policy_best.npz").unlink()  # as in a run trained before best policies were kept
    for command in ("evaluate", "render", "view"):
        line = fails(capsys, [command, str(run), "--policy", "best"])
        assert line.endswith(
            "it was trained before psrab kept the best validated policy; use its last policy (--policy last)"
        )
    assert "argument --policy: invalid choice: 'worst'" in fails(capsys, ["evaluate", str(run), "--policy", "worst"])


TINY_OPTIONS = [  # the command line of test_train.tiny("td3", ...) but its bias
    *("--num-envs", "4", "--nthread", "0", "--total-episodes", "24"),
    *("--validation.interval-episodes", "8", "--validation.episodes", "4", "--td3.hidden-sizes", "16", "16"),
    *("--td3.warmup-steps", "200", "--td3.buffer-capacity", "2000", "--no-progress"),
]


def arrays(path) -> dict[str, np.ndarray]:
    with np.load(path) as archive:
        return dict(archive)


def test_a_run_of_psrab_train_is_finished_for_every_command_and_trained_as_by_train(capsys, tmp_path):
    """psrab train ends with the run's final episodes, as psrab experiment's finish_run writes them (as many as a
    validation has); its training is train()'s, bit for bit. A resume leaves them; an extension measures anew."""
    main(["train", "td3", "reach", "--bias", "reference", "--runs-dir", str(tmp_path / "cli"), *TINY_OPTIONS])
    out = capsys.readouterr().out
    run = tmp_path / "cli" / "td3-reach-reference-seed0"
    assert f"final episodes: 4 greedy episodes of the last policy written to {run / FINAL_EPISODES_FILE}" in out
    assert out.splitlines()[-1].startswith("last validation after 24 episodes")
    config = read_run_config(run)
    assert config == replace(tiny("td3", tmp_path / "cli"), es=config.es)  # a TD3 run: its ES settings are unused
    assert run_status(config) == "finished"
    reference = train(tiny("td3", tmp_path / "api"), show_progress=False)
    for name in ("checkpoint.npz", "policy.npz", "policy_best.npz"):
        assert arrays(run / name).keys() == arrays(reference / name).keys()
        for key, value in arrays(reference / name).items():
            if key != "__header__":  # the header holds wall times
                np.testing.assert_array_equal(arrays(run / name)[key], value, err_msg=f"{name}: {key}")
    finish_run(tiny("td3", tmp_path / "api"), 4)
    for name in (FINAL_EPISODES_FILE, FINAL_MEASURES_FILE):
        got, expected = arrays(run / name), arrays(reference / name)
        assert got.keys() == expected.keys() and len(expected["seeds" if "seeds" in expected else "returns"]) == 4
        assert all(np.array_equal(got[key], expected[key], equal_nan=True) for key in expected), name
    main(["evaluate", str(run), "--final"])
    assert f"wrote {run / FINAL_MEASURES_FILE}" in capsys.readouterr().out

    finished = {name: (run / name).stat().st_mtime_ns for name in (FINAL_EPISODES_FILE, FINAL_MEASURES_FILE)}
    main(["train", "--resume", str(run), "--no-progress"])  # nothing left to train: the final episodes stay
    assert "final episodes" not in capsys.readouterr().out
    assert {name: (run / name).stat().st_mtime_ns for name in finished} == finished
    main(["train", "--resume", str(run), "--total-episodes", "32", "--no-progress"])
    assert "final episodes: 4 greedy episodes" in capsys.readouterr().out
    extended = tmp_path / "extended"
    shutil.copytree(run, extended)
    for name in (FINAL_EPISODES_FILE, FINAL_MEASURES_FILE):
        (extended / name).unlink()
    finish_run(replace(read_run_config(extended), runs_dir=str(tmp_path), run_name="extended"), 4)
    for name in (FINAL_EPISODES_FILE, FINAL_MEASURES_FILE):  # the extended policy's episodes
        got, expected = arrays(run / name), arrays(extended / name)
        assert all(np.array_equal(got[key], expected[key], equal_nan=True) for key in expected), name
    before_extension = arrays(reference / FINAL_MEASURES_FILE)["final_qpos"]
    assert not np.array_equal(arrays(run / FINAL_MEASURES_FILE)["final_qpos"], before_extension)
