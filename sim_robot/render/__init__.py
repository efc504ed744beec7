"""Headless rendering of the cell as its cameras see it (split by concern).

:mod:`.renderer` (:class:`StereoRenderer`: OpenGL, the light level, the stereo pipeline),
:mod:`.spot` (the light spot with exact pixel coverage), :mod:`.defocus` (thin lens),
:mod:`.distortion` (radial lens distortion by remapping), :mod:`.sensor` (noise and 8-bit
quantisation). The public names are re-exported here.
"""

from sim_robot.render.defocus import DEPTH_DILATE_PX, SIGMA_LEVELS_PX, blur_sigma_px, defocus
from sim_robot.render.distortion import Distorter, distort_points, undistort_points
from sim_robot.render.renderer import StereoRenderer
from sim_robot.render.sensor import SensorNoise, quantise
from sim_robot.render.spot import SPOT_GREY, SPOT_SUBSAMPLES, composite_spot

__all__ = [
    "DEPTH_DILATE_PX",
    "SIGMA_LEVELS_PX",
    "SPOT_GREY",
    "SPOT_SUBSAMPLES",
    "Distorter",
    "SensorNoise",
    "StereoRenderer",
    "blur_sigma_px",
    "composite_spot",
    "defocus",
    "distort_points",
    "quantise",
    "undistort_points",
]
