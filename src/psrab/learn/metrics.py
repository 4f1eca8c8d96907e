"""The one table of episode metrics: which ``info`` key each aggregates, how, and what it is called.

Everything that records or shows an episode metric derives from :data:`METRICS`: the info keys the batched
episode trackers keep (:data:`FINAL_INFO_KEYS`, :data:`ANY_INFO_KEYS`), the validation columns of ``metrics.csv``
(``val_<name>``), the training summary (``train_<name>``), the arrays of ``final_episodes.npz`` (:attr:`Metric.key`)
and the report's table. Old ``metrics.csv`` columns are read through :data:`RENAMED_COLUMNS`.

Aggregations over one episode:
- ``any``: 1.0 where the info key was truthy at any step (a share of episodes once averaged);
- ``final``: the key's value at the episode's last step;
- ``sum``: the sum of the key's values over the episode's steps (the keys of :data:`SUM_INFO_KEYS`, kept apart from
  :data:`METRICS`: they add no metrics.csv column);
- ``return``: the undiscounted sum of rewards; ``per_step``: that sum over the episode's length.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Aggregation = Literal["any", "final", "return", "per_step"]
SHARE = "share of episodes"
"""The unit of a rate: the mean over episodes of a 0/1 outcome, in [0, 1]."""


@dataclass(frozen=True)
class Metric:
    """One episode metric.

    Attributes:
        name: the column suffix (``val_<name>`` in metrics.csv) and the key of a validation's result.
        info_key: the step ``info`` key it aggregates (None for ``return`` and ``per_step``, from the rewards).
        aggregation: ``any``, ``final``, ``return`` or ``per_step`` (module docstring).
        label: the report's column heading.
        unit: of one episode's value (``SHARE`` for rates).
        objective: only for runs whose bias descends this objective (``bias.objective``): its loss, taken from
            ``info["secondary_loss"]``; NaN for other runs (None: every run has it).
        final_table: in the report's table of final greedy episodes.
        training: also in the training summary (``train_<name>``, the exploring policy's episodes).
    """

    name: str
    info_key: str | None
    aggregation: Aggregation
    label: str
    unit: str
    objective: str | None = None
    final_table: bool = True
    training: bool = False

    @property
    def key(self) -> str:
        """The per-episode array this metric averages: ``returns``, ``any_<info key>`` or ``final_<info key>``
        (the names in ``final_episodes.npz`` and in the learners' episode results)."""
        if self.aggregation in ("return", "per_step"):
            return "returns"
        return f"{self.aggregation}_{self.info_key}"

    @property
    def is_rate(self) -> bool:
        """Whether its values are shares of episodes, in [0, 1]."""
        return self.unit == SHARE


METRICS = (
    Metric("success_rate", "is_success", "any", "success", SHARE, training=True),
    Metric("final_success_rate", "is_success", "final", "final-step success", SHARE),
    Metric("grasp_rate", "grasped", "any", "grasp", SHARE, training=True),
    Metric("episode_return", None, "return", "return", "reward per episode", training=True),
    Metric("reward_per_step", None, "per_step", "reward per step", "reward per step", final_table=False),
    Metric("l1", "l1", "final", "L1", "rad^2", training=True),
    Metric("l2", "secondary_loss", "final", "L2", "1/m", objective="obstacle", final_table=False),
    Metric(
        "joint_limits_loss",
        "secondary_loss",
        "final",
        "joint-limit loss",
        "1",
        objective="joint-limits",
        final_table=False,
    ),
    Metric("table_contact_rate", "table_contact", "any", "table contact", SHARE),
    Metric("arm_table_contact_rate", "arm_table_contact", "any", "hand/link table contact", SHARE),
    Metric("obstacle_contact_rate", "obstacle_contact", "any", "obstacle contact", SHARE),
)
"""Every episode metric, in the order of the metrics.csv columns."""

FINAL_INFO_KEYS = tuple(dict.fromkeys(m.info_key for m in METRICS if m.aggregation == "final"))
"""Info keys whose value at an episode's last step the learners and validations record (when the env has them)."""
ANY_INFO_KEYS = tuple(dict.fromkeys(m.info_key for m in METRICS if m.aggregation == "any"))
"""Info keys recorded as "truthy at any step of the episode" (when the env has them)."""

SUM_INFO_KEYS = ("reward_ctrl",)
"""Info keys summed over each episode (when the env has them), stored as ``sum_<key>`` in ``final_episodes.npz``:
Gymnasium's MuJoCo envs report their control cost as the reward term ``reward_ctrl`` (Pusher-v5:
``-0.1 |tau|^2`` per step, of the torque the env executed, so of the policy's torque plus a bias's), so that the
report can show the return with and without it (:mod:`psrab.report.summary`). psrab's own envs have no such key."""

RENAMED_COLUMNS = {"val_secondary_loss": {"obstacle": "val_l2", "joint-limits": "val_joint_limits_loss"}}
"""Columns of older metrics.csv files: old name -> {bias objective: new name}; for other objectives the old
column held the L1, already in ``val_l1``, and is dropped."""


def metric(name: str) -> Metric:
    """The metric called ``name``; a ``KeyError`` lists the names there are."""
    for entry in METRICS:
        if entry.name == name:
            return entry
    raise KeyError(f"no metric {name!r}; the metrics are {[m.name for m in METRICS]}")
