"""The environment is read in one place (vservo/runtime/env.py), typed, never at import."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
import textwrap
from collections.abc import Iterator

import pytest

from protocol.bus import DEFAULT_CONNECT, BusConfig
from vservo.errors import ConfigError
from vservo.runtime import env as E
from vservo.runtime.env import VARIABLES, Env, EnvError, as_environ, read_env

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
PACKAGES = ("protocol", "vservo", "services", "sim_robot")
ENV_MODULE = os.path.join("vservo", "runtime", "env.py")
DOC = os.path.join(ROOT, "docs", "configuration.md")


def test_empty_environment_gives_the_defaults() -> None:
    assert read_env({}) == Env()
    assert Env().bus_config() == BusConfig(connect=DEFAULT_CONNECT)
    # an empty or blank value counts as unset
    assert read_env({v.name: " " for v in VARIABLES}) == Env()


def test_every_variable_is_read() -> None:
    got = read_env({
        "VSERVO_CONNECT": "tcp/a:1, tcp/b:2,",
        "VSERVO_CELL": "lab",
        "VSERVO_ZENOH_CONFIG": "/etc/z.json5",
        "VSERVO_LOG_LEVEL": "warning",
        "VSERVO_CALIBRATION": "/data/cal.json",
        "VSERVO_CAMERA": "wide",
        "VSERVO_RENDER_SAMPLES": "4",
        "VSERVO_NOISE_SIGMA": "0.25",
        "HOME": "/root",
    })
    assert got == Env(
        connect=("tcp/a:1", "tcp/b:2"), cell="lab", zenoh_config="/etc/z.json5",
        log_level="WARNING", calibration="/data/cal.json", camera="wide", render_samples=4,
        noise_sigma=0.25,
    )


def test_read_env_defaults_to_os_environ(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("VSERVO_CELL", "from-os")
    assert read_env().cell == "from-os"


@pytest.mark.parametrize(
    ("name", "value", "message"),
    [
        ("VSERVO_RENDER_SAMPLES", "x", r"\$VSERVO_RENDER_SAMPLES must be an integer, got 'x'"),
        ("VSERVO_RENDER_SAMPLES", "17", r"\$VSERVO_RENDER_SAMPLES must be in \[0, 16\], got 17"),
        ("VSERVO_LOG_LEVEL", "LOUD", r"\$VSERVO_LOG_LEVEL must be one of DEBUG, INFO"),
        ("VSERVO_NOISE_SIGMA", "-1", r"\$VSERVO_NOISE_SIGMA must be >= 0"),
        ("VSERVO_NOISE_SIGMA", "nan", r"\$VSERVO_NOISE_SIGMA must be >= 0"),
        ("VSERVO_NOISE_SIGMA", "loud", r"\$VSERVO_NOISE_SIGMA must be a number"),
    ],
)
def test_a_bad_value_names_its_variable(name: str, value: str, message: str) -> None:
    with pytest.raises(EnvError, match=message) as info:
        read_env({name: value})
    # a ConfigError for vservo's callers, a ValueError for those of sim_robot.scene
    assert isinstance(info.value, ConfigError) and isinstance(info.value, ValueError)


def test_bus_config_flag_over_environment_over_default() -> None:
    env = read_env({"VSERVO_CONNECT": "tcp/e:1", "VSERVO_ZENOH_CONFIG": "/z.json5"})
    assert env.bus_config() == BusConfig(connect=("tcp/e:1",), zenoh_config="/z.json5")
    assert env.bus_config("tcp/f:2,tcp/g:3", "/y.json5") == BusConfig(
        connect=("tcp/f:2", "tcp/g:3"), zenoh_config="/y.json5"
    )
    assert Env().bus_config("tcp/f:2").connect == ("tcp/f:2",)


def test_as_environ_round_trips_and_refuses() -> None:
    out = as_environ(camera="wide", render_samples=4, connect=("tcp/a:1", "tcp/b:2"))
    assert out == {"VSERVO_CAMERA": "wide", "VSERVO_RENDER_SAMPLES": "4",
                   "VSERVO_CONNECT": "tcp/a:1,tcp/b:2"}
    back = read_env(out)
    assert (back.camera, back.render_samples, back.connect) == ("wide", 4, ("tcp/a:1", "tcp/b:2"))
    with pytest.raises(EnvError, match="no environment variable for colour; valid: connect"):
        as_environ(colour="red")
    with pytest.raises(EnvError, match="VSERVO_RENDER_SAMPLES"):
        as_environ(render_samples=99)


def test_every_field_has_one_documented_variable() -> None:
    from dataclasses import fields

    assert sorted(v.field for v in VARIABLES) == sorted(f.name for f in fields(Env))
    assert len({v.name for v in VARIABLES}) == len(VARIABLES)
    for v in VARIABLES:
        assert getattr(E, "ENV_" + v.name.removeprefix("VSERVO_")) == v.name


def _py_files() -> Iterator[str]:
    for pkg in PACKAGES:
        for d, _, files in os.walk(os.path.join(ROOT, pkg)):
            for f in files:
                if f.endswith(".py"):
                    yield os.path.join(d, f)


def test_every_vservo_variable_in_the_code_is_documented() -> None:
    spelled: set[str] = set()
    for path in _py_files():
        with open(path) as fh:
            spelled |= set(re.findall(r"\bVSERVO_[A-Z_]+[A-Z]\b", fh.read()))
    assert spelled - {v.name for v in VARIABLES} == set()


def test_docs_table_lists_every_variable() -> None:
    with open(DOC) as fh:
        text = fh.read()
    rows = re.findall(r"^\| `(VSERVO_[A-Z_]+)` \| ([^|]+) \|", text, re.M)
    assert [name for name, _ in rows] == [v.name for v in VARIABLES]
    for (_, default), v in zip(rows, VARIABLES, strict=True):
        assert default.strip().strip("`") == v.default, v.name


# --- nothing reads the environment at import time -------------------------------------


def _is_env(node: ast.AST) -> bool:
    if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
        return node.value.id == "os" and node.attr in ("environ", "environb", "getenv")
    return isinstance(node, ast.Name) and node.id in ("environ", "getenv")


def _import_time_uses(tree: ast.Module) -> Iterator[ast.AST]:
    """Every ``os.environ``/``os.getenv`` use that runs when the module is imported: module
    level, class bodies, decorators and default values (function bodies run later)."""

    def walk(node: ast.AST) -> Iterator[ast.AST]:
        if _is_env(node):
            yield node
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            for d in [*a.defaults, *[k for k in a.kw_defaults if k is not None]]:
                yield from walk(d)
            if not isinstance(node, ast.Lambda):
                for d in node.decorator_list:
                    yield from walk(d)
            return
        for child in ast.iter_child_nodes(node):
            yield from walk(child)

    yield from walk(tree)


def _vservo_reads(tree: ast.Module) -> Iterator[ast.AST]:
    """``os.environ.get("VSERVO_...")``, ``os.getenv("VSERVO_...")``,
    ``os.environ["VSERVO_..."]`` anywhere, functions included."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and any(_is_env(n) for n in ast.walk(node.func)):
            args: list[ast.expr] = list(node.args)
        elif isinstance(node, ast.Subscript) and _is_env(node.value):
            args = [node.slice]
        else:
            continue
        if any(
            isinstance(a, ast.Constant) and isinstance(a.value, str)
            and a.value.startswith("VSERVO_") for a in args
        ):
            yield node


def test_no_module_reads_the_environment_outside_env_py() -> None:
    at_import, vservo = [], []
    for path in _py_files():
        rel = os.path.relpath(path, ROOT)
        if rel == ENV_MODULE:
            continue
        with open(path) as fh:
            tree = ast.parse(fh.read())
        at_import += [f"{rel}:{getattr(n, 'lineno', 0)}" for n in _import_time_uses(tree)]
        vservo += [f"{rel}:{getattr(n, 'lineno', 0)}" for n in _vservo_reads(tree)]
    assert not at_import, f"environment used at import time: {at_import}"
    assert not vservo, f"VSERVO_ variables read outside {ENV_MODULE} (use read_env()): {vservo}"


def test_the_ast_check_sees_both_kinds() -> None:
    tree = ast.parse(textwrap.dedent("""
        import os
        A = os.environ.get("X")
        def f(x=os.getenv("Y")):
            return os.environ["VSERVO_CELL"]
        class C:
            b = os.environ
    """))
    assert [n.lineno for n in _import_time_uses(tree)] == [3, 4, 7]  # type: ignore[attr-defined]
    assert [n.lineno for n in _vservo_reads(tree)] == [5]  # type: ignore[attr-defined]


_PROBE = textwrap.dedent(
    r"""
    import importlib, os, sys, traceback
    roots = [os.path.realpath(r) for r in sys.argv[1].split(os.pathsep)]
    names = sys.argv[2:]
    skip = {os.path.realpath(os.__file__)}
    reads = []

    class Watched(type(os.environ)):
        def __getitem__(self, key):
            f = sys._getframe(1)
            while f is not None and (
                os.path.realpath(f.f_code.co_filename) in skip
                or f.f_code.co_filename.startswith("<frozen")
                or f.f_code.co_filename.endswith("_collections_abc.py")
            ):
                f = f.f_back
            if f is not None:
                path = os.path.realpath(f.f_code.co_filename)
                if any(path.startswith(r + os.sep) for r in roots) and "/.venv/" not in path:
                    reads.append(f"{path}:{f.f_lineno} reads {key}")
            return super().__getitem__(key)

    os.environ.__class__ = Watched
    failed = []
    for name in names:
        try:
            importlib.import_module(name)
        except BaseException as exc:
            failed.append(f"{name}: {type(exc).__name__}: {exc}")
    print("\n".join(["READS"] + reads + ["FAILED"] + failed))
    """
)


def _probe(root: str, modules: list[str]) -> tuple[list[str], list[str]]:
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONPATH": root}
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, root, *modules],
        capture_output=True, text=True, timeout=300, cwd=root, env=env, check=True,
    ).stdout
    head, failed = out.split("FAILED")
    return head.strip().splitlines()[1:], failed.strip().splitlines()


def _project_modules() -> list[str]:
    mods = []
    for path in _py_files():
        rel = os.path.relpath(path, ROOT)[:-3]
        if rel.endswith("__main__"):
            continue  # running it is what importing it does
        mods.append(rel.replace(os.sep, ".").removesuffix(".__init__"))
    return sorted(mods)


def test_the_probe_sees_a_read_at_import(tmp_path: object) -> None:
    root = str(tmp_path)
    with open(os.path.join(root, "reads_env.py"), "w") as fh:
        fh.write("import os\nX = os.environ.get('VSERVO_CELL', 'sim')\nY = os.getenv('HOME')\n")
    reads, failed = _probe(root, ["reads_env"])
    assert failed == []
    assert any("reads_env.py:2 reads VSERVO_CELL" in r for r in reads), reads
    assert any("reads_env.py:3 reads HOME" in r for r in reads), reads


def test_importing_every_module_reads_no_environment() -> None:
    mods = _project_modules()
    assert len(mods) > 50
    reads, failed = _probe(ROOT, mods)
    assert failed == [], "modules that do not import:\n" + "\n".join(failed)
    assert reads == [], "environment read at import time:\n" + "\n".join(reads)
