"""Servo factors that depend on the image error ``x = ||Q* - Q||`` (beyond the paper).

The paper's eq. (10) uses a constant factor s. :class:`AdaptiveGain` (ViSP's law) is small
far from the goal and large near it; :class:`ApproachGain` is the other way round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vservo.errors import ConfigError

__all__ = ["AdaptiveGain", "ApproachGain"]


@dataclass(frozen=True)
class AdaptiveGain:
    """ViSP's adaptive servo factor ``lambda(x) = (l0 - linf) exp(-l0' x / (l0 - linf)) + linf``.

    ``x = ||Q* - Q||``; lambda(0) = ``gain_at_zero`` (l0), lambda(inf) = ``gain_at_infinity``
    (linf), and the slope at 0 is ``-slope_at_zero`` (l0'). A large gain near the goal and a
    small one far away keeps big first steps (where the linearisation is poor) from
    overshooting while still finishing quickly. The result is clipped to ``max_gain``.
    """

    gain_at_zero: float
    gain_at_infinity: float
    slope_at_zero: float
    max_gain: float = 1.0

    def __post_init__(self) -> None:
        vals = (self.gain_at_zero, self.gain_at_infinity, self.slope_at_zero, self.max_gain)
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"adaptive gain parameters must be finite, got {vals}")
        if not (self.gain_at_zero > 0.0 and self.gain_at_infinity > 0.0):
            raise ConfigError("adaptive gain: gain_at_zero and gain_at_infinity must be > 0")
        if self.gain_at_zero < self.gain_at_infinity:
            raise ConfigError(
                "adaptive gain: gain_at_zero must be >= gain_at_infinity "
                f"({self.gain_at_zero} < {self.gain_at_infinity}); the law is decreasing"
            )
        if self.slope_at_zero < 0.0:
            raise ConfigError("adaptive gain: slope_at_zero must be >= 0")
        if not self.max_gain > 0.0:
            raise ConfigError("adaptive gain: max_gain must be > 0")

    def __call__(self, x: float) -> float:
        a = self.gain_at_zero - self.gain_at_infinity
        lam = (
            self.gain_at_zero
            if a == 0.0
            else a * math.exp(-self.slope_at_zero * x / a) + self.gain_at_infinity
        )
        return min(lam, self.max_gain)


@dataclass(frozen=True)
class ApproachGain(AdaptiveGain):
    """The servo factor the other way round: ``gain_at_infinity`` far from the goal, falling
    to ``gain_at_zero`` near it, ``lambda(x) = g_inf - (g_inf - g_0) exp(-l0' x / (g_inf -
    g_0))`` (``l0'`` = ``slope_at_zero``, the rise at x = 0).

    Far away big steps save cycles (the Broyden update corrects the Jacobian after the first
    of them); near the goal a small factor averages the detection noise over cycles, where a
    large one passes it on to the hand almost entirely.
    """

    def __post_init__(self) -> None:
        vals = (self.gain_at_zero, self.gain_at_infinity, self.slope_at_zero, self.max_gain)
        if not all(math.isfinite(v) for v in vals):
            raise ConfigError(f"approach gain parameters must be finite, got {vals}")
        if not 0.0 < self.gain_at_zero <= self.gain_at_infinity:
            raise ConfigError("approach gain: need 0 < gain_at_zero <= gain_at_infinity")
        if self.slope_at_zero < 0.0 or not self.max_gain > 0.0:
            raise ConfigError("approach gain: slope_at_zero >= 0 and max_gain > 0")

    def __call__(self, x: float) -> float:
        a = self.gain_at_infinity - self.gain_at_zero
        lam = (
            self.gain_at_zero
            if a == 0.0
            else (self.gain_at_infinity - a * math.exp(-self.slope_at_zero * x / a))
        )
        return min(lam, self.max_gain)
