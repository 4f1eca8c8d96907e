"""Control steps per second of psrab's Panda envs, measured side by side in one run.

Rows: one env without and with the bias; batched envs (B = 64, 256; 1 and 2 threads) with the bias;
raw MuJoCo stepping of the same model as the ceiling (one segment from the start pose, repeated), and the share
of each batched env's time in its own physics (its rollout calls, timed); the bias's own cost; and panda-gym's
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
from psrab.envs import BatchedArmEnv
from psrab.envs.reach import ReachTask
from psrab.envs.simulation import ArmSimulation
from psrab.robot import PANDA


def rate(step, seconds: float, per_call: int = 1) -> float:
    """Calls of ``step`` per second (times ``per_call``), over about ``seconds`` of wall time after a warm-up of a
    fifth of that."""
    start = time.perf_counter()
    while time.perf_counter() - start < seconds / 5:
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


def wrapper_microseconds(steps: int = 4000) -> tuple[float, float]:
    """The single-env wrapper's own work per step in us (a biased step minus the env step it wraps: check, bias,
    scale, info), and the biased step's time; medians over ``steps`` steps, which a preempted step barely moves."""
    wrapper = RedundantActionBias(gym.make("psrab/PandaReach-v0"))
    inner, spent = wrapper.env.step, []

    def timed_inner(action: np.ndarray) -> tuple:
        start = time.perf_counter()
        result = inner(action)
        spent.append(time.perf_counter() - start)
        return result

    wrapper.env.step = timed_inner
    wrapper.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (steps, 8))
    own, total = [], []
    for i, action in enumerate(actions):
        if i % 40 == 39:
            wrapper.reset()
        start = time.perf_counter()
        wrapper.step(action)
        total.append(time.perf_counter() - start)
        own.append(total[-1] - spent[-1])
    return 1e6 * float(np.median(own[100:])), 1e6 * float(np.median(total[100:]))


class TimedPool:
    """A ``mujoco.rollout.Rollout`` that adds up the wall time of its calls: the env's own physics."""

    def __init__(self, pool: rollout.Rollout):
        self.pool, self.seconds = pool, 0.0

    def rollout(self, *args, **kwargs) -> None:
        start = time.perf_counter()
        self.pool.rollout(*args, **kwargs)
        self.seconds += time.perf_counter() - start

    def close(self) -> None:
        self.pool.close()


def batched_env(num_envs: int, nthread: int, seconds: float) -> tuple[float, float]:
    """Env-steps/s of the batched env with the bias, and the share of its wall time in its own physics
    (the rollout of the states and actions it really steps, where the start-pose ceiling repeats one easy segment)."""
    env = BatchedRedundantActionBias(BatchedArmEnv("reach", num_envs, nthread=nthread))
    sim = env.unwrapped.sim
    sim._pool = pool = TimedPool(sim._pool)
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (num_envs, 8))
    counter = iter(range(10**9))

    def step():
        if next(counter) % 40 == 39:
            env.reset()
        env.step(actions)

    step()
    pool.seconds, start = 0.0, time.perf_counter()
    result = rate(step, seconds, num_envs)
    physics = pool.seconds / (time.perf_counter() - start)
    env.close()
    return result, physics


def raw_mujoco(num_envs: int, nthread: int, seconds: float) -> float:
    """The ceiling: the same model's physics, 10 substeps a control step, nothing else."""
    sim = ArmSimulation(ReachTask(PANDA), num_envs=1)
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
    sim = ArmSimulation(ReachTask(PANDA), num_envs=num_envs)
    rng = np.random.default_rng(0)
    sim.reset([ReachTask(PANDA).sample(rng) for _ in range(num_envs)])
    objective = ReferencePose(robot=PANDA)

    def step():
        _, gradient = objective(sim.arm_q)
        bias_action(sim.jacobian, gradient, PANDA)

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
    for _ in range(3):  # alternated, best of 3, so that a load spike hits both alike
        plain, biased = max(plain, single_env(False, seconds)), max(biased, single_env(True, seconds))
    add("PandaReach-v0, no bias", plain, "best of 3, alternated with the next row")
    add("PandaReach-v0 + RedundantActionBias", biased, "best of 3")
    ceilings = {}
    for nthread in (1, 2):
        for num_envs in (64, 256):
            ceiling, (batched, physics) = 0.0, (0.0, 0.0)
            for _ in range(3):  # alternated, best of 3: the share is what a noisy machine still measures
                ceiling = max(ceiling, raw_mujoco(num_envs, nthread, seconds))
                batched, physics = max((batched, physics), batched_env(num_envs, nthread, seconds))
            ceilings[num_envs, nthread] = ceiling
            add(f"raw MuJoCo rollout, B={num_envs}, {nthread} thread(s)", ceiling, "ceiling (start pose), best of 3")
            share = batched / ceiling
            add(
                f"batched + bias, B={num_envs}, {nthread} thread(s)",
                batched,
                f"{share:.0%} of the ceiling; {physics:.0%} of its time in its own physics; best of 3",
            )
    theirs = panda_gym(seconds)
    if theirs is not None:
        add("panda-gym PandaReachJoints-v3", theirs, f"psrab + bias is {biased / theirs:.1f}x this")
    bias_one, control_step_one = wrapper_microseconds()
    bias_batch = bias_microseconds(256, seconds)

    print("\n| what | control steps/s | note |\n|---|---:|---|")
    for name, value, note in rows:
        print(f"| {name} | {value:,.0f} | {note} |")
    share_one = bias_one / control_step_one
    print(
        f"| bias cost, 1 env (the wrapper's own work in a step, median) | {bias_one:.1f} us/step | "
        f"{share_one:.0%} of a biased step |"
    )
    per_env_step = 1e6 / ceilings[256, 1]
    share = bias_batch / per_env_step
    print(f"| bias cost, B=256 | {bias_batch:.1f} us/env-step | {share:.0%} of a raw physics env-step (1 thread) |")
    print(
        f"\nsingle env: bias keeps {biased / plain:.0%} of the unbiased steps/s; "
        f"unbiased env reaches {plain / ceiling_one:.0%} of raw MuJoCo"
    )


if __name__ == "__main__":
    main()
