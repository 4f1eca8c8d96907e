"""The README: its two newcomer commands first, short, its quick path runs to its report, its library example runs
(every statement of the library section: test_readme_lines.py), its commands exist, and its preset tables are the ones
rendered from the presets' data."""

from __future__ import annotations

import contextlib
import json
import shlex
from pathlib import Path

from psrab.run.config import preset
from psrab.run.preset_tables import preset_tables, readme_tables

README = (Path(__file__).parents[1] / "README.md").read_text()


def test_readme_preset_tables_are_generated_from_the_presets() -> None:
    assert readme_tables(README) == preset_tables(), "regenerate: python -m psrab.run.preset_tables README.md"


def test_the_tables_show_the_resolved_values() -> None:
    tables = preset_tables()
    assert "| `td3.gamma` | TD3 on reach | 0.99 | 0.95 |" in tables
    assert "| `td3.policy_delay` | TD3 on pick-and-lift | 20 | 2 |" in tables
    assert "| `total_episodes` | ES | 1024000 | 12800 |" in tables
    assert preset("quick", "td3", "reach").td3.gamma == preset("quick", "td3", "pick-and-lift").td3.gamma == 0.95


def test_pick_and_lift_grasps_by_attaching_in_both_presets() -> None:
    assert preset("quick", "td3", "pick-and-lift").grasp == preset("paper", "td3", "pick-and-lift").grasp == "attach"


ROOT = Path(__file__).parents[1]
NEWCOMER_COMMANDS = [
    "pip install -e . && psrab train td3 reach --bias reference",
    'pip install -e ".[dev,ray]" && MUJOCO_GL=egl python3 -m pytest',
]


def _code_blocks(language: str) -> list[str]:
    """The README's fenced code blocks in ``language``, in order."""
    parts = README.split("```")
    return [part[len(language) + 1 :] for part in parts[1::2] if part.startswith(f"{language}\n")]


def test_the_two_newcomer_commands_come_first_and_ci_runs_the_test_command() -> None:
    first = _code_blocks("bash")[0].splitlines()
    assert [line.split("  #")[0].strip() for line in first[:2]] == NEWCOMER_COMMANDS
    assert README.index("```bash") < README.index("\n## ")
    assert NEWCOMER_COMMANDS[1] in (ROOT / ".ci" / "run").read_text().splitlines()


def test_the_readme_is_short() -> None:
    assert len(README.splitlines()) <= 150


def test_the_library_example_runs_on_the_iiwa() -> None:
    example, _ = _code_blocks("python")
    namespace: dict = {}
    exec(compile(example, "README.md", "exec"), namespace)
    info, env = namespace["info"], namespace["env"]
    assert env.unwrapped.task.robot.name == "iiwa14"
    assert info["secondary_loss"] == info["l1"]  # the objective took the iiwa's reference pose
    namespace["envs"].close()


def test_every_command_the_readme_uses_is_listed_by_psrab_help(capsys) -> None:
    from psrab.cli import COMMANDS, main

    with contextlib.suppress(SystemExit):
        main(["--help"])
    listed = capsys.readouterr().out
    used = {
        line.split()[1] for block in _code_blocks("bash") for line in block.splitlines() if line.startswith("psrab ")
    }
    assert used <= set(COMMANDS), f"the README uses commands psrab does not have: {used - set(COMMANDS)}"
    for command in COMMANDS:
        assert f"psrab {command} " in listed, f"psrab --help does not list {command!r}"


def test_the_quick_path_trains_two_runs_and_ends_with_their_report(tmp_path, monkeypatch) -> None:
    """The quick path's two train commands (with tiny overrides: seconds, not minutes) write the runs its other
    commands name, and its last command reports them: both conditions, each with its L1 gap. The report is run as
    written but for its filmstrips and video (15 s more; test_video renders episodes)."""
    from test_cli import TINY_OPTIONS

    from psrab.cli import main

    commands = [line.split("  #")[0].strip() for line in _code_blocks("bash")[1].splitlines()]
    assert commands[-1] == "psrab report runs --out report"
    monkeypatch.chdir(tmp_path)
    trains = [command for command in commands if command.startswith("psrab train ")]
    assert len(trains) == 2
    for command in trains:
        main([*shlex.split(command)[1:], *TINY_OPTIONS, "--total-episodes", "8"])
    named = {word for command in commands for word in command.split() if word.startswith("runs/")}
    assert len(named) == 2 and all(Path(run, "final_episodes.npz").is_file() for run in named)
    main([*shlex.split(commands[-1])[1:], "--no-filmstrips"])
    section = json.loads(Path("report", "report.json").read_text())["sections"]["td3/reach"]
    gaps = {label: condition["l1_gap"]["per_seed"][0]["ratio"] for label, condition in section["conditions"].items()}
    assert sorted(gaps) == ["bias=none", "bias=reference"]
    assert all(ratio >= 1.0 for ratio in gaps.values()), gaps  # final L1 over the least its final tip allows
    assert "L1 optimality gap" in Path("report", "report.md").read_text()
