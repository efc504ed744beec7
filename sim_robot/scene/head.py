"""MJCF of the stereo head: platform, pan, tilt, two cameras on their vergence hinges.

Head chain: fixed platform -> pan (axis world +Z) -> tilt (axis = head lateral axis) -> bar;
the two cameras sit at +-baseline/2 along the bar's lateral axis, each on its own vergence
hinge about the bar's up axis. The pan and tilt axes intersect at the head point and both
camera optical centres lie on the tilt axis and on their own vergence axes, so tilt and
vergence only rotate the cameras (no translation) and pan swings them about the vertical
through the head point: :func:`~sim_robot.scene.nominal_head` is closed form.

Sign conventions (home = all joints 0 = both cameras looking straight along -X, horizontal,
image x to world +Y, image y (down) to world -Z):

- pan > 0: right-hand rotation about world +Z, the head turns towards world -Y (to its left
  as seen from behind the cameras), image content moves to the right.
- tilt > 0: the head looks DOWN (joint axis is the bar's -Y axis).
- vergence > 0: INWARD (toe-in) for both cameras; the left camera turns towards +Y, the
  right camera towards -Y. The two hinges are separate joints but are always commanded with
  the same value (symmetric vergence).
"""

from __future__ import annotations

from sim_robot import names as N
from sim_robot.scene.config import CameraSpec, SceneConfig
from sim_robot.scene.layout import fmt as _f
from sim_robot.scene.layout import head_position


def camera_attrs(spec: CameraSpec) -> str:
    return (
        f'focal="{_f(spec.focal_length_m, spec.focal_length_m)}" '
        f'sensorsize="{_f(spec.sensor_w_m, spec.sensor_h_m)}" '
        f'resolution="{spec.width_px} {spec.height_px}"'
    )


def head_xml(cfg: SceneConfig) -> str:
    h = head_position(cfg)
    hb = 0.5 * cfg.baseline_m
    cam = camera_attrs(cfg.stereo)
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
