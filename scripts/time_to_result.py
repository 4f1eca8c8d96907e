"""The tables of docs/results/td3-time-to-result.md, computed from the raw runs' config.json and metrics.csv.

Each table lists, per run: what its settings change from the table's baseline run, the seed, the milliseconds of
training per env step (the run's ``wall_time_s`` at its last row over its env steps: validation is not counted),
the training time and env steps at which validation success first reached 0.5 and 0.9, the best and the last
validation success, and the last validation's L1 and table-contact rate.

    python3 scripts/time_to_result.py           # rewrite the tables between the doc's markers
    python3 scripts/time_to_result.py --check   # exit 1 when the doc's tables differ (tests/test_docs.py)
"""

from __future__ import annotations

import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

RAW = Path("docs/results/raw/td3-time-to-result")
DOC = Path("docs/results/td3-time-to-result.md")
TABLES: dict[str, tuple[str, list[str]]] = {
    "round-1": (
        "base-s0",
        [
            "base-s0",
            "r05-s0",
            "r025-s0",
            "h128-s0",
            "h128-b256-s0",
            "h64-s0",
            "h64-3200-s0",
            "h64-eps02-s0",
            "h64-b256-s0",
            "h64-b256-s1",
            "h64-b256-s2",
            "h64-b256-eps02-s0",
            "none-s0",
        ],
    ),
    "round-2": (
        "base-s0",
        [
            "g95-s0",
            "w1000-s0",
            "n02-s0",
            "g95w1000-s0",
            "h128g95w1k-s0",
            "h128g95w1k-s1",
            "h64b256g95w1k-s1",
            "h64b256g95w1k-s2",
        ],
    ),
    "chosen": (
        "base-s0",
        [
            *(f"new-ref-alone-s{seed}" for seed in range(5)),
            *(f"new-none-alone-s{seed}" for seed in range(3)),
            "readme-ref-s0",
            "readme-none-s0",
            "iiwa-new-ref-s0",
        ],
    ),
    "reach-obstacle": ("base-s0", ["obst-new-none-s0", "obst-new-none-s1", "obst-new-obst-s0", "obst-new-obst-s1"]),
    "pick-and-lift": (
        "pnl-h128b256-s0",
        [
            "pnl-h128b256-s0",
            "pnl-h64b256-s0",
            "pnl-h64b256-ref-s1",
            "pnl-h64b256-ref-s2",
            "pnl-h64b256-none-s0",
            "pnl-h64b256-none-s1",
            "pnl-h64b256-none-s2",
        ],
    ),
}
"""Each table: its baseline run (what the "settings" column is relative to) and its runs, in order."""
IGNORED = {"run_name", "runs_dir", "nthread", "seed", "total_episodes", "validation.interval_episodes"}
"""Fields that do not change what a run learns per step (or are columns of their own)."""
HEADER = (
    "| run | settings that differ from the baseline | seed | ms of training per env step | first validation >= 0.5 "
    "| first validation >= 0.9 | best validation | last validation | last L1 | last table contact "
    "| last obstacle contact |\n"
    "|---|---|---:|---:|---|---|---:|---|---:|---:|---:|"
)


def flat(config: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A config.json's fields as ``section.field`` keys."""
    out: dict[str, Any] = {}
    for key, value in config.items():
        out.update(flat(value, f"{prefix}{key}.") if isinstance(value, dict) else {f"{prefix}{key}": value})
    return out


def describe(field: str, value: Any) -> str:
    """One changed setting in words."""
    if field == "td3.hidden_sizes":
        return "-".join(str(size) for size in value)
    names = {
        "td3.batch_size": "batch",
        "td3.gamma": "gamma",
        "td3.warmup_steps": "warm-up steps",
        "bias.objective": "bias",
        "td3.updates_per_transition": "r",
    }
    return f"{names.get(field, field)} {value}"


def differences(config: dict[str, Any], baseline: dict[str, Any]) -> str:
    """The settings of ``config`` that differ from ``baseline`` (fields new since the baseline at their default
    value 1.0 for the replay ratio are not differences)."""
    changed = [
        describe(field, value)
        for field, value in flat(config).items()
        if field not in IGNORED
        and value != baseline.get(field)
        and not (field == "td3.updates_per_transition" and field not in baseline and value == 1.0)
    ]
    return ", ".join(changed) or "none"


def first_reaching(rows: list[dict[str, float]], level: float) -> str:
    """Training time and env steps of the first validation with success >= ``level``."""
    for row in rows:
        if row["val_success_rate"] >= level:
            return f"{row['wall_time_s']:.0f} s ({row['env_steps'] / 1000:.1f}k)"
    return "never"


def row(run: str, baseline: dict[str, Any]) -> str:
    """One run's table row."""
    config = json.loads((RAW / run / "config.json").read_text())
    with (RAW / run / "metrics.csv").open() as file:
        rows = [{key: float(value) for key, value in line.items()} for line in csv.DictReader(file)]
    last = rows[-1]
    cells = [
        run,
        differences(config, baseline),
        str(config["seed"]),
        f"{1000 * last['wall_time_s'] / last['env_steps']:.2f}",
        first_reaching(rows, 0.5),
        first_reaching(rows, 0.9),
        f"{max(r['val_success_rate'] for r in rows):.2f}",
        f"{last['val_success_rate']:.2f} at {last['env_steps'] / 1000:.0f}k",
        f"{last['val_l1']:.2f}",
        f"{last['val_table_contact_rate']:.2f}",
        "-" if math.isnan(last["val_obstacle_contact_rate"]) else f"{last['val_obstacle_contact_rate']:.2f}",
    ]
    return "| " + " | ".join(cells) + " |"


def table(name: str) -> str:
    """The markdown table called ``name``."""
    baseline_run, runs = TABLES[name]
    baseline = flat(json.loads((RAW / baseline_run / "config.json").read_text()))
    return "\n".join([f"Baseline: `{baseline_run}`.", "", HEADER, *(row(run, baseline) for run in runs)])


def with_tables(text: str) -> str:
    """``text`` with every ``<!-- table NAME -->`` ... ``<!-- end table -->`` block filled in anew."""
    for name in TABLES:
        start, end = f"<!-- table {name} -->", "<!-- end table -->"
        before, found, rest = text.partition(start)
        if not found:
            raise ValueError(f"{DOC} has no {start} marker")
        _, _, after = rest.partition(end)
        text = f"{before}{start}\n{table(name)}\n{end}{after}"
    return text


if __name__ == "__main__":
    current = DOC.read_text()
    updated = with_tables(current)
    if "--check" in sys.argv[1:]:
        sys.exit(0 if updated == current else f"{DOC}'s tables differ from its raw runs: run {sys.argv[0]}")
    DOC.write_text(updated)
