"""Image analysis of the handling part of the paper (Sections 6-7): colour segmentation of
the overhead image, the grasp line of a region, shape description and matching. NumPy and
OpenCV only, on images and masks; no bus, no simulator (the maths layer, beside
:mod:`vservo.vs`). Pure functions: arrays in, frozen dataclasses out.

One concept per module:

* :mod:`~vservo.vision.overhead` -- Section 6's segmentation of the overhead colour image
  (RGB, as the image server's ``ColourFrame`` carries it) on U and V only, against the
  table's chroma estimated from the image itself: regions with polygon, centre of gravity,
  area, mean colour;
* :mod:`~vservo.vision.grasp` -- the grasp line: jaws parallel to the longest polygon edge,
  closing along its normal, at the centre of gravity; round regions flagged;
* :mod:`~vservo.vision.ar_shape` -- Dubois and Glanz's autoregressive boundary descriptor
  (the paper's ref. [3]), invariant to translation, rotation, starting point and scale;
* :mod:`~vservo.vision.matching` -- the nearest hole for a peg, its distances and margin,
  refused below a margin (:class:`NoMatchError`); an optional metric-size term;
* :mod:`~vservo.vision.peers` -- Hu moments and ``cv2.matchShapes`` on the same masks;
* :mod:`~vservo.vision.shapes`, :mod:`~vservo.vision.confusion` -- the synthetic shape set
  and the confusion of the three methods over it
  (``python -m vservo.vision.confusion``);
* :mod:`~vservo.vision.errors` -- the errors (root :class:`vservo.errors.VservoError`).
"""

from vservo.vision.ar_shape import (
    ArParams,
    ArShape,
    ar_descriptor,
    ar_descriptor_of_contour,
    ar_descriptor_of_radii,
    ar_distance,
    largest_contour,
    radius_sequence,
)
from vservo.vision.errors import NoMatchError, SegmentationError, ShapeError, VisionError
from vservo.vision.grasp import (
    ROUND_SPREAD,
    GraspLine,
    grasp_line,
    grasp_of_region,
    wrap_line_angle,
)
from vservo.vision.matching import SIZE_WEIGHT, Candidate, HoleMatch, nearest_hole, sized_features
from vservo.vision.overhead import (
    ChannelOrder,
    Region,
    Segmentation,
    SegmentParams,
    TableChroma,
    estimate_table_chroma,
    segment_overhead,
    to_yuv,
)
from vservo.vision.peers import hu_distance, hu_features, match_shapes_distance
from vservo.vision.shapes import SHAPES, render_mask

__all__ = [
    "ROUND_SPREAD",
    "SHAPES",
    "SIZE_WEIGHT",
    "ArParams",
    "ArShape",
    "Candidate",
    "ChannelOrder",
    "GraspLine",
    "HoleMatch",
    "NoMatchError",
    "Region",
    "SegmentParams",
    "Segmentation",
    "SegmentationError",
    "ShapeError",
    "TableChroma",
    "VisionError",
    "ar_descriptor",
    "ar_descriptor_of_contour",
    "ar_descriptor_of_radii",
    "ar_distance",
    "estimate_table_chroma",
    "grasp_line",
    "grasp_of_region",
    "hu_distance",
    "hu_features",
    "largest_contour",
    "match_shapes_distance",
    "nearest_hole",
    "radius_sequence",
    "render_mask",
    "segment_overhead",
    "sized_features",
    "to_yuv",
    "wrap_line_angle",
]
