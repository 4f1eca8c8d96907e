"""``psrab report``: one markdown report with figures from the runs of one or more experiments, in two steps.

1. :func:`psrab.report.summary.summarise`: every number and curve the report shows, from the runs' stored files
   (``metrics.csv``, ``final_episodes.npz``, ``final_measures.npz``; nothing is simulated), written as
   ``report.json``.
2. :func:`psrab.report.render.render`: ``report.md`` and its figures from that JSON alone (the filmstrips and the
   side-by-side video replay the policies of the runs it names).

For every (algorithm, task) the report draws the paper's Fig. 2 layout, tabulates the final greedy evaluation of
each condition (intervals over seeds, each biased or shaped condition tested against the plain agent), the L1
optimality gap, the hand flip (reach) or the grasp tilt and cube distances (pick-and-lift), and plots the
success-vs-L1 trade-off where a spec sweeps the L1 penalty. Runs are grouped into conditions by
:mod:`psrab.report.conditions`.
"""

from __future__ import annotations

import json
from pathlib import Path

from psrab.report.conditions import load_runs
from psrab.report.render import render
from psrab.report.summary import summarise

SUMMARY_FILE = "report.json"


def write_report(experiment_dirs: list[Path], out_dir: Path, filmstrip_episodes: bool = True) -> Path:
    """Write ``out_dir/report.json``, then ``report.md`` and the figures from it; return the report's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(load_runs(experiment_dirs), experiment_dirs)
    (out_dir / SUMMARY_FILE).write_text(json.dumps(summary, indent=2))
    return render_report(out_dir / SUMMARY_FILE, out_dir, filmstrip_episodes)


def render_report(summary_path: Path, out_dir: Path, filmstrip_episodes: bool = True) -> Path:
    """Write ``out_dir/report.md`` and the figures from a ``report.json`` alone; return the report's path."""
    return render(json.loads(Path(summary_path).read_text()), out_dir, filmstrip_episodes)
