"""
``sb3-primitives plot LOG_DIR [--out DIR]``: every figure a log folder has data for
(:func:`sb3_primitives.analysis.plots.plot_log_dir`), and for each one it cannot draw, why and how to get it. The
plots (matplotlib) are imported when the command runs, not when the parser is built.
"""

from __future__ import annotations

import argparse
from typing import Any

from sb3_primitives.analysis.usage import EVAL_FILE, USAGE_FILE
from sb3_primitives.cli.errors import CLIError, say

#: the learning-curve metrics (``sb3_primitives.analysis.logs.METRICS``) and the embedding methods
#: (``sb3_primitives.analysis.plots.EMBEDDING_METHODS``), named here: their modules import matplotlib
METRICS = ("success", "reward")
EMBEDDING_METHODS = ("pca", "tsne")
#: the command's description: the summary of :func:`~sb3_primitives.analysis.plots.plot_log_dir`'s docstring
DESCRIPTION = (
    "Write every figure ``log_dir`` has data for: usage over training and per task, and the information cost and "
    "H(alpha) over training (``primitive_usage.jsonl``, else the algorithm's keys in ``progress.csv``); usage during "
    "evaluation, the spatial map, the embedding and one evaluation episode's selection step by step "
    '(``phase="eval"`` records, ``usage_eval.npz``); learning curves (a '
    "run folder of ``sb3-primitives train``, rl-zoo3 or SB3, or a ``ROOT/<method>/<seed>/`` layout; see "
    ":mod:`sb3_primitives.analysis.logs`). Each figure that cannot be drawn is said on stderr, with how to get its data."
)


def run_plot(args: argparse.Namespace) -> int:
    """``sb3-primitives plot``: the PNGs of :func:`~sb3_primitives.analysis.plots.plot_log_dir`, one path a line."""
    try:
        from sb3_primitives.analysis.plots import plot_log_dir

        written = plot_log_dir(args.log_dir, args.out, metric=args.metric, method=args.embedding, dpi=args.dpi)
    except (FileNotFoundError, ValueError, ImportError) as error:
        raise CLIError(str(error)) from None
    if not written:
        say(
            "plot",
            f"nothing to plot in {args.log_dir!r} (expected a run folder: {USAGE_FILE}, {EVAL_FILE}, "
            "evaluations.npz, progress.csv or *.monitor.csv, or a <method>/<seed>/ layout of them)",
        )
        return 1
    for path in written:
        print(path)
    return 0


def register(subparsers: Any) -> None:
    """
    Add ``plot`` to the ``sb3-primitives`` command line: ``sb3-primitives plot LOG_DIR [--out DIR]``.

    :param subparsers: What ``argparse.ArgumentParser.add_subparsers`` returned
    """
    parser = subparsers.add_parser(
        "plot",
        help="write the primitive-usage figures and learning curves of a log folder as PNGs",
        description=DESCRIPTION,
    )
    parser.add_argument("log_dir", help="a run's log folder, or a ROOT/<method>/<seed>/ folder of runs")
    parser.add_argument("--out", default=None, help="folder of the PNGs (default: LOG_DIR)")
    parser.add_argument(
        "--metric",
        choices=("auto", *METRICS),
        default="auto",
        help="learning-curve metric (default auto: the success rate when the runs report it, else the episode return)",
    )
    parser.add_argument("--embedding", choices=EMBEDDING_METHODS, default="pca", help="embedding method (default: pca)")
    parser.add_argument("--dpi", type=int, default=100, help="dots per inch (default: 100)")
    parser.set_defaults(func=run_plot)


__all__ = ["DESCRIPTION", "EMBEDDING_METHODS", "METRICS", "register", "run_plot"]
