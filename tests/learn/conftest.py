"""Test setup for the learners: make ``psrab`` importable from the source tree when not installed."""

from __future__ import annotations

import sys
from pathlib import Path

try:
    import psrab  # noqa: F401
except ImportError:  # running from a checkout without `pip install -e .`
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "src"))
