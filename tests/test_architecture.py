"""The one-way architecture, checked on the source: who may import whom (README, "Layout").

Layers, lowest first; a module may import its own layer and the layers below it, never above:

1. ``leaf``: NumPy-only helpers (transforms, metrics, step bound, ``geometry/``, JSON values, the GL choice);
2. ``data``: the scene as data (spec, materials, the static ``Scene``), NumPy only;
3. ``controllers`` (with ``controllers.models``): leaf and data only, never the simulator;
4. ``suite``: MJCF building, grippers, ``arms/``, the task, the registered domains;
5. ``rollout``: the one episode loop;
6. ``recording``: ``dirigid_suite/recording/``;
7. ``experiments``: ``dirigid_suite/experiments/`` (may use the controllers);
8. ``cli``.

``controllers`` sits beside the suite, not under it: the suite never imports it, and it never imports
the suite proper.
"""

from __future__ import annotations

import ast
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("dirigid_suite", "controllers")

LEAF = ("dirigid_suite.transforms", "dirigid_suite.metrics", "dirigid_suite.step_bound", "dirigid_suite.geometry",
        "dirigid_suite.headless", "dirigid_suite.json_values")
DATA = ("dirigid_suite.spec", "dirigid_suite.materials", "dirigid_suite.scene")
ORDER = ("leaf", "data", "controllers", "suite", "rollout", "recording", "experiments", "cli")
# Which layers each layer may import (controllers and suite are side by side above data).
ALLOWED = {
    "leaf": {"leaf"},
    "data": {"leaf", "data"},
    "controllers": {"leaf", "data", "controllers"},
    "suite": {"leaf", "data", "suite"},
    "rollout": {"leaf", "data", "suite", "rollout"},
    "recording": {"leaf", "data", "suite", "rollout", "recording"},
    "experiments": {"leaf", "data", "controllers", "suite", "rollout", "recording", "experiments"},
    "cli": set(ORDER),
}
# Third-party packages that only some layers may import.
RESTRICTED = {
    "mujoco": {"suite", "rollout", "recording", "experiments", "cli"},
    "dm_control": {"suite", "rollout", "recording", "experiments", "cli"},
    "dm_env": {"suite", "rollout", "recording", "experiments", "cli"},
    "rerun": {"recording"},
    "matplotlib": {"experiments"},
    "tqdm": {"experiments", "cli"},
    "ray": {"experiments"},
    "gymnasium": {"suite"},
}


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _sources() -> dict[str, pathlib.Path]:
    out = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            out[_module_name(path)] = path
    return out


SOURCES = _sources()


def _layer(module: str) -> str:
    def within(prefixes):
        return any(module == p or module.startswith(p + ".") for p in prefixes)

    if module.startswith("controllers"):
        return "controllers"
    if within(LEAF):
        return "leaf"
    if within(DATA):
        return "data"
    if within(("dirigid_suite.rollout",)):
        return "rollout"
    if within(("dirigid_suite.recording",)):
        return "recording"
    if within(("dirigid_suite.experiments",)):
        return "experiments"
    if within(("dirigid_suite.cli",)):
        return "cli"
    return "suite"


def _imports(module: str) -> list[tuple[str, tuple[str, ...], int]]:
    """(imported module, imported names, line) of every import statement of ``module``, at any depth."""
    path = SOURCES[module]
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(alias.name, (), node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            names = tuple(alias.name for alias in node.names)
            submodules = [f"{base}.{n}" for n in names if f"{base}.{n}" in SOURCES]
            if submodules:  # ``from package import module``
                out += [(m, (), node.lineno) for m in submodules]
                rest = tuple(n for n in names if f"{base}.{n}" not in SOURCES)
                if rest:
                    out.append((base, rest, node.lineno))
            else:
                out.append((base, names, node.lineno))
    return out


def _own(target: str) -> str | None:
    """The module of this repository that ``target`` names (``None`` for a third-party import)."""
    while target and target not in SOURCES:
        target = target.rpartition(".")[0]
    return target or None


def _edges() -> dict[str, set[str]]:
    graph = {m: set() for m in SOURCES}
    for module in SOURCES:
        for target, _, _ in _imports(module):
            own = _own(target)
            if own is not None and own != module:
                graph[module].add(own)
    return graph


def test_every_import_points_down_the_layers():
    wrong = []
    for module in SOURCES:
        layer = _layer(module)
        for target, _, line in _imports(module):
            own = _own(target)
            top = target.split(".")[0]
            if own is not None:
                if own in (module, "dirigid_suite"):
                    continue
                if _layer(own) not in ALLOWED[layer]:
                    wrong.append(f"{module}:{line} ({layer}) imports {own} ({_layer(own)})")
            elif top in RESTRICTED and layer not in RESTRICTED[top]:
                wrong.append(f"{module}:{line} ({layer}) imports {top}")
    assert not wrong, "imports against the layers:\n" + "\n".join(wrong)


def test_the_package_entry_loads_only_the_suite_proper_on_demand():
    import dirigid_suite

    layers = {name: _layer(module) for name, module in dirigid_suite._PUBLIC.items()}
    assert {"controllers", "rollout", "recording", "experiments", "cli"}.isdisjoint(layers.values()), layers
    for name in dirigid_suite.__all__:
        assert getattr(dirigid_suite, name) is not None


def test_no_import_cycle_between_modules():
    graph = _edges()
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(node: str) -> None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycles.append(" -> ".join(stack[stack.index(nxt):] + [nxt]))
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)
    assert not cycles, "import cycles:\n" + "\n".join(cycles)


def _private_imports(path: pathlib.Path, module: str) -> list[str]:
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for target, names, line in _imports(module) if module in SOURCES else []:
        own = _own(target)
        if own is None or own == module:
            continue
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        if private:
            found.append(f"{path.relative_to(ROOT)}:{line} takes {private} from {own}")
        leaf = own.rpartition(".")[2]
        if leaf.startswith("_") and own.rpartition(".")[0] != package:
            found.append(f"{path.relative_to(ROOT)}:{line} imports the private module {own}")
    return found


def test_no_private_name_is_imported_across_modules():
    found = []
    for module, path in SOURCES.items():
        found += _private_imports(path, module)
    assert not found, "\n".join(found)


def test_importing_the_controllers_loads_no_simulator():
    code = (
        "import sys, controllers\n"
        "for name in controllers.available():\n"
        "    controllers.make(name)\n"
        "loaded = sorted(m for m in ('mujoco', 'dm_control', 'dm_env', 'rerun') if m in sys.modules)\n"
        "assert not loaded, loaded\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


@pytest.mark.parametrize("module", ["dirigid_suite.geometry", "dirigid_suite.spec", "dirigid_suite.scene",
                                    "dirigid_suite.metrics", "dirigid_suite.step_bound"])
def test_leaf_and_data_modules_import_without_the_simulator(module):
    code = (f"import sys, {module}\n"
            "loaded = sorted(m for m in ('mujoco', 'dm_control', 'dm_env') if m in sys.modules)\n"
            "assert not loaded, loaded\n")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_every_subpackage_is_installed():
    """A non-editable install ships only the packages ``pyproject.toml`` lists: a new folder must be
    listed there too."""
    text = (ROOT / "pyproject.toml").read_text()
    listed = text[text.index("packages = ["): text.index("]", text.index("packages = ["))]
    for package in PACKAGES:
        for init in (ROOT / package).rglob("__init__.py"):
            name = _module_name(init)
            assert f'"{name}"' in listed, f"{name} is missing from [tool.setuptools] packages"
