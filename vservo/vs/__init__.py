"""The servoing maths of the paper: NumPy (and OpenCV for one decomposition) and nothing else.

Projection and its Jacobian (eqs. 6-9), the stacked stereo Jacobian (11), the pseudo-inverse
(12), the DLT estimate of M (Section 4), lines and optical axes (Section 5), the control law
(10), gains, Broyden updates and the perception-action loop of equations 1-3.
"""

from vservo.vs.geometry import *  # noqa: F403
from vservo.vs.geometry import __all__ as _geometry_all
from vservo.vs.servo import *  # noqa: F403
from vservo.vs.servo import __all__ as _servo_all

__all__ = [*_geometry_all, *_servo_all]
