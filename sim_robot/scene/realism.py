"""The realism elements of the simulated cell: what each one is, its realistic setting.

Every element is switchable on its own (a :class:`~sim_robot.scene.SceneConfig` field);
by default all are on (:data:`DEFAULT_REALISM`); :meth:`SceneConfig.ideal` (or
``VSERVO_REALISM=off`` for every simulated process) turns all of them off,
``VSERVO_REALISM=antialias,shadows`` a few (and the others off). The settings below are
chosen and stated here.

What each costs (``python -m vservo.lab.render_bench 50``: a stereo pair as the camera
driver renders it, defocus and noise included, median of 50 per variant in one run on the
2-core development machine, llvmpipe; absolute times there are ~10x the field notes'):
idealised 77 ms; antialias +64 ms, shadows +49 ms, texture +23 ms, distortion +7 ms,
sensor, specular and fingers ~0; every element on 308 ms (the costs compound: MSAA
multiplies the shadow and texture fragment work).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from vservo.errors import ConfigError
from vservo.runtime.env import read_env

REALISTIC_RENDER_SAMPLES = 4
"""MSAA samples per pixel: the sensor integrates over each pixel (4 samples bring the
hand-tip error of an edge nearly parallel to the pixel rows down about threefold)."""
SHADOW_MAP_PX = 1024
"""Shadow map of the one lamp that casts shadows (the top lamp: the arm's shadow on the
board and the table, the objects' in the overhead view) ..."""
SHADOW_CLIP = 0.5
"""... over +-1 m around the lamp (``shadowclip`` x the model extent of 2 m: the arm, the
working space, the board and the objects area), so ~2 mm per shadow texel. Measured (one
run, ``vservo.lab.render_bench``): a 2048 map over MuJoCo's default +-2 m gives the same
texel and costs ~1.7x as much; 4096 ~4x; the front lamp casting too ~2x."""
LAMP_SPECULAR = 0.6
"""Specular part of the lamps: shiny surfaces show highlights. The chrome probe peaks at
254 grey levels (a few pixels >= 250); the light grey arm links reach 235-250 along their
edges lit by the lamps."""
FINGER_END_FACE_M = 0.003
"""A real finger's flat end face, 3 mm thick along tool x (towards the cameras), instead of
a knife edge."""
LENS_K1_17MM = -0.07
"""Radial distortion of a typical 17 mm C-mount lens on the 2/3" sensor: barrel,
k1 = -0.07 in normalised image coordinates (OpenCV's model, k2 = p1 = p2 = k3 = 0): at the
corner of the 640 x 480 image (r = 400 px, 0.324 normalised) points move 2.9 px inwards
(-0.73 %); at the edge midpoints 1.5 px (x) and 0.6 px (y); over the working space, near
the image centre, at most 0.4 px."""
LIGHT_DRIFT = 0.05
"""Slow drift of the light level: +-5 % ..."""
LIGHT_DRIFT_PERIOD_S = 120.0
"""... over a sinusoid of 2 minutes of simulated time (at most 0.26 % per second)."""
KINEMATIC_ERROR_SCALE = 1.0
"""A typical uncalibrated arm (:mod:`sim_robot.kinematic_error`)."""
IN_POSITION_RAD = 3e-5
"""The arm controller's in-position window per joint (0.03 mm at a 1 m lever): a motion is
done when every joint is this close to its goal. Speed alone (< 2e-3 rad/s) lets a motion
end with up to 0.06 mm still to go (repeatability 0.058 mm over the working space's corners
from 8 starts each); the window brings it to 0.023 mm at ~45 ms more per motion (median)."""


@dataclass(frozen=True)
class SensorModel:
    """A CCD/CMOS pixel: shot noise in electrons, read noise, 8-bit quantisation.

    The rendered grey value (0..255 at full exposure) is the expected signal; a pixel
    collects ``grey * full_well_e / 255`` electrons (saturating at the full well), shot noise
    is Poisson in electrons (drawn as a Gaussian of the same variance: every pixel of the
    scene, the black fingers included, collects several hundred electrons, where the two are
    indistinguishable), read noise is Gaussian in electrons, and the sum is converted back at
    ``full_well_e / 255`` electrons per grey level and rounded to 8 bits.

    Defaults: full well 15000 e-, 58.8 e- per grey level, read noise 15 e- (0.26 grey
    levels): at mid-grey (128) sigma = sqrt(7529 + 225) e- = 88 e- = 1.50 grey levels; at
    the table (~185) 1.79, at the black fingers (~7) 0.43.
    """

    full_well_e: float = 15000.0
    read_noise_e: float = 15.0

    def __post_init__(self) -> None:
        if not self.full_well_e > 0 or not self.read_noise_e >= 0:
            raise RealismError("sensor model: full_well_e must be > 0 and read_noise_e >= 0")

    @property
    def gain_e_per_grey(self) -> float:
        return self.full_well_e / 255.0

    def sigma_grey(self, grey: float) -> float:
        """Noise standard deviation (grey levels) at a mean grey level."""
        g = self.gain_e_per_grey
        e = min(max(grey, 0.0), 255.0) * g
        return float((e + self.read_noise_e**2) ** 0.5 / g)


def lens_margin_px(k1: float, focal_px: float, width_px: int, height_px: int) -> int:
    """Pixels beyond the pinhole image that a radially distorted image shows, plus 2 for
    interpolation and blur (0 without distortion).

    Barrel distortion (k1 < 0) shows more than the pinhole's field: the image corner
    (normalised radius r) comes from ``|k1| r^3 f`` pixels further out, to first order
    (5 % added for the higher orders)."""
    if k1 == 0.0:
        return 0
    if k1 > 0.0:
        return 2  # pincushion: every source point lies inside the pinhole image
    r = math.hypot(width_px, height_px) / 2 / focal_px
    return math.ceil(-k1 * r**3 * focal_px * 1.05) + 2


DEFAULT_REALISM = "on"
"""The realism of every ``SceneConfig()``: of the running cell (world and simulated cameras
build their config with the defaults) and of the experiments. ``"on"``: every element, the
cell as a real one would be; ``VSERVO_REALISM=off`` (or :meth:`SceneConfig.ideal`) is the
idealised cell, a list of element names (e.g. ``"kinematic,sensor"``) some of them. The
arm driver's kinematics stay nominal whatever it says
(:func:`~sim_robot.scene.nominal_arm_model`)."""

REALISM_ELEMENTS: dict[str, dict[str, Any]] = {
    "antialias": {"render_samples": REALISTIC_RENDER_SAMPLES},
    "shadows": {"shadows": True},
    "texture": {"textures": True},
    "specular": {"lamp_specular": LAMP_SPECULAR},
    "fingers": {"finger_end_face_m": FINGER_END_FACE_M},
    "sensor": {"sensor": SensorModel()},
    "distortion": {"distortion_k1": LENS_K1_17MM},
    "drift": {"light_drift": LIGHT_DRIFT},
    "kinematic": {"kinematic_error_scale": KINEMATIC_ERROR_SCALE,
                  "in_position_rad": IN_POSITION_RAD},
}
"""Each element's name and the :class:`SceneConfig` fields it sets when on."""

IDEAL_FIELDS: dict[str, Any] = {
    "shadows": False,
    "textures": False,
    "lamp_specular": 0.0,
    "finger_end_face_m": 0.0,
    "sensor": None,
    "distortion_k1": 0.0,
    "light_drift": 0.0,
    "kinematic_error_scale": 0.0,
    "in_position_rad": 0.0,
}
"""The same fields when off (the idealised cell); ``render_samples`` off is
``$VSERVO_RENDER_SAMPLES`` (0 unless set)."""


class RealismError(ConfigError, ValueError):
    """A realism spec names an unknown element; the message lists the valid ones."""


def realism_elements(spec: str | Iterable[str]) -> tuple[str, ...]:
    """``"on"`` (every element), ``"off"`` (none) or element names (comma separated)."""
    if isinstance(spec, str):
        key = spec.strip().lower()
        if key in ("on", "all"):
            return tuple(REALISM_ELEMENTS)
        if key in ("off", "none", ""):
            return ()
        names = [s.strip() for s in key.split(",") if s.strip()]
    else:
        names = list(spec)
    bad = [n for n in names if n not in REALISM_ELEMENTS]
    if bad:
        raise RealismError(
            f"unknown realism element(s) {', '.join(bad)}; valid: on, off or any of "
            f"{', '.join(REALISM_ELEMENTS)} (comma separated)"
        )
    return tuple(dict.fromkeys(names))


def realism_fields(spec: str | Iterable[str], render_samples_off: int = 0) -> dict[str, Any]:
    """Every realism field of :class:`SceneConfig`: the realistic value for the elements of
    ``spec``, the idealised one for all others (``render_samples_off`` for antialias)."""
    on = realism_elements(spec)
    out: dict[str, Any] = {**IDEAL_FIELDS, "render_samples": render_samples_off}
    for name in on:
        out.update(REALISM_ELEMENTS[name])
    if "antialias" in on:
        out["render_samples"] = max(render_samples_off, REALISTIC_RENDER_SAMPLES)
    return out


def default_realism() -> str:
    """``$VSERVO_REALISM`` where set (the launcher passes it to every simulated process, so
    the world and the cameras agree), else :data:`DEFAULT_REALISM`."""
    return read_env().realism or DEFAULT_REALISM


def default_field(name: str, render_samples_off: int = 0) -> Any:
    """The default of realism field ``name`` under :func:`default_realism`."""
    return realism_fields(default_realism(), render_samples_off)[name]
