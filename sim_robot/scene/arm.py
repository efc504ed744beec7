"""MJCF of the 6R arm and its parallel-jaw gripper (nominal, or with a kinematic error).

* Six revolute joints in a PUMA / Staubli RX90 layout without offsets (waist, shoulder,
  elbow, spherical wrist): shoulder at 0.45 m, upper arm 0.45 m, forearm 0.45 m, wrist
  centre to flange 0.08 m, flange to finger tips 0.105 m. With the fingers pointing straight
  down the wrist centre stays 0.185 m above the tip, so the whole working space is reached
  with the elbow j3 bent between ~70 and ~117 deg and the wrist bend j5 between ~42 and
  ~78 deg (|j1|, |j6| <= 24 deg, j4 = 0): far from the elbow and wrist singularities
  (Jacobian condition number < 10) and from the joint limits. Gravity is compensated on
  every moving body (``gravcomp``), the position servos are stiff and critically damped
  with a large reflected motor inertia (``armature``), so a target is held with
  (numerically) zero steady-state error. Arm links do not collide (only palm and fingers).
* Gripper: one degree of freedom (two slide joints coupled by a joint equality, one
  position actuator), opening 0-80 mm between the inner finger faces. Black fingers
  (rgba 0.03, no specular), 10 mm wide (tool y), 10 mm thick (tool x, towards the cameras),
  65 mm long. Each ends in a wedge (inline convex mesh) whose faces rise at 72 deg or more,
  steeper than any viewing elevation. By default the wedge is a knife edge in the finger's
  centre plane (tool x = 0): seen from above the lowest silhouette point is exactly at the
  hand tip's height. With ``finger_end_face_m`` > 0 (realistic: 3 mm) the wedge ends in a
  flat face of that thickness instead, as a real finger does; the cameras, 15-20 deg above,
  then see its front edge as the lowest point, half the face thickness nearer to them.
* Hand tip (``SITE_HAND_TIP``): the midpoint between the two finger tips (the centres of the
  knife edges or end faces), on the hand axis; the coupling keeps the fingers symmetric, so
  it is the midpoint at every opening. Site frame = tool frame: z along the fingers, y along
  the opening direction, x = y cross z.
* A :class:`~sim_robot.kinematic_error.KinematicError` shifts the link lengths (body
  positions), the joint zeros (joint ``ref``) and the base (pose of the base body); the
  hand-tip site moves with the tool-length error, so it stays between the real finger tips.
"""

from __future__ import annotations

import math

from sim_robot import names as N
from sim_robot.kinematic_error import KinematicError
from sim_robot.scene.layout import fmt as _f

SHOULDER_HEIGHT_M = 0.45
UPPER_ARM_M = 0.45
FOREARM_M = 0.45  # elbow axis to wrist centre
FOREARM_ROLL_AT_M = 0.24  # elbow axis to the forearm roll joint j4
WRIST_TO_FLANGE_M = 0.08
PALM_THICKNESS_M = 0.04
FINGER_BAR_LENGTH_M = 0.050
FINGER_WEDGE_LENGTH_M = 0.015
FINGER_LENGTH_M = FINGER_BAR_LENGTH_M + FINGER_WEDGE_LENGTH_M
FINGER_WIDTH_M = 0.010  # along the opening direction (tool y, world Y at R_DOWN)
FINGER_THICKNESS_M = 0.010  # along tool x (towards the cameras at R_DOWN)
GRIPPER_MAX_OPENING_M = 0.080
TOOL_LENGTH_M = WRIST_TO_FLANGE_M + PALM_THICKNESS_M + FINGER_LENGTH_M
MARKER_BALL_RADIUS_M = 0.012
"""The overhead camera's calibration marker: a ball of this radius (``marker`` material) ..."""
MARKER_REACH_M = 0.15
"""... on a rod from the palm, this far behind the hand axis along +tool x (away from the
stereo cameras at R_DOWN, at the palm's mid-height): from above, the forearm hides the palm (it
reaches the wrist over it), the ball it does not when tool x is turned across the forearm
(:mod:`vservo.vision.markers`). A real cell's calibration marker, bolted to the gripper."""
MARKER_IN_TIP_FRAME_M = (MARKER_REACH_M, 0.0, -(PALM_THICKNESS_M / 2 + FINGER_LENGTH_M))
"""The ball's centre in the hand-tip (tool) frame, nominal: the gripper's data sheet (the
arm's tool-length error moves the real one with the fingers)."""
"""Wrist centre to hand tip along the tool z axis (0.185 m)."""

JOINT_LIMITS_RAD: dict[str, tuple[float, float]] = {  # RX90-like
    "j1": (-math.radians(170), math.radians(170)),
    "j2": (-math.radians(125), math.radians(125)),
    "j3": (-math.radians(145), math.radians(145)),
    "j4": (-math.radians(270), math.radians(270)),  # RX90: J4 and J6 +-270 deg
    "j5": (-math.radians(120), math.radians(120)),
    "j6": (-math.radians(270), math.radians(270)),
}


def wedge_vertices(end_face_m: float = 0.0) -> str:
    """The wedge at one finger's end in the finger-body frame, centred at y = 0.

    Top rectangle at the end of the bar (z = bar length, full thickness in x); at the finger
    length either a knife edge at x = 0 (``end_face_m`` = 0) or a flat end face from
    x = -end_face_m/2 to +end_face_m/2: the lowest edge or face is centred on the finger's
    centre plane x = 0.
    """
    t = 0.5 * FINGER_THICKNESS_M
    w = 0.5 * FINGER_WIDTH_M
    z0 = FINGER_BAR_LENGTH_M
    z1 = FINGER_LENGTH_M
    e = 0.5 * end_face_m
    pts = [(t, w, z0), (t, -w, z0), (-t, w, z0), (-t, -w, z0)]
    if e > 0.0:
        pts += [(e, w, z1), (e, -w, z1), (-e, w, z1), (-e, -w, z1)]
    else:
        pts += [(0.0, w, z1), (0.0, -w, z1)]
    return " ".join(_f(*p) for p in pts)


def _joint(name: str, axis: str, lim: tuple[float, float], zero_rad: float, extra: str) -> str:
    ref = f' ref="{_f(-zero_rad)}"' if zero_rad else ""
    return f'<joint name="{name}" axis="{axis}" range="{_f(*lim)}"{ref} {extra}/>'


def _finger(body: str, joint: str, sign: int, tool_z: float) -> str:
    ft = FINGER_THICKNESS_M / 2
    fw = FINGER_WIDTH_M / 2
    bar_h = FINGER_BAR_LENGTH_M / 2
    jopen = GRIPPER_MAX_OPENING_M / 2
    side = "left" if sign < 0 else "right"
    return f"""
                    <body name="{body}" pos="0 0 {_f(tool_z)}" gravcomp="1">
                      <joint name="{joint}" type="slide" axis="0 {sign} 0"
                             range="0 {_f(jopen)}" armature="0.05" damping="1"/>
                      <geom name="finger_{side}_bar" type="box" size="{_f(ft, fw, bar_h)}"
                            pos="0 {_f(sign * fw)} {_f(bar_h)}" material="finger" mass="0.04"
                            class="collide"/>
                      <geom name="finger_{side}_wedge" type="mesh" mesh="finger_wedge"
                            pos="0 {_f(sign * fw)} 0" material="finger" mass="0.01"
                            class="collide"/>
                    </body>"""


def _marker() -> str:
    """The calibration ball on its rod, in the palm body's frame (palm top at z = 0)."""
    z = PALM_THICKNESS_M / 2
    return f"""
                    <geom name="marker_rod" type="capsule" size="0.004"
                          fromto="0.025 0 {_f(z)} {_f(MARKER_REACH_M)} 0 {_f(z)}"
                          material="wrist" mass="0.02"/>
                    <geom name="{N.MARKER_BALL}" type="sphere" size="{_f(MARKER_BALL_RADIUS_M)}"
                          pos="{_f(MARKER_REACH_M)} 0 {_f(z)}" material="marker" mass="0.01"/>"""


def arm_xml(err: KinematicError | None = None) -> str:
    """The arm's MJCF (a ``<body>`` tree for the worldbody); nominal unless ``err``."""
    e = err or KinematicError()
    lim = JOINT_LIMITS_RAD
    j = N.ARM_JOINTS
    b = N.ARM_BODIES
    z = e.joint_zero_rad
    shoulder = SHOULDER_HEIGHT_M + e.link("shoulder_height")
    upper = UPPER_ARM_M + e.link("upper_arm")
    fore = FOREARM_M - FOREARM_ROLL_AT_M + e.link("forearm")
    flange = WRIST_TO_FLANGE_M + e.link("wrist_flange")
    tool_z = PALM_THICKNESS_M + e.link("tool")
    tip_z = tool_z + FINGER_LENGTH_M
    base = f'pos="{_f(*e.base_offset_m)}" quat="{_f(*e.base_quat_wxyz())}"'
    fingers = _finger(N.FINGER_LEFT_BODY, N.GRIPPER_JOINTS[0], -1, tool_z) + _finger(
        N.FINGER_RIGHT_BODY, N.GRIPPER_JOINTS[1], 1, tool_z
    )
    roll_len = FOREARM_M - FOREARM_ROLL_AT_M - 0.045
    return f"""
    <body name="{N.ARM_BODY_BASE}" {base}>
      <geom name="arm_foot" type="cylinder" size="0.14 0.015" pos="0 0 0.015" material="arm"/>
      <body name="{b[0]}" gravcomp="1">
        {_joint(j[0], "0 0 1", lim["j1"], z[0], 'armature="4" damping="2"')}
        <geom type="cylinder" size="0.09 0.185" pos="0 0 0.215" material="arm" mass="15"/>
        <geom type="cylinder" size="0.085 0.09" pos="0 0 {_f(SHOULDER_HEIGHT_M)}"
              zaxis="0 1 0" material="arm" mass="4"/>
        <body name="{b[1]}" pos="0 0 {_f(shoulder)}" gravcomp="1">
          {_joint(j[1], "0 1 0", lim["j2"], z[1], 'armature="4" damping="2"')}
          <geom type="capsule" fromto="0 0 0 0 0 {_f(UPPER_ARM_M)}" size="0.06"
                material="arm" mass="10"/>
          <geom type="cylinder" size="0.07 0.075" pos="0 0 {_f(UPPER_ARM_M)}" zaxis="0 1 0"
                material="arm" mass="2"/>
          <body name="{b[2]}" pos="0 0 {_f(upper)}" gravcomp="1">
            {_joint(j[2], "0 1 0", lim["j3"], z[2], 'armature="3" damping="2"')}
            <geom type="capsule" fromto="0 0 0 0 0 {_f(FOREARM_ROLL_AT_M)}" size="0.046"
                  material="arm" mass="4"/>
            <body name="{b[3]}" pos="0 0 {_f(FOREARM_ROLL_AT_M)}" gravcomp="1">
              {_joint(j[3], "0 0 1", lim["j4"], z[3], 'armature="0.6" damping="0.5"')}
              <geom type="capsule" fromto="0 0 0 0 0 {_f(roll_len)}"
                    size="0.040" material="arm" mass="2"/>
              <body name="{b[4]}" pos="0 0 {_f(fore)}" gravcomp="1">
                {_joint(j[4], "0 1 0", lim["j5"], z[4], 'armature="0.6" damping="0.5"')}
                <geom type="cylinder" size="0.040 0.045" zaxis="0 1 0" material="wrist"
                      mass="1.2"/>
                <body name="{b[5]}" gravcomp="1">
                  {_joint(j[5], "0 0 1", lim["j6"], z[5], 'armature="0.4" damping="0.5"')}
                  <geom type="cylinder" fromto="0 0 0.03 0 0 {_f(WRIST_TO_FLANGE_M)}"
                        size="0.032" material="wrist" mass="0.5"/>
                  <body name="{N.PALM_BODY}" pos="0 0 {_f(flange)}" gravcomp="1">
                    <geom name="palm" type="box" size="0.025 0.06 {_f(PALM_THICKNESS_M / 2)}"
                          pos="0 0 {_f(PALM_THICKNESS_M / 2)}" material="wrist" mass="0.6"
                          class="collide"/>
                    <site name="{N.SITE_HAND_TIP}" pos="0 0 {_f(tip_z)}" size="0.002"
                          rgba="1 0 0 0"/>{_marker()}{fingers}
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""
