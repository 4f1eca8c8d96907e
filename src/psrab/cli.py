"""The ``psrab`` command: train, evaluate, render and view runs, run and report experiments (``psrab --help``;
``psrab COMMAND --help`` for one command's options).

psrab train ALGORITHM TASK [--bias OBJECTIVE] [--robot panda|iiwa14] [--preset quick|paper] [--seed N]
    [--any.config-field V]
psrab train --resume runs/NAME
psrab config show ALGORITHM TASK [--preset quick|paper] [--bias OBJECTIVE] [--any.config-field V] [--explain]
psrab config show --spec configs/SPEC.toml [--run NAME] [--preset quick|paper] [--explain]
psrab evaluate RUN [--episodes N] [--policy last|best] [--final]
psrab render RUN [RUN_B] [--out episode.mp4] [--seed S] [--episodes N] [--width W --height H] [--policy last|best]
psrab view RUN [--episodes N] [--seed S] [--steps N] [--policy last|best]
psrab experiment configs/SPEC.toml [--budget quick|paper] [--out experiments] [--shard K/N]
psrab report EXPERIMENT [EXPERIMENT ...] [--out report] [--no-filmstrips]
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import io
import json
import math
import sys
import time
from pathlib import Path
from typing import NoReturn, get_args

import tyro

from psrab.envs.registration import TASKS
from psrab.run.config import (
    Algorithm,
    BiasName,
    PresetName,
    TrainConfig,
    preset,
    read_run_config,
    replace,
    to_dict,
)
from psrab.run.presets import DEFAULT_PRESET
from psrab.run.seeds import VALIDATION_SEED


class CommandParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors raise ``ValueError`` (so they end in one ``psrab: error:`` line)."""

    def error(self, message: str) -> NoReturn:
        raise ValueError(f"{message} (see {self.prog} --help)")


def _train(argv: list[str]) -> None:
    parser = CommandParser(
        prog="psrab train",
        description="Train TD3 or OpenAI-ES on a psrab task, then run its final greedy episodes (for psrab evaluate "
        "--final and psrab report); every other TrainConfig field is an option (see `psrab train td3 reach --help`).",
        add_help=False,
    )
    _add_run_arguments(parser)
    parser.add_argument("--resume", type=Path, help="continue the run in this folder")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--total-episodes", type=int, help="training episodes in all (with --resume: extends a run)")
    known, rest = parser.parse_known_args(argv)
    from psrab.run.train import train

    if known.resume is not None:
        if rest or known.algorithm or known.task:
            given = " ".join([*filter(None, [known.algorithm, known.task]), *rest])
            raise ValueError(f"with --resume, only --total-episodes may be given, got {given}")
        saved = read_run_config(known.resume)
        run_dir = train(  # in the folder named, also when it was copied or renamed from the one its config names
            replace(saved, runs_dir=str(known.resume.parent), run_name=known.resume.name),
            resume=True,
            show_progress=not known.no_progress,
            extend_to=known.total_episodes,
        )
    else:
        if known.total_episodes is not None:
            rest = [*rest, "--total-episodes", str(known.total_episodes)]
        config, _ = _run_config(parser, known, rest)
        run_dir = train(config, show_progress=not known.no_progress)
    finish_trained_run(run_dir, show_progress=not known.no_progress)
    print(f"run written to {run_dir}")
    print(run_summary(run_dir))


def finish_trained_run(run_dir: Path, show_progress: bool) -> None:
    """Write the final episodes of the run trained in ``run_dir`` (as psrab experiment does, ``finish_run``: as many
    greedy episodes of its last policy as a validation has, on the validation seeds), unless it has them: the run is
    then finished for ``psrab evaluate --final`` and ``psrab report`` too. ``show_progress``: say so on stderr
    first."""
    from psrab.run.experiment import finish_run
    from psrab.run.final_measures import FINAL_EPISODES_FILE, is_finished

    if is_finished(run_dir):
        return
    config = replace(read_run_config(run_dir), runs_dir=str(run_dir.parent), run_name=run_dir.name)
    episodes = config.validation.episodes
    if show_progress:
        print(f"final episodes: running {episodes} greedy episodes of the last policy ...", file=sys.stderr, flush=True)
    started = time.perf_counter()
    finish_run(config, episodes)
    print(
        f"final episodes: {episodes} greedy episodes of the last policy written to {run_dir / FINAL_EPISODES_FILE} "
        f"and final_measures.npz ({time.perf_counter() - started:.0f} s)"
    )


def _add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """ALGORITHM, TASK, ``--bias`` and ``--preset``: how ``train`` and ``config show`` name a run's config."""
    parser.add_argument("algorithm", nargs="?", choices=get_args(Algorithm))
    parser.add_argument("task", nargs="?", help=f"{', '.join(TASKS)}, or a Gymnasium id (e.g. Pusher-v5)")
    parser.add_argument("--bias", default="none", choices=get_args(BiasName))
    parser.add_argument("--preset", choices=get_args(PresetName), help=f"default: {DEFAULT_PRESET}")


def _run_config(parser: CommandParser, known: argparse.Namespace, rest: list[str]) -> tuple[TrainConfig, TrainConfig]:
    """The config of ``known``'s ALGORITHM and TASK with ``--bias`` and the options ``rest`` over its preset, and
    that preset's config (what the command line changed)."""
    if known.algorithm is None or known.task is None:
        algorithms, tasks = ", ".join(get_args(Algorithm)), ", ".join(TASKS)
        parser.error(f"give ALGORITHM ({algorithms}) and TASK ({tasks}, or a Gymnasium id)")
    defaults = preset(known.preset or DEFAULT_PRESET, known.algorithm, known.task)
    biased = replace(defaults, bias=dataclasses.replace(defaults.bias, objective=known.bias))
    return parse_config(biased, rest, prog=f"{parser.prog} {known.algorithm} {known.task}"), defaults


def _config(argv: list[str]) -> None:
    parser = CommandParser(
        prog="psrab config show",
        description="Print the config `psrab train` would run, as JSON; with --explain, each field with its value "
        "and where it came from (default, preset, task change, spec or command line). Every TrainConfig field is an "
        "option, as for train. With --spec, the config of one run of an experiment spec (--run names it).",
        add_help=False,
    )
    if not argv or argv[0] != "show":
        parser.error(f"give the subcommand show, got {argv[0] if argv else 'nothing'!r}")
    if "--spec" in argv:  # the spec names ALGORITHM, TASK and the bias: no positional to take an option's value
        parser.add_argument(
            "--preset", choices=get_args(PresetName), help=f"the spec's budget (default: {DEFAULT_PRESET})"
        )
        parser.add_argument("--spec", type=Path, help="configs/<spec>.toml: show one of its runs")
        parser.add_argument("--run", help="the run's name (default: the spec's first run)")
    else:
        _add_run_arguments(parser)
    parser.add_argument("--explain", action="store_true", help="each field's value, source and reason")
    known, rest = parser.parse_known_args(argv[1:])
    spec_base = None
    if "--spec" in argv:
        defaults, spec_base = _spec_run(parser, known)
        config = parse_config(defaults, rest, prog=f"{parser.prog} --spec {known.spec}")
    else:
        config, defaults = _run_config(parser, known, rest)
    from psrab.run.config_sources import explain, explanation

    if known.explain:
        print(explanation(explain(config, defaults, preset_given=known.preset is not None, spec=spec_base)))
    else:
        print(json.dumps(to_dict(config), indent=2))


def _spec_run(parser: CommandParser, known: argparse.Namespace) -> tuple[TrainConfig, TrainConfig]:
    """The run ``known.run`` of the spec ``known.spec`` under the budget ``known.preset``, and the preset's config it
    was made from."""
    from psrab.run.experiment import load_spec

    spec = load_spec(known.spec)
    runs = {config.name: config for config in spec.runs(known.preset or DEFAULT_PRESET, "experiments")}
    name = known.run or next(iter(runs))
    if name not in runs:
        parser.error(f"spec {spec.name!r} has no run {name!r}; its runs are {', '.join(runs)}")
    run = runs[name]
    return run, replace(preset(run.preset, run.algorithm, run.task), robot=run.robot)


def parse_config(defaults: TrainConfig, args: list[str], prog: str) -> TrainConfig:
    """``args`` (``--td3.gamma 0.9 ...``) over ``defaults``; a bad option or value raises ``ValueError`` with tyro's
    message as one line (``--help`` prints the help and exits as usual)."""
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured):
            return tyro.cli(TrainConfig, default=defaults, args=args, prog=prog)
    except SystemExit as exit_:
        if not exit_.code:
            raise
        raise ValueError(f"{tyro_message(captured.getvalue())} (see {prog} --help)") from None


def tyro_message(text: str) -> str:
    """The first section of a tyro error box as one line, without the box and the ``Error parsing`` prefix
    (the whole text on one line if it holds no box)."""
    lines = []
    for line in text.splitlines():
        if not line.strip().startswith("│"):
            continue
        content = line.strip().strip("│").strip()
        if content and set(content) == {"─"}:
            break
        lines.append(content)
    message = " ".join(filter(None, lines)) or " ".join(text.split())
    for prefix in ("Error parsing TrainConfig: ", "Error parsing "):
        message = message.removeprefix(prefix)
    return message


def run_summary(run_dir: Path) -> str:
    """The last validation of a run, labelled: success, final-step success, L1, table contact, wall time (a task
    without success or table, a Gymnasium env's: its return and L1)."""
    with (run_dir / "metrics.csv").open() as file:
        last = {key: float(value) for key, value in list(csv.DictReader(file))[-1].items()}
    measures = (
        f"success {last['val_success_rate']:.2f}, final-step success {last['val_final_success_rate']:.2f}, "
        f"L1 {last['val_l1']:.3f}, table contact {last['val_table_contact_rate']:.2f}"
        if math.isfinite(last["val_success_rate"])
        else f"return {last['val_episode_return']:.2f}, L1 {last['val_l1']:.3f}"
    )
    return (
        f"last validation after {int(last['episodes'])} episodes ({int(last['env_steps'])} env steps, "
        f"{last['wall_time_s']:.0f} s of training): {measures}"
    )


def _evaluate(argv: list[str]) -> None:
    parser = CommandParser(prog="psrab evaluate", description="Greedy episodes of a finished run.")
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument(
        "--final",
        action="store_true",
        help="instead: (re)measure the final episodes' joint positions and hand angles into final_measures.npz "
        "with the last policy, for psrab report, and add the aggregates final_episodes.npz lacks (sum_reward_ctrl); "
        "not where the episodes no longer reproduce the stored ones (a warning says so)",
    )
    add_policy_option(parser)
    args = parser.parse_args(argv)
    if args.final:
        from psrab.run.experiment import measure_finished_run

        print(f"wrote {measure_finished_run(args.run)}")
        return
    from psrab.run.evaluate import evaluate_run

    metrics = evaluate_run(args.run, args.episodes, args.policy)
    print(json.dumps(metrics, indent=2))


def _render(argv: list[str]) -> None:
    parser = CommandParser(
        prog="psrab render",
        description="Record greedy episodes of a run, or of two runs of one task side by side on the same task "
        "seeds, with L1 and success drawn on the frames.",
    )
    parser.add_argument("runs", type=Path, nargs="+", metavar="RUN", help="one run folder, or two to compare")
    parser.add_argument("--out", type=Path, default=Path("episode.mp4"))
    parser.add_argument("--seed", type=int, default=VALIDATION_SEED, help="task seed of the first episode")
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--width", type=int, default=480, help="width of one panel (px)")
    parser.add_argument("--height", type=int, default=360, help="height of a panel (px)")
    add_policy_option(parser)
    args = parser.parse_args(argv)
    from psrab.run.video import render_runs

    out = render_runs(args.runs, args.out, args.seed, args.episodes, args.width, args.height, args.policy)
    print(f"wrote {out}")


def _view(argv: list[str]) -> None:
    parser = CommandParser(
        prog="psrab view",
        description="Watch greedy episodes of a run live in a MuJoCo window (needs a display). Keys: space "
        "pause/resume, right arrow one step while paused, B bias on/off; close the window to quit.",
    )
    parser.add_argument("run", type=Path)
    parser.add_argument("--episodes", type=int, default=0, help="episodes to play (0: until the window is closed)")
    parser.add_argument("--seed", type=int, default=VALIDATION_SEED, help="task seed of the first episode")
    parser.add_argument("--steps", type=int, default=0, help="stop after this many control steps (0: no limit)")
    add_policy_option(parser)
    args = parser.parse_args(argv)
    from psrab.run.view import view_run

    print(f"played {view_run(args.run, args.episodes, args.seed, args.steps, args.policy)} steps")


def add_policy_option(parser: argparse.ArgumentParser) -> None:
    """``--policy last|best``: which of a run's policies to use (default: last)."""
    parser.add_argument(
        "--policy",
        default="last",
        choices=("last", "best"),
        help="the run's last policy (policy.npz, default) or its best validated one (policy_best.npz)",
    )


def _experiment(argv: list[str]) -> None:
    parser = CommandParser(
        prog="psrab experiment", description="Run every run of a spec; finished runs are skipped, interrupted resumed."
    )
    parser.add_argument("spec", type=Path, help="configs/<spec>.toml")
    parser.add_argument("--budget", default=DEFAULT_PRESET, choices=get_args(PresetName))
    parser.add_argument("--out", type=Path, default=Path("experiments"), help="experiments are written here")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument(
        "--shard", default="0/1", help="K/N: run only every N-th run from the K-th (N processes share a spec)"
    )
    args = parser.parse_args(argv)
    from psrab.run.experiment import load_spec, parse_shard, run_experiment

    spec = load_spec(args.spec)
    run_experiment(spec, args.budget, args.out, show_progress=not args.no_progress, shard=parse_shard(args.shard))
    print(f"experiment written to {args.out / spec.name}; report it with: psrab report {args.out / spec.name}")


def _report(argv: list[str]) -> None:
    parser = CommandParser(
        prog="psrab report", description="report.md with figures from experiments or from runs of psrab train."
    )
    parser.add_argument(
        "experiments",
        type=Path,
        nargs="+",
        help="folders of finished runs: an experiment's (psrab experiment) or psrab train's (runs)",
    )
    parser.add_argument("--out", type=Path, default=Path("report"))
    parser.add_argument("--no-filmstrips", action="store_true", help="skip rendering final episodes")
    args = parser.parse_args(argv)
    from psrab.report.report import write_report

    print(f"wrote {write_report(args.experiments, args.out, filmstrip_episodes=not args.no_filmstrips)}")


USER_ERRORS = (ValueError, OSError)
"""What a user can cause: bad values, configs, specs and checkpoints (ValueError, CheckpointError included),
missing or unreadable files and folders (OSError: FileNotFoundError, FileExistsError, ...), no display."""

COMMANDS = {
    "train": _train,
    "evaluate": _evaluate,
    "render": _render,
    "view": _view,
    "experiment": _experiment,
    "report": _report,
    "config": _config,
}


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``psrab`` command."""
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        raise SystemExit(0 if argv else 2)
    if argv[0] not in COMMANDS:
        print(f"psrab: error: unknown command {argv[0]!r}; choose one of {', '.join(COMMANDS)}", file=sys.stderr)
        raise SystemExit(2)
    try:
        COMMANDS[argv[0]](argv[1:])
    except USER_ERRORS as error:  # a mistake of the user's (a path, a value, a file): one line, no traceback
        print(f"psrab: error: {error}", file=sys.stderr)
        raise SystemExit(2) from None


if __name__ == "__main__":
    main()
