"""Lower half-ellipses by a Hough-type transform, and their tangent points (paper Section 8,
Figs. 9(c), 10, 11).

A circle on the board (a hole) or parallel to it (a peg's bottom face) images as an
ellipse whose major axis is near the image's horizontal (the cameras have no roll and look
down on the board). Of a held peg's bottom face only the lower half is seen (the
silhouette's lower boundary); of a hole, the object may hide the upper half. So the
transform looks for *lower* halves only.

*Transform* (Xie & Ji's ellipse Hough, restricted to lower halves): every pair of edge
points whose normals point away from each other along the line between them (the major
axis' ends, where the ellipse's normal is the axis) fixes a centre, a semi-major axis ``a``
and an orientation; every other edge point below that axis at distance d < a from the
centre votes for the semi-minor axis

    b^2 = a^2 d^2 sin^2(tau) / (a^2 - d^2 cos^2(tau)),   cos(tau) = (p - c).e / d,

and the pair with the most votes in one 1-px bin of b wins. Votes whose edge normal is not
that of the ellipse there are not counted, so texture and straight edges through the
window do not add up.

*Refinement*: the winner's inliers (lower half, within 1.5 px, normal agreeing) fit by
Gauss-Newton on the ellipse's five parameters, minimising the Sampson distance of the
conic; the result's RMS is reported. (``cv2.fitEllipse`` / ``fitEllipseAMS`` on the same
points are the evaluation side's peers.)

*Tangent point* (Fig. 10(b)): the point of the lower half whose tangent runs towards a
given image point ``v`` in homogeneous coordinates -- the vanishing point of the board's
edges (exact under perspective: the tangent of the 3-D circle parallel to the edges images
to a line through it), or ``(dx, dy, 0)``, a direction at infinity (the paper's bottom line
translated to the ellipse keeping its orientation). It is the intersection of the polar of
``v`` with the conic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vservo.vision.edges import EdgePoints
from vservo.vision.errors import VisionError
from vservo.vs.arrays import FloatArray

__all__ = ["Ellipse", "EllipseNotFoundError", "EllipseSearch", "HalfEllipse",
           "ShapePrior", "find_lower_half_ellipse", "tangent_point"]  # fmt: skip


class EllipseNotFoundError(VisionError):
    """No lower half-ellipse of the expected size in the window."""


@dataclass(frozen=True)
class Ellipse:
    """An image ellipse: centre, semi-axes (``a`` >= ``b``) and the major axis' angle."""

    centre_px: tuple[float, float]
    a_px: float
    b_px: float
    angle_rad: float
    """Of the major axis from the image's x axis, in (-pi/2, pi/2]."""

    @property
    def axis(self) -> FloatArray:
        """(2,) unit vector along the major axis."""
        return np.array([math.cos(self.angle_rad), math.sin(self.angle_rad)])

    def conic(self) -> FloatArray:
        """(3, 3) symmetric C with x^T C x = 0 on the ellipse (x homogeneous)."""
        c, s = math.cos(self.angle_rad), math.sin(self.angle_rad)
        R = np.array([[c, -s], [s, c]])
        A = R @ np.diag([1.0 / self.a_px**2, 1.0 / self.b_px**2]) @ R.T
        x0 = np.asarray(self.centre_px)
        C = np.zeros((3, 3))
        C[:2, :2] = A
        C[:2, 2] = C[2, :2] = -A @ x0
        C[2, 2] = float(x0 @ A @ x0) - 1.0
        return C

    @classmethod
    def from_conic(cls, C: npt.ArrayLike) -> Ellipse:
        """The ellipse of a symmetric (3, 3) conic; :class:`VisionError` if it is none."""
        M = np.asarray(C, float).reshape(3, 3)
        M = 0.5 * (M + M.T)
        A, bvec = M[:2, :2], M[:2, 2]
        if np.linalg.det(A) <= 0.0:
            raise VisionError("the conic is not an ellipse")
        x0 = -np.linalg.solve(A, bvec)
        k = float(x0 @ A @ x0 - M[2, 2])  # (x - x0)^T A (x - x0) = k
        w, V = np.linalg.eigh(A / k)
        if np.any(w <= 0.0):
            raise VisionError("the conic is an imaginary ellipse")
        a, b = 1.0 / math.sqrt(w[0]), 1.0 / math.sqrt(w[1])  # eigh: ascending, so a >= b
        ang = math.remainder(math.atan2(V[1, 0], V[0, 0]), math.pi)
        return cls((float(x0[0]), float(x0[1])), a, b, ang)

    def distance_px(self, pts_px: npt.ArrayLike) -> FloatArray:
        """(K,) first-order (Sampson) distances of points (K, 2) from the whole ellipse."""
        p = np.asarray(pts_px, float).reshape(-1, 2)
        return np.abs(_sampson(np.array([*self.centre_px, self.a_px, self.b_px,
                                         self.angle_rad]), p))  # fmt: skip

    def points(self, t_rad: npt.ArrayLike) -> FloatArray:
        """(K, 2) the points at parameters ``t_rad``; t in (0, pi) is the lower half."""
        t = np.asarray(t_rad, float)
        u, n = self.axis, np.array([-math.sin(self.angle_rad), math.cos(self.angle_rad)])
        return (np.asarray(self.centre_px) + np.outer(self.a_px * np.cos(t), u)
                + np.outer(self.b_px * np.sin(t), n))  # fmt: skip


@dataclass(frozen=True)
class ShapePrior:
    """The ellipse expected (from a calibrated projection or the plate's homography): its
    size and orientation, with relative and angular standard deviations."""

    ellipse: Ellipse
    rel_sigma: float = 0.03
    angle_sigma_rad: float = 0.03


@dataclass(frozen=True)
class EllipseSearch:
    """What is known of the ellipse sought (pixels)."""

    a_range_px: tuple[float, float]
    """Semi-major axis, smallest and largest."""
    b_over_a_range: tuple[float, float] = (0.15, 0.9)
    """The view's foreshortening: b/a = sin of the elevation, about."""
    max_tilt_rad: float = 0.35
    """Major axis off the image's horizontal."""
    end_normal_cos: float = 0.85
    """How nearly an end point's normal lies along the axis."""
    vote_normal_cos: float = 0.8
    """How nearly a voter's normal is the ellipse's there."""
    min_coverage: float = 0.5
    """Of the lower half's perimeter (in px, one vote a pixel) that must have voted."""
    inlier_px: float = 1.5
    prior: ShapePrior | None = None
    """Where the size and orientation are known, the fit leans on them (:func:`_refine`)."""
    max_voters: int = 120
    """The transform votes with at most this many edge points (evenly taken) and pairs at
    most this many ends: it only has to land near the ellipse; the fit uses every point."""


@dataclass(frozen=True)
class HalfEllipse:
    """A lower half-ellipse found in an image."""

    ellipse: Ellipse
    inliers_px: FloatArray
    """(K, 2) the edge points it was fitted to."""
    votes: int
    """Of the Hough winner."""
    coverage: float
    """Inliers over the lower half's perimeter in px (1.0: every pixel of it seen)."""
    rms_px: float
    """Of the fit's Sampson distances."""


def _half_perimeter(a: float, b: float) -> float:
    h = ((a - b) / (a + b)) ** 2
    return 0.5 * math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))


def _ellipse_normals(e: Ellipse, pts: FloatArray) -> FloatArray:
    """(K, 2) unit normals of the conic through ``e`` at (or nearest) ``pts``."""
    C = e.conic()
    g = pts @ C[:2, :2].T + C[:2, 2]
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def _hough(edges: EdgePoints, s: EllipseSearch, top: int = 6) -> list[tuple[Ellipse, int]]:
    """The transform, vectorised per first end: (partners x points) arrays of b votes,
    binned at 1 px; the ``top`` pairs by smoothed bin count are judged by their votes whose
    normals agree with the ellipse's."""
    P, Nrm = edges.xy_px, edges.normal
    ends = np.flatnonzero(np.abs(Nrm[:, 0]) >= s.end_normal_cos * math.cos(s.max_tilt_rad))
    if ends.size > s.max_voters:
        ends = ends[np.linspace(0, ends.size - 1, s.max_voters).astype(np.intp)]
    V = P if len(P) <= s.max_voters else P[np.linspace(0, len(P) - 1, s.max_voters
                                                       ).astype(np.intp)]  # fmt: skip
    a_lo, a_hi = s.a_range_px
    nb = math.ceil(s.b_over_a_range[1] * a_hi) + 3
    cands: list[tuple[int, int, int, int]] = []  # (count, i, j, b bin)
    for i in ends:
        d = P[ends] - P[i]
        dist = np.hypot(d[:, 0], d[:, 1])
        ok = (d[:, 0] > 0) & (dist >= 2 * a_lo) & (dist <= 2 * a_hi)
        ok &= np.abs(d[:, 1]) <= math.tan(s.max_tilt_rad) * d[:, 0]
        js = ends[ok]
        if js.size == 0:
            continue
        u = d[ok] / dist[ok, None]
        # the ends' normals lie along the axis and point apart (a hole's both outwards, a
        # silhouette's both outwards or both inwards)
        ni, nj = u @ Nrm[i], np.sum(Nrm[js] * u, axis=1)
        good = (np.abs(ni) >= s.end_normal_cos) & (np.abs(nj) >= s.end_normal_cos) & (ni * nj < 0)
        if not good.any():
            continue
        js, u = js[good], u[good]
        a = 0.5 * dist[ok][good]
        c = 0.5 * (P[i] + P[js])  # (J, 2)
        r = V[None, :, :] - c[:, None, :]  # (J, N, 2)
        along = r[..., 0] * u[:, None, 0] + r[..., 1] * u[:, None, 1]
        down = -r[..., 0] * u[:, None, 1] + r[..., 1] * u[:, None, 0]
        dd2 = along**2 + down**2
        A2 = (a * a)[:, None]
        m = (down > 1.0) & (dd2 < (a[:, None] - 0.5) ** 2)
        sin2 = np.where(m, down**2 / np.maximum(dd2, 1e-9), 0.0)
        den = A2 - dd2 * (1.0 - sin2)
        b = np.sqrt(np.where(m & (den > 1e-9), A2 * dd2 * sin2 / np.maximum(den, 1e-9), -1.0)
                    .clip(min=0.0))  # fmt: skip
        valid = m & (den > 1e-9) & (b >= s.b_over_a_range[0] * a[:, None])
        valid &= b <= s.b_over_a_range[1] * a[:, None]
        rows = np.broadcast_to(np.arange(len(js))[:, None], b.shape)[valid]
        bins = np.round(b[valid]).astype(np.intp)
        hist = np.bincount(rows * nb + bins, minlength=len(js) * nb).reshape(len(js), nb)
        sm = hist.copy()
        sm[:, 1:] += hist[:, :-1]
        sm[:, :-1] += hist[:, 1:]
        k = np.argmax(sm, axis=1)
        cnt = sm[np.arange(len(js)), k]
        for row in np.argsort(-cnt)[:top]:
            cands.append((int(cnt[row]), int(i), int(js[row]), int(k[row])))
    cands.sort(reverse=True)
    out: list[tuple[Ellipse, int]] = []
    for _, e0, e1, k in cands[:top]:
        e = P[e1] - P[e0]
        a = 0.5 * float(np.hypot(*e))
        u = e / (2 * a)
        mid = 0.5 * (P[e0] + P[e1])
        cand = Ellipse((float(mid[0]), float(mid[1])), a, float(k), math.atan2(u[1], u[0]))
        voters = _near(cand, P, 1.5)
        agree = np.abs(np.sum(_ellipse_normals(cand, P[voters]) * Nrm[voters], axis=1))
        out.append((cand, int(np.count_nonzero(agree >= s.vote_normal_cos))))
    return sorted(out, key=lambda c: -c[1])


def _near(e: Ellipse, P: FloatArray, tol_px: float) -> npt.NDArray[np.intp]:
    """Indices of the points of ``P`` (N, 2) on the lower half of ``e`` within ``tol_px``."""
    d = np.abs(_sampson(np.array([*e.centre_px, e.a_px, e.b_px, e.angle_rad]), P))
    below = (P - np.asarray(e.centre_px)) @ np.array([-math.sin(e.angle_rad),
                                                      math.cos(e.angle_rad)]) > -0.5  # fmt: skip
    return np.flatnonzero((d <= tol_px) & below)


def _sampson(params: FloatArray, pts: FloatArray) -> FloatArray:
    cx, cy, a, b, th = params
    e = Ellipse((cx, cy), abs(a), abs(b), th)
    C = e.conic()
    X = np.column_stack([pts, np.ones(len(pts))])
    val = np.einsum("ij,jk,ik->i", X, C, X)
    grad = 2.0 * (X @ C[:, :2])
    return val / np.maximum(np.linalg.norm(grad, axis=1), 1e-12)


EDGE_SIGMA_PX = 0.15
"""The edge points' scatter about the true curve (measured rms of fits on the cell's
images: 0.05-0.14 px): weighs the data against a shape prior."""


def _refine(e: Ellipse, pts: FloatArray, prior: ShapePrior | None = None, iters: int = 8
            ) -> tuple[Ellipse, float]:  # fmt: skip
    """Gauss-Newton on (cx, cy, a, b, angle) over the Sampson distances of ``pts`` (K, 2),
    with ``prior``'s shape as three more observations: a half ellipse seen along part of
    its length fixes its centre well and its shape poorly."""
    p = np.array([*e.centre_px, e.a_px, e.b_px, e.angle_rad])
    steps = np.array([1e-3, 1e-3, 1e-3, 1e-3, 1e-5])

    def res(q: FloatArray) -> FloatArray:
        r = _sampson(q, pts) / EDGE_SIGMA_PX
        if prior is None:
            return r
        pe = prior.ellipse
        return np.concatenate([r, [(q[2] - pe.a_px) / (prior.rel_sigma * pe.a_px),
                                   (q[3] - pe.b_px) / (prior.rel_sigma * pe.b_px),
                                   math.remainder(q[4] - pe.angle_rad, math.pi)
                                   / prior.angle_sigma_rad]])  # fmt: skip

    for _ in range(iters):
        r = res(p)
        J = np.column_stack([(res(p + dp) - r) / dp[k]
                             for k, dp in enumerate(np.diag(steps))])  # fmt: skip
        JTJ = J.T @ J + 1e-6 * np.eye(5)
        dp = -np.linalg.solve(JTJ, J.T @ r)
        p = p + dp
        if float(np.max(np.abs(dp[:4]))) < 1e-4:
            break
    a, b, th = abs(p[2]), abs(p[3]), float(p[4])
    if b > a:
        a, b, th = b, a, th + math.pi / 2
    th = math.remainder(th, math.pi)
    out = Ellipse((float(p[0]), float(p[1])), float(a), float(b), th)
    return out, float(np.sqrt(np.mean(_sampson(p, pts) ** 2)))


def _inliers(e: Ellipse, edges: EdgePoints, s: EllipseSearch) -> npt.NDArray[np.bool_]:
    P = edges.xy_px
    idx = _near(e, P, s.inlier_px)
    out = np.zeros(len(P), bool)
    if idx.size:
        agree = np.abs(np.sum(_ellipse_normals(e, P[idx]) * edges.normal[idx], axis=1))
        out[idx[agree >= s.vote_normal_cos]] = True
    return out


def _fit(e: Ellipse, edges: EdgePoints, s: EllipseSearch) -> tuple[Ellipse, FloatArray, float]:
    """Inliers and refit, three rounds; the fit is kept only while it stays an ellipse of
    the size sought (a straight edge beside a half ellipse can pull a free fit away)."""
    rms = math.inf
    pts = edges.xy_px[:0]
    for _ in range(3):
        keep = _inliers(e, edges, s)
        if np.count_nonzero(keep) < 6:
            break
        pts = edges.xy_px[keep]
        f, r = _refine(e, pts, s.prior)
        if not _plausible(f, s):
            break
        e, rms = f, r
    keep = _inliers(e, edges, s)
    return e, edges.xy_px[keep], rms


def _plausible(e: Ellipse, s: EllipseSearch) -> bool:
    lo, hi = s.a_range_px
    ratio = e.b_px / max(e.a_px, 1e-9)
    return (0.9 * lo <= e.a_px <= 1.1 * hi and s.b_over_a_range[0] * 0.8 <= ratio
            <= min(1.0, s.b_over_a_range[1] * 1.2) and abs(e.angle_rad) <= 1.2 * s.max_tilt_rad)


def find_lower_half_ellipse(edges: EdgePoints, search: EllipseSearch) -> HalfEllipse:
    """The best lower half-ellipse among ``edges`` (module docstring), refined.

    The transform's best few candidates are each fitted; the one whose inliers cover most
    of its lower half wins. Raises :class:`EllipseNotFoundError` when no pair of ends of
    the size sought has votes, or no fit covers ``search.min_coverage`` of its half."""
    if len(edges) < 8:
        raise EllipseNotFoundError(f"only {len(edges)} edge points in the window")
    hits = _hough(edges, search)
    if not hits:
        raise EllipseNotFoundError(
            f"no lower half-ellipse with a semi-major axis of {search.a_range_px[0]:.0f}-"
            f"{search.a_range_px[1]:.0f} px among {len(edges)} edge points")
    best: HalfEllipse | None = None
    for e0, votes in hits[:3]:
        e, pts, rms = _fit(e0, edges, search)
        if len(pts) < 6 or not _plausible(e, search):
            continue
        cover = len(pts) / _half_perimeter(e.a_px, e.b_px)
        if best is None or cover > best.coverage:
            best = HalfEllipse(e, pts, votes, float(min(cover, 9.99)), rms)
        if best.coverage >= 0.9:  # the whole half seen: no other candidate can beat it
            break
    if best is None:
        e0 = hits[0][0]
        raise EllipseNotFoundError(
            f"no fit of the size sought holds (the transform's best: a {e0.a_px:.1f} px, "
            f"b {e0.b_px:.1f} px at ({e0.centre_px[0]:.0f}, {e0.centre_px[1]:.0f}))")
    if best.coverage < search.min_coverage:
        e = best.ellipse
        raise EllipseNotFoundError(
            f"the best half-ellipse (a {e.a_px:.1f} px, b {e.b_px:.1f} px at "
            f"({e.centre_px[0]:.0f}, {e.centre_px[1]:.0f})) is seen along "
            f"{100 * best.coverage:.0f} % of its lower half, {100 * search.min_coverage:.0f} % "
            "needed")
    return best


def tangent_point(ellipse: Ellipse, v_h: npt.ArrayLike) -> FloatArray:
    """(2,) the point of the ellipse's lower half whose tangent passes through ``v_h``
    (3,), a homogeneous image point (a vanishing point, or ``(dx, dy, 0)`` for a
    direction). :class:`VisionError` when ``v_h`` lies inside the ellipse (no tangent)."""
    C = ellipse.conic()
    v = np.asarray(v_h, float).reshape(3)
    line = C @ v  # the polar of v: through both tangent points
    # intersect the line with the conic: a point and a direction on the line
    n = line[:2]
    nn = float(n @ n)
    if nn < 1e-300:
        raise VisionError("tangent point: the point is the ellipse's centre")
    x0 = -line[2] * n / nn
    d = np.array([-n[1], n[0]])
    A = C[:2, :2]
    bvec = C[:2, 2]
    qa = float(d @ A @ d)
    qb = 2.0 * float(d @ (A @ x0 + bvec))
    qc = float(x0 @ A @ x0 + 2 * bvec @ x0 + C[2, 2])
    disc = qb * qb - 4 * qa * qc
    if disc < 0.0:
        raise VisionError("tangent point: the point lies inside the ellipse")
    r = math.sqrt(disc)
    pts = [x0 + ((-qb + sg * r) / (2 * qa)) * d for sg in (1.0, -1.0)]
    down = np.array([-math.sin(ellipse.angle_rad), math.cos(ellipse.angle_rad)])
    return np.asarray(max(pts, key=lambda p: float((p - np.asarray(ellipse.centre_px)) @ down)))
