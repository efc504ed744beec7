"""The servo's options beyond the paper, from job parameters (all off by default).

``broyden``: Broyden's rank-one update of the stacked Jacobian from each cycle's motion
(``broyden_alpha``; ``broyden_min_step_m``, 2 mm: smaller motions are not learned from,
since near the goal detection noise and bias are a large part of their image motion;
``broyden_max_condition_growth``: the conditioning guard).

``adaptive``: an adaptive servo factor, ``s`` at one end and ``adaptive_gain`` (0.9) at
the other, halfway at ``adaptive_half_px`` of ``||Q* - Q||``. ``adaptive_law`` = ``visp``
(ViSP's law, :class:`~vservo.vs.AdaptiveGain`: ``s`` far from the goal, where the start
place's Jacobian is the poorest model of the path, rising to 0.9 near it) or ``approach``
(:class:`~vservo.vs.ApproachGain`: 0.9 far, falling to ``s`` near the goal).
"""

from __future__ import annotations

import math

from services.controller.jobs.params import Params, bool_param, choice_param, float_param
from vservo.vs import AdaptiveGain, ApproachGain, BroydenConfig

__all__ = ["ADAPTIVE_LAWS", "servo_options"]

ADAPTIVE_LAWS = ("visp", "approach")


def servo_options(params: Params, s: float) -> tuple[BroydenConfig | None, AdaptiveGain | None]:
    """(Broyden settings or None, adaptive servo factor or None) for servo factor ``s``."""
    broyden = None
    if bool_param(params, "broyden", False):
        broyden = BroydenConfig(
            alpha=float_param(params, "broyden_alpha", 1.0, 0.01, 1.0),
            min_step=float_param(params, "broyden_min_step_m", 2e-3, 0.0, 0.05),
            max_condition_growth=float_param(
                params, "broyden_max_condition_growth", 100.0, 1.0, 1e6
            ),
        )
    adaptive: AdaptiveGain | None = None
    if bool_param(params, "adaptive", False):
        law = choice_param(params, "adaptive_law", "visp", ADAPTIVE_LAWS)
        other = max(s, float_param(params, "adaptive_gain", 0.9, 0.01, 2.0))
        half = float_param(params, "adaptive_half_px", 15.0, 0.1, 1000.0)
        # Halfway between the two factors at x = half: exp(-slope x / |a|) = 1/2.
        slope = (other - s) * math.log(2.0) / half
        if law == "visp":
            adaptive = AdaptiveGain(
                gain_at_zero=other, gain_at_infinity=s, slope_at_zero=slope, max_gain=other
            )
        else:
            adaptive = ApproachGain(
                gain_at_zero=s, gain_at_infinity=other, slope_at_zero=slope, max_gain=other
            )
    return broyden, adaptive
