"""psrab's packages import only downward (docs/guide.md's layout: robot <- bias <- envs <- learn <- run <- cli;
``integrations`` (the adapters of ``psrab.wrap``) beside ``envs``, ``scale`` beside ``run``, ``report`` above it), so
no import cycle can form between them; nor does any file import itself round a circle of files (``a`` imports
``b``, ``b`` imports ``a``); ``learn`` knows no MuJoCo."""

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


def _import_statements(path: Path) -> list[tuple[str, tuple[str, ...]]]:
    """Every import of ``path``, at any depth of its code (in functions, under ``if TYPE_CHECKING:``): (module,
    names) for ``from module import names``, (module, ()) for ``import module``."""
    statements: list[tuple[str, tuple[str, ...]]] = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            statements.append((node.module, tuple(alias.name for alias in node.names)))
        elif isinstance(node, ast.Import):
            statements.extend((alias.name, ()) for alias in node.names)
    return statements


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports, at any depth of its code."""
    return {module for module, _ in _import_statements(path)}


def _module_files() -> dict[str, Path]:
    """Every psrab module by its dotted name (a package by its ``__init__.py``)."""
    files = {}
    for path in SOURCE.rglob("*.py"):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        files[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return files


def _file_imports(modules: set[str]) -> dict[str, set[str]]:
    """Per psrab module, the psrab modules its file imports: ``from a.b import c`` imports ``a.b.c`` where that is a
    module of its own, else ``a.b``."""
    graph = {}
    for module, path in _module_files().items():
        graph[module] = set()
        for imported, names in _import_statements(path):
            targets = [f"{imported}.{name}" for name in names if f"{imported}.{name}" in modules] or [imported]
            graph[module].update(target for target in targets if target in modules and target != module)
    return graph


def _import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The circles of ``graph`` (module -> the modules it imports): one per strongly connected set of two or more
    modules (Tarjan's algorithm), the shortest circle from its first module by name back to it."""
    order: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[set[str]] = []

    def visit(module: str) -> None:
        order[module] = low[module] = len(order)
        stack.append(module)
        for other in sorted(graph[module]):
            if other not in order:
                visit(other)
                low[module] = min(low[module], low[other])
            elif other in stack:
                low[module] = min(low[module], order[other])
        if low[module] == order[module]:
            group = {stack.pop()}
            while module not in group:
                group.add(stack.pop())
            groups.append(group)

    for module in sorted(graph):
        if module not in order:
            visit(module)
    return [_shortest_circle(graph, group) for group in sorted((g for g in groups if len(g) > 1), key=min)]


def _shortest_circle(graph: dict[str, set[str]], group: set[str]) -> list[str]:
    """The shortest circle within ``group`` (strongly connected) from its first module by name back to it, by
    breadth-first search."""
    start = min(group)
    previous: dict[str, str] = {}
    frontier = [start]
    while True:
        following = []
        for module in frontier:
            for other in sorted(graph[module] & group):
                if other == start:
                    path = [module]
                    while path[-1] != start:
                        path.append(previous[path[-1]])
                    return [*reversed(path), start]
                if other not in previous:
                    previous[other] = module
                    following.append(other)
        frontier = following


def _package(module: str) -> str:
    return module.split(".")[1]


def test_every_package_imports_only_its_level_or_below() -> None:
    upward = []
    for path in SOURCE.rglob("*.py"):
        relative = path.relative_to(SOURCE)
        if relative.parts == ("__init__.py",):
            continue  # the package root registers the envs
        own = relative.parts[0].removesuffix(".py")
        assert own in LEVELS, f"{relative}: a new package needs a level in LEVELS (docs/guide.md's layout)"
        for module in _imports(path):
            if module.startswith("psrab.") and LEVELS[_package(module)] > LEVELS[own]:
                upward.append(f"{relative} imports {module}")
    assert not upward, "\n".join(upward)


def test_the_learners_know_no_mujoco() -> None:
    for path in (SOURCE / "learn").rglob("*.py"):
        assert not any(name.split(".")[0] == "mujoco" for name in _imports(path)), path


def test_no_file_imports_itself_round_a_circle() -> None:
    """Imports at any depth count, those under ``if TYPE_CHECKING:`` too: a circle of files is one design however
    late each import runs."""
    modules = set(_module_files())
    cycles = _import_cycles(_file_imports(modules))
    assert not cycles, "import circles:\n" + "\n".join(" -> ".join(cycle) for cycle in cycles)


def test_the_circle_finder_reports_every_circle_and_its_shortest_path() -> None:
    graph = {
        "a": {"b"},
        "b": {"c", "a"},
        "c": {"a"},
        "d": {"e"},
        "e": {"f"},
        "f": {"d", "g"},
        "g": set(),
        "h": {"a"},
    }
    assert _import_cycles(graph) == [["a", "b", "a"], ["d", "e", "f", "d"]]
    assert _import_cycles({"a": {"b"}, "b": set()}) == []
