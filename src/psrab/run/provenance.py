"""Where each value of a configuration came from: default, preset, task change or command line.

``psrab config show ALGORITHM TASK --explain`` prints :func:`explain`'s rows. The layers, lowest first: the
dataclasses' defaults, the preset's entries for every run or one learner (``preset``), its entries for one task
(``task change``), then the options given after the task (``command line``: ``--bias`` and every
``--field value``, where they differ from the layers below).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from psrab.run.config import TrainConfig, flatten
from psrab.run.presets import evidence_link, format_value, preset_entries


@dataclass(frozen=True)
class FieldSource:
    """One field of a configuration: its ``path`` (``td3.gamma``), ``value``, ``source`` and why it has that value
    (a preset entry's reason and evidence link; empty otherwise)."""

    path: str
    value: Any
    source: str
    reason: str = ""


def explain(config: TrainConfig, before_command_line: TrainConfig, preset_given: bool) -> list[FieldSource]:
    """Every field of ``config`` with its source, in field order.

    ``before_command_line``: the preset's config the command-line options were applied to; ``preset_given``:
    whether ``--preset`` was given (else ``preset`` is the default's).
    """
    entries = preset_entries(config.preset, config.algorithm, config.task)
    below = flatten(before_command_line)
    rows = []
    for path, value in flatten(config).items():
        entry = entries.get(path)
        if path in ("algorithm", "task") or value != below[path] or (path == "preset" and preset_given):
            rows.append(FieldSource(path, value, "command line"))
        elif entry is not None:
            source = f"{'task change' if entry.task else 'preset'} ({entry.preset}, {entry.scope})"
            rows.append(FieldSource(path, value, source, f"{entry.reason} ({evidence_link(entry)})"))
        else:
            rows.append(FieldSource(path, value, "default"))
    return rows


def explanation(rows: list[FieldSource]) -> str:
    """The rows as aligned text, one field a line: path, value, source, reason."""
    table = [(row.path, format_value(row.value), row.source, row.reason) for row in rows]
    widths = [max(len(cells[column]) for cells in table) for column in range(3)]
    return "\n".join(
        "  ".join([*(cell.ljust(width) for cell, width in zip(cells, widths, strict=False)), cells[3]]).rstrip()
        for cells in table
    )
