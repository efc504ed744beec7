"""The one place that reads vservo's environment variables.

Every ``VSERVO_*`` variable is read by :func:`read_env` into a frozen, typed :class:`Env`;
nothing reads the environment at import time, so a test or a launcher can set a variable
and start a process (or call ``read_env(environ)``) without reloading modules. An empty
value counts as unset. :data:`VARIABLES` documents each one (docs/configuration.md carries
the same table; a test keeps the two in step).

The variables reach a service as its flags' defaults (``--cell``, ``--log-level``,
``--calibration``) or as fallbacks where no flag was given (``--connect``,
``--zenoh-config``); the simulated processes (sim_robot) read the camera profile, render
samples and sensor noise from here too. A flag given on the command line always wins.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, fields

from protocol.bus import BusConfig, parse_endpoints
from vservo.errors import ConfigError

__all__ = [
    "ENV_CALIBRATION",
    "ENV_CAMERA",
    "ENV_CELL",
    "ENV_CONNECT",
    "ENV_LOG_LEVEL",
    "ENV_NOISE_SIGMA",
    "ENV_REALISM",
    "ENV_RENDER_SAMPLES",
    "ENV_ZENOH_CONFIG",
    "LOG_LEVELS",
    "VARIABLES",
    "Env",
    "EnvError",
    "Variable",
    "as_environ",
    "child_environ",
    "read_env",
]

ENV_CONNECT = "VSERVO_CONNECT"
ENV_CELL = "VSERVO_CELL"
ENV_ZENOH_CONFIG = "VSERVO_ZENOH_CONFIG"
ENV_LOG_LEVEL = "VSERVO_LOG_LEVEL"
ENV_CALIBRATION = "VSERVO_CALIBRATION"
ENV_CAMERA = "VSERVO_CAMERA"
ENV_RENDER_SAMPLES = "VSERVO_RENDER_SAMPLES"
ENV_NOISE_SIGMA = "VSERVO_NOISE_SIGMA"
ENV_REALISM = "VSERVO_REALISM"

LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR")
MAX_RENDER_SAMPLES = 16


class EnvError(ConfigError, ValueError):
    """An environment variable holds a value that cannot be used; the message names it."""


@dataclass(frozen=True)
class Env:
    """vservo's environment, typed; the defaults are what an empty environment gives."""

    connect: tuple[str, ...] | None = None
    """Router endpoints when ``--connect`` is not given; None: ``tcp/127.0.0.1:7447``."""
    cell: str = "sim"
    """Default of ``--cell``: the key space ``vservo/<cell>/...``."""
    zenoh_config: str | None = None
    """A Zenoh JSON5 config file applied first, when ``--zenoh-config`` is not given."""
    log_level: str = "INFO"
    """Default of ``--log-level`` (one of :data:`LOG_LEVELS`)."""
    calibration: str | None = None
    """Default of the controller's ``--calibration``; None: ``vservo.calib.DEFAULT_PATH``."""
    camera: str | None = None
    """Stereo camera profile of every simulated process; None: ``standard``."""
    render_samples: int = 0
    """Multisamples per pixel of the simulated renders, 0..16 (0 = none)."""
    noise_sigma: float = 0.5
    """Sensor noise (grey levels) of the simulated camera driver when its options give none."""
    realism: str | None = None
    """The simulated cell's realism elements (``on``, ``off`` or a comma list of element
    names, checked by ``sim_robot.scene.realism``); None: that module's default."""

    def bus_config(self, connect: str | None = None, zenoh_config: str | None = None) -> BusConfig:
        """The bus of a client: the flags' values where given, else this environment's."""
        return BusConfig.client(
            connect if connect is not None else self.connect,
            zenoh_config or self.zenoh_config,
        )


@dataclass(frozen=True)
class Variable:
    """One environment variable: its name, the :class:`Env` field it fills, what reads it."""

    name: str
    field: str
    default: str
    read_by: str
    meaning: str


VARIABLES: tuple[Variable, ...] = (
    Variable(ENV_CONNECT, "connect", "tcp/127.0.0.1:7447", "every process on the bus, the CLI",
             "router endpoint(s), comma separated, when `--connect` is not given"),
    Variable(ENV_CELL, "cell", "sim", "every process on the bus, the CLI",
             "default of `--cell`: the key space `vservo/<cell>/...`"),
    Variable(ENV_ZENOH_CONFIG, "zenoh_config", "(none)", "every process on the bus",
             "a Zenoh JSON5 config file applied first, when `--zenoh-config` is not given"),
    Variable(ENV_LOG_LEVEL, "log_level", "INFO", "services, world, recorder",
             "default of `--log-level`: DEBUG, INFO, WARNING or ERROR"),
    Variable(ENV_CALIBRATION, "calibration", "runs/calibration.json", "controller",
             "default of `--calibration`: the file loaded at start and written by `calibrate`"),
    Variable(ENV_CAMERA, "camera", "standard", "world, simulated camera and arm drivers",
             "stereo camera profile of the simulation: `standard` (640x480) or `wide` (1280x960)"),
    Variable(ENV_RENDER_SAMPLES, "render_samples", "0", "world, simulated camera driver",
             "multisample anti-aliasing of the renders, 0..16 samples per pixel"),
    Variable(ENV_NOISE_SIGMA, "noise_sigma", "0.5", "simulated camera driver",
             "sensor noise in grey levels when the driver's options give none (the image"
             " server always gives its `--noise-sigma`)"),
    Variable(ENV_REALISM, "realism", "on", "world, simulated camera and arm drivers",
             "realism of the simulated cell: `on`, `off` or element names, e.g."
             " `antialias,sensor,kinematic` (sim_robot/scene/realism.py lists them)"),
)


def _log_level(raw: str) -> str:
    level = raw.upper()
    if level not in LOG_LEVELS:
        raise EnvError(f"${ENV_LOG_LEVEL} must be one of {', '.join(LOG_LEVELS)}, got {raw!r}")
    return level


def _render_samples(raw: str) -> int:
    try:
        n = int(raw)
    except ValueError:
        raise EnvError(f"${ENV_RENDER_SAMPLES} must be an integer, got {raw!r}") from None
    if not 0 <= n <= MAX_RENDER_SAMPLES:
        raise EnvError(f"${ENV_RENDER_SAMPLES} must be in [0, {MAX_RENDER_SAMPLES}], got {n}")
    return n


def _noise_sigma(raw: str) -> float:
    try:
        sigma = float(raw)
    except ValueError:
        raise EnvError(f"${ENV_NOISE_SIGMA} must be a number (grey levels), got {raw!r}") from None
    if not sigma >= 0:  # also refuses nan
        raise EnvError(f"${ENV_NOISE_SIGMA} must be >= 0, got {raw!r}")
    return sigma


def read_env(environ: Mapping[str, str] | None = None) -> Env:
    """The environment as an :class:`Env` (``os.environ`` unless ``environ`` is given).

    Raises :class:`EnvError` naming the variable when a value cannot be used.
    """
    src = os.environ if environ is None else environ

    def get(name: str) -> str:
        return src.get(name, "").strip()

    unset = Env()
    return Env(
        connect=parse_endpoints(get(ENV_CONNECT)) or None,
        cell=get(ENV_CELL) or unset.cell,
        zenoh_config=get(ENV_ZENOH_CONFIG) or None,
        log_level=_log_level(get(ENV_LOG_LEVEL) or unset.log_level),
        calibration=get(ENV_CALIBRATION) or None,
        camera=get(ENV_CAMERA) or None,
        render_samples=_render_samples(get(ENV_RENDER_SAMPLES) or str(unset.render_samples)),
        noise_sigma=_noise_sigma(get(ENV_NOISE_SIGMA) or str(unset.noise_sigma)),
        realism=get(ENV_REALISM) or None,
    )


def as_environ(**values: object) -> dict[str, str]:
    """Variables that give a child process these :class:`Env` values, e.g.
    ``as_environ(camera="wide", render_samples=4)`` for a launcher's ``extra_env``."""
    by_field = {v.field: v.name for v in VARIABLES}
    unknown = sorted(set(values) - set(by_field))
    if unknown:
        valid = ", ".join(f.name for f in fields(Env))
        raise EnvError(f"no environment variable for {', '.join(unknown)}; valid: {valid}")
    out = {}
    for key, value in values.items():
        out[by_field[key]] = ",".join(value) if isinstance(value, tuple) else str(value)
    _ = read_env(out)  # refuse values the child would refuse
    return out


def child_environ(
    defaults: Mapping[str, str],
    overrides: Mapping[str, str],
    environ: Mapping[str, str] | None = None,
) -> dict[str, str]:
    """The environment of a child process: this process's (``os.environ`` unless
    ``environ`` is given) over ``defaults``, with ``overrides`` on top."""
    src = os.environ if environ is None else environ
    return {**defaults, **src, **overrides}
