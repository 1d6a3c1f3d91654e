"""Sphinx configuration of the documentation: ``python -m sphinx -W --keep-going -b html docs docs/_build/html``."""

from __future__ import annotations

import contextlib
import io
import os
import sys
from typing import Any

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
sys.path.insert(0, ROOT)  # the package of this checkout, whatever is installed
os.environ.setdefault("MUJOCO_GL", "egl")

import sb3_primitives  # noqa: E402

project = "sb3-primitives"
author = "the sb3-primitives developers"
copyright = "2026, the sb3-primitives developers"
release = sb3_primitives.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
# the design notes (docs/DESIGN.md) are a page of their own on GitHub, included by method.md here (not a second page)
exclude_patterns = ["_build", "_generated", "DESIGN.*"]
myst_heading_anchors = 3

html_theme = "sphinx_rtd_theme"
html_title = f"sb3-primitives {release}"
html_static_path: list[str] = []

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
# the members each module defines (not the names it re-exports: they are documented where they are defined), with or
# without a docstring (constants such as ENV_IDS are referenced from other docstrings)
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_inherit_docstrings = False  # gymnasium's step / reset docstrings are not this package's
autosummary_generate = False

# every cross-reference into this package must resolve (a broken :func:`~sb3_primitives...` fails the -W build);
# names of other packages (numpy, torch, gymnasium, SB3, ...) and of typing are not documented here
nitpicky = True
_EXTERNAL = (
    r"(np|numpy|th|torch|nn|gym|gymnasium|spaces|stable_baselines3|sb3_contrib|matplotlib|plt|optuna|rl_zoo3|ray|"
    r"argparse|collections|typing|typing_extensions|types|os|pathlib|abc|dataclasses|enum|numbers|io|PIL|imageio|yaml|"
    r"minigrid|mujoco|gymnasium_robotics|sklearn)(\..*)?"
)
_NAMES = (
    r"Any|Callable|Sequence|Mapping|Iterable|Iterator|Generator|Literal|TypeVar|ClassVar|Optional|Union|NoReturn|"
    r"Self|T|ArrayLike|NDArray|PathLike|Path|Tensor|Module|Parameter|Space|Env|VecEnv|VecEnvWrapper|VecNormalize|"
    r"BaseAlgorithm|OnPolicyAlgorithm|BaseCallback|EvalCallback|Logger|Schedule|GymEnv|MaybeCallback|"
    r"ActorCriticPolicy|BasePolicy|BaseFeaturesExtractor|Distribution|RolloutBuffer|DictRolloutBuffer|Figure|"
    r"ndarray|dtype|device|PyTorchObs|TensorDict|RolloutBufferSamples|DictRolloutBufferSamples|Trial|"
    r"ExperimentManager|Axes|AntEnv|optional|default|callable|iterable|sequence"
)
nitpick_ignore_regex = [
    (r"py:.*", _EXTERNAL),
    (r"py:.*", rf"({_NAMES})"),
    (r"py:.*", r"(int|float|str|bool|bytes|dict|list|tuple|set|frozenset|object|type|None|Ellipsis|NotImplemented)"),
    (r"py:.*", r"[A-Za-z_]+Error|Exception|BaseException|KeyboardInterrupt|SystemExit"),
    # private mixins and TypeVars (bases and signatures): not documented
    (r"py:.*", r"sb3_primitives(\.\w+)*\.(_\w+|Self\w+|T)"),
    (r"py:.*", r"Self\w+"),
    # Sphinx cannot parse the signature of a dataclass whose last fields default to a factory
    # (``x: dict[str, Any] = <factory>``) and splits it at its commas
    (r"py:class", r"dict\[str"),
]
# type aliases (documented as data, named in signatures as classes)
nitpick_ignore = [
    ("py:class", "sb3_primitives.tools.transfer.ModelOrPolicy"),
    ("py:class", "sb3_primitives.tools.freezing.ModelOrPolicy"),
    ("py:class", "RecurrentState"),
]


def _canonical(obj: object) -> str | None:
    module, qualname = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    if isinstance(module, str) and isinstance(qualname, str) and module.startswith("sb3_primitives"):
        return f"{module}.{qualname}"
    return None


def _resolve_imported(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """
    Resolve a reference to a name of this package through the namespace it is written in: ``sb3_primitives.PPO``
    (re-exported from ``sb3_primitives.ppo``), ``:class:`InfoBottleneckEnsemblePolicy``` in a module that imports it,
    ``:meth:`act``` of a class that inherits it, ``:data:`METHODS``` imported from another module; else the one
    object of this package with that (dotted) name. A name that is not there, or that several objects have, stays
    unresolved (and fails the build).
    """
    import importlib

    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip("~.")
    scopes = []
    for module_name, class_name in ((node.get("py:module"), node.get("py:class")), (None, None)):
        try:
            scope: object = importlib.import_module(module_name) if module_name else None
        except ImportError:
            continue
        for part in (class_name or "").split("."):
            scope = getattr(scope, part, None) if part and scope is not None else scope
        scopes.append(scope)
    domain = env.get_domain("py")
    first, *rest = target.split(".")
    found = None
    for scope in scopes:
        if scope is None and first == "sb3_primitives":
            found = importlib.import_module("sb3_primitives")
        elif scope is not None and hasattr(scope, first):
            found = getattr(scope, first)
        else:
            continue
        for part in rest:
            found = getattr(found, part, None)
        if found is not None:
            break
    module = sys.modules.get(node.get("py:module") or "")
    if found is None and module is not None and not node.get("py:class") and not rest:
        # a method named in a module's docstring: the module's one class that defines it
        owners = list({
            id(value): value for value in vars(module).values()  # aliases (MlpPolicy) are the same class
            if isinstance(value, type) and value.__module__ == module.__name__ and first in vars(value)
        }.values())  # fmt: skip
        found = getattr(owners[0], first) if len(owners) == 1 else None
    if found is None:  # a name the module does not import (e.g. under TYPE_CHECKING): this package's one object of it
        matches = [full for full in domain.objects if full.startswith("sb3_primitives.") and full.endswith("." + target)]
        if len(matches) != 1:
            return None  # none, or ambiguous (``act`` of several classes): unresolved
        return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", matches[0], node, contnode)
    names = [name] if (name := _canonical(found)) else []
    if not names:  # data (a constant): the documented module-level names that are this very object
        names = [
            full for full in domain.objects
            if full.rsplit(".", 1)[-1] == target.rsplit(".", 1)[-1]
            and getattr(importlib.import_module(full.rsplit(".", 1)[0]), target.rsplit(".", 1)[-1], None) is found
        ]  # fmt: skip
    for name in names:
        if name in domain.objects:
            return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", name, node, contnode)
    return None


def _generate(app: Any) -> None:
    """Write the command line's ``--help`` texts and the experiments' list into ``_generated/`` (included by the guide)."""
    from sb3_primitives.cli import build_parser
    from sb3_primitives.cli.reproduce import list_experiments

    out = os.path.join(app.srcdir, "_generated")
    os.makedirs(out, exist_ok=True)
    parser = build_parser()
    os.environ["COLUMNS"] = "110"
    for command in ("train", "eval", "record", "plot", "reproduce"):
        text = io.StringIO()
        with contextlib.redirect_stdout(text), contextlib.suppress(SystemExit):
            parser.parse_args([command, "--help"])
        _write(os.path.join(out, f"{command}.txt"), text.getvalue())
    _write(os.path.join(out, "experiments.txt"), list_experiments() + "\n")


def _write(path: str, text: str) -> None:
    old = None
    if os.path.isfile(path):
        with open(path, encoding="utf-8") as file:
            old = file.read()
    if old != text:  # unchanged files keep their time: no rebuild of the pages that include them
        with open(path, "w", encoding="utf-8") as file:
            file.write(text)


def setup(app: Any) -> None:
    app.connect("builder-inited", _generate)
    app.connect("missing-reference", _resolve_imported)
