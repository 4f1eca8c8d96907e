"""Pilot, not an option of psrab: a run whose actor (online and target, with its optimiser state) is held at its
initial weights for the first HOLD env steps, so that the critics first fit the warm-up data and the untrained
actor's value; stopped after STOP validations.

Usage: ``python late_actor_pilot.py SPEC_RUN_DIR NAME STOP HOLD`` (writes experiments/early-phase-pilots/NAME).
"""

import dataclasses
import sys

import jax
import jax.numpy as jnp

import psrab.run.agents.td3 as agent
from psrab.run.config import read_run_config
from psrab.run.train import train

source, name, stop, hold = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
config = read_run_config(source)
advance = agent.TD3Learner.advance


def held_advance(self: agent.TD3Learner) -> object:
    """The learner's own advance; before ``hold`` env steps its actor parts are put back as they were."""
    if self.collector.env_steps >= hold:
        return advance(self)
    kept = jax.tree.map(jnp.copy, (self.state.actor, self.state.actor_target, self.state.actor_opt_state))
    result = advance(self)
    self.state = self.state._replace(actor=kept[0], actor_target=kept[1], actor_opt_state=kept[2])
    return result


agent.TD3Learner.advance = held_advance
config = dataclasses.replace(config, run_name=name, runs_dir="experiments/early-phase-pilots")
train(config, resume=False, show_progress=False, stop_after=stop)
