"""A robosuite task's id where robosuite is not installed: refused naming the extra, not a traceback."""

from __future__ import annotations

import importlib.util

import pytest

from psrab.run.config import TrainConfig


@pytest.mark.skipif(importlib.util.find_spec("robosuite") is not None, reason="robosuite is installed here")
def test_a_robosuite_id_without_robosuite_names_the_extra(tmp_path):
    with pytest.raises(
        ValueError, match=r"task 'robosuite:Lift/Panda' needs robosuite: pip install 'psrab\[robosuite\]'"
    ):
        TrainConfig(task="robosuite:Lift/Panda", runs_dir=str(tmp_path))
