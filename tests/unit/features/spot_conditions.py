"""Test conditions for the light-spot detector: rendered spot-on / spot-off pairs, perturbed.

The spot is emissive: a perturbation of the scene (a texture, a highlight) goes into both
frames, and the spot is composited onto the perturbed spot-off frame with its pixel coverage
from the clean pair (``on = off + coverage (255 - off)``, as the renderer draws it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tests.unit.features import perturb as P
from tests.unit.features.rendered import Shot


@dataclass(frozen=True)
class SpotCase:
    img: np.ndarray
    reference: np.ndarray
    """The same view with the spot off."""
    spot_px: np.ndarray | None
    """None: no spot in view, nothing may be found."""


def coverage(on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """The spot's pixel coverage (H, W) in [0, 1] from a clean on / off pair."""
    cov = np.clip((on.astype(np.float64) - off) / np.maximum(255.0 - off, 1.0), 0.0, 1.0)
    return np.where(cov > 0.03, cov, 0.0)  # sensor noise is not spot


def composite(off: np.ndarray, cov: np.ndarray) -> np.ndarray:
    out = off.astype(np.float64)
    return np.clip(out + cov * (255.0 - out) + 0.5, 0, 255).astype(np.uint8)


def scene_perturbed(pairs: list[tuple[Shot, Shot]], fn: Callable[[np.ndarray, int], np.ndarray]
                    ) -> list[SpotCase]:  # fmt: skip
    """``fn`` applied to the scene (both frames), the spot composited on top."""
    out = []
    for i, (on, off) in enumerate(pairs):
        ref = fn(off.img, i)
        out.append(SpotCase(composite(ref, coverage(on.img, off.img)), ref, on.spot_px))
    return out


def plain(pairs: list[tuple[Shot, Shot]]) -> list[SpotCase]:
    return [SpotCase(on.img, off.img, on.spot_px) for on, off in pairs]


def gain(pairs: list[tuple[Shot, Shot]], g: float) -> list[SpotCase]:
    """The light level (the spot is dimmed with it: a camera's exposure)."""
    return [SpotCase(P.gain(on.img, g), P.gain(off.img, g), on.spot_px) for on, off in pairs]


def highlight(pairs: list[tuple[Shot, Shot]], like_the_spot: bool) -> list[SpotCase]:
    """A specular highlight 40 px beside the spot: a round saturated one as large as the
    spot (a chrome sphere's), or a streak (a cylinder's)."""
    def add(img: np.ndarray, at: np.ndarray) -> np.ndarray:
        if like_the_spot:
            return P.bright_blob(img, at, 3.5)
        return P.bright_blob(img, at, 2.5, 255, 4.0, 30.0)

    out = []
    for on, off in pairs:
        assert on.spot_px is not None
        at = on.spot_px + np.array([40.0, 10.0])
        ref = add(off.img, at)
        out.append(SpotCase(composite(ref, coverage(on.img, off.img)), ref, on.spot_px))
    return out


def between_the_fingers(pairs: list[tuple[Shot, Shot]], hands: list[Shot]) -> list[SpotCase]:
    """The spot moved (by whole pixels) to a few px above the hand tip in images of the hand:
    the end of a servo, the goal between the finger tips."""
    on, off = pairs[0]
    assert on.spot_px is not None
    cov = coverage(on.img, off.img)
    out = []
    for i, s in enumerate(hands):
        dx = round(s.tip_px[0] - on.spot_px[0])
        dy = round(s.tip_px[1] - on.spot_px[1]) - (0, 3, 6)[i % 3]
        moved = np.roll(np.roll(cov, dy, axis=0), dx, axis=1)
        out.append(SpotCase(composite(s.img, moved), s.img, on.spot_px + np.array([dx, dy])))
    return out


def no_spot(pairs: list[tuple[Shot, Shot]], hands: list[Shot]) -> list[SpotCase]:
    """Views without the spot (its reference is the same view): nothing may be found."""
    return [SpotCase(off.img, off.img, None) for _, off in pairs] + [
        SpotCase(s.img, s.img, None) for s in hands
    ]
