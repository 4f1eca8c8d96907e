"""The docs: generated tables match the raw runs they are computed from, links resolve inside the repository, no
file points outside it, and every published interval of a rate lies in [0, 1]."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

from psrab.learn.metrics import METRICS

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
"""The markdown a user of a clone reads: the README and every page under docs/."""
LINK = re.compile(r"\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
"""An inline markdown link or image, ``[text](target "title")``: group 1 is the target."""
CODE = re.compile(r"```.*?```|`[^`\n]*`", re.DOTALL)
"""Fenced code blocks and inline code spans, where brackets are code, not links."""


def _relative_links(page: Path) -> list[str]:
    """The targets of the page's links that are neither URLs (``scheme:``) nor anchors on the page itself."""
    targets = LINK.findall(CODE.sub("", page.read_text()))
    return [target for target in targets if not re.match(r"[A-Za-z][A-Za-z0-9+.-]*:|#", target)]


def test_the_link_finder_sees_links_and_images_outside_code() -> None:
    text = "See [a](b/c.md#x), ![i](p.png) and [u](https://e.org); `[no](code.md)`\n```\n[no](block.md)\n```\n"
    assert LINK.findall(CODE.sub("", text)) == ["b/c.md#x", "p.png", "https://e.org"]


@pytest.mark.parametrize("page", PAGES, ids=lambda page: str(page.relative_to(ROOT)))
def test_every_relative_link_resolves_to_a_file_inside_the_repository(page: Path) -> None:
    broken = []
    for target in _relative_links(page):
        path = (page.parent / target.split("#")[0]).resolve()
        if not (path.is_relative_to(ROOT) and path.exists()):
            broken.append(target)
    assert not broken, f"{page.relative_to(ROOT)} links to what a clone does not have: {broken}"


SOURCES = ["README.md", "pyproject.toml", "docs", "src", "scripts", "benchmarks", "configs"]
TEXT_SUFFIXES = {".md", ".py", ".xml", ".toml", ".txt", ".json", ".csv", ".cfg", ".yaml", ".yml"}
OUTSIDE = ["shared/", *(f"{name}.md" for name in ("METHOD", "FRANKA", "DESIGN"))]
"""Names of a folder and of notes that exist on the developers' machines only, never in a clone."""


def _text_files() -> list[Path]:
    files = []
    for name in SOURCES:
        top = ROOT / name
        for path in [top] if top.is_file() else sorted(top.rglob("*")):
            built = any(part == "__pycache__" or part.endswith(".egg-info") for part in path.parts)
            if path.is_file() and path.suffix in TEXT_SUFFIXES and not built:
                files.append(path)
    return files


def test_no_file_of_the_repository_names_what_lies_outside_it() -> None:
    files = _text_files()
    assert ROOT / "docs" / "method.md" in files and ROOT / "src" / "psrab" / "robot" / "panda.xml" in files
    found = [
        f"{path.relative_to(ROOT)}: {name}"
        for path in files
        for name in OUTSIDE
        if name in path.read_text(errors="replace")
    ]
    assert not found, found


RATE_COLUMNS = {entry.label for entry in METRICS if entry.is_rate} | {"share flipped"}
"""Table headings whose cells are rates (shares of episodes): the report's rate metrics and the hand flip's share."""
INTERVAL = re.compile(r"(-?\d+(?:\.\d+)?) \[(-?\d+(?:\.\d+)?), (-?\d+(?:\.\d+)?)\]")
"""``mean [low, high]``, as the reports print an estimate."""


def _rate_intervals(page: Path) -> list[tuple[int, str, str]]:
    """(line number, heading, cell) of every interval in a rate column of the page's tables."""
    found, header = [], None
    for number, line in enumerate(page.read_text().splitlines(), 1):
        if not line.startswith("|"):
            header = None
            continue
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            continue
        found += [
            (number, heading, cell)
            for heading, cell in zip(header, cells, strict=False)
            if heading in RATE_COLUMNS and INTERVAL.search(cell)
        ]
    return found


REPORTS = sorted((ROOT / "docs" / "results").rglob("report.md"))


def test_the_reports_hold_rate_intervals() -> None:
    assert len(REPORTS) >= 10
    reach = _rate_intervals(ROOT / "docs" / "results" / "reach" / "report.md")
    assert {heading for _, heading, _ in reach} == RATE_COLUMNS - {"grasp"}


@pytest.mark.parametrize("page", REPORTS, ids=lambda page: str(page.parent.relative_to(ROOT)))
def test_every_published_interval_of_a_rate_lies_within_0_and_1(page: Path) -> None:
    outside = [
        f"line {number}, {heading}: {cell}"
        for number, heading, cell in _rate_intervals(page)
        for low, high in [map(float, INTERVAL.search(cell).groups()[1:])]
        if not 0.0 <= low <= high <= 1.0
    ]
    assert not outside, outside


def _check(script: str) -> None:
    result = subprocess.run([sys.executable, script, "--check"], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_time_to_result_tables_match_their_raw_runs() -> None:
    _check("scripts/time_to_result.py")


def test_the_old_reports_intervals_are_the_bootstrap_ones_of_their_raw_runs() -> None:
    _check("scripts/bootstrap_old_reports.py")
