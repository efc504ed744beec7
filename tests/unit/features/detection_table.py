"""Hand-tip and light-spot detection per condition, the detectors before this change beside
today's.

    MUJOCO_GL=egl .venv/bin/python -m tests.unit.features.detection_table [--before REV]
        [--quick] [--realistic]

Renders the real scene in-process (the 3 x 5 x 3 grid, both cameras), perturbs the images
(tests/unit/features/perturb.py, spot_conditions.py) and prints per condition: cases that
should be found, found within 1 px ("!n": n found more than 1 px off or where nothing may be
found), median / max error against the true point projected, and the median detection time
per image (best of 3 per image: the machine is shared). "Before" is
``services/features/handtip.py`` and ``spot.py`` at ``REV`` (default: the commit before the
detector became a package), loaded from git into private modules.
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from services.features.handtip import HandTipDetector, HandTipParams
from services.features.spot import detect_light_spot
from services.features.types import PointResult
from sim_robot.scene import SceneConfig
from tests.unit.features import conditions as C
from tests.unit.features import perturb as P
from tests.unit.features import spot_conditions as S
from tests.unit.features.rendered import (
    CALIBRATION_GRID,
    CORNERS_AND_CENTRE,
    Cell,
    Shot,
    realistic_config,
)

BEFORE_REV = "87d53a4"
"""The last commit with the single-module detector (fixed thresholds, fingers down)."""

Detect = Callable[[np.ndarray], PointResult]


@dataclass(frozen=True)
class Row:
    cases: int
    found: int
    """Found where they should be, within 1 px."""
    wrong: int
    """Found more than 1 px off, or found where nothing may be found."""
    median_px: float
    max_px: float
    time_ms: float


def evaluate(detect: Detect, cases: list[C.Case]) -> Row:
    errs, times, wrong, should = [], [], 0, 0
    for c in cases:
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            r = detect(c.img)
            best = min(best, time.perf_counter() - t0)
        times.append(best)
        if c.tip_px is None:
            wrong += int(r.found)
            continue
        should += 1
        if r.found:
            err = float(np.hypot(r.x_px - c.tip_px[0], r.y_px - c.tip_px[1]))
            errs.append(err)
            wrong += int(err > 1.0)
    e = np.array(errs) if errs else np.array([np.nan])
    return Row(should, int((e <= 1.0).sum()), wrong, float(np.median(e)), float(np.max(e)),
               1e3 * float(np.median(times)))  # fmt: skip


def _module_at(rev: str, path: str, name: str) -> object:
    """The module ``path`` at git revision ``rev``, imported under ``name``."""
    src = subprocess.run(
        ["git", "show", f"{rev}:{path}"], check=True, capture_output=True, text=True
    ).stdout
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location(name, f.name)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def old_detector(rev: str) -> Detect:
    """``HandTipDetector().detect`` of services/features/handtip.py at ``rev``."""
    mod = _module_at(rev, "services/features/handtip.py", "handtip_before")
    return mod.HandTipDetector().detect  # type: ignore[attr-defined, no-any-return]


def old_spot(rev: str) -> Detect:
    mod = _module_at(rev, "services/features/spot.py", "spot_before")
    return mod.detect_light_spot  # type: ignore[attr-defined, no-any-return]


def spot_row(detect: Callable[[np.ndarray, np.ndarray | None], PointResult],
             cases: list[S.SpotCase], with_reference: bool) -> Row:  # fmt: skip
    as_tip = [C.Case(c.img, c.spot_px) for c in cases]
    refs = {id(c.img): c.reference for c in cases}
    return evaluate(lambda im: detect(im, refs[id(im)] if with_reference else None), as_tip)


def spot_build(cell: Cell, quick: bool, hands: list[Shot]) -> dict[str, list[S.SpotCase]]:
    c = np.asarray(cell.cfg.ws_centre_base_m)
    fr = np.array(CORNERS_AND_CENTRE[: 3 if quick else 9])
    pairs = cell.spot_shots(c + fr * np.asarray(cell.cfg.ws_size_m))
    rng = np.random.default_rng(12)
    return {
        "spot (corners and centre)": S.plain(pairs),
        "light 50 %": S.gain(pairs, 0.5),
        "shot + read noise": S.scene_perturbed(pairs, lambda im, i: P.sensor_noise(im, rng)),
        "textured background": S.scene_perturbed(pairs, lambda im, i: P.texture(im, rng)),
        "round highlight like the spot": S.highlight(pairs, True),
        "streak highlight": S.highlight(pairs, False),
        "spot between the finger tips": S.between_the_fingers(pairs, hands),
        "no spot (must not find)": S.no_spot(pairs, hands),
    }


def build(cell: Cell, quick: bool) -> dict[str, list[C.Case]]:
    grid = CORNERS_AND_CENTRE if quick else CALIBRATION_GRID
    rng = np.random.default_rng(11)
    nominal = cell.shots(grid)
    sub = nominal[::3] if not quick else nominal
    rolled = {r: cell.shots(CORNERS_AND_CENTRE if quick else grid[::2], r) for r in (45, 90)}
    no_hand = [a.img for pair in cell.spot_shots(np.array([[0.55, 0.0, 0.45]])) for a in pair]
    return {
        "nominal (3x5x3, both cameras)": C.plain(nominal),
        "light 50 %": C.mapped(nominal, lambda im, i: P.gain(im, 0.5)),
        "light 150 %": C.mapped(nominal, lambda im, i: P.gain(im, 1.5)),
        "textured table": C.mapped(nominal, lambda im, i: P.texture(im, rng)),
        "shot + read noise": C.mapped(nominal, lambda im, i: P.sensor_noise(im, rng)),
        "defocus blur sigma 1 px": C.mapped(sub, lambda im, i: P.blur(im, 1.0)),
        "low contrast (x 0.35)": C.mapped(sub, lambda im, i: P.low_contrast(im)),
        "clutter + highlight": C.clutter(sub),
        "fingers rolled 45 deg": C.plain(rolled[45]),
        "fingers rolled 90 deg": C.plain(rolled[90]),
        "image turned 90/180/270": C.rotated90(sub),
        "image turned 20..340 deg": C.rotated(sub + sub, (20, 70, 110, 160, 200, 250, 290, 340)),
        "one finger cut by the border": C.finger_cut_lengthwise(sub),
        "tips cut off (must not find)": C.tips_cut_off(sub),
        "no hand in view (must not find)": C.no_hand(no_hand),
    }


def _cell(r: Row) -> str:
    if r.cases == 0:  # nothing may be found: how many were refused
        n = f"{r.wrong and '!'}{r.wrong}" if r.wrong else "none"
        return f"{n:>11s} {'':5s} {'':5s} {r.time_ms:5.1f}"
    n = f"{r.found}/{r.cases}" + (f" !{r.wrong}" if r.wrong else "")
    return f"{n:>11s} {r.median_px:5.2f} {r.max_px:5.2f} {r.time_ms:5.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--before", default=BEFORE_REV, help="git revision of the old detectors")
    ap.add_argument("--quick", action="store_true", help="corners and centre only")
    ap.add_argument("--realistic", action="store_true",
                    help="also the simulator's realistic cell (end faces, textures, ...)")
    args = ap.parse_args()
    cell = Cell(SceneConfig.ideal(render_samples=4))
    conds = build(cell, args.quick)
    hands = cell.shots(CORNERS_AND_CENTRE)
    spots = spot_build(cell, args.quick, hands)
    cell.close()
    det_face = None
    if args.realistic:
        cfg = realistic_config()
        real = Cell(cfg)
        shots = real.shots(CORNERS_AND_CENTRE if args.quick else CALIBRATION_GRID)
        face_mm = 1e3 * cfg.finger_end_face_m
        for roll in (45, 90):
            conds[f"realistic, rolled {roll} deg"] = C.plain(real.shots(CORNERS_AND_CENTRE, roll))
        conds[f"realistic cell (end face {face_mm:.0f} mm corrected)"] = C.plain(shots)
        det_face = HandTipDetector(replace(HandTipParams(), end_face_depth_mm=face_mm))
        real.close()
    before = old_detector(args.before)
    head = "found    med   max  t ms"
    print(f"hand tip{'':31s}| before:{head:>29s} | after:{head:>29s}")
    for name, cases in conds.items():
        after = det_face if det_face is not None and name.startswith("realistic") else None
        rows = [evaluate(before, cases), evaluate((after or HandTipDetector()).detect, cases)]
        print(f"{name:39s}| {_cell(rows[0]):35s} | {_cell(rows[1])}")
    spot_before = old_spot(args.before)
    print(f"\nlight spot{'':29s}| before:{head:>29s} | after, no reference:{head:>16s} | "
          f"after, spot-off reference:{head:>10s}")
    for name, sc in spots.items():
        rows = [
            spot_row(lambda im, ref: spot_before(im), sc, False),
            spot_row(detect_light_spot, sc, False),
            spot_row(detect_light_spot, sc, True),
        ]
        print(f"{name:39s}| " + " | ".join(f"{_cell(r):35s}" for r in rows))


if __name__ == "__main__":
    main()
