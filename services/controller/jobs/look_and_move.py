"""The ``look_and_move`` job: Section 10's "ultimate look-and-move" baseline.

One look, one move, no feedback: the light spot is detected in both images, triangulated
with the calibrated M1, M2 (stale if the head moved since) and the hand is sent there in
one step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from services.controller.jobs.context import JobContext
from services.controller.jobs.detections import spot_px
from services.controller.jobs.params import Params, str_param
from services.controller.stepper import ArmStepper
from vservo import calib
from vservo.errors import ServoError
from vservo.runtime.client import CommandRejected
from vservo.vs import triangulate

__all__ = ["job_look_and_move"]


def job_look_and_move(ctx: JobContext, params: Params) -> tuple[str, Params]:
    """Triangulate the light spot and move the hand there in one step.

    Parameters: ``calibration`` (file). The job reports the triangulated goal and the
    arm's reached place; how far that is from the real goal is for an experiment to judge.
    A goal outside the arm's box is refused by the arm driver: then the job fails with that
    cause (the triangulated goal is still written to ``look_and_move.json``).
    """
    path = str_param(params, "calibration", ctx.calibration_path or calib.DEFAULT_PATH)
    cal = calib.load(path)
    head = ctx.client.head_state()
    moved = cal.head_moved(head)
    arm = ArmStepper(ctx.client, "look_and_move", settle=True)
    f0 = arm.measure(("hand_tip", "light_spot"))
    spots = np.array([spot_px(f0, 0), spot_px(f0, 1)])
    goal = triangulate([cal.M1, cal.M2], spots)
    record: dict[str, Any] = {
        "ok": False,
        "spot_px": spots.tolist(),
        "spot_capture_ns": f0.capture_ns,
        "goal_base_m": goal.tolist(),
        "start_p_tip_base_m": arm.p_base_m.tolist(),
        "head_moved": moved,
        "reason": "",
    }
    try:
        arm.move_to(goal)
    except (CommandRejected, ServoError) as exc:
        record["reason"] = f"move to the triangulated goal refused: {exc}"
        ctx.write_json("look_and_move.json", record)
        raise ServoError(str(record["reason"])) from None
    record.update(ok=True, final_p_tip_base_m=arm.p_base_m.tolist(), final_done_ns=arm.done_ns)
    out = ctx.write_json("look_and_move.json", record)
    ctx.status("look_and_move", 1, arm.p_base_m.tolist(), [], done=True, message="moved")
    return out, {
        "goal_x_m": float(goal[0]),
        "goal_y_m": float(goal[1]),
        "goal_z_m": float(goal[2]),
    }
