"""Names of every MJCF element of the simulated cell that other code may refer to.

The scene generator (:mod:`sim_robot.scene`) builds its MJCF from these constants, and
everything else (physics wrapper, truth, renderer, drivers) looks elements up by these names,
so a rename happens in one place only.

Conventions (see :mod:`sim_robot.scene` for the geometry):

* The world frame is the arm's base frame: origin at the arm base, Z up, metres.
* ``CAM_LEFT`` is the camera on the head's left as seen from the head looking at the
  working space (world -Y side at home), ``CAM_RIGHT`` on its right (+Y side).
* ``SITE_HAND_TIP`` is the tool centre point: midpoint between the two finger tips.
"""

from __future__ import annotations

# --- arm ------------------------------------------------------------------------------------
ARM_JOINTS: tuple[str, str, str, str, str, str] = (
    "arm_j1",  # waist, axis world Z
    "arm_j2",  # shoulder, horizontal
    "arm_j3",  # elbow, parallel to shoulder
    "arm_j4",  # forearm roll
    "arm_j5",  # wrist bend
    "arm_j6",  # flange roll
)
ARM_ACTUATORS: tuple[str, str, str, str, str, str] = (
    "act_arm_j1",
    "act_arm_j2",
    "act_arm_j3",
    "act_arm_j4",
    "act_arm_j5",
    "act_arm_j6",
)
ARM_BODY_BASE = "arm_base"
ARM_BODIES: tuple[str, str, str, str, str, str] = (
    "arm_link1",
    "arm_link2",
    "arm_link3",
    "arm_link4",
    "arm_link5",
    "arm_link6",
)

# --- gripper --------------------------------------------------------------------------------
PALM_BODY = "palm"
MARKER_BALL = "marker_ball"
"""The overhead calibration marker on the palm (sim_robot.scene.arm.MARKER_IN_TIP_FRAME_M)."""
FINGER_LEFT_BODY = "finger_left"  # on the hand's -Y side (tool frame)
FINGER_RIGHT_BODY = "finger_right"  # on the hand's +Y side (tool frame)
FINGER_BODIES: tuple[str, str] = (FINGER_LEFT_BODY, FINGER_RIGHT_BODY)
GRIPPER_JOINTS: tuple[str, str] = ("finger_left_slide", "finger_right_slide")
GRIPPER_ACTUATOR = "act_gripper"  # drives finger_left_slide; the right one follows (equality)
GRIPPER_EQUALITY = "finger_coupling"
FINGER_GEOMS: tuple[str, ...] = (
    "finger_left_bar",
    "finger_left_wedge",
    "finger_right_bar",
    "finger_right_wedge",
)
SITE_HAND_TIP = "hand_tip"

# --- stereo head ----------------------------------------------------------------------------
HEAD_PLATFORM_BODY = "head_platform"
HEAD_PAN_BODY = "head_pan_link"
HEAD_TILT_BODY = "head_bar"
CAM_LEFT_BODY = "cam_left_link"
CAM_RIGHT_BODY = "cam_right_link"
HEAD_PAN = "head_pan"
HEAD_TILT = "head_tilt"
VERGENCE_LEFT = "vergence_left"
VERGENCE_RIGHT = "vergence_right"
HEAD_JOINTS: tuple[str, str, str, str] = (HEAD_PAN, HEAD_TILT, VERGENCE_LEFT, VERGENCE_RIGHT)
HEAD_ACTUATORS: tuple[str, str, str, str] = (
    "act_head_pan",
    "act_head_tilt",
    "act_vergence_left",
    "act_vergence_right",
)

# --- cameras --------------------------------------------------------------------------------
CAM_LEFT = "left"
CAM_RIGHT = "right"
CAM_OVERHEAD = "overhead"
STEREO_CAMERAS: tuple[str, str] = (CAM_LEFT, CAM_RIGHT)

# --- light spot (mocap body) ----------------------------------------------------------------
LIGHT_SPOT = "light_spot"
LIGHT_SPOT_GEOM = "light_spot_geom"
LIGHT_LEVEL = "light_level"
"""Mocap body without geoms whose x coordinate is the lamps' brightness (1 = nominal)."""
SPECULAR_PROBE = "specular_probe"
SPECULAR_PROBE_GEOM = "specular_probe_geom"

# --- environment ----------------------------------------------------------------------------
TABLE = "table"
BACK_WALL = "back_wall"
"""A textured wall behind the arm (only in a scene with textures)."""

# --- board with holes (one free body: plate on a stand) -------------------------------------
BOARD = "board"
BOARD_PLATE_GEOM = "board_plate"
HOLE_CIRCLE_LARGE = "hole_circle_large"
HOLE_CIRCLE_SMALL = "hole_circle_small"
HOLE_SQUARE = "hole_square"
HOLE_RECTANGLE = "hole_rectangle"
HOLE_TRIANGLE = "hole_triangle"
HOLE_CROSS = "hole_cross"
"""A distractor hole no peg fits (a plus sign)."""
HOLE_ELL = "hole_ell"
"""A distractor hole no peg fits (an L)."""
BOARD_HOLES: tuple[str, ...] = (
    HOLE_CIRCLE_LARGE,
    HOLE_CIRCLE_SMALL,
    HOLE_SQUARE,
    HOLE_RECTANGLE,
    HOLE_TRIANGLE,
    HOLE_CROSS,
    HOLE_ELL,
)
"""Names of the dark inset geoms marking the hole openings (and of their sites, same name, at
each opening's centre of area); a hole built of two boxes (cross, L) names its second box
``<name>_2``."""

# --- pegs and other objects (free bodies on the table) ---------------------------------------
PEG_CYLINDER_SMALL = "peg_cylinder_small"
PEG_CYLINDER_LARGE = "peg_cylinder_large"
PEG_CUBOID_SQUARE = "peg_cuboid_square"
PEG_CUBOID_FLAT = "peg_cuboid_flat"
PEGS_CYLINDER: tuple[str, str] = (PEG_CYLINDER_SMALL, PEG_CYLINDER_LARGE)
PEGS_CUBOID: tuple[str, str] = (PEG_CUBOID_SQUARE, PEG_CUBOID_FLAT)
PEGS: tuple[str, str, str, str] = (*PEGS_CYLINDER, *PEGS_CUBOID)
OBJ_HEXAGON = "obj_hexagon"
OBJ_PRISM = "obj_prism"
OBJ_BLOCK = "obj_block"
OTHER_OBJECTS: tuple[str, str, str] = (OBJ_HEXAGON, OBJ_PRISM, OBJ_BLOCK)
TABLE_OBJECTS: tuple[str, ...] = (*PEGS, *OTHER_OBJECTS)
"""Every free body that starts on the table in the objects area (seen by the overhead cam)."""
