"""The one table of episode metrics: validation columns, tracked info keys and old column names derive from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from psrab.learn.metrics import ANY_INFO_KEYS, FINAL_INFO_KEYS, METRICS
from psrab.run.env_from_config import make_env
from psrab.run.evaluate import load_run
from psrab.run.validation import validate


def test_the_tracked_info_keys_come_from_the_table():
    assert FINAL_INFO_KEYS == ("is_success", "l1", "secondary_loss")
    assert ANY_INFO_KEYS == ("is_success", "grasped", "table_contact", "arm_table_contact", "obstacle_contact")
    assert len({entry.name for entry in METRICS}) == len(METRICS)


@pytest.mark.parametrize("objective", ["none", "obstacle"])
def test_each_validation_column_holds_one_quantity_whatever_the_bias(make_run, objective):
    """The objective's loss was one column, ``secondary_loss``: the L1 without a bias, the L2 with the obstacle's.
    Now L1 is ``l1`` for every run and L2 is ``l2`` for the obstacle bias only (NaN for others)."""
    config, policy = load_run(make_run(f"run-{objective}", objective, task="reach-obstacle"))
    metrics = validate(make_env(config, 4), policy, 4, objective)
    assert list(metrics) == [entry.name for entry in METRICS] and "secondary_loss" not in metrics
    assert metrics["l1"] > 0
    if objective == "obstacle":
        assert metrics["l2"] > 0 and metrics["l2"] != pytest.approx(metrics["l1"])
    else:
        assert math.isnan(metrics["l2"])
    assert math.isnan(metrics["joint_limits_loss"]) and math.isnan(metrics["grasp_rate"])
    assert 0 <= metrics["obstacle_contact_rate"] <= 1 and np.isfinite(metrics["reward_per_step"])


def test_an_unknown_objective_is_refused(make_run):
    config, policy = load_run(make_run("run"))
    with pytest.raises(ValueError, match=r"objective must be one of .* got 'obstacles'"):
        validate(make_env(config, 2), policy, 2, "obstacles")
