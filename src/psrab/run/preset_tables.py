"""The README's preset tables, rendered from :data:`psrab.run.presets.PRESETS` (the README holds the output).

``python -m psrab.run.preset_tables README.md`` rewrites the tables between the README's markers;
``tests/test_readme.py`` checks that they equal :func:`preset_tables`.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from psrab.envs.registration import TASKS
from psrab.run.config import flatten, preset
from psrab.run.presets import ALGORITHMS, PRESETS, PresetValue, evidence_link, format_value

BEGIN = (
    "<!-- preset tables: generated from src/psrab/run/presets.py by `python -m psrab.run.preset_tables README.md` -->"
)
END = "<!-- end of the preset tables -->"


def paper_values(entry: PresetValue) -> list[Any]:
    """The distinct values ``paper`` gives ``entry.field`` over the runs of the entry's scope, in first-seen order."""
    values: list[Any] = []
    for algorithm in [entry.algorithm] if entry.algorithm else ALGORITHMS:
        for task in [entry.task] if entry.task else TASKS:
            value = flatten(preset("paper", algorithm, task))[entry.field]
            if value not in values:
                values.append(value)
    return values


def preset_tables() -> str:
    """The markdown tables: ``paper``'s values that depend on the run, then every change of ``quick``, each with its
    runs, reason and a link to its evidence."""
    lines = [
        "`paper` sets, beyond the dataclasses' defaults (the paper's and the authors' values, "
        "[docs/method.md](docs/method.md)):",
        "",
        "| field | runs | paper | why |",
        "|---|---|---|---|",
    ]
    for entry in (entry for entry in PRESETS if entry.preset == "paper"):
        lines.append(f"| `{entry.field}` | {entry.scope} | {format_value(entry.value)} | {_why(entry)} |")
    lines += [
        "",
        "`quick` (the default) changes, on top of `paper` (a task's row over its learner's, over every run's):",
        "",
        "| field | runs | paper | quick | why |",
        "|---|---|---|---|---|",
    ]
    for entry in (entry for entry in PRESETS if entry.preset == "quick"):
        paper = " or ".join(map(format_value, paper_values(entry)))
        lines.append(f"| `{entry.field}` | {entry.scope} | {paper} | {format_value(entry.value)} | {_why(entry)} |")
    return "\n".join(lines) + "\n"


def _why(entry: PresetValue) -> str:
    return f"{entry.reason} ([evidence]({evidence_link(entry)}))"


def readme_tables(text: str) -> str:
    """The text between the README's markers.

    Raises:
        ValueError: when the markers are missing or out of order.
    """
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"the README must hold the preset tables between {BEGIN!r} and {END!r}")
    return text[start + len(BEGIN) : end].strip("\n") + "\n"


def write_readme_tables(path: str | Path) -> None:
    """Replace the tables between the markers of the README at ``path`` by :func:`preset_tables`."""
    path = Path(path)
    text = path.read_text()
    readme_tables(text)  # checks the markers
    start, end = text.index(BEGIN) + len(BEGIN), text.index(END)
    path.write_text(text[:start] + "\n" + preset_tables() + text[end:])


if __name__ == "__main__":
    write_readme_tables(sys.argv[1])
