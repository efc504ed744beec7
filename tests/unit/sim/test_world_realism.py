"""The world's realism flags, its lamps (SimControl light_scale / light_drift, the level in
mocap_pos and in ground truth) and its in-position window, without a bus."""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from protocol.keys import CellKeys
from protocol.messages import Header, SimControl
from sim_robot.motion import Trajectory, arm_settled
from sim_robot.physics import CellPhysics
from sim_robot.scene import RealismError, SceneConfig
from sim_robot.world import World, build_parser, scene_config


class _Pub:
    def __init__(self) -> None:
        self.sent: list[Any] = []

    def put(self, msg: Any) -> None:
        self.sent.append(msg)


class _Bus:
    """What :class:`World` uses of a bus: keys, publishers, subscriptions, headers."""

    def __init__(self) -> None:
        self.keys = CellKeys("test")
        self.pubs: dict[str, _Pub] = {}

    def publisher(self, key: str, kind: str) -> _Pub:
        return self.pubs.setdefault(key, _Pub())

    def subscribe(self, *args: Any, **kwargs: Any) -> None:
        pass

    def watch_liveliness(self, *args: Any) -> None:
        pass

    def header(self, stamp_ns: int | None = None, **kwargs: Any) -> Header:
        return Header(sender="world", seq=0, stamp_ns=stamp_ns or 1)


def _args(*argv: str) -> Any:
    return build_parser().parse_args(list(argv))


def test_realism_comes_from_the_environment_for_every_simulated_process(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The world and the cameras build the same cell: both take it from $VSERVO_REALISM
    (a world-only flag would render the arm the driver believes in, not the real one)."""
    monkeypatch.delenv("VSERVO_REALISM", raising=False)
    assert scene_config(_args()) == SceneConfig()  # the defaults: DEFAULT_REALISM
    monkeypatch.setenv("VSERVO_REALISM", "on")
    assert scene_config(_args()) == SceneConfig.realistic() == SceneConfig()
    monkeypatch.setenv("VSERVO_REALISM", "kinematic,drift")
    some = scene_config(_args("--light-drift", "0"))
    assert some.kinematic_error_scale == 1.0 and some.light_drift == 0
    assert some.in_position_rad > 0 and not some.shadows
    monkeypatch.setenv("VSERVO_REALISM", "haze")
    with pytest.raises(RealismError, match="valid: on, off"):
        scene_config(_args())
    monkeypatch.delenv("VSERVO_REALISM")
    with pytest.raises(RealismError, match="--light-scale"):
        scene_config(_args("--light-scale", "-2"))
    with pytest.raises(SystemExit):
        _args("--realism", "on")  # no world-only realism: it would split world and cameras


def test_lamps_follow_sim_control_and_reach_truth() -> None:
    cfg = dataclasses.replace(SceneConfig().with_realism("off"), distortion_k1=-0.07)
    w = World(_Bus(), CellPhysics(cfg))  # type: ignore[arg-type]
    hdr = Header(sender="lab", seq=0, stamp_ns=1)
    w._apply_control(SimControl(header=hdr, light_scale=0.5))
    w._apply(0.0)
    assert w.ph.light_level() == pytest.approx(0.5)
    w._apply_control(SimControl(header=hdr, light_drift=0.1))
    quarter = 0.25 * cfg.light_drift_period_s
    assert w.light_level(quarter) == pytest.approx(0.55)  # the drift's crest
    assert w.light_level(3 * quarter) == pytest.approx(0.45)
    w._apply(quarter)
    t = w.truth(5)
    assert t.light_scale == pytest.approx(0.55)
    # The stereo lenses distort; the overhead camera's (the third) does not.
    assert [c.dist_coeffs[0] for c in t.cameras] == [-0.07, -0.07, 0.0]
    w._apply_control(SimControl(header=hdr, light_scale=0.7, light_drift=0.0))
    w._apply(quarter)
    assert w.ph.light_level() == pytest.approx(0.7)
    w._apply_control(SimControl(header=hdr, reset_home=True))  # the level survives a reset
    assert w.ph.light_level() == 1.0  # the physics' own reset ...
    w._apply(0.0)
    assert w.ph.light_level() == pytest.approx(0.7)  # ... the world's lamps set it again


def test_in_position_window_and_its_give_up() -> None:
    ph = CellPhysics(SceneConfig().with_realism("kinematic"))
    q = ph.arm_q()
    off = q + np.array([1e-4, 0, 0, 0, 0, 0])  # 0.1 mrad from the goal, at rest
    traj = Trajectory(q, off, 0.0, 0.0, 1)
    assert not arm_settled(ph, traj, 0.1)  # at rest, but outside the window
    assert arm_settled(ph, traj, 0.6)  # blocked: given up after 0.5 s
    exact = Trajectory(q, q, 0.0, 0.0, 1)
    assert arm_settled(ph, exact, 0.1)
    ideal = CellPhysics(SceneConfig().with_realism("off"))
    assert arm_settled(ideal, Trajectory(q, off, 0.0, 0.0, 1), 0.1)  # no window: speed only
    assert math.isclose(ph.cfg.in_position_rad, 3e-5)
