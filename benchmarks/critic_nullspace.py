"""How much the bias changes a trained TD3 critic's value, with and without the critic's row (``bias.critic``).

For a trained run (its ``checkpoint.npz``: the online critic Q1 and actor), the greedy policy is rolled out in the
run's biased env; at every ``--every``-th step of each episode, at the exploring action of training
a = clip(pi(s) + N(0, exploration_noise^2)), the bias b is computed in the run's task space without and with the
critic's row g = grad_a Q1(s, a). Printed: for each eps (the bias's length in action units), mean and median
|Q1(s, a + eps b/|b|) - Q1(s, a)| over the states, the log-log slope of the mean (1: first order, 2: second), and
|g . b| / (|g| |b|).

    psrab train td3 reach --bias.objective reference --bias.critic --total-episodes 800 --runs-dir /tmp/runs
    python benchmarks/critic_nullspace.py /tmp/runs/td3-reach-reference-critic-seed0 [--episodes 32] [--every 5]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from psrab.bias import bias_action
from psrab.bias.readout import task_jacobian
from psrab.bias.wrapper import bias_wrapper_of
from psrab.learn.critic_probe import log_log_slope, value_changes
from psrab.learn.td3 import act, critic_action_gradient, td3_state_from_arrays
from psrab.learn.vector_env import reset_ended
from psrab.run.checkpoint import load_checkpoint, split_parts
from psrab.run.config import read_run_config
from psrab.run.env_from_config import make_env
from psrab.run.seeds import VALIDATION_SEED

SCALES = np.logspace(-3, -0.5, 6)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=32)
    parser.add_argument("--every", type=int, default=5, help="probe every n-th step of each episode")
    args = parser.parse_args()
    config = read_run_config(args.run)
    env = make_env(config, args.episodes, shaped=False)
    arrays, _ = load_checkpoint(args.run / "checkpoint.npz")
    obs_dim, act_dim = env.single_observation_space.shape[0], env.single_action_space.shape[0]
    state = td3_state_from_arrays(split_parts(arrays)["td3"], obs_dim, act_dim, config.td3)
    critic, wrapper, sim = state.critics[0], bias_wrapper_of(env), env.unwrapped.sim
    rng = np.random.default_rng(0)
    obs = reset_ended(env, np.ones(args.episodes, bool), VALIDATION_SEED + np.arange(args.episodes))
    probes: dict[str, list[np.ndarray]] = {"kinematic": [], "critic row": []}
    alignment: dict[str, list[np.ndarray]] = {"kinematic": [], "critic row": []}
    for step in range(env.unwrapped.task.episode_steps):
        greedy = np.asarray(act(state.actor, obs))
        noise = rng.normal(0.0, config.td3.exploration_noise, greedy.shape)
        action = np.clip(greedy + noise, -1, 1).astype(np.float32)
        if step % args.every == 0:
            gradient = np.asarray(critic_action_gradient(critic, obs, action), dtype=float)
            jacobian = task_jacobian(sim.jacobian, sim.angular_jacobian, config.bias.task_space)
            loss_gradient = wrapper.objective(sim.arm_q)[1]
            for name, rows in (("kinematic", None), ("critic row", gradient[:, None, :])):
                bias = bias_action(jacobian, loss_gradient, sim.robot, constraint_rows=rows)
                length = np.linalg.norm(bias, axis=1, keepdims=True)
                probes[name].append(value_changes(critic, obs, action, bias / length, SCALES))
                cosine = np.abs(np.sum(gradient * bias, axis=1)) / (np.linalg.norm(gradient, axis=1) * length[:, 0])
                alignment[name].append(cosine)
        obs = np.asarray(env.step(greedy)[0], np.float32)
    env.close()
    states = sum(len(c) for c in alignment["kinematic"])
    print(f"{args.run.name}: {states} states ({args.episodes} validation-seed episodes, every {args.every}th step)")
    print(
        "| bias | "
        + " | ".join(f"eps {eps:.3g}" for eps in SCALES)
        + " | log-log slope | abs(g . b) / (abs(g) abs(b)) |"
    )
    print("|---|" + "---:|" * (len(SCALES) + 2))
    for name, changes in probes.items():
        stacked = np.concatenate(changes, axis=1)
        cells = [f"{np.mean(row):.2e} ({np.median(row):.1e})" for row in stacked]
        cosine = np.concatenate(alignment[name])
        print(
            f"| {name} | " + " | ".join(cells) + f" | {log_log_slope(SCALES, stacked):.2f} | "
            f"median {np.median(cosine):.1e}, max {cosine.max():.1e} |"
        )


if __name__ == "__main__":
    main()
