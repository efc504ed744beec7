"""Image analysis of the handling part of the paper (Sections 6-7): colour segmentation of
the overhead image, the grasp line of a region, shape description and matching. NumPy and
OpenCV only, on images and masks; no bus, no simulator (the maths layer, beside
:mod:`vservo.vs`)."""
