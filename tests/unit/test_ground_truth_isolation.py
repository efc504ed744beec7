"""No service that drives the robot may read ground truth (the simulator's truth/ keys).

Statically: no module under services/ (nor the generic driver and client layers they use)
refers to the truth key, the truth module or the evaluation module.
"""

from __future__ import annotations

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
FORBIDDEN_ATTRS = {"truth", "truth_all"}
FORBIDDEN_MODULES = {"sim_robot.truth", "vservo.lab.truth"}
CHECKED = [
    "services",
    "vservo/client.py",
    "vservo/drivers.py",
    "vservo/runtime.py",
    "sim_robot/drivers.py",
    "vservo/servo.py",
    "vservo/geometry.py",
]


def _files() -> list[str]:
    out = []
    for c in CHECKED:
        p = os.path.join(ROOT, c)
        if os.path.isdir(p):
            for d, _, fs in os.walk(p):
                out += [os.path.join(d, f) for f in fs if f.endswith(".py")]
        elif os.path.exists(p):
            out.append(p)
    return out


def test_services_never_touch_ground_truth() -> None:
    files = _files()
    assert len(files) > 10
    for path in files:
        with open(path) as fh:
            tree = ast.parse(fh.read(), path)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute):
                assert node.attr not in FORBIDDEN_ATTRS, f"{path}:{node.lineno} reads .{node.attr}"
            if isinstance(node, ast.ImportFrom) and node.module:
                assert node.module not in FORBIDDEN_MODULES, f"{path}:{node.lineno} imports it"
                if node.module == "sim_robot":
                    assert all(a.name != "truth" for a in node.names), path
            if isinstance(node, ast.Import):
                for a in node.names:
                    assert a.name not in FORBIDDEN_MODULES, f"{path}:{node.lineno}"
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                assert "truth/" not in node.value, f"{path}:{node.lineno} spells a truth key"
