"""The floor plan's rules (issue 37), read from the package's sources with `ast`: no import cycle
between sub-packages, no private name imported across packages, no module over 400 lines, and no
function named like a module of its package (which `import vlcpose.x` would shadow). Each rule is
a function of the parsed tree, so that a test can break it on purpose and see it fail."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

import vlcpose

PACKAGE = Path(vlcpose.__file__).resolve().parent
MAX_LINES = 400


@dataclass(frozen=True)
class Module:
    name: str  # dotted, "vlcpose.solvers.optim.ml"
    package: str  # the package it is in: itself for an __init__
    tree: ast.Module
    lines: int


def _modules(root: Path = PACKAGE) -> list[Module]:
    found = []
    for path in sorted(root.rglob("*.py")):
        parts = ("vlcpose",) + path.relative_to(root).with_suffix("").parts
        is_init = parts[-1] == "__init__"
        name = ".".join(parts[:-1] if is_init else parts)
        text = path.read_text(encoding="utf-8")
        package = name if is_init else name.rsplit(".", 1)[0]
        found.append(Module(name, package, ast.parse(text, str(path)), len(text.splitlines())))
    return found


def _imports(module: Module):
    """(target, imported name or None) of every import in `module`, anywhere in it, resolved to
    dotted names in the package (imports of other packages left out)."""
    for node in ast.walk(module.tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.package.split(".")[: len(module.package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target == "vlcpose" or target.startswith("vlcpose."):
                for alias in node.names:
                    yield target, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("vlcpose."):
                    yield alias.name, None


def _stage(dotted: str) -> str | None:
    """The sub-package (or root module) a dotted name is in; None for the package itself."""
    parts = dotted.split(".")
    return parts[1] if len(parts) > 1 else None


def stage_graph(modules: list[Module]) -> dict[str, set[str]]:
    """Which sub-packages (and root modules) import which, the package's own __init__ (the
    public facade, which imports every stage) left out."""
    graph: dict[str, set[str]] = {}
    for module in modules:
        source = _stage(module.name)
        if source is None:
            continue
        for target, name in _imports(module):
            full = target if name is None else f"{target}.{name}"
            destination = _stage(full)
            if destination is not None and destination != source:
                graph.setdefault(source, set()).add(destination)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """The edges (a, b) of `graph` from which a leads back to a."""

    def reaches(start: str, goal: str) -> bool:
        seen, todo = set(), [start]
        while todo:
            node = todo.pop()
            if node == goal:
                return True
            if node not in seen:
                seen.add(node)
                todo.extend(graph.get(node, ()))
        return False

    return sorted((a, b) for a, targets in graph.items() for b in targets if reaches(b, a))


def private_imports_across_packages(modules: list[Module]) -> list[str]:
    packages = {m.name for m in modules if m.package == m.name}
    found = []
    for module in modules:
        for target, name in _imports(module):
            if name is None or not name.startswith("_") or name.startswith("__"):
                continue
            home = target if target in packages else target.rsplit(".", 1)[0]
            if home != module.package:
                found.append(f"{module.name} imports {target}.{name}")
    return found


def long_modules(modules: list[Module]) -> list[str]:
    return [f"{m.name}: {m.lines} lines" for m in modules if m.lines > MAX_LINES]


def functions_named_like_modules(modules: list[Module]) -> list[str]:
    """Top-level functions named like another module of their package, and names a package's
    __init__ imports over one of its modules: `package.name` would be the function where a
    reader expects the module."""
    children: dict[str, set[str]] = {}
    for m in modules:
        if m.name != "vlcpose":
            children.setdefault(m.name.rsplit(".", 1)[0], set()).add(m.name.rsplit(".", 1)[1])
    found = []
    for m in modules:
        siblings = children.get(m.package, set())
        for node in m.tree.body:
            # A function named like its own module (`render.render`) shadows nothing.
            own = m.name.rsplit(".", 1)[-1]
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and node.name in siblings - {own}:
                found.append(f"{m.name}.{node.name}")
            if m.package == m.name and isinstance(node, ast.ImportFrom) and node.module:
                # `from .x import name` in a package's __init__ binds `name` over its module.
                for alias in node.names:
                    if (alias.asname or alias.name) in siblings:
                        found.append(f"{m.name}.{alias.asname or alias.name} (from {node.module})")
    return found


@pytest.fixture(scope="module")
def modules():
    return _modules()


def test_no_import_cycle_between_sub_packages(modules):
    assert cycles(stage_graph(modules)) == []


def test_no_private_name_is_imported_across_packages(modules):
    assert private_imports_across_packages(modules) == []


def test_no_module_is_over_400_lines(modules):
    assert long_modules(modules) == []


def test_no_function_is_named_like_a_module_of_its_package(modules):
    assert functions_named_like_modules(modules) == []


def _parsed(name: str, source: str) -> Module:
    package = name if name.endswith("__init__") else name.rsplit(".", 1)[0]
    name = name.removesuffix(".__init__")
    return Module(name, package.removesuffix(".__init__"), ast.parse(source), len(source.splitlines()))


def test_each_rule_fails_when_broken(modules):
    # The package's own modules with one rule broken each, as an edit would break it.
    circle = [*modules, _parsed("vlcpose.model.extra", "from ..solvers import SOLVERS\n")]
    assert ("model", "solvers") in cycles(stage_graph(circle))
    private = [*modules, _parsed("vlcpose.tracking.extra", "from ..solvers.optim.lanes import _STRIDE\n")]
    assert private_imports_across_packages(private) == [
        "vlcpose.tracking.extra imports vlcpose.solvers.optim.lanes._STRIDE"
    ]
    within = [*modules, _parsed("vlcpose.solvers.optim.extra", "from .lanes import _STRIDE\n")]
    assert private_imports_across_packages(within) == []
    long = [*modules, _parsed("vlcpose.io.extra", "x = 1\n" * (MAX_LINES + 1))]
    assert long_modules(long) == ["vlcpose.io.extra: 401 lines"]
    shadow = [*modules, _parsed("vlcpose.tracking.extra", "def smoother(track):\n    return track\n")]
    assert functions_named_like_modules(shadow) == ["vlcpose.tracking.extra.smoother"]
    facade = [m for m in modules if m.name != "vlcpose.estimation"]
    facade.append(_parsed("vlcpose.estimation.__init__", "from .solving import solve as solving\n"))
    assert functions_named_like_modules(facade) == ["vlcpose.estimation.solving (from solving)"]
