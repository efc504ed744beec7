"""What each realism element costs to render: ``bench_render`` (timing, no assertions).

Every variant renders the stereo pair the way the simulated camera driver does (defocus at
the cell's focus distance, sensor noise, the arm at the working-space centre) ``n`` times;
the variants take turns (round robin) so that a loaded machine slows them alike. Reported:
the median per variant and its difference from the idealised cell. Variants: the idealised
cell, each render-side element alone, every element on, and two shadow alternatives (map
size, which lamps cast). ``python -m vservo.lab.render_bench [n]`` prints the table.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

__all__ = ["RENDER_ELEMENTS", "bench_render", "bench_table"]

RENDER_ELEMENTS = ("antialias", "shadows", "texture", "specular", "fingers", "sensor",
                   "distortion")
"""The realism elements that act on the images (drift and kinematic do not)."""


def _variants() -> list[tuple[str, Any, Callable[[Any], None] | None]]:
    from sim_robot.scene import SceneConfig

    def only(spec: str) -> Any:
        cfg = SceneConfig().with_realism(spec)
        return dataclasses.replace(cfg, render_samples=cfg.render_samples if
                                   "antialias" in spec or spec == "on" else 0)

    out: list[tuple[str, Any, Callable[[Any], None] | None]] = [("idealised", only("off"), None)]
    for e in RENDER_ELEMENTS:
        out.append((e, only(e), None))
    out.append(("all on (realistic)", only("on"), None))
    shadows = only("shadows")

    def map_size(n: int, clip: float) -> Callable[[Any], None]:
        def f(model: Any) -> None:
            model.vis.quality.shadowsize = n
            model.vis.map.shadowclip = clip

        return f

    def both_lamps(model: Any) -> None:
        model.light_castshadow[:] = True

    out.append(("shadows, map 2048 over +-2 m", shadows, map_size(2048, 1.0)))
    out.append(("shadows, map 4096 over +-2 m", shadows, map_size(4096, 1.0)))
    out.append(("shadows, both lamps cast", shadows, both_lamps))
    return out


def bench_render(n: int = 50, seed: int = 0) -> list[dict[str, Any]]:
    """Median stereo render time (ms) per variant over ``n`` renders each, in one run."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from sim_robot.physics import CellPhysics
    from sim_robot.render import StereoRenderer

    cells = []
    for name, cfg, tweak in _variants():
        ph = CellPhysics(cfg)
        if tweak is not None:
            tweak(ph.model)
        cells.append((name, ph, StereoRenderer(ph.model, cfg)))
    times: dict[str, list[float]] = {name: [] for name, _, _ in cells}
    rng = np.random.default_rng(seed)
    try:
        for _, ph, r in cells:  # warm-up: textures uploaded, maps cached
            r.render_stereo(ph.data, (1.4, 1.4), 0.5, rng)
        for _ in range(n):
            for name, ph, r in cells:
                t0 = time.perf_counter()
                r.render_stereo(ph.data, (1.4, 1.4), 0.5, rng)
                times[name].append(time.perf_counter() - t0)
    finally:
        for _, _, r in cells:
            r.close()
    base = float(np.median(times["idealised"])) * 1e3
    rows = []
    for name, ts in times.items():
        med = float(np.median(ts)) * 1e3
        rows.append({"variant": name, "median_ms": round(med, 2),
                     "p90_ms": round(float(np.percentile(ts, 90)) * 1e3, 2),
                     "vs_idealised_ms": round(med - base, 2)})
    return rows


def bench_table(rows: Sequence[dict[str, Any]], n: int) -> str:
    """Markdown table of :func:`bench_render`'s rows."""
    lines = [f"Stereo render (2 x 640 x 480, defocus, noise), median of {n} per variant:", "",
             "| variant | median ms | p90 ms | vs idealised ms |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {r['median_ms']} | {r['p90_ms']} "
                     f"| {r['vs_idealised_ms']:+} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 50
    print(bench_table(bench_render(count), count))
