"""The episode seed scheme: every range of task seeds psrab resets episodes with, kept apart from every other.

Task seeds are the reset seeds of the env's layouts (ints in [0, 2**31)). The ranges, disjoint for every allowed
run seed s in [0, RUN_SEEDS) and any number W of Ray TD3 workers (``tests/test_seeds.py``):

- training of run seed s: ``[s * TRAINING_SEED_STRIDE, s * TRAINING_SEED_STRIDE + TRAINING_SEEDS)``; TD3 takes one
  seed per episode, ES ``es.episodes_per_offspring`` per generation. Ray TD3 worker w of W takes the w-th of W equal
  parts of it (worker 0's starts where a local run's does, so one worker reproduces the local run);
- scripted demonstrations of run seed s: the rest of its stride, from ``DEMONSTRATION_SEED_OFFSET`` on;
- validation (and every evaluation, video and report measurement of a trained policy): ``VALIDATION_SEED + i``;
- the scripted demonstrator's benchmark (:mod:`psrab.report.demonstrator`): ``DEMONSTRATOR_SEED + i``.

A :class:`psrab.run.config.TrainConfig` whose seed or length would leave its ranges is refused when it is made.
Below :mod:`psrab.run.config`, :mod:`psrab.run.train` and :mod:`psrab.scale.ray`, and importing none of them.
"""

from __future__ import annotations

TRAINING_SEED_STRIDE = 10_000_000
"""Training episode seeds of run seed s start at s * TRAINING_SEED_STRIDE."""
DEMONSTRATION_SEED_OFFSET = TRAINING_SEED_STRIDE // 2
"""Scripted demonstrations of run seed s start at seed s * TRAINING_SEED_STRIDE + this offset."""
TRAINING_SEEDS = DEMONSTRATION_SEED_OFFSET
"""Training seeds of one run (all its Ray workers together): 5 million episodes of TD3, or ES generations x N."""
VALIDATION_SEED = 1_000_000_000
"""Validation episode i uses task seed VALIDATION_SEED + i: never a training seed."""
RUN_SEEDS = VALIDATION_SEED // TRAINING_SEED_STRIDE
"""Run seeds are 0 .. RUN_SEEDS - 1: run seed RUN_SEEDS would train on the validation seeds."""
VALIDATION_SEEDS = 100_000_000
"""Episodes of one validation or evaluation at most."""
DEMONSTRATOR_SEED = VALIDATION_SEED + VALIDATION_SEEDS
"""The demonstrator benchmark's episode i uses task seed DEMONSTRATOR_SEED + i."""
DEMONSTRATOR_SEEDS = 100_000_000
"""Episodes of one demonstrator benchmark at most."""


def worker_seed_offset(worker: int, workers: int) -> int:
    """Where worker ``worker`` of ``workers`` (Ray TD3) starts within its run's training seeds."""
    if not 0 <= worker < workers:
        raise ValueError(f"worker must be in [0, {workers - 1}] for {workers} workers, got {worker}")
    return worker * (TRAINING_SEEDS // workers)


def training_seeds(run_seed: int, worker: int = 0, workers: int = 1) -> range:
    """The training task seeds of run seed ``run_seed`` for worker ``worker`` of ``workers`` (Ray TD3; 0 of 1 for
    local runs and ES), ``TRAINING_SEEDS // workers`` of them."""
    start = run_seed * TRAINING_SEED_STRIDE + worker_seed_offset(worker, workers)
    return range(start, start + TRAINING_SEEDS // workers)


def demonstration_seeds(run_seed: int) -> range:
    """The task seeds of run seed ``run_seed``'s scripted demonstrations (attempts that fail included)."""
    start = run_seed * TRAINING_SEED_STRIDE + DEMONSTRATION_SEED_OFFSET
    return range(start, (run_seed + 1) * TRAINING_SEED_STRIDE)


def validation_seeds() -> range:
    """The task seeds of validation and evaluation episodes, the same for every run."""
    return range(VALIDATION_SEED, VALIDATION_SEED + VALIDATION_SEEDS)


def demonstrator_seeds() -> range:
    """The task seeds of the scripted demonstrator's benchmark."""
    return range(DEMONSTRATOR_SEED, DEMONSTRATOR_SEED + DEMONSTRATOR_SEEDS)
