"""Thin, typed wrapper around the cell's ``MjModel`` / ``MjData`` (no rendering, no Zenoh).

Every method that changes the state leaves ``data`` forward-computed (``mj_forward``), so
body, site and camera poses in ``data`` always belong to the current ``qpos``: what is
rendered, what :meth:`CellPhysics.hand_tip_pose` reports and what
:mod:`sim_robot.truth` projects are always consistent. (A bare ``mj_step`` leaves the
kinematics one step behind the integrated ``qpos``.)

Joint targets go to stiff, critically damped position servos; gravity is compensated on all
moving robot bodies, so targets are held with no steady-state error. The hand tip is the
site ``SITE_HAND_TIP`` (midpoint between the finger tips).

The physics is the REAL cell: with ``cfg.kinematic_error_scale`` > 0 its arm carries the
seeded :class:`~sim_robot.kinematic_error.KinematicError` (``arm_error``), so
:meth:`CellPhysics.hand_tip_pose` and :attr:`CellPhysics.kinematics` are the real arm's,
while :attr:`CellPhysics.nominal_kinematics` is what the arm's control unit knows.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from sim_robot import names as N
from sim_robot.kinematic_error import kinematic_error
from sim_robot.kinematics import Q_READY, R_DOWN, ArmKinematics
from sim_robot.scene import (
    GRIPPER_MAX_OPENING_M,
    LIGHT_LEVEL_Z_M,
    LIGHT_SPOT_HIDDEN_BELOW_Z_M,
    LIGHT_SPOT_PARK_M,
    SPECULAR_PROBE_PARK_M,
    SceneConfig,
    load_model,
    nominal_arm_model,
    nominal_head,
)

GRIPPER_HOME_WIDTH_M = 0.040
"""Finger opening set by :meth:`CellPhysics.reset_home`."""


def _ids(model: mujoco.MjModel, kind: mujoco.mjtObj, names: tuple[str, ...]) -> np.ndarray:
    ids = np.array([mujoco.mj_name2id(model, kind, n) for n in names], dtype=int)
    if (ids < 0).any():
        missing = [n for n, i in zip(names, ids, strict=True) if i < 0]
        raise KeyError(f"model lacks {missing}")
    return ids


class CellPhysics:
    """The simulated cell: arm with gripper, stereo head, light spot, objects, lamps."""

    def __init__(self, cfg: SceneConfig | None = None) -> None:
        self.cfg = cfg or SceneConfig()
        self.arm_error = kinematic_error(self.cfg.kinematic_error_seed,
                                         self.cfg.kinematic_error_scale)
        """The real arm minus the nominal one; None: the arm is exact."""
        self.model = load_model(self.cfg, self.arm_error)
        self.data = mujoco.MjData(self.model)
        m = self.model
        J = mujoco.mjtObj.mjOBJ_JOINT
        A = mujoco.mjtObj.mjOBJ_ACTUATOR
        arm_j = _ids(m, J, N.ARM_JOINTS)
        self._arm_qadr = m.jnt_qposadr[arm_j].copy()
        self._arm_dadr = m.jnt_dofadr[arm_j].copy()
        self._arm_act = _ids(m, A, N.ARM_ACTUATORS)
        grip_j = _ids(m, J, N.GRIPPER_JOINTS)
        self._grip_qadr = m.jnt_qposadr[grip_j].copy()
        self._grip_act = int(_ids(m, A, (N.GRIPPER_ACTUATOR,))[0])
        head_j = _ids(m, J, N.HEAD_JOINTS)
        self._head_qadr = m.jnt_qposadr[head_j].copy()
        self._head_dadr = m.jnt_dofadr[head_j].copy()
        self._head_act = _ids(m, A, N.HEAD_ACTUATORS)
        self._site_tip = int(_ids(m, mujoco.mjtObj.mjOBJ_SITE, (N.SITE_HAND_TIP,))[0])
        mocap = _ids(m, mujoco.mjtObj.mjOBJ_BODY, (N.LIGHT_SPOT, N.LIGHT_LEVEL, N.SPECULAR_PROBE))
        self._spot_mocap, self._level_mocap, self._probe_mocap = (
            int(m.body_mocapid[b]) for b in mocap
        )
        self._stereo_cams = _ids(m, mujoco.mjtObj.mjOBJ_CAMERA, N.STEREO_CAMERAS)
        self.kinematics = ArmKinematics(m)
        """The real arm's kinematics (the world's model, with its error if any)."""
        self.nominal_kinematics = (
            self.kinematics if self.arm_error is None
            else ArmKinematics(nominal_arm_model(self.cfg))
        )
        """What the arm's control unit knows: the nominal model (the arm driver's)."""
        self.reset_home()

    # --- time stepping --------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Simulated time since the last reset."""
        return float(self.data.time)

    def step(self, n: int = 1) -> None:
        """Advance the simulation by n time steps (n * cfg.timestep_s seconds)."""
        for _ in range(int(n)):
            mujoco.mj_step(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def forward(self) -> None:
        """Recompute derived quantities after editing ``data`` by hand."""
        mujoco.mj_forward(self.model, self.data)

    # --- arm ------------------------------------------------------------------------------

    def set_arm_targets(self, q_rad: np.ndarray) -> None:
        """Position-servo targets of the six arm joints (rad)."""
        self.data.ctrl[self._arm_act] = np.asarray(q_rad, dtype=float).reshape(6)

    def arm_targets(self) -> np.ndarray:
        """Current arm servo targets (6,), rad."""
        return self.data.ctrl[self._arm_act].copy()

    def arm_q(self) -> np.ndarray:
        """Arm joint angles (6,), rad."""
        return self.data.qpos[self._arm_qadr].copy()

    def arm_qd(self) -> np.ndarray:
        """Arm joint velocities (6,), rad/s."""
        return self.data.qvel[self._arm_dadr].copy()

    def set_arm_q(self, q_rad: np.ndarray) -> None:
        """Teleport the arm to q (zero velocity) and make q the servo target."""
        q = np.asarray(q_rad, dtype=float).reshape(6)
        self.data.qpos[self._arm_qadr] = q
        self.data.qvel[self._arm_dadr] = 0.0
        self.set_arm_targets(q)
        mujoco.mj_forward(self.model, self.data)

    def hand_tip_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Hand tip position (3,) and tool orientation (3, 3) in the base frame."""
        p = self.data.site_xpos[self._site_tip].copy()
        R = self.data.site_xmat[self._site_tip].reshape(3, 3).copy()
        return p, R

    # --- gripper --------------------------------------------------------------------------

    def set_gripper_target(self, width_m: float) -> None:
        """Target opening between the inner finger faces, clipped to [0, 0.08] m."""
        w = min(max(float(width_m), 0.0), GRIPPER_MAX_OPENING_M)
        self.data.ctrl[self._grip_act] = 0.5 * w

    def gripper_width_m(self) -> float:
        """Current opening between the inner finger faces (m)."""
        return float(self.data.qpos[self._grip_qadr].sum())

    # --- head -----------------------------------------------------------------------------

    def set_head_targets(self, pan_rad: float, tilt_rad: float, vergence_rad: float) -> None:
        """Head servo targets; vergence is applied symmetrically (both cameras inward)."""
        self.data.ctrl[self._head_act] = (pan_rad, tilt_rad, vergence_rad, vergence_rad)

    def head_q(self) -> tuple[float, float, float]:
        """(pan, tilt, vergence) in rad; vergence = mean of the two vergence joints."""
        q = self.data.qpos[self._head_qadr]
        return float(q[0]), float(q[1]), float(0.5 * (q[2] + q[3]))

    def set_head_q(self, pan_rad: float, tilt_rad: float, vergence_rad: float) -> None:
        """Teleport the head (zero velocity) and make the pose the servo target."""
        q = np.array([pan_rad, tilt_rad, vergence_rad, vergence_rad], dtype=float)
        self.data.qpos[self._head_qadr] = q
        self.data.qvel[self._head_dadr] = 0.0
        self.set_head_targets(pan_rad, tilt_rad, vergence_rad)
        mujoco.mj_forward(self.model, self.data)

    # --- optics ---------------------------------------------------------------------------

    def set_optics(self, focal_left_m: float, focal_right_m: float) -> None:
        """Zoom: set the stereo cameras' focal lengths (m), keeping the sensor size.

        MuJoCo renders a camera that has a sensor size from ``cam_intrinsic`` (focal length
        and principal offset, metres) and ``cam_sensorsize``; ``cam_fovy`` is only used by
        cameras without a sensor size. Both are updated (fovy kept consistent for viewers);
        rendering, the defocus model and :mod:`sim_robot.truth` all read ``cam_intrinsic``.
        """
        for cid, f in zip(self._stereo_cams, (focal_left_m, focal_right_m), strict=True):
            f = float(f)
            if not f > 0.0:
                raise ValueError("focal length must be positive")
            self.model.cam_intrinsic[cid][0] = f
            self.model.cam_intrinsic[cid][1] = f
            sh = float(self.model.cam_sensorsize[cid][1])
            self.model.cam_fovy[cid] = math.degrees(2.0 * math.atan(0.5 * sh / f))

    def optics(self) -> tuple[float, float]:
        """Current (left, right) stereo focal lengths (m)."""
        return (
            float(self.model.cam_intrinsic[self._stereo_cams[0]][0]),
            float(self.model.cam_intrinsic[self._stereo_cams[1]][0]),
        )

    # --- light spot -----------------------------------------------------------------------

    def set_light_spot(self, p_base_m: np.ndarray | None) -> None:
        """Show the light spot centred at p (base frame, m), or hide it (None).

        Hiding parks the mocap body below the table: visibility lives in ``mocap_pos``.
        """
        if p_base_m is None:
            self.data.mocap_pos[self._spot_mocap] = LIGHT_SPOT_PARK_M
        else:
            p = np.asarray(p_base_m, dtype=float).reshape(3)
            if p[2] < LIGHT_SPOT_HIDDEN_BELOW_Z_M:
                raise ValueError("light spot position below the hidden-spot height")
            self.data.mocap_pos[self._spot_mocap] = p
        mujoco.mj_forward(self.model, self.data)

    def light_spot(self) -> np.ndarray | None:
        """Current light spot centre (3,) in the base frame, None when hidden."""
        p = self.data.mocap_pos[self._spot_mocap]
        return None if p[2] < LIGHT_SPOT_HIDDEN_BELOW_Z_M else p.copy()

    # --- lamps and the specular probe ------------------------------------------------------

    def set_light_level(self, level: float) -> None:
        """The lamps' brightness relative to nominal (1.0); every renderer that mirrors
        ``mocap_pos`` scales its images by it (:mod:`sim_robot.render`)."""
        level = float(level)
        if not 0.0 <= level <= 10.0:
            raise ValueError(f"light level must be within 0..10 (1 = nominal), got {level}")
        self.data.mocap_pos[self._level_mocap] = (level, 0.0, LIGHT_LEVEL_Z_M)

    def light_level(self) -> float:
        """The lamps' brightness relative to nominal."""
        return float(self.data.mocap_pos[self._level_mocap][0])

    def set_specular_probe(self, p_base_m: np.ndarray | None) -> None:
        """Put the chrome probe sphere's centre at p (base frame, m), or park it (None)."""
        p = SPECULAR_PROBE_PARK_M if p_base_m is None else np.asarray(p_base_m, dtype=float)
        self.data.mocap_pos[self._probe_mocap] = p
        mujoco.mj_forward(self.model, self.data)

    # --- objects --------------------------------------------------------------------------

    def place_body(self, body: str, pos_m: np.ndarray, quat_wxyz: np.ndarray | None = None) -> None:
        """Teleport a free body (board, peg, object) to pos (and quat), at rest."""
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise KeyError(body)
        jid = int(self.model.body_jntadr[bid])
        if jid < 0 or self.model.jnt_type[jid] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"{body!r} is not a free body")
        qa = int(self.model.jnt_qposadr[jid])
        da = int(self.model.jnt_dofadr[jid])
        self.data.qpos[qa : qa + 3] = np.asarray(pos_m, dtype=float).reshape(3)
        if quat_wxyz is not None:
            qn = np.asarray(quat_wxyz, dtype=float).reshape(4)
            self.data.qpos[qa + 3 : qa + 7] = qn / np.linalg.norm(qn)
        self.data.qvel[da : da + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def body_pose(self, body: str) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) and rotation (3, 3) of any body in the base frame."""
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, body)
        if bid < 0:
            raise KeyError(body)
        return self.data.xpos[bid].copy(), self.data.xmat[bid].reshape(3, 3).copy()

    # --- reset ----------------------------------------------------------------------------

    def home_arm_q(self) -> np.ndarray:
        """Arm joint angles with the tip at the working-space centre, fingers down."""
        res = self.kinematics.ik(np.asarray(self.cfg.ws_centre_base_m), R_DOWN, Q_READY)
        if not res.converged:
            raise RuntimeError("IK failed for the working-space centre")
        return res.q

    def reset_home(self, settle_s: float = 0.2) -> None:
        """Reset: tip at the ws centre (fingers down, 40 mm open), head nominal, spot hidden
        (the light level back to nominal, the specular probe parked).

        Joint positions and servo targets are set directly, then the simulation runs
        ``settle_s`` seconds so that the objects come to rest on the table.
        """
        mujoco.mj_resetData(self.model, self.data)
        q = self.home_arm_q()
        self.data.qpos[self._arm_qadr] = q
        self.set_arm_targets(q)
        half = 0.5 * GRIPPER_HOME_WIDTH_M
        self.data.qpos[self._grip_qadr] = half
        self.set_gripper_target(GRIPPER_HOME_WIDTH_M)
        pan, tilt, verg = nominal_head(self.cfg)
        self.data.qpos[self._head_qadr] = (pan, tilt, verg, verg)
        self.set_head_targets(pan, tilt, verg)
        self.set_light_spot(None)
        self.step(round(settle_s / self.cfg.timestep_s))
        self.data.time = 0.0
