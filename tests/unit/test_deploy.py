"""docker-compose.yml and the Dockerfile, checked statically (no Docker engine here)."""

from __future__ import annotations

import importlib.util
import os

import yaml

from protocol.keys import SERVICES

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def compose() -> dict:
    with open(os.path.join(ROOT, "docker-compose.yml")) as fh:
        return yaml.safe_load(fh)


def test_compose_runs_router_world_and_every_service() -> None:
    svcs = compose()["services"]
    assert set(SERVICES) | {"router", "world"} <= set(svcs)
    assert svcs["router"]["image"].startswith("eclipse/zenoh")
    for name, spec in svcs.items():
        if name == "router":
            continue
        cmd = spec["command"]
        assert cmd[:2] == ["python", "-m"], (name, cmd)
        module = cmd[2]
        assert importlib.util.find_spec(module) is not None, f"{name}: no module {module}"
        if name in SERVICES:
            assert module == f"services.{name}"
        env = spec.get("environment", {})
        assert env.get("VSERVO_CONNECT") == "tcp/router:7447", name
        assert "router" in spec.get("depends_on", []), name


def test_dockerfile_copies_what_exists() -> None:
    with open(os.path.join(ROOT, "deploy", "Dockerfile")) as fh:
        lines = [ln.split() for ln in fh if ln.startswith("COPY")]
    for parts in lines:
        for src in parts[1:-1]:
            assert os.path.exists(os.path.join(ROOT, src)), src
    assert compose()["x-vservo"]["build"]["dockerfile"] == "deploy/Dockerfile"
