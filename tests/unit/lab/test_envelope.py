"""The envelope benchmark without a cell: the seeded pairs and their checks against the
scene model's true cameras, the preflight's refusals (and the CLI's, before anything
starts), and the report from a synthetic result (classes, figures, targets, markdown, map)."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest
from typer.testing import CliRunner

from vservo.cell import WORKING_SPACE
from vservo.lab import envelope as env
from vservo.lab import section10 as s10
from vservo.lab.envelope import draw as env_draw
from vservo.lab.section10 import runner as s10_runner
from vservo.lab.section10.stats import failure_cause


def _in_range(d: s10.Disturbance) -> bool:
    return bool(
        env.PAN_RANGE_DEG[0] <= d.pan_deg <= env.PAN_RANGE_DEG[1]
        and env.TILT_RANGE_DEG[0] <= d.tilt_deg <= env.TILT_RANGE_DEG[1]
        and env.FOCAL_RANGE_MM[0] <= d.focal_delta_mm <= env.FOCAL_RANGE_MM[1]
    )


def test_disturbances_fill_the_envelope_and_repeat_with_the_seed() -> None:
    rng = np.random.default_rng((1, env_draw.DISTURBANCE_SEED_STREAM))
    ds = [env_draw.draw_disturbance(rng) for _ in range(2000)]
    assert all(_in_range(d) for d in ds)
    a = np.array([(d.pan_deg, d.tilt_deg, d.focal_delta_mm) for d in ds])
    lo = np.array([env.PAN_RANGE_DEG[0], env.TILT_RANGE_DEG[0], env.FOCAL_RANGE_MM[0]])
    hi = np.array([env.PAN_RANGE_DEG[1], env.TILT_RANGE_DEG[1], env.FOCAL_RANGE_MM[1]])
    span = hi - lo
    # uniform: both ends of every range reached within 3 %, both signs of pan and tilt
    assert np.all(a.min(axis=0) < lo + 0.03 * span) and np.all(a.max(axis=0) > hi - 0.03 * span)
    assert np.all(np.abs(a.mean(axis=0) - (lo + hi) / 2) < 0.05 * span)
    # rounded to 0.01, so the labels in the reports are the disturbances run
    np.testing.assert_allclose(a, np.round(a, 2), atol=1e-12)


def test_pairs_are_seeded_in_view_and_away_from_the_goal() -> None:
    draw = env.draw_pairs(6, seed=1)
    assert draw.camera == "wide"  # auto: the standard cameras lose the goal at large pans
    assert [p.index for p in draw.pairs] == list(range(6))
    views = {id(p): p.view for p in draw.pairs}
    for p in draw.pairs:
        assert _in_range(p.disturbance)
        assert p.view.camera == "wide" and p.view.disturbance == p.disturbance
        assert WORKING_SPACE.contains(p.start_base_m, tol_m=1e-9)
        assert np.linalg.norm(p.start_base_m - s10.GOAL_BASE_M) >= s10.MIN_START_DISTANCE_M
        # the hand at the start and at the goal, and the light spot, in view of both cameras
        assert s10.goal_in_view([views[id(p)]], s10.GOAL_BASE_M)
        assert p.view.hand_margin_px(p.start_base_m) >= s10.VIEW_MARGIN_PX
        assert p.start_margin_px == pytest.approx(p.view.hand_margin_px(p.start_base_m))
        assert s10.VIEW_MARGIN_PX <= p.path_margin_px <= p.start_margin_px
        js = p.summary()
        assert js["geometry"]["camera"] == "wide" and "P" not in js["geometry"]
        json.dumps(js)
    again = env.draw_pairs(6, seed=1)
    for a, b in zip(draw.pairs, again.pairs, strict=True):
        assert a.disturbance == b.disturbance
        np.testing.assert_array_equal(a.start_base_m, b.start_base_m)
    other = env.draw_pairs(2, seed=2)
    assert other.pairs[0].disturbance != draw.pairs[0].disturbance
    # the first pairs of a run do not depend on how many it has (the same camera)
    fewer = env.draw_pairs(3, seed=1)
    assert [p.disturbance for p in fewer.pairs] == [p.disturbance for p in draw.pairs[:3]]


def test_a_disturbance_that_loses_the_goal_is_redrawn_and_counted() -> None:
    # The standard cameras' half field is 14.5 deg: most pans of the envelope lose the goal.
    draw = env.draw_pairs(3, seed=1, camera="standard")
    assert draw.camera == "standard" and len(draw.pairs) == 3
    n_goal = draw.refused[env_draw.REFUSED_GOAL]
    assert n_goal > 0 and n_goal == sum(
        r["reason"].startswith("goal out of view") for r in draw.refused_disturbances
    )
    for r in draw.refused_disturbances:
        d = s10.Disturbance(**r["disturbance"])
        assert not s10.goal_in_view([s10.view_geometry("standard", d)], s10.GOAL_BASE_M)
        assert "'standard' cameras" in r["reason"] and "12 px needed" in r["reason"]
    for p in draw.pairs:
        assert s10.goal_in_view([p.view], s10.GOAL_BASE_M)
    json.dumps(draw.refused_summary())


def test_a_start_whose_path_fails_the_preflight_is_redrawn_and_counted(monkeypatch) -> None:
    """Every start place goes through section10's path check (the image border and the
    field of sharp view along the straight path to the goal); what it refuses is redrawn
    and counted by its kind, and the goal itself is checked as a path of one point."""
    calls: list[tuple[np.ndarray, np.ndarray]] = []
    answers = iter(["the hand is blurred by 3.0 px (sigma) 50 % of the way",
                    "the fingers come 3 px from the image border 40 % of the way"])

    def problem(views, start, goal):  # type: ignore[no-untyped-def]
        calls.append((np.asarray(start), np.asarray(goal)))
        if np.array_equal(start, goal):
            return None  # the goal alone
        return next(answers, None)

    monkeypatch.setattr(env_draw, "path_problem", problem)
    draw = env.draw_pairs(1, seed=1)
    assert draw.refused[env_draw.REFUSED_BLUR] == 1 and draw.refused[env_draw.REFUSED_PATH] == 1
    starts = [s for s, g in calls if not np.array_equal(s, g)]
    assert len(starts) == 3  # two refused, the third kept
    np.testing.assert_array_equal(draw.pairs[0].start_base_m, starts[-1])
    assert all(np.array_equal(g, s10.GOAL_BASE_M) for _, g in calls)
    # a goal the path check refuses refuses the disturbance (every start would fail)
    monkeypatch.setattr(env_draw, "path_problem", lambda v, s, g: "the hand is blurred")
    monkeypatch.setattr(env_draw, "MAX_DRAWS_PER_PAIR", 3)
    with pytest.raises(s10.Section10Error, match="only 0 of 1 disturbances"):
        env.draw_pairs(1, seed=1)


def test_the_real_path_check_passes_every_pair_drawn() -> None:
    from vservo.lab.section10.views import path_problem

    draw = env.draw_pairs(3, seed=4)
    for p in draw.pairs:
        assert path_problem([p.view], p.start_base_m, s10.GOAL_BASE_M) is None
        # both ends in view: the fingers stay in view all the way (a segment projects to
        # a segment), so the margin along the path is the smaller of the two ends'
        ends = min(p.start_margin_px, p.view.hand_margin_px(s10.GOAL_BASE_M))
        assert p.path_margin_px == pytest.approx(ends, abs=1e-6)


@pytest.mark.parametrize(
    ("cfg", "match"),
    [
        (env.EnvelopeConfig(trials=0), "--trials must be at least 1"),
        (env.EnvelopeConfig(trials=1001), "--trials must be at most 1000"),
        (env.EnvelopeConfig(trials=2, noise_sigma=-1.0), "--noise-sigma must be in"),
        (env.EnvelopeConfig(trials=2, render_samples=32), "--render-samples must be in"),
        (env.EnvelopeConfig(trials=2, camera="fisheye"), "standard, wide or auto"),
        (env.EnvelopeConfig(trials=2, variants=()), "no controller variant"),
    ],
)
def test_preflight_refuses_bad_parameters(cfg: env.EnvelopeConfig, match: str) -> None:
    with pytest.raises(s10.Section10Error, match=match):
        env.plan_envelope(cfg)


def test_run_refuses_before_a_cell_starts(tmp_path, monkeypatch) -> None:
    def no_cell(*_a: object, **_k: object) -> None:
        raise AssertionError("a cell was started for refused parameters")

    # Every experiment starts its cell through section10.runner.experiment_cell.
    monkeypatch.setattr(s10_runner, "CellLauncher", no_cell)
    with pytest.raises(s10.Section10Error, match="--trials must be at least 1"):
        env.run_envelope(env.EnvelopeConfig(trials=0), str(tmp_path))
    assert not (tmp_path / "envelope.json").exists()


def test_cli_refuses_before_anything_starts(tmp_path) -> None:
    from vservo.cli.app import app

    runner = CliRunner()
    for args, code, match in (
        (["--trials", "0"], 2, "--trials must be at least 1"),
        (["--trials", "2", "--camera", "fisheye"], 2, "standard, wide or auto"),
        (["--trials", "2", "--variants", "best"], 2, "--variants must be one of both"),
    ):
        r = runner.invoke(app, ["experiment", "envelope", *args, "--runs", str(tmp_path)])
        out = " ".join(re.sub(r"[│╭╮╰╯─]", " ", r.output).split())
        assert r.exit_code == code, (args, out)
        assert match in out, (args, out)
    assert not list(tmp_path.iterdir())


# --- the report from a synthetic result ------------------------------------------------


def _trial(
    success: bool, end: list[float] | None, cause: str = "", stop: int | None = 5
) -> dict[str, object]:
    return {
        "goal_base_m": s10.GOAL_BASE_M.tolist(),
        "start_base_m": [0.5, 0.1, 0.4],
        "start_distance_mm": 120.0,
        "success": success,
        "cause": cause,
        "controller": {"ok": not cause, "status": "stopped", "reason": cause},
        "stop_cycle": stop if success else None,
        "stop_error_mm": end if success else None,
        "end_cycle": 9 if end is not None else None,
        "end_error_mm": end,
        "overshoot": False,
        "growth": False,
        "cycles": [],
        "wall_s": 4.0,
    }


CAUSES = {
    "goal_occluded": failure_cause(
        "light-spot servo did not converge: servo_spot: measurement failed at cycle 3: "
        "light spot not found in camera 1"
    ),
    "hand_not_found": failure_cause(
        "servo_spot: measurement failed at cycle 1: hand tip not found in camera 0: a finger"
        " boundary could not be fitted"
    ),
    "outside_workspace": failure_cause(
        "servo_spot: actuation failed at cycle 2: CommandRejected: target [0.7, 0, 0.4] m is"
        " outside the working space"
    ),
    "diverged": failure_cause("servo_spot: diverging at cycle 4: ||Q*-Q|| = 900"),
    "max_cycles": failure_cause("servo_spot: max_cycles = 60 reached without convergence"),
    "other": "start place refused: arm busy",
}


def _result(n_pairs: int = 6) -> dict[str, object]:
    """Pairs 0-5: paper ok, ok, ended 1.3 mm off after the stop, goal occluded, hand lost,
    outside; online ok everywhere but pair 4 (max cycles)."""
    paper = [
        _trial(True, [0.4, -0.1, 0.2]),
        _trial(True, [-0.9, 0.06, 0.3], stop=7),
        _trial(True, [1.3, 0.0, 0.1]),
        _trial(False, [30.0, 2.0, 1.0], CAUSES["goal_occluded"]),
        _trial(False, None, CAUSES["hand_not_found"]),
        _trial(False, [5.0, 1.0, 1.0], CAUSES["outside_workspace"]),
    ]
    online = [_trial(True, [0.2, 0.1, -0.1]) for _ in range(6)]
    online[4] = _trial(False, [3.0, 0.5, 0.2], CAUSES["max_cycles"])
    pairs = []
    for i in range(n_pairs):
        d = s10.Disturbance(-20.0 + 8 * i, (-1) ** i * 5.0, -6.0 + 2 * i)
        variants = {}
        for name, tr in (("paper", paper[i]), ("online", online[i])):
            t = dict(tr)
            t["envelope_success"] = env.envelope_success(t)
            t["failure_class"] = env.classify(t)
            variants[name] = t
        pairs.append({"index": i, "label": d.label(), "disturbance": d.__dict__.copy(),
                      "start_distance_mm": 120.0, "variants": variants})
    res: dict[str, object] = {
        "experiment": "envelope",
        "title": "The disturbance envelope (issue 10)",
        "config": {
            "trials": n_pairs, "seed": 1, "camera": "wide", "camera_requested": "auto",
            "variants": [{"name": v.name, "label": v.label} for v in (s10.PAPER, s10.ONLINE)],
            "samples": 45, "spec": env.SPEC.__dict__.copy(), "success_mm": 1.0,
            "envelope": {"pan_deg": env.PAN_RANGE_DEG, "tilt_deg": env.TILT_RANGE_DEG,
                         "focal_delta_mm": env.FOCAL_RANGE_MM},
            "min_start_distance_mm": 50.0, "view_margin_px": 12.0, "render_samples": 4,
            "noise_sigma": 0.5, "realism": ["shadows", "sensor"],
        },
        "refused_draws": {
            "by_reason": {env_draw.REFUSED_GOAL: 1, env_draw.REFUSED_START: 3},
            "disturbances": [{"disturbance": {"pan_deg": 24.0, "tilt_deg": 1.0,
                                              "focal_delta_mm": 4.5},
                              "reason": "goal out of view: ..."}],
        },
        "pairs": pairs,
        "wall_s": 123.4,
    }
    env.summarize_run(res)
    return res


def test_failures_are_classified_from_their_cause() -> None:
    for cls, cause in CAUSES.items():
        assert env.classify(_trial(False, [3.0, 0.0, 0.0], cause)) == cls, cause
    assert env.classify(_trial(True, [0.99, -1.0, 0.0])) is None
    assert env.classify(_trial(True, [1.01, 0.0, 0.0])) == "off_target"
    converged_off = "the controller converged (||Q*-Q|| <= eta) but the world error stayed above 1 mm"
    assert env.classify(_trial(False, [1.5, 0.0, 0.0], converged_off)) == "off_target"
    assert env.classify(_trial(False, [2.0, 0.0, 0.0], "something new")) == "other"
    assert set(CAUSES) | {"off_target"} == set(env.FAILURE_CLASSES)


def test_summary_and_targets_from_a_synthetic_result() -> None:
    res = _result()
    sp = res["summary"]["paper"]  # type: ignore[index]
    assert sp["pairs"] == 6 and sp["successes"] == 2
    assert sp["failures_by_class"] == {
        "goal_occluded": 1, "hand_not_found": 1, "outside_workspace": 1, "off_target": 1
    }
    assert [f["pair"] for f in sp["failures"]] == [2, 3, 4, 5]
    assert "reached the 1 mm stop at cycle 5" in sp["failures"][0]["cause"]
    # final error over the successes only: pairs 0 and 1
    assert sp["final_error_mm"]["median"] == pytest.approx([0.65, 0.08, 0.25])
    assert sp["final_error_mm"]["max"] == pytest.approx([0.9, 0.1, 0.3])
    assert sp["stop_cycles"] == {"median": 6.0, "max": 7}
    assert sp["reached_stop"] == 3 and sp["reached_stop_end_over_mm"] == 1
    so = res["summary"]["online"]  # type: ignore[index]
    assert so["successes"] == 5 and so["failures_by_class"] == {"max_cycles": 1}
    tg = {(t["controller"], t["target"][:7]): t for t in res["targets"]}  # type: ignore[attr-defined]
    paper, online = s10.PAPER.label, s10.ONLINE.label
    # 6 pairs are too few for the first target even at 5/6
    assert not tg[(online, "success")]["pass"] and "(only 6 pairs)" in tg[(online, "success")]["measured"]
    assert not tg[(paper, "final e")]["pass"] and tg[(online, "final e")]["pass"]
    assert not tg[(paper, "no fail")]["pass"] and tg[(online, "no fail")]["pass"]
    assert "1 goal occlusion(s), 1 hand not found" in tg[(paper, "no fail")]["measured"]
    assert not env.targets_met(res)  # type: ignore[arg-type]


def test_targets_pass_on_100_clean_pairs() -> None:
    res = _result()
    pairs = res["pairs"]  # type: ignore[index]
    good = pairs[0]
    res["pairs"] = [dict(good, index=i) for i in range(100)]
    res["config"]["variants"] = res["config"]["variants"][1:]  # type: ignore[index]
    env.summarize_run(res)  # type: ignore[arg-type]
    assert all(t["pass"] for t in res["targets"])  # type: ignore[attr-defined]
    assert env.targets_met(res)  # type: ignore[arg-type]
    # one failure in a hundred still meets 99 %, but not if it is an occlusion
    bad = dict(pairs[3], index=99)
    bad["variants"] = {"online": pairs[3]["variants"]["paper"]}
    res["pairs"][99] = bad  # type: ignore[index]
    env.summarize_run(res)  # type: ignore[arg-type]
    passes = [t["pass"] for t in res["targets"]]  # type: ignore[attr-defined]
    assert passes == [True, True, False]


def test_report_files_from_a_synthetic_result(tmp_path) -> None:
    res = _result()
    docs = tmp_path / "docs"
    paths = env.write_outputs(res, str(tmp_path), str(docs))  # type: ignore[arg-type]
    assert [os.path.basename(p) for p in paths] == ["envelope.json", "envelope.md", "envelope.png"]
    assert all(os.path.getsize(p) > 0 for p in paths)
    assert sorted(os.listdir(docs)) == ["envelope.md", "envelope.png"]
    back = json.loads(open(paths[0]).read())
    assert back["summary"]["paper"]["successes"] == 2
    md = open(paths[1]).read()
    assert "| P-control (paper) | success >= 99% over >= 100 pairs | 2/6 = 33.3% (only 6 pairs) | FAIL |" in md
    assert "| Broyden + adaptive s (approach) | no failure from occlusion of the goal or the hand at the border | 0 goal occlusion(s), 0 hand not found / border | PASS |" in md
    row = next(ln for ln in md.splitlines() if ln.startswith("| P-control (paper) | 2/6"))
    assert "occlusion of the goal (light spot not found): 1" in row
    assert "(0.65, 0.08, 0.25) | (0.90, 0.10, 0.30)" in row
    # the worst pairs: the failures first, each with its cause
    worst = [ln for ln in md.splitlines() if re.match(r"\| P-control \(paper\) \| \d \|", ln)]
    assert [int(ln.split("|")[2]) for ln in worst] == [4, 3, 5, 2, 1]
    assert "hand not found / at the border: hand lost from view" in worst[0]  # no cycle at all
    assert "light spot not found in camera 1" in worst[1] and worst[1].endswith(
        "| (30.00, 2.00, 1.00) |"
    )
    assert "ended more than 1 mm off: reached the 1 mm stop at cycle 5" in worst[3]
    assert worst[3].endswith("| (1.30, 0.00, 0.10) |") and worst[4].split("|")[5].strip() == "ok"
    assert "* disturbance: goal out of view: 1" in md and "pan 24 deg, tilt 1 deg" in md
    assert "![the envelope](envelope.png)" in md
