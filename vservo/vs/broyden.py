"""Broyden's rank-one update of the image Jacobian from observed motion (beyond the paper).

:class:`BroydenConfig` switches it on for a servo task; :func:`broyden_update` is one
cycle's update with its skip and roll-back rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vservo.errors import ConfigError
from vservo.vs.arrays import FloatArray
from vservo.vs.linalg import condition_number

__all__ = ["BroydenConfig", "broyden_update"]


@dataclass(frozen=True)
class BroydenConfig:
    """Broyden rank-one update of the image Jacobian from each cycle's observed motion.

    With ``dS = S_v(t) - S_v(t-1)`` (the motion ``actuate`` reported) and
    ``dQ = Q(t) - Q(t-1)`` (the image motion observed)::

        J <- J + alpha (dQ - J dS) dS^T / (dS^T dS)

    The model Jacobian (``ServoTask.jacobian``) is evaluated once, at the first cycle's
    state; afterwards only these updates change the estimate, so errors of the calibrated M
    (a disturbed head, Section 10) are learned from the data.

    Rules: the update is skipped when ``||dS|| <= min_step`` (state units; image noise
    dominates dQ for tiny motions), and rolled back when the updated J has
    ``cond(J) > max_condition_growth * cond(J_0)`` (J_0 = the model Jacobian) or is non-finite.
    """

    alpha: float = 1.0
    min_step: float = 1e-6
    max_condition_growth: float = 5e4

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha <= 1.0:
            raise ConfigError(f"Broyden alpha must be in (0, 1], got {self.alpha}")
        if not self.min_step >= 0.0:
            raise ConfigError(f"Broyden min_step must be >= 0, got {self.min_step}")
        if not self.max_condition_growth >= 1.0:
            raise ConfigError(
                f"Broyden max_condition_growth must be >= 1, got {self.max_condition_growth}"
            )


def broyden_update(
    cfg: BroydenConfig,
    J: FloatArray,
    cond0: float,
    dS: FloatArray,
    dQ: FloatArray,
) -> tuple[FloatArray, str]:
    """One Broyden step of ``J`` (m, n) from state motion ``dS`` (n,) and image motion ``dQ`` (m,).

    ``cond0`` is cond(J_0) of the model Jacobian, the base of ``cfg.max_condition_growth``.
    Returns the new (or, when skipped or rolled back, the unchanged) J and a note saying
    which it was, for :attr:`CycleRecord.jacobian_note <vservo.vs.records.CycleRecord>`.
    """
    step = float(np.linalg.norm(dS))
    if not step > cfg.min_step:
        return J, f"broyden skipped: |dS| = {step:.3g} <= min_step {cfg.min_step:.3g}"
    J_new = J + cfg.alpha * np.outer(dQ - J @ dS, dS) / (step * step)
    cond = condition_number(J_new) if np.all(np.isfinite(J_new)) else float("inf")
    limit = cfg.max_condition_growth * cond0
    if not cond <= limit:
        return J, f"broyden rolled back: cond {cond:.3g} > {limit:.3g}"
    return J_new, f"broyden updated: cond {cond:.3g}"
