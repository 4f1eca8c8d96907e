"""Pilot, not an option of psrab: a run in which a share of the training episodes is played by the greedy actor
itself, without exploration noise or random actions (each worker draws, at each episode's start, whether its episode
is greedy), so that the buffer holds the states the greedy policy visits; stopped after STOP validations.

Usage: ``python greedy_share_pilot.py SPEC_RUN_DIR NAME STOP SHARE`` (writes experiments/early-phase-pilots/NAME).
"""

import dataclasses
import sys

import jax.numpy as jnp
import numpy as np

import psrab.learn.td3_collect as collect
from psrab.learn.td3 import act
from psrab.run.config import read_run_config
from psrab.run.train import train

source, name, stop, share = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
config = read_run_config(source)
draws = np.random.default_rng([config.seed, 33])
greedy_workers = draws.random(config.num_envs) < share
explore = collect.exploration_action
collector_step = collect.TD3Collector.step


def exploration_or_greedy(actor_params, obs, key, epsilon, noise_std):  # noqa: ANN001, ANN201
    """The collector's exploration, with the greedy action (and no random hold) in the greedy workers' rows."""
    action, drew_random = explore(actor_params, obs, key, epsilon, noise_std)
    rows = jnp.asarray(greedy_workers)[:, None]
    return jnp.where(rows, act(actor_params, obs), action), drew_random & ~jnp.asarray(greedy_workers)


def step_and_redraw(self: collect.TD3Collector, actor_params: object, epsilon: float) -> object:
    """The collector's own step; each worker whose episode ended draws whether its next episode is greedy."""
    completed = collector_step(self, actor_params, epsilon)
    restarted = self._lengths == 0
    greedy_workers[restarted] = draws.random(int(restarted.sum())) < share
    return completed


collect.exploration_action = exploration_or_greedy
collect.TD3Collector.step = step_and_redraw
config = dataclasses.replace(config, run_name=name, runs_dir="experiments/early-phase-pilots")
train(config, resume=False, show_progress=False, stop_after=stop)
