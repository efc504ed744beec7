"""Section 10 of the paper as a reproducible benchmark: Tables 1-3 in simulation.

Evaluation side: this module reads ground truth (``truth/``, the scene model) to judge the
servo and to check before anything moves that a disturbed head still sees the goal; the
cell is driven only through the controller's jobs (``calibrate``, ``servo_spot``,
``look_and_move``), the head driver and the experiment-only scene control (light spot).

Setup as in the paper: the goal is the working-space centre, marked by a light spot, so Q*
is the spot detected in both images and Q the detected hand tip; the stacked Jacobian of
eq. (11) on the calibrated M1, M2 and the control law of eq. (10). Each trial starts from
a seeded random place in the working space; the positioning error is the true hand tip
minus the goal, per coordinate, taken at the instant of each cycle's measurement (the
first ground-truth state after the arm reported the motion done). Beyond the paper the
goal can be anywhere in the working space shrunk by 20 mm (``GoalSpec``: one fixed goal,
or a seeded random goal per trial with its own start place), each checked in view of both
cameras before anything moves.

* ``table1``: calibrations with 225, 45, 8 samples; s = 0.5; exactly 11 cycles.
* ``table2``: s = 0.5, 0.7, 1.0; cycles until the error is under 2 mm in each coordinate.
* ``table3``: the head disturbed after calibration (the paper's six rows), s = 0.5, until
  under 4 mm; and the error of the ultimate look-and-move strategy.
* ``servo``: any row (disturbance, s, samples, eta, options, goals) anyone wants.

The paper's stop criteria are on the world error, which the controller must not see: the
controller servos until its own image criterion (``||Q* - Q|| <= eta``) or a cycle limit,
and the experiment finds the first cycle whose world error is under the threshold. That
cycle's count and error are the paper's figures ("stop"); the controller's own end of the
run is reported too ("end"). Every table runs with the paper's P-controller and with the
online Jacobian update (Broyden) plus the adaptive servo factor.

Layout, one concern a module (lowest first): ``errors``, ``goals`` (the goal box, a fixed
goal's validation, random goals), ``config`` (defaults, disturbances, variants, rows,
validation), ``tables`` (the paper's Tables 1-3 and their rows), ``views`` (the cameras'
geometry, preflight: goals and start places in view), ``stats`` (a trial's figures,
median/max, oversteer), ``trials`` (the bench and one trial on a cell), ``goal_report``
(per-goal table and plot), ``report`` (JSON, markdown, PNG, console table), ``runner`` (a
table on a cell). Callers write
``from vservo.lab import section10 as s10``; the names they use are re-exported here.
"""

from vservo.lab.section10.config import (
    FOCAL_DELTA_MM,
    GOAL_BASE_M,
    MAX_PAN_DEG,
    MAX_TILT_DEG,
    MIN_START_DISTANCE_M,
    NOMINAL_FOCAL_M,
    ONLINE,
    OVERSTEER_COUPLING,
    OVERSTEER_NOISE_MM,
    PAPER,
    VARIANTS,
    VIEW_MARGIN_PX,
    BenchConfig,
    Disturbance,
    Row,
    Section10Error,
    ServoSpec,
    Variant,
    validate,
)
from vservo.lab.section10.goal_report import goals_markdown, plot_goals
from vservo.lab.section10.goals import (
    GOAL_MARGIN_M,
    GoalSpec,
    box_text,
    draw_goals,
    goal_box,
    trial_goals,
    validate_goal,
)
from vservo.lab.section10.report import (
    markdown,
    plot,
    print_table,
    write_outputs,
)
from vservo.lab.section10.runner import (
    cell_env,
    check_cameras,
    experiment_cell,
    run_rows,
)
from vservo.lab.section10.stats import (
    evaluate_trial,
    steering,
    summarize,
)
from vservo.lab.section10.tables import (
    PAPER_LOOK_AND_MOVE,
    PAPER_TABLE1,
    PAPER_TABLE2,
    PAPER_TABLE3,
    TABLES,
    table1_rows,
    table2_rows,
    table3_rows,
)
from vservo.lab.section10.trials import (
    Bench,
    err_mm,
    truth_after,
)
from vservo.lab.section10.views import (
    Plan,
    ViewGeometry,
    check_views,
    goal_in_view,
    hand_points,
    pick_camera,
    preflight,
    start_places,
    view_geometry,
)

__all__ = [
    "FOCAL_DELTA_MM",
    "GOAL_BASE_M",
    "GOAL_MARGIN_M",
    "MAX_PAN_DEG",
    "MAX_TILT_DEG",
    "MIN_START_DISTANCE_M",
    "NOMINAL_FOCAL_M",
    "ONLINE",
    "OVERSTEER_COUPLING",
    "OVERSTEER_NOISE_MM",
    "PAPER",
    "PAPER_LOOK_AND_MOVE",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "TABLES",
    "VARIANTS",
    "VIEW_MARGIN_PX",
    "Bench",
    "BenchConfig",
    "Disturbance",
    "GoalSpec",
    "Plan",
    "Row",
    "Section10Error",
    "ServoSpec",
    "Variant",
    "ViewGeometry",
    "box_text",
    "cell_env",
    "check_cameras",
    "check_views",
    "draw_goals",
    "err_mm",
    "evaluate_trial",
    "experiment_cell",
    "goal_box",
    "goal_in_view",
    "goals_markdown",
    "hand_points",
    "markdown",
    "pick_camera",
    "plot",
    "plot_goals",
    "preflight",
    "print_table",
    "run_rows",
    "start_places",
    "steering",
    "summarize",
    "table1_rows",
    "table2_rows",
    "table3_rows",
    "trial_goals",
    "truth_after",
    "validate",
    "validate_goal",
    "view_geometry",
    "write_outputs",
]
