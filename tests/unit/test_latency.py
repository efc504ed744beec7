"""The latency budget checker: stage arithmetic, and that it does report a slow stage."""

from __future__ import annotations

from vservo.cell.latency import STAGES, check, get_budget, load_budgets, stage_times_ms


def cycle_stamps(t0: float, ms: dict[str, float]) -> dict[str, float]:
    """Stamps (ns) for one cycle whose stages last ``ms`` (default 1 ms each)."""
    st = {"grab": t0}
    t = t0
    for name, _a, b in STAGES:
        t += ms.get(name, 1.0) * 1e6
        st[b] = t
    return st


def test_stage_times_from_stamps() -> None:
    st = cycle_stamps(1e18, {"motion": 300.0, "feature_extraction": 20.0})
    d = stage_times_ms(st)
    assert abs(d["motion"] - 300.0) < 1e-3 and abs(d["feature_extraction"] - 20.0) < 1e-3
    assert abs(d["cycle"] - (300 + 20 + 7)) < 1e-3
    # capture -> arm_accepted: the seven stages before motion (20 + 6 x 1 ms).
    assert abs(d["perception_to_command"] - 26.0) < 1e-3


def test_budget_files_add_up() -> None:
    b = load_budgets()
    paper = b["paper"].stages_ms
    assert abs(sum(v for k, v in paper.items() if k != "cycle") - paper["cycle"]) < 1e-9
    assert paper["cycle"] == 500
    assert b["video"].stages_ms["perception_to_command"] == 33


def test_checker_reports_a_slowed_stage_over_budget() -> None:
    fast = [stage_times_ms(cycle_stamps(i * 1e9, {})) for i in range(100)]
    slow = [stage_times_ms(cycle_stamps(i * 1e9, {"feature_extraction": 45.0}))
            for i in range(100)]
    video = get_budget("video")
    ok = {r.stage: r for r in check(fast, video)}
    bad = {r.stage: r for r in check(slow, video)}
    assert ok["feature_extraction"].within is True
    assert bad["feature_extraction"].within is False
    assert bad["perception_to_command"].within is False
    assert bad["capture"].within is True
    assert ok["motion"].within is None  # not budgeted in the video profile
