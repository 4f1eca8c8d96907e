"""Pilot, not an option of psrab: a run whose training grasped-start share grows linearly from 0 to its config's
share over RAMP env steps (set on the training env's task before each step), stopped after STOP validations.

Usage: ``python ramp_pilot.py SPEC_RUN_DIR NAME STOP RAMP`` (writes experiments/early-phase-pilots/NAME).
"""

import dataclasses
import sys

import psrab.run.agents.td3 as agent
from psrab.run.config import read_run_config
from psrab.run.train import train

source, name, stop, ramp = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
config = read_run_config(source)
share = config.grasped_start_share
advance = agent.TD3Learner.advance


def ramped_advance(self: agent.TD3Learner) -> object:
    """The learner's own advance, after setting the share for the episodes it resets."""
    self.env.unwrapped.sim.task.grasped_start_share = share * min(1.0, self.collector.env_steps / ramp)
    return advance(self)


agent.TD3Learner.advance = ramped_advance
config = dataclasses.replace(config, run_name=name, runs_dir="experiments/early-phase-pilots")
train(config, resume=False, show_progress=False, stop_after=stop)
