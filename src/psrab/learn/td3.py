"""Twin Delayed Deep Deterministic policy gradient (TD3), Fujimoto et al. 2018, ICML.

The off-policy learner of "Policy search with redundant action bias" (CoRL 2021, sec. 3 and 5.1):
a deterministic actor and twin critics, each [400, 300] ReLU; Adam 1e-3; batch 100; gamma 0.99;
Polyak tau 0.001; target-policy smoothing noise N(0, 0.1) clipped to +-0.5; the actor and the target
networks are updated every ``policy_delay``-th critic update (2 for reach, 20 for pick-and-lift).
Exploration (authors' code): a share epsilon of purely uniform random actions, epsilon decaying
linearly 0.9 -> 0.2 over training, otherwise the greedy action plus N(0, 0.4), clipped to [-1, 1];
before that, a purely random warm-up fills the buffer to ``warmup_steps`` transitions.

Truncation at the time limit is never terminal: the target bootstraps with ``(1 - terminated)`` only.
Actions live in [-1, 1]; the learner sees and stores the UNBIASED action (the redundant action bias
belongs to the environment). Everything here is pure JAX on pytrees; :class:`TD3State` converts to
and from a flat dict of numpy arrays (:func:`td3_state_to_arrays`, :func:`td3_state_from_arrays`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import numpy.typing as npt
import optax

from psrab.learn.networks import (
    Activation,
    MLPParams,
    actor_apply,
    hidden_layer_sizes,
    mlp_apply,
    mlp_init,
    pytree_from_arrays,
    pytree_to_arrays,
)
from psrab.learn.replay import Batch, NStepWriter, ReplayBuffer

Critics = tuple[MLPParams, ...]
"""The online or target critics: TD3's twins (Q1, Q2), or an ensemble of ``TD3Config.critics``."""

HIDDEN_ACTIVATION: Activation = "relu"
"""Hidden activation of the actor and the critics (Fujimoto et al. 2018, the paper)."""


@dataclasses.dataclass(frozen=True)
class TD3Config:
    """Hyper-parameters of TD3; defaults are the paper's / authors' (docs/method.md, TD3)."""

    hidden_sizes: tuple[int, ...] = (400, 300)
    """Hidden layer widths of the actor and of each critic (ReLU)."""
    actor_learning_rate: float = 1e-3
    """Adam step size of the actor."""
    critic_learning_rate: float = 1e-3
    """Adam step size of the twin critics (one optimiser over both)."""
    batch_size: int = 100
    """Transitions per gradient update."""
    updates_per_transition: float = 1.0
    """Gradient updates per collected transition once the warm-up is over (the replay ratio; paper: 1). With B env
    workers each step of all of them brings ``floor(r * steps) - floor(r * (steps - B))`` updates."""
    gamma: float = 0.99
    """Discount factor."""
    n_step: int = 1
    """Env steps each stored transition spans: its reward is the discounted sum of n rewards and it bootstraps with
    gamma^n (n-step returns, ours; 1: one-step, as the paper). Fewer at an episode's end
    (:class:`~psrab.learn.replay.NStepWriter`)."""
    hindsight_goals: int = 0
    """Relabelled copies of each transition written at its episode's end, each with a goal the episode achieved at
    that step or later and the reward the task pays for it (hindsight experience replay, "future" strategy,
    Andrychowicz et al. 2017, who used 4; ours; 0: none, as the paper; :class:`~psrab.learn.replay.HindsightWriter`).
    Needs a task with a goal (pick-and-lift: the lift target, achieved by the cube), one-step returns and the local
    backend. The copies take buffer capacity and count towards ``warmup_steps`` as the transitions they are."""
    hindsight_goal_rewarded_only: bool = False
    """With ``hindsight_goals``: relabel only the transitions whose reward depends on the goal (the task's
    ``GoalRelabel.goal_rewarded``; pick-and-lift: steps that end with the cube grasped), so that copies of steps whose
    reward no goal changes (the approach) do not crowd the buffer (ours; issue 33: with copies of every step the
    pick-and-lift agents lost the grasp). False: every transition, as Andrychowicz et al."""
    tau: float = 0.001
    """Polyak factor of the target networks: target <- tau * online + (1 - tau) * target."""
    target_noise: float = 0.1
    """Std of the Gaussian target-policy smoothing noise (action units, actions in [-1, 1])."""
    target_noise_clip: float = 0.5
    """The smoothing noise is clipped to [-target_noise_clip, target_noise_clip]."""
    policy_delay: int = 2
    """d_pi: actor and target updates every d_pi-th critic update (paper: 2 reach, 20 pick-and-lift)."""
    exploration_noise: float = 0.4
    """Std of the Gaussian exploration noise added to the greedy action."""
    epsilon_start: float = 0.9
    """Share of purely random actions right after warm-up (see :func:`epsilon_schedule`)."""
    epsilon_end: float = 0.2
    """Share of purely random actions at the end of training."""
    random_action_hold: int = 1
    """Env steps for which each uniform random action of the exploration is held (ours; temporally extended
    epsilon-greedy, Dabney et al. 2021, at a fixed duration; 1: a fresh draw at every step, as the authors'). A hold
    starts with the probability that keeps the share of random steps at epsilon (:func:`hold_start_probability`).
    The warm-up's random actions are drawn afresh at every step whatever this is."""
    buffer_capacity: int = 1_000_000
    """Replay buffer capacity in transitions."""
    warmup_steps: int = 500_000
    """Transitions collected with a purely random policy before learning starts (authors: half the buffer)."""
    demo_episodes: int = 0
    """Successful scripted episodes put in the buffer before the warm-up (ours; 0: none, as the paper)."""
    demo_noise: float = 0.0
    """Std of Gaussian noise on the scripted controller's joint actions while it demonstrates (ours; DART, Laskey et
    al. 2017): the closed-loop controller then also shows how to recover from small errors. The buffer stores
    the executed, noisy action (unbiased), as for the agent's own exploration; the gripper command is not noised."""
    demo_tilt_gain: float | None = None
    """Gain (1/s) with which the pick-and-lift demonstrator steers the hand's tilt, in the nullspace of its position
    and yaw task (ours; see ``ScriptedPickAndLift``). None: it steers the whole orientation at its orientation gain,
    and so fights a bias that tilts the hand (at alpha = 1: scripted success 0.47, against 0.98 with gain 3)."""
    act_while_updating: bool = False
    """Step the envs while the last update computes (in a second thread), acting with the actor of one update call
    earlier (ours; off: the paper's order, every step acts with the newest actor)."""
    bc_weight: float = 0.0
    """Weight of behaviour cloning on the demonstrations in the actor loss (ours; 0: none, as the paper).

    When > 0 the demonstrations stay in the buffer for good, and every actor step adds, on a second batch of
    ``batch_size`` demonstration transitions, ``bc_weight * mean(filter * |pi(s) - a|^2)`` to the actor loss
    ``-mean Q1(s, pi(s)) / mean|Q1(s, pi(s))|`` (normalised as in TD3+BC, Fujimoto & Gu 2021). ``filter`` is
    Nair et al.'s (2018) Q-filter with ``bc_q_filter``: 1 where the critic rates the demonstrated action above
    the actor's, ``Q1(s, a) > Q1(s, pi(s))``, else 0, so the actor copies a demonstration only where it looks
    better; without it, 1 everywhere."""
    bc_q_filter: bool = True
    """Behaviour cloning only where the critic prefers the demonstrated action (see ``bc_weight``)."""
    critic_layer_norm: bool = False
    """Layer-normalise the critics' hidden layers (ours; Ba et al. 2016, with a learned gain per unit and no shift;
    off: the paper's critics). A lever against a diverging critic: each layer's pre-activations stay at unit scale
    whatever the inputs and weights grow to."""
    reward_bound: float | None = None
    """r_max, a bound on the task's reward per step, |r| <= r_max (ours; None: no bound, as the paper). The
    bootstrap targets are then clipped to what such rewards allow, ``|y| <= r_max / (1 - gamma)`` (needs gamma < 1),
    so the critic cannot be taught values no policy earns."""
    max_grad_norm: float | None = None
    """Clip each gradient (the critics', the actor's) to this global L2 norm before Adam (ours; None: no clipping,
    as the paper)."""
    target_min_weight: float = 1.0
    """w: the bootstrap target takes ``w * min(Q1', Q2') + (1 - w) * (Q1' + Q2') / 2`` of the target twins (ours;
    1: TD3's clipped double Q, as the paper; 0: their mean). A lever against a critic that *under*estimates: the
    minimum's pessimism is paid at every bootstrap step, so it compounds over the steps between a state and its
    rewards (weighting the twins: He & Hou 2020, WD3)."""
    conservative_weight: float = 0.0
    """beta: add ``beta * mean(Q_i(s, pi(s)) - Q_i(s, a))`` over the batch to each critic's loss, pi the online actor
    held fixed and ``a`` the stored action (ours, after CQL, Kumar et al. 2020, with the actor's action in place of
    CQL's log-sum-exp over actions; 0: none, as the paper). It lowers the critics' values at the actor's own actions
    towards those of the actions the data took, so that the actor cannot climb values no data support."""
    critics: int = 2
    """N, the critics trained (ours; 2: TD3's twins, as the paper). With N > 2 each update draws a random pair of
    the N target critics, and the bootstrap target takes that pair's minimum (weighted by ``target_min_weight``),
    while the actor ascends the mean of all N critics instead of Q1 (REDQ, Chen et al. 2021, at the replay ratio
    set here). A lever against an actor that climbs one critic's error: the N critics, drawn apart, disagree where
    the data does not pin them down, and their mean is a flatter slope to climb. Q1 remains the critic that the
    critic check and the critic row read."""
    critic_symlog: bool = False
    """Each critic's network outputs ``symlog(Q) = sign(Q) ln(1 + |Q|)`` and regresses on the symlog of its bootstrap
    target (ours, after Hafner et al. 2023's symlog targets; off: the paper's critics, which output Q). Everything that
    reads a critic (the bootstrap target, the actor, the critic check, the critic row) reads Q in reward units, the
    output mapped back by ``symexp``; the target is computed in reward units as without it, then mapped by symlog. A
    lever against a critic whose error has one absolute scale over values that span two orders of magnitude
    (pick-and-lift: ~2 far from the cube, ~500 at the target): in log units the error, and so the twins' pessimism
    and the actor's climb on it, is relative to the value. The conservative term (``conservative_weight``) then
    compares the networks' outputs, in log units."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "hidden_sizes", hidden_layer_sizes(self.hidden_sizes, "td3.hidden_sizes"))
        if self.policy_delay < 1:
            raise ValueError(f"policy_delay must be >= 1, got {self.policy_delay}")
        if not (np.isfinite(self.updates_per_transition) and self.updates_per_transition > 0):
            raise ValueError(f"updates_per_transition must be finite and > 0, got {self.updates_per_transition}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"tau must be in (0, 1], got {self.tau}")
        if self.n_step < 1:
            raise ValueError(f"n_step must be >= 1 env step, got {self.n_step}")
        if self.random_action_hold < 1:
            raise ValueError(f"random_action_hold must be >= 1 env step, got {self.random_action_hold}")
        if self.hindsight_goal_rewarded_only and not self.hindsight_goals:
            raise ValueError(
                "hindsight_goal_rewarded_only chooses the transitions to relabel: it needs hindsight_goals > 0"
            )
        if self.hindsight_goals < 0 or (self.hindsight_goals and self.n_step != 1):
            raise ValueError(
                f"hindsight_goals must be >= 0 and needs one-step returns (n_step 1), got hindsight_goals "
                f"{self.hindsight_goals} with n_step {self.n_step}"
            )
        for name in ("epsilon_start", "epsilon_end"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if self.demo_episodes < 0:
            raise ValueError(f"demo_episodes must be >= 0, got {self.demo_episodes}")
        if not self.demo_noise >= 0:
            raise ValueError(f"demo_noise must be >= 0, got {self.demo_noise}")
        if self.demo_tilt_gain is not None and not self.demo_tilt_gain >= 0:
            raise ValueError(f"demo_tilt_gain must be >= 0 1/s (or unset), got {self.demo_tilt_gain}")
        if self.bc_weight < 0 or (self.bc_weight > 0 and not self.demo_episodes):
            raise ValueError(
                f"bc_weight must be >= 0 and needs demonstrations (demo_episodes > 0), got bc_weight {self.bc_weight} "
                f"with demo_episodes {self.demo_episodes}"
            )
        if self.batch_size < 1 or self.buffer_capacity < 1 or self.warmup_steps < 0:
            raise ValueError(
                "batch_size and buffer_capacity must be >= 1 and warmup_steps >= 0, got "
                f"{self.batch_size}, {self.buffer_capacity}, {self.warmup_steps}"
            )
        if not 0.0 <= self.target_min_weight <= 1.0:
            raise ValueError(f"target_min_weight must be in [0, 1], got {self.target_min_weight}")
        if not (np.isfinite(self.conservative_weight) and self.conservative_weight >= 0):
            raise ValueError(f"conservative_weight must be finite and >= 0, got {self.conservative_weight}")
        if self.critics < 2:
            raise ValueError(f"critics must be >= 2 (the twins' minimum needs a pair), got {self.critics}")
        for name in ("reward_bound", "max_grad_norm"):
            value = getattr(self, name)
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0 (or unset), got {value}")
        if self.reward_bound is not None and self.gamma >= 1.0:
            raise ValueError(f"reward_bound bounds values by r_max / (1 - gamma) and needs gamma < 1, got {self.gamma}")
        if self.batch_size > self.buffer_capacity:
            raise ValueError(
                f"batch_size {self.batch_size} exceeds buffer_capacity {self.buffer_capacity}: the buffer could never "
                "fill a batch, so TD3 would never update"
            )


class TD3State(NamedTuple):
    """Everything TD3 learns and needs to resume: a pytree of arrays."""

    actor: MLPParams
    """Online actor, obs_dim -> hidden -> act_dim, tanh output."""
    critics: Critics
    """Online critics (the twins, or ``TD3Config.critics`` of them), obs_dim + act_dim -> hidden -> 1."""
    actor_target: MLPParams
    critics_target: Critics
    actor_opt_state: optax.OptState
    critic_opt_state: optax.OptState
    step: jax.Array
    """Number of critic updates done so far, int32 scalar."""
    key: jax.Array
    """PRNG key (``jax.random.PRNGKey``, uint32 (2,)) for the target smoothing noise."""


def _optimizer(learning_rate: float, config: TD3Config) -> optax.GradientTransformation:
    """Adam at ``learning_rate``, after global-norm clipping where ``config.max_grad_norm`` is set."""
    if config.max_grad_norm is None:
        return optax.adam(learning_rate)
    return optax.chain(optax.clip_by_global_norm(config.max_grad_norm), optax.adam(learning_rate))


def _actor_optimizer(config: TD3Config) -> optax.GradientTransformation:
    return _optimizer(config.actor_learning_rate, config)


def _critic_optimizer(config: TD3Config) -> optax.GradientTransformation:
    return _optimizer(config.critic_learning_rate, config)


def td3_init(key: jax.Array, obs_dim: int, act_dim: int, config: TD3Config) -> TD3State:
    """Fresh TD3 state: random networks, targets equal to them, zeroed Adam moments, step 0.

    Args:
        key: ``jax.random.PRNGKey(seed)``.
        obs_dim: observation size (27 reach, 35 pick-and-lift).
        act_dim: action size (8).
        config: hyper-parameters.
    """
    actor_key, q1_key, q2_key, state_key = jax.random.split(key, 4)
    actor = mlp_init(actor_key, (obs_dim, *config.hidden_sizes, act_dim))
    critic_sizes = (obs_dim + act_dim, *config.hidden_sizes, 1)
    norm = config.critic_layer_norm
    critic_keys = [q1_key, q2_key, *jax.random.split(jax.random.fold_in(key, 1), config.critics - 2)]
    critics = tuple(mlp_init(critic_key, critic_sizes, norm) for critic_key in critic_keys)
    copy = functools.partial(jax.tree_util.tree_map, jnp.array)
    return TD3State(
        actor=actor,
        critics=critics,
        actor_target=copy(actor),
        critics_target=copy(critics),
        actor_opt_state=_actor_optimizer(config).init(actor),
        critic_opt_state=_critic_optimizer(config).init(critics),
        step=jnp.zeros((), jnp.int32),
        key=state_key,
    )


def symlog(x: jax.Array) -> jax.Array:
    """``sign(x) ln(1 + |x|)``, elementwise: a critic's output for the value x with :attr:`TD3Config.critic_symlog`."""
    return jnp.sign(x) * jnp.log1p(jnp.abs(x))


def symexp(x: jax.Array) -> jax.Array:
    """``sign(x) (exp(|x|) - 1)``, elementwise, the inverse of :func:`symlog`."""
    return jnp.sign(x) * jnp.expm1(jnp.abs(x))


def critic_apply(params: MLPParams, obs: jax.Array, action: jax.Array, symlog_output: bool = False) -> jax.Array:
    """Q(s, a) in reward units: obs ``(..., obs_dim)``, action ``(..., act_dim)`` -> ``(...)``; ``symlog_output``
    (:attr:`TD3Config.critic_symlog`): the network outputs symlog(Q), mapped back here by :func:`symexp`."""
    output = mlp_apply(params, jnp.concatenate([obs, action], axis=-1), HIDDEN_ACTIVATION)[..., 0]
    return symexp(output) if symlog_output else output


@functools.partial(jax.jit, static_argnames=("symlog_output",))
def critic_action_gradient(
    critic_params: MLPParams, obs: jax.Array, action: jax.Array, symlog_output: bool = False
) -> jax.Array:
    """grad_a Q(s, a) of one critic (``symlog_output`` as in :func:`critic_apply`): obs ``(B, obs_dim)``, action
    ``(B, act_dim)`` -> ``(B, act_dim)`` (Q per action unit). Each row's Q depends on its own action only, so the
    gradient of their sum is every row's own."""
    return jax.grad(lambda a: jnp.sum(critic_apply(critic_params, obs, a, symlog_output)))(action)


@jax.jit
def act(actor_params: MLPParams, obs: jax.Array) -> jax.Array:
    """Greedy action pi(s): obs ``(..., obs_dim)`` -> action ``(..., act_dim)`` in [-1, 1]."""
    return actor_apply(actor_params, obs, HIDDEN_ACTIVATION)


def random_action(key: jax.Array, shape: tuple[int, ...]) -> jax.Array:
    """Purely random policy (warm-up): uniform in [-1, 1], ``shape`` e.g. ``(B, act_dim)``."""
    return jax.random.uniform(key, shape, jnp.float32, -1.0, 1.0)


@jax.jit
def exploration_action(
    actor_params: MLPParams, obs: jax.Array, key: jax.Array, epsilon: float, noise_std: float
) -> tuple[jax.Array, jax.Array]:
    """Exploration policy of the authors' TD3.

    For each row independently: with probability ``epsilon`` a uniform random action in [-1, 1];
    otherwise ``clip(pi(s) + N(0, noise_std^2), -1, 1)``.

    Args:
        actor_params: online actor.
        obs: ``(B, obs_dim)``.
        key: PRNG key, consumed.
        epsilon: share of random actions in [0, 1] (see :func:`epsilon_schedule`).
        noise_std: exploration noise std (config.exploration_noise, 0.4).

    Returns:
        ``(B, act_dim)`` float32 actions in [-1, 1], and ``(B,)`` bools: True where the row is uniform random.
    """
    greedy = act(actor_params, obs)
    choice_key, uniform_key, noise_key = jax.random.split(key, 3)
    noisy = jnp.clip(greedy + noise_std * jax.random.normal(noise_key, greedy.shape), -1.0, 1.0)
    uniform = random_action(uniform_key, greedy.shape)
    use_uniform = jax.random.uniform(choice_key, (*greedy.shape[:-1], 1)) < epsilon
    return jnp.where(use_uniform, uniform, noisy), use_uniform[..., 0]


def hold_start_probability(epsilon: float, hold: int) -> float:
    """Probability, at a step outside a hold, of starting to hold a random action for ``hold`` steps such that the
    long-run share of random steps is ``epsilon``: the p of ``p hold / (p hold + 1 - p) = epsilon``; ``epsilon``
    itself when ``hold`` is 1."""
    if hold == 1:
        return float(epsilon)
    return float(epsilon / (hold * (1.0 - epsilon) + epsilon))


def epsilon_schedule(step: int, total_steps: int, start: float = 0.9, end: float = 0.2) -> float:
    """Share of purely random actions: linear from ``start`` at step 0 to ``end`` at ``total_steps``.

    Constant ``end`` afterwards. ``step`` and ``total_steps`` count env steps of the exploration phase
    (the caller decides whether the warm-up is included).
    """
    if total_steps <= 0:
        raise ValueError(f"total_steps must be > 0, got {total_steps}")
    if step < 0:
        raise ValueError(f"step must be >= 0, got {step}")
    fraction = min(step / total_steps, 1.0)
    return float(start + (end - start) * fraction)


def n_step_writer(buffer: ReplayBuffer, num_envs: int, config: TD3Config) -> NStepWriter:
    """The writer of B = ``num_envs`` workers' transitions into ``buffer`` for a learner of ``config``: each spans
    ``config.n_step`` env steps and sums their rewards discounted by ``config.gamma``, the discount the update
    bootstraps with (:func:`td3_target`'s gamma^horizon). TD3's collectors (local and on Ray) and its demonstrations
    write through it, so the gamma of the rewards is the update's."""
    return NStepWriter(buffer, num_envs, config.n_step, config.gamma)


def td3_target(
    actor_target: MLPParams,
    critics_target: Critics,
    reward: jax.Array,
    next_obs: jax.Array,
    terminated: jax.Array,
    horizon: jax.Array,
    noise: jax.Array,
    *,
    gamma: float,
    target_noise: float,
    target_noise_clip: float,
    value_bound: float | None = None,
    min_weight: float = 1.0,
    pair: jax.Array | None = None,
    symlog_output: bool = False,
) -> jax.Array:
    """TD3 bootstrap target with clipped double-Q and target-policy smoothing.

    ``a' = clip(pi'(s') + clip(target_noise * noise, -c, c), -1, 1)`` and
    ``y = r + gamma^horizon * (1 - terminated) * min(Q1'(s', a'), Q2'(s', a'))`` (``r`` sums the discounted
    rewards of ``horizon`` env steps; for one-step transitions, horizon 1, the usual ``r + gamma ...``). With
    ``min_weight`` w < 1 the minimum is replaced by ``w * min + (1 - w) * mean`` of the twins. With more than two
    target critics, the twins are the ``pair`` of them.

    Args:
        actor_target, critics_target: target networks.
        reward: ``(B,)``.
        next_obs: ``(B, obs_dim)``.
        terminated: ``(B,)``, 1 for a true terminal state; truncation must be 0.
        horizon: ``(B,)``, env steps from the transition's s to s' (>= 1).
        noise: ``(B, act_dim)`` standard-normal draws (scaled by ``target_noise`` here).
        gamma, target_noise, target_noise_clip: as in :class:`TD3Config`.
        value_bound: clip the targets to [-value_bound, value_bound] (``reward_bound / (1 - gamma)``), or None.
        min_weight: :attr:`TD3Config.target_min_weight`.
        pair: ``(2,)`` int indices of the two target critics to use; needed with more than two
            (:attr:`TD3Config.critics`).
        symlog_output: the critics output symlog(Q) (:attr:`TD3Config.critic_symlog`); the target is in reward
            units either way.

    Returns:
        ``(B,)`` targets in reward units (no gradient flows through them).
    """
    smoothing = jnp.clip(target_noise * noise, -target_noise_clip, target_noise_clip)
    next_action = jnp.clip(actor_apply(actor_target, next_obs, HIDDEN_ACTIVATION) + smoothing, -1.0, 1.0)
    if len(critics_target) == 2:
        q1 = critic_apply(critics_target[0], next_obs, next_action, symlog_output)
        q2 = critic_apply(critics_target[1], next_obs, next_action, symlog_output)
    else:
        if pair is None:
            raise ValueError(f"{len(critics_target)} target critics: td3_target needs the pair of them to use")
        values = jnp.stack([critic_apply(critic, next_obs, next_action, symlog_output) for critic in critics_target])
        q1, q2 = values[pair[0]], values[pair[1]]
    twins = jnp.minimum(q1, q2)
    if min_weight != 1.0:
        twins = min_weight * twins + (1.0 - min_weight) * 0.5 * (q1 + q2)
    target = reward + gamma**horizon * (1.0 - terminated) * twins
    if value_bound is not None:
        target = jnp.clip(target, -value_bound, value_bound)
    return jax.lax.stop_gradient(target)


def _polyak(online: object, target: object, tau: float) -> object:
    return jax.tree_util.tree_map(lambda o, t: tau * o + (1.0 - tau) * t, online, target)


def actor_value(critics: Critics, obs: jax.Array, action: jax.Array, symlog_output: bool = False) -> jax.Array:
    """The value the actor ascends, in reward units: Q1 of TD3's twins, the mean of a larger ensemble
    (:attr:`TD3Config.critics`); obs ``(..., obs_dim)``, action ``(..., act_dim)`` -> ``(...)``; ``symlog_output`` as
    in :func:`critic_apply`."""
    if len(critics) == 2:
        return critic_apply(critics[0], obs, action, symlog_output)
    return jnp.mean(jnp.stack([critic_apply(critic, obs, action, symlog_output) for critic in critics]), axis=0)


def _actor_loss(
    actor: MLPParams, critics: Critics, obs: jax.Array, demos: Batch | None, config: TD3Config
) -> jax.Array:
    """The actor's loss: ``-mean Q(s, pi(s))`` of :func:`actor_value`; with demonstrations, normalised and with
    Q-filtered behaviour cloning added (see :attr:`TD3Config.bc_weight`)."""
    symlog_output = config.critic_symlog
    q = actor_value(critics, obs, actor_apply(actor, obs, HIDDEN_ACTIVATION), symlog_output)
    if demos is None:
        return -jnp.mean(q)
    demo_obs, demo_action = jnp.asarray(demos.obs), jnp.asarray(demos.action)
    imitated = actor_apply(actor, demo_obs, HIDDEN_ACTIVATION)
    squared_error = jnp.sum((imitated - demo_action) ** 2, axis=-1)
    if config.bc_q_filter:
        better = actor_value(critics, demo_obs, demo_action, symlog_output) > actor_value(
            critics, demo_obs, imitated, symlog_output
        )
        squared_error = jax.lax.stop_gradient(better) * squared_error
    cloning = jnp.mean(squared_error)
    return -jnp.mean(q) / jax.lax.stop_gradient(jnp.mean(jnp.abs(q)) + 1e-6) + config.bc_weight * cloning


def _update(
    state: TD3State, batch: Batch, config: TD3Config, demos: Batch | None = None
) -> tuple[TD3State, dict[str, jax.Array]]:
    key, noise_key = jax.random.split(state.key)
    obs = jnp.asarray(batch.obs)
    action = jnp.asarray(batch.action)
    noise = jax.random.normal(noise_key, action.shape)
    pair = None
    if config.critics > 2:
        pair = jax.random.choice(jax.random.fold_in(noise_key, 1), config.critics, (2,), replace=False)
    target = td3_target(
        state.actor_target,
        state.critics_target,
        jnp.asarray(batch.reward),
        jnp.asarray(batch.next_obs),
        jnp.asarray(batch.terminated),
        jnp.asarray(batch.horizon),
        noise,
        gamma=config.gamma,
        target_noise=config.target_noise,
        target_noise_clip=config.target_noise_clip,
        value_bound=None if config.reward_bound is None else config.reward_bound / (1.0 - config.gamma),
        min_weight=config.target_min_weight,
        pair=pair,
        symlog_output=config.critic_symlog,
    )
    regressed = symlog(target) if config.critic_symlog else target  # the critics' outputs regress on it

    def critic_loss(critics: Critics) -> tuple[jax.Array, jax.Array]:
        values = [critic_apply(critic, obs, action) for critic in critics]  # the networks' outputs
        losses = [jnp.mean((q - regressed) ** 2) for q in values]
        if config.conservative_weight:  # the actor is a constant here: the gradient is the critics' alone
            policy_action = actor_apply(state.actor, obs, HIDDEN_ACTIVATION)
            gaps = [jnp.mean(critic_apply(c, obs, policy_action) - q) for c, q in zip(critics, values, strict=True)]
            losses = [loss + config.conservative_weight * gap for loss, gap in zip(losses, gaps, strict=True)]
        return sum(losses[1:], losses[0]), values[0]

    (c_loss, q1_output), c_grads = jax.value_and_grad(critic_loss, has_aux=True)(state.critics)
    c_updates, critic_opt_state = _critic_optimizer(config).update(c_grads, state.critic_opt_state, state.critics)
    critics = optax.apply_updates(state.critics, c_updates)
    critics_updated = state._replace(critics=critics, critic_opt_state=critic_opt_state, step=state.step + 1, key=key)

    def update_actor_and_targets(state: TD3State) -> tuple[TD3State, jax.Array]:
        """The delayed step: the actor ascends Q1 (an ensemble's mean), the targets follow by Polyak averaging."""

        a_loss, a_grads = jax.value_and_grad(_actor_loss)(state.actor, state.critics, obs, demos, config)
        a_updates, actor_opt_state = _actor_optimizer(config).update(a_grads, state.actor_opt_state, state.actor)
        actor = optax.apply_updates(state.actor, a_updates)
        updated = state._replace(
            actor=actor,
            actor_opt_state=actor_opt_state,
            actor_target=_polyak(actor, state.actor_target, config.tau),
            critics_target=_polyak(state.critics, state.critics_target, config.tau),
        )
        return updated, a_loss

    def keep_actor_and_targets(state: TD3State) -> tuple[TD3State, jax.Array]:
        """Between delayed steps: actor and targets unchanged, no actor loss."""
        return state, jnp.float32(jnp.nan)

    actor_updated = critics_updated.step % config.policy_delay == 0
    new_state, a_loss = jax.lax.cond(actor_updated, update_actor_and_targets, keep_actor_and_targets, critics_updated)
    metrics = {
        "critic_loss": c_loss,
        "actor_loss": a_loss,
        "actor_updated": actor_updated,
        "q1_mean": jnp.mean(symexp(q1_output) if config.critic_symlog else q1_output),
        "target_mean": jnp.mean(target),
    }
    return new_state, metrics


@functools.partial(jax.jit, static_argnames=("config",))
def td3_update(state: TD3State, batch: Batch, config: TD3Config) -> tuple[TD3State, dict[str, jax.Array]]:
    """One TD3 gradient step (jitted, pure).

    Always updates the critics (the twins, or the ensemble); on every ``config.policy_delay``-th call (counted by
    ``state.step`` after its increment, as in Fujimoto's code) also the actor and, by Polyak averaging, the targets.

    Args:
        state: current :class:`TD3State`.
        batch: a :class:`~psrab.learn.replay.Batch` with leading shape ``(batch_size,)``.
        config: hyper-parameters (static: a new config recompiles).

    Returns:
        ``(new_state, metrics)``; metrics are scalars ``critic_loss``, ``actor_loss`` (NaN when the actor
        was not updated), ``actor_updated`` (bool), ``q1_mean``, ``target_mean``.
    """
    return _update(state, batch, config)


@functools.partial(jax.jit, static_argnames=("config",), donate_argnames=("state",))
def td3_update_steps(
    state: TD3State, batches: Batch, config: TD3Config, demos: Batch | None = None
) -> tuple[TD3State, dict[str, jax.Array]]:
    """Several :func:`td3_update` steps in one jitted call (``lax.scan`` over the leading axis).

    ``state`` is DONATED: the new state is written into its buffers instead of a freshly allocated
    ~6 MB one (paper sizes), whose first-touch page faults cost ~30% of a one-update call on CPU (less
    when many updates share a call). Use only the returned state afterwards,
    ``state, metrics = td3_update_steps(state, ...)``; JAX raises on any use of the old one. A leaf still
    viewed by a numpy array (``np.asarray``) is copied instead of reused, so such views stay valid.
    Results are bit-identical to the undonated call. :func:`td3_update` does not donate.

    Args:
        batches: a :class:`~psrab.learn.replay.Batch` with leading shape ``(num_updates, batch_size)``,
            e.g. ``buffer.sample(rng, config.batch_size, num_batches=B)`` after one step of B env workers.
        demos: demonstration batches of the same shape for behaviour cloning (with ``config.bc_weight > 0``).

    Returns:
        ``(new_state, metrics)`` with each metric of shape ``(num_updates,)``.
    """
    if demos is None:
        return jax.lax.scan(lambda s, b: _update(s, b, config), state, batches)
    return jax.lax.scan(lambda s, bd: _update(s, bd[0], config, bd[1]), state, (batches, demos))


def td3_state_to_arrays(state: TD3State) -> dict[str, np.ndarray]:
    """Flat ``{name: np.ndarray}`` view of a state, e.g. ``"actor.0.W"``, for ``np.savez``."""
    return pytree_to_arrays(state)


def td3_state_from_arrays(arrays: dict[str, npt.ArrayLike], obs_dim: int, act_dim: int, config: TD3Config) -> TD3State:
    """Rebuild a :class:`TD3State` from :func:`td3_state_to_arrays` output (e.g. an ``np.load``-ed ``.npz``).

    Raises:
        ValueError: if names or shapes do not match a state for ``obs_dim``, ``act_dim`` and ``config``.
    """
    template = jax.eval_shape(lambda: td3_init(jax.random.PRNGKey(0), obs_dim, act_dim, config))
    return pytree_from_arrays(arrays, template)
