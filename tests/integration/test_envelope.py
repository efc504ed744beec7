"""``vservo experiment envelope`` on real processes (issue 10): one (disturbance, start)
pair with the paper's controller, no recording; the run's files say what happened to
every trial, the same way in the JSON, the markdown and on the console."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from vservo.lab import envelope as env
from vservo.lab import section10 as s10

pytestmark = [pytest.mark.integration, pytest.mark.timeout(600)]
"""Under a minute on an idle machine (an 8-sample calibration and one trial, standard
cameras; the benchmark's own default is 45 samples and the wide cameras, whose realistic
stereo pair renders in ~1.6 s here against ~0.4 s); a few on 2 cores shared by eight."""

SEED = 1
"""Its first pair with the standard cameras (pairs that lose the goal from their view are
redrawn). One pair keeps the test's share of ``make test`` small."""


def test_a_pair_of_the_envelope_on_a_cell(tmp_path) -> None:
    vservo = os.path.join(os.path.dirname(sys.executable), "vservo")
    args = ["experiment", "envelope", "--trials", "1", "--seed", str(SEED), "--samples", "8"]
    args += ["--variants", "paper", "--camera", "standard", "--no-record", "--runs", str(tmp_path)]
    p = subprocess.run(
        [vservo, *args],
        capture_output=True,
        text=True,
        timeout=580,
        env={**os.environ, "MUJOCO_GL": "egl", "COLUMNS": "200"},
    )
    out = p.stdout + p.stderr
    print(out[-4000:])
    # One pair is too few for issue 10's first target: the command says so, exit 1.
    assert p.returncode == 1, out
    assert "Traceback" not in out, out
    (run_dir,) = [d for d in tmp_path.iterdir() if d.name.endswith("-envelope")]
    for name in ("envelope.json", "envelope.md", "envelope.png"):
        assert (run_dir / name).stat().st_size > 0, name
    assert not (run_dir / "recording.rrd").exists()
    res = json.loads((run_dir / "envelope.json").read_text())
    cfg = res["config"]
    assert cfg["camera"] == "standard" and cfg["camera_requested"] == "standard"
    assert [v["name"] for v in cfg["variants"]] == ["paper"]
    assert cfg["spec"]["stop_mm"] == 1.0 and cfg["spec"]["max_cycles"] == 60
    assert res["calibration"]["samples"] == 8 == cfg["samples"]
    # the pairs run are the pairs drawn for this seed, before anything moved
    drawn = env.draw_pairs(1, SEED, "standard")
    assert len(res["pairs"]) == 1
    for pr, want in zip(res["pairs"], drawn.pairs, strict=True):
        d = s10.Disturbance(**pr["disturbance"])
        assert d == want.disturbance
        np.testing.assert_allclose(pr["start_base_m"], want.start_base_m, atol=1e-12)
        # the head was where the pair says while its trials ran
        assert pr["head"]["focal_length_m"][0] == pytest.approx(d.focal_m, abs=1e-6)
        pan0 = res["nominal_head"]["pan_rad"]
        assert pr["head"]["pan_rad"] - pan0 == pytest.approx(np.radians(d.pan_deg), abs=1e-3)
        t = pr["variants"]["paper"]
        # the trial as Bench.trial returns it, its outcome classified by the same rule
        assert t["start_base_m"] == pr["start_base_m"]
        assert t["envelope_success"] == env.envelope_success(t)
        assert t["failure_class"] == env.classify(t)
        if t["cycles"]:
            # every cycle's world error is against the goal, from ground truth
            assert len(t["cycles"]) == t["end_cycle"] + 1
            assert t["end_error_mm"] == t["cycles"][-1]["error_mm"]
            first = np.linalg.norm(t["cycles"][0]["error_mm"])
            assert first == pytest.approx(t["start_distance_mm"], abs=3.0)
        print(
            f"pair {pr['index']} {pr['label']}: success {t['envelope_success']}, class "
            f"{t['failure_class']}, stop {t['stop_cycle']}, end {t['end_cycle']} "
            f"{t['end_error_mm']}, {t['wall_s']} s; {t['cause']}"
        )
    sm = res["summary"]["paper"]
    assert sm["pairs"] == 1
    assert sm["successes"] == sum(pr["variants"]["paper"]["envelope_success"] for pr in res["pairs"])
    # the targets: printed with PASS/FAIL, in the markdown, the first one failed (1 < 100)
    tg = res["targets"]
    assert len(tg) == 3 and not tg[0]["pass"] and "(only 1 pairs)" in tg[0]["measured"]
    assert "issue 10's targets" in out and "FAIL" in out
    md = (run_dir / "envelope.md").read_text()
    for t in tg:
        ok = "PASS" if t["pass"] else "FAIL"
        assert f"| {t['controller']} | {t['target']} | {t['measured']} | {ok} |" in md
    assert f"| P-control (paper) | {sm['successes']}/1 " in md
    assert "envelope done in" in out
