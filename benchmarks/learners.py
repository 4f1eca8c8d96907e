"""TD3 and OpenAI-ES learner costs on this CPU, measured side by side in one run.

Rows: this CPU's float32 matmul rate on the shapes of TD3's widest layer and the TD3 update time
against the ceiling it implies (the update's FLOPs over that rate); psrab's TD3 training steps/s
(1 env and 20 workers, one update per transition) against the TD3s of Stable-Baselines3 (torch) and
SBX (Stable-Baselines-Jax) with the same networks, hyper-parameters and envs, when they are installed
(``pip install -e ".[bench]"``; not psrab dependencies); and one OpenAI-ES generation
split into simulation, policy inference and update, with 1 and 2 physics workers. Every comparison is
measured in interleaved rounds and each side keeps its best round, so a load spike on this (shared)
machine hits both sides alike; ratios matter, not the absolute numbers.

    python benchmarks/learners.py [--steps 2000] [--rounds 4] [--generations 3] [--quick]
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import itertools
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

import psrab  # noqa: F401  (registers the environments)
import psrab.learn.openai_es as openai_es
import psrab.learn.population as population
import psrab.run.agents.es as es_agent
from psrab.envs.registration import ENV_IDS
from psrab.learn.networks import num_mlp_params
from psrab.learn.openai_es import ESConfig
from psrab.learn.replay import Batch
from psrab.learn.td3 import TD3Config, td3_init, td3_update, td3_update_steps
from psrab.run.agents.td3 import TD3Learner
from psrab.run.config import TrainConfig, preset
from psrab.run.env_from_config import make_env

TASK, OBS_DIM, ACT_DIM = "reach", 27, 8
"""psrab/PandaReach-v0: 27 observations, 8 actions (7 joint velocities and the gripper)."""
LEARNING_STARTS = 1000
"""Random-policy transitions before the first update, for both TD3s (psrab: warmup_steps)."""
TD3_WORKERS = 20
"""psrab's TD3 collection workers (paper preset num_envs)."""
ES_CONFIGS = {
    "[400, 300]": ESConfig(population_size=32, episodes_per_offspring=2),
    "[64, 64] (quick)": preset("quick", "es", TASK).es,
}
"""The generations measured: a smaller, paper-shaped one (P = 32 offspring x N = 2 episodes, the paper's [400, 300]
tanh policy) and the ``quick`` preset's (the same P and N, [64, 64], running-normalised observations)."""
ES_ENVS = 64
"""ES evaluation batch (paper preset num_envs): P x N = 64 episodes of 40 steps in one chunk."""

TARGET_UPDATE = 1.2
TARGET_PEER = {"sb3": 3.0, "sbx": 2.0}
"""psrab TD3's training steps/s over each peer's, at equal settings (1 env and 20 workers)."""
TARGET_ES_OVERHEAD = 0.15
OVERLAP = "act_while_updating" in {field.name for field in dataclasses.fields(TD3Config)}
"""Whether this psrab has TD3's acting-while-updating option (a before/after run on an older commit has not)."""


# ------------------------------------------------------------------------------ matmul ceiling


def mlp_macs(sizes: Sequence[int]) -> int:
    """Multiply-accumulates of one sample through an MLP: sum of in x out over its layers."""
    return sum(n_in * n_out for n_in, n_out in itertools.pairwise(sizes))


def td3_update_flops(config: TD3Config, obs_dim: int, act_dim: int) -> dict[str, float]:
    """FLOPs (2 per multiply-accumulate, matrix products only) of one TD3 update on a batch.

    Per sample, with F(net) the forward MACs, dW(net) = F(net) (weight gradients of every layer) and
    dX(net) = F(net) minus its first layer (input gradients; the first layer's only where the input
    itself needs a gradient):

    * critic step, every update: target actor forward F(pi) + both target critics F(Q) each; both
      critics forward F(Q) and backward dW(Q) + dX(Q) each;
    * actor step, every ``policy_delay``-th update (amortised): actor forward F(pi); critic 1 forward
      F(Q) and backward to its input (the action) F(Q), no weight gradient; actor backward
      dW(pi) + dX(pi).

    Elementwise work (activations, Adam, Polyak averaging) is left out: a few MFLOP, memory-bound.
    """
    actor = (obs_dim, *config.hidden_sizes, act_dim)
    critic = (obs_dim + act_dim, *config.hidden_sizes, 1)
    f_pi, f_q = mlp_macs(actor), mlp_macs(critic)
    first_pi, first_q = actor[0] * actor[1], critic[0] * critic[1]
    critic_step = f_pi + 2 * f_q + 2 * (f_q + f_q + (f_q - first_q))
    actor_step = f_pi + f_q + f_q + f_pi + (f_pi - first_pi)
    per_sample = critic_step + actor_step / config.policy_delay
    batch = config.batch_size
    return {
        "update": 2.0 * batch * per_sample,
        "critic_step": 2.0 * batch * critic_step,
        "actor_step": 2.0 * batch * actor_step,
    }


def xla_update_flops(state: Any, batch: Batch, config: TD3Config) -> float | None:
    """XLA's own FLOP count of the compiled update (it counts the actor branch as if taken every call)."""
    try:
        analysis = td3_update.lower(state, batch, config).compile().cost_analysis()
        if isinstance(analysis, list):
            analysis = analysis[0]
        return float(analysis["flops"])
    except Exception:  # the cost-analysis API varies across jax versions; this is a cross-check only
        return None


def matmul_chain(batch: int, fan_in: int, fan_out: int, length: int) -> Callable[[], None]:
    """A jitted chain of ``length`` x 3 dependent products in the shapes one layer of the update has.

    Per link: forward ``(B, in) x (in, out)``, input gradient ``(B, out) x (out, in)``, weight gradient
    ``(in, B) x (B, out)``; each link consumes the previous one's results, so nothing is hoisted or
    skipped. The elementwise glue (a tanh on ``(B, in)``, an axpy on ``(in, out)``) is < 1% of the work.
    """
    rng = np.random.default_rng(0)
    x = jnp.asarray(rng.uniform(-1, 1, (batch, fan_in)), jnp.float32)
    w = jnp.asarray(rng.uniform(-1, 1, (fan_in, fan_out)) / np.sqrt(fan_in), jnp.float32)

    @jax.jit
    def chain(x: jax.Array, w: jax.Array) -> tuple[jax.Array, jax.Array]:
        def link(_: int, carry: tuple[jax.Array, jax.Array]) -> tuple[jax.Array, jax.Array]:
            x, w = carry
            y = x @ w
            return jnp.tanh(y @ w.T), w + 1e-7 * (x.T @ y)

        return jax.lax.fori_loop(0, length, link, (x, w))

    return lambda: jax.block_until_ready(chain(x, w))


def random_batch(rng: np.random.Generator, shape: tuple[int, ...]) -> Batch:
    return Batch(
        obs=rng.standard_normal((*shape, OBS_DIM)).astype(np.float32),
        action=rng.uniform(-1, 1, (*shape, ACT_DIM)).astype(np.float32),
        reward=rng.standard_normal(shape).astype(np.float32),
        next_obs=rng.standard_normal((*shape, OBS_DIM)).astype(np.float32),
        terminated=np.zeros(shape, np.float32),
        horizon=np.ones(shape, np.float32),
    )


def best_seconds(calls: dict[str, Callable[[], None]], rounds: int, repeats: int) -> dict[str, float]:
    """Best-of-``rounds`` seconds per call of each function; the functions take turns within a round."""
    for call in calls.values():
        call()  # compile / warm up
    best = dict.fromkeys(calls, float("inf"))
    for _ in range(rounds):
        for name, call in calls.items():
            start = time.perf_counter()
            for _ in range(repeats):
                call()
            best[name] = min(best[name], (time.perf_counter() - start) / repeats)
    return best


def measure_update(config: TD3Config, rounds: int) -> dict[str, float]:
    """Seconds per TD3 update (1 per call; ``TD3_WORKERS`` per scanned call) and the matmul rate."""
    rng = np.random.default_rng(0)
    holder = {"state": td3_init(jax.random.PRNGKey(0), OBS_DIM, ACT_DIM, config)}
    one, many = random_batch(rng, (1, config.batch_size)), random_batch(rng, (TD3_WORKERS, config.batch_size))

    def update(batches: Batch) -> Callable[[], None]:
        def call() -> None:
            holder["state"], _ = td3_update_steps(holder["state"], batches, config)
            jax.block_until_ready(holder["state"])

        return call

    hidden = config.hidden_sizes
    length = 20
    chain_flops = 3 * 2.0 * config.batch_size * hidden[0] * hidden[1] * length
    seconds = best_seconds(
        {
            "matmul": matmul_chain(config.batch_size, hidden[0], hidden[1], length),
            "update_1": update(one),
            "update_many": update(many),
        },
        rounds=rounds,
        repeats=5,
    )
    flat_batch = Batch(*(field[0] for field in one))
    return {
        "gflops": chain_flops / seconds["matmul"] / 1e9,
        "update_1": seconds["update_1"],
        "update_many": seconds["update_many"] / TD3_WORKERS,
        "xla_flops": xla_update_flops(holder["state"], flat_batch, config) or float("nan"),
    }


# ------------------------------------------------------------------------------ TD3 vs its peers


def td3_config() -> TD3Config:
    """The paper's TD3 for reach (docs/method.md), with a short warm-up and a buffer this run never fills."""
    return TD3Config(warmup_steps=LEARNING_STARTS, buffer_capacity=100_000)


def psrab_td3(num_envs: int, nthread: int, **td3: Any) -> tuple[Callable[[int], int], Callable[[], None]]:
    """psrab's runner (:class:`psrab.run.agents.td3.TD3Learner`): ``run(steps)`` trains about ``steps`` transitions.

    ``td3``: changes to :func:`td3_config` (e.g. ``act_while_updating=True``).
    """
    config = TrainConfig(
        algorithm="td3",
        task=TASK,
        num_envs=num_envs,
        nthread=nthread,
        total_episodes=100_000,
        td3=dataclasses.replace(td3_config(), **td3),
    )
    learner = TD3Learner(config, make_env(config, num_envs))

    def run(steps: int) -> int:
        start = learner.env_steps
        while learner.env_steps - start < steps:
            learner.advance()
        jax.block_until_ready(learner.policy().flat)  # waits for every update
        return learner.env_steps - start

    return run, lambda: learner.env.close()


PEERS = {"sb3": "stable_baselines3", "sbx": "sbx"}
"""Peer TD3s by their import names."""
PEER_NAMES = {"sb3": "SB3 (torch)", "sbx": "SBX (JAX)"}


def peer_td3(library: str, num_envs: int) -> tuple[Callable[[int], int], Callable[[], float], Any] | None:
    """A peer's TD3 (``library`` in :data:`PEERS`) with psrab's hyper-parameters on ``num_envs`` envs.

    ``num_envs`` > 1 runs a ``DummyVecEnv`` with ``gradient_steps = num_envs``: one update per transition, as
    psrab's workers. Returns ``(run(steps), update_seconds(), torch or None)``; None when the library is missing.
    """
    try:
        module = importlib.import_module(PEERS[library])
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.noise import NormalActionNoise
    except ImportError:
        return None
    config = td3_config()
    model = module.TD3(
        "MlpPolicy",
        make_vec_env(ENV_IDS[TASK], n_envs=num_envs, seed=0),
        learning_rate=config.actor_learning_rate,  # one rate for actor and critics (both 1e-3 here)
        buffer_size=config.buffer_capacity,
        learning_starts=LEARNING_STARTS,
        batch_size=config.batch_size,
        tau=config.tau,
        gamma=config.gamma,
        train_freq=1,
        gradient_steps=num_envs,
        policy_delay=config.policy_delay,
        target_policy_noise=config.target_noise,
        target_noise_clip=config.target_noise_clip,
        action_noise=NormalActionNoise(np.zeros(ACT_DIM), np.full(ACT_DIM, config.exploration_noise)),
        policy_kwargs={"net_arch": list(config.hidden_sizes)},
        seed=0,
        verbose=0,
        **({"device": "cpu"} if library == "sb3" else {}),
    )

    def run(steps: int) -> int:
        before = model.num_timesteps
        model.learn(steps, reset_num_timesteps=False)
        return model.num_timesteps - before

    def update_seconds() -> float:
        start = time.perf_counter()
        model.train(gradient_steps=1, batch_size=config.batch_size)
        jax.block_until_ready(getattr(model.policy, "actor_state", None))
        return time.perf_counter() - start

    return run, update_seconds, importlib.import_module("torch") if library == "sb3" else None


def best_rates(runs: dict[str, Callable[[int], int]], steps: int, rounds: int) -> dict[str, float]:
    """Best-of-``rounds`` steps/s of each trainer; the trainers take turns within a round."""
    best = dict.fromkeys(runs, 0.0)
    per_round = max(1, steps // rounds)
    for _ in range(rounds):
        for name, run in runs.items():
            start = time.perf_counter()
            done = run(per_round)
            best[name] = max(best[name], done / (time.perf_counter() - start))
    return best


# ------------------------------------------------------------------------------ ES generation split


class Clock:
    """Seconds spent per category, filled by the timing wrappers below."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    def add(self, category: str, seconds: float) -> None:
        self.seconds[category] = self.seconds.get(category, 0.0) + seconds
        self.calls[category] = self.calls.get(category, 0) + 1

    def wrap(self, category: str, fn: Callable[..., Any], block: bool = False) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            out = fn(*args, **kwargs)
            if block:
                jax.block_until_ready(out)
            self.add(category, time.perf_counter() - start)
            return out

        return timed


class TimedEnv:
    """The batched env with ``step`` and ``reset`` timed as simulation; everything else passes through."""

    def __init__(self, env: Any, clock: Clock) -> None:
        self.env, self.clock = env, clock

    def __getattr__(self, name: str) -> Any:
        return getattr(self.env, name)

    def step(self, action: Any) -> Any:
        start = time.perf_counter()
        out = self.env.step(action)
        self.clock.add("simulation", time.perf_counter() - start)
        return out

    def reset(self, **kwargs: Any) -> Any:
        start = time.perf_counter()
        out = self.env.reset(**kwargs)
        self.clock.add("simulation", time.perf_counter() - start)
        return out


def measure_es(generations: int, es_config: ESConfig) -> dict[int, dict[str, float]]:
    """Fastest generation of :class:`psrab.run.agents.es.ESLearner` with 1 and 2 physics threads, split by category.

    Simulation: ``env.step`` / ``env.reset``. Inference: ``population_apply`` (each step) and
    ``unflatten_population`` (once). Update: ``ask``, ``offspring_params``, ``tell``. Other: the rest of
    ``evaluate_population`` (episode bookkeeping) and of ``ESLearner.advance``.
    """
    clock = Clock()
    patches = {
        (population, "population_apply"): clock.wrap("inference", population.population_apply, block=True),
        (population, "unflatten_population"): clock.wrap("unflatten", population.unflatten_population, block=True),
        (es_agent, "ask"): clock.wrap("update", es_agent.ask),
        (openai_es, "offspring_params"): clock.wrap("update", openai_es.offspring_params, block=True),
        (es_agent, "tell"): clock.wrap("update", es_agent.tell, block=True),
    }
    originals = {key: getattr(*key) for key in patches}
    learners, envs = {}, []
    try:
        for (module, name), timed in patches.items():
            setattr(module, name, timed)
        for nthread in (1, 2):
            # Each learner its own seed: the second must not find the first's noise ready (openai_es keeps it).
            config = TrainConfig(
                algorithm="es", task=TASK, seed=nthread, num_envs=ES_ENVS, nthread=nthread, es=es_config
            )
            envs.append(make_env(config, ES_ENVS))
            learners[nthread] = es_agent.ESLearner(config, TimedEnv(envs[-1], clock))
            learners[nthread].advance()  # compile
        best: dict[int, dict[str, float]] = {}
        for _ in range(generations):
            for nthread, learner in learners.items():
                clock.seconds, clock.calls = {}, {}
                start = time.perf_counter()
                learner.advance()
                split = {"total": time.perf_counter() - start, **clock.seconds}
                split["inference_steps"] = clock.calls.get("inference", 0)
                split["inference"] = split.get("inference", 0.0) + split.pop("unflatten", 0.0)
                if nthread not in best or split["total"] < best[nthread]["total"]:
                    best[nthread] = split
    finally:
        for (module, name), original in originals.items():
            setattr(module, name, original)
        for env in envs:
            env.close()
    for split in best.values():
        split["other"] = split["total"] - sum(split.get(k, 0.0) for k in ("simulation", "inference", "update"))
    return best


def read_bandwidth(num_bytes: int, rounds: int = 20) -> float:
    """Bytes/s of a jitted sum over a float32 array of ``num_bytes`` (the reference for streaming weights)."""
    x = jnp.ones(num_bytes // 4, jnp.float32)
    total = jax.jit(jnp.sum)
    seconds = best_seconds({"sum": lambda: jax.block_until_ready(total(x))}, rounds=rounds, repeats=3)["sum"]
    return num_bytes / seconds


# ------------------------------------------------------------------------------ report


def verdict(ok: bool) -> str:
    return "met" if ok else "**missed**"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000, help="timed training steps per TD3 trainer")
    parser.add_argument("--rounds", type=int, default=4, help="interleaved rounds per comparison")
    parser.add_argument("--generations", type=int, default=3, help="timed ES generations per worker count")
    parser.add_argument("--quick", action="store_true", help="--steps 400 --rounds 2 --generations 1")
    args = parser.parse_args()
    if args.quick:
        args.steps, args.rounds, args.generations = 400, 2, 1
    load_before = os.getloadavg()[0]
    config = td3_config()
    notes: list[str] = []

    flops = td3_update_flops(config, OBS_DIM, ACT_DIM)
    print("measuring matmul rate and TD3 update ...", flush=True)
    update = measure_update(config, rounds=max(3, 2 * args.rounds))
    ceiling = flops["update"] / (update["gflops"] * 1e9)

    print("measuring TD3 training steps/s ...", flush=True)
    labels = {"ours_1": "psrab TD3, 1 env", "ours_many": f"psrab TD3, {TD3_WORKERS} workers"}
    trainers = {"ours_1": psrab_td3(1, nthread=1), "ours_many": psrab_td3(TD3_WORKERS, nthread=2)}
    if OVERLAP:
        labels.update(ours_1_overlap="psrab TD3, 1 env, acting while updating")
        labels.update(ours_many_overlap=f"psrab TD3, {TD3_WORKERS} workers, acting while updating")
        trainers["ours_1_overlap"] = psrab_td3(1, nthread=1, act_while_updating=True)
        trainers["ours_many_overlap"] = psrab_td3(TD3_WORKERS, nthread=2, act_while_updating=True)
    runs: dict[str, Callable[[int], int]] = {name: run for name, (run, _) in trainers.items()}
    peers = {}
    for library in PEERS:
        for num_envs in (1, TD3_WORKERS):
            peer = peer_td3(library, num_envs)
            if peer is not None:
                peers[f"{library}_{num_envs}"] = peer
    for run in runs.values():  # warm-up (random policy) and compilation, untimed
        run(LEARNING_STARTS + 5 * TD3_WORKERS)
    for name, (peer_run, _, torch) in peers.items():
        peer_run(LEARNING_STARTS + 5 * TD3_WORKERS)
        if torch is not None and name == "sb3_1":
            # torch's OpenMP pool can collapse on a busy 2-core machine: give SB3 the faster thread count.
            default_threads = torch.get_num_threads()
            calibration = {}
            for threads in sorted({1, default_threads}):
                torch.set_num_threads(threads)
                start = time.perf_counter()
                peer_run(100)
                calibration[threads] = 100 / (time.perf_counter() - start)
            threads = max(calibration, key=calibration.get)
            torch.set_num_threads(threads)
            notes.append(
                f"SB3 runs on torch {threads} thread(s), picked by a 100-step calibration (the faster is kept): "
                + ", ".join(f"{t} thread(s) {rate:.0f} steps/s" for t, rate in calibration.items())
                + f" (torch default {default_threads})."
            )
        runs[name] = peer_run
    rates = best_rates(runs, args.steps, args.rounds)
    peer_update = {
        library: min(peers[f"{library}_1"][1]() for _ in range(50)) for library in PEERS if f"{library}_1" in peers
    }
    for _, close in trainers.values():
        close()

    print("measuring ES generations ...", flush=True)
    es = {name: measure_es(args.generations, es_config) for name, es_config in ES_CONFIGS.items()}

    rows: list[tuple[str, str, str, str, str, str]] = []
    rows.append(
        (
            f"float32 matmul rate, ({config.batch_size},{config.hidden_sizes[0]})x"
            f"({config.hidden_sizes[0]},{config.hidden_sizes[1]}) fwd/dX/dW chain",
            f"{update['gflops']:.1f} GFLOP/s",
            "",
            "",
            "",
            "",
        )
    )
    for key, label in (("update_1", "1 per call (1 env)"), ("update_many", f"{TD3_WORKERS} per call (scan)")):
        ratio = update[key] / ceiling
        rows.append(
            (
                f"TD3 update, {label}",
                f"{update[key] * 1e3:.2f} ms",
                f"ceiling {ceiling * 1e3:.2f} ms ({flops['update'] / 1e6:.1f} MFLOP)",
                f"{ratio:.2f}x",
                f"<= {TARGET_UPDATE}x",
                verdict(ratio <= TARGET_UPDATE),
            )
        )
    for library, seconds in peer_update.items():
        rows.append(
            (
                f"{PEER_NAMES[library]} TD3 update, model.train(1, 100)",
                f"{seconds * 1e3:.2f} ms",
                "same ceiling",
                f"{seconds / ceiling:.2f}x",
                "",
                "",
            )
        )
    for key, label in labels.items():
        num_envs = 1 if key.startswith("ours_1") else TD3_WORKERS
        compared = [library for library in PEERS if f"{library}_{num_envs}" in rates]
        if not compared:
            rows.append((f"{label} (training steps/s)", f"{rates[key]:.0f}", "no peer installed", "", "", ""))
        for library in compared:
            peer_rate = rates[f"{library}_{num_envs}"]
            ratio = rates[key] / peer_rate
            rows.append(
                (
                    f"{label} (training steps/s)",
                    f"{rates[key]:.0f}",
                    f"{PEER_NAMES[library]} TD3, same envs, {peer_rate:.0f} steps/s",
                    f"{ratio:.2f}x",
                    f">= {TARGET_PEER[library]}x",
                    verdict(ratio >= TARGET_PEER[library]),
                )
            )
    for name, nthread, split in ((name, n, split) for name, splits in es.items() for n, split in splits.items()):
        total = split["total"]
        overhead = 1.0 - split.get("simulation", 0.0) / total
        parts = ", ".join(
            f"{k} {split.get(k, 0.0) / total:.0%}" for k in ("simulation", "inference", "update", "other")
        )
        rows.append(
            (
                f"ES generation, {name}, {nthread} worker(s)",
                f"{total:.3f} s",
                parts,
                f"{overhead:.0%} overhead",
                f"<= {TARGET_ES_OVERHEAD:.0%}",
                verdict(overhead <= TARGET_ES_OVERHEAD),
            )
        )

    print("\n| what | measured | against | ratio | target | |\n|---|---:|---|---:|---|---|")
    for row in rows:
        print("| " + " | ".join(row) + " |")

    print("\nnotes:")
    notes.insert(
        0,
        f"TD3 update FLOPs (matrix products, batch {config.batch_size}, [{', '.join(map(str, config.hidden_sizes))}] "
        f"ReLU, obs {OBS_DIM}, act {ACT_DIM}): critic step {flops['critic_step'] / 1e6:.1f} MFLOP every update + "
        f"actor step {flops['actor_step'] / 1e6:.1f} MFLOP every {config.policy_delay} updates = "
        f"{flops['update'] / 1e6:.1f} MFLOP per update. XLA's cost analysis of the compiled update: "
        f"{update['xla_flops'] / 1e6:.1f} MFLOP (it counts the actor branch on every call, ours would be "
        f"{(flops['critic_step'] + flops['actor_step']) / 1e6:.1f} MFLOP, the rest is elementwise work).",
    )
    notes.append(
        f"Training steps/s: best of {args.rounds} interleaved rounds of {max(1, args.steps // args.rounds)} steps "
        f"per trainer, after {LEARNING_STARTS} random-policy steps and untimed warm-up updates; one transition and "
        f"one update per transition (peers: train_freq 1, gradient_steps = envs; psrab: {TD3_WORKERS} workers = "
        f"{TD3_WORKERS} transitions and {TD3_WORKERS} scanned updates per call). Same env (psrab/PandaReach-v0, no "
        "bias), [400, 300] actor and twin critics, Adam 1e-3, batch 100, gamma 0.99, tau 0.001, policy delay 2, "
        "target noise 0.1 clipped 0.5, exploration N(0, 0.4) (psrab adds its epsilon share of uniform actions)."
    )
    for key, label in labels.items():
        per_step = update["update_1" if key.startswith("ours_1") else "update_many"]
        notes.append(f"{label}: updates take {rates[key] * per_step:.0%} of its training time.")
    missing = [PEER_NAMES[library] for library in PEERS if f"{library}_1" not in peers]
    if missing:
        notes.append(f"{' and '.join(missing)} rows skipped: not importable (pip install -e '.[bench]').")
    for library, seconds in peer_update.items():
        notes.append(
            f"{PEER_NAMES[library]} spends {rates[f'{library}_1'] * seconds:.0%} of its 1-env training time in "
            f"model.train; both are bound by the same {flops['update'] / 1e6:.0f} MFLOP of matrix products per step."
        )
    es_shapes = "; ".join(
        f"{name}: P = {c.population_size} x N = {c.episodes_per_offspring}" for name, c in ES_CONFIGS.items()
    )
    notes.append(
        f"ES: {es_shapes} episodes of 40 steps on {ES_ENVS} envs (one chunk), reach without bias, tanh "
        f"policies of the hidden sizes named, psrab.run.agents.es.ESLearner.advance; fastest of {args.generations} "
        "generation(s) per worker count. simulation = env.step/reset, inference = population_apply + "
        "unflatten_population, update = ask + offspring_params + tell, other = the rest (episode bookkeeping); "
        "overhead = 1 - simulation share."
    )
    for name, es_config in ES_CONFIGS.items():
        policy_bytes = 4 * num_mlp_params((OBS_DIM, *es_config.hidden_sizes, ACT_DIM))
        weights = es_config.population_size * policy_bytes
        read_seconds = weights / read_bandwidth(weights)
        for nthread, split in es[name].items():
            steps = max(split["inference_steps"], 1)
            per_step = split["inference"] / steps  # the one unflatten_population spread over the steps
            notes.append(
                f"ES inference, {name}, {nthread} worker(s): {per_step * 1e3:.2f} ms per policy step of the "
                f"{ES_ENVS} envs ({steps} steps); reading the {es_config.population_size} offspring's weights once "
                f"({weights / 1e6:.1f} MB) takes {read_seconds * 1e3:.2f} ms in a jitted sum."
            )
    missed = [row[0] for row in rows if row[5] == "**missed**"]
    if missed:
        notes.append("MISSED targets: " + "; ".join(missed) + ".")
        if any(name.startswith("TD3 update") for name in missed):
            notes.append(
                "TD3 update over its ceiling: the ceiling counts matrix products at the rate of the widest layer; the "
                "update also runs narrow first/last layers (slower per FLOP), activations, Adam and Polyak averaging."
            )
        if any("training steps/s" in name for name in missed):
            notes.append(
                "TD3 vs its peers: at one update per transition the ratio is bounded by the peer's step time over "
                "psrab's update time, and the updates of psrab and SBX cost the same (rows above)."
            )
    notes.append(
        f"load average (1 min) {load_before:.1f} before, {os.getloadavg()[0]:.1f} after ({os.cpu_count()} CPUs)."
    )
    for note in notes:
        print(f"- {note}")


if __name__ == "__main__":
    main()
