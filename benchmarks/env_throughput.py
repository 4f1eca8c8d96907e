"""Control steps per second of psrab's Panda envs, measured side by side in one run.

Rows: one env without and with the bias; batched envs (B = 64, 256; 1 and 2 threads) with the bias;
raw MuJoCo stepping of the same model as the ceiling; the bias's own cost; and panda-gym's
``PandaReachJoints-v3`` when it is installed (``pip install -e ".[bench]"``). Ratios matter, not the
absolute numbers: machines are noisy.

    python benchmarks/env_throughput.py [--seconds 2]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import mujoco
import numpy as np
from mujoco import rollout

import psrab  # noqa: F401  (registers the environments)
from psrab.bias import BatchedRedundantActionBias, RedundantActionBias, ReferencePose, bias_action
from psrab.envs import BatchedPandaEnv
from psrab.envs.reach import ReachTask
from psrab.envs.simulation import PandaSimulation


def rate(step, seconds: float, per_call: int = 1) -> float:
    """Calls of ``step`` per second (times ``per_call``), over about ``seconds`` of wall time."""
    step()
    calls, start = 0, time.perf_counter()
    while (elapsed := time.perf_counter() - start) < seconds:
        for _ in range(10):
            step()
        calls += 10
    return calls * per_call / elapsed


def single_env(biased: bool, seconds: float) -> float:
    env = gym.make("psrab/PandaReach-v0")
    if biased:
        env = RedundantActionBias(env)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.3, 0.3, (4096, 8))
    counter = iter(range(10**9))

    def step():
        i = next(counter)
        if i % 40 == 39:
            env.reset()
        env.step(actions[i % 4096])

    return rate(step, seconds)


def batched_env(num_envs: int, nthread: int, seconds: float) -> float:
    env = BatchedRedundantActionBias(BatchedPandaEnv("reach", num_envs, nthread=nthread))
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (num_envs, 8))
    counter = iter(range(10**9))

    def step():
        if next(counter) % 40 == 39:
            env.reset()
        env.step(actions)

    result = rate(step, seconds, num_envs)
    env.close()
    return result


def raw_mujoco(num_envs: int, nthread: int, seconds: float) -> float:
    """The ceiling: the same model's physics, 10 substeps a control step, nothing else."""
    sim = PandaSimulation(ReachTask(), num_envs=1)
    sim.reset([{"target": np.array([0.5, 0.0, 0.3])}])
    model, substeps = sim.model, sim.substeps
    if num_envs == 1:
        data = mujoco.MjData(model)
        mujoco.mj_setState(model, data, sim.state[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        data.ctrl[:7] = 0.2
        return rate(lambda: mujoco.mj_step(model, data, substeps), seconds)
    pool = rollout.Rollout(nthread=nthread)
    datas = [mujoco.MjData(model) for _ in range(max(1, nthread))]
    state = np.repeat(sim.state, num_envs, axis=0)
    control = np.full((num_envs, substeps, model.nu), 0.2)
    out_state = np.zeros((num_envs, substeps, state.shape[1]))
    out_sensors = np.zeros((num_envs, substeps, model.nsensordata))
    warmstart = np.zeros((num_envs, model.nv))

    def step():
        pool.rollout(
            [model] * num_envs,
            datas,
            state,
            control,
            skip_checks=True,
            nstep=substeps,
            control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
            initial_warmstart=warmstart,
            state=out_state,
            sensordata=out_sensors,
        )

    result = rate(step, seconds, num_envs)
    pool.close()
    return result


def bias_microseconds(num_envs: int, seconds: float) -> float:
    """Microseconds per env of the batched bias: objective, damped pseudo-inverse, projection."""
    sim = PandaSimulation(ReachTask(), num_envs=num_envs)
    rng = np.random.default_rng(0)
    sim.reset([ReachTask().sample(rng) for _ in range(num_envs)])
    objective = ReferencePose()

    def step():
        _, gradient = objective(sim.arm_q)
        bias_action(sim.jacobian, gradient)

    return 1e6 / rate(step, seconds, num_envs)


def panda_gym(seconds: float) -> float | None:
    try:
        import panda_gym  # noqa: F401
    except ImportError:
        return None
    env = gym.make("PandaReachJoints-v3")
    env.reset(seed=0)
    counter = iter(range(10**9))

    def step():
        if next(counter) % 50 == 49:
            env.reset()
        env.step(env.action_space.sample())

    return rate(step, seconds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=2.0, help="wall time per measurement")
    seconds = parser.parse_args().seconds
    rows: list[tuple[str, float, str]] = []

    def add(name: str, steps_per_second: float, note: str = "") -> None:
        rows.append((name, steps_per_second, note))
        print(f"  measured {name}: {steps_per_second:,.0f}", flush=True)

    ceiling_one = raw_mujoco(1, 0, seconds)
    add("raw MuJoCo, 1 env (mj_step x10)", ceiling_one, "ceiling of one env")
    plain = biased = 0.0
    for _ in range(3):  # alternated, best of 3: their difference is the bias's cost
        plain, biased = max(plain, single_env(False, seconds)), max(biased, single_env(True, seconds))
    add("PandaReach-v0, no bias", plain, "best of 3, alternated with the next row")
    add("PandaReach-v0 + RedundantActionBias", biased, "best of 3")
    ceilings = {}
    for nthread in (1, 2):
        for num_envs in (64, 256):
            ceiling = batched = 0.0
            for _ in range(3):  # alternated, best of 3: the share is what a noisy machine still measures
                ceiling = max(ceiling, raw_mujoco(num_envs, nthread, seconds))
                batched = max(batched, batched_env(num_envs, nthread, seconds))
            ceilings[num_envs, nthread] = ceiling
            add(f"raw MuJoCo rollout, B={num_envs}, {nthread} thread(s)", ceiling, "ceiling, best of 3")
            share = batched / ceiling
            add(f"batched + bias, B={num_envs}, {nthread} thread(s)", batched, f"{share:.0%} of its ceiling, best of 3")
    theirs = panda_gym(seconds)
    if theirs is not None:
        add("panda-gym PandaReachJoints-v3", theirs, f"psrab + bias is {biased / theirs:.1f}x this")
    bias_one = 1e6 / biased - 1e6 / plain  # all the wrapper adds to a step: objective, projection, scale, checks
    bias_batch = bias_microseconds(256, seconds)
    control_step_one = 1e6 / biased

    print("\n| what | control steps/s | note |\n|---|---:|---|")
    for name, value, note in rows:
        print(f"| {name} | {value:,.0f} | {note} |")
    share_one = bias_one / control_step_one
    print(f"| bias cost, 1 env (biased - plain step) | {bias_one:.1f} us/step | {share_one:.0%} of a biased step |")
    per_env_step = 1e6 / ceilings[256, 1]
    share = bias_batch / per_env_step
    print(f"| bias cost, B=256 | {bias_batch:.1f} us/env-step | {share:.0%} of a raw physics env-step (1 thread) |")
    print(
        f"\nsingle env: bias keeps {biased / plain:.0%} of the unbiased steps/s; "
        f"unbiased env reaches {plain / ceiling_one:.0%} of raw MuJoCo"
    )


if __name__ == "__main__":
    main()
