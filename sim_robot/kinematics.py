"""Forward and inverse kinematics of the simulated arm's hand tip (the "control unit").

The real arm's control unit computes the inverse kinematics and reports the 3D hand position
in the base frame; this module plays that role for the simulator. It works on its own
``MjData`` (the physics state is never touched) and only on the six arm joints: the gripper
joints keep whatever value the private data holds (the hand tip does not depend on them).

IK is damped least squares on MuJoCo's site Jacobian (``mj_jacSite``) with the position and
orientation error of the hand-tip site; the damping shrinks with the error so the final
iterations are Gauss-Newton steps (quadratic convergence to ~1e-9 m in a handful of
iterations), and every iterate is clamped to the joint limits.

Tool frame (= frame of ``SITE_HAND_TIP``): z along the fingers, out of the hand; y along the
opening direction; x = y cross z. ``R_DOWN`` (fingers pointing straight down, opening along
world Y) is therefore x = -X, y = +Y, z = -Z, a half turn about Y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from sim_robot import names as N

R_DOWN: np.ndarray = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
"""Tool orientation with the fingers pointing straight down and opening along world Y."""
R_DOWN.setflags(write=False)

Q_READY: np.ndarray = np.array([0.0, math.radians(20.0), math.radians(100.0), 0.0,
                                math.radians(60.0), 0.0])  # fmt: skip
"""Default IK seed: elbow up, wrist bent, close to the working-space centre solution."""
Q_READY.setflags(write=False)


@dataclass(frozen=True)
class IkResult:
    """Outcome of :meth:`ArmKinematics.ik`."""

    q: np.ndarray
    converged: bool
    pos_err_m: float
    rot_err_rad: float
    iterations: int


def rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rotation vector (base frame, rad) that turns R into R_target: log(R_target R^T)."""
    dR = np.asarray(R_target, dtype=float) @ np.asarray(R, dtype=float).T
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, dR.reshape(-1))
    vel = np.empty(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


class ArmKinematics:
    """FK / IK / Jacobian of the hand tip, on a private ``MjData`` of ``model``."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        jids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in N.ARM_JOINTS]
        if min(jids) < 0:
            raise KeyError("model lacks an arm joint")
        self._qadr = np.array([model.jnt_qposadr[j] for j in jids])
        self._dadr = np.array([model.jnt_dofadr[j] for j in jids])
        self._lo = np.array([model.jnt_range[j][0] for j in jids], dtype=float)
        self._hi = np.array([model.jnt_range[j][1] for j in jids], dtype=float)
        self._site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, N.SITE_HAND_TIP)
        self._jacp = np.zeros((3, model.nv))
        self._jacr = np.zeros((3, model.nv))

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) arm joint limits in rad, each (6,)."""
        return self._lo.copy(), self._hi.copy()

    def _set(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float).reshape(6)
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def _pose(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.data.site_xpos[self._site].copy()
        R = self.data.site_xmat[self._site].reshape(3, 3).copy()
        return p, R

    def _jac(self) -> np.ndarray:
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self._site)
        return np.vstack([self._jacp[:, self._dadr], self._jacr[:, self._dadr]])

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hand-tip position (3,) and orientation (3, 3) (tool frame in base) for q (6,)."""
        self._set(q)
        return self._pose()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, 6) hand-tip Jacobian [linear; angular] in the base frame w.r.t. the arm q."""
        self._set(q)
        return self._jac()

    def ik(
        self,
        p_target: np.ndarray,
        R_target: np.ndarray | None = R_DOWN,
        q_init: np.ndarray | None = None,
        *,
        pos_tol_m: float = 1e-8,
        rot_tol_rad: float = 1e-8,
        max_iter: int = 100,
    ) -> IkResult:
        """Joint angles putting the hand tip at ``p_target`` (with ``R_target`` unless None).

        Damped least squares from ``q_init`` (default :data:`Q_READY`), clamped to the joint
        limits. ``converged`` is True when both errors are below the tolerances.
        """
        p_target = np.asarray(p_target, dtype=float).reshape(3)
        q = np.array(Q_READY if q_init is None else q_init, dtype=float).reshape(6)
        q = np.clip(q, self._lo, self._hi)
        pos_err = rot_err = math.inf
        it = 0
        for it in range(1, max_iter + 1):
            self._set(q)
            p, R = self._pose()
            ep = p_target - p
            pos_err = float(np.linalg.norm(ep))
            if R_target is None:
                er = np.zeros(3)
                rot_err = 0.0
            else:
                er = rotation_error(R_target, R)
                rot_err = float(np.linalg.norm(er))
            if pos_err < pos_tol_m and rot_err < rot_tol_rad:
                return IkResult(q.copy(), True, pos_err, rot_err, it - 1)
            J = self._jac()
            if R_target is None:
                J = J[:3]
                e = ep
            else:
                e = np.concatenate([ep, er])
            err = float(np.linalg.norm(e))
            lam2 = (1e-3 * min(1.0, err)) ** 2
            dq = J.T @ np.linalg.solve(J @ J.T + lam2 * np.eye(J.shape[0]), e)
            step = float(np.max(np.abs(dq)))
            if step > 0.5:
                dq *= 0.5 / step
            q = np.clip(q + dq, self._lo, self._hi)
        self._set(q)
        p, R = self._pose()
        pos_err = float(np.linalg.norm(p_target - p))
        rot_err = 0.0 if R_target is None else float(np.linalg.norm(rotation_error(R_target, R)))
        ok = pos_err < pos_tol_m and rot_err < rot_tol_rad
        return IkResult(q.copy(), ok, pos_err, rot_err, it)

    def ik_nearest(
        self,
        p_target: np.ndarray,
        R_target: np.ndarray,
        q_near: np.ndarray,
        *,
        max_iter: int = 400,
    ) -> IkResult:
        """:meth:`ik` from ``q_near`` and, when that does not converge, from the other
        wrist configurations of ``q_near`` and from :data:`Q_READY` turned towards the
        target: the converged solution nearest ``q_near`` (joint space), else the best try.

        A control unit's IK is analytic and knows every configuration; damped least squares
        from one seed gets stuck when the hand turns far (fingers down -> horizontal)."""
        q_near = np.asarray(q_near, dtype=float).reshape(6)
        first = self.ik(p_target, R_target, q_near, max_iter=max_iter)
        if first.converged:
            # a wrist roll that drifted to within the margin of its +-270 deg takes the turn
            # round here too (measured: a lift after a grasp put joint 4 at -265 deg)
            return self._unwound(first, q_near)
        seeds = []
        for d4, s5, d6 in ((math.pi, -1.0, math.pi), (-math.pi, -1.0, -math.pi),
                           (0.0, 1.0, math.pi), (0.0, 1.0, -math.pi)):  # fmt: skip
            s = q_near.copy()
            s[3] += d4
            s[4] *= s5
            s[5] += d6
            seeds.append(s)
        ready = np.array(Q_READY)
        ready[0] = math.atan2(float(p_target[1]), float(p_target[0]))
        flipped = ready.copy()
        flipped[3:] = (math.pi, -ready[4], math.pi)
        seeds += [ready, flipped]
        ok = [first] if first.converged else []
        best = first
        for s in seeds:
            r = self.ik(p_target, R_target, s, max_iter=max_iter)
            if r.converged:
                ok.append(r)
            elif r.pos_err_m + r.rot_err_rad < best.pos_err_m + best.rot_err_rad:
                best = r
        if not ok:
            stepped = self._ik_by_steps(p_target, R_target, q_near, max_iter)
            return best if stepped is None else self._unwound(stepped, q_near)
        return self._unwound(min(ok, key=lambda r: float(np.abs(r.q - q_near).max())), q_near)

    def _unwound(self, r: IkResult, q_near: np.ndarray, margin_rad: float = 0.15) -> IkResult:
        """The same solution with each joint that turns more than a full turn (j4, j6 at
        +-270 deg) taken a turn round when that keeps it ``margin_rad`` off its limits and
        nearer ``q_near`` or off a limit it was near (a control unit refuses within a few
        degrees of a limit)."""
        q = r.q.copy()
        for j in range(6):
            lo, hi = self._lo[j] + margin_rad, self._hi[j] - margin_rad
            if self._hi[j] - self._lo[j] <= 2.0 * math.pi:
                continue
            options = [q[j] + k * 2.0 * math.pi for k in (-1, 0, 1)]
            inside = [v for v in options if lo <= v <= hi]
            if inside:
                q[j] = min(inside, key=lambda v: abs(v - q_near[j]))
        return IkResult(q, r.converged, r.pos_err_m, r.rot_err_rad, r.iterations)

    def _ik_by_steps(self, p_target: np.ndarray, R_target: np.ndarray, q_near: np.ndarray,
                     max_iter: int, steps: int = 5) -> IkResult | None:  # fmt: skip
        """Continuation: the target approached from the current hand position in
        ``steps`` stages, each solved from the last (near the edge of the reach, damped
        least squares from afar can settle in a local minimum that a short step avoids)."""
        p0, _ = self.fk(q_near)
        q = q_near
        r = None
        for k in range(1, steps + 1):
            r = self.ik(p0 + (np.asarray(p_target, float) - p0) * k / steps, R_target, q,
                        max_iter=max_iter)  # fmt: skip
            if not r.converged:
                return None
            q = r.q
        return r
