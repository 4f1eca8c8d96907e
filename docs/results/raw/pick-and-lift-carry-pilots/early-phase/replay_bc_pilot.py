"""Pilot, not an option of psrab: a run whose actor is kept near the behaviour's actions, TD3+BC (Fujimoto & Gu 2021)
on the agent's own replay. Every actor step adds, on its own replay batch, ``WEIGHT * mean(filter * |pi(s) - a|^2)``
to the normalised actor loss ``-mean Q1(s, pi(s)) / mean|Q1(s, pi(s))|``: psrab's behaviour cloning on
demonstrations (``td3.bc_weight``), handed the replay batch in place of demonstrations. FILTER 1 keeps its Q-filter
(copy a stored action only where the critic rates it above the actor's), 0 copies every stored action (TD3+BC's
0.4 = 1 / 2.5 is its alpha). Stopped after STOP validations.

Usage: ``python replay_bc_pilot.py SPEC_RUN_DIR NAME STOP WEIGHT FILTER`` (writes experiments/early-phase-pilots/NAME).
"""

import copy
import dataclasses
import sys

import psrab.run.agents.td3 as agent
from psrab.run.config import read_run_config
from psrab.run.train import train

source, name, stop, weight, q_filter = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
config = read_run_config(source)
update_steps = agent.td3_update_steps


def with_replay_cloning(state, batches, td3, demos=None):  # noqa: ANN001, ANN201
    """The agent's update, with behaviour cloning on its own replay batches (the config refuses bc_weight without
    demonstrations, so the weight is set on a copy here)."""
    cloning = copy.copy(td3)
    object.__setattr__(cloning, "bc_weight", weight)
    object.__setattr__(cloning, "bc_q_filter", q_filter == "1")
    return update_steps(state, batches, cloning, batches)


agent.td3_update_steps = with_replay_cloning
config = dataclasses.replace(config, run_name=name, runs_dir="experiments/early-phase-pilots")
train(config, resume=False, show_progress=False, stop_after=stop)
