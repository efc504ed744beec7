"""The paper's Tables 1-3 (its figures) and the rows that reproduce them."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from vservo.lab.section10.config import Disturbance, Row, ServoSpec

__all__ = [
    "PAPER_LOOK_AND_MOVE",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "TABLES",
    "table1_rows",
    "table2_rows",
    "table3_rows",
]


PAPER_TABLE1: dict[int, tuple[float, float, float]] = {
    225: (0.70, 0.09, 0.40),
    45: (0.10, 0.20, 0.03),
    8: (1.30, 0.30, 0.50),
}
"""Samples -> final positioning error (dX, dY, dZ) mm after 11 cycles at s = 0.5."""

PAPER_TABLE2: dict[float, tuple[int, tuple[float, float, float], bool]] = {
    0.5: (11, (0.10, 0.20, 0.03), False),
    0.7: (8, (0.50, 0.70, 0.40), False),
    1.0: (3, (2.00, 0.10, 1.40), True),
}
"""s -> (cycles until < 2 mm, error mm, oversteering)."""

PAPER_TABLE3: list[tuple[tuple[float, float, float], int, tuple[float, float, float]]] = [
    ((5.0, 0.0, 0.0), 9, (2.50, 1.80, 2.80)),
    ((10.0, 0.0, 0.0), 11, (0.70, 0.20, 1.00)),
    ((10.0, 5.0, 0.0), 20, (0.80, 0.30, 1.30)),
    ((0.0, 0.0, -5.75), 20, (2.00, 0.10, 2.80)),
    ((10.0, 5.0, -5.75), 20, (2.00, 0.08, 3.00)),
    ((25.0, 5.0, -5.75), 22, (1.30, 0.50, 3.20)),
]
"""((pan deg, tilt deg, focal change mm), cycles until < 4 mm, error mm)."""

PAPER_LOOK_AND_MOVE: dict[int, tuple[float, float, float]] = {4: (3.0, 159.0, 91.0)}
"""Table 3 row index -> the look-and-move error (mm) the paper gives (fifth row only)."""


def table1_rows(
    samples: Sequence[int] = (225, 45, 8), s: float = 0.5, cycles: int = 11
) -> list[Row]:
    return [
        Row(
            key=f"{n} samples",
            samples=n,
            disturbance=Disturbance(),
            spec=ServoSpec(s=s, fixed_cycles=cycles, max_cycles=cycles),
            paper={"error_mm": PAPER_TABLE1.get(n)},
        )
        for n in samples
    ]


def table2_rows(
    factors: Sequence[float] = (0.5, 0.7, 1.0),
    samples: int = 45,
    stop_mm: float = 2.0,
    eta: float = 0.1,
    max_cycles: int = 40,
    eta_mm: float = 0.15,
) -> list[Row]:
    rows = []
    for s in factors:
        p = PAPER_TABLE2.get(round(s, 2))
        rows.append(
            Row(
                key=f"s = {s:.2f}",
                samples=samples,
                disturbance=Disturbance(),
                spec=ServoSpec(s=s, eta=eta, eta_mm=eta_mm, max_cycles=max_cycles, stop_mm=stop_mm),
                paper=({"cycles": p[0], "error_mm": p[1], "oversteering": p[2]} if p else {}),
            )
        )
    return rows


def table3_rows(
    s: float = 0.5,
    samples: int = 45,
    stop_mm: float = 4.0,
    eta: float = 0.1,
    max_cycles: int = 60,
    eta_mm: float = 0.15,
) -> list[Row]:
    rows = []
    for i, ((pan, tilt, df), cyc, e) in enumerate(PAPER_TABLE3):
        paper: dict[str, Any] = {"cycles": cyc, "error_mm": e}
        if i in PAPER_LOOK_AND_MOVE:
            paper["look_and_move_mm"] = PAPER_LOOK_AND_MOVE[i]
        rows.append(
            Row(
                key=f"pan {pan:g}, tilt {tilt:g}, focal {df:+g}",
                samples=samples,
                disturbance=Disturbance(pan, tilt, df),
                spec=ServoSpec(s=s, eta=eta, eta_mm=eta_mm, max_cycles=max_cycles, stop_mm=stop_mm),
                paper=paper,
            )
        )
    return rows


TABLES: dict[str, tuple[str, Callable[..., list[Row]]]] = {
    "table1": ("Table 1: calibrations with 225, 45, 8 samples; s = 0.5, 11 cycles", table1_rows),
    "table2": ("Table 2: servo factor s; cycles until < 2 mm in each coordinate", table2_rows),
    "table3": ("Table 3: head disturbed after calibration; s = 0.5, until < 4 mm", table3_rows),
}
