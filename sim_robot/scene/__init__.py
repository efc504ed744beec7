"""MJCF generator for the simulated robot cell (after Pauli: arm, stereo head, overhead camera).

Split by concern: :mod:`.config` (:class:`SceneConfig`, camera profiles, render samples),
:mod:`.realism` (the realism elements and their settings), :mod:`.layout` (head point,
working space, nominal head), the MJCF builders :mod:`.arm`, :mod:`.head`, :mod:`.board`,
:mod:`.objects`, :mod:`.textures`, and :mod:`.model` (:func:`build_scene_xml`,
:func:`load_model`, :func:`nominal_arm_model`). The public names are re-exported here.

Why the scene is built the way it is
------------------------------------
* **World frame == arm base frame** (origin at the arm base, Z up, metres). Every position the
  controller ever sees ("supplied by the control unit of the robot arm") is in this frame. With
  a kinematic error the real arm base is slightly off this frame, as a real arm's mounting is.
* **Working space** (paper, Section 10): a box of 200 x 400 x 200 mm (X depth, Y across the
  image, Z up) centred at ``ws_centre_base_m`` in front of the arm; the stereo head stands on
  its own platform 1.40 m from the box centre, 15 deg above horizontal (:mod:`.layout`,
  :mod:`.head`).
* **Arm and gripper** (:mod:`.arm`): a PUMA-like 6R arm, stiff position servos, gravity
  compensation; black fingers with knife-edge tips by default, or a flat end face; the hand
  tip is the site midway between the finger tips.
* **Background**: a very large light table plane and a uniform light skybox; arm links light
  grey, wrist and palm mid grey; the black fingers contrast strongly with whatever is behind
  them. Idealised by default: no shadows, no textures, no highlights, no multisampling, which
  keeps a 640x480 render at a few ms; each realism element turns one of these on
  (:mod:`.realism`).
* **Board** (:mod:`.board`) with visual-only holes, **objects** in saturated colours, the
  **light spot**, the **light level** and a **specular probe** on mocap bodies
  (:mod:`.objects`).
"""

from sim_robot.scene.arm import (
    FINGER_BAR_LENGTH_M,
    FINGER_LENGTH_M,
    FINGER_THICKNESS_M,
    FINGER_WEDGE_LENGTH_M,
    FINGER_WIDTH_M,
    FOREARM_M,
    GRIPPER_MAX_OPENING_M,
    PALM_THICKNESS_M,
    SHOULDER_HEIGHT_M,
    TOOL_LENGTH_M,
    UPPER_ARM_M,
    WRIST_TO_FLANGE_M,
)
from sim_robot.scene.board import BOARD_TOP_Z_M
from sim_robot.scene.config import (
    CAMERA_PROFILE_ENV,
    CAMERA_PROFILES,
    RENDER_SAMPLES_ENV,
    CameraSpec,
    SceneConfig,
    camera_profile,
    render_samples,
)
from sim_robot.scene.layout import head_position, nominal_head, ws_corners
from sim_robot.scene.model import (
    build_scene_xml,
    distortion_margin_px,
    load_model,
    nominal_arm_model,
)
from sim_robot.scene.objects import (
    LIGHT_LEVEL_Z_M,
    LIGHT_SPOT_GEOM_GROUP,
    LIGHT_SPOT_HIDDEN_BELOW_Z_M,
    LIGHT_SPOT_PARK_M,
    LIGHT_SPOT_RADIUS_M,
    SPECULAR_PROBE_PARK_M,
    SPECULAR_PROBE_RADIUS_M,
)
from sim_robot.scene.realism import (
    REALISM_ELEMENTS,
    RealismError,
    SensorModel,
    realism_elements,
    realism_fields,
)

__all__ = [
    "BOARD_TOP_Z_M",
    "CAMERA_PROFILES",
    "CAMERA_PROFILE_ENV",
    "FINGER_BAR_LENGTH_M",
    "FINGER_LENGTH_M",
    "FINGER_THICKNESS_M",
    "FINGER_WEDGE_LENGTH_M",
    "FINGER_WIDTH_M",
    "FOREARM_M",
    "GRIPPER_MAX_OPENING_M",
    "LIGHT_LEVEL_Z_M",
    "LIGHT_SPOT_GEOM_GROUP",
    "LIGHT_SPOT_HIDDEN_BELOW_Z_M",
    "LIGHT_SPOT_PARK_M",
    "LIGHT_SPOT_RADIUS_M",
    "PALM_THICKNESS_M",
    "REALISM_ELEMENTS",
    "RENDER_SAMPLES_ENV",
    "SHOULDER_HEIGHT_M",
    "SPECULAR_PROBE_PARK_M",
    "SPECULAR_PROBE_RADIUS_M",
    "TOOL_LENGTH_M",
    "UPPER_ARM_M",
    "WRIST_TO_FLANGE_M",
    "CameraSpec",
    "RealismError",
    "SceneConfig",
    "SensorModel",
    "build_scene_xml",
    "camera_profile",
    "distortion_margin_px",
    "head_position",
    "load_model",
    "nominal_arm_model",
    "nominal_head",
    "realism_elements",
    "realism_fields",
    "render_samples",
    "ws_corners",
]
