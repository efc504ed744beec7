"""Driver resolution (entry points, package.module:Class), typed --driver-opt options and
the errors that say how to fix them; the example adapter's fake arm."""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pytest

from sim_robot.drivers import SimArmDriver, SimCameraDriver, SimCameraOptions, SimHeadDriver
from vservo.errors import ConfigError, UnknownNameError
from vservo.runtime.drivers import (
    ARM_KIND,
    CAMERA_KIND,
    HEAD_KIND,
    DriverContext,
    HeadDriver,
    UnknownDriverError,
    convert,
    driver_names,
    load_driver,
    parse_options,
    resolve_driver,
)

EXAMPLE = os.path.join(os.path.dirname(os.path.dirname(__file__)), "data", "example_adapter")


class NullHead(HeadDriver):
    """A head that declares no options."""

    def __init__(self, ctx: DriverContext) -> None:
        self.ctx = ctx

    def state(self):  # type: ignore[no-untyped-def]
        raise NotImplementedError

    def limits(self) -> dict[str, tuple[float, float]]:
        return {}

    def command(self, pan_rad, tilt_rad, vergence_rad, focal_length_m, focus_distance_m):  # type: ignore[no-untyped-def]
        pass

    def wait_settled(self, timeout_s: float) -> int:
        return 0


def register(root: str, dist: str, entry_points: dict[str, dict[str, str]]) -> str:
    """A ``<dist>-0.1.dist-info`` under ``root`` (put ``root`` on sys.path): importlib.metadata
    finds its entry points as if the package were installed."""
    info = os.path.join(root, f"{dist}-0.1.dist-info")
    os.makedirs(info)
    with open(os.path.join(info, "METADATA"), "w") as fh:
        fh.write(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    with open(os.path.join(info, "entry_points.txt"), "w") as fh:
        for group, eps in entry_points.items():
            fh.write(f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n")
    return root


@pytest.fixture
def fake_installed(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The example adapter on sys.path with its entry point, without installing it."""
    monkeypatch.syspath_prepend(EXAMPLE)
    monkeypatch.syspath_prepend(register(str(tmp_path), "fakerobot",
                                         {"vservo.arm_drivers": {"fake": "fakerobot.arm:FakeArm"}}))


# ---------------------------------------------------------------- resolution


def test_the_simulated_drivers_are_registered_by_entry_point() -> None:
    assert "sim" in driver_names(ARM_KIND)
    assert resolve_driver(ARM_KIND, "sim") is SimArmDriver
    assert resolve_driver(HEAD_KIND, "sim") is SimHeadDriver
    assert resolve_driver(CAMERA_KIND, "sim") is SimCameraDriver


def test_an_unknown_name_lists_the_valid_ones_and_how_to_register() -> None:
    with pytest.raises(UnknownDriverError) as err:
        resolve_driver(ARM_KIND, "fake")
    msg = str(err.value)
    assert msg.startswith("unknown arm driver 'fake'; valid names: sim")
    assert "'vservo.arm_drivers'" in msg and "package.module:Class" in msg
    assert isinstance(err.value, UnknownNameError) and err.value.valid == ["sim"]
    with pytest.raises(UnknownNameError, match="unknown camera driver 'x'.*vservo.cameras"):
        resolve_driver(CAMERA_KIND, "x")


def test_a_driver_registered_by_another_package_is_found(fake_installed: None) -> None:
    from fakerobot.arm import FakeArm

    assert driver_names(ARM_KIND) == ["fake", "sim"]
    assert resolve_driver(ARM_KIND, "fake") is FakeArm
    assert "fake" not in driver_names(HEAD_KIND)  # its group only


def test_listing_and_resolving_import_only_the_chosen_driver(
    fake_installed: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delitem(sys.modules, "fakerobot", raising=False)
    monkeypatch.delitem(sys.modules, "fakerobot.arm", raising=False)
    assert "fake" in driver_names(ARM_KIND)
    resolve_driver(ARM_KIND, "sim")
    assert "fakerobot.arm" not in sys.modules
    resolve_driver(ARM_KIND, "fake")
    assert "fakerobot.arm" in sys.modules


def test_package_module_class_is_accepted_directly(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.syspath_prepend(EXAMPLE)
    from fakerobot.arm import FakeArm

    assert resolve_driver(ARM_KIND, "fakerobot.arm:FakeArm") is FakeArm
    assert resolve_driver(HEAD_KIND, f"{__name__}:NullHead") is NullHead


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ("fakerobot.arm:", "expected a registered name \\(sim\\) or package.module:Class"),
        ("no_such_pkg.arm:Arm", "no module 'no_such_pkg'; is the adapter package installed"),
        ("fakerobot.arm:Nope", "'fakerobot.arm' has no 'Nope'"),
        ("fakerobot.arm:FakeArmOptions", "not a subclass of vservo.runtime.drivers.ArmDriver"),
        ("sim_robot.drivers:SimHeadDriver", "not a subclass of vservo.runtime.drivers.ArmDriver"),
        ("vservo.runtime.drivers:ArmDriver", "does not implement condition, joint_limits"),
    ],
)
def test_a_bad_class_is_refused_saying_why(
    spec: str, match: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(EXAMPLE)
    with pytest.raises(ConfigError, match=match):
        resolve_driver(ARM_KIND, spec)


def test_a_missing_sdk_names_the_module_and_the_extra(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "needs_sdk.py").write_text("import vendor_sdk_not_installed\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(ConfigError, match="needs 'vendor_sdk_not_installed', which is not"
                                          " installed; install the adapter's optional extra"):
        resolve_driver(ARM_KIND, "needs_sdk:Arm")


def test_a_broken_registration_spoils_only_its_own_name(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(register(str(tmp_path), "broken",
                                         {"vservo.arm_drivers": {"broken": "no_such_pkg:Arm"}}))
    assert resolve_driver(ARM_KIND, "sim") is SimArmDriver
    with pytest.raises(ConfigError, match="arm driver 'broken': no module 'no_such_pkg'"):
        resolve_driver(ARM_KIND, "broken")


def test_a_name_two_packages_register_is_refused_naming_both(
    tmp_path, monkeypatch: pytest.MonkeyPatch
) -> None:
    for dist, value in (("one", "one.arm:Arm"), ("two", "two.arm:Arm")):
        root = tmp_path / dist
        root.mkdir()
        monkeypatch.syspath_prepend(register(str(root), dist,
                                             {"vservo.arm_drivers": {"dup": value}}))
    with pytest.raises(ConfigError, match="registered by several packages .*one.arm:Arm.*"
                                          "two.arm:Arm"):
        resolve_driver(ARM_KIND, "dup")


# ---------------------------------------------------------------- options


@dataclass(frozen=True)
class Opts:
    host: str
    port: int = 502
    rate_hz: float = 100.0
    simulate: bool = False
    home_m: tuple[float, float, float] = (0.5, 0.0, 0.4)
    joints: tuple[int, ...] = ()
    mode: Literal["position", "velocity"] = "position"
    timeout_s: float | None = None


def test_options_are_converted_to_their_field_types() -> None:
    o = parse_options(Opts, ["host=10.0.0.7", "port=503", "rate_hz=250", "simulate=yes",
                             "home_m=0.6, 0.1,0.3", "joints=1,2,3", "mode=velocity",
                             "timeout_s=2.5"])
    assert o == Opts("10.0.0.7", 503, 250.0, True, (0.6, 0.1, 0.3), (1, 2, 3), "velocity", 2.5)
    assert parse_options(Opts, ["host=a=b", "timeout_s=none"]) == Opts("a=b")
    assert parse_options(Opts, ["host=a", "host=b"]).host == "b"  # the later pair wins
    assert [convert(t, bool) for t in ("1", "true", "On", "0", "False", "off")] == [
        True, True, True, False, False, False]


def test_an_unknown_option_is_refused_listing_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="arm driver 'x' has no option 'hots'; valid options:"
                                          " home_m, host, joints, mode, port, rate_hz,"
                                          " simulate, timeout_s"):
        parse_options(Opts, ["hots=1"], what="arm driver 'x'")


def test_a_missing_required_option_is_named() -> None:
    with pytest.raises(ConfigError, match="needs option host: pass --driver-opt host=VALUE"):
        parse_options(Opts, ["port=1"])


@pytest.mark.parametrize(
    ("pair", "match"),
    [
        ("port=five", "option port='five' is not a valid int"),
        ("rate_hz=nan", "option rate_hz='nan' is not a valid float: expected a finite number"),
        ("simulate=maybe", "is not a valid bool: expected one of 1, true, yes, on, 0"),
        ("home_m=1,2", "home_m='1,2' is not a valid tuple.*expected 3 comma-separated values"),
        ("mode=torque", "expected one of position, velocity"),
        ("novalue", "--driver-opt expects KEY=VALUE, got 'novalue'"),
        ("=1", "--driver-opt expects KEY=VALUE"),
    ],
)
def test_a_bad_value_is_refused_naming_the_option_and_type(pair: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_options(Opts, ["host=h", pair])


def test_a_driver_without_options_refuses_any_and_gets_none() -> None:
    assert parse_options(None, []) is None
    with pytest.raises(ConfigError, match="head driver 'n' takes no options; got seed"):
        parse_options(None, ["seed=1"], what="head driver 'n'")
    drv = load_driver(HEAD_KIND, f"{__name__}:NullHead", None)  # type: ignore[arg-type]
    assert isinstance(drv, NullHead) and drv.ctx.options is None


def test_service_defaults_reach_only_a_driver_that_declares_them() -> None:
    assert parse_options(None, [], service_defaults={"noise_sigma": 0.2}) is None
    o = parse_options(SimCameraOptions, [], service_defaults={"noise_sigma": 0.2, "other": 1})
    assert o == SimCameraOptions(noise_sigma=0.2, seed=0)
    o = parse_options(SimCameraOptions, ["noise_sigma=1.5", "seed=7"],
                      service_defaults={"noise_sigma": 0.2})
    assert o == SimCameraOptions(noise_sigma=1.5, seed=7)


def test_the_simulated_cameras_noise_falls_back_to_the_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("VSERVO_NOISE_SIGMA", raising=False)
    assert parse_options(SimCameraOptions, []).noise_sigma == 0.5
    monkeypatch.setenv("VSERVO_NOISE_SIGMA", "2.5")
    assert parse_options(SimCameraOptions, []).noise_sigma == 2.5
    with pytest.raises(ConfigError, match="noise_sigma must be >= 0 grey levels, got -1.0"):
        parse_options(SimCameraOptions, ["noise_sigma=-1"], what="camera driver 'sim'")


def test_declaring_an_unsupported_type_or_a_non_dataclass_is_refused() -> None:
    @dataclass
    class Odd:
        table: dict[str, int]

    with pytest.raises(ConfigError, match="option type dict\\[str, int\\] is not supported"):
        parse_options(Odd, ["table=1"])
    with pytest.raises(ConfigError, match="must be a dataclass"):
        parse_options(dict, [])


# ---------------------------------------------------------------- the example adapter


def test_the_example_fake_arm_gets_its_options_and_moves_in_time(fake_installed: None) -> None:
    arm = load_driver(ARM_KIND, "fake", None, ["host=10.0.0.7", "home_m=0.5,0.1,0.4"])  # type: ignore[arg-type]
    assert arm.host == "10.0.0.7"  # type: ignore[attr-defined]
    st = arm.state()
    assert st.p_tip_base_m == pytest.approx((0.5, 0.1, 0.4)) and not st.moving
    quat = np.array(st.quat_tip_base)
    q = arm.solve(np.array([0.6, 0.1, 0.4]), quat)
    lo, hi = arm.joint_limits()
    assert np.all((lo < q) & (q < hi)) and arm.condition(q) == pytest.approx(1.0)
    t0 = time.time_ns()
    arm.move_to(np.array([0.6, 0.1, 0.4]), quat, speed_m_s=0.5, accel_m_s2=5.0)
    assert arm.state().moving
    done_ns = arm.wait_settled(5.0, threading.Event())
    # 0.1 m at 0.5 m/s, 5 m/s^2: a trapezoid of 0.3 s.
    assert (done_ns - t0) * 1e-9 == pytest.approx(0.3, abs=0.05)
    st = arm.state()
    assert st.p_tip_base_m == pytest.approx((0.6, 0.1, 0.4)) and st.settled_since_ns == done_ns
    arm.move_to(np.array([0.5, 0.1, 0.4]), quat, speed_m_s=0.1, accel_m_s2=1.0, lease_ms=100)
    time.sleep(0.3)  # no keepalive: the fake controller halts within the lease
    st = arm.state()
    assert not st.moving and 0.58 < st.p_tip_base_m[0] < 0.6
    with pytest.raises(ConfigError, match="arm driver 'fake' needs option host"):
        load_driver(ARM_KIND, "fake", None, [])  # type: ignore[arg-type]
