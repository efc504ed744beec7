"""The held object's region in the standardised inspection view (Section 7, Fig. 8).

The robot shows the object's face to the camera with the fingers vertical (Fig. 8(b)); then
the hand leaves the view and a background image is taken. Their difference holds the
fingers and the object (Fig. 8(c)); the fingers are suppressed with a pattern of the EMPTY
hand acquired once at the same standard view (:func:`acquire_pattern`), which leaves the
object (Fig. 8(d)). Here the pattern is not cut out of the binary image but matched to the
current hand (:mod:`~vservo.vision.inspection_match`: turned and moved to the current tip,
each finger moved sideways to the current opening, grey levels scaled to the current light),
which predicts the image without the object. The object is where the view differs from that
prediction: the held face stands nearer the camera than the fingers and covers their inner
edges by a few pixels, and those pixels differ from the finger they hide, so the outline is
not cut where it meets a finger.

In a real grip the object's axis is never exactly on the line of sight, and a side wall
shows beside the face; the region handed out is the FACE: the homogeneous grey part of the
object's silhouette that faces the camera (:mod:`~vservo.vision.inspection_face`).

Thresholds come from the images: the noise is the robust spread of view minus background
(most of the image is the unchanged scene); a pixel changed when it differs by more than
``NOISE_FACTOR`` of it; the face's grey and noise are measured on the face itself.

Coordinates: x right, y down, pixel centres at integers; "along" and "across" as in
:mod:`~vservo.vision.inspection_match`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from vservo.errors import InspectionError
from vservo.vision.errors import VisionError
from vservo.vision.inspection_face import (
    NOISE_FACTOR,
    face,
    open3,
    select,
    silhouette,
    threshold,
    zone,
)
from vservo.vision.inspection_match import hand_frame, match_hand, split_hand
from vservo.vs.arrays import BoolArray, FloatArray, frozen, frozen_bool

__all__ = ["NOISE_FACTOR", "PATTERN_VERSION", "FingerGeometry", "FingerPattern",
           "ObjectRegion", "ObjectRegionError", "acquire_pattern", "object_region"]  # fmt: skip

U8 = npt.NDArray[np.uint8]
PATTERN_VERSION = 1
_MAX_MISMATCH = 0.4
"""Largest fraction of the fingers' outer halves the moved pattern may miss."""
_MAKE = ("make a new one: the empty hand at the standard view, a background with the hand "
         "out of view, the hand tip detected; acquire_pattern(...).save(path)")  # fmt: skip


class ObjectRegionError(VisionError, InspectionError):
    """No object region: ``reason`` is "empty" (nothing between the fingers), "border" (the
    region touches the image border: the object left the view) or "fingers" (the fingers
    are not where the pattern, moved to the given tip, puts them)."""

    def __init__(self, reason: str, message: str) -> None:
        self.reason = reason
        super().__init__(message)


@dataclass(frozen=True)
class FingerGeometry:
    """The hand tip detector's measurement (the vision layer takes it as numbers)."""

    tip_px: FloatArray
    """(2,) the middle between the finger tips."""
    direction_rad: float
    """Direction of the fingers from the palm to their tips (image frame; ~pi/2: down)."""
    finger_width_px: float
    gap_px: float
    opening_m: float = math.nan
    """The gripper's opening, when known."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "tip_px", frozen(np.asarray(self.tip_px, float).reshape(2)))

    def as_tuple(self) -> tuple[FloatArray, float, float]:
        return self.tip_px, float(self.direction_rad), float(self.gap_px)


@dataclass(frozen=True)
class FingerPattern:
    """The empty hand at the standard view, acquired once per viewing set-up."""

    view: U8
    """(H, W) grey image of the empty hand."""
    background: U8
    """(H, W) the same view with the hand out of it."""
    hand_mask: BoolArray
    """(H, W) the hand (their difference, cleaned, the component holding the fingers)."""
    parts: npt.NDArray[np.int8]
    """(H, W) :func:`~vservo.vision.inspection_match.split_hand` labels of ``hand_mask``."""
    geometry: FingerGeometry
    palm_along_px: float
    """The palm's lower edge on the hand axis, ``along`` from the tip (negative)."""
    noise_grey: float

    def save(self, path: str | Path) -> None:
        """One ``.npz``: the images and a JSON metadata entry (versioned)."""
        g = self.geometry
        meta = {"version": PATTERN_VERSION, "tip_px": [float(v) for v in g.tip_px],
                "direction_rad": g.direction_rad, "finger_width_px": g.finger_width_px,
                "gap_px": g.gap_px, "opening_m": g.opening_m}  # fmt: skip
        with open(path, "wb") as f:
            np.savez_compressed(f, view=self.view, background=self.background,
                                hand_mask=self.hand_mask,
                                meta=np.array(json.dumps(meta)))  # fmt: skip

    @staticmethod
    def load(path: str | Path) -> FingerPattern:
        """The pattern :meth:`save` wrote; a :class:`VisionError` naming the file and how
        to make a new one when it is missing, unreadable or of another version."""
        p = Path(path)
        if not p.is_file():
            raise VisionError(f"no finger pattern at {p}; {_MAKE}")
        try:
            with np.load(p, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                view, bg, mask = z["view"], z["background"], z["hand_mask"]
            if meta.get("version") != PATTERN_VERSION:
                raise ValueError(f"version {meta.get('version')}, expected {PATTERN_VERSION}")
            geo = FingerGeometry(np.array(meta["tip_px"], float), float(meta["direction_rad"]),
                                 float(meta["finger_width_px"]), float(meta["gap_px"]),
                                 float(meta["opening_m"]))  # fmt: skip
            return _pattern(_gray(view, "view"), _gray(bg, "background"),
                            np.asarray(mask, bool), geo)  # fmt: skip
        except (OSError, KeyError, ValueError, TypeError) as e:
            raise VisionError(f"finger pattern {p} is unreadable ({e}); {_MAKE}") from e


@dataclass(frozen=True)
class ObjectRegion:
    """The held object's region in the inspection view (Fig. 8(d))."""

    mask: BoolArray
    """(H, W) the object's face (holes filled): the homogeneous grey region of the
    silhouette that faces the camera (:mod:`~vservo.vision.inspection_face`)."""
    contour: FloatArray
    """(K, 2) its outer boundary (x, y) through edge pixel centres."""
    area_px: float
    centre_px: FloatArray
    """(2,) centre of gravity."""
    equivalent_diameter_px: float
    """Diameter of the circle of the same area."""
    difference: BoolArray
    """(H, W) view vs background changed (Fig. 8(c): fingers, hand and object)."""
    suppressed: BoolArray
    """(H, W) what differs from the moved hand pattern (the object, before selection)."""
    hand: BoolArray
    """(H, W) where the moved pattern puts the hand."""
    threshold_grey: float
    gain: float
    """Current light over the pattern's (from the two backgrounds)."""
    notes: str
    silhouette: BoolArray
    """(H, W) the object's whole region before the face is taken out of it (its side walls
    where the object's axis is off the line of sight, edges of the fingers it touches)."""
    face_grey: float
    """The face's grey level (``mask`` is the homogeneous region of it)."""
    face_noise_grey: float


def _gray(img: npt.ArrayLike, what: str) -> U8:
    a = np.asarray(img)
    if a.ndim != 2 or a.dtype != np.uint8:
        raise VisionError(f"{what} must be an (H, W) uint8 grey image, got {a.shape} {a.dtype}")
    return a


def _pattern(view: U8, background: U8, mask: BoolArray, tip: FingerGeometry) -> FingerPattern:
    if view.shape != background.shape or mask.shape != view.shape:
        raise VisionError(f"pattern images differ in shape: {view.shape}, {background.shape}, "
                          f"{mask.shape}")  # fmt: skip
    try:
        parts, palm = split_hand(mask, view.astype(np.float32), background.astype(np.float32),
                                 tip.tip_px, tip.direction_rad, tip.finger_width_px)
    except ValueError as e:
        raise VisionError(f"the hand mask does not fit the finger geometry ({e}): is the hand "
                          "in the standard view and the tip measured in this image?") from e
    _, sigma, _ = threshold(view, background)
    frozen_u8 = [np.array(a, np.uint8) for a in (view, background)]
    for a in frozen_u8:
        a.flags.writeable = False
    parts.flags.writeable = False
    return FingerPattern(frozen_u8[0], frozen_u8[1], frozen_bool(mask), parts, tip, palm, sigma)


def acquire_pattern(view: npt.ArrayLike, background: npt.ArrayLike,
                    tip: FingerGeometry) -> FingerPattern:  # fmt: skip
    """The finger pattern from the EMPTY hand's ``view`` (H, W) uint8 at the standard view,
    the ``background`` (H, W) uint8 with the hand out of view, and the tip measured in
    ``view``: the hand is the changed component holding the fingers."""
    v, b = _gray(view, "view"), _gray(background, "background")
    if v.shape != b.shape:
        raise VisionError(f"view {v.shape} and background {b.shape} differ in shape")
    diff, _, thr = threshold(v, b)
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    changed = cv2.morphologyEx(open3(np.abs(diff) > thr).astype(np.uint8), cv2.MORPH_CLOSE, k)
    n, labels = cv2.connectedComponents(changed, connectivity=8)
    along, across = hand_frame(v.shape, tip.tip_px, tip.direction_rad)
    w, g = tip.finger_width_px, tip.gap_px
    fingers = (along > -3 * w) & (along < 0) & (np.abs(np.abs(across) - g / 2 - w / 2) < w / 2)
    votes = np.bincount(labels[fingers], minlength=n)
    votes[0] = 0
    if n < 2 or votes.max() < w:
        raise VisionError("no hand where the tip says in the pattern view: is the hand in "
                          "view, the background without it, and the tip from this view?")
    return _pattern(v, b, labels == int(np.argmax(votes)), tip)


def object_region(view: npt.ArrayLike, background: npt.ArrayLike, pattern: FingerPattern,
                  tip_now: FingerGeometry) -> ObjectRegion:  # fmt: skip
    """The held object's region in ``view`` (H, W) uint8 (the standard view with the object),
    against ``background`` (H, W) uint8 (the hand out of view, same light), the fingers
    suppressed by ``pattern`` moved to ``tip_now`` (measured in ``view``).

    :class:`ObjectRegionError` when nothing is between the fingers, the region touches the
    image border, or the fingers are not where the pattern puts them."""
    v, b = _gray(view, "view"), _gray(background, "background")
    if v.shape != b.shape or v.shape != pattern.view.shape:
        raise VisionError(f"view {v.shape}, background {b.shape} and pattern "
                          f"{pattern.view.shape} must have one shape")  # fmt: skip
    g0, g1 = pattern.geometry, tip_now
    scale = g1.finger_width_px / g0.finger_width_px
    turn = math.degrees(abs(math.remainder(g1.direction_rad - g0.direction_rad, 2 * math.pi)))
    if not (0.8 < scale < 1.25 and turn < 10.0):
        raise ObjectRegionError("fingers", f"the fingers are {scale:.2f} times the pattern's "
                                f"width and turned {turn:.1f} deg from it: not the standard "
                                "view (servo the roll and the distance first)")  # fmt: skip
    diff, sigma, thr = threshold(v, b)
    vf, bf = v.astype(np.float32), b.astype(np.float32)
    pb = pattern.background.astype(np.float32)
    lit = (pb > 20.0) & (pb < 250.0) & (bf < 250.0)  # not dark, not saturated in either
    # the light changed between pattern and now: the two backgrounds show the same scene
    gain = float(np.median(bf[lit] / pb[lit])) if lit.sum() > 100 else 1.0
    try:
        m = match_hand(vf, bf, pattern.view.astype(np.float32), pattern.parts,
                       g0.as_tuple(), g1.as_tuple(), gain, thr, pattern.palm_along_px)  # fmt: skip
    except ValueError as e:
        raise ObjectRegionError("fingers", f"the pattern cannot be matched ({e})") from e
    if m.finger_mismatch > _MAX_MISMATCH:
        raise ObjectRegionError("fingers", f"the fingers are not where the pattern moved to the "
                                f"tip {np.round(g1.tip_px, 1)} puts them ({m.finger_mismatch:.0%}"
                                " of their outer sides differ): is the tip from this view, the "
                                "pattern from this set-up?")  # fmt: skip
    resid = vf - m.expected
    suppressed = open3(np.abs(resid) > thr)
    between = zone(v.shape, g1.tip_px, g1.direction_rad, g1.gap_px, pattern.palm_along_px)
    need = max(25.0, 0.5 * g1.finger_width_px**2)
    core = select(suppressed, between, need)
    if core is None:
        most = int(np.bincount(cv2.connectedComponents(suppressed.astype(np.uint8))[1][between])
                   [1:].max(initial=0))  # fmt: skip
        raise ObjectRegionError(
            "empty", f"nothing between the fingers (at most {most} px differ from the empty "
            f"hand there, {need:.0f} needed): is the object held, and the background taken "
            "at the same light?")  # fmt: skip
    region = silhouette(vf, m.expected, core, between, sigma)
    fc = face(vf, m.expected, region, sigma)
    mask = fc.mask
    if mask.sum() < 0.25 * region.sum():
        raise ObjectRegionError(
            "face", f"no homogeneous face in the object's region ({int(mask.sum())} of "
            f"{int(region.sum())} px within {fc.tolerance_grey:.1f} of grey {fc.grey:.0f}): "
            "is the face towards the camera and lit?")  # fmt: skip
    if mask[0, :].any() or mask[-1, :].any() or mask[:, 0].any() or mask[:, -1].any():
        raise ObjectRegionError(
            "border", "the object's region touches the image border: the object left the "
            "view (move it back to the standard view)")  # fmt: skip
    cnts, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                               cv2.CHAIN_APPROX_NONE)  # fmt: skip
    c = max(cnts, key=cv2.contourArea)
    ys, xs = np.nonzero(mask)
    area = float(len(xs))
    notes = (f"noise {sigma:.2f} grey, threshold {thr:.1f}, light gain {gain:.2f}, finger shifts "
             f"{m.shifts_px[0]:+.1f}/{m.shifts_px[1]:+.1f} px, finger mismatch "
             f"{m.finger_mismatch:.0%}; face grey {fc.grey:.1f} +- {fc.tolerance_grey:.1f}, "
             f"{area:.0f} of the silhouette's {int(region.sum())} px"
             + (f" ({fc.ambiguous_px} px as the background's grey)" if fc.ambiguous_px else ""))
    return ObjectRegion(
        mask=frozen_bool(mask), contour=frozen(c.reshape(-1, 2).astype(float)), area_px=area,
        centre_px=frozen(np.array([xs.mean(), ys.mean()])),
        equivalent_diameter_px=math.sqrt(4.0 * area / math.pi),
        difference=frozen_bool(open3(np.abs(diff) > thr)), suppressed=frozen_bool(suppressed),
        hand=frozen_bool(m.hand), threshold_grey=thr, gain=gain, notes=notes,
        silhouette=frozen_bool(region), face_grey=fc.grey, face_noise_grey=fc.noise_grey,
    )  # fmt: skip
