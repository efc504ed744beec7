"""MJCF generator for the simulated robot cell (after Pauli: arm, stereo head, overhead camera).

Why the scene is built the way it is
------------------------------------
* **World frame == arm base frame** (origin at the arm base, Z up, metres). Every position the
  controller ever sees ("supplied by the control unit of the robot arm") is in this frame.
* **Working space** (paper, Section 10): a box of 200 x 400 x 200 mm (X depth, Y across the
  image, Z up) centred at ``ws_centre_base_m`` in front of the arm; the stereo head stands on
  its own platform ``head_distance_m`` (1.40 m) from the box centre, ``head_elevation_deg``
  (15 deg) above horizontal, i.e. at ``ws_centre + d * (cos e, 0, sin e)``. It therefore looks
  along -X, slightly down, at the arm from the front.
* **Head chain**: fixed platform -> pan (axis world +Z) -> tilt (axis = head lateral axis) ->
  bar; the two cameras sit at +-baseline/2 along the bar's lateral axis, each on its own
  vergence hinge about the bar's up axis. The pan and tilt axes intersect at the head point
  and both camera optical centres lie on the tilt axis and on their own vergence axes, so tilt
  and vergence only rotate the cameras (no translation) and pan swings them about the
  vertical through the head point. This makes :func:`nominal_head` closed form.
* **Sign conventions** (home = all joints 0 = both cameras looking straight along -X,
  horizontal, image x to world +Y, image y (down) to world -Z):

  - pan > 0: right-hand rotation about world +Z, the head turns towards world -Y (to its
    left as seen from behind the cameras), image content moves to the right.
  - tilt > 0: the head looks DOWN (joint axis is the bar's -Y axis).
  - vergence > 0: INWARD (toe-in) for both cameras; the left camera turns towards +Y, the
    right camera towards -Y. The two hinges are separate joints but are always commanded
    with the same value (symmetric vergence).

* **Arm**: six revolute joints in a PUMA / Staubli RX90 layout without offsets (waist,
  shoulder, elbow, spherical wrist): shoulder at 0.45 m, upper arm 0.45 m, forearm 0.45 m,
  wrist centre to flange 0.08 m, flange to finger tips 0.105 m. With the fingers pointing
  straight down the wrist centre stays 0.185 m above the tip, so the whole working space is
  reached with the elbow j3 bent between ~70 and ~117 deg and the wrist bend j5 between ~42
  and ~78 deg (|j1|, |j6| <= 24 deg, j4 = 0): far from the elbow (stretched/folded) and wrist
  (j5 = 0) singularities (Jacobian condition number < 10) and from the joint limits.
  Gravity is compensated on every moving body (``gravcomp``) and the
  position servos are stiff and critically damped (``dampratio``) with a large reflected
  motor inertia (``armature``), so a target is held with (numerically) zero steady-state
  error. Arm links do not collide (only palm and fingers do).
* **Gripper**: one degree of freedom (two slide joints coupled by a joint equality so the
  fingers stay symmetric, one position actuator), opening 0-80 mm between the inner finger
  faces. Fingers are black (rgba 0.03, no specular) bars 10 mm wide (Y, across the image),
  10 mm thick (X, towards the cameras) and 65 mm long. Each finger ends in a knife-edge
  wedge (inline convex mesh) whose lowest edge lies in the finger's centre plane (tool x = 0):
  seen from above (the cameras look down by 15-20 deg) the lowest silhouette point of a
  finger is this edge, exactly at the hand tip's height, without a bias of half the finger
  thickness times tan(elevation) that a flat bottom would give. The wedge faces rise at
  72 deg, steeper than any viewing elevation, so the edge itself is always the silhouette.
  Seen obliquely (up to ~14 deg sideways in the working space) a finger also shows a strip
  of its side face, so its apparent width grows from ~9 px by up to ~2 px; the knife edge
  itself always spans just the 10 mm width.
* **Hand tip** (``SITE_HAND_TIP``): the midpoint between the two finger tips (knife edges).
  It is a site on the palm on the hand axis at the knife-edge height; since the coupling keeps
  the fingers symmetric (to micrometres unless they are loaded unevenly) it is the midpoint
  at every opening. Site frame = tool frame: z along
  the fingers (out of the hand), y along the opening direction, x = y cross z.
* **Background**: a very large light, untextured table plane (the "table") and a uniform
  light skybox; arm links light grey, wrist and palm mid grey. The black fingers thus contrast
  strongly with whatever is behind them in both stereo images. No shadows and no
  multisampling (``shadowsize=0``, ``offsamples`` = ``SceneConfig.render_samples``, default
  0) keep a 640x480 render at a few ms.
* **Board**: one free body (plate on a stand, top surface at z = 0.22 m, just below the
  working space so both stereo cameras see it below the working-space image region). The
  holes are VISUAL ONLY: dark, 1 mm thin inset geoms (no collision) on the solid plate, and a
  site of the same name at each hole centre on the plate surface. Insertion is not simulated.
* **Objects**: two cylindrical and two cuboid pegs plus three other objects (ball, prism,
  block), free bodies with mass, in saturated colours (for U/V segmentation) on an objects area
  on the table beside the arm, reachable with the fingers down, outside the working space, and
  watched by an overhead colour camera looking straight down.
* **Light spot**: a mocap body carrying a 4 mm emissive white sphere (renders saturated, 255),
  placeable anywhere, hidden by parking it below the table (``LIGHT_SPOT_PARK_M``); the state
  "hidden" is thus part of ``mocap_pos`` (no model field changes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from sim_robot import names as N
from vservo.runtime.env import read_env

# --- fixed geometry of the arm and gripper (metres) -----------------------------------------
SHOULDER_HEIGHT_M = 0.45
UPPER_ARM_M = 0.45
FOREARM_M = 0.45  # elbow axis to wrist centre
WRIST_TO_FLANGE_M = 0.08
PALM_THICKNESS_M = 0.04
FINGER_BAR_LENGTH_M = 0.050
FINGER_WEDGE_LENGTH_M = 0.015
FINGER_LENGTH_M = FINGER_BAR_LENGTH_M + FINGER_WEDGE_LENGTH_M
FINGER_WIDTH_M = 0.010  # along the opening direction (tool y, world Y at R_DOWN)
FINGER_THICKNESS_M = 0.010  # along tool x (towards the cameras at R_DOWN)
GRIPPER_MAX_OPENING_M = 0.080
TOOL_LENGTH_M = WRIST_TO_FLANGE_M + PALM_THICKNESS_M + FINGER_LENGTH_M
"""Wrist centre to hand tip along the tool z axis (0.185 m)."""

BOARD_TOP_Z_M = 0.22
LIGHT_SPOT_RADIUS_M = 0.004
LIGHT_SPOT_PARK_M = (0.0, 0.0, -5.0)
"""Where the hidden light spot is parked (below the table plane)."""
LIGHT_SPOT_HIDDEN_BELOW_Z_M = -1.0
"""A light spot below this height counts as hidden. Visibility is encoded in the mocap
position alone, so mirroring ``qpos`` and ``mocap_pos`` into another process reproduces it."""
LIGHT_SPOT_GEOM_GROUP = 5
"""Geom group of the light spot: the stereo renderer leaves it out of the OpenGL pass and
composites the spot itself with exact pixel-area coverage (see :mod:`sim_robot.render`)."""


@dataclass(frozen=True)
class CameraSpec:
    """Pinhole camera with a centred sensor (MJCF ``focal``/``sensorsize``/``resolution``)."""

    focal_length_m: float = 0.017
    sensor_w_m: float = 0.0088
    sensor_h_m: float = 0.0066
    width_px: int = 640
    height_px: int = 480

    @property
    def pixel_pitch_m(self) -> float:
        """Horizontal pixel pitch (square pixels for the defaults: 13.75 um)."""
        return self.sensor_w_m / self.width_px


CAMERA_PROFILE_ENV = "VSERVO_CAMERA"
"""Environment variable naming the stereo cameras' profile (see :data:`CAMERA_PROFILES`)."""

CAMERA_PROFILES: dict[str, CameraSpec] = {
    # The paper's set-up: a 2/3"-class 8.8 x 6.6 mm sensor at 640 x 480 (13.75 um pixels);
    # with the 17 mm lens 1236 px focal length, 1.13 mm per pixel at the working-space
    # centre, half field of view 14.5 x 11.0 deg.
    "standard": CameraSpec(),
    # Section 10's Table 3 zooms out to 11.25 mm and pans by up to 25 deg: the goal is then
    # 25 deg off axis and the hand's start places up to ~8 deg beyond, more than the
    # standard sensor's 21.4 deg half field of view at 11.25 mm. A 4/3"-class
    # 17.6 x 13.2 mm sensor at 1280 x 960 keeps the 13.75 um pitch (same pixels per mm at
    # every focal length) and doubles the field: 38.0 x 30.4 deg half angles at 11.25 mm.
    "wide": CameraSpec(sensor_w_m=0.0176, sensor_h_m=0.0132, width_px=1280, height_px=960),
}


def camera_profile(name: str | None = None) -> CameraSpec:
    """The stereo cameras of profile ``name`` (default: ``$VSERVO_CAMERA`` or standard).

    Every simulated process (world, camera and arm drivers) builds ``SceneConfig()``, so
    the variable, inherited from the launcher, gives the whole cell the same cameras.
    """
    key = (name if name is not None else read_env().camera) or "standard"
    if key not in CAMERA_PROFILES:
        raise ValueError(
            f"unknown camera profile {key!r} (${CAMERA_PROFILE_ENV}); "
            f"valid: {', '.join(CAMERA_PROFILES)}"
        )
    return CAMERA_PROFILES[key]


RENDER_SAMPLES_ENV = "VSERVO_RENDER_SAMPLES"
"""Environment variable: multisamples per pixel of the offscreen renders (0 = none)."""


def render_samples(value: str | None = None) -> int:
    """Multisample anti-aliasing of the renders: ``$VSERVO_RENDER_SAMPLES`` or 0.

    A sensor integrates light over each pixel; a point-sampled render does not, so an edge
    nearly parallel to the pixel rows (the fingers' end) jumps from pixel to pixel and its
    sub-pixel position is lost (errors up to +-0.5 px). 4 samples bring the hand-tip
    error down about threefold at about twice the render time (measured in the README's
    Section 10 part). Off by default for speed; the Section 10 benchmark turns it on.
    """
    if value is None:
        return read_env().render_samples  # validated there, with the same messages
    try:
        n = int(value or 0)
    except ValueError:
        raise ValueError(f"${RENDER_SAMPLES_ENV} must be an integer, got {value!r}") from None
    if not 0 <= n <= 16:
        raise ValueError(f"${RENDER_SAMPLES_ENV} must be in [0, 16], got {n}")
    return n


def _overhead_default() -> CameraSpec:
    # 12 mm lens on a 1/2" colour sensor: from 1.0 m above the table it covers
    # 0.53 m (image x = world -Y) x 0.40 m (image y = world -X) of the table.
    return CameraSpec(focal_length_m=0.012, sensor_w_m=0.0064, sensor_h_m=0.0048)


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines the cell geometry; defaults reproduce the paper's set-up."""

    stereo: CameraSpec = field(default_factory=camera_profile)
    overhead: CameraSpec = field(default_factory=_overhead_default)
    baseline_m: float = 0.30
    ws_centre_base_m: tuple[float, float, float] = (0.55, 0.0, 0.45)
    ws_size_m: tuple[float, float, float] = (0.20, 0.40, 0.20)
    head_distance_m: float = 1.40
    head_elevation_deg: float = 15.0
    timestep_s: float = 0.002
    f_number: float = 1.4
    """A bright lens: its depth of field (blur circle <= 1 px) spans about -130..+125 mm
    around the working-space centre, so the field of sharp view is measurable in reach."""
    # Objects area on the table (z = 0) watched by the overhead camera (not in the ws).
    objects_area_centre_m: tuple[float, float] = (0.50, 0.45)
    objects_area_size_m: tuple[float, float] = (0.30, 0.40)
    overhead_height_m: float = 1.0
    render_samples: int = field(default_factory=render_samples)
    """Multisamples per pixel (MSAA) of the offscreen renders; see :func:`render_samples`."""


# --- derived geometry ---------------------------------------------------------------------


def head_position(cfg: SceneConfig) -> np.ndarray:
    """Head point (intersection of pan and tilt axes, midpoint of the baseline), base frame."""
    e = math.radians(cfg.head_elevation_deg)
    c = np.asarray(cfg.ws_centre_base_m, dtype=float)
    return c + cfg.head_distance_m * np.array([math.cos(e), 0.0, math.sin(e)])


def ws_corners(cfg: SceneConfig) -> np.ndarray:
    """The 8 corners of the working-space box, (8, 3), base frame."""
    c = np.asarray(cfg.ws_centre_base_m, dtype=float)
    h = 0.5 * np.asarray(cfg.ws_size_m, dtype=float)
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return c + signs * h


def nominal_head(cfg: SceneConfig) -> tuple[float, float, float]:
    """(pan, tilt, vergence) in rad that point BOTH optical axes through the ws centre.

    Signs: pan > 0 turns the head about world +Z (towards -Y), tilt > 0 looks down,
    vergence > 0 turns both cameras inward by the same angle. Exact (closed form) because the
    camera centres lie on the tilt and vergence axes: pan aims the head point at the centre,
    tilt equals the elevation of the centre seen from the head point, and each camera turns
    inward by asin((b/2) / |centre - camera|) (both camera centres and the ws centre then lie
    in the tilted bar plane).
    """
    h = head_position(cfg)
    w = np.asarray(cfg.ws_centre_base_m, dtype=float)
    d = w - h  # from head point to ws centre
    # Looking direction at pan psi (home -X): (-cos psi, -sin psi, 0)
    pan = math.atan2(-d[1], -d[0])
    horiz = math.hypot(d[0], d[1])
    tilt = math.atan2(-d[2], horiz)
    dist = float(np.linalg.norm(d))
    half_b = 0.5 * cfg.baseline_m
    vergence = math.atan2(half_b, dist)  # = asin(b/2 / sqrt(dist^2 + (b/2)^2))
    return pan, tilt, vergence


# --- MJCF generation ----------------------------------------------------------------------


def _f(*xs: float) -> str:
    return " ".join(f"{x:.9g}" for x in xs)


def _wedge_vertices() -> str:
    """Knife-edge wedge of one finger in the finger-body frame, centred at y = 0.

    Top rectangle at the end of the bar (z = bar length, full thickness in x), edge (x = 0)
    at z = finger length, i.e. the lowest edge lies in the finger's centre plane x = 0.
    """
    t = 0.5 * FINGER_THICKNESS_M
    w = 0.5 * FINGER_WIDTH_M
    z0 = FINGER_BAR_LENGTH_M
    z1 = FINGER_LENGTH_M
    pts = [
        (t, w, z0), (t, -w, z0), (-t, w, z0), (-t, -w, z0),
        (0.0, w, z1), (0.0, -w, z1),
    ]  # fmt: skip
    return " ".join(_f(*p) for p in pts)


def _prism_vertices(side: float, half_h: float) -> str:
    """Equilateral triangular prism centred at the origin, axis z, one vertex towards +x."""
    r = side / math.sqrt(3.0)
    pts = []
    for z in (-half_h, half_h):
        for k in range(3):
            a = 2.0 * math.pi * k / 3.0
            pts.append((r * math.cos(a), r * math.sin(a), z))
    return " ".join(_f(*p) for p in pts)


def _arm_xml() -> str:
    lim = {  # joint limits (rad), RX90-like
        "j1": (-math.radians(170), math.radians(170)),
        "j2": (-math.radians(125), math.radians(125)),
        "j3": (-math.radians(145), math.radians(145)),
        "j4": (-math.radians(180), math.radians(180)),
        "j5": (-math.radians(120), math.radians(120)),
        "j6": (-math.radians(270), math.radians(270)),
    }
    j = N.ARM_JOINTS
    b = N.ARM_BODIES
    ft = FINGER_THICKNESS_M / 2
    fw = FINGER_WIDTH_M / 2
    bar_h = FINGER_BAR_LENGTH_M / 2
    tip_z = PALM_THICKNESS_M + FINGER_LENGTH_M
    jopen = GRIPPER_MAX_OPENING_M / 2
    return f"""
    <body name="{N.ARM_BODY_BASE}" pos="0 0 0">
      <geom name="arm_foot" type="cylinder" size="0.14 0.015" pos="0 0 0.015" material="arm"/>
      <body name="{b[0]}" gravcomp="1">
        <joint name="{j[0]}" axis="0 0 1" range="{_f(*lim["j1"])}" armature="4" damping="2"/>
        <geom type="cylinder" size="0.09 0.185" pos="0 0 0.215" material="arm" mass="15"/>
        <geom type="cylinder" size="0.085 0.09" pos="0 0 {_f(SHOULDER_HEIGHT_M)}"
              zaxis="0 1 0" material="arm" mass="4"/>
        <body name="{b[1]}" pos="0 0 {_f(SHOULDER_HEIGHT_M)}" gravcomp="1">
          <joint name="{j[1]}" axis="0 1 0" range="{_f(*lim["j2"])}" armature="4" damping="2"/>
          <geom type="capsule" fromto="0 0 0 0 0 {_f(UPPER_ARM_M)}" size="0.06"
                material="arm" mass="10"/>
          <geom type="cylinder" size="0.07 0.075" pos="0 0 {_f(UPPER_ARM_M)}" zaxis="0 1 0"
                material="arm" mass="2"/>
          <body name="{b[2]}" pos="0 0 {_f(UPPER_ARM_M)}" gravcomp="1">
            <joint name="{j[2]}" axis="0 1 0" range="{_f(*lim["j3"])}" armature="3"
                   damping="2"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.24" size="0.046" material="arm"
                  mass="4"/>
            <body name="{b[3]}" pos="0 0 0.24" gravcomp="1">
              <joint name="{j[3]}" axis="0 0 1" range="{_f(*lim["j4"])}" armature="0.6"
                     damping="0.5"/>
              <geom type="capsule" fromto="0 0 0 0 0 {_f(FOREARM_M - 0.24 - 0.045)}"
                    size="0.040" material="arm" mass="2"/>
              <body name="{b[4]}" pos="0 0 {_f(FOREARM_M - 0.24)}" gravcomp="1">
                <joint name="{j[4]}" axis="0 1 0" range="{_f(*lim["j5"])}" armature="0.6"
                       damping="0.5"/>
                <geom type="cylinder" size="0.040 0.045" zaxis="0 1 0" material="wrist"
                      mass="1.2"/>
                <body name="{b[5]}" gravcomp="1">
                  <joint name="{j[5]}" axis="0 0 1" range="{_f(*lim["j6"])}" armature="0.4"
                         damping="0.5"/>
                  <geom type="cylinder" fromto="0 0 0.03 0 0 {_f(WRIST_TO_FLANGE_M)}"
                        size="0.032" material="wrist" mass="0.5"/>
                  <body name="{N.PALM_BODY}" pos="0 0 {_f(WRIST_TO_FLANGE_M)}" gravcomp="1">
                    <geom name="palm" type="box" size="0.025 0.06 {_f(PALM_THICKNESS_M / 2)}"
                          pos="0 0 {_f(PALM_THICKNESS_M / 2)}" material="wrist" mass="0.6"
                          class="collide"/>
                    <site name="{N.SITE_HAND_TIP}" pos="0 0 {_f(tip_z)}" size="0.002"
                          rgba="1 0 0 0"/>
                    <body name="{N.FINGER_LEFT_BODY}" pos="0 0 {_f(PALM_THICKNESS_M)}"
                          gravcomp="1">
                      <joint name="{N.GRIPPER_JOINTS[0]}" type="slide" axis="0 -1 0"
                             range="0 {_f(jopen)}" armature="0.05" damping="1"/>
                      <geom name="finger_left_bar" type="box" size="{_f(ft, fw, bar_h)}"
                            pos="0 {_f(-fw)} {_f(bar_h)}" material="finger" mass="0.04"
                            class="collide"/>
                      <geom name="finger_left_wedge" type="mesh" mesh="finger_wedge"
                            pos="0 {_f(-fw)} 0" material="finger" mass="0.01" class="collide"/>
                    </body>
                    <body name="{N.FINGER_RIGHT_BODY}" pos="0 0 {_f(PALM_THICKNESS_M)}"
                          gravcomp="1">
                      <joint name="{N.GRIPPER_JOINTS[1]}" type="slide" axis="0 1 0"
                             range="0 {_f(jopen)}" armature="0.05" damping="1"/>
                      <geom name="finger_right_bar" type="box" size="{_f(ft, fw, bar_h)}"
                            pos="0 {_f(fw)} {_f(bar_h)}" material="finger" mass="0.04"
                            class="collide"/>
                      <geom name="finger_right_wedge" type="mesh" mesh="finger_wedge"
                            pos="0 {_f(fw)} 0" material="finger" mass="0.01" class="collide"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""


def _camera_attrs(spec: CameraSpec) -> str:
    return (
        f'focal="{_f(spec.focal_length_m, spec.focal_length_m)}" '
        f'sensorsize="{_f(spec.sensor_w_m, spec.sensor_h_m)}" '
        f'resolution="{spec.width_px} {spec.height_px}"'
    )


def _head_xml(cfg: SceneConfig) -> str:
    h = head_position(cfg)
    hb = 0.5 * cfg.baseline_m
    cam = _camera_attrs(cfg.stereo)
    return f"""
    <body name="{N.HEAD_PLATFORM_BODY}" pos="{_f(*h)}">
      <geom type="cylinder" fromto="0.02 0 {_f(-h[2])} 0.02 0 -0.11" size="0.05"
            material="head"/>
      <geom type="box" size="0.06 0.06 0.03" pos="0.02 0 -0.08" material="head"/>
      <body name="{N.HEAD_PAN_BODY}" gravcomp="1">
        <joint name="{N.HEAD_PAN}" axis="0 0 1" range="-1.6 1.6" armature="0.3" damping="0.5"/>
        <geom type="box" size="0.03 0.05 0.01" pos="0.03 0 -0.04" material="head" mass="1"/>
        <body name="{N.HEAD_TILT_BODY}" gravcomp="1">
          <joint name="{N.HEAD_TILT}" axis="0 -1 0" range="-0.8 0.8" armature="0.3"
                 damping="0.5"/>
          <geom type="box" size="0.015 {_f(hb + 0.05)} 0.012" pos="0.05 0 0" material="head"
                mass="1"/>
          <body name="{N.CAM_LEFT_BODY}" pos="0 {_f(-hb)} 0" gravcomp="1">
            <joint name="{N.VERGENCE_LEFT}" axis="0 0 -1" range="-0.35 0.6" armature="0.02"
                   damping="0.05"/>
            <geom type="box" size="0.03 0.022 0.022" pos="0.035 0 0" material="head"
                  mass="0.3"/>
            <camera name="{N.CAM_LEFT}" pos="0 0 0" xyaxes="0 1 0 0 0 1" {cam}/>
          </body>
          <body name="{N.CAM_RIGHT_BODY}" pos="0 {_f(hb)} 0" gravcomp="1">
            <joint name="{N.VERGENCE_RIGHT}" axis="0 0 1" range="-0.35 0.6" armature="0.02"
                   damping="0.05"/>
            <geom type="box" size="0.03 0.022 0.022" pos="0.035 0 0" material="head"
                  mass="0.3"/>
            <camera name="{N.CAM_RIGHT}" pos="0 0 0" xyaxes="0 1 0 0 0 1" {cam}/>
          </body>
        </body>
      </body>
    </body>"""


def _board_xml(cfg: SceneConfig) -> str:
    cx, cy, _ = cfg.ws_centre_base_m
    top = BOARD_TOP_Z_M
    plate = (0.09, 0.15, 0.01)  # half sizes: 180 x 300 x 20 mm
    holes = [  # (name, y offset, geom xml without name/pos)
        (N.HOLE_CIRCLE_LARGE, -0.12, 'type="cylinder" size="0.0225 0.0005"'),
        (N.HOLE_CIRCLE_SMALL, -0.06, 'type="cylinder" size="0.0185 0.0005"'),
        (N.HOLE_SQUARE, 0.0, 'type="box" size="0.019 0.019 0.0005"'),
        (N.HOLE_RECTANGLE, 0.06, 'type="box" size="0.0165 0.024 0.0005"'),
        (N.HOLE_TRIANGLE, 0.12, 'type="mesh" mesh="hole_triangle"'),
    ]
    hole_xml = "\n".join(
        f'        <geom name="{n}" {g} pos="0 {_f(y)} 0" material="hole"/>\n'
        f'        <site name="{n}" pos="0 {_f(y)} 0" size="0.002" rgba="0 0 0 0"/>'
        for n, y, g in holes
    )
    return f"""
    <body name="{N.BOARD}" pos="{_f(cx, cy, top)}">
      <freejoint name="{N.BOARD}_free"/>
      <geom name="{N.BOARD_PLATE_GEOM}" type="box" size="{_f(*plate)}" pos="0 0 {_f(-plate[2])}"
            material="board" mass="1.5" class="collide"/>
      <geom type="box" size="0.02 0.02 {_f((top - 0.04) / 2)}" pos="0 0 {_f(-(top + 0.0) / 2)}"
            material="stand" mass="0.5" class="collide"/>
      <geom type="box" size="0.10 0.12 0.01" pos="0 0 {_f(-top + 0.01)}" material="stand"
            mass="6" class="collide"/>
{hole_xml}
    </body>"""


def _objects_xml(cfg: SceneConfig) -> str:
    ax, ay = cfg.objects_area_centre_m
    objs = [  # name, dx, dy, yaw_deg, geom attrs, half height, material
        (N.PEG_CYLINDER_SMALL, -0.09, -0.12, 0, 'type="cylinder" size="0.015 0.03"', 0.03,
         "red"),
        (N.PEG_CYLINDER_LARGE, -0.09, 0.02, 0, 'type="cylinder" size="0.02 0.025"', 0.025,
         "blue"),
        (N.PEG_CUBOID_SQUARE, 0.01, -0.12, 20, 'type="box" size="0.015 0.015 0.03"', 0.03,
         "green"),
        (N.PEG_CUBOID_FLAT, 0.01, 0.02, -35, 'type="box" size="0.02 0.0125 0.03"', 0.03,
         "yellow"),
        (N.OBJ_BALL, 0.09, -0.12, 0, 'type="sphere" size="0.02"', 0.02, "orange"),
        (N.OBJ_PRISM, 0.09, 0.02, 10, 'type="mesh" mesh="prism"', 0.02, "purple"),
        (N.OBJ_BLOCK, 0.0, 0.14, 60, 'type="box" size="0.05 0.02 0.015"', 0.015, "cyan"),
    ]  # fmt: skip
    out = []
    for name, dx, dy, yaw, g, hz, mat in objs:
        a = math.radians(yaw) / 2
        out.append(
            f'    <body name="{name}" pos="{_f(ax + dx, ay + dy, hz)}" '
            f'quat="{_f(math.cos(a), 0, 0, math.sin(a))}">\n'
            f'      <freejoint name="{name}_free"/>\n'
            f'      <geom name="{name}" {g} material="{mat}" density="700" class="collide"/>\n'
            f"    </body>"
        )
    return "\n".join(out)


def build_scene_xml(cfg: SceneConfig) -> str:
    """Generate the complete MJCF of the cell as a string (see the module docstring)."""
    off_w = max(cfg.stereo.width_px, cfg.overhead.width_px)
    off_h = max(cfg.stereo.height_px, cfg.overhead.height_px)
    ax, ay = cfg.objects_area_centre_m
    ov = _camera_attrs(cfg.overhead)
    return f"""<mujoco model="vservo_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(cfg.timestep_s)}" integrator="implicitfast" cone="elliptic"
          impratio="10"/>
  <statistic extent="2" center="0.8 0 0.4"/>
  <visual>
    <global offwidth="{off_w}" offheight="{off_h}"/>
    <quality shadowsize="0" offsamples="{cfg.render_samples}"/>
    <map znear="0.01" zfar="30"/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.30 0.30 0.30" specular="0 0 0"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="collide">
      <geom contype="1" conaffinity="1" condim="4" friction="1 0.01 0.001"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="flat" rgb1="0.86 0.86 0.86"
             rgb2="0.86 0.86 0.86" width="16" height="16"/>
    <material name="table" rgba="0.80 0.80 0.78 1" specular="0" shininess="0"/>
    <material name="arm" rgba="0.80 0.80 0.82 1" specular="0.1" shininess="0.1"/>
    <material name="wrist" rgba="0.42 0.42 0.44 1" specular="0" shininess="0"/>
    <material name="finger" rgba="0.03 0.03 0.03 1" specular="0" shininess="0"/>
    <material name="head" rgba="0.30 0.30 0.32 1" specular="0.1"/>
    <material name="board" rgba="0.72 0.58 0.40 1" specular="0" shininess="0"/>
    <material name="stand" rgba="0.74 0.74 0.72 1" specular="0" shininess="0"/>
    <material name="hole" rgba="0.10 0.10 0.10 1" specular="0" shininess="0"/>
    <material name="spot" rgba="1 1 1 1" emission="1" specular="0" shininess="0"/>
    <material name="red" rgba="0.85 0.12 0.10 1" specular="0.2"/>
    <material name="blue" rgba="0.10 0.25 0.85 1" specular="0.2"/>
    <material name="green" rgba="0.10 0.70 0.20 1" specular="0.2"/>
    <material name="yellow" rgba="0.95 0.85 0.10 1" specular="0.2"/>
    <material name="orange" rgba="0.95 0.50 0.05 1" specular="0.2"/>
    <material name="purple" rgba="0.55 0.15 0.70 1" specular="0.2"/>
    <material name="cyan" rgba="0.05 0.75 0.80 1" specular="0.2"/>
    <mesh name="finger_wedge" vertex="{_wedge_vertices()}"/>
    <mesh name="hole_triangle" vertex="{_prism_vertices(0.050, 0.0005)}"/>
    <mesh name="prism" vertex="{_prism_vertices(0.05, 0.02)}"/>
  </asset>
  <worldbody>
    <light name="top" directional="true" pos="0.5 0 3" dir="0 0 -1"
           diffuse="0.30 0.30 0.30" specular="0 0 0" castshadow="false"/>
    <light name="front" directional="true" pos="2 0 2" dir="-1 0 -0.6"
           diffuse="0.15 0.15 0.15" specular="0 0 0" castshadow="false"/>
    <geom name="{N.TABLE}" type="plane" size="25 25 5" material="table" class="collide"/>
    <camera name="{N.CAM_OVERHEAD}" pos="{_f(ax, ay, cfg.overhead_height_m)}"
            xyaxes="0 -1 0 1 0 0" {ov}/>
    <body name="{N.LIGHT_SPOT}" mocap="true" pos="{_f(*LIGHT_SPOT_PARK_M)}">
      <geom name="{N.LIGHT_SPOT_GEOM}" type="sphere" size="{_f(LIGHT_SPOT_RADIUS_M)}"
            material="spot" group="{LIGHT_SPOT_GEOM_GROUP}"/>
    </body>
{_arm_xml()}
{_head_xml(cfg)}
{_board_xml(cfg)}
{_objects_xml(cfg)}
  </worldbody>
  <contact>
    <exclude body1="{N.FINGER_LEFT_BODY}" body2="{N.FINGER_RIGHT_BODY}"/>
  </contact>
  <equality>
    <joint name="{N.GRIPPER_EQUALITY}" joint1="{N.GRIPPER_JOINTS[1]}"
           joint2="{N.GRIPPER_JOINTS[0]}" polycoef="0 1 0 0 0" solref="0.004 1"/>
  </equality>
  <actuator>
{_actuators_xml()}
  </actuator>
</mujoco>
"""


def _actuators_xml() -> str:
    lines = []
    kp_arm = (8000.0, 8000.0, 6000.0, 1200.0, 1200.0, 800.0)
    for act, jnt, kp in zip(N.ARM_ACTUATORS, N.ARM_JOINTS, kp_arm, strict=True):
        lines.append(f'    <position name="{act}" joint="{jnt}" kp="{_f(kp)}" dampratio="1"/>')
    lines.append(
        f'    <position name="{N.GRIPPER_ACTUATOR}" joint="{N.GRIPPER_JOINTS[0]}" kp="2000" '
        f'dampratio="1" ctrlrange="0 {_f(GRIPPER_MAX_OPENING_M / 2)}" forcerange="-40 40"/>'
    )
    kp_head = (600.0, 600.0, 60.0, 60.0)
    for act, jnt, kp in zip(N.HEAD_ACTUATORS, N.HEAD_JOINTS, kp_head, strict=True):
        lines.append(f'    <position name="{act}" joint="{jnt}" kp="{_f(kp)}" dampratio="1"/>')
    return "\n".join(lines)


def load_model(cfg: SceneConfig | None = None) -> mujoco.MjModel:
    """Compile the cell for ``cfg`` (defaults if None)."""
    return mujoco.MjModel.from_xml_string(build_scene_xml(cfg or SceneConfig()))
