"""
rl-zoo3 launcher: ``python -m sb3_primitives.zoo {train,enjoy,plot_train,plot_from_file,all_plots} ...``, and the one
training path of ``sb3-primitives train`` (a front over this module).

rl-zoo3 has no plugin hook for algorithms, so :func:`register` adds every algorithm of :data:`ZOO_ALGOS` to
``rl_zoo3.ALGOS`` (the dict that ``rl_zoo3.utils``, ``rl_zoo3.train``, ``rl_zoo3.exp_manager`` and ``rl_zoo3.enjoy``
read), adds an Optuna sampler for each to ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``,
makes ``sb3_primitives`` a name in the namespace where rl-zoo3 ``eval``s ``policy_kwargs`` strings, puts
:class:`PrimitivesExperimentManager` in place of rl-zoo3's ``ExperimentManager`` and hands over to rl-zoo3's own CLI,
so every rl-zoo3 option works (``-optimize``, ``--storage``, ``--study-name``, ``--vec-env subproc``, ``-P``, ...)::

    python -m sb3_primitives.zoo train --algo primitives_ppo --env Primitives-FourRooms2Goals-v0 -n 100000
    python -m sb3_primitives.zoo train --algo primitives_ppo --env Primitives-FourRooms2Goals-v0 -optimize \\
        --n-trials 20 --storage logs/fr.log --study-name fr
    python -m sb3_primitives.zoo enjoy --algo primitives_ppo --env Primitives-FourRooms2Goals-v0 -f logs --no-render

Without ``-conf`` the packaged ``sb3_primitives/hyperparams/<algo>.yml`` is used for this package's algorithms
(rl-zoo3 would look for ``<algo>.yml`` inside its own package). Two options are this launcher's own (removed before
rl-zoo3 parses the rest): ``--deterministic-eval`` / ``--stochastic-eval``, the mode of the evaluation callback.
See ``sb3_primitives/hyperparams/README.md``.

Adding an algorithm: one entry in :data:`ZOO_ALGOS` (name -> class) and a ``hyperparams/<name>.yml``. The ``zoo``
launcher, ``sb3-primitives train`` / ``eval`` (``--algo`` choices, loading) and Optuna (the PPO sampler for classes
that take ``n_epochs``, the A2C one otherwise) read that dict.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import optuna
import rl_zoo3
import rl_zoo3.exp_manager
import rl_zoo3.hyperparams_opt
import rl_zoo3.train
import rl_zoo3.utils
import yaml
from rl_zoo3.hyperparams_opt import convert_onpolicy_params
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
from stable_baselines3.common.logger import Logger, make_output_format
from stable_baselines3.common.vec_env import DummyVecEnv, sync_envs_normalization

import sb3_primitives
from sb3_primitives.analysis.callbacks import PrimitiveUsageCallback
from sb3_primitives.analysis.usage import EVAL_FILE, USAGE_FILE, append_usage, evaluate_usage, is_primitives_model
from sb3_primitives.common.files import atomic_library_saves
from sb3_primitives.envs import DEPRECATED_IDS as _DEPRECATED_IDS
from sb3_primitives.envs import ENV_IDS, REPORTS_SUCCESS
from sb3_primitives.registry import ALGORITHMS

#: the package's algorithms (:data:`sb3_primitives.registry.ALGORITHMS`, the one registry), registered in rl-zoo3
ZOO_ALGOS: dict[str, type[BaseAlgorithm]] = ALGORITHMS
#: the packaged yaml files (``<algo>.yml``)
HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
#: the paper's tasks: their evaluation success rate is stochastic by default (the policy acting as in training)
PAPER_TASKS: frozenset[str] = frozenset(ENV_IDS) | frozenset(_DEPRECATED_IDS)
#: the paper's grid for beta_ind and beta_reg (appendix B: "selected from {0.001, 0.005, 0.009} by validation")
BETA_GRID: tuple[float, ...] = (0.001, 0.005, 0.009)
#: numbers of primitives tried (the paper uses 2 to 8 in its figures)
N_PRIMITIVES_GRID: tuple[int, ...] = (2, 4, 8)
_PRIMITIVE_KEYS = ("beta_ind", "beta_reg", "n_primitives")
#: this launcher's own options (not rl-zoo3's): the evaluation callback's mode
EVAL_MODE_FLAGS = {"--deterministic-eval": True, "--stochastic-eval": False}


def default_config(algo: str) -> Path:
    """:return: the packaged yaml of ``algo`` (``sb3_primitives/hyperparams/<algo>.yml``)."""
    return HYPERPARAMS_DIR / f"{algo}.yml"


def algorithms() -> dict[str, type[BaseAlgorithm]]:
    """:return: every ``--algo`` name: rl-zoo3's algorithms and :data:`ZOO_ALGOS` (registered first)."""
    register()
    return dict(rl_zoo3.utils.ALGOS)


def deterministic_eval_default(env_id: str) -> bool:
    """
    :param env_id: A gymnasium id
    :return: The evaluation mode used unless told otherwise: stochastic (False) for the paper's tasks (the paper's
        success rate is the trained policy acting as in training), rl-zoo3's rule elsewhere (stochastic for Atari and
        MiniGrid, deterministic otherwise)
    """
    if env_id in PAPER_TASKS:
        return False
    manager = rl_zoo3.exp_manager.ExperimentManager
    return not (manager.is_atari(env_id) or manager.is_minigrid(env_id))


def convert_primitives_params(sampled_params: dict[str, Any]) -> dict[str, Any]:
    """
    Turn raw Optuna values into hyperparameters: rl-zoo3's ``convert_onpolicy_params`` (gamma, GAE lambda, sizes,
    net_arch, activation) plus ``beta_ind``, ``beta_reg`` and ``policy_kwargs["n_primitives"]``.

    :param sampled_params: ``trial.params``
    :return: Hyperparameters for ``PrimitivesPPO`` / ``PrimitivesA2C``
    """
    params = dict(sampled_params)
    extra = {key: params.pop(key) for key in _PRIMITIVE_KEYS if key in params}
    hyperparams = convert_onpolicy_params(params)
    if "n_primitives" in extra:
        hyperparams["policy_kwargs"]["n_primitives"] = int(extra.pop("n_primitives"))
    hyperparams.update(extra)
    return hyperparams


def _sample_primitive_params(trial: optuna.Trial) -> dict[str, Any]:
    return {
        "beta_ind": trial.suggest_categorical("beta_ind", list(BETA_GRID)),
        "beta_reg": trial.suggest_categorical("beta_reg", list(BETA_GRID)),
        "n_primitives": trial.suggest_categorical("n_primitives", list(N_PRIMITIVES_GRID)),
    }


def _sample_common(trial: optuna.Trial) -> dict[str, Any]:
    return {
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 0.0001, 0.03, log=True),
        "one_minus_gae_lambda": trial.suggest_float("one_minus_gae_lambda", 0.0001, 0.1, log=True),
        "learning_rate": trial.suggest_float("learning_rate", 1e-5, 0.002, log=True),
        "ent_coef": trial.suggest_float("ent_coef", 1e-8, 0.1, log=True),
        "max_grad_norm": trial.suggest_float("max_grad_norm", 0.3, 2.0),
        "net_arch": trial.suggest_categorical("net_arch", ["tiny", "small", "medium"]),
        "activation_fn": trial.suggest_categorical("activation_fn", ["tanh", "relu"]),
    }


def sample_primitives_ppo_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for ``primitives_ppo``: rl-zoo3's PPO search space (with fewer huge rollouts: K primitives cost
    K times a flat network), the paper's beta grid and the number of primitives.

    :param trial: Optuna trial
    :param n_actions: Action dimension (unused)
    :param n_envs: Number of envs (unused)
    :param additional_args: rl-zoo3's extra arguments (unused)
    :return: Hyperparameters
    """
    sampled = {
        "batch_size_pow": trial.suggest_int("batch_size_pow", 5, 9),  # 32 .. 512
        "n_steps_pow": trial.suggest_int("n_steps_pow", 4, 11),  # 16 .. 2048
        "clip_range": trial.suggest_categorical("clip_range", [0.1, 0.2, 0.3]),
        "n_epochs": trial.suggest_categorical("n_epochs", [4, 10, 20]),
        **_sample_common(trial),
        **_sample_primitive_params(trial),
    }
    trial.set_user_attr("n_steps", 2 ** sampled["n_steps_pow"])
    trial.set_user_attr("batch_size", 2 ** sampled["batch_size_pow"])
    return _with_base_policy_kwargs(convert_primitives_params(sampled))


def sample_primitives_a2c_params(trial: optuna.Trial, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """
    Optuna sampler for ``primitives_a2c``: rl-zoo3's A2C search space (short rollouts, like the paper's 5 steps),
    the paper's beta grid and the number of primitives.

    :param trial: Optuna trial
    :param n_actions: Action dimension (unused)
    :param n_envs: Number of envs (unused)
    :param additional_args: rl-zoo3's extra arguments (unused)
    :return: Hyperparameters
    """
    sampled = {
        "n_steps": trial.suggest_categorical("n_steps", [5, 8, 16, 32, 64, 128]),
        **_sample_common(trial),
        **_sample_primitive_params(trial),
    }
    return _with_base_policy_kwargs(convert_primitives_params(sampled))


# rl-zoo3 replaces the yaml's policy_kwargs by the sampled ones (dict.update): keep the yaml's other entries
# (features_extractor_class for MiniGrid, latent_dim, ...) underneath the sampled ones.
_BASE_POLICY_KWARGS: dict[str, Any] = {}


def _with_base_policy_kwargs(hyperparams: dict[str, Any]) -> dict[str, Any]:
    hyperparams["policy_kwargs"] = {**_BASE_POLICY_KWARGS, **hyperparams.get("policy_kwargs", {})}
    return hyperparams


def _merge_policy_kwargs(base: Any, override: Any) -> Any:
    """
    :return: the yaml's ``policy_kwargs`` updated by an override's (both dicts, or strings rl-zoo3 evaluates later):
        an override changes the keys it names and keeps the others (``net_arch`` stays when only ``n_primitives`` is
        given)
    """
    if isinstance(base, str) and isinstance(override, str):
        return f"{{**({base}), **({override})}}"  # evaluated by rl-zoo3, in its namespace
    namespace = vars(rl_zoo3.exp_manager)
    base = eval(base, namespace) if isinstance(base, str) else dict(base or {})
    override = eval(override, namespace) if isinstance(override, str) else dict(override or {})
    return {**base, **override}


class PrimitivesExperimentManager(rl_zoo3.exp_manager.ExperimentManager):
    """
    rl-zoo3's ``ExperimentManager`` with what this package adds, in one place (``python -m sb3_primitives.zoo`` and
    ``sb3-primitives train`` both run it):

    - the evaluation callback (and Optuna's) is stochastic for the paper's tasks (:func:`deterministic_eval_default`;
      :attr:`eval_deterministic` forces a mode), and gets the primitive-usage recorder as ``callback_after_eval``;
      a :class:`~sb3_primitives.analysis.callbacks.PrimitiveUsageCallback` records every rollout into
      ``primitive_usage.jsonl``;
    - after training (also after Ctrl-C) an evaluation of the final model's usage is written (``usage_eval.npz`` and
      a ``phase="eval"`` record), so that every figure of ``sb3-primitives plot`` can be drawn from the run folder;
    - the logger writes ``progress.csv`` into the run folder (stdout only with ``--verbose`` >= 1, TensorBoard with
      ``-tb``); the callbacks print only with ``--verbose`` >= 1;
    - Monitor records ``is_success`` for the paper's tasks that report it (success curves from ``*.monitor.csv``);
    - ``-params policy_kwargs:...`` updates the yaml's ``policy_kwargs`` instead of replacing it;
    - the yaml's ``policy_kwargs`` stay under the ones Optuna samples or ``--trial-id`` loads.
    """

    #: None: :func:`deterministic_eval_default`; True / False: that mode (set by ``--deterministic-eval`` /
    #: ``--stochastic-eval``)
    eval_deterministic: bool | None = None

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        mode = type(self).eval_deterministic
        self.deterministic_eval = deterministic_eval_default(self.env_name.gym_id) if mode is None else mode

    def read_hyperparameters(self) -> tuple[dict[str, Any], dict[str, Any]]:
        custom = self.custom_hyperparams
        override = custom.get("policy_kwargs") if custom else None
        if custom is not None and override is not None:
            self.custom_hyperparams = {key: value for key, value in custom.items() if key != "policy_kwargs"}
        try:
            hyperparams, saved = super().read_hyperparameters()
        finally:
            self.custom_hyperparams = custom
        if override is not None:
            hyperparams["policy_kwargs"] = saved["policy_kwargs"] = _merge_policy_kwargs(
                hyperparams.get("policy_kwargs"), override
            )
            print(f"policy_kwargs (the yaml's, updated by the command line): {hyperparams['policy_kwargs']}")
        return hyperparams, saved

    def _preprocess_hyperparams(self, hyperparams: dict[str, Any]) -> Any:
        out = super()._preprocess_hyperparams(hyperparams)
        if self.env_name.gym_id in REPORTS_SUCCESS and "info_keywords" not in self.monitor_kwargs:
            self.monitor_kwargs = {**self.monitor_kwargs, "info_keywords": ("is_success",)}
        return out

    def create_envs(self, n_envs: int, eval_env: bool = False, no_log: bool = False) -> Any:
        """rl-zoo3's, with the evaluation envs always in one process (``DummyVecEnv``): the usage evaluation reads
        the agent's position with ``get_attr``, which a ``SubprocVecEnv`` worker does not survive on an env without one."""
        if not eval_env or self.vec_env_class is DummyVecEnv:
            return super().create_envs(n_envs, eval_env, no_log)
        vec_env_class, self.vec_env_class = self.vec_env_class, DummyVecEnv
        try:
            return super().create_envs(n_envs, eval_env, no_log)
        finally:
            self.vec_env_class = vec_env_class

    def create_callbacks(self) -> None:
        super().create_callbacks()
        for callback in self.callbacks:
            if isinstance(callback, (EvalCallback, CheckpointCallback)):
                callback.verbose = min(callback.verbose, self.verbose)
            if isinstance(callback, EvalCallback) and callback.callback is None:
                recorder = PrimitiveUsageCallback(log_dir=self.save_path)
                callback.callback, recorder.parent = recorder, callback  # SB3's callback_after_eval
        self.callbacks.append(PrimitiveUsageCallback(log_dir=self.save_path))

    def setup_experiment(self) -> tuple[BaseAlgorithm, dict[str, Any]] | None:
        results = super().setup_experiment()
        if results is not None:
            model = results[0]
            formats = ["stdout"] if self.verbose >= 1 else []
            output = [make_output_format(name, self.save_path) for name in [*formats, "csv"]]
            if self.tensorboard_log is not None:
                run = os.path.basename(self.save_path)
                output.append(make_output_format("tensorboard", os.path.join(self.tensorboard_log, run)))
            model.set_logger(Logger(self.save_path, output))
        return results

    def save_trained_model(self, model: BaseAlgorithm) -> None:
        super().save_trained_model(model)
        if is_primitives_model(model) and self.n_eval_episodes > 0:
            self.evaluate_final_usage(model)
        print(f"Figures: sb3-primitives plot {self.save_path}")
        print(f"Success rate: sb3-primitives eval --env {self.env_name.gym_id} --model {self.save_path}")

    def evaluate_final_usage(self, model: BaseAlgorithm) -> None:
        """
        Run ``n_eval_episodes`` episodes of the final model (the evaluation callback's mode) and write the usage
        during evaluation: ``usage_eval.npz`` and a ``phase="eval"`` record in ``primitive_usage.jsonl``.

        :param model: The trained model
        """
        env = self.create_envs(self.n_eval_envs, eval_env=True)
        try:
            train_env = model.get_env()
            if train_env is not None:
                sync_envs_normalization(train_env, env)  # VecNormalize: the trained statistics
            evaluation = evaluate_usage(model, env, self.n_eval_episodes, self.deterministic_eval)
        finally:
            env.close()
        evaluation.save(os.path.join(self.save_path, EVAL_FILE))
        record = dict(phase="eval", timesteps=int(model.num_timesteps), task=None, **evaluation.statistics())
        append_usage(os.path.join(self.save_path, USAGE_FILE), record)

    def objective(self, trial: optuna.Trial) -> float:
        base = self._hyperparams.get("policy_kwargs", {})
        _BASE_POLICY_KWARGS.clear()
        _BASE_POLICY_KWARGS.update(base if isinstance(base, dict) else {})
        return super().objective(trial)

    def hyperparameters_optimization(self) -> None:
        try:
            super().hyperparameters_optimization()
        except ImportError as error:  # the trials are done and stored; only rl-zoo3's csv report needs pandas
            if "pandas" not in str(error):
                raise
            print(f"Optimization done; rl-zoo3's csv / pkl report is skipped: pandas is not installed ({error})")

    def load_trial(self, storage: str, study_name: str, trial_id: int | None = None, convert: bool = True) -> dict[str, Any]:
        params = super().load_trial(storage, study_name, trial_id, convert)
        if convert and self.algo in ZOO_ALGOS and self.config.endswith((".yml", ".yaml")):
            with open(self.config) as file:
                entry = (yaml.safe_load(file) or {}).get(self.env_name.gym_id, {})
            base = entry.get("policy_kwargs", {})
            if isinstance(base, str):
                base = eval(base, vars(rl_zoo3.exp_manager))  # as rl-zoo3 does, in its own namespace
            params["policy_kwargs"] = {**base, **params.get("policy_kwargs", {})}
        return params


def optuna_functions(cls: type[BaseAlgorithm]) -> tuple[Callable[..., dict[str, Any]], Callable[..., dict[str, Any]]]:
    """
    :param cls: An algorithm of :data:`ZOO_ALGOS`
    :return: Its Optuna sampler and converter: the PPO search space for classes that take ``n_epochs``, the A2C one
        otherwise (both with the paper's beta grid and the number of primitives); rl-zoo3's own PPO / A2C ones for an
        algorithm without the information terms (Option-Critic, MLSH)
    """
    parameters = inspect.signature(cls.__init__).parameters
    ppo_like = "n_epochs" in parameters
    if "beta_ind" not in parameters:
        name = "ppo" if ppo_like else "a2c"
        return rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[name], rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER[name]
    return (sample_primitives_ppo_params if ppo_like else sample_primitives_a2c_params), convert_primitives_params


def register() -> None:
    """Register :data:`ZOO_ALGOS`, their samplers and converters, the ``sb3_primitives`` name and the manager (idempotent)."""
    # one dict shared by rl_zoo3, rl_zoo3.utils, .train, .exp_manager and .enjoy (which does `from rl_zoo3 import ALGOS`)
    for name in ("rl_zoo3", "rl_zoo3.utils", "rl_zoo3.train", "rl_zoo3.exp_manager", "rl_zoo3.enjoy"):
        algos = getattr(sys.modules.get(name), "ALGOS", None)
        if algos is not None:
            algos.update(ZOO_ALGOS)
    for algo, cls in ZOO_ALGOS.items():
        sampler, converter = optuna_functions(cls)
        rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER[algo] = sampler
        rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER[algo] = converter
    # policy_kwargs strings are eval'ed in rl_zoo3.exp_manager's globals: let them name sb3_primitives
    vars(rl_zoo3.exp_manager)["sb3_primitives"] = sb3_primitives
    vars(rl_zoo3.train)["ExperimentManager"] = PrimitivesExperimentManager  # the global rl_zoo3.train's train() uses


def _option_value(argv: Sequence[str], *names: str) -> str | None:
    for i, arg in enumerate(argv):
        for name in names:
            if arg == name and i + 1 < len(argv):
                return argv[i + 1]
            if arg.startswith(name + "="):
                return arg.split("=", 1)[1]
    return None


def _pop_eval_mode(args: list[str]) -> tuple[list[str], bool | None]:
    """:return: ``args`` without :data:`EVAL_MODE_FLAGS`, and the mode they asked for (the last one wins; None: none)."""
    mode = None
    for arg in args:
        if arg in EVAL_MODE_FLAGS:
            mode = EVAL_MODE_FLAGS[arg]
    return [arg for arg in args if arg not in EVAL_MODE_FLAGS], mode


def main(argv: Sequence[str] | None = None) -> None:
    """
    Register this package with rl-zoo3 and run rl-zoo3's CLI.

    :param argv: ``[script, *arguments]`` (default ``sys.argv[1:]``), script one of rl-zoo3's: train, enjoy, ...
    """
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(__doc__.strip())
        sys.exit(0 if args else 2)
    register()
    script, rest = args[0], args[1:]
    rest, mode = _pop_eval_mode(rest)
    algo = _option_value(rest, "--algo")
    if script == "train" and algo in ZOO_ALGOS and _option_value(rest, "-conf", "--conf-file") is None:
        rest = [*rest, "-conf", str(default_config(algo))]
        print(f"Using the packaged hyperparameters: {rest[-1]}")
    if script == "train":
        run = rl_zoo3.train.train
    elif script == "enjoy":
        try:
            enjoy_module = importlib.import_module("rl_zoo3.enjoy")
        except ImportError as error:  # rl-zoo3's enjoy imports its Hugging Face hub helpers (needs `requests`)
            print(f"rl-zoo3's enjoy cannot be imported: {error}", file=sys.stderr)
            sys.exit(2)
        run = enjoy_module.enjoy
    elif script in ("plot_train", "plot_from_file", "all_plots"):
        run = getattr(importlib.import_module("rl_zoo3.plots"), script)
    else:
        print(f"unknown script {script!r}: use train, enjoy, plot_train, plot_from_file or all_plots", file=sys.stderr)
        sys.exit(2)
    saved_argv, saved_mode = sys.argv, PrimitivesExperimentManager.eval_deterministic
    sys.argv = [f"{sys.argv[0]} {script}", *rest]  # rl-zoo3's scripts parse sys.argv
    PrimitivesExperimentManager.eval_deterministic = mode
    try:
        with atomic_library_saves():  # every model / vecnormalize.pkl rl-zoo3 and its callbacks save: atomic
            run()
    finally:
        sys.argv, PrimitivesExperimentManager.eval_deterministic = saved_argv, saved_mode


if __name__ == "__main__":
    main()
