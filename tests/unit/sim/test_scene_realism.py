"""The realism elements of the scene: switches, the realistic preset, finger end faces,
textures, the light level and the probe; the idealised defaults stay as they were."""

from __future__ import annotations

import dataclasses
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np
import pytest

from sim_robot import names as N
from sim_robot.physics import CellPhysics
from sim_robot.scene import (
    REALISM_ELEMENTS,
    RealismError,
    SceneConfig,
    SensorModel,
    load_model,
    realism,
    realism_elements,
)
from sim_robot.scene.realism import LENS_K1_17MM, lens_margin_px
from sim_robot.scene.textures import TABLE_MEAN_GREY, table_png


def _id(m: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    return mujoco.mj_name2id(m, kind, name)


def test_off_is_the_idealised_cell() -> None:
    cfg = dataclasses.replace(SceneConfig().with_realism("off"), render_samples=0)
    m = load_model(cfg)
    assert m.vis.quality.shadowsize == 0 and m.vis.quality.offsamples == 0
    assert not m.light_castshadow.any() and not m.light_specular.any()
    assert m.ntex == 1  # the skybox only
    assert _id(m, mujoco.mjtObj.mjOBJ_GEOM, N.BACK_WALL) < 0
    assert cfg.sensor is None and cfg.distortion_k1 == 0.0 and cfg.finger_end_face_m == 0.0
    assert cfg.kinematic_error_scale == 0.0 and cfg.light_drift == 0.0
    assert cfg.in_position_rad == 0.0
    assert m.vis.global_.offwidth == 640  # no distortion margin


def test_defaults_follow_the_one_switch(monkeypatch: pytest.MonkeyPatch) -> None:
    """``DEFAULT_REALISM`` decides what ``SceneConfig()`` is, in every process."""
    assert SceneConfig() == SceneConfig().with_realism(realism.DEFAULT_REALISM)
    monkeypatch.setattr(realism, "DEFAULT_REALISM", "on")
    assert SceneConfig() == SceneConfig.realistic()
    monkeypatch.setattr(realism, "DEFAULT_REALISM", "shadows,kinematic")
    cfg = SceneConfig()
    assert cfg.shadows and cfg.kinematic_error_scale == 1.0 and not cfg.textures
    monkeypatch.setattr(realism, "DEFAULT_REALISM", "off")
    assert SceneConfig() == SceneConfig().with_realism("off")


def test_realistic_turns_every_element_on() -> None:
    cfg = SceneConfig.realistic()
    m = load_model(cfg)
    assert m.vis.quality.offsamples == 4 and m.vis.quality.shadowsize == 1024
    assert list(m.light_castshadow) == [True, False]  # the top lamp only
    assert m.light_specular.min() > 0
    assert m.ntex == 3 and _id(m, mujoco.mjtObj.mjOBJ_GEOM, N.BACK_WALL) >= 0
    assert isinstance(cfg.sensor, SensorModel)
    assert cfg.distortion_k1 == LENS_K1_17MM and cfg.finger_end_face_m == 0.003
    assert cfg.kinematic_error_scale == 1.0 and cfg.light_drift > 0 and cfg.in_position_rad > 0
    assert m.vis.global_.offwidth > 640  # room for the distortion margin
    # an element alone: that one on, every other off
    one = SceneConfig.realistic().with_realism("shadows")
    assert one.shadows and not one.textures and one.sensor is None
    assert one.kinematic_error_scale == 0.0
    assert SceneConfig.realistic(shadows=False).shadows is False


def test_realism_specs_and_their_errors() -> None:
    assert realism_elements("on") == tuple(REALISM_ELEMENTS)
    assert realism_elements("off") == () and realism_elements("") == ()
    assert realism_elements("antialias, texture") == ("antialias", "texture")
    with pytest.raises(RealismError, match="valid: on, off or any of antialias"):
        realism_elements("antialias,glare")
    with pytest.raises(RealismError, match="finger_end_face_m"):
        SceneConfig(finger_end_face_m=0.02)
    with pytest.raises(RealismError, match="light_drift"):
        SceneConfig(light_drift=1.5)


def test_same_state_layout_whatever_the_realism() -> None:
    """The world and the cameras mirror qpos and mocap_pos: their layout never depends on
    the config (a camera with other realism settings still renders the world's state)."""
    a = load_model(SceneConfig())
    b = CellPhysics(SceneConfig.realistic()).model
    assert (a.nq, a.nmocap, a.nbody) == (b.nq, b.nmocap, b.nbody)
    assert a.nmocap == 3


def _end_face_centre(m: mujoco.MjModel, d: mujoco.MjData, geom: str, tool: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    """World midpoint and spread along tool x of the wedge vertices farthest along tool z."""
    g = _id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
    mid = m.geom_dataid[g]
    v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    w = d.geom_xpos[g] + v @ d.geom_xmat[g].reshape(3, 3).T
    along = w @ tool[:, 2]
    end = w[along > along.max() - 1e-6]
    return end.mean(axis=0), end @ tool[:, 0]


def test_finger_end_faces_and_the_hand_tip() -> None:
    ph = CellPhysics(SceneConfig(finger_end_face_m=0.003))
    p, R = ph.hand_tip_pose()
    centres = []
    for geom in ("finger_left_wedge", "finger_right_wedge"):
        c, xs = _end_face_centre(ph.model, ph.data, geom, R)
        assert xs.size == 4  # a face, not an edge
        assert xs.max() - xs.min() == pytest.approx(0.003, abs=1e-6)
        centres.append(c)
    # the hand tip is still the midpoint between the finger tips (the end faces' centres)
    assert np.linalg.norm(0.5 * (centres[0] + centres[1]) - p) < 1e-5
    assert abs((R.T @ (centres[0] - p))[2]) < 1e-7  # at the tip's height along the fingers


def test_table_texture_is_as_light_as_the_plain_table_and_scales() -> None:
    def grey(png: bytes) -> np.ndarray:
        img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert img is not None
        return img.astype(float)

    one, three = grey(table_png(1.0)), grey(table_png(3.0))
    assert one.mean() == pytest.approx(TABLE_MEAN_GREY, abs=3.0)
    assert 8.0 < one.std() < 20.0
    assert three.std() > 2.0 * one.std()


def test_light_level_and_probe_live_in_mocap_pos() -> None:
    ph = CellPhysics()
    assert ph.light_level() == 1.0
    ph.set_light_level(0.5)
    assert ph.light_level() == 0.5
    level_row = ph.model.body_mocapid[_id(ph.model, mujoco.mjtObj.mjOBJ_BODY, N.LIGHT_LEVEL)]
    assert ph.data.mocap_pos[level_row][0] == 0.5
    with pytest.raises(ValueError, match="0..10"):
        ph.set_light_level(-1.0)
    tip, _ = ph.hand_tip_pose()
    ph.set_specular_probe(tip + np.array([0.0, 0.05, 0.0]))
    g = _id(ph.model, mujoco.mjtObj.mjOBJ_GEOM, N.SPECULAR_PROBE_GEOM)
    assert np.linalg.norm(ph.data.geom_xpos[g] - tip) == pytest.approx(0.05)
    ph.reset_home()
    assert ph.light_level() == 1.0 and ph.data.geom_xpos[g][2] < -1.0


def test_lens_margin() -> None:
    # 17 mm on the standard sensor: the corner moves ~2.9 px
    assert lens_margin_px(LENS_K1_17MM, 1236.4, 640, 480) == 6
    assert lens_margin_px(0.0, 1236.4, 640, 480) == 0
    assert lens_margin_px(0.05, 1236.4, 640, 480) == 2
