"""The process graph (vservo/launch/graph.py) against the launcher and docker-compose.yml.

The launcher must start exactly the graph's processes with the graph's flags, and the
compose file must write out the same graph. What a container may differ in, and nothing
else:

* the router is the official ``eclipse/zenoh`` image instead of ``vservo.launch.router``,
  listening on every interface of its container at the graph's port (7447);
* the bus flags ``--connect``/``--cell`` are not on the command line: the environment
  gives ``VSERVO_CONNECT=tcp/router:7447`` (the router's host on the compose network) and
  ``VSERVO_CELL``;
* ``{run_dir}`` is ``/runs``, a volume of that container; ``{time_scale}`` and ``{fps}`` are
  the launcher's defaults (compared as numbers);
* a driver service may name its driver (``--driver``), which must be the default of its
  config dataclass, so a container runs the driver the launcher runs;
* restart ``always`` is compose's ``unless-stopped``; the graph's environment comes from the
  compose file or the Dockerfile's ``ENV``.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import inspect
import os
import sys
from typing import Any

import pytest
import yaml

from protocol.keys import SERVICES
from vservo.errors import UnknownNameError
from vservo.launch import graph
from vservo.launch.launcher import CellLauncher

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONTAINER_RUN_DIR = "/runs"
COMPOSE_ROUTER_HOST = "tcp/router:7447"


def compose() -> dict[str, Any]:
    with open(os.path.join(ROOT, "docker-compose.yml")) as fh:
        data: dict[str, Any] = yaml.safe_load(fh)
    return data


def dockerfile_env() -> dict[str, str]:
    env: dict[str, str] = {}
    with open(os.path.join(ROOT, "deploy", "Dockerfile")) as fh:
        for line in fh:
            if line.startswith("ENV "):
                for item in line.split()[1:]:
                    k, _, v = item.partition("=")
                    env[k] = v
    return env


def launcher_default(name: str) -> Any:
    return inspect.signature(CellLauncher.__init__).parameters[name].default


def pairs(flags: list[str]) -> list[tuple[str, str | None]]:
    """``["--a", "1", "--b"]`` -> ``[("--a", "1"), ("--b", None)]``."""
    out: list[tuple[str, str | None]] = []
    for tok in flags:
        if tok.startswith("--"):
            out.append((tok, None))
        else:
            assert out and out[-1][1] is None, f"value {tok!r} without a flag in {flags}"
            out[-1] = (out[-1][0], tok)
    return out


def number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def parser_of(module: str) -> argparse.ArgumentParser:
    """The parser the node's ``python -m <module>`` parses its flags with."""
    if module.startswith("services."):
        module += ".config"
    build = importlib.import_module(module).build_parser
    parser: argparse.ArgumentParser = build()
    return parser


def config_default_driver(module: str) -> str:
    mod = importlib.import_module(module + ".config")
    ns = mod.build_parser().parse_args([])
    return str(ns.driver)


# --- the graph itself --------------------------------------------------------------------


def test_graph_is_router_world_five_services_recorder() -> None:
    names = [n.name for n in graph.GRAPH]
    assert names == ["router", "world", *SERVICES, "recorder"]
    assert [n.name for n in graph.GRAPH if n.sim_only] == ["world"]
    assert [n.name for n in graph.GRAPH if n.optional] == ["recorder"]
    assert {n.name for n in graph.GRAPH if n.loads_driver} == {
        "image_server", "arm_driver", "head_driver"
    }
    for n in graph.GRAPH:
        assert importlib.util.find_spec(n.module) is not None, f"{n.name}: no module {n.module}"
        if n.name in SERVICES:
            assert n.module == f"services.{n.name}"


def test_nodes_filters() -> None:
    assert [n.name for n in graph.nodes()] == [n.name for n in graph.GRAPH]
    assert "router" not in [n.name for n in graph.nodes(router=False)]
    assert "recorder" not in [n.name for n in graph.nodes(record=False)]
    real = [n.name for n in graph.nodes(simulated=False)]
    assert "world" not in real and set(SERVICES) <= set(real)
    assert graph.node("world").module == "sim_robot.world"
    with pytest.raises(UnknownNameError, match="valid names: .*arm_driver"):
        graph.node("nope")


@pytest.mark.parametrize("name", [n.name for n in graph.GRAPH])
def test_every_flag_of_the_graph_is_a_flag_of_its_process(name: str) -> None:
    n = graph.node(name)
    params = graph.LaunchParams("tcp/127.0.0.1:7447", "sim", "/tmp/run", 0.5, 5.0)
    argv = n.argv(params, python="python")
    assert argv[:3] == ["python", "-m", n.module]
    ns = parser_of(n.module).parse_args(argv[3:])  # SystemExit on an unknown flag
    if n.bus_client:
        assert (ns.connect, ns.cell) == ("tcp/127.0.0.1:7447", "sim")


# --- the launcher builds its specs from the graph ------------------------------------------


def test_launcher_starts_the_graph_with_todays_arguments(tmp_path: Any) -> None:
    run_dir = str(tmp_path)
    la = CellLauncher(run_dir, port=7123, cell="c1", time_scale=0.0, fps=5.0,
                      service_args={"controller": ["--calibration", "/x/cal.json"]})
    py = sys.executable
    bus = ["--connect", "tcp/127.0.0.1:7123", "--cell", "c1"]
    expected = {
        "router": [py, "-m", "vservo.launch.router", "--listen", "tcp/127.0.0.1:7123"],
        "world": [py, "-m", "sim_robot.world", *bus, "--time-scale", "0.0"],
        "image_server": [py, "-m", "services.image_server", *bus, "--fps", "5.0"],
        "features": [py, "-m", "services.features", *bus],
        "controller": [py, "-m", "services.controller", *bus, "--runs-dir", run_dir,
                       "--calibration", "/x/cal.json"],
        "arm_driver": [py, "-m", "services.arm_driver", *bus],
        "head_driver": [py, "-m", "services.head_driver", *bus],
        "recorder": [py, "-m", "vservo.launch.recorder", *bus,
                     "--out", os.path.join(run_dir, "recording.rrd")],
    }
    specs = la.specs_list()
    assert [s.name for s in specs] == list(expected)
    for s in specs:
        assert s.argv == expected[s.name], s.name
        assert s.restart == graph.node(s.name).restart
    assert [s.name for s in specs if s.announces] == ["world", *SERVICES]


def test_launcher_without_router_or_recorder(tmp_path: Any) -> None:
    la = CellLauncher(str(tmp_path), port=7124, router=False, record=False)
    assert [s.name for s in la.specs_list()] == ["world", *SERVICES]


def test_child_environment(tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    from vservo.runtime.env import child_environ

    monkeypatch.delenv("MUJOCO_GL", raising=False)
    monkeypatch.setenv("PYTHONUNBUFFERED", "0")
    env = child_environ(graph.ENV_DEFAULTS, {**graph.ENV, "VSERVO_CAMERA": "wide"})
    assert env["MUJOCO_GL"] == "egl" and env["PYTHONUNBUFFERED"] == "1"
    assert env["VSERVO_CAMERA"] == "wide"
    monkeypatch.setenv("MUJOCO_GL", "osmesa")  # the shell's choice wins over a default
    assert child_environ(graph.ENV_DEFAULTS, dict(graph.ENV))["MUJOCO_GL"] == "osmesa"


# --- docker-compose.yml writes out the same graph -----------------------------------------


def test_compose_has_the_graphs_processes() -> None:
    assert set(compose()["services"]) == {n.name for n in graph.GRAPH}


def test_compose_router_is_zenohd_on_the_graphs_port() -> None:
    router = compose()["services"]["router"]
    assert router["image"].startswith("eclipse/zenoh")
    cmd = " ".join(router["command"])
    assert 'listen/endpoints:["tcp/0.0.0.0:7447"]' in cmd
    assert "scouting/multicast/enabled:false" in cmd
    assert "7447:7447" in router["ports"]
    assert router["restart"] == "unless-stopped"


@pytest.mark.parametrize("name", [n.name for n in graph.GRAPH if n.name != "router"])
def test_compose_command_is_the_graphs(name: str) -> None:
    n = graph.node(name)
    spec = compose()["services"][name]
    cmd = spec["command"]
    assert cmd[:3] == ["python", "-m", n.module], (name, cmd)
    got = pairs(cmd[3:])
    flags = [f for f, _ in got]
    assert "--connect" not in flags and "--cell" not in flags, "the bus comes from the env"
    env = spec.get("environment", {})
    assert env.get("VSERVO_CONNECT") == COMPOSE_ROUTER_HOST, name
    assert "VSERVO_CELL" in env, name
    assert "router" in spec.get("depends_on", []), name

    volumes = [v.split(":")[1] for v in spec.get("volumes", [])]
    params = graph.LaunchParams(
        COMPOSE_ROUTER_HOST, "sim", CONTAINER_RUN_DIR,
        launcher_default("time_scale"), launcher_default("fps"),
    )
    own = n.argv(params, python="python")[3:]
    if n.bus_client:
        own = own[4:]
    want = dict(pairs(own))
    if n.loads_driver and "--driver" in flags:
        want["--driver"] = config_default_driver(n.module)
    assert set(dict(got)) == set(want), (name, got, want)
    for flag, value in got:
        expected = want[flag]
        assert value is not None and expected is not None, (name, flag)
        if number(expected):
            assert number(value) and float(value) == float(expected), (name, flag, value)
        else:
            assert value == expected, (name, flag, value, expected)
        if value.startswith(CONTAINER_RUN_DIR):
            assert CONTAINER_RUN_DIR in volumes, f"{name}: {value} is not on a volume"


@pytest.mark.parametrize("name", [n.name for n in graph.GRAPH if n.name != "router"])
def test_compose_restart_and_environment_are_the_graphs(name: str) -> None:
    n = graph.node(name)
    spec = compose()["services"][name]
    assert spec["restart"] == {"always": "unless-stopped", "never": "no"}[n.restart]
    have = {**dockerfile_env(), **{k: str(v) for k, v in spec.get("environment", {}).items()}}
    for k, v in {**graph.ENV_DEFAULTS, **graph.ENV, **n.env}.items():
        assert have.get(k) == v, f"{name}: {k}={v} neither in compose nor in the Dockerfile"
