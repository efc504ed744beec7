"""Broyden's Jacobian update against an inaccurate calibration (a rolled head)."""

from __future__ import annotations

import numpy as np

from tests.unit.vs.stereo_head import servo_point, start_at, stereo
from tests.unit.vs.synthetic import CENTRE
from vservo.vs.broyden import BroydenConfig
from vservo.vs.projection import stacked_jacobian

STARTS = [
    np.array(u)
    for u in (
        [0.5, 0.5, 0.5],
        [-0.5, 0.3, -0.4],
        [0.2, -0.5, 0.5],
        [-0.4, -0.4, -0.5],
        [0.5, -0.1, 0.0],
    )
]


def test_perturbed_camera_still_converges_without_broyden() -> None:
    """Section 10's claim: servoing balances out an inaccurate calibration."""
    for u in STARTS:
        res, hand = servo_point(
            start_at(u), model=stereo(), true=stereo(roll_deg=10.0), s=0.5, eta=1e-4, max_cycles=100
        )
        assert res.converged
        assert np.linalg.norm(hand.P - CENTRE) < 1e-5


def test_broyden_recovers_from_rotated_camera_faster() -> None:
    model, true = stereo(), stereo(roll_deg=10.0)
    for u in STARTS:
        plain, _ = servo_point(start_at(u), model=model, true=true, s=1.0, eta=1e-4, max_cycles=100)
        broyden, hand = servo_point(
            start_at(u),
            model=model,
            true=true,
            s=1.0,
            eta=1e-4,
            max_cycles=100,
            broyden=BroydenConfig(),
        )
        assert plain.converged and broyden.converged
        assert broyden.n_actuations < plain.n_actuations
        assert np.linalg.norm(hand.P - CENTRE) < 1e-5
        notes = [c.jacobian_note for c in broyden.cycles]
        assert notes[0] == "" and all(n.startswith("broyden") for n in notes[1:])
        assert broyden.jacobian is not None and broyden.jacobian.shape == (4, 3)
    # The learned Jacobian moved towards the true one along the directions travelled.
    assert broyden.jacobian is not None
    J_model = stacked_jacobian(model, CENTRE)
    J_true = stacked_jacobian(true, CENTRE)
    assert np.linalg.norm(broyden.jacobian - J_true) < np.linalg.norm(J_model - J_true)


def test_broyden_skip_and_rollback_rules() -> None:
    model, true = stereo(), stereo(roll_deg=10.0)
    start = start_at(np.array([0.5, 0.5, 0.5]))
    skipped, _ = servo_point(
        start,
        model=model,
        true=true,
        s=1.0,
        eta=1e-4,
        max_cycles=100,
        broyden=BroydenConfig(min_step=10.0),
    )
    assert all("skipped" in c.jacobian_note for c in skipped.cycles[1:])
    # With growth limit 1 every update that raises cond(J) is refused.
    strict, _ = servo_point(
        start,
        model=model,
        true=true,
        s=1.0,
        eta=1e-4,
        max_cycles=100,
        broyden=BroydenConfig(max_condition_growth=1.0),
    )
    notes = [c.jacobian_note for c in strict.cycles[1:]]
    assert all("rolled back" in n or "updated" in n for n in notes)
    assert any("rolled back" in n for n in notes)
    assert strict.converged
