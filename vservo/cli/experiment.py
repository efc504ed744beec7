"""``vservo experiment``: experiments against ground truth (calibration; Section 10's tables).

The Section-10 commands share their options: the Annotated aliases below, and two option
groups (:mod:`vservo.cli.groups`): :class:`RowOptions` (calibration samples and stop rule of
Tables 2 and 3) and :class:`RunOptions` (cameras, noise, time, recording, output). One function,
:func:`run_section10`, turns them into the run.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import typer

from vservo.cli.common import CellOpt, Runs, _csv, console
from vservo.cli.groups import option_groups
from vservo.runtime.rundir import make_run_dir

if TYPE_CHECKING:
    from vservo.lab.section10 import GoalSpec, Row, Variant

__all__ = ["RowOptions", "RunOptions", "experiment_app", "run_section10"]

experiment_app = typer.Typer(no_args_is_help=True, help="Experiments against ground truth.")

SampleCounts = Annotated[str, typer.Option(help="comma-separated sample counts")]
ServoFactor = Annotated[float, typer.Option(help="servo factor")]
CalSamples = Annotated[int, typer.Option(help="calibration samples: 8, 45, 225")]
StopMm = Annotated[float, typer.Option(help="stop: error under this, each coordinate")]
Eta = Annotated[float, typer.Option(help="the controller's own stop, px")]
EtaMm = Annotated[
    float, typer.Option(help="... or when its Jacobian says less than this is left, mm")
]
MaxCycles = Annotated[int, typer.Option(help="cycle limit of a trial")]
Trials = Annotated[int, typer.Option(help="trials per row (seeded random start places)")]
Seed = Annotated[int, typer.Option(help="seed of the start places")]
Variants = Annotated[
    str, typer.Option(help="controllers: both, paper (P-control) or online (Broyden + adaptive)")
]
Camera = Annotated[
    str, typer.Option(help="stereo cameras: standard (640x480), wide (1280x960) or auto")
]
Noise = Annotated[float, typer.Option(help="image noise sigma, grey levels")]
TimeScale = Annotated[float, typer.Option(help="world time scale (0: as fast as possible)")]
Record = Annotated[bool, typer.Option(help="write a Rerun recording of the run")]
RenderSamples = Annotated[
    int, typer.Option(help="render samples per pixel (MSAA; 0: point-sampled, pixel-locked)")
]
Docs = Annotated[str, typer.Option(help="also copy the markdown and PNG to this directory")]


@dataclass(frozen=True, kw_only=True)
class RowOptions:
    """``--samples --stop-mm --eta --eta-mm --max-cycles``: the keyword arguments of
    ``section10.table2_rows`` and ``table3_rows`` beyond the servo factors."""

    samples: CalSamples = 45
    stop_mm: StopMm
    eta: Eta = 0.1
    eta_mm: EtaMm = 0.15
    max_cycles: MaxCycles


@dataclass(frozen=True, kw_only=True)
class RunOptions:
    """The options every Section-10 command ends with: how the trials run, where results go."""

    camera: Camera
    noise_sigma: Noise = 0.5
    time_scale: TimeScale = 0.0
    record: Record = True
    render_samples: RenderSamples = 4
    runs: Runs = "runs"
    docs: Docs = ""


def run_section10(
    name: str,
    rows: list[Row],
    *,
    trials: int,
    seed: int,
    variants: str | tuple[Variant, ...],
    run: RunOptions,
    title: str = "",
    goal: GoalSpec | None = None,
) -> None:
    """Check the parameters (exit 2 before anything moves), run the rows, write and print the
    results. ``variants`` is a name of ``section10.VARIANTS`` or the variants themselves;
    ``goal`` None: the working-space centre."""
    from vservo.lab import section10 as s10

    if isinstance(variants, str):
        if variants not in s10.VARIANTS:
            raise typer.BadParameter(f"--variants must be one of {', '.join(s10.VARIANTS)}")
        variants = s10.VARIANTS[variants]
    if run.camera not in ("standard", "wide", "auto"):
        raise typer.BadParameter("--camera must be standard, wide or auto")
    cfg = s10.BenchConfig(
        trials=trials,
        seed=seed,
        variants=variants,
        camera=run.camera,
        noise_sigma=run.noise_sigma,
        time_scale=run.time_scale,
        record=run.record,
        render_samples=run.render_samples,
        goal=goal or s10.GoalSpec(),
    )
    try:
        s10.preflight(rows, cfg)
    except s10.Section10Error as exc:
        console.print(f"[red]refused before anything moved:[/] {exc}")
        raise typer.Exit(2) from None
    run_dir = make_run_dir(run.runs, name)
    try:
        if name in s10.TABLES:
            title = title or s10.TABLES[name][0]
        res = s10.run_rows(name, rows, cfg, run_dir, console, title=title)
    except s10.Section10Error as exc:
        console.print(f"[red]refused before anything moved:[/] {exc}")
        raise typer.Exit(2) from None
    paths = s10.write_outputs(res, run_dir, run.docs or None)
    s10.print_table(console, res)
    console.print(f"{name} done in {res['wall_s']} s: " + ", ".join(paths))


@experiment_app.command("calibration")
def experiment_calibration(
    samples: SampleCounts = "8,45,225",
    s: Annotated[float, typer.Option(help="servo factor of the light-spot servo")] = 0.5,
    connect: Annotated[str, typer.Option(help="use a running cell instead of starting one")] = "",
    cell: CellOpt = "sim",
    runs: Runs = "runs",
) -> None:
    """Calibrate with 8, 45, 225 samples; compare with the true cameras; servo to a spot."""
    from vservo.lab.calibration_exp import run_calibration_experiment

    counts = _csv(samples, int, "--samples", "integers like 8,45,225")
    if not counts or any(n not in (8, 45, 225) for n in counts):
        raise typer.BadParameter("--samples: each count must be 8, 45 or 225")
    if not 0 < s <= 2:
        raise typer.BadParameter(f"--s must be in (0, 2], got {s}")
    run_dir = make_run_dir(runs, "experiment-calibration")
    res = run_calibration_experiment(run_dir, counts, connect or None, cell, s, console)
    console.print(f"results: {run_dir}/calibration_experiment.md (.json, .png)")
    ok = all(r.get("calibrate_ok") and r.get("servo", {}).get("ok") for r in res["rows"].values())
    raise typer.Exit(0 if ok else 1)


@experiment_app.command("grasping")
def experiment_grasping(
    trials: Annotated[int, typer.Option(help="randomised tables, every object per table")] = 20,
    seed: Annotated[int, typer.Option(help="seed of the layouts and light levels")] = 0,
    light: Annotated[str, typer.Option(help="light level range LO,HI (1.0 nominal)")] = "0.5,1.5",
    objects: Annotated[int, typer.Option(help="objects per table, of the seven")] = 5,
    connect: Annotated[str, typer.Option(help="use a running cell instead of starting one")] = "",
    cell: CellOpt = "sim",
    runs: Runs = "runs",
) -> None:
    """Grasp every object of randomised tables (Section 6); success per shape vs truth."""
    from vservo.lab.grasping_exp import run_grasping

    lo_hi = _csv(light, float, "--light", "two numbers like 0.5,1.5")
    if len(lo_hi) != 2 or not 0 < lo_hi[0] <= lo_hi[1] <= 3:
        raise typer.BadParameter("--light must be LO,HI with 0 < LO <= HI <= 3")
    if trials < 1:
        raise typer.BadParameter("--trials must be at least 1")
    if not 1 <= objects <= 7:
        raise typer.BadParameter("--objects must be 1..7")
    run_dir = make_run_dir(runs, "experiment-grasping")
    res = run_grasping(run_dir, trials, seed, connect or None, cell, (lo_hi[0], lo_hi[1]),
                       objects, console)  # fmt: skip
    console.print(f"results: {run_dir}/grasping.md (.json)")
    ok = all(o["grasped"] for t in res["trials"] for o in t["objects"])
    raise typer.Exit(0 if ok else 1)


@experiment_app.command("inspection")
def experiment_inspection(
    trials: Annotated[int, typer.Option(help="randomised tables, every peg per table")] = 20,
    seed: Annotated[int, typer.Option(help="seed of the layouts, orders and light levels")] = 0,
    light: Annotated[str, typer.Option(help="light level range LO,HI (1.0 nominal)")] = "0.5,1.5",
    connect: Annotated[str, typer.Option(help="use a running cell instead of starting one")] = "",
    cell: CellOpt = "sim",
    runs: Runs = "runs",
) -> None:
    """Grasp, view, describe and match every peg of randomised tables (Section 7); grasp
    success, correct hole and time per peg vs truth, with the Hu / matchShapes peers."""
    from vservo.lab.inspection_exp import run_inspection

    lo_hi = _csv(light, float, "--light", "two numbers like 0.5,1.5")
    if len(lo_hi) != 2 or not 0 < lo_hi[0] <= lo_hi[1] <= 3:
        raise typer.BadParameter("--light must be LO,HI with 0 < LO <= HI <= 3")
    if trials < 1:
        raise typer.BadParameter("--trials must be at least 1")
    run_dir = make_run_dir(runs, "experiment-inspection")
    res = run_inspection(run_dir, trials, seed, connect or None, cell, (lo_hi[0], lo_hi[1]),
                         console=console)  # fmt: skip
    console.print(f"results: {run_dir}/inspection.md (.json, _confusion.png, .rrd)")
    ok = all(o["correct"] and o["grasped"] for t in res["trials"] for o in t["objects"])
    raise typer.Exit(0 if ok else 1)


@experiment_app.command("detection")
def experiment_detection(
    conditions: Annotated[
        str, typer.Option(help="comma-separated conditions (default: all); see the table")
    ] = "",
    grid: Annotated[str, typer.Option(help="places per axis of the working space, NX,NY,NZ")] = (
        "3,5,3"
    ),
    camera: Annotated[str, typer.Option(help="stereo camera profile: standard or wide")] = (
        "standard"
    ),
    seed: Annotated[int, typer.Option(help="seed of the sensor noise and the set-up")] = 0,
    runs: Runs = "runs",
) -> None:
    """Hand-tip detection over a grid of the working space in each realism condition
    (light level, texture, specular object, finger roll) against the true tip projected."""
    from vservo.lab.detection import CONDITIONS, detection_markdown, run_detection_experiment

    valid = [c.name for c in CONDITIONS]
    names = (_csv(conditions, str, "--conditions", f"names among {', '.join(valid)}")
             if conditions else None)
    if names is not None and any(n not in valid for n in names):
        raise typer.BadParameter(f"--conditions: valid names are {', '.join(valid)}")
    nx, ny, nz = _grid3(grid)
    if camera not in ("standard", "wide"):
        raise typer.BadParameter(f"--camera must be standard or wide, got {camera!r}")
    run_dir = make_run_dir(runs, "experiment-detection")
    res = run_detection_experiment(run_dir, names, (nx, ny, nz), camera, seed, console.print)
    console.print(detection_markdown(res))
    console.print(f"results: {run_dir}/detection.md (.json)")
    raise typer.Exit(0 if all(r.get("meets_targets") for r in res["rows"]) else 1)


@experiment_app.command("detection-envelope")
def experiment_detection_envelope(
    views: Annotated[int, typer.Option(help="head views: nominal, the issue's, four corners,"
                                            " then seeded draws over the envelope")] = 12,
    random_places: Annotated[int, typer.Option(help="random hand places per view (besides"
                                                     " those aimed at the borders)")] = 6,
    cameras: Annotated[str, typer.Option(help="camera profiles, comma-separated")] = (
        "standard,wide"
    ),
    seed: Annotated[int, typer.Option(help="seed of the views, places and noise")] = 0,
    runs: Runs = "runs",
) -> None:
    """Hand-tip detection over the head's envelope (issue 10): the head disturbed (pan,
    tilt, zoom), fingers cut by the image border and seen 20-35 deg off the optical axis,
    against the true tip projected; exit 1 if a target is missed."""
    from vservo.lab.detection_views import envelope_markdown, run_envelope_experiment

    profiles = _csv(cameras, str, "--cameras", "names among standard, wide")
    if not profiles or any(c not in ("standard", "wide") for c in profiles):
        raise typer.BadParameter(f"--cameras: valid names are standard, wide; got {cameras!r}")
    if not 1 <= views <= 200 or not 0 <= random_places <= 100:
        raise typer.BadParameter("--views must be in 1..200 and --random-places in 0..100")
    run_dir = make_run_dir(runs, "experiment-detection-envelope")
    res = run_envelope_experiment(run_dir, profiles, views, random_places, seed, console.print)
    console.print(envelope_markdown(res))
    console.print(f"results: {run_dir}/detection_envelope.md (.json)")
    raise typer.Exit(0 if res["meets_targets"] else 1)


def _grid3(text: str) -> tuple[int, int, int]:
    vals = _csv(text, int, "--grid", "three integers like 3,5,3")
    if len(vals) != 3 or any(not 1 <= v <= 9 for v in vals):
        raise typer.BadParameter(f"--grid needs three integers in 1..9, got {text!r}")
    return vals[0], vals[1], vals[2]


@experiment_app.command("table1")
@option_groups
def experiment_table1(
    trials: Trials = 8,
    seed: Seed = 1,
    samples: SampleCounts = "225,45,8",
    s: ServoFactor = 0.5,
    cycles: Annotated[int, typer.Option(help="servo cycles per trial (the paper: 11)")] = 11,
    variants: Variants = "both",
    run: RunOptions = RunOptions(camera="standard"),
) -> None:
    """Table 1: calibrations with 225, 45, 8 samples; s = 0.5; 11 cycles; final error."""
    from vservo.lab import section10 as s10

    counts = _csv(samples, int, "--samples", "integers like 225,45,8")
    if cycles < 1:
        raise typer.BadParameter(f"--cycles must be at least 1, got {cycles}")
    rows = s10.table1_rows(counts, s=s, cycles=cycles)
    run_section10("table1", rows, trials=trials, seed=seed, variants=variants, run=run)


@experiment_app.command("table2")
@option_groups
def experiment_table2(
    trials: Trials = 8,
    seed: Seed = 1,
    factors: Annotated[str, typer.Option(help="comma-separated servo factors s")] = "0.5,0.7,1.0",
    row: RowOptions = RowOptions(stop_mm=2.0, max_cycles=40),
    variants: Variants = "both",
    run: RunOptions = RunOptions(camera="standard"),
) -> None:
    """Table 2: s = 0.5, 0.7, 1.0; cycles until < 2 mm; final error; oversteering."""
    from vservo.lab import section10 as s10

    fs = _csv(factors, float, "--factors", "numbers like 0.5,0.7,1.0")
    rows = s10.table2_rows(fs, **dataclasses.asdict(row))
    run_section10("table2", rows, trials=trials, seed=seed, variants=variants, run=run)


@experiment_app.command("table3")
@option_groups
def experiment_table3(
    trials: Trials = 6,
    seed: Seed = 1,
    s: ServoFactor = 0.5,
    row: RowOptions = RowOptions(stop_mm=4.0, max_cycles=60),
    variants: Variants = "both",
    run: RunOptions = RunOptions(camera="wide"),
) -> None:
    """Table 3: head disturbed after calibration (the paper's six rows); look-and-move."""
    from vservo.lab import section10 as s10

    rows = s10.table3_rows(s=s, **dataclasses.asdict(row))
    run_section10("table3", rows, trials=trials, seed=seed, variants=variants, run=run)


@experiment_app.command("servo")
@option_groups
def experiment_servo(
    pan_deg: Annotated[float, typer.Option(help="pan change after calibration, deg")] = 0.0,
    tilt_deg: Annotated[float, typer.Option(help="tilt change (> 0 looks down), deg")] = 0.0,
    focal_delta_mm: Annotated[float, typer.Option(help="focal length change, mm")] = 0.0,
    s: ServoFactor = 0.5,
    samples: CalSamples = 45,
    trials: Trials = 10,
    seed: Seed = 1,
    eta: Eta = 0.1,
    eta_mm: EtaMm = 0.15,
    max_cycles: MaxCycles = 60,
    fixed_cycles: Annotated[int, typer.Option(help="> 0: exactly this many cycles")] = 0,
    stop_mm: StopMm = 4.0,
    broyden: Annotated[bool, typer.Option(help="online Jacobian update (Broyden)")] = False,
    adaptive: Annotated[bool, typer.Option(help="adaptive servo factor")] = False,
    adaptive_law: Annotated[
        str, typer.Option(help="approach: 0.9 far from the goal, s near it; visp: inverse")
    ] = "approach",
    goal: Annotated[
        str,
        typer.Option(
            help="goal X,Y,Z in metres, base frame, inside the working space shrunk by 20 mm"
            " (X 0.47..0.63, Y -0.18..0.18, Z 0.37..0.53); default: the working-space centre"
        ),
    ] = "",
    random_goals: Annotated[
        bool,
        typer.Option(
            help="a seeded (--seed) random goal per trial, uniform in the working space shrunk"
            " by 20 mm, each with its own random start place"
        ),
    ] = False,
    run: RunOptions = RunOptions(camera="auto"),
) -> None:
    """Any row: disturbance, s, samples, eta, options, trials, goals; e.g. --pan-deg 7 --s 0.6,
    --goal 0.47,-0.17,0.38 or --random-goals --trials 20."""
    from vservo.lab import section10 as s10

    d = s10.Disturbance(pan_deg, tilt_deg, focal_delta_mm)
    if adaptive_law not in ("approach", "visp"):
        raise typer.BadParameter("--adaptive-law must be approach or visp")
    goal_m: tuple[float, float, float] | None = None
    if goal:
        xyz = _csv(goal, float, "--goal", "three numbers X,Y,Z in metres")
        if len(xyz) != 3:
            raise typer.BadParameter(f"--goal must be three numbers X,Y,Z in metres, got {goal!r}")
        goal_m = (xyz[0], xyz[1], xyz[2])
    goals = s10.GoalSpec(base_m=goal_m, random=random_goals)
    variant = s10.Variant("custom", broyden, adaptive, adaptive_law)
    row = s10.Row(
        key=f"{d.label()}, s = {s:g}, {samples} samples",
        samples=samples,
        disturbance=d,
        spec=s10.ServoSpec(
            s=s,
            eta=eta,
            eta_mm=eta_mm,
            max_cycles=max(max_cycles, fixed_cycles),
            fixed_cycles=fixed_cycles,
            stop_mm=None if fixed_cycles else stop_mm,
        ),
    )
    title = f"Servo: {row.key}, {variant.label}"
    if not goals.centre:
        title += f", {goals.label()}"
    run_section10(
        "servo",
        [row],
        trials=trials,
        seed=seed,
        variants=(variant,),
        run=run,
        title=title,
        goal=goals,
    )


@experiment_app.command("envelope")
@option_groups
def experiment_envelope(
    trials: Annotated[
        int, typer.Option(help="seeded random (disturbance, start) pairs (issue 10: >= 100)")
    ] = 100,
    seed: Annotated[int, typer.Option(help="seed of the disturbances and start places")] = 1,
    samples: Annotated[int, typer.Option(help="calibration samples: 8, 45, 225")] = 45,
    variants: Variants = "both",
    perspective: Annotated[
        bool, typer.Option(help="correct the hand tip for the fingers' depth difference")
    ] = True,
    eta: Annotated[
        float, typer.Option(help="the controller's image stop ||Q* - Q|| <= eta, px")
    ] = 0.1,
    run: RunOptions = RunOptions(camera="auto"),
) -> None:
    """The whole disturbance envelope (issue 10): random pairs over pan -25..+25 deg, tilt
    -8..+8 deg, focal change -6..+5 mm and start places; a map of success and final error
    (PNG), JSON, markdown; issue 10's targets with PASS/FAIL (exit 1 if one fails)."""
    from vservo.lab import envelope as env
    from vservo.lab import section10 as s10

    if variants not in s10.VARIANTS:
        raise typer.BadParameter(f"--variants must be one of {', '.join(s10.VARIANTS)}")
    cfg = env.EnvelopeConfig(
        trials=trials,
        seed=seed,
        variants=s10.VARIANTS[variants],
        camera=run.camera,
        noise_sigma=run.noise_sigma,
        time_scale=run.time_scale,
        record=run.record,
        render_samples=run.render_samples,
        samples=samples,
        perspective=perspective,
        eta=eta,
    )
    try:
        with console.status(f"drawing {trials} pairs and checking them against the cameras ..."):
            draw = env.plan_envelope(cfg)
    except s10.Section10Error as exc:
        console.print(f"[red]refused before anything moved:[/] {exc}")
        raise typer.Exit(2) from None
    run_dir = make_run_dir(run.runs, env.NAME)
    res = env.run_envelope(cfg, run_dir, console, draw=draw)
    paths = env.write_outputs(res, run_dir, run.docs or None)
    env.print_targets(console, res)
    console.print(f"envelope done in {res['wall_s']} s: " + ", ".join(paths))
    raise typer.Exit(0 if env.targets_met(res) else 1)
