"""Pilot, not an option of psrab: critics that regress ``symlog(Q)`` instead of Q (Hafner et al. 2023, DreamerV3's
symlog targets), so that a critic's error is relative to the value it estimates rather than one absolute scale for
values from ~1 (far from the cube) to ~500 (a carry). Each critic network's output is read as ``symlog(Q)``,
``symlog(x) = sign(x) ln(1 + |x|)``: the bootstrap target is computed as TD3's, in value units (the target critics'
outputs mapped back by ``symexp``, the twins' weighted minimum, the reward bound), then mapped by ``symlog`` and
regressed on in log units; the actor ascends ``symexp`` of Q1's output, the value in reward units as before, and so
does the critic check. Stopped after STOP validations.

Usage: ``python symlog_critic_pilot.py SPEC_RUN_DIR NAME STOP`` (writes experiments/early-phase-pilots/NAME).
"""

import dataclasses
import sys

import psrab.learn.td3 as td3
import psrab.run.agents.td3 as agent
from psrab.learn.td3 import symexp, symlog
from psrab.run.config import read_run_config
from psrab.run.train import train

source, name, stop = sys.argv[1], sys.argv[2], int(sys.argv[3])
config = read_run_config(source)
log_value_apply, value_target, value_of_actor = td3.critic_apply, td3.td3_target, td3.actor_value


def value_apply(params, obs, action):
    """Q in reward units: symexp of the network's output."""
    return symexp(log_value_apply(params, obs, action))


def log_target(*args, **kwargs):
    """TD3's target in value units (its target critics read through symexp), then symlog: what outputs regress on."""
    td3.critic_apply = value_apply
    try:
        target = value_target(*args, **kwargs)
    finally:
        td3.critic_apply = log_value_apply
    return symlog(target)


def actor_ascends_value(critics, obs, action):
    """The value the actor ascends, in reward units (Q1 of the twins, through symexp)."""
    return symexp(value_of_actor(critics, obs, action))


td3.td3_target = log_target
td3.actor_value = actor_ascends_value
agent.critic_apply = value_apply  # the critic check reads Q in reward units
config = dataclasses.replace(config, run_name=name, runs_dir="experiments/early-phase-pilots")
train(config, resume=False, show_progress=False, stop_after=stop)
