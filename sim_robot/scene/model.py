"""The cell's complete MJCF and its compiled model.

* :func:`load_model` compiles the scene of a :class:`SceneConfig` with the NOMINAL arm unless
  it is given a :class:`~sim_robot.kinematic_error.KinematicError` explicitly: only the
  world's physics (:class:`sim_robot.physics.CellPhysics`) passes one. The arm driver builds
  its kinematics with :func:`nominal_arm_model`, which cannot take one, so the control
  unit's model never picks up the perturbation, whatever the config says.
* Lighting: a uniform light skybox, an ambient headlight and two directional lamps (top,
  front). Idealised: no shadows, no specular (``shadowsize=0``). With ``cfg.shadows`` the top
  lamp casts shadows (map ``SHADOW_MAP_PX``); ``cfg.lamp_specular`` gives the lamps a
  specular part (highlights).
* Background: a very large light, untextured table plane; with ``cfg.textures`` a grained
  table top and a plaster wall 2.5 m behind the arm (its foot, the horizon of the images,
  then lies just above the working space seen from the nominal head;
  :mod:`sim_robot.scene.textures`).
* ``offsamples`` = ``cfg.render_samples`` (MSAA); the offscreen buffer is large enough for
  the stereo render plus the margin a lens distortion needs (:mod:`sim_robot.render`).
"""

from __future__ import annotations

import mujoco

from sim_robot import names as N
from sim_robot.kinematic_error import KinematicError
from sim_robot.scene.arm import GRIPPER_MAX_OPENING_M, arm_xml, wedge_vertices
from sim_robot.scene.board import TRIANGLE_HOLE_SIDE_M, board_xml
from sim_robot.scene.config import SceneConfig
from sim_robot.scene.head import camera_attrs, head_xml
from sim_robot.scene.layout import fmt as _f
from sim_robot.scene.objects import (
    HEXAGON_RADIUS_M,
    PRISM_HALF_HEIGHT_M,
    PRISM_SIDE_M,
    mocap_xml,
    ngon_prism_vertices,
    objects_xml,
    prism_vertices,
)
from sim_robot.scene.realism import SHADOW_CLIP, SHADOW_MAP_PX, lens_margin_px
from sim_robot.scene.textures import (
    TABLE_REPEAT_PER_M,
    TABLE_TEXTURE,
    WALL_REPEAT_PER_M,
    WALL_TEXTURE,
    texture_assets,
)

BACK_WALL_X_M = -2.5


SHORTEST_FOCAL_M = 0.008
"""The head's shortest focal length (zoom limit): the offscreen buffer holds the margin a
distorted image needs there."""


def distortion_margin_px(cfg: SceneConfig, focal_length_m: float | None = None) -> int:
    """Extra pixels a distorted stereo image is rendered with on each side (0 without),
    at ``focal_length_m`` (default: the shortest, for the offscreen buffer's size)."""
    s = cfg.stereo
    f = SHORTEST_FOCAL_M if focal_length_m is None else focal_length_m
    return lens_margin_px(cfg.distortion_k1, f / s.pixel_pitch_m, s.width_px, s.height_px)


def _materials(cfg: SceneConfig) -> str:
    if cfg.textures:
        table = (
            f'<texture name="table_tex" type="2d" file="{TABLE_TEXTURE}"/>\n'
            f'    <texture name="wall_tex" type="2d" file="{WALL_TEXTURE}"/>\n'
            f'    <material name="table" texture="table_tex" texuniform="true" '
            f'texrepeat="{_f(TABLE_REPEAT_PER_M, TABLE_REPEAT_PER_M)}" specular="0" '
            f'shininess="0"/>\n'
            f'    <material name="wall" texture="wall_tex" texuniform="true" '
            f'texrepeat="{_f(WALL_REPEAT_PER_M, WALL_REPEAT_PER_M)}" specular="0" '
            f'shininess="0"/>'
        )
    else:
        table = '<material name="table" rgba="0.80 0.80 0.78 1" specular="0" shininess="0"/>'
    return f"""    {table}
    <material name="arm" rgba="0.80 0.80 0.82 1" specular="0.1" shininess="0.1"/>
    <material name="wrist" rgba="0.42 0.42 0.44 1" specular="0" shininess="0"/>
    <material name="finger" rgba="0.03 0.03 0.03 1" specular="0" shininess="0"/>
    <material name="head" rgba="0.30 0.30 0.32 1" specular="0.1"/>
    <material name="board" rgba="0.72 0.58 0.40 1" specular="0" shininess="0"/>
    <material name="stand" rgba="0.74 0.74 0.72 1" specular="0" shininess="0"/>
    <material name="hole" rgba="0.10 0.10 0.10 1" specular="0" shininess="0"/>
    <material name="spot" rgba="1 1 1 1" emission="1" specular="0" shininess="0"/>
    <material name="chrome" rgba="0.6 0.6 0.6 1" specular="1" shininess="0.15"/>
    <material name="red" rgba="0.85 0.12 0.10 1" specular="0.2"/>
    <material name="blue" rgba="0.10 0.25 0.85 1" specular="0.2"/>
    <material name="green" rgba="0.10 0.70 0.20 1" specular="0.2"/>
    <material name="yellow" rgba="0.95 0.85 0.10 1" specular="0.2"/>
    <material name="orange" rgba="0.95 0.50 0.05 1" specular="0.2"/>
    <material name="purple" rgba="0.55 0.15 0.70 1" specular="0.2"/>
    <material name="cyan" rgba="0.05 0.75 0.80 1" specular="0.2"/>
    <material name="marker" rgba="0.55 0.03 0.35 1" specular="0"/>"""


def _lights(cfg: SceneConfig) -> str:
    sp = _f(*(3 * (cfg.lamp_specular,)))
    shadow = "true" if cfg.shadows else "false"
    wall = (
        f'\n    <geom name="{N.BACK_WALL}" type="plane" size="8 2 0.1" '
        f'pos="{_f(BACK_WALL_X_M, 0, 2.0)}" zaxis="1 0 0" material="wall"/>'
        if cfg.textures
        else ""
    )
    return f"""    <light name="top" directional="true" pos="0.5 0 3" dir="0 0 -1"
           diffuse="0.30 0.30 0.30" specular="{sp}" castshadow="{shadow}"/>
    <light name="front" directional="true" pos="2 0 2" dir="-1 0 -0.6"
           diffuse="0.15 0.15 0.15" specular="{sp}" castshadow="false"/>{wall}"""


def build_scene_xml(cfg: SceneConfig, arm_error: KinematicError | None = None) -> str:
    """Generate the complete MJCF of the cell as a string (nominal arm unless ``arm_error``)."""
    m = distortion_margin_px(cfg)
    off_w = max(cfg.stereo.width_px + 2 * m, cfg.overhead.width_px)
    off_h = max(cfg.stereo.height_px + 2 * m, cfg.overhead.height_px)
    ax, ay = cfg.objects_area_centre_m
    ov = camera_attrs(cfg.overhead)
    shadowsize = SHADOW_MAP_PX if cfg.shadows else 0
    clip = f' shadowclip="{_f(SHADOW_CLIP)}"' if cfg.shadows else ""
    return f"""<mujoco model="vservo_cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{_f(cfg.timestep_s)}" integrator="implicitfast" cone="elliptic"
          impratio="10"/>
  <statistic extent="2" center="0.8 0 0.4"/>
  <visual>
    <global offwidth="{off_w}" offheight="{off_h}"/>
    <quality shadowsize="{shadowsize}" offsamples="{cfg.render_samples}"/>
    <map znear="0.01" zfar="30"{clip}/>
    <headlight ambient="0.45 0.45 0.45" diffuse="0.30 0.30 0.30" specular="0 0 0"/>
  </visual>
  <default>
    <geom contype="0" conaffinity="0"/>
    <default class="collide">
      <geom contype="1" conaffinity="1" condim="4" friction="1 0.01 0.001"
            solref="0.004 1" solimp="0.95 0.99 0.001"/>
    </default>
  </default>
  <asset>
    <texture name="sky" type="skybox" builtin="flat" rgb1="0.86 0.86 0.86"
             rgb2="0.86 0.86 0.86" width="16" height="16"/>
{_materials(cfg)}
    <mesh name="finger_wedge" vertex="{wedge_vertices(cfg.finger_end_face_m)}"/>
    <mesh name="hole_triangle" vertex="{prism_vertices(TRIANGLE_HOLE_SIDE_M, 0.0005)}"/>
    <mesh name="prism" vertex="{prism_vertices(PRISM_SIDE_M, PRISM_HALF_HEIGHT_M)}"/>
    <mesh name="hexagon" vertex="{ngon_prism_vertices(HEXAGON_RADIUS_M, PRISM_HALF_HEIGHT_M, 6)}"/>
  </asset>
  <worldbody>
{_lights(cfg)}
    <geom name="{N.TABLE}" type="plane" size="25 25 5" material="table" class="collide"/>
    <camera name="{N.CAM_OVERHEAD}" pos="{_f(ax, ay, cfg.overhead_height_m)}"
            xyaxes="0 -1 0 1 0 0" {ov}/>{mocap_xml()}
{arm_xml(arm_error)}
{head_xml(cfg)}
{board_xml(cfg)}
{objects_xml(cfg)}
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


def load_model(
    cfg: SceneConfig | None = None, arm_error: KinematicError | None = None
) -> mujoco.MjModel:
    """Compile the cell for ``cfg`` (defaults if None); the arm is nominal unless
    ``arm_error`` is given (``cfg.kinematic_error_*`` alone never perturbs it)."""
    cfg = cfg or SceneConfig()
    assets = texture_assets(cfg.texture_contrast) if cfg.textures else None
    return mujoco.MjModel.from_xml_string(build_scene_xml(cfg, arm_error), assets)


def nominal_arm_model(cfg: SceneConfig | None = None) -> mujoco.MjModel:
    """The model a control unit knows: the nominal arm (and gripper) of the cell, never with
    a kinematic error. What the arm driver builds its kinematics from."""
    return load_model(cfg or SceneConfig(), arm_error=None)
