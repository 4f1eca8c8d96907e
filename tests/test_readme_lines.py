"""Every statement of the README's library section runs as written, in the interpreter it needs: the ones that use
robosuite or Gymnasium-Robotics in those packages' venvs (tests/integrations/test_readme_lines.py, parametrized over
``PACKAGES``), every other one here. Each env a statement builds is reset and stepped once at zero action.

The section's second block continues its first (it uses the first's ``gym`` and ``psrab``): each run executes the
imports of both blocks that need no third-party package, then the statements of the second block its interpreter
takes, in the README's order. The first block as a whole runs in tests/test_readme.py.

Its shell lines for the command: every alternative of the ``psrab train {td3,es} {reach,...}`` template is accepted
by psrab (``psrab config show``, which checks a run's config as ``psrab train`` does, without training) in some
combination of the others, the robosuite task in robosuite's venv; the inline ``psrab config show`` line and ``--bias.``
options run as written; ``psrab experiment``'s spec resolves and names the folder ``psrab report`` reads. (The quick
path's commands run in tests/test_readme.py; ``psrab experiment`` itself is days of training: not run.)"""

from __future__ import annotations

import ast
import contextlib
import io
import itertools
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

README = (Path(__file__).parents[1] / "README.md").read_text()
SECTION = "## Use it as a library"
PACKAGES = {
    "robosuite": ("robosuite", "published_arm"),
    "gymnasium_robotics": ("gymnasium_robotics", "FrankaKitchen"),
}
"""A third-party package -> the words of a statement that needs it (``published_arm`` reads robosuite's MJCFs)."""
EXTRAS = {"robosuite": "robosuite", "gymnasium_robotics": "kitchen"}
"""A package of ``PACKAGES`` -> psrab's extra that installs it."""


@dataclass(frozen=True)
class Statement:
    """One statement of the README: its source, the README line it starts on (1-based), the block it is in (0 or 1),
    and the third-party package it needs (a key of ``PACKAGES``, or None: psrab's own dependencies)."""

    source: str
    line: int
    block: int
    needs: str | None

    @property
    def is_import(self) -> bool:
        return isinstance(ast.parse(self.source).body[0], ast.Import | ast.ImportFrom)


def _needs(source: str) -> str | None:
    """The package of ``PACKAGES`` whose words ``source`` uses; a statement using two is refused."""
    found = [package for package, words in PACKAGES.items() if any(word in source for word in words)]
    if len(found) > 1:
        raise ValueError(f"a README statement needs both {found}: {source!r}; split it")
    return found[0] if found else None


def library_statements(readme: str = README) -> list[Statement]:
    """The statements of the python blocks of ``readme``'s library section, in order (a line ``a; b`` gives two)."""
    start = readme.index(SECTION)
    section = readme[start : readme.index("\n## ", start + len(SECTION))]
    first_line = readme[:start].count("\n") + 1
    statements, offset, block = [], 0, 0
    parts = section.split("```")
    for index in range(1, len(parts), 2):
        offset = section.index("```" + parts[index], offset)
        if parts[index].startswith("python\n"):
            code = parts[index][len("python\n") :]
            block_line = first_line + section[:offset].count("\n") + 1
            for node in ast.parse(code).body:
                source = ast.get_source_segment(code, node)
                statements.append(Statement(str(source), block_line + node.lineno - 1, block, _needs(str(source))))
            block += 1
        offset += len(parts[index])
    return statements


def run_statements(package: str | None, readme: str = README) -> list[tuple[Statement, object]]:
    """Run, in one namespace, the imports of ``readme``'s library section that need no third-party package, then
    its second block's statements that need ``package`` (None: none); each env a statement assigns to ``env`` is reset
    (seed 0), stepped once at zero action and closed. Returns each run statement of the second block that built an
    env, with the step's info."""
    namespace: dict = {}
    built = []
    for statement in library_statements(readme):
        takes = statement.needs == package if statement.block == 1 else False
        if not (takes or (statement.needs is None and statement.is_import)):
            continue
        exec(compile(statement.source, f"README.md:{statement.line}", "exec"), namespace)
        if statement.block == 1 and statement.source.startswith("env = "):
            env = namespace.pop("env")
            try:
                env.reset(seed=0)
                info = env.step(np.zeros(env.action_space.shape, env.action_space.dtype))[4]
            finally:
                env.close()
            built.append((statement, info))
    return built


def test_the_statements_are_found_and_each_is_run_where_its_package_is() -> None:
    statements = library_statements()
    second = [statement for statement in statements if statement.block == 1]
    assert statements[0].source == "import gymnasium as gym" and statements[0].block == 0
    assert README.splitlines()[second[0].line - 1].startswith(second[0].source)
    by_package = {package: [s.source for s in second if s.needs == package] for package in (None, *PACKAGES)}
    assert any("robosuite.make(" in source for source in by_package["robosuite"])
    assert any('published_arm("kinova3")' in source for source in by_package["robosuite"])
    assert any("FrankaKitchen-v1" in source for source in by_package["gymnasium_robotics"])
    assert sum("Pusher-v5" in source for source in by_package[None]) == 2
    with pytest.raises(ValueError, match="needs both"):
        _needs('psrab.wrap(gym.make("FrankaKitchen-v1"), arm=published_arm("sawyer"))')


def test_the_statements_that_need_no_third_party_package_run_as_written() -> None:
    built = run_statements(None)
    assert [statement.source.count("Pusher-v5") for statement, _ in built] == [1, 1]
    for statement, info in built:
        assert np.all(np.isfinite(info["bias"])) and np.isfinite(info["l1"]), statement.source


def _psrab(argv: list[str]) -> str | None:
    """The output of ``psrab *argv`` in this process, or None where psrab refuses it (its error on stderr)."""
    from psrab.cli import main

    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            main(argv)
    except SystemExit as exit_:
        return out.getvalue() if exit_.code == 0 else None
    return out.getvalue()


def train_template(readme: str = README) -> tuple[list[list[str]], list[str]]:
    """The README's ``psrab train {td3,es} ...`` template: its slots after ``psrab train`` (each the alternatives of a
    ``{a,b,...}``, ``...`` left out, ``N`` as 0, a literal word as itself) and its bracketed options (``...`` left
    out)."""
    (line,) = [line for line in readme.replace("\\\n", " ").splitlines() if line.startswith("psrab train {")]
    command = line.split("  # ")[0]
    (optional,) = re.findall(r"\[([^\]]*)\]", command)
    slots = []
    for word in re.sub(r"\[[^\]]*\]", "", command).split()[2:]:
        if word.startswith("{"):
            slots.append([choice for choice in word.strip("{}").split(",") if choice != "..."])
        else:
            slots.append(["0" if word == "N" else word])
    return slots, [word for word in optional.split() if word != "..."]


def template_accepts(robosuite: bool, readme: str = README) -> dict[str, bool]:
    """Each alternative of the train template's slots and its bracketed options -> whether psrab accepts it in some
    combination of the other slots (with or without the options), over the combinations with the robosuite task
    (``robosuite``) or without it, in ``readme``."""
    slots, optional = train_template(readme)
    accepted = {choice: False for slot in slots for choice in slot if len(slot) > 1} | {" ".join(optional): False}
    for words in itertools.product(*slots):
        if any(word.startswith("robosuite:") for word in words) != robosuite:
            continue
        for extra in ([], optional):
            if _psrab(["config", "show", *words, *extra]) is not None:
                for word in [*words, " ".join(extra)]:
                    if word in accepted:
                        accepted[word] = True
    return accepted


def test_the_train_templates_every_alternative_is_accepted_by_psrab() -> None:
    slots, optional = train_template()
    assert (
        slots[0] == ["td3", "es"]
        and "Pusher-v5" in slots[1]
        and optional == ["--robot", "iiwa14", "--td3.tau", "0.001"]
    )
    accepted = template_accepts(robosuite=False)
    refused = [choice for choice, ok in accepted.items() if not ok and not choice.startswith("robosuite:")]
    assert not refused, f"psrab accepts no combination of the README's train template with {refused}"
    assert _psrab(["train", "td3", "reach", "--help"]), "the template's comment: psrab train td3 reach --help"


def test_the_inline_config_lines_run_as_written() -> None:
    text = re.sub(r"```.*?```", "", README, flags=re.DOTALL)
    (show,) = re.findall(r"`(psrab config show [^`]*)`", text)
    assert "td3.gamma" in _psrab(show.split()[1:]) and "--explain" in show
    options = re.findall(r"`(--bias\.[^`]*)`", text)
    assert len(options) == 3
    for option in options:
        assert _psrab(["config", "show", "td3", "pick-and-lift", "--bias", "reference", *option.split()]), option


def test_the_experiment_line_names_a_spec_whose_folder_the_report_line_reads() -> None:
    experiment, report = [
        line.split("  #")[0].split()
        for line in README.splitlines()
        if line.startswith(("psrab experiment", "psrab report e"))
    ]
    spec = Path(__file__).parents[1] / experiment[2]
    assert _psrab(["config", "show", "--spec", str(spec)])
    name = re.search(r'^name = "([^"]+)"', spec.read_text(), flags=re.MULTILINE)
    assert name and report[2] == f"experiments/{name.group(1)}"
