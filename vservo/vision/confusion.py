"""Confusion of the AR descriptor, Hu moments and matchShapes over the synthetic shape set.

Each shape of :data:`~vservo.vision.shapes.SHAPES` is drawn once as the reference (100 px
equivalent diameter, angle 0, centred) and ``trials`` times as a query, re-sampled at a
random equivalent diameter in [``min_diameter_px``, ``max_diameter_px``], a random angle
in [-pi, pi) and a random sub-pixel offset (seeded). Every query is assigned to its nearest
reference by each method; the counts form one confusion matrix per method (row = the true
shape, column = the nearest reference).

``python -m vservo.vision.confusion [--trials 40] [--seed 0] [--min-diameter 44]`` prints
the matrices, the accuracy and the worst relative margin of each method.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vservo.vision.ar_shape import ArParams, ar_descriptor
from vservo.vision.peers import hu_features, match_shapes_distance
from vservo.vision.shapes import SHAPES, render_mask

__all__ = ["METHODS", "Confusion", "confusion", "format_confusion", "main"]

METHODS = ("ar", "hu", "match_shapes")
REFERENCE_DIAMETER_PX = 100.0


@dataclass(frozen=True)
class Confusion:
    """One method's confusion over the shape set."""

    method: str
    names: tuple[str, ...]
    counts: npt.NDArray[np.int64]
    """(S, S) row = true shape, column = nearest reference."""
    worst_relative_margin: npt.NDArray[np.float64]
    """(S,) per true shape, the smallest (nearest other - own) / nearest other distance over
    its queries: > 0 every query was nearest its own reference, < 0 some were not."""

    @property
    def accuracy(self) -> float:
        return float(np.trace(self.counts) / self.counts.sum())


def _distances(method: str, refs: Sequence[np.ndarray], params: ArParams) -> Callable[
    [np.ndarray], np.ndarray
]:  # fmt: skip
    """A function: query mask -> (S,) distances to the references by ``method``."""
    if method == "ar":
        ref_f = np.stack([ar_descriptor(m, params).features for m in refs])
        return lambda q: np.asarray(
            np.linalg.norm(ref_f - ar_descriptor(q, params).features, axis=1)
        )
    if method == "hu":
        ref_h = np.stack([hu_features(m) for m in refs])
        return lambda q: np.asarray(np.linalg.norm(ref_h - hu_features(q), axis=1))
    if method == "match_shapes":
        return lambda q: np.array([match_shapes_distance(q, m) for m in refs])
    raise KeyError(f"unknown method {method!r}; valid: {', '.join(METHODS)}")


def confusion(
    trials: int = 40,
    seed: int = 0,
    min_diameter_px: float = 44.0,
    max_diameter_px: float = 200.0,
    methods: Sequence[str] = METHODS,
    params: ArParams | None = None,
) -> dict[str, Confusion]:
    """Method -> its :class:`Confusion` over ``trials`` queries per shape (module docstring).
    Every method sees the same query masks."""
    params = params or ArParams()
    names = tuple(SHAPES)
    refs = [render_mask(n, REFERENCE_DIAMETER_PX)[0] for n in names]
    dist_fns = {m: _distances(m, refs, params) for m in methods}
    counts = {m: np.zeros((len(names), len(names)), np.int64) for m in methods}
    worst = {m: np.full(len(names), np.inf) for m in methods}
    rng = np.random.default_rng(seed)
    for i, name in enumerate(names):
        for _ in range(trials):
            d = float(rng.uniform(min_diameter_px, max_diameter_px))
            a = float(rng.uniform(-np.pi, np.pi))
            off = rng.uniform(-0.5, 0.5, 2)
            q = render_mask(name, d, a, (float(off[0]), float(off[1])))[0]
            for m, fn in dist_fns.items():
                dist = fn(q)
                counts[m][i, int(np.argmin(dist))] += 1
                other = float(np.delete(dist, i).min())
                rel = (other - float(dist[i])) / other if other > 0.0 else -np.inf
                worst[m][i] = min(worst[m][i], rel)
    return {m: Confusion(m, names, counts[m], worst[m]) for m in methods}


def format_confusion(c: Confusion) -> str:
    """A plain-text table of one method's confusion (abbreviated column names)."""
    w = max(len(n) for n in c.names)
    short = [n[:6] for n in c.names]
    lines = [f"{c.method}: accuracy {100 * c.accuracy:.1f} % ({int(np.trace(c.counts))}/"
             f"{int(c.counts.sum())})"]  # fmt: skip
    lines.append(" " * (w + 2) + " ".join(f"{s:>6}" for s in short) + "  worst rel. margin")
    for i, n in enumerate(c.names):
        row = " ".join(f"{int(v):>6}" for v in c.counts[i])
        lines.append(f"{n:<{w}}  {row}  {c.worst_relative_margin[i]:+.3f}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m vservo.vision.confusion", description=__doc__)
    ap.add_argument("--trials", type=int, default=40, help="queries per shape (default 40)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--min-diameter", type=float, default=44.0, help="px (default 44)")
    ap.add_argument("--max-diameter", type=float, default=200.0, help="px (default 200)")
    args = ap.parse_args(argv)
    res = confusion(args.trials, args.seed, args.min_diameter, args.max_diameter)
    print(
        f"{args.trials} queries per shape, equivalent diameter {args.min_diameter:g}.."
        f"{args.max_diameter:g} px, any angle, sub-pixel offsets, seed {args.seed}; "
        f"references at {REFERENCE_DIAMETER_PX:g} px\n"
    )
    for c in res.values():
        print(format_confusion(c) + "\n")


if __name__ == "__main__":
    main()
