"""
rl-zoo3 launcher: ``python -m sb3_primitives.zoo {train,enjoy,plot_train,plot_from_file,all_plots} ...``.

rl-zoo3 has no plugin hook for algorithms, so this module registers ``primitives_ppo`` and ``primitives_a2c`` in
``rl_zoo3.ALGOS`` (the dict that ``rl_zoo3.utils``, ``rl_zoo3.train``, ``rl_zoo3.exp_manager`` and ``rl_zoo3.enjoy``
read), adds their Optuna samplers to ``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER`` / ``HYPERPARAMS_CONVERTER``,
makes ``sb3_primitives`` a name in the namespace where rl-zoo3 ``eval``s ``policy_kwargs`` strings, and hands over
to rl-zoo3's own CLI, so every rl-zoo3 option works (``-optimize``, ``--storage``, ``--study-name``, ``-P``, ...)::

    python -m sb3_primitives.zoo train --algo primitives_ppo --env Primitives-FourRooms-v0 -n 100000
    python -m sb3_primitives.zoo train --algo primitives_ppo --env Primitives-FourRooms-v0 -optimize --n-trials 20 \\
        --storage logs/fr0.log --study-name fr0
    python -m sb3_primitives.zoo enjoy --algo primitives_ppo --env Primitives-FourRooms-v0 -f logs --no-render

Without ``-conf`` the packaged ``sb3_primitives/hyperparams/<algo>.yml`` is used for this package's algorithms
(rl-zoo3 would look for ``<algo>.yml`` inside its own package). See ``sb3_primitives/hyperparams/README.md``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Sequence
from typing import Any

import optuna
import rl_zoo3
import rl_zoo3.exp_manager
import rl_zoo3.hyperparams_opt
import rl_zoo3.train
import rl_zoo3.utils
import yaml
from rl_zoo3.hyperparams_opt import convert_onpolicy_params

import sb3_primitives
from sb3_primitives.a2c import PrimitivesA2C
from sb3_primitives.cli import default_config
from sb3_primitives.ppo import PrimitivesPPO

#: the algorithms this package adds to rl-zoo3
ZOO_ALGOS: dict[str, type] = {"primitives_ppo": PrimitivesPPO, "primitives_a2c": PrimitivesA2C}
#: the paper's grid for beta_ind and beta_reg (appendix B: "selected from {0.001, 0.005, 0.009} by validation")
BETA_GRID: tuple[float, ...] = (0.001, 0.005, 0.009)
#: numbers of primitives tried (the paper uses 2 to 8 in its figures)
N_PRIMITIVES_GRID: tuple[int, ...] = (2, 4, 8)
_PRIMITIVE_KEYS = ("beta_ind", "beta_reg", "n_primitives")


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


class PrimitivesExperimentManager(rl_zoo3.exp_manager.ExperimentManager):
    """rl-zoo3's ``ExperimentManager``, keeping the yaml's ``policy_kwargs`` under the sampled / loaded ones."""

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


def register() -> None:
    """Register the algorithms, samplers, converters and the ``sb3_primitives`` name with rl-zoo3 (idempotent)."""
    # one dict shared by rl_zoo3, rl_zoo3.utils, .train, .exp_manager and .enjoy (which does `from rl_zoo3 import ALGOS`)
    for name in ("rl_zoo3", "rl_zoo3.utils", "rl_zoo3.train", "rl_zoo3.exp_manager", "rl_zoo3.enjoy"):
        algos = getattr(sys.modules.get(name), "ALGOS", None)
        if algos is not None:
            algos.update(ZOO_ALGOS)
    rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER.update(
        primitives_ppo=sample_primitives_ppo_params, primitives_a2c=sample_primitives_a2c_params
    )
    rl_zoo3.hyperparams_opt.HYPERPARAMS_CONVERTER.update(
        primitives_ppo=convert_primitives_params, primitives_a2c=convert_primitives_params
    )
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
    sys.argv = [f"{sys.argv[0]} {script}", *rest]  # rl-zoo3's scripts parse sys.argv
    run()


if __name__ == "__main__":
    main()
