"""One servo task: its dimensions, gains, stop rule and Jacobian (paper Section 3).

A :class:`ServoTask` is what :func:`run_servo <vservo.vs.loop.run_servo>` runs; its
:meth:`ServoTask.control` is f_ct of eq. (2), i.e. eq. (10) with the task's pseudo-inverse
Jacobian at the current state. The factories in :mod:`vservo.vs.tasks` build the paper's
tasks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vservo.errors import ConfigError, ServoError, SingularJacobianError
from vservo.vs.arrays import FloatArray
from vservo.vs.broyden import BroydenConfig
from vservo.vs.gains import AdaptiveGain
from vservo.vs.law import TransitionFn, control_law, transition_add
from vservo.vs.linalg import DEFAULT_MAX_CONDITION, pinv

__all__ = ["JacobianFn", "ServoTask", "StateVector"]


#: S_v of eq. (1): the servoed state (n,), e.g. the hand point (X, Y, Z) [m].
StateVector = FloatArray

#: State -> (m, n) Jacobian, or state -> (n, m) pseudo-inverse.
JacobianFn = Callable[[FloatArray], FloatArray]


@dataclass(frozen=True)
class ServoTask:
    """Description of one servo task for :func:`run_servo`.

    Attributes:
        name: shown in reasons and logs.
        dim_q: m, length of Q and Q*.
        dim_c: n, length of C (and of S_v with the default transition / Broyden).
        s: servoing factor of eq. (10) (ignored when ``adaptive_gain`` is set).
        eta: stop threshold on ``||Q* - Q||`` in units of Q.
        max_cycles: most actuations; one more measurement judges the result.
        jacobian: S_v -> (m, n) image Jacobian; its pseudo-inverse is taken by
            :func:`vservo.vs.pinv` (eq. 12, or the inverse when square).
        jacobian_pinv: S_v -> (n, m) pseudo-inverse, used directly if given (and Broyden off).
        q_star: default Q* (m,) for measurements that do not carry one (e.g. image centre).
        transition: f_ts of eq. (1); applied only when ``run_servo`` gets ``actuate=None``.
        max_condition: cond(J) guard passed to ``pinv``.
        adaptive_gain: optional ViSP-style lambda(||Q* - Q||) replacing ``s``.
        broyden: optional Broyden update of the Jacobian (needs ``jacobian``).
        divergence_ratio: if set, stop (status DIVERGED) once ``||Q* - Q||`` exceeds this
            multiple of the first cycle's error.
    """

    name: str
    dim_q: int
    dim_c: int
    s: float = 0.5
    eta: float = 1.0
    max_cycles: int = 50
    jacobian: JacobianFn | None = None
    jacobian_pinv: JacobianFn | None = None
    q_star: FloatArray | None = None
    transition: TransitionFn = transition_add
    max_condition: float = DEFAULT_MAX_CONDITION
    adaptive_gain: AdaptiveGain | None = None
    broyden: BroydenConfig | None = None
    divergence_ratio: float | None = None

    def __post_init__(self) -> None:
        where = f"servo task {self.name!r}"
        if self.dim_q < 1 or self.dim_c < 1:
            raise ConfigError(f"{where}: dim_q and dim_c must be >= 1")
        if not (math.isfinite(self.s) and self.s > 0.0):
            raise ConfigError(f"{where}: servoing factor s must be finite and > 0, got {self.s}")
        if not (math.isfinite(self.eta) and self.eta >= 0.0):
            raise ConfigError(f"{where}: eta must be finite and >= 0, got {self.eta}")
        if self.max_cycles < 0:
            raise ConfigError(f"{where}: max_cycles must be >= 0, got {self.max_cycles}")
        if self.jacobian is None and self.jacobian_pinv is None:
            raise ConfigError(f"{where}: give jacobian or jacobian_pinv")
        if self.broyden is not None and self.jacobian is None:
            raise ConfigError(f"{where}: the Broyden update needs jacobian (not only its pinv)")
        if self.q_star is not None:
            qs = np.array(self.q_star, dtype=np.float64).reshape(-1)
            if qs.shape != (self.dim_q,) or not np.all(np.isfinite(qs)):
                raise ConfigError(f"{where}: q_star must be a finite ({self.dim_q},) vector")
            qs.flags.writeable = False
            object.__setattr__(self, "q_star", qs)
        if not self.max_condition >= 1.0:
            raise ConfigError(f"{where}: max_condition must be >= 1")
        if self.divergence_ratio is not None and not self.divergence_ratio > 1.0:
            raise ConfigError(f"{where}: divergence_ratio must be > 1")

    def gain(self, error_norm: float) -> float:
        """Servoing factor for the current ``||Q* - Q||``."""
        return self.s if self.adaptive_gain is None else self.adaptive_gain(error_norm)

    def model_jacobian(self, state: FloatArray) -> FloatArray:
        """(m, n) model Jacobian at ``state`` (needs ``jacobian``)."""
        if self.jacobian is None:
            raise ConfigError(f"servo task {self.name!r} has no jacobian, only jacobian_pinv")
        J = np.asarray(self.jacobian(state), dtype=np.float64)
        if J.shape != (self.dim_q, self.dim_c):
            raise ServoError(
                f"servo task {self.name!r}: jacobian returned shape {J.shape}, "
                f"expected ({self.dim_q}, {self.dim_c})"
            )
        return J

    def pinv_at(self, state: FloatArray) -> FloatArray:
        """(n, m) pseudo-inverse Jacobian at ``state``; raises SingularJacobianError."""
        if self.jacobian_pinv is not None:
            Jp = np.asarray(self.jacobian_pinv(state), dtype=np.float64)
            if Jp.shape != (self.dim_c, self.dim_q):
                raise ServoError(
                    f"servo task {self.name!r}: jacobian_pinv returned shape {Jp.shape}, "
                    f"expected ({self.dim_c}, {self.dim_q})"
                )
            if not np.all(np.isfinite(Jp)):
                raise SingularJacobianError(
                    f"servo task {self.name!r}: pseudo-inverse Jacobian is non-finite"
                )
            return Jp
        return pinv(self.model_jacobian(state), max_condition=self.max_condition)

    def control(
        self, state: FloatArray, q: FloatArray, q_star: FloatArray, *, gain: float | None = None
    ) -> FloatArray:
        """f_ct of eq. (2): eq. (10) with this task's J^+ at ``state``; (n,)."""
        e = float(np.linalg.norm(np.asarray(q_star) - np.asarray(q)))
        g = self.gain(e) if gain is None else gain
        return control_law(self.pinv_at(state), q, q_star, g, self.eta)
