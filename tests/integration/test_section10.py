"""Section 10 as a benchmark (issue 5): a disturbed-head row converges, look-and-move does
not, the controller's options work on the real processes, bad parameters move nothing."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator

import numpy as np
import pytest
from rich.console import Console

from tests.conftest import CellHandle, start_cell
from vservo.lab import section10 as s10
from vservo.lab.lab import Lab
from vservo.lab.section10 import runner as s10_runner
from vservo.runtime.env import ENV_REALISM

pytestmark = pytest.mark.integration

ROW5 = s10.Disturbance(10.0, 5.0, -5.75)
"""The paper's fifth row of Table 3, the one it gives the look-and-move error for."""
REALISM = "kinematic"
"""The idealised cell plus the arm's kinematic error, for every simulated process (world
and cameras agree): the world's arm differs from the model its driver knows (issue 9;
seed 0: the reported hand tip is 0.97-1.15 mm from the true one over the working space,
sim_robot.kinematic_error), which the paper's contrast needs. Not the realistic default,
for time: the realistic wide stereo render (1280 x 960, textures, shadows) takes seconds a
frame on 2 cores, and twice on a loaded machine here the test's calibration ended on a
capture timeout. The row itself passes in the realistic cell since issue 10's servo rides
out the frame that lost the hand tip (README: realistic Table 3, row 5 6/6 with either
controller but for one start move refused by a starved lease, end median <= 0.45 mm)."""
SERVO_MAX_MM = 1.0
"""The servo's final error against truth per coordinate in this row's one trial per
controller: issue 10's bound for every success. (Issue 9's median target of 0.5 mm is over
many trials, the benchmark's: one trial's error spreads over 0.1-0.9 mm in X across the
envelope, README; this row's trial measured 0.27-0.30 mm before the area-refined
boundaries, 0.50 mm after.)"""


@pytest.fixture(scope="module")
def wide_cell() -> Iterator[CellHandle]:
    h = start_cell(
        "s10wide",
        time_scale=0.0,
        fps=0.0,
        record=False,
        extra_env={**s10.cell_env("wide", 4), ENV_REALISM: REALISM},
    )
    yield h
    h.close()


def _lab(h: CellHandle, run_dir: str) -> Lab:
    return Lab(h.launcher.endpoint, h.launcher.cell, run_dir)


@pytest.fixture(scope="module")
def table3_row(wide_cell: CellHandle, tmp_path_factory: pytest.TempPathFactory
               ) -> dict:  # fmt: skip
    """Table 3's row 5 run once on the wide cell; its calibration (8 samples at the nominal
    head) is reused by the other tests of the module (one calibration less: ~15 s)."""
    tmp_path = tmp_path_factory.mktemp("table3")
    row = s10.Row(
        key="row 5",
        samples=8,  # the cheapest calibration: servoing should not need a good one
        disturbance=ROW5,
        spec=s10.ServoSpec(s=0.5, stop_mm=4.0, max_cycles=40),
        paper={"look_and_move_mm": s10.PAPER_LOOK_AND_MOVE[4]},
    )
    # One trial per controller (each a full calibrate-disturb-servo run on the wide cell):
    # the row's figures over many trials are the benchmark's (vservo experiment table3).
    cfg = s10.BenchConfig(trials=1, seed=3, camera="wide")
    lb = _lab(wide_cell, str(tmp_path))
    try:
        return s10.run_rows("table3", [row], cfg, str(tmp_path), Console(quiet=True), lab=lb)
    finally:
        lb.close()


def test_table3_row_converges_and_beats_look_and_move(wide_cell: CellHandle, table3_row: dict,
                                                      tmp_path) -> None:  # fmt: skip
    res = table3_row
    r = res["rows"][0]
    assert r["head"]["focal_length_m"][0] == pytest.approx(0.01125, abs=1e-6)
    for name in ("paper", "online"):
        v = r["variants"][name]
        sm = v["summary"]
        assert sm["successes"] == 1, (name, sm["failures"])
        # Servoed on to the controller's own stop: the true hand tip at the goal.
        print(name, "final error median / max", sm["end_error_mm"], "arm report vs truth",
              sm["max_reported_vs_true_mm"])
        assert max(sm["end_error_mm"]["max"]) <= SERVO_MAX_MM, (name, sm["end_error_mm"])
        # The arm's own report is off by its kinematic error (issue 9: 0.5-2 mm) ...
        assert 0.5 <= sm["max_reported_vs_true_mm"] <= 2.0, sm["max_reported_vs_true_mm"]
        for t in v["trials"]:
            # ... and servoing on the images removes it (the paper's point): the true tip
            # ends nearer the goal than the arm's report of it is to the truth.
            end_mm = float(np.linalg.norm(t["end_error_mm"]))
            arm_mm = t["cycles"][-1]["reported_vs_true_mm"]
            print(f"{name}: servo ends {end_mm:.3f} mm from the goal; the arm's report is"
                  f" {arm_mm:.3f} mm off")
            assert end_mm < arm_mm, (name, end_mm, arm_mm)
    lm = r["look_and_move"]
    assert lm["ok"], lm
    lm_err = np.abs(lm["error_mm"])
    # stale matrices put the goal ~150 mm off across the image and ~80 mm in height
    assert lm_err[1] > 100.0 and lm_err[2] > 40.0, lm_err
    assert lm_err.max() > 20 * max(r["variants"]["online"]["summary"]["end_error_mm"]["max"])
    # the head went back to where it was calibrated
    head = wide_cell.client.head_state()
    assert head.pan_rad == pytest.approx(res["nominal_head"]["pan_rad"], abs=1e-3)
    assert head.focal_length_m[0] == pytest.approx(0.017, abs=1e-5)
    paths = s10.write_outputs(res, str(tmp_path))
    assert all(os.path.getsize(p) > 0 for p in paths)
    _markdown_shows_the_json(open(paths[0]).read(), open(paths[1]).read())


def _tri(v: list[float], fmt: str = "{:.2f}") -> str:
    return "(" + ", ".join(fmt.format(abs(x)) for x in v) + ")"


def _markdown_shows_the_json(json_text: str, md: str) -> None:
    """Our measured figures, read back from the JSON, are in the markdown's row, each in
    its column: success count, cycles, the error at the paper's stop and at the
    controller's own, for both controllers, and look-and-move."""
    res = json.loads(json_text)
    r = res["rows"][0]
    rows = [
        [c.strip() for c in ln.strip().strip("|").split("|")]
        for ln in md.splitlines()
        if ln.startswith(f"| {r['key']} |")
    ]
    assert len(rows) == 2, rows  # the paper's stop, then the controller's own
    stop_row, end_row = rows
    want_stop, want_end = [r["key"], "-", "-"], [r["key"]]
    for v in (v["name"] for v in res["config"]["variants"]):
        sm = r["variants"][v]["summary"]
        want_stop += [
            f"{sm['successes']}/{sm['trials']}",
            f"{sm['cycles']['median']:g} / {sm['cycles']['max']}",
            _tri(sm["error_mm"]["median"]),
            _tri(sm["error_mm"]["max"]),
        ]
        want_end += [
            f"{sm['end_cycles']['median']:g} / {sm['end_cycles']['max']}",
            _tri(sm["end_error_mm"]["median"]),
            _tri(sm["end_error_mm"]["max"]),
        ]
    want_stop.append(_tri(r["look_and_move"]["error_mm"], "{:.1f}"))
    assert stop_row[:-1] == want_stop, (stop_row, want_stop)  # the last: the paper's
    assert end_row == want_end, (end_row, want_end)


def test_fixed_cycles_and_options(wide_cell: CellHandle, table3_row: dict, tmp_path) -> None:
    """Table 1's mode: exactly N cycles, with the online options; the job records each
    cycle's arm-reported place, which the experiment maps to ground truth by its stamp."""
    lb = _lab(wide_cell, str(tmp_path))
    try:
        bench = s10.Bench(lb, str(tmp_path), Console(quiet=True))
        cal = table3_row["calibrations"]["8"]["path"]  # the nominal head's, as this one's
        lb.light_spot(s10.GOAL_BASE_M)
        start = s10.GOAL_BASE_M + np.array([0.04, -0.08, 0.05])
        spec = s10.ServoSpec(s=0.5, fixed_cycles=4, max_cycles=4)
        tr = bench.trial(cal, spec, s10.ONLINE, start, "fixed")
        with open(tmp_path / "trials" / "fixed" / "servo_spot.json") as fh:
            rec = json.load(fh)
    finally:
        lb.light_spot(None)
        lb.close()
    assert tr["success"], tr["cause"]
    assert tr["stop_cycle"] == 4 and len(tr["cycles"]) == 5
    assert rec["fixed_cycles"] == 4 and rec["broyden"] and rec["adaptive"]
    gains = [c["gain"] for c in rec["cycles"][:4]]
    # the adaptive factor of the online variant: large far from the goal, s near it
    assert gains[0] > 0.8 and gains[-1] < gains[0], gains
    assert any("broyden updated" in c["jacobian_note"] for c in rec["cycles"])
    e = np.abs(tr["cycles"][-1]["error_mm"])
    assert e.max() < 0.1 * np.linalg.norm(tr["cycles"][0]["error_mm"])
    # The first cycle starts from the settled, freshly reported place (not a stale stream,
    # centimetres off at full simulation speed): its report is off from the truth by the
    # arm's kinematic error only, as much as at the last cycle ~100 mm away (seed 0: 0.97-
    # 1.15 mm over the whole working space, sim_robot.kinematic_error; 0.3 mm with margin).
    rvt = [c["reported_vs_true_mm"] for c in tr["cycles"]]
    print("arm report vs truth per cycle (mm)", np.round(rvt, 3).tolist())
    assert abs(rvt[0] - rvt[-1]) < 0.3, rvt


@pytest.mark.parametrize(
    ("rows", "cfg", "match"),
    [
        (s10.table2_rows((-0.5,)), s10.BenchConfig(trials=2), "--s must be in"),
        (s10.table2_rows((0.5,)), s10.BenchConfig(trials=0), "--trials must be at least 1"),
        (
            [s10.Row("x", 45, s10.Disturbance(0, 0, -12), s10.ServoSpec(stop_mm=4.0))],
            s10.BenchConfig(trials=1),
            "--focal-delta-mm must be in",
        ),
        (
            [s10.Row("x", 7, s10.Disturbance(), s10.ServoSpec(stop_mm=4.0))],
            s10.BenchConfig(trials=1),
            "--samples must be 8, 45 or 225",
        ),
        (
            # 25 deg of pan puts the goal outside the standard cameras' 14.5 deg half field
            [s10.Row("x", 45, s10.Disturbance(25, 0, 0), s10.ServoSpec(stop_mm=4.0))],
            s10.BenchConfig(trials=1, camera="standard"),
            "outside the 640 x 480 images",
        ),
    ],
)
def test_bad_parameters_are_refused_before_anything_moves(
    rows: list[s10.Row], cfg: s10.BenchConfig, match: str, tmp_path, monkeypatch
) -> None:
    def no_cell(*_a: object, **_k: object) -> None:
        raise AssertionError("a cell was started for refused parameters")

    monkeypatch.setattr(s10_runner, "CellLauncher", no_cell)
    with pytest.raises(s10.Section10Error, match=match):
        s10.run_rows("t", rows, cfg, str(tmp_path), Console(quiet=True))
    assert not os.path.exists(tmp_path / "t.json")


def test_cli_refuses_bad_parameters(tmp_path) -> None:
    vservo = os.path.join(os.path.dirname(sys.executable), "vservo")
    for args, match in (
        (["servo", "--s", "-1"], "--s must be in"),
        (["table3", "--trials", "0"], "--trials must be at least 1"),
        (["servo", "--pan-deg", "25", "--camera", "standard"], "goal"),
    ):
        p = subprocess.run(
            [vservo, "experiment", *args, "--runs", str(tmp_path)],
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert p.returncode == 2, (args, p.stdout, p.stderr)
        out = " ".join((p.stdout + p.stderr).split())
        assert "refused before anything moved" in out and match in out, out
    assert not any(n.endswith(".log") for _, _, fs in os.walk(tmp_path) for n in fs)
