"""The presets as data: one entry per value, the defaults of ``TrainConfig()`` and ``psrab train`` agree, and
``psrab config show`` says where each value came from."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from psrab.cli import main
from psrab.envs.registration import TASKS
from psrab.run.config import TrainConfig, flatten, preset, to_dict
from psrab.run.experiment import load_spec
from psrab.run.presets import ALGORITHMS, DEFAULT_PRESET, EVIDENCE_FILE, PRESET_NAMES, PRESETS, preset_entries

ROOT = Path(__file__).parents[1]


def test_train_config_means_what_psrab_train_runs(capsys: pytest.CaptureFixture[str]) -> None:
    main(["config", "show", "td3", "reach"])  # the config `psrab train td3 reach` trains
    shown = json.loads(capsys.readouterr().out)
    assert shown == to_dict(TrainConfig()) == to_dict(preset(DEFAULT_PRESET, "td3", "reach"))
    assert shown["preset"] == "quick" and shown["td3"]["hidden_sizes"] == [64, 64] and shown["total_episodes"] == 1600


def test_one_entry_per_field_and_scope() -> None:
    keys = [(entry.preset, entry.algorithm, entry.task, entry.field) for entry in PRESETS]
    assert len(keys) == len(set(keys))
    paths = set(flatten(TrainConfig()))
    assert {entry.field for entry in PRESETS} <= paths


def test_every_preset_sets_the_top_level_fields_the_defaults_take_from_it() -> None:
    # TrainConfig's top-level defaults come from the default preset; a preset that left one unset would inherit it.
    top_level = {path for path in preset_entries(DEFAULT_PRESET, "td3", "reach") if "." not in path}
    for name in PRESET_NAMES:
        for algorithm in ALGORITHMS:
            for task in TASKS:
                assert top_level <= set(preset_entries(name, algorithm, task)), (name, algorithm, task)


def test_a_task_entry_wins_over_the_learner_entry() -> None:
    entries = preset_entries("quick", "td3", "pick-and-lift")
    assert entries["total_episodes"].value == 6000 and entries["total_episodes"].task == "pick-and-lift"
    assert preset_entries("quick", "es", "pick-and-lift")["td3.policy_delay"].preset == "paper"
    with pytest.raises(ValueError, match="unknown preset 'fast'; choose paper or quick"):
        preset("fast", "td3", "reach")


def test_every_entry_has_one_evidence_section() -> None:
    anchors = re.findall(r'<a id="([^"]+)"></a>', (ROOT / EVIDENCE_FILE).read_text())
    assert sorted(anchors) == sorted(entry.anchor for entry in PRESETS)


def _explained(capsys: pytest.CaptureFixture[str], *args: str) -> dict[str, list[str]]:
    main(["config", "show", *args, "--explain"])
    return {line.split()[0]: re.split(r"\s{2,}", line) for line in capsys.readouterr().out.splitlines()}


def test_config_show_explains_each_value(capsys: pytest.CaptureFixture[str]) -> None:
    rows = _explained(capsys, "td3", "reach", "--preset", "paper", "--robot", "iiwa14", "--td3.batch-size", "64")
    assert rows["td3.batch_size"][1:] == ["64", "command line"]
    assert rows["robot"][1:] == ["iiwa14", "command line"]
    assert rows["preset"][1:] == ["paper", "command line"]
    assert rows["td3.gamma"][1:] == ["0.99", "default"]
    assert rows["total_episodes"][1:3] == ["100000", "preset (paper, TD3)"]
    assert rows["total_episodes"][3].endswith(f"({EVIDENCE_FILE}#paper-td3-total-episodes)")
    rows = _explained(capsys, "td3", "pick-and-lift", "--bias", "reference")
    assert rows["td3.policy_delay"][1:3] == ["2", "task change (quick, TD3 on pick-and-lift)"]
    assert rows["td3.tau"][1:3] == ["0.005", "preset (quick, TD3)"]
    assert rows["bias.objective"][1:] == ["reference", "command line"]
    assert rows["preset"][1:] == ["quick", "default"]


def test_config_show_explains_a_spec_run(capsys: pytest.CaptureFixture[str]) -> None:
    spec = str(ROOT / "configs" / "fig2_reach.toml")
    rows = _explained(capsys, "--spec", spec, "--run", "td3-reach-reference-pen0-seed3", "--td3.tau", "0.01")
    assert rows["td3.hidden_sizes"][1:] == ["256, 256", "spec"]  # the spec pins the preset's earlier networks
    assert rows["seed"][1:] == ["3", "spec"]
    assert rows["bias.objective"][1:] == ["reference", "spec"]
    assert rows["td3.tau"][1:] == ["0.01", "command line"]
    assert rows["td3.epsilon_start"][1:3] == ["0.5", "preset (quick, TD3)"]
    assert rows["td3.policy_delay"][1:] == ["2", "default"]
    main(["config", "show", "--spec", spec, "--run", "td3-reach-none-pen0-seed0"])
    shown = json.loads(capsys.readouterr().out)
    (run,) = [c for c in load_spec(spec).runs("quick", "experiments") if c.name == "td3-reach-none-pen0-seed0"]
    assert shown == to_dict(run)
    with pytest.raises(SystemExit):
        main(["config", "show", "--spec", spec, "--run", "no-such-run"])
    assert "no run 'no-such-run'" in capsys.readouterr().err


def test_config_show_refuses_a_bad_option(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["config", "show", "td3", "reach", "--td3.batch-size", "many"])
    assert exit_.value.code == 2
    assert "many" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["config", "list"])
    assert "give the subcommand show, got 'list'" in capsys.readouterr().err
