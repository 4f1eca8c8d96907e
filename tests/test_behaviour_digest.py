"""scripts/behaviour_digest.py: what its digests see and ignore, refused cases, and --out/--check."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from psrab.envs.factory import make_arm_env

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "behaviour_digest.py"


@pytest.fixture(scope="module")
def digest_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("behaviour_digest", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses resolve their module by name
    spec.loader.exec_module(module)
    return module


def test_digest_sees_dtype_shape_and_values_not_key_order(digest_script: ModuleType) -> None:
    def of(*values: object) -> str:
        return digest_script.Digest().add(*values).hexdigest()

    values = np.array([0.5, 1.5])
    assert of(values) == of(np.array([0.5, 1.5]))
    assert of(values) != of(values.astype(np.float32))  # same numbers, another dtype
    assert of(values) != of(values.reshape(1, 2))
    assert of(values) != of(np.array([0.5, np.nextafter(1.5, 2.0)]))  # one ulp
    assert of({"a": 1.0, "b": values}) == of({"b": values, "a": 1.0})
    assert of({"a": 1.0}) != of({"b": 1.0})
    assert of("ab", "c") != of("a", "bc")  # lengths are part of what is fed
    assert of(2**100) != of(2**100 + 1)  # beyond int64: a PCG64 state in a checkpoint header


def test_env_case_is_seeded_and_sees_the_bias(digest_script: ModuleType) -> None:
    def case(seed: int, **options: object) -> str:
        outcome = digest_script.step_env(lambda: make_arm_env("reach", None, **options), seed, steps=3)
        assert outcome.status == "ok"
        return outcome.digest

    assert case(5, bias="reference") == case(5, bias="reference")
    assert case(5, bias="reference") != case(6, bias="reference")
    assert case(5, bias="reference") != case(5, bias="reference", bias_max_speed=0.01)
    assert case(5, bias="reference") != case(5)


def test_refused_case_records_the_message(digest_script: ModuleType) -> None:
    outcome = digest_script.step_env(lambda: make_arm_env("reach", None, bias="obstacle"), 0)
    assert outcome.status == "refused"
    assert "obstacle" in outcome.message
    error = ValueError(outcome.message.removeprefix("ValueError: "))
    assert outcome.digest == digest_script.refusal(error)


def test_wall_times_are_left_out(digest_script: ModuleType, tmp_path: Path) -> None:
    nested = {"wall_time_s": 1.0, "episodes": 3, "best": {"wall_time_s": 2.0, "val": [1, {"wall_time_x": 0}]}}
    assert digest_script.without_wall_times(nested) == {"episodes": 3, "best": {"val": [1, {}]}}
    rows = ["episodes,wall_time_s,val_l1", "0,0.1,2.5", "10,3.2,1.25"]
    first, second, third = (tmp_path / f"{i}.csv" for i in range(3))
    first.write_text("\n".join(rows) + "\n")
    second.write_text("\n".join([rows[0], "0,9.9,2.5", "10,7.7,1.25"]) + "\n")
    third.write_text("\n".join([rows[0], "0,0.1,2.5", "10,3.2,1.2500001"]) + "\n")
    assert digest_script.metrics_digest(first) == digest_script.metrics_digest(second)
    assert digest_script.metrics_digest(first) != digest_script.metrics_digest(third)


def test_out_then_check(digest_script: ModuleType, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    only = "env/panda/reach/reference/batched/pose/"
    out = tmp_path / "digest.json"
    assert digest_script.main(["--only", only, "--out", str(out)]) == 0
    stored = json.loads(out.read_text())
    cases = [name for name in stored if name != digest_script.HEADER]
    assert cases == [f"{only}ms=inf", f"{only}ms=0.3"]
    assert digest_script.main(["--only", only, "--check", str(out)]) == 0

    stored[cases[0]] = "0" * 64
    stored["env/panda/reach/reference/batched/pose/ms=9"] = "1" * 64
    out.write_text(json.dumps(stored))
    capsys.readouterr()
    assert digest_script.main(["--only", only, "--check", str(out)]) == 1
    printed = capsys.readouterr().out
    assert f"differs  {cases[0]} 0000000000000000 ->" in printed
    assert "missing  env/panda/reach/reference/batched/pose/ms=9" in printed
    assert cases[1] not in printed.split("cases differ")[1]
