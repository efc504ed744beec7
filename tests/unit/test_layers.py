"""Imports run one way, with no circles; the controlling side never reaches ground truth.

The rules are in ``tests/unit/layering.py``: the layers bottom to top, the pairs that must stay
apart, and the evaluation side. Checked on the whole import closure of every process that
controls the robot (each service, and the drivers it loads by entry point), so an indirect
import through any chain of modules fails as surely as a direct one.
"""

from __future__ import annotations

import ast
import os

import pytest

from tests.unit import layering as L

MAX_FILE_LINES = 500
MAX_ROOM_SHARE = 0.20
# Simulated drivers run inside the driver services' processes; found from pyproject's entry
# points, with this module as the floor in case the entry points name none yet.
SIM_DRIVER_MODULES = ("sim_robot.drivers",)
FORBIDDEN_ATTRS = {"truth", "truth_all"}
FORBIDDEN_NAMES = {"TruthState"}


@pytest.fixture(scope="module")
def graph() -> L.Graph:
    return L.build()


def _control_roots(g: L.Graph) -> list[str]:
    roots = [m for m in g.files if m.startswith("services.")]
    drivers = {m for mods in L.entry_point_modules().values() for m in mods}
    roots += sorted(drivers | set(SIM_DRIVER_MODULES))
    return roots


def _truth_uses(g: L.Graph, modules: set[str]) -> list[str]:
    bad = []
    for m in sorted(modules):
        if m.startswith("protocol"):
            continue  # protocol is the one place that spells every key and message
        for node in ast.walk(g.trees[m]):
            where = f"{g.files[m]}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.Attribute) and node.attr in FORBIDDEN_ATTRS:
                bad.append(f"{where} reads .{node.attr}")
            elif isinstance(node, ast.Name) and node.id in FORBIDDEN_NAMES:
                bad.append(f"{where} uses {node.id}")
            elif isinstance(node, ast.alias) and node.name in FORBIDDEN_NAMES:
                bad.append(f"{where} imports {node.name}")
            elif (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and "truth/" in node.value
            ):
                bad.append(f"{where} spells a truth key")
    return bad


def _reached(g: L.Graph) -> dict[str, list[str]]:
    out = {}
    for root in _control_roots(g):
        hit = sorted(
            m for m in g.closure([root]) if any(L._under(m, e) for e in L.EVALUATION)
        )
        if hit:
            out[root] = hit
    return out


def test_every_module_is_in_a_layer(graph: L.Graph) -> None:
    assert len(graph.files) > 50
    for m in graph.files:
        L.layer_of(m)


def test_no_import_runs_up_the_layers(graph: L.Graph) -> None:
    bad = L.upward_imports(graph)
    assert not bad, "imports that run up the layers:\n" + "\n".join(bad)


def test_no_circle_between_modules(graph: L.Graph) -> None:
    circles = L.cycles(graph)
    assert not circles, f"import circles: {circles}"


def test_the_controlling_side_never_reaches_ground_truth(graph: L.Graph) -> None:
    roots = _control_roots(graph)
    assert any(r.endswith("arm_driver.__main__") for r in roots)
    assert "sim_robot.drivers" in roots
    reached = _reached(graph)
    assert not reached, f"processes that control the robot import the evaluation side: {reached}"
    closure = graph.closure(roots)
    assert "vservo.runtime.client" in closure and "sim_robot.truth" not in closure
    bad = _truth_uses(graph, closure)
    assert not bad, "\n".join(bad)


def test_the_checks_catch_an_indirect_import_and_a_circle(graph: L.Graph) -> None:
    """The checks above can fail: an import of the evaluation side two modules away from a
    service, and a circle, are both found."""
    g = L.Graph(files=dict(graph.files), edges={k: set(v) for k, v in graph.edges.items()},
                trees=graph.trees)
    g.edges["vservo.runtime.feed"].add("vservo.lab.truth")  # feed <- client <- services
    reached = _reached(g)
    assert any(r.startswith("services.") for r in reached)
    assert any("vservo.runtime.feed (runtime) imports vservo.lab.truth" in b
               for b in L.upward_imports(g))
    g.edges["vservo.lab.truth"].add("vservo.runtime.feed")
    assert any({"vservo.lab.truth", "vservo.runtime.feed"} <= set(c) for c in L.cycles(g))


def test_no_room_holds_more_than_a_fifth_and_no_file_is_long() -> None:
    rooms = L.room_lines()
    total = sum(rooms.values())
    big = {d: n for d, n in rooms.items() if n > MAX_ROOM_SHARE * total}
    assert not big, f"rooms over {MAX_ROOM_SHARE:.0%} of {total} lines: {big}"
    long_files = []
    for pkg in L.PACKAGES:
        for d, _, fs in os.walk(os.path.join(L.ROOT, pkg)):
            for f in fs:
                if f.endswith(".py"):
                    with open(os.path.join(d, f), encoding="utf-8") as fh:
                        n = sum(1 for _ in fh)
                    if n > MAX_FILE_LINES:
                        long_files.append(f"{os.path.join(d, f)}: {n}")
    assert not long_files, f"files over {MAX_FILE_LINES} lines: {long_files}"
