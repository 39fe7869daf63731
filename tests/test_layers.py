"""The import structure of flightid/: no circle between files, none between packages, and no
import from a lower layer to a higher one.

Every ``import`` statement of every module counts, at module top or inside a function (a deferred
import is still a dependency). The layers are the pipeline's order, lowest first; docs/CONVENTIONS.md
("Layers") holds the same table. A module may import its own layer and those below it. A new
top-level module or package of flightid/ belongs in :data:`LAYERS` before this test passes.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

from conftest import PACKAGE, statements

#: The layers, lowest first: each entry a top-level module or package of flightid/ ("" is the
#: package's own __init__.py, the public API).
LAYERS = (
    ("errors", "units", "version"),             # what everything raises; unit conversions; the version
    ("aircraft", "atmosphere", "statistics"),   # constants and plain formulas
    ("records",),                               # the data contract
    ("base", "kinematics", "excitation", "input_design", "manoeuvres", "noise"),  # the estimator contract;
                                                # motion, inputs and the paper's pseudo-noise
    ("simulation", "importers"),                # where records come from (true motion)
    ("sensors",),                               # what the instruments make of it
    ("reconstruction",),                        # the data-compatibility check
    ("coefficients",),                          # coefficients and regressors of a record
    ("models",),                                # the aircraft models
    ("estimators",),                            # the methods (and the model-structure search)
    ("validation", "proof"),                    # models flown on other records; proof of match
    ("report", "exporting"),                    # tables, figures and documents; models written out
    ("runs",),                                  # run files, the demo
    ("campaign",),                              # Monte-Carlo campaigns of runs
    ("cli", ""),                                # the command line; the package's public face
)

LAYER = {unit: i for i, units in enumerate(LAYERS) for unit in units}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _resolve(name: str) -> str | None:
    """The flightid module ``name`` loads (its longest prefix that is a module), or None."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, tree: ast.Module) -> set[str]:
    """Every flightid module that ``module`` (parsed: ``tree``) imports, at any depth of its code."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in statements(tree):
        if isinstance(node, ast.Import):
            found |= {_resolve(a.name) for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            for alias in node.names:  # "from P import m": the module P.m where it is one, else P
                found.add(_resolve(f"{base}.{alias.name}") if f"{base}.{alias.name}" in MODULES else _resolve(base))
    return {m for m in found if m and m != module}


@pytest.fixture(scope="module")
def graph(package_trees):
    """{module: the flightid modules it imports} of every module of flightid/."""
    return {m: _imports(m, package_trees[path]) for m, path in MODULES.items()}


def unit(module: str) -> str:
    """The top-level module or package of flightid/ that ``module`` belongs to."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected parts of more than one node (Tarjan's algorithm)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(sorted(part))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_module_has_a_layer():
    unknown = sorted({unit(m) for m in MODULES} - set(LAYER))
    assert not unknown, (f"flightid/{unknown[0]} is in no layer: add it to LAYERS in tests/test_layers.py and to "
                         "the layer table of docs/CONVENTIONS.md")
    stale = sorted(set(LAYER) - {unit(m) for m in MODULES})
    assert not stale, f"LAYERS names {stale}, which flightid/ no longer has: take it out here and in docs/CONVENTIONS.md"


def test_no_circle_between_files(graph):
    circles = _circles(graph)
    assert not circles, "import circle between files: " + "; ".join(" <-> ".join(c) for c in circles)


def test_no_circle_between_packages(graph):
    units = defaultdict(set)
    for m, targets in graph.items():
        units[unit(m)] |= {unit(t) for t in targets} - {unit(m)}
    circles = _circles(units)
    assert not circles, "import circle between packages: " + "; ".join(" <-> ".join(c) for c in circles)


def test_no_import_from_a_lower_layer_to_a_higher_one(graph):
    upward = [f"{m} ({unit(m) or 'flightid'}, layer {LAYER[unit(m)]}) imports {t} "
              f"({unit(t) or 'flightid'}, layer {LAYER[unit(t)]})"
              for m, targets in sorted(graph.items()) for t in sorted(targets)
              if unit(m) in LAYER and unit(t) in LAYER and LAYER[unit(t)] > LAYER[unit(m)]]
    assert not upward, "import to a higher layer: " + "; ".join(upward)


def test_the_reader_sees_deferred_and_relative_imports():
    """The graph is no weaker than the code: an import inside a function, a relative
    ``from .. import module`` and a package's name all become arrows."""
    source = ("def f():\n    from ..reconstruction import data\n"
              "class C:\n    def g(self):\n        import flightid.report.axes\n"
              "from .. import sensors\nfrom ..records import FlightRecord\n")
    assert _imports("flightid.simulation.lateral", ast.parse(source)) == {
        "flightid.reconstruction.data", "flightid.report.axes", "flightid.sensors", "flightid.records"}


def test_no_import_the_reader_cannot_see():
    """``__import__`` and ``sys.modules`` lookups would be arrows this test does not draw."""
    hidden = [f"{m}: {word}" for m, path in MODULES.items() for word in ("__import__(", "sys.modules[")
              if word in path.read_text()]
    assert not hidden, "imports hidden from the layer check: " + "; ".join(hidden)
