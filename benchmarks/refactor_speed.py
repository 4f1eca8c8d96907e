"""Speed of the code at a git commit (default: 4d9c9fc, the merge base of issue 32's restructuring) against the
working tree, side by side in one run: env steps per second of psrab's reach env (one, unbiased and with the
reference bias; B = 64 with the bias, task spaces position and pose), of Gymnasium's Pusher-v5 through
``psrab.wrap`` (and unwrapped, the ceiling) and of a short ``psrab train td3 reach`` run.

Each measurement is its own child process, started with ``PYTHONPATH=<worktree of the commit>/src`` for the base
and ``PYTHONPATH=<this repository>/src`` for the current code (the child refuses to measure when ``psrab.__file__``
is anywhere else). The base lives in a detached git worktree, made when missing
(``git worktree add --detach /tmp/psrab-bench-base <rev>``) and reused when it holds that commit. Repetitions
alternate: each repetition measures every case once per version, back to back, base first in even repetitions and
current first in odd ones. The table gives each version's median rate, the median of the per-repetition ratios
current/base and their range (min-max). Only the ratios mean something: the machine is shared and noisy.

    python benchmarks/refactor_speed.py [--rev 4d9c9fc] [--repetitions 5] [--seconds 1.5] [--cases single-biased,td3]

Cases (all through entry points that exist at both versions):

- ``single-unbiased``: ``gymnasium.make("psrab/PandaReach-v0")``; ``single-biased``:
  ``psrab.envs.factory.make_arm_env("reach", bias="reference")``; random actions in [-0.3, 0.3], reset at the
  episode's end (40 steps).
- ``batched-position`` / ``batched-pose``: ``make_arm_env("reach", 64, bias="reference", bias_task_space=...)``,
  physics in the calling thread; env steps/s = 64 x batch steps/s.
- ``pusher-wrap``: ``psrab.wrap(gymnasium.make("Pusher-v5"), reference_pose=Q_REF)`` (the torque bias on someone
  else's env); ``pusher-raw``: ``gymnasium.make("Pusher-v5")`` alone, the ceiling (its ratio is the noise floor).
- ``td3``: ``psrab.cli.main(["train", "td3", "reach", ...])`` with tiny settings (``TD3_ARGS``: 2 envs, reference
  bias, [16, 16] networks, batch 32); the rate is the env steps between the validation at ``TD3_STEADY_FROM``
  env steps and the last one over the training wall time between them (``metrics.csv``'s ``wall_time_s``: collection
  and updates, no validation), so the JIT compilation before it is left out.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from env_throughput import rate  # the benchmarks' one timer (this folder is on sys.path)

REPO = Path(__file__).resolve().parents[1]
"""The repository holding this script: its ``src`` is the current code."""
MERGE_BASE = "4d9c9fc"
"""The merge base of issue 32's restructuring: the default code to compare against."""
BASE_WORKTREE = Path("/tmp/psrab-bench-base")
"""Where the base commit is checked out (a detached git worktree)."""
BATCH = 64
"""Envs of the batched cases."""
Q_REF = (0.3, 0.3, 0.3, -0.5, 0.3, -0.5, 0.3)
"""Reference pose (rad) of Pusher's bias, that of configs/pusher.toml."""
TD3_ARGS = [
    *("train", "td3", "reach", "--bias.objective", "reference", "--seed", "0"),
    *("--num-envs", "2", "--nthread", "1", "--total-episodes", "60", "--validation.interval-episodes", "6"),
    *("--validation.episodes", "1", "--td3.warmup-steps", "100", "--td3.batch-size", "32"),
    *("--td3.buffer-capacity", "4000", "--td3.hidden-sizes", "16", "16", "--no-progress"),
]
"""``psrab`` arguments of the TD3 case (``--runs-dir`` and ``--run-name`` added): 60 episodes of 40 steps on 2
envs (2400 env steps), a validation every 6 episodes (240 env steps)."""
TD3_STEADY_FROM = 480
"""Env steps of the first validation the TD3 rate counts from: well after the warm-up's 100 and the first update's
compilation."""
CASES: dict[str, str] = {
    "single-unbiased": "reach, 1 env, no bias (env steps/s)",
    "single-biased": "reach, 1 env, reference bias (env steps/s)",
    "batched-position": f"reach, B={BATCH}, reference bias, task space position (env steps/s)",
    "batched-pose": f"reach, B={BATCH}, reference bias, task space pose (env steps/s)",
    "pusher-wrap": "Pusher-v5 + psrab.wrap (steps/s)",
    "pusher-raw": "Pusher-v5 unwrapped, ceiling (steps/s)",
    "td3": "TD3 train reach, 2 envs, reference bias (env steps/s of training wall time)",
}
"""Each case's name and its row label."""
RESULT = "RESULT "
"""Prefix of the child's result line on its stdout (the rest is JSON)."""


# ------------------------------------------------------------------------------ child: one measurement


def _check_psrab(src: Path) -> None:
    """Refuse to measure unless ``psrab`` is imported from ``src``."""
    import psrab

    where = Path(psrab.__file__).resolve()
    if where != (src / "psrab" / "__init__.py").resolve():
        path = os.environ.get("PYTHONPATH")
        raise SystemExit(f"psrab imported from {where}, expected it under {src} (PYTHONPATH={path})")


def _env_rate(env: Any, seconds: float, low: float, per_call: int = 1) -> float:
    """Steps/s of ``env`` (one or batched: ``per_call`` envs) with seeded random actions in [-low, low], reset when
    an episode ends (any of a batch: psrab's batches end together)."""
    import numpy as np

    shape = env.action_space.shape
    actions = np.random.default_rng(0).uniform(-low, low, (256, *shape)).astype(env.action_space.dtype)
    env.reset(seed=0)
    count = iter(range(10**12))

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(actions[next(count) % len(actions)])
        if np.any(terminated) or np.any(truncated):
            env.reset()

    steps_per_second = rate(step, seconds, per_call)
    env.close()
    return steps_per_second


def _td3_rate(work: Path) -> float:
    """Env steps per second of training wall time of the TD3 case, from its ``metrics.csv``."""
    from psrab.cli import main

    main([*TD3_ARGS, "--runs-dir", str(work), "--run-name", "td3"])
    with (work / "td3" / "metrics.csv").open(newline="") as file:
        rows = [(float(row["env_steps"]), float(row["wall_time_s"])) for row in csv.DictReader(file)]
    first = next(row for row in rows if row[0] >= TD3_STEADY_FROM)
    last = rows[-1]
    if last[0] <= first[0]:
        raise SystemExit(f"TD3 metrics hold no validation after {TD3_STEADY_FROM} env steps: {rows}")
    return (last[0] - first[0]) / (last[1] - first[1])


def measure(case: str, seconds: float, work: Path) -> float:
    """The rate of ``case`` with the ``psrab`` on ``sys.path`` (see the module docstring)."""
    import gymnasium as gym
    import numpy as np

    import psrab
    from psrab.envs.factory import make_arm_env

    if case == "single-unbiased":
        return _env_rate(gym.make("psrab/PandaReach-v0"), seconds, 0.3)
    if case == "single-biased":
        return _env_rate(make_arm_env("reach", bias="reference"), seconds, 0.3)
    if case in ("batched-position", "batched-pose"):
        env = make_arm_env("reach", BATCH, bias="reference", bias_task_space=case.removeprefix("batched-"))
        return _env_rate(env, seconds, 0.3, BATCH)
    if case == "pusher-wrap":
        return _env_rate(psrab.wrap(gym.make("Pusher-v5"), reference_pose=np.array(Q_REF)), seconds, 0.5)
    if case == "pusher-raw":
        return _env_rate(gym.make("Pusher-v5"), seconds, 0.5)
    if case == "td3":
        return _td3_rate(work)
    raise ValueError(f"unknown case {case!r}; expected one of {', '.join(CASES)}")


def child(case: str, src: Path, seconds: float) -> None:
    """Measure ``case`` with the ``psrab`` of ``src`` and print the rate as the result line."""
    _check_psrab(src)
    with tempfile.TemporaryDirectory(prefix="psrab-bench-") as work:
        rate = measure(case, seconds, Path(work))
    print(RESULT + json.dumps({"case": case, "rate": rate}), flush=True)


# ------------------------------------------------------------------------------ parent: the comparison


def _git(*args: str, cwd: Path = REPO) -> str:
    done = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"git {' '.join(args)} failed in {cwd}: {done.stderr.strip()}")
    return done.stdout.strip()


def _current_code() -> tuple[str, str, str]:
    """What the current code is: HEAD, the diff of src against it and src's untracked files."""
    untracked = _git("ls-files", "--others", "--exclude-standard", "--", "src")
    return _git("rev-parse", "HEAD"), _git("diff", "HEAD", "--", "src"), untracked


def base_worktree(rev: str, path: Path) -> tuple[str, Path]:
    """The commit ``rev`` names and its source folder, in a detached worktree at ``path`` (made when missing; an
    existing one must hold that commit)."""
    commit = _git("rev-parse", "--verify", f"{rev}^{{commit}}")
    if path.exists():
        held = _git("rev-parse", "HEAD", cwd=path)
        if held != commit:
            raise SystemExit(
                f"{path} holds commit {held}, not {rev} ({commit}): give another --worktree, or remove it "
                f"(git worktree remove {path})"
            )
    else:
        _git("worktree", "add", "--detach", str(path), commit)
    src = path / "src"
    if not (src / "psrab" / "__init__.py").is_file():
        raise SystemExit(f"{path} holds no src/psrab: not a psrab checkout")
    return commit, src


def run_child(case: str, src: Path, seconds: float) -> float:
    """The rate of ``case`` measured by a child process with ``PYTHONPATH=src``."""
    environment = {**os.environ, "PYTHONPATH": str(src)}
    command = [sys.executable, str(Path(__file__).resolve()), "--child", case, "--src", str(src)]
    command += ["--seconds", str(seconds)]
    with tempfile.TemporaryDirectory(prefix="psrab-bench-cwd-") as cwd:
        done = subprocess.run(command, env=environment, cwd=cwd, capture_output=True, text=True, check=False)
    results = [line for line in done.stdout.splitlines() if line.startswith(RESULT)]
    if done.returncode != 0 or not results:
        tail = "\n".join((done.stdout + done.stderr).strip().splitlines()[-15:])
        raise SystemExit(f"case {case} with PYTHONPATH={src} failed (exit {done.returncode}):\n{tail}")
    return float(json.loads(results[-1].removeprefix(RESULT))["rate"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rev", default=MERGE_BASE, help="the base commit (default: the merge base %(default)s)")
    parser.add_argument("--worktree", type=Path, default=BASE_WORKTREE, help="where the base is checked out")
    parser.add_argument("--repetitions", type=int, default=5, help="alternating repetitions of every case")
    parser.add_argument("--seconds", type=float, default=1.5, help="wall time of each env measurement")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated cases (default: all)")
    parser.add_argument("--child", choices=list(CASES), help=argparse.SUPPRESS)
    parser.add_argument("--src", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child is not None:
        child(args.child, args.src, args.seconds)
        return
    cases = [case for case in args.cases.split(",") if case]
    unknown = [case for case in cases if case not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {', '.join(unknown)}; expected some of {', '.join(CASES)}")
    if args.repetitions < 1 or args.seconds <= 0:
        parser.error(f"--repetitions >= 1 and --seconds > 0 expected; got {args.repetitions} and {args.seconds}")

    commit, base_src = base_worktree(args.rev, args.worktree)
    sources = {"base": base_src, "current": REPO / "src"}
    head = _git("rev-parse", "HEAD")
    dirty = _git("status", "--porcelain", "--", "src")
    code = _current_code()
    load_before, started = os.getloadavg(), time.perf_counter()
    rates: dict[str, dict[str, list[float]]] = {case: {"base": [], "current": []} for case in cases}
    for repetition in range(args.repetitions):
        order = ("base", "current") if repetition % 2 == 0 else ("current", "base")
        for case in cases:
            for version in order:
                rates[case][version].append(run_child(case, sources[version], args.seconds))
        elapsed = time.perf_counter() - started
        print(f"repetition {repetition + 1}/{args.repetitions} done ({elapsed:.0f} s)", flush=True)

    print("\n| case | base rate | current rate | current/base (median) | per-repetition ratio range |")
    print("|---|---:|---:|---:|---|")
    for case in cases:
        base, current = rates[case]["base"], rates[case]["current"]
        ratios = [c / b for b, c in zip(base, current, strict=True)]
        print(
            f"| {CASES[case]} | {statistics.median(base):,.0f} | {statistics.median(current):,.0f} | "
            f"{statistics.median(ratios):.3f} | {min(ratios):.3f} - {max(ratios):.3f} |"
        )
    changed = f", plus uncommitted changes under src ({len(dirty.splitlines())} paths)" if dirty else ""
    if _current_code() != code:
        changed += " (HEAD or src changed during the run: the current code was not the same in every repetition)"
    print(
        f"\nbase: {args.rev} = {commit} (worktree {args.worktree}); current: the working tree at HEAD {head}{changed}. "
        f"{args.repetitions} alternating repetitions, {args.seconds:g} s per env measurement; rates are medians "
        f"over repetitions, the ratio the median of the per-repetition ratios. Wall time "
        f"{time.perf_counter() - started:.0f} s; load average (1 min) {load_before[0]:.1f} before, "
        f"{os.getloadavg()[0]:.1f} after ({os.cpu_count()} CPUs)."
    )


if __name__ == "__main__":
    main()
