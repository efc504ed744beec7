"""The envelope benchmark on one cell: preflight (the pairs drawn and checked before
anything moves), the cell started as Section 10's runner starts it, one calibration at
the nominal head, then per pair the head disturbed, the light spot at the goal, a trial
per controller, the head restored; partial results saved after each pair."""

from __future__ import annotations

import os
import time
from dataclasses import asdict, dataclass, replace
from typing import Any

from rich.console import Console
from rich.markup import escape

from sim_robot.scene.realism import default_realism, realism_elements
from vservo.lab.envelope.draw import (
    FOCAL_RANGE_MM,
    PAN_RANGE_DEG,
    PATH_POINTS,
    TILT_RANGE_DEG,
    Draw,
    Pair,
    draw_pairs,
    row_of,
)
from vservo.lab.envelope.outcome import SUCCESS_MM, classify, envelope_success, summarize_run
from vservo.lab.lab import Lab
from vservo.lab.section10 import (
    GOAL_BASE_M,
    MIN_START_DISTANCE_M,
    ONLINE,
    PAPER,
    VIEW_MARGIN_PX,
    Bench,
    BenchConfig,
    Section10Error,
    ServoSpec,
    Variant,
    check_cameras,
    experiment_cell,
    validate,
)
from vservo.lab.section10.report import save_json
from vservo.runtime.rundir import stamp_iso

__all__ = ["CALIBRATION_SAMPLES", "NAME", "SPEC", "EnvelopeConfig", "plan_envelope", "run_envelope"]

NAME = "envelope"
"""The experiment's name: its run directory's tag and its files' stem."""
CALIBRATION_SAMPLES = 45
SPEC = ServoSpec(s=0.5, eta=0.1, eta_mm=0.15, stall_ratio=0.8, max_cycles=60, stop_mm=SUCCESS_MM)
"""Table 3's servo with issue 10's 1 mm as the stop."""


@dataclass(frozen=True)
class EnvelopeConfig:
    """How the benchmark runs: pairs, seed, controllers, cameras, images, recording."""

    trials: int = 100
    """(disturbance, start) pairs."""
    seed: int = 1
    variants: tuple[Variant, ...] = (PAPER, ONLINE)
    camera: str = "auto"
    noise_sigma: float = 0.5
    time_scale: float = 0.0
    record: bool = True
    render_samples: int = 4
    samples: int = CALIBRATION_SAMPLES
    """Calibration samples (8, 45, 225); the benchmark's figures are with 45."""
    perspective: bool = True
    """The hand tip's perspective correction (:attr:`ServoSpec.perspective`)."""
    eta: float = SPEC.eta
    """The controller's image stop (:attr:`ServoSpec.eta`), px."""

    @property
    def spec(self) -> ServoSpec:
        """:data:`SPEC` with this run's perspective setting and image stop."""
        return replace(SPEC, perspective=self.perspective, eta=self.eta)

    def bench_config(self) -> BenchConfig:
        """The same settings as Section 10's, for its validation and its Bench."""
        return BenchConfig(
            trials=self.trials,
            seed=self.seed,
            variants=self.variants,
            camera=self.camera,
            noise_sigma=self.noise_sigma,
            time_scale=self.time_scale,
            record=self.record,
            look_and_move=False,
            render_samples=self.render_samples,
        )


def plan_envelope(cfg: EnvelopeConfig) -> Draw:
    """Everything refused before anything moves: the parameters (Section 10's ranges), the
    camera profile, and the pairs, each checked against the true cameras."""
    if cfg.camera not in ("standard", "wide", "auto"):
        raise Section10Error(f"--camera must be standard, wide or auto, got {cfg.camera!r}")
    bc = cfg.bench_config()
    validate([], bc)
    draw = draw_pairs(cfg.trials, cfg.seed, cfg.camera, cfg.samples, cfg.spec)
    validate([row_of(p.disturbance, cfg.samples, cfg.spec) for p in draw.pairs], bc)
    return draw


def run_envelope(
    cfg: EnvelopeConfig,
    run_dir: str,
    console: Console | None = None,
    draw: Draw | None = None,
    lab: Lab | None = None,
) -> dict[str, Any]:
    """Run every pair with every controller on one cell (``lab``'s, or one started here)
    and return the result (also saved as ``envelope.json`` after each pair)."""
    console = console or Console(stderr=True)
    draw = draw or plan_envelope(cfg)
    os.makedirs(run_dir, exist_ok=True)
    t_start = time.monotonic()
    result: dict[str, Any] = {
        "experiment": NAME,
        "title": "The disturbance envelope (issue 10)",
        "started": stamp_iso(),
        "config": {
            **{k: v for k, v in asdict(cfg).items() if k != "variants"},
            "camera": draw.camera,
            "camera_requested": cfg.camera,
            "variants": [asdict(v) | {"label": v.label} for v in cfg.variants],
            "samples": cfg.samples,
            "spec": asdict(cfg.spec),
            "success_mm": SUCCESS_MM,
            "envelope": {
                "pan_deg": PAN_RANGE_DEG,
                "tilt_deg": TILT_RANGE_DEG,
                "focal_delta_mm": FOCAL_RANGE_MM,
            },
            "goal_base_m": GOAL_BASE_M.tolist(),
            "min_start_distance_mm": MIN_START_DISTANCE_M * 1e3,
            "view_margin_px": VIEW_MARGIN_PX,
            "path_margin_points": PATH_POINTS,
            "realism": list(realism_elements(default_realism())),
        },
        "refused_draws": draw.refused_summary(),
        "pairs": [],
    }
    summarize_run(result)
    if lab is not None:
        _run_on(lab, cfg, draw, result, run_dir, console)
    else:
        with experiment_cell(run_dir, draw.camera, cfg, console) as lb:
            _run_on(lb, cfg, draw, result, run_dir, console)
    result["finished"] = stamp_iso()
    result["wall_s"] = round(time.monotonic() - t_start, 1)
    summarize_run(result)
    save_json(result, run_dir, NAME)
    return result


def _run_on(
    lb: Lab,
    cfg: EnvelopeConfig,
    draw: Draw,
    result: dict[str, Any],
    run_dir: str,
    console: Console,
) -> None:
    check_cameras(lb, draw.camera)
    bench = Bench(lb, run_dir, console)
    result["nominal_head"] = {k: getattr(bench.head0, k) for k in bench.head0.__struct_fields__}
    cal = bench.calibrate(cfg.samples)
    result["calibration"] = cal
    for pair in draw.pairs:
        result["pairs"].append(_run_pair(bench, cal["path"], pair, cfg, console))
        summarize_run(result)
        save_json(result, run_dir, NAME)  # partial results survive an interruption


def _run_pair(
    bench: Bench, cal: str, pair: Pair, cfg: EnvelopeConfig, console: Console
) -> dict[str, Any]:
    t0 = time.monotonic()
    d = pair.disturbance
    out: dict[str, Any] = pair.summary()
    head = bench.disturb(d) if not d.none else bench.head0
    out["head"] = {k: getattr(head, k) for k in head.__struct_fields__}
    out["variants"] = {}
    try:
        bench.show_goal(GOAL_BASE_M)
        for v in cfg.variants:
            tag = f"p{pair.index:03d}-{v.name}"
            tr = bench.trial(cal, cfg.spec, v, pair.start_base_m, tag, GOAL_BASE_M)
            tr["envelope_success"] = envelope_success(tr)
            tr["failure_class"] = classify(tr)
            out["variants"][v.name] = tr
            console.print(f"  pair {pair.index} ({d.label()}) \\[{v.name}]: {trial_text(tr)}")
    finally:
        if not d.none:
            bench.restore()
    out["wall_s"] = round(time.monotonic() - t0, 1)
    return out


def trial_text(t: dict[str, Any]) -> str:
    """One trial on the console: its stop and end, or its failure's class and cause."""
    if t["failure_class"] is not None and not t["success"]:
        cause = escape(t["cause"][:160])
        return f"[red]failed ({t['failure_class']})[/]: {cause} \\[{t['wall_s']:.1f} s]"
    f = t["end_error_mm"]
    txt = (
        f"{t['stop_cycle']} cycles to {SUCCESS_MM:g} mm, end {t['end_cycle']}: "
        f"({abs(f[0]):.2f}, {abs(f[1]):.2f}, {abs(f[2]):.2f}) mm"
    )
    if t["failure_class"] is not None:
        txt = f"[red]failed ({t['failure_class']})[/]: " + txt
    return txt + f" \\[{t['wall_s']:.1f} s]"
