"""What defines the cell: :class:`SceneConfig`, the stereo camera profiles, render samples.

The defaults reproduce the paper's set-up in an idealised cell; every realism element
(:mod:`sim_robot.scene.realism`) is a field here, off by default, and
:meth:`SceneConfig.realistic` turns them all on.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from sim_robot.scene.realism import (
    LIGHT_DRIFT_PERIOD_S,
    RealismError,
    SensorModel,
    default_field,
    realism_fields,
)
from vservo.runtime.env import read_env


@dataclass(frozen=True)
class CameraSpec:
    """Pinhole camera with a centred sensor (MJCF ``focal``/``sensorsize``/``resolution``)."""

    focal_length_m: float = 0.017
    sensor_w_m: float = 0.0088
    sensor_h_m: float = 0.0066
    width_px: int = 640
    height_px: int = 480

    @property
    def pixel_pitch_m(self) -> float:
        """Horizontal pixel pitch (square pixels for the defaults: 13.75 um)."""
        return self.sensor_w_m / self.width_px


CAMERA_PROFILE_ENV = "VSERVO_CAMERA"
"""Environment variable naming the stereo cameras' profile (see :data:`CAMERA_PROFILES`)."""

CAMERA_PROFILES: dict[str, CameraSpec] = {
    # The paper's set-up: a 2/3"-class 8.8 x 6.6 mm sensor at 640 x 480 (13.75 um pixels);
    # with the 17 mm lens 1236 px focal length, 1.13 mm per pixel at the working-space
    # centre, half field of view 14.5 x 11.0 deg.
    "standard": CameraSpec(),
    # Section 10's Table 3 zooms out to 11.25 mm and pans by up to 25 deg: the goal is then
    # 25 deg off axis and the hand's start places up to ~8 deg beyond, more than the
    # standard sensor's 21.4 deg half field of view at 11.25 mm. A 4/3"-class
    # 17.6 x 13.2 mm sensor at 1280 x 960 keeps the 13.75 um pitch (same pixels per mm at
    # every focal length) and doubles the field: 38.0 x 30.4 deg half angles at 11.25 mm.
    "wide": CameraSpec(sensor_w_m=0.0176, sensor_h_m=0.0132, width_px=1280, height_px=960),
}


def camera_profile(name: str | None = None) -> CameraSpec:
    """The stereo cameras of profile ``name`` (default: ``$VSERVO_CAMERA`` or standard).

    Every simulated process (world, camera and arm drivers) builds ``SceneConfig()``, so
    the variable, inherited from the launcher, gives the whole cell the same cameras.
    """
    key = (name if name is not None else read_env().camera) or "standard"
    if key not in CAMERA_PROFILES:
        raise ValueError(
            f"unknown camera profile {key!r} (${CAMERA_PROFILE_ENV}); "
            f"valid: {', '.join(CAMERA_PROFILES)}"
        )
    return CAMERA_PROFILES[key]


RENDER_SAMPLES_ENV = "VSERVO_RENDER_SAMPLES"
"""Environment variable: multisamples per pixel of the offscreen renders (0 = none)."""


def render_samples(value: str | None = None) -> int:
    """Multisample anti-aliasing of the renders: ``$VSERVO_RENDER_SAMPLES`` or 0.

    A sensor integrates light over each pixel; a point-sampled render does not, so an edge
    nearly parallel to the pixel rows (the fingers' end) jumps from pixel to pixel and its
    sub-pixel position is lost (errors up to +-0.5 px). 4 samples bring the hand-tip
    error down about threefold at about twice the render time (measured in the README's
    Section 10 part). Off by default for speed; the Section 10 benchmark turns it on.
    """
    if value is None:
        return read_env().render_samples  # validated there, with the same messages
    try:
        n = int(value or 0)
    except ValueError:
        raise ValueError(f"${RENDER_SAMPLES_ENV} must be an integer, got {value!r}") from None
    if not 0 <= n <= 16:
        raise ValueError(f"${RENDER_SAMPLES_ENV} must be in [0, 16], got {n}")
    return n


def _overhead_default() -> CameraSpec:
    # 12 mm lens on a 1/2" colour sensor: from 1.0 m above the table it covers
    # 0.53 m (image x = world -Y) x 0.40 m (image y = world -X) of the table.
    return CameraSpec(focal_length_m=0.012, sensor_w_m=0.0064, sensor_h_m=0.0048)


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines the cell geometry; defaults reproduce the paper's set-up."""

    stereo: CameraSpec = field(default_factory=camera_profile)
    overhead: CameraSpec = field(default_factory=_overhead_default)
    baseline_m: float = 0.30
    ws_centre_base_m: tuple[float, float, float] = (0.55, 0.0, 0.45)
    ws_size_m: tuple[float, float, float] = (0.20, 0.40, 0.20)
    head_distance_m: float = 1.40
    head_elevation_deg: float = 15.0
    timestep_s: float = 0.002
    f_number: float = 1.4
    """A bright lens: its depth of field (blur circle <= 1 px) spans about -130..+125 mm
    around the working-space centre, so the field of sharp view is measurable in reach."""
    # Objects area on the table (z = 0) watched by the overhead camera (not in the ws).
    objects_area_centre_m: tuple[float, float] = (0.50, 0.45)
    objects_area_size_m: tuple[float, float] = (0.30, 0.40)
    overhead_height_m: float = 1.0
    render_samples: int = field(default_factory=lambda: default_field("render_samples",
                                                                      render_samples()))
    """Multisamples per pixel (MSAA) of the offscreen renders; see :func:`render_samples`."""

    # --- realism (sim_robot.scene.realism): each element alone; the defaults follow
    # DEFAULT_REALISM ("off": the idealised values given here) ---------------------------
    shadows: bool = field(default_factory=lambda: default_field("shadows"))
    """The top lamp casts shadows (map of ``SHADOW_MAP_PX``); off: no shadows at all."""
    textures: bool = field(default_factory=lambda: default_field("textures"))
    """Procedural textures on the table and a back wall; off: uniform light grey table."""
    texture_contrast: float = 1.0
    """Contrast of the table texture relative to the realistic one (grey-level deviations
    from its mean scaled by this); experiments raise it to stress the detectors."""
    lamp_specular: float = field(default_factory=lambda: default_field("lamp_specular"))
    """Specular part of the lamps (0: no highlights anywhere)."""
    finger_end_face_m: float = field(default_factory=lambda: default_field("finger_end_face_m"))
    """Thickness of the fingers' flat end face along tool x; 0: knife edges."""
    sensor: SensorModel | None = field(default_factory=lambda: default_field("sensor"))
    """Shot + read noise in electrons (the image server's ``noise_sigma`` is then unused);
    None: additive Gaussian noise of ``noise_sigma`` grey levels (the idealised cell)."""
    distortion_k1: float = field(default_factory=lambda: default_field("distortion_k1"))
    """Radial lens distortion of the stereo cameras (normalised coordinates); 0: pinhole."""
    light_drift: float = field(default_factory=lambda: default_field("light_drift"))
    """Amplitude (fraction) of the light level's slow sinusoidal drift; 0: steady."""
    light_drift_period_s: float = LIGHT_DRIFT_PERIOD_S
    kinematic_error_scale: float = field(
        default_factory=lambda: default_field("kinematic_error_scale"))
    """Size of the world arm's kinematic error (:mod:`sim_robot.kinematic_error`); 0: exact.
    Only the world's physics applies it; :func:`~sim_robot.scene.nominal_arm_model` (the arm
    driver's kinematics) never does."""
    kinematic_error_seed: int = 0
    in_position_rad: float = field(default_factory=lambda: default_field("in_position_rad"))
    """The world's in-position window: an arm motion is done only when every joint is this
    close to its goal (and slower than 2e-3 rad/s); 0: the speed alone decides."""

    def __post_init__(self) -> None:
        if not self.lamp_specular >= 0 or not 0 <= self.finger_end_face_m <= 0.010:
            raise RealismError(
                "lamp_specular must be >= 0 and finger_end_face_m within 0..0.010 m "
                f"(the finger thickness), got {self.lamp_specular}, {self.finger_end_face_m}"
            )
        if not self.texture_contrast >= 0:
            raise RealismError(f"texture_contrast must be >= 0, got {self.texture_contrast}")
        if not 0 <= self.light_drift < 1 or not self.light_drift_period_s > 0:
            raise RealismError("light_drift must be in [0, 1) and its period > 0 s")
        if not self.kinematic_error_scale >= 0 or not self.in_position_rad >= 0:
            raise RealismError("kinematic_error_scale and in_position_rad must be >= 0, got "
                               f"{self.kinematic_error_scale}, {self.in_position_rad}")

    @classmethod
    def realistic(cls, **overrides: Any) -> SceneConfig:
        """Every realism element on (their settings: :mod:`sim_robot.scene.realism`)."""
        return cls(**{**realism_fields("on", render_samples()), **overrides})

    @classmethod
    def ideal(cls, **overrides: Any) -> SceneConfig:
        """Every realism element off: the idealised cell (exact arm, point-sampled, no
        noise, knife-edge fingers), for checks of the maths against exact figures."""
        return cls(**{**realism_fields("off", render_samples()), **overrides})

    def with_realism(self, spec: str | Iterable[str]) -> SceneConfig:
        """This config with exactly the elements of ``spec`` on and every other one off:
        ``"on"``, ``"off"`` (the idealised cell) or names such as ``"antialias,shadows"``;
        refuses unknown names, listing the valid ones."""
        return dataclasses.replace(self, **realism_fields(spec, render_samples()))
