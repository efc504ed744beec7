"""Bad input on every key a service listens to: refused, logged, counted, answered with an
error where a reply is due, and the service keeps serving."""

from __future__ import annotations

import math
import time

import msgpack
import numpy as np
import pytest

import protocol.messages as m
from protocol import encode
from protocol.bus import RemoteError
from protocol.keys import SERVICES
from tests.conftest import CellHandle, assert_tip_found

pytestmark = pytest.mark.integration

RANDOM = np.random.default_rng(3).integers(0, 256, 300, dtype=np.uint8).tobytes()


def health(cell: CellHandle) -> dict[str, m.Health]:
    b = cell.bus
    return {
        h.service: h
        for h in b.request_all(
            b.keys.health_all, m.Ping(header=b.header()), m.Health, timeout_s=2.0
        )
    }


def raw_get(cell: CellHandle, key: str, payload: bytes) -> m.ErrorReply:
    replies = list(cell.bus.session.get(key, payload=payload, timeout=5.0))
    assert replies, f"no reply on {key}"
    r = replies[0]
    assert r.ok is None, f"{key} accepted a bad payload"
    assert r.err is not None, f"{key}: a reply neither ok nor an error"
    err = msgpack.unpackb(r.err.payload.to_bytes())
    return m.ErrorReply(header=m.Header(**err["header"]), code=err["code"], message=err["message"])


def wrong_version(msg: m.Message) -> bytes:
    d = msgpack.unpackb(encode(msg))
    d["header"]["schema_version"] = 999
    return msgpack.packb(d)


def queryables(cell: CellHandle) -> dict[str, m.Message]:
    k, h = cell.keys, cell.bus.header
    return {
        k.arm_command: m.ArmCommand(
            header=h(), command_id=1, action=m.MoveRelative(dp_base_m=(0.0, 0.0, 0.0))
        ),
        k.head_command: m.HeadCommand(header=h(), command_id=1),
        k.stereo_capture: m.CaptureRequest(header=h()),
        k.overhead_capture: m.CaptureRequest(header=h()),
        k.features_measure: m.MeasureRequest(header=h()),
        k.features_acquire_templates: m.AcquireTemplatesRequest(header=h()),
        k.features_spot_reference: m.SpotReferenceRequest(header=h()),
        k.features_assembly: m.AssemblyRequest(header=h(), action="plate"),
        k.controller_job: m.JobRequest(header=h(), job="tour"),
        **{k.health(s): m.Ping(header=h()) for s in SERVICES},
    }


def test_queryables_answer_bad_requests_with_errors(cell: CellHandle) -> None:
    for key, good in queryables(cell).items():
        for payload, expect in (
            (RANDOM, "payload"),
            (b"", "payload"),
            (wrong_version(good), "schema_version"),
        ):
            err = raw_get(cell, key, payload)
            assert err.code == "bad_request", (key, err)
            assert expect in err.message, (key, err.message)


def test_nan_target_and_unknown_command_are_refused_by_name(cell: CellHandle) -> None:
    k = cell.keys
    good = m.ArmCommand(
        header=cell.bus.header(),
        command_id=5,
        action=m.MoveAbsolute(p_tip_base_m=(0.55, 0.0, 0.45)),
    )
    d = msgpack.unpackb(encode(good))
    d["action"]["p_tip_base_m"][0] = math.nan
    err = raw_get(cell, k.arm_command, msgpack.packb(d))
    assert err.code == "bad_request" and "p_tip_base_m[0]" in err.message
    d["action"] = {"type": "teleport", "p_tip_base_m": [0.5, 0, 0.4]}
    err = raw_get(cell, k.arm_command, msgpack.packb(d))
    assert err.code == "bad_request" and "action.type" in err.message
    hc = msgpack.unpackb(encode(m.HeadCommand(header=cell.bus.header(), command_id=1)))
    hc["pan_rad"] = math.inf
    err = raw_get(cell, k.head_command, msgpack.packb(hc))
    assert "pan_rad" in err.message
    # A well-formed but unknown job and an out-of-range head set-point are refused too.
    with pytest.raises(RemoteError, match=r"unknown job .dance.; valid names: .*calibrate, .*grid, .*tour"):
        cell.client.job("dance")
    from vservo.runtime.client import CommandRejected

    with pytest.raises(CommandRejected, match="pan_rad"):
        cell.client.head(pan_rad=3.0)


def test_subscribers_refuse_and_count_garbage(cell: CellHandle) -> None:
    k = cell.keys
    subscribed = {
        k.arm_stop: "arm_driver",
        k.head_state: "image_server",
        k.stereo_frames: "features",
        k.sim_joints: "arm_driver",
    }
    before = health(cell)
    for key in (*subscribed, k.sim_actuate, k.sim_control, k.sim_scene):
        for payload in (RANDOM, b"\x93\x01\x02", b""):
            cell.bus.session.put(key, payload)
            # Streams keep only their newest sample: give each bad one time to be seen.
            time.sleep(0.1)
    nan_stop = msgpack.unpackb(
        encode(m.ArmCommand(header=cell.bus.header(), command_id=1, action=m.Stop()))
    )
    nan_stop["header"]["stamp_ns"] = -5
    cell.bus.session.put(k.arm_stop, msgpack.packb(nan_stop))
    time.sleep(1.5)
    after = health(cell)
    for key, svc in subscribed.items():
        c0 = before[svc].counters.get(f"rx_bad:{key}", 0)
        c1 = after[svc].counters.get(f"rx_bad:{key}", 0)
        # On streams with a live publisher (frames, joints, the head state at 20 Hz) a bad
        # sample can be overtaken by a good one before it is read (newest only); elsewhere
        # all four are counted.
        live = key in (k.stereo_frames, k.sim_joints, k.head_state)
        assert c1 >= c0 + (1 if live else 3), (svc, key, c0, c1)
    # Everyone still up and serving.
    assert set(after) == set(SERVICES)
    reply = cell.client.move_by((0.0, 0.0, 0.0))
    assert reply.status == "done"
    f = cell.client.measure(not_before_ns=reply.done_ns)
    # ... and measuring right: the tip in both images where it truly is.
    assert_tip_found(f, cell.truth.at(f.capture_ns))
    assert cell.launcher.events == []
