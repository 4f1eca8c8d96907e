"""Checkpoints as plain ``.npz`` files: arrays plus a JSON header, never pickle.

A checkpoint from someone else must not run code, so it is loaded with ``allow_pickle=False``; the
header (algorithm, task, network shapes, counters) travels as a JSON string inside the archive.
Writes go to a temporary file in the same folder, are flushed to disk, then renamed over the old
checkpoint, so a crash mid-write leaves the previous good checkpoint in place. Loading checks the
archive's integrity (zip CRCs) and that the header matches what the caller expects.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

HEADER_KEY = "__header__"
FORMAT_VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, corrupt, truncated, or made for another run."""


def save_checkpoint(path: str | Path, arrays: Mapping[str, np.ndarray], header: Mapping[str, Any]) -> None:
    """Atomically write ``arrays`` and the JSON-serialisable ``header`` to ``path`` (an .npz file)."""
    path = Path(path)
    if HEADER_KEY in arrays:
        raise ValueError(f"array name {HEADER_KEY!r} is reserved")
    document = json.dumps({"format_version": FORMAT_VERSION, **header}, sort_keys=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(descriptor, "wb") as file:
            np.savez(file, **{HEADER_KEY: np.array(document)}, **{k: np.asarray(v) for k, v in arrays.items()})
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def load_checkpoint(
    path: str | Path, expect: Mapping[str, Any] | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a checkpoint: its arrays and header, after checking integrity and ``expect``.

    Args:
        path: the .npz file.
        expect: header entries that must match (e.g. ``{"algorithm": "td3", "task": "reach"}``).
    Raises:
        CheckpointError: naming the file and what is wrong with it.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
        raise CheckpointError(f"checkpoint {path} is corrupt or truncated ({error})") from error
    if HEADER_KEY not in arrays:
        raise CheckpointError(f"checkpoint {path} has no header: not a psrab checkpoint")
    header = json.loads(str(arrays.pop(HEADER_KEY)))
    if header.get("format_version") != FORMAT_VERSION:
        raise CheckpointError(
            f"checkpoint {path} has format version {header.get('format_version')}, expected {FORMAT_VERSION}"
        )
    for key, value in (expect or {}).items():
        if _jsonable(value) != header.get(key):
            raise CheckpointError(
                f"checkpoint {path} was made for {key} = {header.get(key)!r}, but this run has {key} = {value!r}"
            )
    return arrays, header


def _jsonable(value: Any) -> Any:
    return json.loads(json.dumps(value))
