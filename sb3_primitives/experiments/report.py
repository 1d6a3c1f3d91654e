"""The report of a results folder: per experiment a markdown table and PNGs, and one README table of the claims.

Written next to the results: ``<out>/<experiment>/report.md``, ``curves.png`` (success rate vs frames in each phase,
IQM over seeds with a 95 % bootstrap band), ``scores.png`` (final IQM with stratified-bootstrap 95 % intervals), and
``<out>/README_table.md`` (per experiment and baseline: the paper's claim, ours, the probability of improvement and a
verdict). Statistics: :mod:`sb3_primitives.experiments.stats`. A verdict reads "reproduced" / "not reproduced"
only at the paper's budget; below it, "not yet run at the paper's budget" with what the smaller budget showed.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from sb3_primitives.common.checks import OptionError
from sb3_primitives.common.files import save_atomic, write_text_atomic
from sb3_primitives.experiments import stats

REPS = 2000


def load_runs(out: str | os.PathLike) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """
    :return: ``{experiment: {method: [run, ...]}}``, each finished run's ``result.json`` with its ``config`` and
        ``curve`` (rows of ``curve.csv``) added, sorted by seed
    """
    root = Path(out)
    if not root.is_dir():
        raise OptionError(f"report: {root} is not a folder")
    runs: dict[str, dict[str, list[dict[str, Any]]]] = {}
    for result_path in sorted(root.glob("*/*/seed_*/result.json")):
        folder = result_path.parent
        run = json.loads(result_path.read_text())
        run["config"] = json.loads((folder / "config.json").read_text())
        with open(folder / "curve.csv", newline="") as file:
            run["curve"] = list(csv.DictReader(file))
        runs.setdefault(run["experiment"], {}).setdefault(run["method"], []).append(run)
    for methods in runs.values():
        for method_runs in methods.values():
            method_runs.sort(key=lambda r: r["seed"])
    return runs


#: the package's methods, in the README table's "ours" column (each against every other method of its experiment)
OURS = ("primitives", "competition")


def _order(methods: list[str]) -> list[str]:
    return sorted(methods, key=lambda m: (m not in OURS, OURS.index(m) if m in OURS else 0, m))


def _fmt(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None or not np.isfinite(value) else f"{value:.{digits}f}"


def _with_ci(value: float | None, ci: Any, n_seeds: int, fmt: Any = None) -> str:
    """``value [low, high]``, or ``value (1 seed)`` where an interval over seeds cannot be estimated."""
    fmt = fmt or _fmt
    if n_seeds < 2:
        return f"{fmt(value)} (1 seed)"
    return f"{fmt(value)} [{fmt(ci[0])}, {fmt(ci[1])}]"


def one_seed_methods(summary: dict[str, Any]) -> list[str]:
    """:return: the methods of a summary with fewer than two seeds (no interval, no probability of improvement)"""
    return [method for method, entry in summary["methods"].items() if entry["n_seeds"] < 2]


def seed_warnings(summary: dict[str, Any]) -> list[str]:
    """:return: a warning per experiment whose methods have one seed (what ``reproduce --report`` prints)"""
    single = one_seed_methods(summary)
    if not single:
        return []
    return [
        f"{summary['experiment']['name']}: one seed for {', '.join(single)}: no confidence intervals, probabilities of "
        "improvement or verdicts for them (a bootstrap over one seed is that seed's value); run two or more "
        "(--seeds 0 1 2 3 4)"
    ]


def _frames_text(value: float) -> str:
    if value >= 1e6:
        return f"{value / 1e6:.2f}M"
    return f"{value / 1e3:.0f}k" if value >= 1e4 else f"{value:.0f}"


def _budget_text(summary: dict[str, Any]) -> str:
    """:return: ``"1.00M per phase"``, or each phase's frames where a phase scales the budget (``budget_scale``)"""
    budget, phases = summary["budget"], summary["experiment"].get("phases", [])
    scales = [phase.get("budget_scale", 1.0) for phase in phases]
    if all(scale == 1.0 for scale in scales):
        return f"{_frames_text(budget)} per phase"
    return ", ".join(f"{phase['name']} {_frames_text(max(1, round(budget * scale)))}" for phase, scale in zip(phases, scales))


def _matrix(runs: list[dict[str, Any]], keys: list[str], what: str) -> np.ndarray | None:
    rows = [[run[what].get(key) for key in keys] for run in runs]
    if any(v is None for row in rows for v in row):
        return None
    return np.asarray(rows, dtype=float)


def frames_claim(runs: list[dict[str, Any]], phases: list[str]) -> np.ndarray:
    """
    :return: ``(n_runs, n_phases)`` scores for "fewer frames to the threshold" (higher is better): ``-frames`` where
        the phase reached its threshold, ``-(frames + 10 * budget)`` where it did not, so that a run that reached it
        at the end of its budget ranks above one that never did (only the order enters P(improvement))
    """
    rows = []
    for run in runs:
        by_name = {p["name"]: p for p in run["phases"]}
        rows.append([-(by_name[n]["frames"] + (0 if by_name[n]["reached"] else 10 * run["budget"])) for n in phases])
    return np.asarray(rows, dtype=float)


def summarise(runs: dict[str, list[dict[str, Any]]], reps: int = REPS) -> dict[str, Any]:
    """
    :param runs: ``{method: [run, ...]}`` of one experiment
    :return: Per method the score IQM / median with intervals, per score key and aggregated; frames per threshold
        phase; probabilities of improvement of every method over every other, on the claim metric
    """
    first = next(iter(runs.values()))[0]
    experiment = first["config"]["experiment"]
    keys = list(experiment["score_keys"])
    threshold_phases = [p["name"] for p in experiment["phases"] if p["threshold"] is not None]
    summary: dict[str, Any] = dict(
        experiment=experiment, methods={}, improvement={}, keys=keys, threshold_phases=threshold_phases, budget=first["budget"]
    )
    claim: dict[str, np.ndarray] = {}
    for method in _order(list(runs)):
        method_runs = runs[method]
        entry: dict[str, Any] = dict(n_seeds=len(method_runs), seeds=[r["seed"] for r in method_runs])
        scores = _matrix(method_runs, keys, "scores")
        if scores is not None:
            entry["per_key"] = {
                key: dict(
                    iqm=stats.iqm(scores[:, j]),
                    median=stats.median(scores[:, j]),
                    iqm_ci=stats.bootstrap_ci(scores[:, j], stats.iqm, reps),
                )
                for j, key in enumerate(keys)
            }
            entry["iqm"], entry["iqm_ci"] = stats.iqm(scores), stats.bootstrap_ci(scores, stats.iqm, reps)
            entry["median"], entry["median_ci"] = stats.median(scores), stats.bootstrap_ci(scores, stats.median, reps)
        if threshold_phases:
            frames = _matrix(method_runs, threshold_phases, "frames")
            assert frames is not None
            reached = [
                sum(bool(p["reached"]) for r in method_runs for p in r["phases"] if p["name"] == name)
                for name in threshold_phases
            ]
            entry["frames"] = {
                name: dict(
                    median=stats.median(frames[:, j]),
                    median_ci=stats.bootstrap_ci(frames[:, j], stats.median, reps),
                    reached=reached[j],
                )
                for j, name in enumerate(threshold_phases)
            }
        if experiment["claim_metric"] == "frames":
            claim[method] = frames_claim(method_runs, threshold_phases)
        elif scores is not None:
            claim[method] = scores
        names = [p["name"] for p in experiment["phases"]]
        usage: list[list[Any]] = [
            [(p.get("final") or {}).get("usage") for r in method_runs for p in r["phases"] if p["name"] == n] for n in names
        ]
        if all(u and None not in u for u in usage):  # the primitives' acting shares (None for flat models)
            entry["least_used"] = {n: stats.median([min(v or [np.nan]) for v in u]) for n, u in zip(names, usage)}
        summary["methods"][method] = entry
    for x in claim:
        for y in claim:
            if x != y:
                summary["improvement"][(x, y)] = (
                    stats.probability_of_improvement(claim[x], claim[y]),
                    stats.probability_of_improvement_ci(claim[x], claim[y], reps),
                )
    return summary


def _curves(runs: dict[str, list[dict[str, Any]]], summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    phases = summary["experiment"]["phases"]
    fig, axes = plt.subplots(1, len(phases), figsize=(4.2 * len(phases), 3.4), squeeze=False)
    banded = False
    for ax, phase in zip(axes[0], phases):
        per_method = {}
        for method in _order(list(runs)):
            curves = [
                [
                    (int(row["frames"]), float(row["success_rate"]))
                    for row in run["curve"]
                    if row["phase"] == phase["name"] and row["success_rate"] not in ("", "None")
                ]
                for run in runs[method]
            ]
            curves = [c for c in curves if c]
            if curves:
                per_method[method] = curves
        # one frame axis per phase: a run that stopped at its threshold keeps its last value up to the longest run's
        # end (a method that reached it at its first evaluation, frame 0, is then a line, not a point)
        end = max((c[-1][0] for curves in per_method.values() for c in curves), default=0)
        if end <= 0:
            end = max(1, round(summary["budget"] * phase.get("budget_scale", 1.0)))
        grid = np.linspace(0, end, 21)
        for method, curves in per_method.items():
            values = np.stack([stats.curve_at([f for f, _ in c], [v for _, v in c], grid) for c in curves])
            centre = np.array([stats.iqm(values[:, i]) for i in range(len(grid))])
            seeds = f"{len(curves)} seed{'s' if len(curves) != 1 else ''}"
            (line,) = ax.plot(grid, centre, drawstyle="steps-post", label=f"{method} ({seeds})")
            if len(curves) >= 2:  # one seed: no band (a bootstrap of one run is that run)
                bands = np.array([stats.bootstrap_ci(values[:, i], stats.iqm, 500) for i in range(len(grid))])
                ax.fill_between(grid, bands[:, 0], bands[:, 1], step="post", color=line.get_color(), alpha=0.2)
                banded = True
        if phase["threshold"] is not None:
            ax.axhline(phase["threshold"], color="grey", lw=0.8, ls="--")
            ax.annotate(  # on the left, where the curves are still low
                f"threshold {phase['threshold']:.0%}",
                (0.0, phase["threshold"]),
                xycoords=("axes fraction", "data"),
                xytext=(3, -9 if phase["threshold"] > 0.9 else 3),
                textcoords="offset points",
                ha="left",
                fontsize=7,
                color="dimgrey",
            )
        ax.set_title(f"{phase['name']} ({phase['env_id']})", fontsize=8)
        ax.set_xlabel("frames in the phase")
        ax.set_ylim(-0.02, 1.02)
    axes[0][0].set_ylabel("success rate (IQM over seeds, 95% CI)" if banded else "success rate (one seed, no CI)")
    axes[0][-1].legend(fontsize=7)
    fig.tight_layout()
    save_atomic(path, partial(fig.savefig, dpi=110))
    plt.close(fig)


def _scores_png(summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = summary["keys"]
    methods = [m for m in summary["methods"] if "per_key" in summary["methods"][m]]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.6 * len(keys) * max(len(methods), 1) / 2), 3.2))
    width = 0.8 / max(len(methods), 1)
    for i, method in enumerate(methods):
        per_key = summary["methods"][method]["per_key"]
        centre = np.array([per_key[k]["iqm"] for k in keys])
        n_seeds = summary["methods"][method]["n_seeds"]
        if n_seeds < 2:  # one seed: no interval (a bootstrap of one run is that run)
            ax.bar(np.arange(len(keys)) + i * width, centre, width, label=f"{method} (1 seed, no CI)")
            continue
        low = centre - np.array([per_key[k]["iqm_ci"][0] for k in keys])
        high = np.array([per_key[k]["iqm_ci"][1] for k in keys]) - centre
        x = np.arange(len(keys)) + i * width
        ax.bar(x, centre, width, yerr=[low, high], capsize=3, label=f"{method} ({n_seeds} seeds)")
    ax.set_xticks(np.arange(len(keys)) + width * (len(methods) - 1) / 2)
    ax.set_xticklabels([k.split("->")[-1].replace("Primitives-", "") for k in keys], fontsize=7)
    ax.set_ylabel("final success (IQM, 95% CI)")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_atomic(path, partial(fig.savefig, dpi=110))
    plt.close(fig)


def experiment_markdown(summary: dict[str, Any]) -> str:
    """:return: The experiment's ``report.md``"""
    experiment = summary["experiment"]
    lines = [
        f"# {experiment['name']}: {experiment['title']}",
        "",
        f"Paper: {experiment['paper']}.",
        "",
        f"Budget {_budget_text(summary)} (paper: {experiment['paper_budget']} frames per phase); success over the "
        "protocol's episodes (config.json of each run), IQM / median over seeds (and score keys) with "
        f"stratified-bootstrap 95% CIs ({REPS} resamples).",
        "",
    ]
    single = one_seed_methods(summary)
    if single:
        lines += [
            f"**One seed** for {', '.join(single)}: no 95% interval, probability of improvement or verdict is "
            'estimated for them (a bootstrap over one seed is that seed\'s value; the cells say "1 seed"). Run two '
            "seeds or more.",
            "",
        ]
    keys = summary["keys"]
    header = ["method", "seeds", *[f"{k} IQM [95% CI]" for k in keys], "IQM [95% CI]", "median [95% CI]"]
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for method, entry in summary["methods"].items():
        if "per_key" not in entry:
            lines.append(f"| {method} | {entry['n_seeds']} | " + " | ".join(["n/a"] * (len(keys) + 2)) + " |")
            continue
        n = entry["n_seeds"]
        cells = [_with_ci(v["iqm"], v["iqm_ci"], n) for v in entry["per_key"].values()]
        cells.append(_with_ci(entry["iqm"], entry["iqm_ci"], n))
        cells.append(_with_ci(entry["median"], entry["median_ci"], n))
        lines.append(f"| {method} | {entry['n_seeds']} | " + " | ".join(cells) + " |")
    usage = {m: e["least_used"] for m, e in summary["methods"].items() if "least_used" in e}
    if usage:
        lines += ["", "Least-used primitive's share of the steps in each phase's final evaluation (median over seeds; "
                  "1/K: equal use, 0: one primitive does everything):", ""]  # fmt: skip
        names = list(next(iter(usage.values())))
        lines += ["| method | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        lines += [f"| {m} | " + " | ".join(_fmt(v) for v in u.values()) + " |" for m, u in usage.items()]
    if summary["threshold_phases"]:
        lines += [
            "",
            "Frames to the threshold per phase (median [95% CI]; a phase that did not reach it counts with its "
            "whole budget), and how many seeds reached it:",
            "",
        ]
        names = summary["threshold_phases"]
        lines += ["| method | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
        for method, entry in summary["methods"].items():
            n = entry["n_seeds"]
            cells = [  # one seed: its frames, "(1/1)" or "(0/1)" says it is one
                f"{_with_ci(f['median'], f['median_ci'], n, _frames_text) if n >= 2 else _frames_text(f['median'])} "
                f"({f['reached']}/{n})"
                for f in entry["frames"].values()
            ]
            lines.append(f"| {method} | " + " | ".join(cells) + " |")
    if summary["improvement"]:
        what = (
            "fewer frames to the thresholds, a phase not reached ranking after every reached one"
            if experiment["claim_metric"] == "frames"
            else "higher final success"
        )
        lines += ["", f"Probability of improvement P(row > column) ({what}), stratified-bootstrap 95% CI:", ""]
        methods = list(summary["methods"])
        lines += ["| | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
        for x in methods:
            cells = []
            for y in methods:
                if (x, y) in summary["improvement"]:
                    p, ci = summary["improvement"][(x, y)]
                    n = min(summary["methods"][x]["n_seeds"], summary["methods"][y]["n_seeds"])
                    cells.append(_with_ci(p, ci, n))
                else:
                    cells.append("")
            lines.append(f"| {x} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "![curves](curves.png)",
        "",
        "Success rate vs frames in each phase: IQM over seeds with a 95% bootstrap band (methods with two seeds or "
        "more), the phase's threshold dashed; a run that stopped at its threshold keeps its last value.",
        "",
        "![scores](scores.png)",
        "",
    ]
    return "\n".join(lines)


def verdict(summary: dict[str, Any], ours: str, baseline: str) -> tuple[str, str]:
    """:return: ``(outcome at our budget, verdict)`` of ``ours`` against ``baseline`` (none with one seed of either)"""
    if min(summary["methods"][ours]["n_seeds"], summary["methods"][baseline]["n_seeds"]) < 2:
        return "one seed: not compared", "not tested (one seed: run two or more)"
    _, (lo, hi) = summary["improvement"][(ours, baseline)]
    outcome = f"{ours} better" if lo > 0.5 else f"{baseline} better" if hi < 0.5 else "no difference detected"
    if summary["budget"] < summary["experiment"]["paper_budget"]:
        return outcome, f"not yet run at the paper's budget ({outcome} at {_budget_text(summary)})"
    return outcome, "reproduced" if lo > 0.5 else "not reproduced"


def _ours_text(summary: dict[str, Any], method: str) -> str:
    entry = summary["methods"][method]
    used = entry.get("least_used")
    active = "" if not used else "; least-used primitive's share " + ", ".join(_fmt(v) for v in used.values())
    return _metric_text(summary, entry) + active


def _metric_text(summary: dict[str, Any], entry: dict[str, Any]) -> str:
    success = "n/a"
    if "per_key" in entry:
        success = ", ".join(
            f"{k.split('->')[-1].replace('Primitives-', '')} {_with_ci(v['iqm'], v['iqm_ci'], entry['n_seeds'])}"
            for k, v in entry["per_key"].items()
        )
    if summary["experiment"]["claim_metric"] != "frames":
        return f"success IQM {success}"
    frames = ", ".join(
        f"{name} {_frames_text(f['median'])} ({f['reached']}/{entry['n_seeds']} reached)"
        for name, f in entry["frames"].items()
    )
    return f"median frames to threshold {frames}; final success IQM {success}"


def readme_table(summaries: list[dict[str, Any]]) -> str:
    """:return: The README's reproduction table: per experiment and baseline, the claim, ours and a verdict"""
    lines = [
        "| experiment | paper's claim | budget / seeds | ours (primitives) | baseline | P(ours > baseline) [95% CI] "
        "| verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for summary in summaries:
        methods = list(summary["methods"])
        ours_methods = [m for m in OURS if m in methods] or methods[:1]
        experiment = summary["experiment"]
        for ours in ours_methods:
            seeds = summary["methods"][ours]["n_seeds"]
            label = "" if ours == "primitives" else f"{ours}: "
            for baseline in methods:
                if baseline in ours_methods or (ours, baseline) not in summary["improvement"]:
                    continue
                p, ci = summary["improvement"][(ours, baseline)]
                _, text = verdict(summary, ours, baseline)
                n = min(seeds, summary["methods"][baseline]["n_seeds"])
                lines.append(
                    f"| {experiment['name']} | {experiment['paper']} | {_budget_text(summary)} / "
                    f"{seeds} seed{'s' if seeds != 1 else ''} | {label}{_ours_text(summary, ours)} | {baseline}: "
                    f"{_ours_text(summary, baseline)} | {_with_ci(p, ci, n)} | {text} |"
                )
    return "\n".join(lines) + "\n"


def write_report(
    out: str | os.PathLike, reps: int = REPS, figures: bool = True, warn: Callable[[str], None] | None = None
) -> list[Path]:
    """
    Write the reports of every experiment found in ``out`` and ``out/README_table.md``.

    :param out: A results folder of ``sb3-primitives reproduce``
    :param reps: Bootstrap resamples
    :param figures: Also draw the PNGs
    :param warn: Called with each warning (:func:`seed_warnings`: methods with one seed), or None
    :return: The files written
    """
    runs = load_runs(out)
    if not runs:
        raise OptionError(f"report: no finished run (<experiment>/<method>/seed_<n>/result.json) under {out}")
    written: list[Path] = []
    summaries = []
    for name in sorted(runs):
        summary = summarise(runs[name], reps)
        summaries.append(summary)
        if warn is not None:
            for line in seed_warnings(summary):
                warn(line)
        folder = Path(out) / name
        write_text_atomic(folder / "report.md", experiment_markdown(summary))
        written.append(folder / "report.md")
        if figures:
            _curves(runs[name], summary, folder / "curves.png")
            _scores_png(summary, folder / "scores.png")
            written += [folder / "curves.png", folder / "scores.png"]
    table = Path(out) / "README_table.md"
    write_text_atomic(table, readme_table(summaries))
    written.append(table)
    return written


__all__ = [
    "experiment_markdown",
    "frames_claim",
    "load_runs",
    "one_seed_methods",
    "readme_table",
    "seed_warnings",
    "summarise",
    "verdict",
    "write_report",
]
