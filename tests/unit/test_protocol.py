"""The wire format: every message round-trips, decodes with plain msgpack, and every kind
of malformed payload is refused with a ProtocolError that names the field."""

from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import protocol.messages as m
from protocol import ProtocolError, decode, encode
from protocol.keys import CellKeys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def hdr() -> m.Header:
    return m.Header(
        sender="test",
        seq=3,
        stamp_ns=1_700_000_000_000_000_000,
        trace=[m.Stamp(stage="capture", stamp_ns=1)],
    )


def head() -> m.HeadState:
    return m.HeadState(
        pan_rad=0.0,
        tilt_rad=-0.26,
        vergence_rad=0.1,
        focal_length_m=(0.017, 0.017),
        focus_distance_m=(1.4, 1.4),
    )


def arm() -> m.ArmState:
    return m.ArmState(
        joints_rad=(0.0,) * 6,
        p_tip_base_m=(0.55, 0.0, 0.45),
        quat_tip_base=(0.0, 1.0, 0.0, 0.0),
        gripper_width_m=0.04,
        moving=False,
    )


def img(h: int = 4, w: int = 6, c: int = 1) -> m.Image:
    shape = (h, w) if c == 1 else (h, w, c)
    return m.Image.from_array(np.arange(h * w * c, dtype=np.uint8).reshape(shape))


def examples() -> dict[type, m.Message]:
    ex: list[m.Message] = [
        m.HeadStateMsg(header=hdr(), state=head()),
        m.HeadCommand(header=hdr(), command_id=1, pan_rad=0.1),
        m.StereoFrame(header=hdr(), frame_seq=1, left=img(), right=img(), head=head()),
        m.ColourFrame(header=hdr(), frame_seq=1, image=img(c=3)),
        m.CaptureRequest(header=hdr(), not_before_ns=5),
        m.ArmStateMsg(header=hdr(), state=arm()),
        m.ArmCommand(
            header=hdr(), command_id=2, action=m.MoveAbsolute(p_tip_base_m=(0.5, 0.1, 0.4))
        ),
        m.Keepalive(header=hdr(), command_id=2),
        m.CommandReply(header=hdr(), command_id=2, status="done", arm=arm(), done_ns=9),
        m.Features(
            header=hdr(),
            frame_seq=1,
            capture_ns=1,
            points=[
                m.PointFeature(
                    kind="hand_tip", camera=0, found=True, x_px=1.5, y_px=2.5, confidence=0.9
                )
            ],
            scalars={"finger_px": 12.0},
        ),
        m.MeasureRequest(header=hdr()),
        m.AcquireTemplatesRequest(header=hdr(), not_before_ns=5),
        m.AcquireTemplatesReply(
            header=hdr(), ok=True, message="acquired", confidence=[0.93, 0.91], saved_path="t.npz"
        ),
        m.SpotReferenceRequest(header=hdr(), not_before_ns=5),
        m.SpotReferenceReply(header=hdr(), ok=True, message="set", head=head()),
        m.OverheadRequest(header=hdr(), not_before_ns=5, kinds=["marker", "objects"]),
        m.OverheadFeatures(
            header=hdr(), frame_seq=3, capture_ns=7, width_px=640, height_px=480,
            marker=m.OverheadMarker(found=True, x_px=310.2, y_px=200.5, area_px=880.0,
                                    roundness=0.92, reason="1 candidate(s)"),
            regions=[m.OverheadRegion(
                centre_px=(100.0, 120.0), area_px=900.0,
                polygon_px=[(90.0, 110.0), (110.0, 110.0), (110.0, 130.0)],
                mean_yuv=(120.0, 30.0, -20.0), touches_border=False, grasp_angle_rad=0.3,
                grasp_width_px=22.0, round=False,
            )],
            table_uv=(0.5, -0.2),
        ),
        m.InspectRequest(header=hdr(), action="background", not_before_ns=5,
                         setup_path="p.npz", opening_m=0.03, record_dir="images"),
        m.InspectReply(
            header=hdr(), action="board", ok=True, message="7 holes on the board", capture_ns=7,
            fingers=m.Fingers(tip_px=(320.0, 270.0), direction_rad=1.57, finger_width_px=15.8,
                              gap_px=48.2, confidence=0.96),
            holes=[m.BoardHole(
                index=0, centre_plate_m=(-0.042, -0.101), centre_px=(150.0, 200.0),
                mean_radius_m=0.0225, area_m2=0.0016,
                region=m.ShapeRegion(centre_px=(40.0, 45.0), area_px=6400.0,
                                     equivalent_diameter_px=90.3,
                                     contour_px=[(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)],
                                     features=[0.1] * 8, mean_radius_px=45.0),
            )],
            m_per_px=0.0005,
        ),
        m.AssemblyRequest(
            header=hdr(), action="peg", not_before_ns=5,
            plates=[m.PlateSeen(corners_px=[(137.0, 173.0), (553.0, 171.0), (553.0, 279.0),
                                            (89.0, 278.0)], vanishing_h=(0.99, 0.01, 0.0))],
            hole_centre_plate_m=(-0.042, -0.101), hole_radius_m=0.0225,
            peg_outline_px=[[(150.0, 160.0), (170.0, 165.0), (160.0, 170.0), (140.0, 168.0),
                             (130.0, 162.0)]],
        ),
        m.AssemblyReply(
            header=hdr(), action="peg", ok=True, message="", capture_ns=7,
            peg=[m.HalfEllipseSeen(tangent_px=(158.4, 168.7), centre_px=(158.0, 158.0),
                                   a_px=29.0, b_px=10.6, angle_rad=0.02, coverage=1.02,
                                   rms_px=0.06)],
        ),
        m.ServoStatus(header=hdr(), task="tour", cycle=1, q=[1.0], q_star=[2.0]),
        m.Calibrated(
            header=hdr(),
            cameras=[
                m.CalibratedCamera(
                    name="left", M=[1.0] * 12, rms_px=0.2, axis_p1_base_m=(0.6, 0.0, 0.5)
                )
            ],
            samples_base_m=[(0.5, 0.0, 0.4)],
            residuals_px=[(0.1, 0.2)],
        ),
        m.JobRequest(header=hdr(), job="tour", params={"nx": 3}),
        m.JobReply(header=hdr(), job="tour", ok=True, summary={"samples": 9}),
        m.Health(
            header=hdr(),
            service="features",
            pid=1,
            version="0.1.0",
            status="ok",
            uptime_s=1.0,
            counters={"rx_bad": 0},
        ),
        m.Ping(header=hdr()),
        m.ErrorReply(header=hdr(), code="bad_request", message="x"),
        m.SimJoints(
            header=hdr(),
            sim_time_s=1.0,
            arm_q_rad=(0.0,) * 6,
            arm_qd_rad_s=(0.0,) * 6,
            gripper_width_m=0.04,
            head_q_rad=(0.0, 0.0, 0.0),
            head_qd_rad_s=(0.0, 0.0, 0.0),
            focal_length_m=(0.017, 0.017),
            focus_distance_m=(1.4, 1.4),
        ),
        m.SimScene(
            header=hdr(),
            sim_time_s=1.0,
            qpos=[0.0, 1.0],
            focal_length_m=(0.017, 0.017),
            focus_distance_m=(1.4, 1.4),
        ),
        m.SimActuate(header=hdr(), arm=m.ArmGoal(q_rad=(0.0,) * 6, duration_s=1.0, goal_id=1)),
        m.SimControl(header=hdr(), light_spot_base_m=(0.55, 0.0, 0.45)),
        m.TruthState(
            header=hdr(),
            sim_time_s=1.0,
            p_tip_base_m=(0.5, 0.0, 0.4),
            arm_q_rad=(0.0,) * 6,
            cameras=[
                m.TruthCamera(
                    name="left",
                    P=[0.0] * 12,
                    K=[0.0] * 9,
                    centre_base_m=(1.0, 0.0, 0.0),
                    axis_base=(-1.0, 0.0, 0.0),
                )
            ],
        ),
    ]
    return {type(e): e for e in ex}


def test_every_message_has_an_example() -> None:
    assert set(examples()) == set(m.ALL_MESSAGES)


@pytest.mark.parametrize("cls", m.ALL_MESSAGES, ids=lambda c: c.__name__)
def test_round_trip_and_plain_msgpack(cls: type) -> None:
    msg = examples()[cls]
    data = encode(msg)
    assert decode(data, cls) == msg
    plain = msgpack.unpackb(data, raw=False)
    assert isinstance(plain, dict)
    assert plain["header"]["schema_version"] == m.SCHEMA_VERSION
    # A map re-packed by another MessagePack implementation still decodes.
    assert decode(msgpack.packb(plain), cls) == msg


def _mutated(msg: m.Message, path: list[str | int], value: object) -> bytes:
    d = msgpack.unpackb(encode(msg), raw=False)
    cur = d
    for p in path[:-1]:
        cur = cur[p]
    cur[path[-1]] = value
    return msgpack.packb(d)


@pytest.mark.parametrize(
    ("path", "value", "field"),
    [
        (["header", "schema_version"], 99, "$.header.schema_version"),
        (["header", "seq"], "seven", "$.header.seq"),
        (["action", "p_tip_base_m", 1], math.nan, "$.action.p_tip_base_m[1]"),
        (["action", "p_tip_base_m", 2], math.inf, "$.action.p_tip_base_m[2]"),
        (["action", "p_tip_base_m"], [0.1, 0.2], "$.action.p_tip_base_m"),
        (["action", "type"], "teleport", "$.action.type"),
        (["command_id"], -1, "$.command_id"),
        (["speed_scale"], 3.0, "$.speed_scale"),
    ],
)
def test_malformed_command_names_the_field(path: list, value: object, field: str) -> None:
    msg = examples()[m.ArmCommand]
    with pytest.raises(ProtocolError) as ei:
        decode(_mutated(msg, path, value), m.ArmCommand)
    assert ei.value.field == field, str(ei.value)
    assert "ArmCommand" in str(ei.value)


def test_image_size_must_match_shape() -> None:
    msg = examples()[m.StereoFrame]
    with pytest.raises(ProtocolError) as ei:
        decode(_mutated(msg, ["left", "data"], b"\x00" * 5), m.StereoFrame)
    assert ei.value.field.startswith("$.left")
    with pytest.raises(ProtocolError):
        decode(_mutated(msg, ["left", "width"], 100_000), m.StereoFrame)


def test_image_array_round_trip() -> None:
    a = np.random.default_rng(0).integers(0, 255, (48, 64), dtype=np.uint8)
    im = decode(encode(m.Image.from_array(a)), m.Image)
    assert np.array_equal(im.to_array(), a)
    rgb = np.zeros((4, 5, 3), np.uint8)
    assert m.Image.from_array(rgb).to_array().shape == (4, 5, 3)


@settings(max_examples=200, derandomize=True)
@given(st.binary(max_size=512))
def test_random_bytes_never_crash(data: bytes) -> None:
    for cls in (m.ArmCommand, m.StereoFrame, m.HeadCommand, m.MeasureRequest):
        with contextlib.suppress(ProtocolError):
            decode(data, cls)


def test_keys_live_under_the_cell_and_bad_cells_are_refused() -> None:
    k = CellKeys("cell-1")
    for name in dir(k):
        v = getattr(k, name)
        if isinstance(v, str) and "/" in v:
            assert v == "vservo/cell-1" or v.startswith("vservo/cell-1/")
    with pytest.raises(ValueError, match="invalid"):
        CellKeys("a/b")
    with pytest.raises(ValueError, match="invalid"):
        CellKeys("**")


def test_schema_document_is_current() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "protocol.schema"],
        capture_output=True,
        text=True,
        check=True,
        cwd=ROOT,
    ).stdout
    with open(os.path.join(ROOT, "docs", "protocol.md")) as fh:
        assert fh.read() == out, "docs/protocol.md is stale: run `make schema`"
