"""The README's library statements that need robosuite or Gymnasium-Robotics run as written, each in its package's
venv (.ci/run), and its train template's robosuite task is accepted by psrab there; the others run in
tests/test_readme_lines.py."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from tests.test_readme_lines import EXTRAS, PACKAGES, library_statements, run_statements, template_accepts


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_the_statements_that_need_the_package_run_as_written(package):
    if importlib.util.find_spec(package) is None:
        pytest.skip(f"{package} is tested in its own venv: pip install -e '.[{EXTRAS[package]}]'")
    expected = [
        s.source for s in library_statements() if s.block == 1 and s.needs == package and s.source[:6] == "env = "
    ]
    built = run_statements(package)
    assert [statement.source for statement, _ in built] == expected and expected
    for statement, info in built:
        if statement.source.startswith("env = psrab.wrap("):
            assert np.all(np.isfinite(info["bias"])) and np.isfinite(info["l1"]), statement.source
        else:  # psrab's own env on a published arm: no bias asked for
            assert "bias" not in info and "is_success" in info, statement.source


def test_the_train_templates_robosuite_task_is_accepted_by_psrab():
    pytest.importorskip("robosuite", reason="robosuite is tested in its own venv: pip install -e '.[robosuite]'")
    accepted = template_accepts(robosuite=True)
    tasks = [choice for choice in accepted if choice.startswith("robosuite:")]
    assert tasks and all(accepted[task] for task in tasks), accepted
