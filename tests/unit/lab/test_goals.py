"""Section 10's goals without a cell: the goal box, a fixed goal's validation and refusal
message, seeded random goals and their start places; the scene model's cameras (no
processes) for the view check, and the CLI's refusal before anything starts."""

from __future__ import annotations

import re

import numpy as np
import pytest
from typer.testing import CliRunner

from vservo.cell import WORKING_SPACE
from vservo.lab import section10 as s10
from vservo.lab.section10 import runner as s10_runner

BOX_TEXT = "X 0.470..0.630, Y -0.180..0.180, Z 0.370..0.530 m"
"""The goal box the margin of 20 mm gives (the working space is 0.45..0.65 x -0.2..0.2 x
0.35..0.55 m)."""


def _row() -> s10.Row:
    return s10.Row("r", 45, s10.Disturbance(), s10.ServoSpec(stop_mm=4.0))


def test_goal_box_is_the_working_space_shrunk_by_the_margin() -> None:
    box = s10.goal_box()
    assert abs(s10.GOAL_MARGIN_M - 0.02) < 1e-12
    np.testing.assert_allclose(box.lo, WORKING_SPACE.lo + 0.02)
    np.testing.assert_allclose(box.hi, WORKING_SPACE.hi - 0.02)
    assert s10.box_text(box) == BOX_TEXT
    np.testing.assert_allclose(s10.goal_box(0.0).lo, WORKING_SPACE.lo)


def test_random_goals_fill_the_box_and_repeat_with_the_seed() -> None:
    g, refused = s10.draw_goals(2000, seed=1)
    box = s10.goal_box()
    assert g.shape == (2000, 3) and refused == 0
    assert np.all(g >= box.lo) and np.all(g <= box.hi)
    # uniform: every coordinate reaches within 5 % of both faces, the mean near the centre
    span = box.hi - box.lo
    assert np.all(g.min(axis=0) < box.lo + 0.05 * span)
    assert np.all(g.max(axis=0) > box.hi - 0.05 * span)
    assert np.all(np.abs(g.mean(axis=0) - WORKING_SPACE.centre_base_m) < 0.05 * span)
    again, _ = s10.draw_goals(2000, seed=1)
    np.testing.assert_array_equal(g, again)
    other, _ = s10.draw_goals(2000, seed=2)
    assert not np.allclose(g, other)
    # the first goals of a run do not depend on how many trials it has
    np.testing.assert_array_equal(s10.draw_goals(5, seed=1)[0], g[:5])


def test_random_goals_redraw_what_the_cameras_would_not_see() -> None:
    def left_half(p: np.ndarray) -> bool:
        return bool(p[1] < 0.0)

    g, refused = s10.draw_goals(50, seed=3, accept=left_half)
    assert np.all(g[:, 1] < 0.0) and refused > 0
    with pytest.raises(s10.Section10Error, match=r"only 0 of 4 random goals .* --camera wide"):
        s10.draw_goals(4, seed=3, accept=lambda p: False)


def test_trial_goals_fixed_centre_and_random() -> None:
    g, _ = s10.trial_goals(s10.GoalSpec(), 3, seed=1)
    np.testing.assert_array_equal(g, np.tile(s10.GOAL_BASE_M, (3, 1)))
    g, _ = s10.trial_goals(s10.GoalSpec(base_m=(0.47, -0.17, 0.38)), 2, seed=1)
    np.testing.assert_allclose(g, [[0.47, -0.17, 0.38]] * 2)
    g, _ = s10.trial_goals(s10.GoalSpec(random=True), 4, seed=7)
    np.testing.assert_array_equal(g, s10.draw_goals(4, seed=7)[0])
    with pytest.raises(s10.Section10Error):
        s10.GoalSpec(random=True).fixed_m()


@pytest.mark.parametrize(
    "goal", [(0.47, -0.18, 0.37), (0.63, 0.18, 0.53), (0.55, 0.0, 0.45), (0.47, -0.17, 0.38)]
)
def test_goals_inside_the_box_are_accepted(goal: tuple[float, float, float]) -> None:
    s10.validate_goal(s10.GoalSpec(base_m=goal))
    s10.validate([_row()], s10.BenchConfig(trials=1, goal=s10.GoalSpec(base_m=goal)))


@pytest.mark.parametrize(
    "goal", [(0.46, 0.0, 0.45), (0.55, 0.19, 0.45), (0.55, 0.0, 0.54), (0.9, 0.0, 0.45)]
)
def test_a_goal_outside_the_box_is_refused_with_the_box(goal: tuple[float, float, float]) -> None:
    cfg = s10.BenchConfig(trials=1, goal=s10.GoalSpec(base_m=goal))
    with pytest.raises(s10.Section10Error) as exc:
        s10.validate([_row()], cfg)
    msg = str(exc.value)
    assert msg.startswith("--goal " + ",".join(f"{v:g}" for v in goal) + " m is outside")
    assert BOX_TEXT in msg and "shrunk by 20 mm" in msg


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        (s10.GoalSpec(base_m=(0.55, 0.0, 0.45), random=True), "exclude each other"),
        (s10.GoalSpec(base_m=(0.55, float("nan"), 0.45)), "three finite numbers"),
        (s10.GoalSpec(margin_m=0.1), r"goal margin must be in \[0, 100\) mm"),
        (s10.GoalSpec(margin_m=-0.01), "goal margin"),
    ],
)
def test_inconsistent_goal_specs_are_refused(spec: s10.GoalSpec, match: str) -> None:
    with pytest.raises(s10.Section10Error, match=match):
        s10.validate_goal(spec)


def test_each_start_is_far_from_its_own_goal_and_one_goal_keeps_the_old_places() -> None:
    goals, _ = s10.draw_goals(40, seed=5)
    starts, refused = s10.start_places(40, 5, [], goals)
    assert refused == 0 and starts.shape == (40, 3)
    d = np.linalg.norm(starts - goals, axis=1)
    assert np.all(d >= s10.MIN_START_DISTANCE_M)
    assert np.all(starts >= WORKING_SPACE.lo) and np.all(starts <= WORKING_SPACE.hi)
    # one goal for all: the same places as the (3,) form, which earlier runs used
    one, _ = s10.start_places(10, 5, [], np.tile(s10.GOAL_BASE_M, (10, 1)))
    np.testing.assert_array_equal(one, s10.start_places(10, 5, [])[0])


def test_preflight_puts_every_random_goal_in_view_of_both_cameras() -> None:
    """On the scene model's true cameras (MuJoCo, no processes): every goal's light spot and
    hand in view; the plan repeats with the seed."""
    cfg = s10.BenchConfig(trials=20, seed=1, camera="standard", goal=s10.GoalSpec(random=True))
    plan = s10.preflight([_row()], cfg)
    assert plan.goals.shape == (20, 3) and plan.starts.shape == (20, 3)
    views = list(plan.views.values())
    assert all(s10.goal_in_view(views, g) for g in plan.goals)
    assert len({tuple(g) for g in plan.goals}) == 20
    again = s10.preflight([_row()], cfg)
    np.testing.assert_array_equal(plan.goals, again.goals)
    np.testing.assert_array_equal(plan.starts, again.starts)
    # a corner region is in view too, and a fixed goal gives every trial the same goal
    corner = s10.BenchConfig(
        trials=3, camera="standard", goal=s10.GoalSpec(base_m=(0.47, -0.17, 0.38))
    )
    p = s10.preflight([_row()], corner)
    np.testing.assert_allclose(p.goals, [[0.47, -0.17, 0.38]] * 3)
    assert p.refused_goals == 0


def test_cli_refuses_a_goal_outside_the_box_before_anything_starts(tmp_path, monkeypatch) -> None:
    from vservo.cli.app import app

    def no_cell(*_a: object, **_k: object) -> None:
        raise AssertionError("a cell was started for a refused goal")

    monkeypatch.setattr(s10_runner, "CellLauncher", no_cell)
    runner = CliRunner()
    for args, match in (
        (["--goal", "0.9,0,0.45"], "--goal 0.9,0,0.45 m is outside the goal box " + BOX_TEXT),
        (["--goal", "0.55,0,0.45", "--random-goals"], "exclude each other"),
        (["--goal", "0.55,0"], "three numbers X,Y,Z"),
    ):
        r = runner.invoke(app, ["experiment", "servo", *args, "--runs", str(tmp_path)])
        out = " ".join(re.sub(r"[│╭╮╰╯─]", " ", r.output).split())
        assert r.exit_code == 2, (args, out)
        assert match in out, (args, out)
    assert not list(tmp_path.iterdir())
