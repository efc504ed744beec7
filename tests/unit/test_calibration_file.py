"""The calibration file: round trip, and every way it can be wrong gives a clear error."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from vservo import calib
from vservo.errors import CalibrationError


def example() -> calib.Calibration:
    M = np.hstack([np.eye(3) * 1000.0, np.array([[320.0], [240.0], [1.4]])])
    cams = [
        calib.CameraCalibration(
            name=n, M=M.tolist(), rms_px=0.2, max_px=0.5, n_used=45, rejected=[]
        )
        for n in ("left", "right")
    ]
    head = {
        "pan_rad": 0.0,
        "tilt_rad": 0.26,
        "vergence_rad": 0.1,
        "focal_length_m": [0.017, 0.017],
        "focus_distance_m": [1.4, 1.4],
        "moving": False,
    }
    return calib.Calibration(cameras=cams, head=head, samples=45, samples_used=45)


def test_round_trip(tmp_path) -> None:
    path = example().save(str(tmp_path / "c.json"))
    c = calib.load(path)
    assert np.allclose(c.M1, example().M1) and c.samples == 45
    assert c.head_moved(c.head_state()) == []
    moved = c.head_state()
    import msgspec

    moved = msgspec.structs.replace(moved, pan_rad=0.1)
    assert any("pan_rad" in m for m in c.head_moved(moved))


def test_missing_file_says_how_to_make_one(tmp_path) -> None:
    with pytest.raises(CalibrationError, match="no calibration file.*vservo run calibrate"):
        calib.load(str(tmp_path / "none.json"))


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "corrupt"),
        (json.dumps({"format": "other"}), "not a vservo calibration"),
        (json.dumps({"format": calib.FORMAT, "version": 99}), "version 99"),
        (
            json.dumps({"format": calib.FORMAT, "version": calib.VERSION, "cameras": []}),
            "expected 2 cameras",
        ),
        (json.dumps({"format": calib.FORMAT, "version": calib.VERSION}), "malformed"),
    ],
)
def test_bad_files(tmp_path, content: str, match: str) -> None:
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(CalibrationError, match=match):
        calib.load(str(p))


def test_bad_matrix_is_refused(tmp_path) -> None:
    d = example().to_json()
    d["cameras"][1]["M"] = [[float("nan")] * 4] * 3
    p = tmp_path / "nan.json"
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match="finite 3x4"):
        calib.load(str(p))
    d["cameras"][1]["M"] = [[0.0] * 4] * 3
    p.write_text(json.dumps(d))
    with pytest.raises(CalibrationError, match="rank"):
        calib.load(str(p))


def test_failed_save_keeps_the_previous_file(tmp_path, monkeypatch) -> None:
    path = str(tmp_path / "c.json")
    example().save(path)
    before = open(path).read()
    bad = example()
    bad.notes = [object()]  # type: ignore[list-item]  # not JSON-serialisable
    with pytest.raises(TypeError):
        bad.save(path)
    assert open(path).read() == before
    assert [f for f in os.listdir(tmp_path) if f.startswith(".calibration-")] == []
