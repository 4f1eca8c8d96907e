"""Percentile bootstrap intervals for the three reports that were not regenerated, from their raw runs.

docs/results/reach, docs/results/reach/obstacle-64-64 and docs/results/pick-and-lift/cloning were written before
``psrab report`` took bootstrap intervals, and cannot be regenerated: their hand-flip (reach) and grasp-tilt and
cube-distance (pick-and-lift) tables replayed policies that were not kept. Their tables of final greedy episodes need
no replay: each run's ``final_episodes.npz`` holds its per-episode outcomes. This script recomputes each of those
tables' intervals exactly as ``psrab report`` does (:func:`psrab.report.conditions.per_seed`, then
:func:`psrab.report.stats.seed_estimate`) and writes them into the report's ``report.md`` and ``report.json``. It
checks that every recomputed mean equals the published one (the raw runs are the report's), matching each published
condition to the raw runs by those means, since today's labels differ from some of the published ones.

Of a replayed hand-flip table only the share flipped gets a new interval: the table lists each seed's share (k of
100 episodes, so exact at two decimals), and its bootstrap interval is computed from them. The median angles'
per-seed values were not kept, so their intervals stay the published Student-t ones, and the report says so.

    python3 scripts/bootstrap_old_reports.py           # rewrite the three reports
    python3 scripts/bootstrap_old_reports.py --check   # exit 1 when a report differs (tests/test_docs.py)
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from psrab.report.conditions import FINAL_COLUMNS, Run, load_runs, per_seed
from psrab.report.stats import INTERVAL_TEXT, Estimate, seed_estimate

RAW = Path("docs/results/raw")
REPORTS = {
    Path("docs/results/reach"): ["fig2-reach", "fig6-obstacle", "shaping-reach", "log-loss-reach"],
    Path("docs/results/reach/obstacle-64-64"): ["fig6-obstacle-64-64"],
    Path("docs/results/pick-and-lift/cloning"): [
        "fig2-pick-and-lift-cloning",
        "pick-and-lift-alpha",
        "pick-and-lift-cap",
    ],
}
"""Each report's folder and the raw folders (under :data:`RAW`) of its runs."""
SCRIPT = "scripts/bootstrap_old_reports.py"

PUBLISHED_NOTE = (
    "Not regenerated (its hand-flip and grasp-tilt tables replayed policies that were not kept), so its intervals "
    "are the Student-t ones of the report as published; `psrab report` now names the raw folders itself."
)
NOTE = (
    "Not regenerated: its hand-flip (reach) or grasp-tilt and cube-distance (pick-and-lift) tables replayed policies "
    "that were not kept, so they are the report's as published. The intervals of its tables of final greedy episodes "
    f"are recomputed from the raw runs' stored final episodes by `{SCRIPT}`, as `psrab report` computes them "
    "(percentile bootstrap over seeds); their means and every other number are as published. A hand-flip table's "
    "share flipped also gets a bootstrap interval, from the per-seed shares it lists; its median angle keeps the "
    "published Student-t interval (the per-seed medians were not kept)."
)
PUBLISHED_FINAL_INTERVAL = "[95% Student-t interval, n - 1 degrees of freedom]"
FINAL_INTERVAL = f"[{INTERVAL_TEXT}; recomputed from the raw runs by `{SCRIPT}`]"
PUBLISHED_FLIP_INTERVAL = "seed means [95% t interval], then the per-seed values"
FLIP_INTERVAL = (
    "seed means [share: 95% percentile bootstrap interval over the per-seed shares listed, recomputed by "
    f"`{SCRIPT}`; median angle: 95% Student-t interval as published], then the per-seed values"
)

SECTION = re.compile(r"^## (\S+) on (\S+)$")
FINAL_HEADER = "| condition | L1 penalty |"
FLIP_HEADER = "| condition | n seeds | share flipped | per seed |"


def sections(runs: list[Run]) -> dict[str, dict[str, list[Run]]]:
    """The runs by report section (``td3/reach``) and condition label, each condition's runs by seed."""
    grouped: dict[str, dict[str, list[Run]]] = defaultdict(lambda: defaultdict(list))
    for run in sorted(runs, key=lambda r: r.config.seed):
        grouped[f"{run.config.algorithm}/{run.config.task}"][run.condition].append(run)
    return grouped


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)


def estimates(published: dict[str, Any], conditions: dict[str, list[Run]], where: str) -> dict[str, Estimate]:
    """The final-table estimates of the one raw condition whose per-seed means reproduce the published row.

    Raises:
        ValueError: when no raw condition, or more than one, has the published means (``where`` names the row).
    """
    found = []
    for members in conditions.values():
        new = {name: seed_estimate(per_seed(members, key)) for name, key in FINAL_COLUMNS}
        if all(_same(new[name].mean, published[name]["mean"]) for name, _ in FINAL_COLUMNS):
            found.append(new)
    if len(found) != 1:
        raise ValueError(f"{where}: {len(found)} raw conditions have the published means, expected exactly 1")
    return found[0]


def updated_json(report: dict[str, Any], grouped: dict[str, dict[str, list[Run]]], folder: Path) -> dict[str, Any]:
    """``report.json`` with every published final-table estimate replaced by its recomputation."""
    out = json.loads(json.dumps(report))
    for section, rows in out.items():
        if section not in grouped:
            continue  # a key of measures without a section (grasp_tilt_deg)
        for label, row in rows.items():
            new = estimates(row, grouped[section], f"{folder}: {section}, {label}")
            row.update({name: vars(new[name]) for name, _ in FINAL_COLUMNS})
    return out


def _cells(line: str) -> list[str]:
    return [cell.strip() for cell in line.strip().strip("|").split("|")]


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _replace(cell: str, estimate: Estimate, where: str) -> str:
    """``estimate`` as a table cell, after checking that its mean is the published cell's."""
    text = str(estimate)
    if text.split(" [")[0] != cell.split(" [")[0]:
        raise ValueError(f"{where}: recomputed {text}, published {cell}")
    return text


def updated_markdown(text: str, report: dict[str, Any], folder: Path) -> str:
    """``report.md`` with the final tables' estimates from ``report`` (the updated JSON), the hand-flip shares'
    intervals from their per-seed shares, and the notes that say which numbers are recomputed."""
    text = text.replace(PUBLISHED_NOTE, NOTE).replace(PUBLISHED_FINAL_INTERVAL, FINAL_INTERVAL)
    text = text.replace(PUBLISHED_FLIP_INTERVAL, FLIP_INTERVAL)
    lines, section, header = [], "", None
    for line in text.splitlines():
        if match := SECTION.match(line):
            section = f"{match[1].lower()}/{match[2]}"
        if not line.startswith("|"):
            header = None
        elif header is None:
            header = _cells(line)
        elif not set(line) <= set("|-"):
            cells = _cells(line)
            where = f"{folder}/report.md, {section}, {cells[0]}"
            if header[:2] == _cells(FINAL_HEADER):
                row = report[section][cells[0]]
                for name, _ in FINAL_COLUMNS:
                    column = header.index(name)
                    cells[column] = _replace(cells[column], Estimate(**row[name]), f"{where}, {name}")
                line = _row(cells)
            elif header[:4] == _cells(FLIP_HEADER):
                shares = np.array([float(value) for value in cells[3].split(",")])
                cells[2] = _replace(cells[2], seed_estimate(shares), f"{where}, share flipped")
                line = _row(cells)
        lines.append(line)
    return "\n".join(lines) + "\n"


def rewritten(folder: Path) -> dict[Path, str]:
    """The new contents of the report's ``report.json`` and ``report.md``."""
    grouped = sections(load_runs([RAW / name for name in REPORTS[folder]]))
    report = updated_json(json.loads((folder / "report.json").read_text()), grouped, folder)
    markdown = updated_markdown((folder / "report.md").read_text(), report, folder)
    return {folder / "report.json": json.dumps(report, indent=2), folder / "report.md": markdown}


def main(argv: list[str]) -> int:
    if argv not in ([], ["--check"]):
        print(f"usage: python3 {SCRIPT} [--check], got {argv}", file=sys.stderr)
        return 2
    stale = []
    for folder in REPORTS:
        for path, content in rewritten(folder).items():
            if path.read_text() != content:
                stale.append(path)
                if not argv:
                    path.write_text(content)
    if argv and stale:
        print(f"stale: {', '.join(map(str, stale))}; rewrite them: python3 {SCRIPT}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
