"""
Saved models: a model zip checked before SB3 loads it (a zip with intact members, a JSON ``data``, a ``policy.pth``),
the algorithm that saved it (rl-zoo3's ``args.yml`` of its run, else its ``data``), and the loading itself, every
problem with the file a :class:`~sb3_primitives.cli.errors.CLIError`.
"""

from __future__ import annotations

import json
import os
import pickle
import warnings
import zipfile
from pathlib import Path
from typing import Any

import yaml

from sb3_primitives.cli.algos import algorithms, get_algo_class
from sb3_primitives.cli.errors import CLIError, short


def read_model_zip(path: str | os.PathLike) -> dict[str, Any]:
    """
    Check a model zip before SB3 loads it: a zip with intact members, a JSON ``data`` mapping, a ``policy.pth``, and
    ``.pth`` files that ``torch.load`` reads (as SB3 does: ``weights_only=True``).

    :param path: The ``.zip``
    :return: ``data`` as JSON (not deserialized)
    """
    import torch as th

    name = repr(str(path))
    if not Path(path).is_file():
        raise CLIError(f"model file {name} not found")
    try:
        with zipfile.ZipFile(path) as archive:
            damaged = archive.testzip()
            if damaged is not None:
                raise CLIError(f"model file {name} is corrupted: its {damaged!r} fails the CRC check")
            members = set(archive.namelist())
            if "data" not in members:
                raise CLIError(f"{name} is not a Stable-Baselines3 model zip: it has no 'data'")
            try:
                data = json.loads(archive.read("data"))
            except (json.JSONDecodeError, UnicodeDecodeError) as error:
                raise CLIError(f"model file {name} is corrupted: its 'data' is not JSON ({short(error)})") from None
            if not isinstance(data, dict):
                raise CLIError(f"model file {name} is corrupted: its 'data' is not a JSON object")
            if "policy.pth" not in members:
                raise CLIError(f"model file {name} has no 'policy.pth' (the policy's weights)")
            for member in sorted(member for member in members if member.endswith(".pth")):
                try:
                    with archive.open(member) as file:
                        th.load(file, map_location="cpu", weights_only=True)
                except Exception as error:  # torch raises RuntimeError, pickle.UnpicklingError, EOFError, ...
                    raise CLIError(
                        f"model file {name} is corrupted: torch cannot load its {member!r} ({type(error).__name__})"
                    ) from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError) as error:
        raise CLIError(f"{name} is not a Stable-Baselines3 model zip ({short(error)})") from None
    except OSError as error:
        raise CLIError(f"cannot read model file {name}: {short(error)}") from None
    return data


#: the algorithms :func:`algo_of` tells apart from a model's data alone
DETECTABLE = ("primitives_ppo", "primitives_a2c", "ppo", "a2c")


def algo_of(data: dict[str, Any]) -> str | None:
    """:return: which of ``DETECTABLE`` wrote a model's ``data`` (JSON), or None (another algorithm)."""
    policy_class = data.get("policy_class")
    policy_module = policy_class.get("__module__", "") if isinstance(policy_class, dict) else ""
    primitives = "beta_ind" in data or str(policy_module).startswith("sb3_primitives")
    if "clip_range" in data and "n_epochs" in data:
        return "primitives_ppo" if primitives else "ppo"
    if "n_steps" in data and "gae_lambda" in data and "n_epochs" not in data:
        return "primitives_a2c" if primitives else "a2c"
    return None


class ZooYamlLoader(yaml.SafeLoader):
    """yaml's safe loader that also reads the ``OrderedDict`` tags of rl-zoo3's ``config.yml`` / ``args.yml`` (as dicts)."""


ZooYamlLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict",
    lambda loader, node: dict(loader.construct_sequence(node.value[0] if node.value else node, deep=True)),
)


def zoo_file(model_path: str | os.PathLike, env_id: str, name: str) -> dict[str, Any] | None:
    """:return: rl-zoo3's ``<run>/<env id>/<name>`` (``config.yml``, ``args.yml``) of a model in ``<run>/``, or None."""
    folder = Path(model_path).resolve().parent
    for candidate in (folder / env_id / name, folder.parent / env_id / name):
        if candidate.is_file():
            try:
                with open(candidate) as file:
                    loaded = yaml.load(file, Loader=ZooYamlLoader)
            except (yaml.YAMLError, OSError, UnicodeDecodeError, TypeError, ValueError):
                return None
            return loaded if isinstance(loaded, dict) else None
    return None


def detect_algo(path: str | os.PathLike, env_id: str | None = None) -> str | None:
    """
    Tell which algorithm saved a model zip: from rl-zoo3's ``args.yml`` of its run (``<run>/<env id>/args.yml``), else
    from its ``data`` (for ``DETECTABLE``; the zip is checked, see :func:`load_model`).

    :param path: The ``.zip``
    :param env_id: The env id (names rl-zoo3's sub-folder)
    :return: The algorithm name, or None when it cannot be told
    """
    raw = read_model_zip(path)
    args = zoo_file(path, env_id, "args.yml") if env_id is not None else None
    if args is not None and isinstance(args.get("algo"), str):
        return args["algo"]
    return algo_of(raw)


def resolve_model_path(model: str | os.PathLike, env_id: str) -> Path:
    """
    :param model: A model ``.zip`` or a run folder (rl-zoo3's ``<run>/<env id>.zip``; else ``model.zip``)
    :param env_id: The env id
    :return: The ``.zip``
    """
    path = Path(model)
    if path.is_dir():
        for candidate in (path / f"{env_id}.zip", path / "model.zip"):
            if candidate.is_file():
                return candidate
        raise CLIError(f"no model in the folder {str(path)!r}: expected {env_id}.zip (rl-zoo3's final model) or model.zip")
    if not path.is_file():
        raise CLIError(f"model file {str(model)!r} not found")
    return path


def load_model(
    path: str | Path,
    algo: str | None,
    env=None,
    device: str = "auto",
    train: bool = False,
    env_id: str | None = None,
    **changes: Any,
):
    """
    Load a saved model, checking the zip, its algorithm and, with ``env``, its spaces (before loading the weights).
    Every problem with the file is a :class:`CLIError`.

    :param path: The ``.zip``
    :param algo: The expected algorithm, or None to detect it (:func:`detect_algo`)
    :param env: The env it will run on (checked against the saved spaces)
    :param device: Torch device
    :param train: Attach ``env`` to the model to continue training (any number of envs)
    :param env_id: The env id (to find rl-zoo3's ``args.yml`` of the run)
    :param changes: Attributes to change on load (SB3's ``load(**kwargs)``, e.g. ``learning_rate``)
    :return: ``(model, algo)``
    """
    from stable_baselines3.common.save_util import json_to_data

    name = repr(str(path))
    raw = read_model_zip(path)
    detected = detect_algo(path, env_id)
    if algo is None and detected is None:
        raise CLIError(f"cannot tell which algorithm saved {name}: pass --algo (one of {', '.join(algorithms())})")
    if algo is not None and detected is not None and algo != detected and {algo, detected} <= set(DETECTABLE):
        raise CLIError(f"{name} is a {detected} model, not --algo {algo}")
    detected = algo or detected
    assert detected is not None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SB3 warns (several lines) for each object it cannot deserialize: see below
        try:
            data = json_to_data(json.dumps(raw))
        except ImportError as error:  # a class from a module that is not installed
            raise CLIError(f"{name} needs a module that is not installed: {short(error)}") from None
        except Exception as error:  # cloudpickle of damaged bytes
            raise CLIError(
                f"model file {name} is corrupted: the objects in its 'data' cannot be read ({type(error).__name__})"
            ) from None
    lost = [key for key in ("policy_class", "observation_space", "action_space") if key in raw and key not in data]
    if lost:
        raise CLIError(f"cannot rebuild the {' and '.join(lost)} saved in {name} (saved with other package versions?)")
    if env is not None:
        for space in ("observation", "action"):
            saved, current = data.get(f"{space}_space"), getattr(env, f"{space}_space")
            if saved is not None and saved != current:
                raise CLIError(f"{space} space mismatch: {name} was trained on {saved}, the env has {current}")
    cls = get_algo_class(detected)
    try:
        model = cls.load(path, env=env if train else None, device=device, print_system_info=False, **changes)
    except (
        ValueError,  # e.g. policy_kwargs that differ from the stored ones, weights of other shapes
        TypeError,
        KeyError,
        AttributeError,
        RuntimeError,
        EOFError,
        ImportError,
        OSError,
        AssertionError,
        pickle.UnpicklingError,
        zipfile.BadZipFile,
    ) as error:
        with_changes = f" with {sorted(changes)}" if changes else ""
        raise CLIError(f"cannot load {name}{with_changes}: {type(error).__name__}: {short(error)}") from None
    return model, detected


__all__ = [
    "DETECTABLE",
    "ZooYamlLoader",
    "algo_of",
    "detect_algo",
    "load_model",
    "read_model_zip",
    "resolve_model_path",
    "zoo_file",
]
