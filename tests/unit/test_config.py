"""Each service's config dataclass is the one place its defaults are written: the flags
are derived from it (vservo/runtime/config.py) with the names and defaults they had."""

from __future__ import annotations

import argparse
import importlib
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from protocol.keys import SERVICES
from vservo import calib
from vservo.cell import ARM_BOX, ASSEMBLY_BOX, HANDLING_BOX, WORKING_SPACE
from vservo.errors import ConfigError
from vservo.runtime.config import add_flags, config_from_args, flag

COMMON = ["--connect", "--cell", "--zenoh-config", "--log-level"]
# The flags of each service, in --help order (the names users and scripts type).
FLAGS = {
    "arm_driver": ["--driver", "--driver-opt", "--max-speed-m-s", "--max-accel-m-s2",
                   "--max-command-age-s", "--box-margin-m", "--no-handling"],
    "head_driver": ["--driver", "--driver-opt"],
    "image_server": ["--driver", "--driver-opt", "--fps", "--noise-sigma"],
    "features": ["--no-stream", "--inject-delay-ms", "--finger-end-face-mm",
                 "--view-elevation-deg", "--tip-templates"],
    "controller": ["--runs-dir", "--min-confidence", "--calibration"],
}
# The defaults the flags had before they were derived from the dataclasses.
DEFAULTS: dict[str, dict[str, Any]] = {
    "arm_driver": {"driver": "sim", "driver_opt": [], "max_speed_m_s": 0.25,
                   "max_accel_m_s2": 1.5, "max_command_age_s": 0.5, "box_margin_m": 0.06},
    "head_driver": {"driver": "sim", "driver_opt": []},
    "image_server": {"driver": "sim", "driver_opt": [], "fps": 10.0, "noise_sigma": 0.5},
    "features": {"stream": True, "inject_delay_ms": 0.0},
    "controller": {"runs_dir": "runs", "min_confidence": 0.5,
                   "calibration": calib.DEFAULT_PATH},
}
CONFIG_CLASSES = {
    "arm_driver": "ArmConfig",
    "head_driver": "HeadConfig",
    "image_server": "ImageConfig",
    "features": "FeaturesConfig",
    "controller": "ControllerConfig",
}


def module(svc: str) -> Any:
    return importlib.import_module(f"services.{svc}.config")


def options(parser: argparse.ArgumentParser) -> list[str]:
    return [a.option_strings[0] for a in parser._actions if a.option_strings][1:]  # no -h


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("VSERVO_CELL", "VSERVO_LOG_LEVEL", "VSERVO_CALIBRATION"):
        monkeypatch.delenv(name, raising=False)


def test_every_service_has_a_config() -> None:
    assert set(CONFIG_CLASSES) == set(SERVICES)


@pytest.mark.parametrize("svc", SERVICES)
def test_flags_keep_their_names(svc: str) -> None:
    assert options(module(svc).build_parser()) == COMMON + FLAGS[svc]


@pytest.mark.parametrize("svc", SERVICES)
def test_defaults_are_the_dataclass_defaults(svc: str) -> None:
    mod = module(svc)
    cls = getattr(mod, CONFIG_CLASSES[svc])
    cfg = cls.from_args(mod.build_parser().parse_args([]))
    assert cfg == cls()
    for field_name, value in DEFAULTS[svc].items():
        assert getattr(cfg, field_name) == value, (svc, field_name)


@pytest.mark.parametrize("svc", ["arm_driver", "head_driver", "image_server"])
def test_driver_options_repeat(svc: str) -> None:
    mod = module(svc)
    cls = getattr(mod, CONFIG_CLASSES[svc])
    p = mod.build_parser()
    cfg = cls.from_args(p.parse_args(["--driver-opt", "a=1", "--driver-opt", "b=x y"]))
    assert cfg.driver_opt == ["a=1", "b=x y"]
    # argparse appends to a default list in place: two parses must not share one
    assert cls.from_args(p.parse_args([])).driver_opt == []
    assert cls().driver_opt == [] and cls().driver_opt is not cls().driver_opt


def test_features_no_stream_switch() -> None:
    from services.features.config import FeaturesConfig, build_parser

    assert FeaturesConfig.from_args(build_parser().parse_args(["--no-stream"])).stream is False


def test_arm_box_follows_the_margin() -> None:
    from services.arm_driver.config import ArmConfig, build_parser

    assert ArmConfig().box == ARM_BOX
    cfg = ArmConfig.from_args(build_parser().parse_args(["--box-margin-m", "0.1"]))
    assert cfg.box == WORKING_SPACE.grown(0.1)
    # Over the objects area too (grasping), unless told not to.
    assert [b for _, b in cfg.handling_boxes] == [HANDLING_BOX, ASSEMBLY_BOX]
    assert HANDLING_BOX.contains(np.array([0.5, 0.45, 0.12]))
    assert not cfg.box.contains(np.array([0.5, 0.45, 0.12]))
    # ... and over the board (assembly: a peg 15 mm over a hole, the hand tip 45 mm above)
    assert ASSEMBLY_BOX.contains(np.array([0.51, -0.10, 0.28]))
    assert not ArmConfig().box.contains(np.array([0.51, -0.10, 0.28]))
    off = ArmConfig.from_args(build_parser().parse_args(["--no-handling"]))
    assert off.handling_boxes == ()
    with pytest.raises(ConfigError, match="--max-speed-m-s must be in"):
        ArmConfig.from_args(build_parser().parse_args(["--max-speed-m-s", "3"]))
    with pytest.raises(ConfigError, match="--box-margin-m must be in"):
        ArmConfig.from_args(build_parser().parse_args(["--box-margin-m", "0.6"]))


def test_image_server_refuses_bad_rates() -> None:
    from services.image_server.config import ImageConfig, build_parser

    with pytest.raises(SystemExit, match="--fps must be within"):
        ImageConfig.from_args(build_parser().parse_args(["--fps", "500"]))


@pytest.mark.parametrize(("flag", "value", "match"), [
    ("--finger-end-face-mm", "-1", "--finger-end-face-mm must be within"),
    ("--finger-end-face-mm", "nan", "--finger-end-face-mm must be within"),
    ("--view-elevation-deg", "90", "--view-elevation-deg must be within"),
])
def test_features_refuses_bad_geometry(flag: str, value: str, match: str) -> None:
    from services.features.config import FeaturesConfig, build_parser

    with pytest.raises(SystemExit, match=match):
        FeaturesConfig.from_args(build_parser().parse_args([flag, value]))
    assert FeaturesConfig.from_args(build_parser().parse_args([])).finger_end_face_mm == 3.0


def test_world_refuses_a_zero_publish_rate() -> None:
    from sim_robot.world import main

    assert main(["--rest-publish-hz", "0"]) == 2
    assert main(["--publish-hz", "nan"]) == 2


def test_controller_calibration_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.controller.config import ControllerConfig, build_parser

    assert build_parser().parse_args([]).calibration == calib.DEFAULT_PATH
    monkeypatch.setenv("VSERVO_CALIBRATION", "/data/cal.json")
    assert build_parser().parse_args([]).calibration == "/data/cal.json"
    assert ControllerConfig().calibration == "/data/cal.json"
    assert build_parser().parse_args(["--calibration", "x.json"]).calibration == "x.json"


def test_common_flags_default_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.features.config import build_parser

    ns = build_parser().parse_args([])
    assert (ns.cell, ns.log_level, ns.connect, ns.zenoh_config) == ("sim", "INFO", None, None)
    monkeypatch.setenv("VSERVO_CELL", "lab2")
    monkeypatch.setenv("VSERVO_LOG_LEVEL", "debug")
    ns = build_parser().parse_args([])
    assert (ns.cell, ns.log_level) == ("lab2", "DEBUG")
    assert build_parser().parse_args(["--cell", "x"]).cell == "x"


def test_a_bad_variable_ends_the_process_naming_it(monkeypatch: pytest.MonkeyPatch) -> None:
    from services.features.config import build_parser

    monkeypatch.setenv("VSERVO_LOG_LEVEL", "LOUD")
    with pytest.raises(SystemExit, match=r"\$VSERVO_LOG_LEVEL must be one of DEBUG, INFO"):
        build_parser()


@dataclass(frozen=True)
class _Demo:
    name: str = flag("a", help="a name")
    level: int = flag(3)
    ratio: float = flag(0.5, name="--the-ratio")
    path: str | None = flag(None)
    verbose: bool = flag(False, help="say more")
    colour: bool = flag(True, help="no colours")
    tags: list[str] = flag(default_factory=list)  # noqa: RUF009 - flag() is a field
    internal: float = 9.0


def test_flag_helper_derives_types_defaults_and_help() -> None:
    p = add_flags(argparse.ArgumentParser(), _Demo)
    assert options(p) == ["--name", "--level", "--the-ratio", "--path", "--verbose",
                          "--no-colour", "--tags"]
    assert config_from_args(_Demo, p.parse_args([])) == _Demo()
    cfg = config_from_args(_Demo, p.parse_args(
        ["--level", "4", "--the-ratio", "2", "--path", "p", "--verbose", "--no-colour",
         "--tags", "t1", "--tags", "t2"]))
    assert cfg == _Demo(level=4, ratio=2.0, path="p", verbose=True, colour=False,
                        tags=["t1", "t2"])
    assert "a name" in p.format_help() and "say more" in p.format_help()
    with pytest.raises(SystemExit):
        p.parse_args(["--level", "x"])  # typed from the annotation
    assert config_from_args(_Demo, p.parse_args([]), internal=1.0).internal == 1.0


def test_flag_helper_refuses_what_it_cannot_type() -> None:
    @dataclass(frozen=True)
    class Bad:
        pair: tuple[int, int] = flag((1, 2))

    with pytest.raises(TypeError, match="Bad.pair: no flag for type"):
        add_flags(argparse.ArgumentParser(), Bad)
    with pytest.raises(TypeError, match="needs a default"):
        flag(help="x")


@pytest.mark.parametrize("svc", SERVICES)
def test_docs_list_every_flag(svc: str) -> None:
    import os

    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    with open(os.path.join(root, "docs", "configuration.md")) as fh:
        text = fh.read()
    section = text.split(f"### {svc} (")[1].split("###")[0]
    for opt in FLAGS[svc]:
        assert f"| `{opt}" in section, f"docs/configuration.md: {svc} lacks {opt}"
