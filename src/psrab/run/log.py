"""Run logging: ``metrics.csv`` (one row per validation), TensorBoard event files, a progress bar."""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path

from tqdm import tqdm


class MetricsLog:
    """Appends rows of named numbers to ``<run>/metrics.csv`` and to TensorBoard events.

    On resume, ``keep_until`` drops rows logged after the checkpoint being resumed (their work is
    redone), so every row appears exactly once.

    Args:
        run_dir: the run folder.
        step_key: the column that orders rows (e.g. ``episodes``).
        keep_until: keep only existing rows with ``step_key`` <= this (None: start a new file).
    """

    def __init__(self, run_dir: str | Path, step_key: str, keep_until: float | None = None):
        self.path = Path(run_dir) / "metrics.csv"
        self.step_key = step_key
        self.rows: list[dict[str, float]] = []
        if keep_until is not None and self.path.exists():
            with self.path.open(newline="") as file:
                self.rows = [
                    {k: float(v) for k, v in row.items()}
                    for row in csv.DictReader(file)
                    if float(row[step_key]) <= keep_until
                ]
        self._rewrite()
        from tensorboardX import SummaryWriter  # here, not at import: it loads torch when torch is installed

        self._writer = SummaryWriter(str(Path(run_dir) / "tensorboard"))

    def _rewrite(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        columns = list(self.rows[0]) if self.rows else []
        with self.path.open("w", newline="") as file:
            if columns:
                writer = csv.DictWriter(file, fieldnames=columns)
                writer.writeheader()
                writer.writerows(self.rows)

    def log(self, row: Mapping[str, float]) -> None:
        """Record one row (it must hold ``step_key``; all rows share the first row's columns)."""
        row = {key: float(value) for key, value in row.items()}
        if self.rows and list(row) != list(self.rows[0]):
            raise ValueError(f"metrics row columns {list(row)} differ from {list(self.rows[0])}")
        first = not self.rows
        self.rows.append(row)
        with self.path.open("a", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(row))
            if first:
                writer.writeheader()
            writer.writerow(row)
        for key, value in row.items():
            if key != self.step_key and math.isfinite(value):
                self._writer.add_scalar(key, value, int(row[self.step_key]))
        self._writer.flush()

    def close(self) -> None:
        self._writer.close()


def progress_bar(show: bool, total: int, initial: int, unit: str, description: str) -> tqdm:
    """A tqdm bar over ``total`` units of training, starting at ``initial`` (resumed runs); hidden unless ``show``."""
    return tqdm(
        total=total, initial=initial, unit=unit, desc=description, dynamic_ncols=True, smoothing=0.1, disable=not show
    )
