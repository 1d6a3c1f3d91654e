"""
The ``sb3-primitives`` command: ``train`` (a front over rl-zoo3's training, :mod:`sb3_primitives.zoo`), ``eval`` (the
paper's success rate, both acting modes, written beside the model), ``record`` / ``enjoy`` (a video with the acting
primitive and alpha on every frame, :mod:`sb3_primitives.analysis.video`, found and named as rl-zoo3's ``record_video``),
``plot`` (the figures of :mod:`sb3_primitives.analysis.plots`) and ``reproduce`` (the paper's experiments,
:mod:`sb3_primitives.experiments`). One module per sub-command, each adding itself with ``register(subparsers)``:
:mod:`~sb3_primitives.cli.train`, :mod:`~sb3_primitives.cli.evaluate`, :mod:`~sb3_primitives.cli.record`,
:mod:`~sb3_primitives.cli.plot`, :mod:`~sb3_primitives.cli.reproduce`; what several use:
:mod:`~sb3_primitives.cli.errors`, :mod:`~sb3_primitives.cli.algos`, :mod:`~sb3_primitives.cli.hyperparams`,
:mod:`~sb3_primitives.cli.models`, :mod:`~sb3_primitives.cli.envs`, :mod:`~sb3_primitives.cli.arguments`; the parser
and :func:`main`: :mod:`~sb3_primitives.cli.parser`. Building the parser imports neither matplotlib, the video
writer nor rl-zoo3: the commands that need them import them when they run.

``train`` has one implementation, rl-zoo3's ``ExperimentManager`` (through
:class:`~sb3_primitives.zoo.PrimitivesExperimentManager`): the yaml (``sb3_primitives/hyperparams/<algo>.yml``, see
``hyperparams/README.md``), schedules, ``policy_kwargs`` strings, vec-env choice, ``normalize`` (VecNormalize), log
interval, numbered run folders (``<log folder>/<algo>/<env>_<N>``), save on Ctrl-C, Optuna. This package only checks
the command line and the yaml entry first (so that a mistake is one line, not a traceback) and translates its short
flags and ``key=value`` overrides into rl-zoo3's; every other rl-zoo3 ``train`` option is passed through::

    sb3-primitives train --algo primitives_ppo --env Primitives-FourRooms2Goals-v0 --log-dir logs n_epochs=10
    sb3-primitives eval --env Primitives-FourRooms2Goals-v0 --model logs/primitives_ppo/Primitives-FourRooms2Goals-v0_1 --json
    sb3-primitives record --env Primitives-FourRooms2Goals-v0 -f logs --algo primitives_ppo -n 300

Errors a user can fix are one line on stderr and exit code 2 (:class:`~sb3_primitives.cli.errors.CLIError`): a bad
command line, an unknown env id or algorithm, a missing or malformed yaml file, a missing yaml entry, an unknown
hyperparameter or one of the wrong type, an unknown ``policy`` name or ``policy_kwargs`` key, a value the algorithm
or its policy refuses (:func:`~sb3_primitives.cli.hyperparams.check_model_builds`: the model of an on-policy
algorithm is built once and dropped, before rl-zoo3 makes a run folder), a bad ``key=value`` override, a missing
model file, a model zip that is not a zip or whose ``data`` / ``policy.pth`` is missing or corrupted, a model saved
by another algorithm or for other spaces, a ``vecnormalize.pkl`` that cannot be loaded. An error raised while
training (inside ``learn()``) is not one of them: it keeps its traceback.
"""

# the names of sb3_primitives.cli before it was split into modules (0.8)
from sb3_primitives.analysis.evaluation import evaluate_success
from sb3_primitives.cli.algos import algorithms, get_algo_class
from sb3_primitives.cli.envs import (
    VECNORMALIZE_FILE,
    check_env_id,
    env_settings_beside,
    load_vecnormalize,
    make_env,
    vecnormalize_beside,
)
from sb3_primitives.cli.errors import CLIError
from sb3_primitives.cli.evaluate import EVAL_EPISODES, EVAL_RESULT_SUFFIX, PAPER_EPISODES, run_eval, write_json_atomic
from sb3_primitives.cli.hyperparams import (
    SCHEDULE_KEYS,
    STRING_KEYS,
    ZOO_KEYS,
    check_model_builds,
    default_config,
    load_hyperparams,
    parse_overrides,
    policy_arguments,
    prepare_hyperparams,
)
from sb3_primitives.cli.models import detect_algo, load_model, resolve_model_path
from sb3_primitives.cli.models import zoo_file as _zoo_file  # noqa: F401 (imported by name before 0.8)
from sb3_primitives.cli.parser import build_parser, main
from sb3_primitives.cli.record import run_record, zoo_run_folder
from sb3_primitives.cli.train import TRAIN_ALIASES, run_train, zoo_train_argv

__all__ = [
    "EVAL_EPISODES",
    "EVAL_RESULT_SUFFIX",
    "PAPER_EPISODES",
    "SCHEDULE_KEYS",
    "STRING_KEYS",
    "TRAIN_ALIASES",
    "VECNORMALIZE_FILE",
    "ZOO_KEYS",
    "CLIError",
    "algorithms",
    "build_parser",
    "check_env_id",
    "check_model_builds",
    "default_config",
    "detect_algo",
    "env_settings_beside",
    "evaluate_success",
    "get_algo_class",
    "load_hyperparams",
    "load_model",
    "load_vecnormalize",
    "main",
    "make_env",
    "parse_overrides",
    "policy_arguments",
    "prepare_hyperparams",
    "resolve_model_path",
    "run_eval",
    "run_record",
    "run_train",
    "vecnormalize_beside",
    "write_json_atomic",
    "zoo_run_folder",
    "zoo_train_argv",
]
