"""Section 10's outputs with goals other than the centre, from a made-up result (no cell):
each trial's goal in the JSON-shaped result, the per-goal table, the target line, the plot."""

from __future__ import annotations

import os
from typing import Any

from vservo.lab import section10 as s10


def _trial(goal: list[float], end: list[float], ok: bool = True) -> dict[str, Any]:
    return {
        "goal_base_m": goal,
        "start_distance_mm": 120.0,
        "success": ok,
        "cause": "" if ok else "goal lost from view: light spot not found in camera 1",
        "stop_cycle": 4 if ok else None,
        "stop_error_mm": [3.0, 1.0, 2.0] if ok else None,
        "end_cycle": 9,
        "end_error_mm": end,
        "overshoot": False,
        "growth": False,
        "cycles": [{"error_mm": [50.0, 20.0, 10.0]}, {"error_mm": end}],
        "wall_s": 1.0,
    }


def _result(trials: list[dict[str, Any]], goal: dict[str, Any]) -> dict[str, Any]:
    return {
        "experiment": "servo",
        "title": "Servo: test",
        "config": {
            "trials": len(trials),
            "seed": 1,
            "camera": "standard",
            "noise_sigma": 0.5,
            "render_samples": 4,
            "variants": [{"name": "custom", "label": "P-control (paper)"}],
            "goal": goal,
            "goal_box_base_m": [[0.47, -0.18, 0.37], [0.63, 0.18, 0.53]],
        },
        "rows": [
            {
                "key": "row",
                "paper": {},
                "spec": {"stop_mm": 4.0},
                "variants": {
                    "custom": {
                        "label": "P-control (paper)",
                        "summary": s10.summarize(trials),
                        "trials": trials,
                    }
                },
            }
        ],
        "wall_s": 12.0,
    }


def test_random_goals_get_a_table_a_target_line_and_a_plot(tmp_path) -> None:
    trials = [
        _trial([0.47, -0.17, 0.38], [0.2, -0.1, 0.3]),
        _trial([0.60, 0.10, 0.50], [-0.4, 0.05, 0.9]),
        _trial([0.55, 0.00, 0.45], [0.3, 0.0, -1.6], ok=False),
    ]
    res = _result(trials, {"base_m": None, "random": True, "margin_m": 0.02})
    md = s10.markdown(res)
    assert "uniform in the working space shrunk by 20 mm (X 0.470..0.630" in md
    assert "| 0 | (470, -170, 380) | 120 | 9 | (0.20, 0.10, 0.30) | yes |" in md
    assert "| 2 | (550, 0, 450) | 120 | 9 | (0.30, 0.00, 1.60) | no: goal lost from view" in md
    # median (0.30, 0.05, 0.90), max (0.40, 0.10, 1.60): the median in Z and the max miss
    assert "over 3 trials, median (0.30, 0.05, 0.90), max (0.40, 0.10, 1.60) mm" in md
    assert (
        "missed: median Z +0.40 mm over, max Z +0.60 mm over, 1 of 3 trials failed (listed"
        " above)." in md
    )
    paths = s10.write_outputs(res, str(tmp_path))
    assert paths[-1].endswith("servo_goals.png") and os.path.getsize(paths[-1]) > 10_000


def test_met_target_and_a_fixed_goal() -> None:
    trials = [_trial([0.47, -0.17, 0.38], [0.2, -0.1, 0.3])] * 3
    md = s10.markdown(
        _result(trials, {"base_m": [0.47, -0.17, 0.38], "random": False, "margin_m": 0.02})
    )
    assert "goal = (0.470, -0.170, 0.380) m (light spot)" in md
    assert "median (0.20, 0.10, 0.30), max (0.20, 0.10, 0.30) mm" in md
    assert "every trial a success) met." in md


def test_a_failure_without_cycles_is_counted_against_the_target() -> None:
    bad = _trial([0.47, -0.17, 0.38], [0.2, -0.1, 0.3], ok=False)
    bad.update(end_cycle=None, end_error_mm=None, cycles=[])
    trials = [_trial([0.47, -0.17, 0.38], [0.2, -0.1, 0.3]), bad]
    md = s10.markdown(_result(trials, {"base_m": None, "random": True, "margin_m": 0.02}))
    assert "over the 1 of 2 trials that measured a cycle" in md
    assert "missed: 1 of 2 trials failed (listed above)." in md
    assert "| 1 | (470, -170, 380) | 120 | - | - | no: goal lost from view" in md


def test_the_centre_goal_keeps_the_paper_layout(tmp_path) -> None:
    trials = [_trial([0.55, 0.0, 0.45], [0.2, -0.1, 0.3])]
    res = _result(trials, {"base_m": None, "random": False, "margin_m": 0.02})
    md = s10.markdown(res)
    assert "goal = working-space centre (light spot)" in md
    assert "final error (dX, dY, dZ)" not in md and "target" not in md
    paths = s10.write_outputs(res, str(tmp_path))
    assert len(paths) == 3 and not os.path.exists(tmp_path / "servo_goals.png")
