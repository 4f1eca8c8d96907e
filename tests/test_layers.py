"""psrab's packages import only downward (DESIGN.md: robot <- bias <- envs <- learn <- run <- cli; ``integrations``
(the adapters of ``psrab.wrap``) beside ``envs``, ``scale`` beside ``run``, ``report`` above it), so no import cycle
can form between them; ``learn`` knows no MuJoCo."""

from __future__ import annotations

import ast
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / "src" / "psrab"
LEVELS = {
    "offscreen": 0,
    "robot": 1,
    "bias": 2,
    "envs": 3,
    "integrations": 3,
    "learn": 4,
    "run": 5,
    "scale": 5,
    "report": 6,
    "cli": 7,
}
"""Each package's level: a module may import from its own level or below (lazy imports in functions included)."""


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at any depth of its code."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def _package(module: str) -> str:
    return module.split(".")[1]


def test_every_package_imports_only_its_level_or_below() -> None:
    upward = []
    for path in SOURCE.rglob("*.py"):
        relative = path.relative_to(SOURCE)
        if relative.parts == ("__init__.py",):
            continue  # the package root registers the envs
        own = relative.parts[0].removesuffix(".py")
        assert own in LEVELS, f"{relative}: a new package needs a level in LEVELS (DESIGN.md's layout)"
        for module in _imports(path):
            if module.startswith("psrab.") and LEVELS[_package(module)] > LEVELS[own]:
                upward.append(f"{relative} imports {module}")
    assert not upward, "\n".join(upward)


def test_the_learners_know_no_mujoco() -> None:
    for path in (SOURCE / "learn").rglob("*.py"):
        assert not any(name.split(".")[0] == "mujoco" for name in _imports(path)), path
