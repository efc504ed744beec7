"""A driver from another package plugs into the real arm driver service.

The example adapter (tests/data/example_adapter: package ``fakerobot``, entry point
``fake`` in the group ``vservo.arm_drivers``) is made discoverable without installing it
into the shared venv: a ``fakerobot-0.1.0.dist-info`` (METADATA, entry_points.txt from its
pyproject) in a temporary directory, on the PYTHONPATH of the started process beside the
package source; importlib.metadata finds dist-info directories on sys.path. The service
runs over a real Zenoh router on a random loopback port.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
import tomllib
from collections.abc import Iterator

import pytest

from protocol.bus import Bus, BusConfig
from protocol.keys import CellKeys
from vservo.launch.launcher import free_port, wait_port
from vservo.runtime.client import CellClient

pytestmark = pytest.mark.integration

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLE = os.path.join(ROOT, "tests", "data", "example_adapter")
HOST = "10.9.8.7"


def example_dist_info(root: str) -> str:
    """Write the example adapter's dist-info under ``root``, as pip would on install."""
    with open(os.path.join(EXAMPLE, "pyproject.toml"), "rb") as fh:
        project = tomllib.load(fh)["project"]
    info = os.path.join(root, f"{project['name']}-{project['version']}.dist-info")
    os.makedirs(info)
    with open(os.path.join(info, "METADATA"), "w") as fh:
        fh.write(f"Metadata-Version: 2.1\nName: {project['name']}\n"
                 f"Version: {project['version']}\n")
    with open(os.path.join(info, "entry_points.txt"), "w") as fh:
        for group, eps in project["entry-points"].items():
            fh.write(f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n")
    return root


class Router:
    def __init__(self, run_dir: str) -> None:
        self.run_dir = run_dir
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.cell = f"tdrv{os.getpid()}"
        self.log = open(os.path.join(run_dir, "router.log"), "wb")
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "vservo.launch.router", "--listen", self.endpoint],
            stdout=self.log, stderr=subprocess.STDOUT, cwd=ROOT)
        wait_port("127.0.0.1", self.port, 20.0)

    def start_arm(self, name: str, pythonpath: list[str], *args: str) -> subprocess.Popen[bytes]:
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join(
            pythonpath + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        with open(os.path.join(self.run_dir, f"{name}.log"), "wb") as log:
            return subprocess.Popen(
                [sys.executable, "-m", "services.arm_driver", "--connect", self.endpoint,
                 "--cell", self.cell, *args],
                stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, cwd=ROOT,
                env=env)

    def read_log(self, name: str) -> str:
        with open(os.path.join(self.run_dir, f"{name}.log")) as fh:
            return fh.read()

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        self.log.close()


@pytest.fixture(scope="module")
def router(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Router]:
    r = Router(str(tmp_path_factory.mktemp("driver-plugin")))
    yield r
    r.close()


@pytest.fixture(scope="module")
def registered(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """PYTHONPATH entries that make ``fake`` a registered arm driver."""
    return [example_dist_info(str(tmp_path_factory.mktemp("site"))), EXAMPLE]


def stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def check_the_fake_answers(router: Router, name: str, proc: subprocess.Popen[bytes]) -> None:
    bus = Bus(BusConfig(connect=(router.endpoint,)), CellKeys(router.cell), "test")
    try:
        client = CellClient(bus)
        try:
            st = client.arm_state(timeout_s=60.0)
        except Exception as exc:
            raise AssertionError(
                f"no arm state (exit {proc.poll()}):\n{router.read_log(name)}") from exc
        # The fake's home, given as a typed option, is where its hand tip is reported.
        assert st.p_tip_base_m == pytest.approx((0.5, 0.05, 0.4))
        assert st.quat_tip_base == pytest.approx((0.0, 1.0, 0.0, 0.0))
        reply = client.move_by((0.02, 0.0, -0.01))
        assert reply.status == "done" and reply.arm is not None
        assert reply.arm.p_tip_base_m == pytest.approx((0.52, 0.05, 0.39))
        assert not reply.arm.moving and reply.arm.settled_since_ns == reply.done_ns
        # The stream (50 Hz) catches up with the settled state.
        deadline = time.monotonic() + 5.0
        st = client.arm_state()
        while st.settled_since_ns != reply.done_ns and time.monotonic() < deadline:
            time.sleep(0.02)
            st = client.arm_state()
        assert st.p_tip_base_m == pytest.approx((0.52, 0.05, 0.39))
    finally:
        bus.close()
    stop(proc)
    log = router.read_log(name)
    assert f"fake arm: controller at {HOST}" in log, log


def test_a_driver_registered_by_entry_point_runs_in_the_service(
    router: Router, registered: list[str]
) -> None:
    proc = router.start_arm("by-name", registered, "--driver", "fake", "--driver-opt",
                            f"host={HOST}", "--driver-opt", "home_m=0.5,0.05,0.4")
    try:
        check_the_fake_answers(router, "by-name", proc)
    finally:
        stop(proc)


def test_a_driver_named_as_module_and_class_runs_unregistered(router: Router) -> None:
    # Only the package source on the path: no dist-info, no entry point.
    proc = router.start_arm("by-class", [EXAMPLE], "--driver", "fakerobot.arm:FakeArm",
                            "--driver-opt", f"host={HOST}", "--driver-opt",
                            "home_m=0.5,0.05,0.4")
    try:
        check_the_fake_answers(router, "by-class", proc)
    finally:
        stop(proc)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--driver", "fake", "--driver-opt", "hots=10.0.0.1"],
         "arm driver 'fake' has no option 'hots'; valid options: home_m, host"),
        (["--driver", "fake", "--driver-opt", "host=h", "--driver-opt", "home_m=1,2"],
         "option home_m='1,2' is not a valid tuple[float, float, float]: expected 3"),
        (["--driver", "fake"], "arm driver 'fake' needs option host: pass --driver-opt host=VALUE"),
        (["--driver", "fakerobt"], "unknown arm driver 'fakerobt'; valid names: fake, sim;"
                                   " register a driver under the entry-point group"),
    ],
)
def test_a_bad_driver_setting_is_refused_with_a_clear_error(
    router: Router, registered: list[str], args: list[str], expected: str
) -> None:
    proc = router.start_arm("refused", registered, *args)
    try:
        rc = proc.wait(timeout=60)
    finally:
        stop(proc)
    log = router.read_log("refused")
    assert rc == 2, log
    assert expected in log, log
