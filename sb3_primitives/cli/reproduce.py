"""``sb3-primitives reproduce``: run the paper's experiments (resumable) and report them.

::

    sb3-primitives reproduce fourrooms_continual --methods primitives flat_transfer --seeds 0 1 2 3 4 \\
        --budget 200000 --out results --n-jobs 2
    sb3-primitives reproduce bandits --seeds 0 1 2 --out results --backend ray --address auto
    sb3-primitives reproduce --report results
    sb3-primitives reproduce --list
"""

from __future__ import annotations

import argparse
import ast
import signal
import sys
from typing import Any

from sb3_primitives.cli.errors import CLIError, at_least, warn
from sb3_primitives.common.checks import OptionError


def _key_values(items: list[str], option: str) -> dict[str, Any]:
    parsed: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise CLIError(f"{option} takes KEY=VALUE items (KEY a Python identifier), got {item!r}")
        try:
            parsed[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            parsed[key] = text  # a plain string
    return parsed


def list_experiments() -> str:
    """:return: One paragraph per experiment: name, title, phases, default methods, budgets"""
    from sb3_primitives.experiments.definitions import EXPERIMENTS, METHODS

    lines = []
    for exp in EXPERIMENTS.values():
        phases = " -> ".join(
            f"{p.name} ({p.env_id}{'' if p.threshold is None else f', threshold {p.threshold:.0%}'})" for p in exp.phases
        )
        lines += [
            f"{exp.name}: {exp.title}",
            f"  phases: {phases}",
            f"  default methods: {', '.join(exp.default_methods)}"
            f"; default budget {exp.default_budget} frames per phase (paper {exp.paper_budget})",
        ]
        for method, why in exp.unsupported.items():
            lines.append(f"  not for {method}: {why}")
    lines.append("methods: " + "; ".join(f"{m.name}: {m.description}" for m in METHODS.values()))
    return "\n".join(lines)


def _warn(line: str) -> None:
    warn("reproduce", line)


def run_reproduce(args: argparse.Namespace) -> int:
    """The ``reproduce`` sub-command (``func`` of its parser)."""
    from sb3_primitives.common import progress as bars
    from sb3_primitives.experiments import report, runner
    from sb3_primitives.experiments.definitions import Protocol, get_experiment

    if args.list:
        print(list_experiments())
        return 0
    if args.report is not None:
        if args.experiment is not None:
            raise CLIError("--report DIR reports a results folder: give no EXPERIMENT with it")
        try:
            written = report.write_report(args.report, warn=_warn)
        except OptionError as error:
            raise CLIError(str(error)) from None
        print("wrote " + ", ".join(str(p) for p in written))
        return 0
    if args.experiment is None:
        raise CLIError("give an EXPERIMENT to run (see --list), or --report DIR")
    if args.out is None:
        raise CLIError("--out DIR is required to run an experiment (the results folder; a rerun continues it)")
    if args.backend != "ray" and args.address is not None:
        raise CLIError("--address is a Ray option: use it with --backend ray")
    if args.backend == "ray" and args.n_jobs != 1:
        raise CLIError("--n-jobs is the local backend's: with --backend ray, Ray's resources decide (one task per run)")
    try:
        experiment = get_experiment(args.experiment)
        kwargs: dict[str, Any] = dict(
            n_eval_episodes=args.eval_episodes,
            n_eval_envs=args.eval_envs,
            deterministic=args.deterministic,
            env_kwargs=_key_values(args.env_kwargs, "--env-kwargs"),
            hyperparams=_key_values(args.hyperparams, "--hyperparams"),
        )
        if args.eval_freq is not None:
            kwargs["eval_freq"] = args.eval_freq
        protocol = Protocol.default(experiment, args.budget, **kwargs)
        specs = runner.make_specs(experiment, args.methods, args.seeds, protocol)
        for spec in specs:
            runner._check_config(spec.folder(args.out), spec.config())
    except OptionError as error:
        raise CLIError(str(error)) from None
    print(
        f"{experiment.name}: {len(specs)} runs ({', '.join(dict.fromkeys(s.method for s in specs))} x seeds "
        f"{list(args.seeds)}), {protocol.budget} frames per phase, evaluation every {protocol.eval_freq} frames on "
        f"{protocol.n_eval_episodes} episodes -> {args.out}",
        flush=True,
    )

    def progress(outcome: dict[str, Any]) -> None:
        extra = f": {outcome['error']}" if outcome["status"] in ("failed", "retrying") else ""
        bars.write(f"  {outcome['status']:8s} {outcome['folder']}{extra}")

    if args.progress_bar and not bars.has_tqdm():
        raise CLIError("--progress-bar needs tqdm: pip install 'sb3-primitives[extra]' (or tqdm)")
    show = bars.wants_progress(args.progress_bar, args.verbose)
    try:
        outcomes = runner.run_all(
            specs, args.out, args.n_jobs, args.backend, args.address, progress=progress, progress_bar=show and bars.has_tqdm()
        )
    except OptionError as error:
        raise CLIError(str(error)) from None
    except KeyboardInterrupt as error:
        print("interrupted: every run keeps its last checkpoint; the same command continues them", file=sys.stderr)
        return 128 + (signal.SIGTERM if isinstance(error, runner.Terminated) else signal.SIGINT)
    failed = [o for o in outcomes if o["status"] == "failed"]
    if not args.no_report:
        try:
            written = report.write_report(args.out, warn=_warn)
            print("wrote " + ", ".join(str(p) for p in written if p.suffix == ".md"))
        except OptionError as error:
            print(f"no report: {error}", file=sys.stderr)
    if failed:
        print(f"{len(failed)} of {len(outcomes)} runs failed (traceback in each folder's error.txt)", file=sys.stderr)
        return 1
    return 0


def register(subparsers: Any) -> None:
    """Add the ``reproduce`` sub-command to ``sb3-primitives``' parser."""
    p = subparsers.add_parser(
        "reproduce",
        help="run the paper's experiments (methods x seeds, resumable, local pool or Ray) and report them",
        description=__doc__.split("::")[0].strip() + " Each (experiment, method, seed) is a folder "
        "<out>/<experiment>/<method>/seed_<n> with config, versions, curve.csv and result.json; a rerun skips finished "
        "runs and continues interrupted ones from their checkpoints.",
    )
    p.add_argument("experiment", nargs="?", default=None, help="experiment to run (see --list)")
    p.add_argument("--methods", nargs="+", default=None, help="methods (default: the experiment's)")
    p.add_argument("--seeds", nargs="+", type=at_least(0), default=[0, 1, 2, 3, 4], help="seeds (default 0-4)")
    p.add_argument("--budget", type=at_least(1), default=None, help="frames per phase (default: the experiment's)")
    p.add_argument("--eval-freq", type=at_least(1), default=None, help="frames between evaluations (default budget/5)")
    p.add_argument("--eval-episodes", type=at_least(1), default=500, help="episodes per evaluation (paper: 500)")
    p.add_argument("--eval-envs", type=at_least(1), default=10, help="parallel evaluation envs (paper: 10)")
    p.add_argument("--deterministic", action="store_true", help="evaluate deterministically (default: as in training)")
    p.add_argument("--env-kwargs", nargs="+", default=[], metavar="KEY=VALUE", help="keyword arguments of every env")
    p.add_argument("--hyperparams", nargs="+", default=[], metavar="KEY=VALUE", help="algorithm hyperparameter overrides")
    p.add_argument("--out", default=None, help="results folder (shared storage for Ray on several machines)")
    p.add_argument("--n-jobs", type=at_least(1), default=1, help="local backend: parallel processes")
    p.add_argument("--backend", choices=["local", "ray"], default="local", help="local process pool or Ray")
    p.add_argument("--address", default=None, help="Ray cluster address (ray.init(address=...))")
    p.add_argument("--report", default=None, metavar="DIR", help="only write the report of a results folder")
    p.add_argument("--no-report", action="store_true", help="do not write the report after the runs")
    p.add_argument("--list", action="store_true", help="list the experiments and methods")
    p.add_argument(
        "--progress-bar", action=argparse.BooleanOptionalAction, default=None,
        help="bars on stderr: the finished runs and, with --n-jobs 1, the running one's frames and evaluations "
        "(default: when stderr is a terminal and --verbose >= 1)",
    )  # fmt: skip
    p.add_argument("--verbose", type=at_least(0), default=1, help="0: no progress bars")
    p.set_defaults(func=run_reproduce)


#: its name in ``sb3_primitives.experiments.cli`` (before 0.8)
register_reproduce_cli = register

__all__ = ["list_experiments", "register", "register_reproduce_cli", "run_reproduce"]
