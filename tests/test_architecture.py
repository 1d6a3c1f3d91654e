"""The package's layout (docs/DESIGN.md §3): no import cycle, one rollout loop, small modules, old paths kept."""

import ast
import importlib
import pathlib
import pickle
import subprocess
import sys

import pytest

from sb3_primitives.common.compat import MOVED_MODULES

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / "sb3_primitives"


def _modules() -> dict[str, pathlib.Path]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        modules[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return modules


def import_graph() -> dict[str, set[str]]:
    """:return: module -> the package's modules it imports, at any depth (imports inside functions count)."""
    modules = _modules()
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
                targets = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base for alias in node.names]
            else:
                continue
            graph[name].update(target for target in targets if target in modules and target != name)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """:return: the strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for other in graph[node]:
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            component = []
            while True:
                other = stack.pop()
                component.append(other)
                if other == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return found


def test_cycles_found_on_hand_made_graphs():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    assert cycles({"a": {"b"}, "b": {"a"}, "c": {"a"}}) == [["a", "b"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == [["a", "b", "c"]]


def test_no_import_cycle():
    assert cycles(import_graph()) == []


def test_common_imports_no_algorithm_or_front_end():
    # the core is below the algorithms, the tools and the front ends (docs/DESIGN.md §3)
    above = ("ppo", "a2c", "recurrent", "option_critic", "mlsh", "tools", "cli", "experiments", "zoo", "registry")
    upward = {
        name: sorted(target for target in targets if [*target.split("."), ""][1] in above)
        for name, targets in import_graph().items()
        if name.startswith("sb3_primitives.common")
    }
    assert {name: targets for name, targets in upward.items() if targets} == {}


def test_one_rollout_loop():
    definitions = [
        f"{path.relative_to(PACKAGE)}:{node.lineno}"
        for path in PACKAGE.rglob("*.py")
        for node in ast.walk(ast.parse(path.read_text()))
        if isinstance(node, ast.FunctionDef) and node.name == "collect_rollouts"
    ]
    assert 1 <= len(definitions) <= 2, definitions


def test_module_sizes():
    sizes = {str(path.relative_to(PACKAGE)): len(path.read_text().splitlines()) for path in PACKAGE.rglob("*.py")}
    assert {path: size for path, size in sizes.items() if size > 600} == {}


def test_top_level_modules():
    top = sorted(path.name for path in PACKAGE.glob("*.py"))
    assert len(top) <= 8, top


def test_old_module_paths():
    # a fresh process: the old path imports the new module itself, with a DeprecationWarning
    code = (
        "import importlib, warnings\n"
        "from sb3_primitives.common.compat import MOVED_MODULES\n"
        "for old, new in MOVED_MODULES.items():\n"
        "    with warnings.catch_warnings(record=True) as caught:\n"
        "        warnings.simplefilter('always')\n"
        "        module = importlib.import_module(old)\n"
        "    assert module is importlib.import_module(new), old\n"
        "    assert any(issubclass(w.category, DeprecationWarning) and new in str(w.message) for w in caught), old\n"
        "print(len(MOVED_MODULES))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert int(result.stdout) == len(MOVED_MODULES) > 0


@pytest.mark.parametrize(
    "old, name",
    [
        ("sb3_primitives.transfer", "PrimitiveFreezingAdam"),
        ("sb3_primitives.policies", "InfoBottleneckEnsemblePolicy"),
        ("sb3_primitives.ensemble", "PrimitiveEnsemble"),
        ("sb3_primitives.buffers", "PrimitivesRolloutBuffer"),
        ("sb3_primitives.callbacks", "PrimitiveUsageCallback"),
    ],
)
def test_pickled_old_class_path(old, name):
    # what a model saved before 0.8 holds: a class by its old module path (pickle protocol 0's GLOBAL opcode)
    cls = pickle.loads(f"c{old}\n{name}\n.".encode())
    assert cls.__name__ == name
    assert cls is getattr(importlib.import_module(MOVED_MODULES[old]), name)
