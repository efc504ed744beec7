"""The project's import graph from the AST, and the rules it must keep.

Every ``import``/``from ... import`` counts, module-level and function-local alike (an import
hidden inside a function runs as surely as one at the top). Used by ``test_layers.py``.
"""

from __future__ import annotations

import ast
import os
import tomllib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGES = ("protocol", "vservo", "services", "sim_robot")

# Bottom to top; a module may import its own layer or any below it.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("protocol", ("protocol",)),
    ("errors", ("vservo", "vservo.errors")),
    ("vs", ("vservo.vs", "vservo.vision")),
    ("cell", ("vservo.cell",)),
    ("calib", ("vservo.calib",)),
    ("handling", ("vservo.handling",)),
    ("runtime", ("vservo.runtime",)),
    ("services+sim", ("services", "sim_robot")),
    ("launch", ("vservo.launch",)),
    ("lab", ("vservo.lab",)),
    ("cli", ("vservo.cli", "vservo.__main__")),
)
# Same layer, but neither may import the other: services see only the abstract drivers.
APART = (("services", "sim_robot"), ("sim_robot", "services"))
# What the controlling side may never reach, directly or through any chain of imports.
EVALUATION = ("sim_robot.truth", "vservo.lab")


def _under(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def layer_of(module: str) -> int:
    """Index into :data:`LAYERS` of the longest matching prefix; KeyError if none."""
    best, best_len = -1, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if _under(module, p) and len(p) > best_len and (p != "vservo" or module == "vservo"):
                best, best_len = i, len(p)
    if best < 0:
        raise KeyError(f"module {module!r} is in no layer; add it to LAYERS in {__file__}")
    return best


@dataclass
class Graph:
    files: dict[str, str] = field(default_factory=dict)
    """module -> path"""
    edges: dict[str, set[str]] = field(default_factory=dict)
    """module -> modules it imports explicitly (resolved to project modules)"""
    trees: dict[str, ast.Module] = field(default_factory=dict)

    def closure(self, roots: Iterable[str]) -> set[str]:
        """Every module that importing ``roots`` runs: explicit imports and the packages
        (``__init__``) above each imported module."""
        seen: set[str] = set()
        todo = list(roots)
        while todo:
            m = todo.pop()
            if m in seen or m not in self.files:
                continue
            seen.add(m)
            todo.extend(self.edges.get(m, ()))
            parts = m.split(".")
            todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))
        return seen


def module_name(path: str, root: str = ROOT) -> str:
    rel = os.path.relpath(path, root)[:-3].replace(os.sep, ".")
    return rel.removesuffix(".__init__")


def build(root: str = ROOT, packages: Iterable[str] = PACKAGES) -> Graph:
    g = Graph()
    for pkg in packages:
        for d, _, fs in os.walk(os.path.join(root, pkg)):
            for f in fs:
                if f.endswith(".py"):
                    path = os.path.join(d, f)
                    m = module_name(path, root)
                    g.files[m] = path
                    with open(path, encoding="utf-8") as fh:
                        g.trees[m] = ast.parse(fh.read(), path)
    for m, tree in g.trees.items():
        g.edges[m] = set(_imports(m, tree, g.files, g.files[m].endswith("__init__.py")))
    return g


def _resolve(target: str, files: Mapping[str, str]) -> str | None:
    while target and target not in files:
        target = target.rpartition(".")[0]
    return target or None


def _imports(m: str, tree: ast.Module, files: Mapping[str, str], is_pkg: bool) -> Iterable[str]:
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                r = _resolve(a.name, files)
                if r:
                    yield r
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = m.split(".") if is_pkg else m.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] not in PACKAGES:
                continue
            for a in node.names:
                sub = f"{mod}.{a.name}"
                r = sub if sub in files else _resolve(mod, files)
                if r:
                    yield r


def upward_imports(g: Graph) -> list[str]:
    bad = []
    for a, targets in g.edges.items():
        for b in targets:
            if layer_of(b) > layer_of(a):
                bad.append(f"{a} ({LAYERS[layer_of(a)][0]}) imports {b} ({LAYERS[layer_of(b)][0]})")
            for x, y in APART:
                if _under(a, x) and _under(b, y):
                    bad.append(f"{a} imports {b}: {x} and {y} must stay apart")
    return sorted(bad)


def cycles(g: Graph) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on: set[str] = set()
    stack: list[str] = []
    out: list[list[str]] = []
    counter = 0
    for start in g.edges:
        if start in index:
            continue
        work = [(start, iter(sorted(g.edges.get(start, ()))))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            advanced = False
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(g.edges.get(w, ())))))
                    advanced = True
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def entry_point_modules(group_prefix: str = "vservo.", root: str = ROOT) -> dict[str, list[str]]:
    """Modules registered as drivers in pyproject's entry points (group -> modules)."""
    with open(os.path.join(root, "pyproject.toml"), "rb") as fh:
        eps = tomllib.load(fh).get("project", {}).get("entry-points", {})
    return {
        grp: sorted({v.split(":")[0] for v in table.values()})
        for grp, table in eps.items()
        if grp.startswith(group_prefix)
    }


def room_lines(root: str = ROOT, packages: Iterable[str] = PACKAGES) -> dict[str, int]:
    """Lines of the ``.py`` files directly in each package directory (a room's own files)."""
    out: dict[str, int] = {}
    for pkg in packages:
        for d, _, fs in os.walk(os.path.join(root, pkg)):
            n = 0
            for f in fs:
                if f.endswith(".py"):
                    with open(os.path.join(d, f), encoding="utf-8") as fh:
                        n += sum(1 for _ in fh)
            if n:
                out[os.path.relpath(d, root)] = n
    return out
