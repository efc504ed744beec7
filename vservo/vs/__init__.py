"""The servoing maths of the paper: NumPy (and OpenCV for one decomposition) and nothing else.

One concept per module:

* :mod:`~vservo.vs.projection` -- projection and its Jacobian (eqs. 6-9), the stacked
  stereo Jacobian (11), the scale of M, the image centre;
* :mod:`~vservo.vs.linalg` -- condition number and the guarded pseudo-inverse (12);
* :mod:`~vservo.vs.dlt` -- the robust DLT estimate of M (Section 4);
* :mod:`~vservo.vs.lines` -- lines, optical axes, camera rays, triangulation (Sections 5, 10);
* :mod:`~vservo.vs.decompose` -- K, R, C of an M (the only OpenCV user);
* :mod:`~vservo.vs.law` -- transition (1), control law (10), overshoot detection;
* :mod:`~vservo.vs.gains`, :mod:`~vservo.vs.broyden` -- error-dependent servo factors and
  the Broyden Jacobian update;
* :mod:`~vservo.vs.task`, :mod:`~vservo.vs.records`, :mod:`~vservo.vs.loop` -- a servo task,
  what a run records, and the perception-action loop of equations 1-3;
* :mod:`~vservo.vs.tasks` -- the paper's tasks (plane, point, stereo point, scalar servo);
* :mod:`~vservo.vs.arrays`, :mod:`~vservo.vs.exceptions` -- array types and errors.
"""

from vservo.vs.arrays import BoolArray, FloatArray
from vservo.vs.broyden import BroydenConfig
from vservo.vs.decompose import CameraParams, decompose
from vservo.vs.dlt import MIN_DLT_SAMPLES, DltResult, estimate_projection
from vservo.vs.exceptions import DegenerateSampleSetError, GeometryError, PrincipalPlaneError
from vservo.vs.gains import AdaptiveGain, ApproachGain
from vservo.vs.law import ControlFn, TransitionFn, control_law, overshoot_detected, transition_add
from vservo.vs.linalg import DEFAULT_MAX_CONDITION, condition_number, pinv, restrict_columns
from vservo.vs.lines import (
    Line,
    back_project_ray,
    line_angle_deg,
    line_closest_distance,
    line_distance_at,
    optical_axis,
    principal_ray,
    triangulate,
)
from vservo.vs.loop import run_servo
from vservo.vs.projection import (
    image_center,
    jacobian,
    normalize_projection,
    project,
    stacked_jacobian,
)
from vservo.vs.records import CycleRecord, Measurement, MeasurementFn, ServoOutcome, ServoResult
from vservo.vs.task import JacobianFn, ServoTask, StateVector
from vservo.vs.tasks import (
    plane_servo_task,
    plane_state_to_point,
    point_task,
    scalar_task,
    stereo_point_task,
)

__all__ = [
    "DEFAULT_MAX_CONDITION",
    "MIN_DLT_SAMPLES",
    "AdaptiveGain",
    "ApproachGain",
    "BoolArray",
    "BroydenConfig",
    "CameraParams",
    "ControlFn",
    "CycleRecord",
    "DegenerateSampleSetError",
    "DltResult",
    "FloatArray",
    "GeometryError",
    "JacobianFn",
    "Line",
    "Measurement",
    "MeasurementFn",
    "PrincipalPlaneError",
    "ServoOutcome",
    "ServoResult",
    "ServoTask",
    "StateVector",
    "TransitionFn",
    "back_project_ray",
    "condition_number",
    "control_law",
    "decompose",
    "estimate_projection",
    "image_center",
    "jacobian",
    "line_angle_deg",
    "line_closest_distance",
    "line_distance_at",
    "normalize_projection",
    "optical_axis",
    "overshoot_detected",
    "pinv",
    "plane_servo_task",
    "plane_state_to_point",
    "point_task",
    "principal_ray",
    "project",
    "restrict_columns",
    "run_servo",
    "scalar_task",
    "stacked_jacobian",
    "stereo_point_task",
    "transition_add",
    "triangulate",
]
