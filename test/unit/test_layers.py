"""The package's layers: every import points down the layer order (an import walk over the source).

The order is data (:data:`LAYERS`, lowest first). A module may import from its own layer and from any layer
below it, never from one above, at module level or inside a function alike; the numerical layers never import
rclpy. The walk parses the source (nothing is imported), so it sees imports under ``TYPE_CHECKING`` and in
functions as well.
"""
import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "robust_planner"

LAYERS = (
    ("robust_planner", "robust_planner.errors"),  # the exception hierarchy and the package's version
    ("robust_planner.util",),  # bounded text, safe file input, atomic outputs, budgets, processes
    ("robust_planner.bag",),  # MCAP recordings: write, read, check, recover (no planning)
    ("robust_planner.models",),  # the model definitions: the users' API
    ("robust_planner.dynamics",),  # derivation, sensitivities, boundary conditions, generated code, metrics
    ("robust_planner.methods",),  # the solution methods, limits, evaluation, duration and spec search
    ("robust_planner.analysis",),  # plant simulator, identification, report, plots, compare
    ("robust_planner.files",),  # configs, plan files, parameter tables, resources
    ("robust_planner.library",),  # motion libraries: spec, entries, folder, pool and Ray runs, lookup
    ("robust_planner.ros",),  # the nodes, their client, launcher and worker process
    ("robust_planner.cli",),  # the command line
)
"""Layers, lowest first; each entry lists the packages (or modules) of one layer."""
FIRST_ROS_LAYER = 9
"""The layers below this one (everything but ``ros`` and ``cli``) never import rclpy."""


def _module_name(path: Path) -> str:
    parts = path.relative_to(PKG.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> int:
    best, level = -1, None
    for i, members in enumerate(LAYERS):
        for m in members:
            if (module == m or module.startswith(m + ".")) and len(m) > best:
                best, level = len(m), i
    assert level is not None, f"{module} is in no layer of LAYERS"
    return level


def _imports(path: Path, text: str) -> list[tuple[int, str]]:
    """(line, absolute module) of every import in the file, relative ones resolved."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(text, str(path))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.append((node.lineno, mod))
            out += [(node.lineno, f"{mod}.{a.name}") for a in node.names if (PKG.parent / (mod + "." + a.name)
                                                                             .replace(".", "/")).is_dir()
                    or (PKG.parent / ((mod + "." + a.name).replace(".", "/") + ".py")).is_file()]
    return out


SOURCES = sorted(PKG.rglob("*.py"))


def _violations(path: Path, text: str | None = None) -> list[str]:
    here = _module_name(path)
    mine = _layer(here)
    bad = []
    for line, mod in _imports(path, path.read_text() if text is None else text):
        if mod.split(".")[0] == "rclpy" and mine < FIRST_ROS_LAYER:
            bad.append(f"{path.relative_to(PKG.parent)}:{line}: {here} imports rclpy")
        if mod.split(".")[0] != "robust_planner":
            continue
        if _layer(mod) > mine:
            bad.append(f"{path.relative_to(PKG.parent)}:{line}: {here} (layer {LAYERS[mine][0]}) imports {mod} "
                       f"(layer {LAYERS[_layer(mod)][0]}, above it)")
    return bad


def test_the_ros_layers_are_ros_and_cli():
    assert [m for layer in LAYERS[FIRST_ROS_LAYER:] for m in layer] == ["robust_planner.ros", "robust_planner.cli"]


def test_every_module_is_in_a_layer():
    assert [_module_name(p) for p in SOURCES if _layer(_module_name(p)) < 0] == []


def test_imports_point_down_the_layer_order():
    bad = [v for p in SOURCES for v in _violations(p)]
    assert bad == [], "\n".join(bad)


@pytest.mark.parametrize("source, want", [
    ("from ..ros import keys\n", "imports robust_planner.ros"),
    ("from ..cli.common import x\n", "imports robust_planner.cli.common"),
    ("import rclpy\n", "imports rclpy"),
])
def test_the_walk_finds_an_upward_import(source, want):
    """The check can fail: an upward import in a (not written) module of the methods layer is reported."""
    out = _violations(PKG / "methods" / "_layer_probe.py", source)
    assert any(want in v for v in out), out


FACADE = "robust_planner.methods.planning"
"""The one planning entry point: the methods it calls (at module level or in a function) sit below it."""


def _below_facade_cycles(texts: dict[str, str] | None = None) -> list[str]:
    """Modules the facade reaches (its imports, theirs, ...) that import the facade back: a circle."""
    graph = {}
    for p in SOURCES:
        name = _module_name(p)
        text = (texts or {}).get(name, p.read_text())
        graph[name] = {m for _, m in _imports(p, text) if m.startswith("robust_planner.") and m != name}
    for name, text in (texts or {}).items():
        if name not in graph:
            graph[name] = {m for _, m in _imports(PKG / "methods" / (name.rsplit(".", 1)[1] + ".py"), text)}
    reached, todo = set(), [m for m in graph.get(FACADE, ()) if m in graph]
    while todo:
        m = todo.pop()
        if m in reached:
            continue
        reached.add(m)
        todo += [n for n in graph.get(m, ()) if n in graph and n != FACADE]
    return sorted(m for m in reached if FACADE in graph.get(m, ()))


def test_the_methods_the_facade_calls_do_not_call_it_back():
    """planning -> duration -> limited -> planning was a circle (issue: the limited path sat above the facade)."""
    assert _below_facade_cycles() == []


def test_the_circle_check_can_fail():
    limited = (PKG / "methods" / "limited.py").read_text() + "\nfrom .planning import plan\n"
    assert _below_facade_cycles({"robust_planner.methods.limited": limited}) == ["robust_planner.methods.limited"]
