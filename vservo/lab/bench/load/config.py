"""What one ``vservo bench load`` run is asked to do, and what it must hold.

:class:`LoadOptions` carries the command's options (defaults resolved by mode, checked before
anything starts), :class:`LoadConfig` one configuration of N cells, K viewers, F fps,
:class:`LoadBudget` the paper profile's p99 budget, :class:`LoadProgress` the callbacks through
which a run reports while it goes (the command line draws them; the default draws nothing).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

from vservo.errors import ConfigError, VservoError

__all__ = [
    "CAL_TIMEOUT_S",
    "DEFAULT_CYCLE_BUDGET_MS",
    "DEFAULT_MOTION_BUDGET_MS",
    "FLAT_SLOPE_MB_MIN",
    "JOB_TIMEOUT_S",
    "START_OFFSETS_M",
    "SWEEP_CELLS",
    "SWEEP_FPS",
    "WARMUP_FRACTION",
    "WARMUP_MAX_S",
    "LoadBudget",
    "LoadConfig",
    "LoadOptions",
    "LoadProgress",
    "NullProgress",
    "validate",
]

SWEEP_CELLS = (1, 2, 3)
SWEEP_FPS = (5.0, 10.0, 20.0)
DEFAULT_CYCLE_BUDGET_MS = 500.0
DEFAULT_MOTION_BUDGET_MS = 300.0
"""The paper profile's cycle and motion budgets, used when ``vservo/cell/budgets.toml`` cannot
be read."""
START_OFFSETS_M = ((0.06, -0.12, 0.05), (-0.06, 0.12, -0.05))
"""Start places of the servo relative to the light spot, alternated job by job (both
inside the working space when the spot is at its centre)."""
JOB_TIMEOUT_S = 90.0
CAL_TIMEOUT_S = 300.0
WARMUP_FRACTION = 0.2
WARMUP_MAX_S = 60.0
"""RSS slopes are fitted after the warm-up (imports, first allocations, caches)."""
FLAT_SLOPE_MB_MIN = 1.0
"""A process counts as flat when its RSS grows by less than this after the warm-up."""


@dataclass(frozen=True)
class LoadConfig:
    """One configuration: ``cells`` cells on one router, ``viewers`` extra sessions per
    stereo stream, ``fps`` frames per second, loaded for ``duration_s``, processes sampled
    every ``sample_s``."""

    cells: int
    viewers: int
    fps: float
    duration_s: float
    sample_s: float


def validate(cells: int, viewers: int, fps: float, duration_s: float, sample_s: float) -> None:
    """Refuse bad flags before anything starts (:class:`ConfigError` naming the flag)."""
    if not 1 <= cells <= 8:
        raise ConfigError(f"--cells must be 1..8 (each cell is 6 processes), got {cells}")
    if not 0 <= viewers <= 32:
        raise ConfigError(f"--viewers must be 0..32, got {viewers}")
    if not (math.isfinite(fps) and 0 < fps <= 60):
        raise ConfigError(f"--fps must be in (0, 60], got {fps}")
    if not (math.isfinite(duration_s) and 5 <= duration_s <= 86400):
        raise ConfigError(f"--duration-s must be in [5, 86400], got {duration_s}")
    if not (math.isfinite(sample_s) and 0.2 <= sample_s <= 60):
        raise ConfigError(f"--sample-s must be in [0.2, 60], got {sample_s}")


@dataclass(frozen=True)
class LoadOptions:
    """The options of ``vservo bench load``; ``None`` durations take the mode's default
    (load 60 s, soak 600 s, sweep 45 s per configuration; sampling 1 s, soak 5 s)."""

    cells: int = 1
    viewers: int = 2
    fps: float = 10.0
    duration_s: float | None = None
    soak: bool = False
    sweep: bool = False
    sample_s: float | None = None
    time_budget_s: float = 1800.0
    runs: str = "runs"

    @property
    def load_s(self) -> float:
        """The load time per configuration, the mode's default where none was given."""
        if self.duration_s is not None:
            return self.duration_s
        return 600.0 if self.soak else 45.0 if self.sweep else 60.0

    @property
    def sample_period_s(self) -> float:
        """The CPU/RSS sampling period, the mode's default where none was given."""
        if self.sample_s is not None:
            return self.sample_s
        return 5.0 if self.soak else 1.0

    def check(self) -> None:
        """Refuse contradictory or out-of-range options (:class:`ConfigError`)."""
        if self.soak and self.sweep:
            raise ConfigError("--soak and --sweep are separate runs: choose one")
        validate(self.cells, self.viewers, self.fps, self.load_s, self.sample_period_s)
        if self.sweep and not 60 <= self.time_budget_s <= 86400:
            raise ConfigError(
                f"--time-budget-s must be in [60, 86400], got {self.time_budget_s}"
            )

    def config(self) -> LoadConfig:
        """The one configuration of a load or soak run."""
        return LoadConfig(self.cells, self.viewers, self.fps, self.load_s, self.sample_period_s)


@dataclass(frozen=True)
class LoadBudget:
    """What a load must hold, at p99, from the paper profile of ``vservo/cell/budgets.toml``.

    ``cycle_ms``: the whole servo cycle (0.5 s). ``overhead_ms``: the cycle without the
    motion (cycle - motion budget): what perception, the bus and the processes may cost.
    The motion alone (minimum-jerk moves, the first, largest step of each job) can exceed
    its share whatever the load, so the second criterion is the one that load decides.
    """

    cycle_ms: float = DEFAULT_CYCLE_BUDGET_MS
    motion_ms: float = DEFAULT_MOTION_BUDGET_MS

    @property
    def overhead_ms(self) -> float:
        return self.cycle_ms - self.motion_ms

    @classmethod
    def paper(cls) -> LoadBudget:
        try:
            from vservo.cell.latency import get_budget

            st = get_budget("paper").stages_ms
        except (ImportError, VservoError):
            return cls()
        return cls(
            float(st.get("cycle", DEFAULT_CYCLE_BUDGET_MS)),
            float(st.get("motion", DEFAULT_MOTION_BUDGET_MS)),
        )

    def as_json(self) -> dict[str, float]:
        """The two criteria as written into a report (``budget_ms``)."""
        return {"cycle": self.cycle_ms, "cycle_minus_motion": self.overhead_ms}


class LoadProgress(Protocol):
    """How a load run reports while it goes; every ``label`` names the configuration."""

    def status(self, text: str | None) -> None:
        """A phase under way (``text``), its new state, or ``None`` when it is over."""

    def failed(self, label: str, error: str) -> None:
        """A configuration could not run to its end; ``error`` says why."""

    def config_done(self, label: str, result: dict[str, Any]) -> None:
        """A configuration of a sweep ran (its result, verdict and ``wall_s`` included)."""


class NullProgress:
    """Reports nothing."""

    def status(self, text: str | None) -> None:
        pass

    def failed(self, label: str, error: str) -> None:
        pass

    def config_done(self, label: str, result: dict[str, Any]) -> None:
        pass
