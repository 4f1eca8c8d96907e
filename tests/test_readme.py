"""The README's preset tables say what the presets do."""

from __future__ import annotations

from pathlib import Path

import pytest

from psrab.run.config import QUICK_TASK_CHANGES, preset

README = (Path(__file__).parents[1] / "README.md").read_text()
TABLE_HEADINGS = {
    "reach": "TD3 on reach (the first command above) changes",
    "pick-and-lift": "TD3 on pick-and-lift changes",
}


def _cell(value: object) -> str:
    return ", ".join(map(str, value)) if isinstance(value, tuple) else str(value)


@pytest.mark.parametrize("task", sorted(QUICK_TASK_CHANGES))
def test_task_quick_tables_match_the_preset(task: str) -> None:
    table = README[README.index(TABLE_HEADINGS[task]) :]
    config = preset("quick", "td3", task)
    for key, (value, _) in QUICK_TASK_CHANGES[task].items():
        row = next(line for line in table.splitlines() if line.startswith(f"| `{key}` |"))
        cells = [cell.strip() for cell in row.split("|")]
        assert cells[3] == _cell(value), row
        part, _, name = key.rpartition(".")
        assert getattr(getattr(config, part) if part else config, name) == value


def test_pick_and_lift_grasps_by_attaching_in_both_presets() -> None:
    assert preset("quick", "td3", "pick-and-lift").grasp == preset("paper", "td3", "pick-and-lift").grasp == "attach"
