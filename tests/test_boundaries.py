"""The layers of ARCHITECTURE.md hold: agent-side packages import no simulator, and no
package imports one above it. Each rule is checked twice: by importing every module of
the lower packages in a fresh interpreter (what actually gets loaded), and by reading
their source for every import, those inside functions included (what could get loaded)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

AGENT_SIDE = ("agent", "reasoning", "memory", "mapping", "perception")
PRIVILEGED = ("navprobe.sim", "navprobe.envs.builtin", "navprobe.episodes", "navprobe.eval")

# (packages below, the packages above them they must not import, modules the walk must see)
LAYER_RULES = {
    "agent side imports no simulator": (AGENT_SIDE, PRIVILEGED, 3),
    "viz imports no evaluation or cli": (("viz",), ("navprobe.eval", "navprobe.cli"), 10),
    "memory and mapping import no viz": (("memory", "mapping"), ("navprobe.viz",), 10),
    "viz imports no agent": (("viz",), ("navprobe.agent",), 10),
    "sim and envs import no evaluation": (("sim", "envs"), ("navprobe.eval",), 10),
}

PROBE = """
import importlib, json, pkgutil, sys
import navprobe
names = []
for sub in {subs!r}:
    try:
        pkg = importlib.import_module("navprobe." + sub)
    except ModuleNotFoundError:
        continue
    names.append(pkg.__name__)
    for m in pkgutil.walk_packages(getattr(pkg, "__path__", []), pkg.__name__ + "."):
        importlib.import_module(m.name)
        names.append(m.name)
leaked = sorted(n for n in sys.modules if n.startswith({bad!r}))
print(json.dumps({{"modules": names, "leaked": leaked}}))
"""


def _probe(subs: tuple[str, ...], bad: tuple[str, ...]) -> dict:
    code = PROBE.format(subs=subs, bad=bad)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


@pytest.mark.parametrize("rule", sorted(LAYER_RULES))
def test_no_package_loads_a_layer_above_it(rule):
    subs, bad, min_modules = LAYER_RULES[rule]
    result = _probe(subs, bad)
    assert len(result["modules"]) >= min_modules, result  # the check saw real modules
    assert result["leaked"] == [], f"{rule}: {result['leaked']}"


@pytest.mark.parametrize("rule", sorted(LAYER_RULES))
def test_no_package_names_a_layer_above_it_even_inside_a_function(rule):
    subs, bad, min_modules = LAYER_RULES[rule]
    graph = import_graph()
    below = [m for m in graph if any(_within(m, "navprobe." + s) for s in subs)]
    assert len(below) >= min_modules, below
    wrong = sorted(f"{m} -> {d}" for m in below for d in graph[m] if _in_any(d, bad))
    assert wrong == [], f"{rule}: {wrong}"


def test_the_probe_detects_a_leak():
    assert "navprobe.sim" in _probe(("sim",), ("navprobe.sim",))["leaked"]


@pytest.mark.parametrize("rule", sorted(LAYER_RULES))
def test_each_forbidden_layer_exists_so_a_rule_can_fail(rule):
    """A misspelt layer name would make its rule pass vacuously."""
    _, bad, _ = LAYER_RULES[rule]
    graph = import_graph()
    for b in bad:
        assert any(_within(m, b) for m in graph), f"{rule}: no module {b}"


def test_the_source_reader_sees_an_import_inside_a_function(tmp_path):
    pkg = tmp_path / "navprobe" / "low"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    source = "def f():\n    from navprobe.viz.thing import x\n    from . import y\n"
    (pkg / "mod.py").write_text(source)
    graph = import_graph(tmp_path)
    assert graph["navprobe.low.mod"] == {"navprobe.viz.thing", "navprobe.low"}


def test_no_two_modules_import_each_other_even_through_others():
    """A cycle (sim.follower <-> sim.simulator was one, hidden in a function-level import)
    means neither module is below the other."""
    graph = import_graph()
    assert len(graph) >= 100, len(graph)
    assert import_cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    graph = {"a": {"b"}, "b": {"c.x"}, "c": {"a"}, "c.x": set(), "d": {"a"}}
    assert import_cycles(graph) == []  # c.x is a module of its own, not c
    graph["c.x"] = {"a"}
    assert import_cycles(graph) == [["a", "b", "c.x"]]


# -- reading imports from source -------------------------------------------------------


def import_graph(src: Path = SRC) -> dict[str, set[str]]:
    """Every module under `src`/navprobe and the navprobe modules its source imports,
    anywhere in the file (relative imports resolved)."""
    graph: dict[str, set[str]] = {}
    for path in sorted((src / "navprobe").rglob("*.py")):
        parts = list(path.relative_to(src).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts = parts[:-1]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = parts if is_package else parts[:-1]
                    base = base[: len(base) - node.level + 1]
                    name = ".".join([*base, *([node.module] if node.module else [])])
                else:
                    name = node.module or ""
                names = [name]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            deps.update(n for n in names if _within(n, "navprobe"))
        graph[".".join(parts)] = deps
    return graph


def _in_any(name: str, packages: tuple[str, ...]) -> bool:
    return any(_within(name, p) for p in packages)


def _within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules that import one another, directly or through others (strongly
    connected components of more than one module), each sorted. An import of a name
    inside a module (`from navprobe.x import y`, y not a module) counts as importing x."""

    def module(name: str) -> str:
        while name not in graph and "." in name:
            name = name.rsplit(".", 1)[0]
        return name

    edges = {m: sorted({module(d) for d in deps} - {m}) for m, deps in graph.items()}
    order: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's algorithm
        order[v] = low[v] = len(order)
        stack.append(v)
        for w in edges.get(v, []):
            if w not in order:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], order[w])
        if low[v] == order[v]:
            group = []
            while not group or group[-1] != v:
                group.append(stack.pop())
            if len(group) > 1:
                cycles.append(sorted(group))

    for v in sorted(edges):
        if v not in order:
            visit(v)
    return sorted(cycles)
