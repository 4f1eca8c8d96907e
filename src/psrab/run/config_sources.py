"""Where each value of a configuration came from: default, preset, task change, spec or command line.

``psrab config show ALGORITHM TASK --explain`` (or ``psrab config show --spec SPEC --run NAME --explain``) prints
:func:`explain`'s rows. The layers, lowest first: the dataclasses' defaults, the preset's entries for every run or
one learner (``preset``), its entries for one task (``task change``), an experiment spec's budget, grid point and
condition (``spec``), then the options given after the task (``command line``: ``--bias`` and every
``--field value``). A field takes the source of the highest layer that changed it.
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


def explain(
    config: TrainConfig, before_command_line: TrainConfig, preset_given: bool, spec: TrainConfig | None = None
) -> list[FieldSource]:
    """Every field of ``config`` with its source, in field order.

    ``before_command_line``: the config the command-line options were applied to (the preset's, or the spec run's);
    ``preset_given``: whether ``--preset`` was given (else ``preset`` is the default's); ``spec``: the preset's config
    that the spec's run was made from, when the config is a spec's run (None: no spec).
    """
    entries = preset_entries(config.preset, config.algorithm, config.task)
    below = flatten(before_command_line)
    preset_values = below if spec is None else flatten(spec)
    rows = []
    for path, value in flatten(config).items():
        entry = entries.get(path)
        if value != below[path] or (
            spec is None and (path in ("algorithm", "task") or (path == "preset" and preset_given))
        ):
            rows.append(FieldSource(path, value, "command line"))
        elif spec is not None and (below[path] != preset_values[path] or path in ("algorithm", "task")):
            rows.append(FieldSource(path, value, "spec"))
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
