"""The README's preset tables are the ones rendered from the presets' data."""

from __future__ import annotations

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
