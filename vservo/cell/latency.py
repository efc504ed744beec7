"""Servo-cycle latency split by stage, and budgets to check it against.

Every message carries a trace of stamps (capture, image_server, features_rx, features) and
the controller adds its own (measured, control, command) and the arm driver's reply its
(arm_rx, arm_accepted, arm_done). All stamps are ``time.time_ns()`` of the process that made
them: on one machine the clocks are the same clock. Across machines the hosts must run
NTP/PTP (chrony keeps LAN offsets well under a millisecond, far below these budgets), or
the stage figures that cross a host boundary include the offset; ``vservo bench latency``
reports negative stage times, the sign of a clock offset, instead of hiding them.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from vservo.errors import ConfigError

STAGES: tuple[tuple[str, str, str], ...] = (
    ("capture", "grab", "image_server"),
    ("image_transport", "image_server", "features_rx"),
    ("feature_extraction", "features_rx", "features"),
    ("features_transport", "features", "measured"),
    ("control_computation", "measured", "control"),
    ("command_transport", "control", "arm_rx"),
    ("arm_acceptance", "arm_rx", "arm_accepted"),
    ("motion", "arm_accepted", "arm_done"),
    ("wait_fresh_frame", "arm_done", "next_grab"),
)
"""(stage, from stamp, to stamp), in the order a cycle runs through them. ``grab``: the
camera starts taking the frame (here: rendering a world state at or after ``arm_done``);
the time from the motion's end to it (reply, measure request, capture request) is the
wait for a fresh frame, and ``capture`` is producing the images."""

PERCEPTION_TO_COMMAND = ("perception_to_command", "grab", "arm_accepted")
"""Capture to command accepted, motion excluded: the system's own reaction time."""

BUDGET_RESOURCE = "budgets.toml"
"""The shipped budgets, package data of :mod:`vservo.cell` (found in an installed wheel too)."""


def stage_times_ms(stamps: Mapping[str, float]) -> dict[str, float]:
    """Stage durations (ms) from one cycle's stamps (ns); stages with a missing stamp are
    left out. ``stamps`` keys are the trace stage names (see :data:`STAGES`)."""
    out: dict[str, float] = {}
    for name, a, b in (*STAGES, PERCEPTION_TO_COMMAND):
        if a in stamps and b in stamps:
            out[name] = (float(stamps[b]) - float(stamps[a])) * 1e-6
    if "grab" in stamps and "next_grab" in stamps:
        out["cycle"] = (float(stamps["next_grab"]) - float(stamps["grab"])) * 1e-6
    return out


@dataclass(frozen=True)
class Budget:
    profile: str
    description: str
    stages_ms: dict[str, float]
    """Per-stage budget at the profile's percentile; a stage not listed is not budgeted."""
    percentile: float


def load_budgets(path: str | None = None) -> dict[str, Budget]:
    """Budgets from ``path``, or the shipped ones (:data:`BUDGET_RESOURCE`) when ``None``."""
    where = path or f"vservo.cell/{BUDGET_RESOURCE}"
    try:
        if path is None:
            raw = tomllib.loads(resources.files("vservo.cell").joinpath(BUDGET_RESOURCE)
                                .read_text(encoding="utf-8"))
        else:
            with open(path, "rb") as fh:
                raw = tomllib.load(fh)
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read the budget file {where!r}: {exc}; pass an existing "
                          "TOML file with [profile.NAME] tables") from None
    out = {}
    for name, prof in raw.get("profile", {}).items():
        out[name] = Budget(profile=name, description=str(prof.get("description", "")),
                           stages_ms={k: float(v) for k, v in prof.get("stages_ms", {}).items()},
                           percentile=float(prof.get("percentile", 99)))
    if not out:
        raise ConfigError(f"{where!r} defines no [profile.*] table")
    return out


def get_budget(profile: str, path: str | None = None) -> Budget:
    budgets = load_budgets(path)
    if profile not in budgets:
        raise ConfigError(f"unknown budget profile {profile!r}; valid: {', '.join(budgets)}")
    return budgets[profile]


@dataclass(frozen=True)
class StageRow:
    stage: str
    n: int
    p50: float
    p95: float
    p99: float
    max: float
    budget_ms: float | None
    at_percentile: float
    within: bool | None


def check(samples: Sequence[Mapping[str, float]], budget: Budget) -> list[StageRow]:
    """Per stage: p50, p95, p99, max over ``samples`` (one dict per cycle, ms) and whether
    the stage's value at the budget's percentile is within its budget."""
    names = [s[0] for s in STAGES] + [PERCEPTION_TO_COMMAND[0], "cycle"]
    rows = []
    for name in names:
        v = np.array([s[name] for s in samples if name in s and math.isfinite(s[name])])
        b = budget.stages_ms.get(name)
        if v.size == 0:
            rows.append(StageRow(name, 0, *(math.nan,) * 4, b, budget.percentile, None))
            continue
        at = float(np.percentile(v, budget.percentile))
        rows.append(StageRow(
            name, int(v.size), float(np.percentile(v, 50)), float(np.percentile(v, 95)),
            float(np.percentile(v, 99)), float(v.max()), b, budget.percentile,
            None if b is None else at <= b))
    return rows


def rows_json(rows: Sequence[StageRow]) -> list[dict[str, Any]]:
    return [r.__dict__ for r in rows]
