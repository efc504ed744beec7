"""Motions of the simulated axes: minimum-jerk trajectories in simulated time, and when the
world calls an arm motion done (speed, and the controller's in-position window).

Used by the world (:mod:`sim_robot.world`) and by tests that move the arm in-process the
way the world does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim_robot.physics import CellPhysics


def min_jerk(tau: float) -> float:
    """Position fraction of a rest-to-rest minimum-jerk move at normalised time ``tau``."""
    t = min(max(tau, 0.0), 1.0)
    return t * t * t * (10.0 - 15.0 * t + 6.0 * t * t)


@dataclass
class Trajectory:
    """A rest-to-rest move of a vector of axes, in simulated time."""

    start: np.ndarray
    goal: np.ndarray
    t0: float
    duration: float
    goal_id: int

    def at(self, t: float) -> np.ndarray:
        if self.duration <= 0.0:
            return self.goal.copy()
        return self.start + (self.goal - self.start) * min_jerk((t - self.t0) / self.duration)

    def running(self, t: float) -> bool:
        return t < self.t0 + self.duration


SETTLE_QD = 2e-3
"""rad/s (or m/s for the gripper): below this an axis whose trajectory ended is settled."""
IN_POSITION_TIMEOUT_S = 0.5
"""An arm that does not reach its in-position window this long after its trajectory ended
(blocked by a contact) is reported settled all the same, as without a window."""


def arm_settled(ph: CellPhysics, traj: Trajectory, t: float) -> bool:
    """The arm's motion along ``traj`` is done at simulated time ``t``: the trajectory has
    ended, every joint is slower than :data:`SETTLE_QD` and within the controller's
    in-position window of its goal (``cfg.in_position_rad``; 0: no window), or has given up
    waiting for the window."""
    if traj.running(t) or float(np.abs(ph.arm_qd()).max()) > SETTLE_QD:
        return False
    window = ph.cfg.in_position_rad
    if window <= 0.0 or t > traj.t0 + traj.duration + IN_POSITION_TIMEOUT_S:
        return True
    return float(np.abs(ph.arm_q() - traj.goal).max()) <= window
