"""The hole for a peg: nearest descriptor, its distances and margin, refusal when unclear.

Section 7: "Based on euclidean metric one determines the hole whose shape is most similar to
the shape of the peg." Here the nearest hole is only returned when it is clearly nearest:
the margin (second-nearest distance minus the nearest) must reach ``min_margin`` and the
relative margin (margin / second-nearest distance, in [0, 1]) ``min_relative_margin``;
otherwise :class:`~vservo.vision.errors.NoMatchError` names the two candidates.

Scale: the AR descriptor is scale-free (radii over their mean), so a peg seen close up in
the inspection view and a hole seen from afar compare directly. Two holes of the same shape
and different sizes (the board's two circles) then have the same descriptor and every peg
is refused between them; where the metric size is known (the image scale in m per pixel
from the calibration), :func:`sized_features` appends a log-size term that tells them apart.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from vservo.vision.ar_shape import ArShape
from vservo.vision.errors import NoMatchError, VisionError
from vservo.vs.arrays import FloatArray, frozen

__all__ = ["HOLE_SIZE_WEIGHT", "SIZE_WEIGHT", "SOLE_MAX_DISTANCE", "Candidate", "HoleMatch",
           "choose_hole", "nearest_hole", "sized_features"]  # fmt: skip

SIZE_WEIGHT = 1.0
"""Weight of log10(mean radius in m) in :func:`sized_features`: a 20 % larger radius adds
0.08, less than the AR distance between the cell's two rectangles (aspect 1.45 and 1.6:
0.12; a square is 1.0 from either). Kept
low because a peg is smaller than its hole by its clearance (the cell's by 10-25 %): the
term should split holes that differ in size only, not outweigh the shape."""

Features = ArShape | npt.ArrayLike


@dataclass(frozen=True)
class Candidate:
    """One hole and its descriptor distance from the peg."""

    name: str
    distance: float


@dataclass(frozen=True)
class HoleMatch:
    """The chosen hole and how clearly it was chosen."""

    hole: str
    distance: float
    runner_up: str
    runner_up_distance: float
    margin: float
    """runner_up_distance - distance."""
    relative_margin: float
    """margin / runner_up_distance, in [0, 1] (1: the peg's descriptor equals the hole's)."""
    candidates: tuple[Candidate, ...]
    """Every hole, nearest first."""


def _vector(f: Features, what: str) -> FloatArray:
    v = np.asarray(f.features if isinstance(f, ArShape) else f, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(v)):
        raise VisionError(f"the descriptor of {what} is not finite: {v}")
    return v


def sized_features(shape: ArShape, m_per_px: float, weight: float = SIZE_WEIGHT) -> FloatArray:
    """(p + 3,) the AR features with ``weight * log10(mean radius [m])`` appended, for an
    image of scale ``m_per_px`` at the region's depth."""
    if not (math.isfinite(m_per_px) and m_per_px > 0.0):
        raise VisionError(f"the image scale must be a positive number of m per px, got {m_per_px}")
    size = weight * math.log10(shape.mean_radius_px * m_per_px)
    return frozen(np.concatenate([shape.features, [size]]))


def nearest_hole(
    peg: Features,
    holes: Mapping[str, Features],
    min_margin: float = 0.0,
    min_relative_margin: float = 0.0,
) -> HoleMatch:
    """The hole whose descriptor is nearest (Euclidean) to the peg's, given as
    :class:`ArShape` or plain feature vectors (n,) of the same length (Hu vectors too).

    Raises NoMatchError when the margin or the relative margin falls short, VisionError for
    fewer than two holes or vectors of different lengths."""
    if len(holes) < 2:
        raise VisionError(
            f"a margin needs at least two holes to compare, got {len(holes)}: {list(holes)}"
        )
    p = _vector(peg, "the peg")
    cands: list[Candidate] = []
    for name, h in holes.items():
        v = _vector(h, f"hole {name!r}")
        if v.shape != p.shape:
            raise VisionError(
                f"hole {name!r} has {v.size} features, the peg {p.size}; describe all with "
                "the same method and parameters"
            )
        cands.append(Candidate(name, float(np.linalg.norm(v - p))))
    cands.sort(key=lambda c: c.distance)
    best, second = cands[0], cands[1]
    margin = second.distance - best.distance
    relative = margin / second.distance if second.distance > 0.0 else 0.0
    if margin < min_margin or relative < min_relative_margin:
        raise NoMatchError(
            best.name, second.name, margin, min_margin,
            detail=f"relative margin {relative:.3f}, needed {min_relative_margin:.3f}",
        )  # fmt: skip
    return HoleMatch(
        hole=best.name,
        distance=best.distance,
        runner_up=second.name,
        runner_up_distance=second.distance,
        margin=margin,
        relative_margin=relative,
        candidates=tuple(cands),
    )


def _fits(peg_radius_m: float, peg_extent_m: Sequence[float] | None,
          hole: Mapping[str, Any]) -> bool:  # fmt: skip
    """Whether the peg can go into the hole: its minimum-area rectangle's sides each
    shorter than the hole's (where both are known), else its mean radius smaller."""
    ext = hole.get("extent_m")
    if peg_extent_m is not None and ext is not None and min(ext) > 0.0:
        p = sorted((float(v) for v in peg_extent_m), reverse=True)
        h = sorted((float(v) for v in ext), reverse=True)
        return p[0] < h[0] and p[1] < h[1]
    return float(hole["mean_radius_m"]) > peg_radius_m


HOLE_SIZE_WEIGHT = 2.5
"""The size term's weight in :func:`choose_hole`. Measured on the inspection experiment's 25
viewed pegs (seed 1, the records re-scored offline): at 1.0 (``SIZE_WEIGHT``) two small
cylinders were refused between the two circles (margins 0.01-0.03: a real face's shape
noise, 0.3-0.5, drowns a size difference of 0.09); 2.0-3.0 chose all 25 right with the
smallest margin 0.065-0.112; 4.0 refused 8 (the pegs' 10-25 % clearance then outweighs the
shape). To be confirmed on another seed."""
SOLE_MAX_DISTANCE = 0.35
"""When the peg fits one hole only, that hole is taken if its distance is at most this
(the cell's correct matches measure 0.1-0.5, a hexagon against the triangle 1.36, a
square against it 0.66, on masks smoothed alike): no runner-up, so no margin to ask for."""


def choose_hole(peg_features: Sequence[float], peg_radius_m: float,
                holes: Sequence[Mapping[str, Any]], min_margin: float,
                weight: float = HOLE_SIZE_WEIGHT, peg_extent_m: Sequence[float] | None = None,
                sole_max_distance: float = SOLE_MAX_DISTANCE) -> dict[str, Any]:  # fmt: skip
    """The hole for a peg among the board's: ``holes`` as measured (each with ``index``,
    ``features``, ``mean_radius_m``, ``centre_plate_m``, optionally ``extent_m``). A hole
    the peg cannot go into is left out (listed in ``too_small``: the peg's extents, its
    minimum-area rectangle's sides, must each be shorter than the hole's; without extents
    its mean radius smaller); among the rest the nearest by the AR features plus
    ``weight * log10(mean radius)`` (the peg's metric size from the fingers' width, the
    holes' from the rectified board view).

    Returns the match as a record: ``hole`` (index), ``centre_plate_m``, ``distance``,
    ``margin``, ``relative_margin``, ``runner_up``, ``candidates`` [(index, distance)],
    ``too_small``. NoMatchError below ``min_margin``; VisionError when fewer than two holes
    could take the peg, except that a sole hole the peg fits is taken when its distance is
    at most ``sole_max_distance`` (then ``margin`` and ``runner_up`` are None)."""
    if not (math.isfinite(peg_radius_m) and peg_radius_m > 0.0):
        raise VisionError(f"the peg's size must be a positive number of m, got {peg_radius_m}")
    peg = np.concatenate([np.asarray(peg_features, float), [weight * math.log10(peg_radius_m)]])
    fits: dict[str, FloatArray] = {}
    small: list[int] = []
    by_name: dict[str, Mapping[str, Any]] = {}
    for h in holes:
        r = float(h["mean_radius_m"])
        if not _fits(peg_radius_m, peg_extent_m, h):
            small.append(int(h["index"]))
            continue
        name = str(h["index"])
        by_name[name] = h
        fits[name] = np.concatenate([np.asarray(h["features"], float), [weight * math.log10(r)]])
    if len(fits) == 1:
        (name, v), = fits.items()
        d = float(np.linalg.norm(v - peg))
        best = by_name[name]
        if d <= sole_max_distance:
            return {"hole": int(best["index"]),
                    "centre_plate_m": [float(x) for x in best["centre_plate_m"]],
                    "distance": round(d, 5), "runner_up": None, "runner_up_distance": None,
                    "margin": None, "relative_margin": None,
                    "candidates": [[int(best["index"]), round(d, 5)]], "too_small": small}
        raise VisionError(
            f"no hole matches clearly: the only hole the peg fits ({name}) is {d:.3f} from "
            f"it, a match is at most {sole_max_distance:.3f} (the others are smaller than the "
            "peg): refused, not guessed"
        )
    if len(fits) < 2:
        raise VisionError(
            f"only {len(fits)} of {len(holes)} holes are larger than the peg (mean radius "
            f"{1e3 * peg_radius_m:.1f} mm"
            + (f", extents {1e3 * max(peg_extent_m):.1f} x {1e3 * min(peg_extent_m):.1f} mm"
               if peg_extent_m is not None else "")
            + "): no hole can be chosen with a margin"
        )
    m = nearest_hole(peg, fits, min_margin=min_margin)
    best = by_name[m.hole]
    return {
        "hole": int(best["index"]),
        "centre_plate_m": [float(v) for v in best["centre_plate_m"]],
        "distance": round(m.distance, 5),
        "runner_up": int(m.runner_up),
        "runner_up_distance": round(m.runner_up_distance, 5),
        "margin": round(m.margin, 5),
        "relative_margin": round(m.relative_margin, 4),
        "candidates": [[int(cd.name), round(cd.distance, 5)] for cd in m.candidates],
        "too_small": small,
    }
