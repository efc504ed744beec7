"""The whole disturbance envelope as a benchmark (issue 10): ``vservo experiment envelope``.

N seeded random (disturbance, start) pairs over pan -25..+25 deg, tilt -8..+8 deg and a
focal change of -6..+5 mm (nominal 17 mm), each start place random in the working space,
every pair checked against the true cameras before anything moves; one calibration at the
nominal head, then per pair the head disturbed and a trial per controller (Section 10's
``Bench``) onto the working-space centre, marked by the light spot. Outputs: the JSON
(every pair, every trial, each failure classified by its cause), a markdown report with
issue 10's targets and a PNG map of success and final error over the envelope.

Layout (lowest first): ``draw`` (the pairs and their checks), ``outcome`` (success, failure
classes, per-controller figures, the targets), ``plot`` (the map), ``report`` (markdown,
outputs, the targets on the console), ``run`` (the benchmark on a cell). Callers write
``from vservo.lab import envelope``; the names they use are re-exported here.
"""

from vservo.lab.envelope.draw import (
    FOCAL_RANGE_MM,
    PAN_RANGE_DEG,
    TILT_RANGE_DEG,
    Draw,
    Pair,
    draw_pairs,
)
from vservo.lab.envelope.outcome import (
    FAILURE_CLASSES,
    SUCCESS_MM,
    classify,
    envelope_success,
    summarize_run,
    targets,
)
from vservo.lab.envelope.plot import plot_map
from vservo.lab.envelope.report import markdown, print_targets, targets_met, write_outputs
from vservo.lab.envelope.run import (
    CALIBRATION_SAMPLES,
    NAME,
    SPEC,
    EnvelopeConfig,
    plan_envelope,
    run_envelope,
)

__all__ = [
    "CALIBRATION_SAMPLES",
    "FAILURE_CLASSES",
    "FOCAL_RANGE_MM",
    "NAME",
    "PAN_RANGE_DEG",
    "SPEC",
    "SUCCESS_MM",
    "TILT_RANGE_DEG",
    "Draw",
    "EnvelopeConfig",
    "Pair",
    "classify",
    "draw_pairs",
    "envelope_success",
    "markdown",
    "plan_envelope",
    "plot_map",
    "print_targets",
    "run_envelope",
    "summarize_run",
    "targets",
    "targets_met",
    "write_outputs",
]
