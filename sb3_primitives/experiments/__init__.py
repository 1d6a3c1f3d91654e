"""The paper's experiments, declared once, run reproducibly (``sb3-primitives reproduce``).

- :mod:`~sb3_primitives.experiments.definitions`: each experiment (phases, thresholds, hyperparameters), each method
  (primitives, flat, flat transfer, learned gate, Option-Critic, recurrent primitives) and the protocol (budget,
  evaluation);
- :mod:`~sb3_primitives.experiments.runner`: resumable, self-describing runs, a local process pool or Ray;
- :mod:`~sb3_primitives.experiments.stats` and :mod:`~sb3_primitives.experiments.report`: IQM / median with
  stratified-bootstrap CIs, probability of improvement, sample-efficiency curves, markdown and PNGs.

::

    from sb3_primitives.experiments import Protocol, get_experiment, make_specs, run_all, write_report

    experiment = get_experiment("fourrooms_continual")
    specs = make_specs(experiment, ["primitives", "flat_transfer"], seeds=range(5), protocol=Protocol.default(experiment))
    run_all(specs, "results", n_jobs=2)   # or backend="ray", address="auto"
    write_report("results")
"""

from sb3_primitives.experiments.definitions import (
    EXPERIMENTS,
    METHODS,
    Experiment,
    Method,
    Phase,
    Protocol,
    check_methods,
    get_experiment,
)
from sb3_primitives.experiments.report import load_runs, summarise, write_report
from sb3_primitives.experiments.runner import RunSpec, make_specs, run_all, run_one, run_status

__all__ = [
    "EXPERIMENTS",
    "METHODS",
    "Experiment",
    "Method",
    "Phase",
    "Protocol",
    "RunSpec",
    "check_methods",
    "get_experiment",
    "load_runs",
    "make_specs",
    "run_all",
    "run_one",
    "run_status",
    "summarise",
    "write_report",
]
