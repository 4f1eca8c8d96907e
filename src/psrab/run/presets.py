"""The presets ``paper`` and ``quick`` as data: one entry per value a preset sets, with its one-line reason.

``paper`` holds every value docs/method.md gives (the authors' code where the paper is silent, *ours* where both are);
most of them are the dataclasses' own defaults (``TD3Config``, ``ESConfig``, ``ValidationConfig``), and
``PRESETS`` lists only those that depend on the algorithm or task. ``quick`` learns the reach task on 2 CPU cores in
minutes; it is applied over ``paper`` and each field it changes is an entry. The measured evidence behind each
entry is a section of ``docs/results/presets.md`` (:func:`evidence_link`); ``psrab.run.preset_tables`` renders the
README's tables from the same entries.

An entry applies to a run when its ``algorithm`` and ``task`` are empty or equal to the run's. For one field the
entry that applies last wins: ``quick`` over ``paper``, then a task's entry over an algorithm's over one for every
run (:func:`preset_entries`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from psrab.envs.registration import TASKS

PRESET_NAMES = ("paper", "quick")
"""The presets, in the order they are applied: ``quick`` changes ``paper``."""
PresetName = Literal[*PRESET_NAMES]
DEFAULT_PRESET: PresetName = "quick"
"""The preset of ``TrainConfig()``, of ``psrab train`` without ``--preset`` and of ``psrab experiment``'s budget."""
ALGORITHMS = ("td3", "es")
"""The learners, as ``TrainConfig.algorithm`` names them."""
EVIDENCE_FILE = "docs/results/presets.md"
"""Where the measured evidence for each entry lives (one section per entry), relative to the repository root."""


@dataclass(frozen=True)
class PresetValue:
    """One value a preset sets: ``field`` (a ``TrainConfig`` path, e.g. ``td3.gamma``) is ``value`` in ``preset``
    for runs of ``algorithm`` on ``task`` (None: every algorithm, every task), because of ``reason``."""

    preset: PresetName
    field: str
    value: Any
    reason: str
    """One line; the figures behind it are in the entry's section of ``EVIDENCE_FILE``."""
    algorithm: str | None = None
    task: str | None = None

    def __post_init__(self) -> None:
        if self.preset not in PRESET_NAMES:
            raise ValueError(f"preset {self.preset!r} of {self.field} is not one of {PRESET_NAMES}")
        if self.algorithm is not None and self.algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm {self.algorithm!r} of {self.field} is not one of {ALGORITHMS}")
        if self.task is not None and self.task not in TASKS:
            raise ValueError(f"task {self.task!r} of {self.field} is not one of {tuple(TASKS)}")

    def applies(self, algorithm: str, task: str) -> bool:
        """Whether the entry is part of a run of ``algorithm`` on ``task``."""
        return self.algorithm in (None, algorithm) and self.task in (None, task)

    @property
    def scope(self) -> str:
        """The runs it matters to, in words: ``TD3 on reach``, ``ES``, ``pick-and-lift``, or ``every run`` (a field of
        one learner's, e.g. ``td3.tau``, set for every run matters to that learner's runs only)."""
        learner = self.algorithm or next((name for name in ALGORITHMS if self.field.startswith(f"{name}.")), None)
        algorithm = learner.upper() if learner else ""
        if algorithm and self.task:
            return f"{algorithm} on {self.task}"
        return algorithm or self.task or "every run"

    @property
    def anchor(self) -> str:
        """The id of the entry's section in ``EVIDENCE_FILE``, e.g. ``quick-td3-reach-td3-gamma``."""
        parts = [self.preset, self.algorithm, self.task, self.field.replace(".", "-").replace("_", "-")]
        return "-".join(part for part in parts if part)


_GROUPS: dict[tuple[PresetName, str | None, str | None], tuple[tuple[str, Any, str], ...]] = {
    ("paper", "td3", None): (
        ("total_episodes", 100_000, "ours: the paper's Fig. 2 axis is not legible in the extracted text"),
        ("num_envs", 20, "ours: TD3 actor workers stepped together"),
    ),
    ("paper", "es", None): (
        ("total_episodes", 1_024_000, "ours: 2000 generations of 128 offspring x 4 episodes"),
        ("num_envs", 64, "ours: the ES evaluation batch, half a population of 128"),
    ),
    ("paper", None, "pick-and-lift"): (
        ("td3.policy_delay", 20, "the paper: d_pi = 20 on pick-and-lift (2 on reach)"),
        ("grasp", "attach", "RLBench, the paper's simulator, attaches a grasped object"),
    ),
    ("quick", "td3", None): (
        ("total_episodes", 1_600, "a few CPU minutes instead of days"),
        ("validation.interval_episodes", 160, "a curve of ~10 points over the short run"),
    ),
    ("quick", "es", None): (
        ("total_episodes", 12_800, "a few CPU minutes instead of days"),
        ("validation.interval_episodes", 1_280, "a curve of ~10 points over the short run"),
    ),
    ("quick", None, None): (
        ("validation.episodes", 100, "1000 greedy episodes would cost more than the training"),
        ("td3.hidden_sizes", (256, 256), "cheaper updates on 2 cores"),
        ("td3.buffer_capacity", 200_000, "holds the whole quick run"),
        ("td3.warmup_steps", 4_000, "half the buffer (1e6 / 2) would exceed the whole quick run"),
        ("td3.tau", 0.005, "Fujimoto's default: targets follow faster in a short run"),
        ("td3.epsilon_start", 0.5, "a short run must act on its own policy sooner: 35-60% success against 5%"),
        ("td3.epsilon_end", 0.05, "as td3.epsilon_start"),
        ("es.population_size", 32, "a generation in about a second"),
        ("es.episodes_per_offspring", 2, "keeps N > 1 (the paper's fix) at half the cost"),
        ("es.hidden_sizes", (64, 64), "fewer parameters: ES gradients converge faster in a short run"),
        ("es.normalize_observations", True, "ES then sees the target (in metres): success 0.48 against 0.10"),
    ),
    ("quick", "td3", "reach"): (
        ("td3.hidden_sizes", (64, 64), "with the three below, success 0.9 after 29-42 s of training against 123 s"),
        ("td3.batch_size", 256, "64-64 at batch 100 levelled off at 0.7-0.8 success"),
        ("td3.gamma", 0.95, "64-64 with gamma 0.99 ended at 0.34-0.91 success, with 0.95 at 0.98-1.00"),
        ("td3.warmup_steps", 1_000, "0.9 success after 35k steps against 42k with the 4000-step warm-up"),
    ),
    ("quick", "td3", "pick-and-lift"): (
        ("total_episodes", 6_000, "600k env steps: ~20-35 min per run beside a second one on 2 cores"),
        ("validation.interval_episodes", 300, "a curve of 20 points"),
        ("validation.episodes", 50, "100-step episodes: 50 greedy episodes cost 5k steps per point"),
        ("td3.policy_delay", 2, "weak evidence, one seed each: best reward per step 0.53 with 20, 0.83-1.31 with 2"),
        ("td3.gamma", 0.95, "with 0.99 the critic overestimated ~85x, with 0.95 ~6x"),
        ("td3.hidden_sizes", (64, 64), "a step 2.2x cheaper at batch 256; success 0.83 / 0.74 against 0.75 / 0.77"),
        ("td3.batch_size", 256, "as on reach: 64-64 networks learn at batch 256, not at 100"),
        ("td3.buffer_capacity", 500_000, "the 100k demonstration transitions, kept for good, and the newest 400k"),
        ("td3.demo_episodes", 1000, "ours: scripted successes in the warm-up buffer (cloning 1000 noisy: 0.28-0.50)"),
        ("td3.demo_noise", 0.1, "ours (DART): the demonstrations also show recoveries (cloning 0.25 against 0-0.05)"),
        ("td3.demo_tilt_gain", 3.0, "ours: the demonstrator leaves the tilt to the bias (success 0.98 against 0.47)"),
        ("td3.bc_weight", 2.5, "ours: the actor clones the demonstrations (success 0.68 against 0.01 without)"),
        ("td3.bc_q_filter", False, "the critic overrates the actor: Nair's Q-filter passed 3% of the demonstrations"),
    ),
}
"""The entries grouped by (preset, algorithm, task): the values of one field and scope, with their one-line reasons."""

PRESETS: tuple[PresetValue, ...] = tuple(
    PresetValue(name, field, value, reason, algorithm, task)
    for (name, algorithm, task), entries in _GROUPS.items()
    for field, value, reason in entries
)
"""Every value a preset sets beyond the dataclasses' defaults, in the order the README lists them."""


def preset_entries(name: str, algorithm: str, task: str) -> dict[str, PresetValue]:
    """The entries that make preset ``name`` for ``algorithm`` on ``task``, by field path (the one that wins for each).

    A task that is not psrab's (a Gymnasium id, checked by ``TrainConfig``) gets the entries for every task.

    Raises:
        ValueError: naming the preset or algorithm when it is unknown.
    """
    for kind, value, names in (("preset", name, PRESET_NAMES), ("algorithm", algorithm, ALGORITHMS)):
        if value not in names:
            raise ValueError(f"unknown {kind} {value!r}; choose {_phrase(names)}")
    layers = PRESET_NAMES[: PRESET_NAMES.index(name) + 1]  # type: ignore[arg-type]
    applying = [entry for entry in PRESETS if entry.preset in layers and entry.applies(algorithm, task)]
    applying.sort(key=lambda entry: (layers.index(entry.preset), entry.task is not None, entry.algorithm is not None))
    return {entry.field: entry for entry in applying}


def evidence_link(entry: PresetValue, base: str = "") -> str:
    """The link to the entry's evidence: ``base + EVIDENCE_FILE#anchor`` (``base``: the path to the repository root)."""
    return f"{base}{EVIDENCE_FILE}#{entry.anchor}"


def format_value(value: Any) -> str:
    """A value as the README's tables show it: tuples as ``64, 64`` (empty: ``()``), the rest as Python prints it."""
    if isinstance(value, tuple):
        return ", ".join(map(str, value)) if value else "()"
    return str(value)


def _phrase(names: tuple[str, ...]) -> str:
    """``names`` as a phrase: ``"a, b or c"``."""
    return " or ".join(filter(None, [", ".join(names[:-1]), names[-1]]))
