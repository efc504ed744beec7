"""The cell across hosts: router, drivers and perception in separate network namespaces.

Three namespaces stand for three machines, joined to the router's by veth links (a star):

    vsr: router + simulated world               10.231.7.1 (link a), 10.231.7.5 (link b)
    vsa: arm_driver, head_driver, image_server  10.231.7.2 (link a)
    vsb: features, controller                   10.231.7.6 (link b)
    the test process (root namespace)           a /30 chosen by pid (link h) into vsr

Every process reaches the others only through the router over its own link. Both tests
move the arm and measure the hand tip across the namespaces, cut link a (vsa's side) for
3 s, restore it, and check that the cell comes back without restarting anything:

* ``test_cell_across_namespaces_rides_out_a_cut_link``: the services as deployed (Zenoh's
  default 10 s lease). A 3 s cut is shorter than the lease, so no session closes: during
  the cut vsa does not answer while vsb does; within 2 s of the link's return every
  liveliness token is there, every service on vsa answers, and a move works.
* ``test_cut_link_detected_with_a_short_lease``: a 1 s lease (``--zenoh-config``), so the
  cut is detected as a dead host: the router drops vsa's sessions and tokens, and after
  the link's return the clients reconnect as after a router restart. Zenoh 1.10.2's
  router then stalls all its traffic, for every namespace, for up to 10 s while it closes
  the dead TCP links (its sockets have SO_LINGER = 10 s and unsent data), so the bound
  here is that stall plus the 2 s, and the measured time is printed.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from protocol.bus import Bus, BusConfig, RemoteError, RequestTimeout
from protocol.keys import SERVICES, CellKeys, service_from_key
from protocol.messages import Health, Ping
from tests.integration.helpers_netns import Hosts, reap_stale, unavailable_reason
from vservo.cell import WORKING_SPACE
from vservo.launch.launcher import wait_port
from vservo.runtime.client import CellClient, CommandRejected

pytestmark = [pytest.mark.integration, pytest.mark.timeout(150)]

PORT = 7447  # inside a fresh namespace nothing else listens
CUT_S = 3.0
RECOVERY_S = 2.0
JOINTS_BACK_S = 5.0
"""After the services answer again, the arm driver's feed of the world's joints (through the
router from the world's host) is back within this (it refuses moves as stale until then)."""
LINGER_STALL_S = 10.0
"""Zenoh's TCP links close with SO_LINGER 10 s: the router's worst stall on a dead link."""
EVERYONE = {"world", *SERVICES}
ON_LINK_A = ("arm_driver", "head_driver", "image_server")
SHORT_LEASE = """{
  transport: { link: { tx: { lease: 1000, keep_alive: 4 } } },
}
"""


class MultiHostCell:
    def __init__(self, hosts: Hosts, run_dir: str, zenoh_config: str | None) -> None:
        self.hosts = hosts
        self.run_dir = run_dir
        self.cell = f"mh{os.getpid()}"
        self.keys = CellKeys(self.cell)
        self.zcfg: str | None = None
        if zenoh_config is not None:
            self.zcfg = os.path.join(run_dir, "zenoh.json5")
            with open(self.zcfg, "w") as fh:
                fh.write(zenoh_config)
        self.vsr = hosts.namespace("r")
        self.vsa = hosts.namespace("a")
        self.vsb = hosts.namespace("b")
        self.link_a = hosts.link(self.vsr, self.vsa, net=0)
        self.link_b = hosts.link(self.vsr, self.vsb, net=1)
        # The root namespace's link gets a /30 chosen by pid, so two runs side by side
        # do not put the same address on two root interfaces.
        self.link_h = hosts.link(self.vsr, None, net=2 + os.getpid() % 60)
        self.bus: Bus | None = None

    def _zargs(self) -> list[str]:
        return [] if self.zcfg is None else ["--zenoh-config", self.zcfg]

    def start(self) -> None:
        py = sys.executable
        links = (self.link_a, self.link_b, self.link_h)
        listen = ",".join(f"tcp/{lk.a_addr}:{PORT}" for lk in links)
        env = {"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONUNBUFFERED": "1"}
        h = self.hosts
        router = [py, "-m", "vservo.launch.router", "--listen", listen, *self._zargs()]
        h.spawn(self.vsr, "router", router, self.run_dir, env)
        # From the root namespace, over link h: the router is up and the link carries TCP.
        wait_port(self.link_h.a_addr, PORT, 15.0)

        def args(addr: str) -> list[str]:
            return ["--connect", f"tcp/{addr}:{PORT}", "--cell", self.cell, *self._zargs()]

        world = [py, "-m", "sim_robot.world", *args(self.link_a.a_addr)]
        h.spawn(self.vsr, "world", world, self.run_dir, env)
        for svc in ON_LINK_A:
            extra = ["--fps", "5"] if svc == "image_server" else []
            argv = [py, "-m", f"services.{svc}", *args(self.link_a.a_addr), *extra]
            h.spawn(self.vsa, svc, argv, self.run_dir, env)
        for svc in ("features", "controller"):
            extra = ["--runs-dir", self.run_dir] if svc == "controller" else []
            argv = [py, "-m", f"services.{svc}", *args(self.link_b.a_addr), *extra]
            h.spawn(self.vsb, svc, argv, self.run_dir, env)
        self.bus = Bus(
            BusConfig(connect=(f"tcp/{self.link_h.a_addr}:{PORT}",), zenoh_config=self.zcfg),
            self.keys,
            "test-multihost",
        )
        self.wait_alive(EVERYONE, 90.0)

    def alive(self) -> set[str]:
        assert self.bus is not None
        return {service_from_key(k) for k in self.bus.alive(self.keys.alive_all, 0.5)}

    def answers(self, service: str, timeout_s: float = 0.5) -> bool:
        """Whether ``service`` answers a health request through the router."""
        assert self.bus is not None
        try:
            h = self.bus.request(
                self.keys.health(service),
                Ping(header=self.bus.header()),
                Health,
                timeout_s=timeout_s,
                kind="state",
            )
        except (RequestTimeout, RemoteError):
            return False
        return h.service == service

    def wait_alive(self, names: set[str], timeout_s: float) -> float:
        """Seconds until every one of ``names`` has a liveliness token; fails on time-out."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout_s:
            self.check_running()
            if names <= self.alive():
                return time.monotonic() - t0
            time.sleep(0.1)
        missing = names - self.alive()
        pytest.fail(f"not alive after {timeout_s:.0f} s: {sorted(missing)};\n{self.logs(missing)}")

    def check_running(self) -> None:
        dead = [n for n, p in self.hosts.procs.items() if p.poll() is not None]
        if dead:
            pytest.fail(f"{dead} exited; logs in {self.run_dir}:\n{self.logs(dead)}")

    def logs(self, names: set[str] | list[str]) -> str:
        out = []
        for n in names:
            path = os.path.join(self.run_dir, f"{n}.log")
            if os.path.exists(path):
                with open(path) as fh:
                    out.append(f"--- {n}\n{fh.read()[-2000:]}")
        return "\n".join(out)

    def check_namespaces(self) -> None:
        """The processes really sit on three "hosts", none of them the test's."""
        h = self.hosts
        ns = {n: h.netns_of(p.pid) for n, p in h.procs.items()}
        assert ns["router"] == ns["world"]
        assert ns["arm_driver"] == ns["head_driver"] == ns["image_server"]
        assert ns["features"] == ns["controller"]
        mine = h.netns_of(os.getpid())
        assert len({ns["router"], ns["arm_driver"], ns["features"], mine}) == 4, ns


@contextmanager
def multihost_cell(zenoh_config: str | None) -> Iterator[MultiHostCell]:
    why = unavailable_reason()
    if why:
        pytest.skip(f"cannot make network namespaces here: {why}")
    reap_stale()
    hosts = Hosts()
    run_dir = tempfile.mkdtemp(prefix="vservo-multihost-")
    mh: MultiHostCell | None = None
    try:
        mh = MultiHostCell(hosts, run_dir, zenoh_config)
        mh.start()
        mh.check_namespaces()
        yield mh
    finally:
        if mh is not None and mh.bus is not None:
            mh.bus.close()
        problems = hosts.cleanup()
        assert not problems, problems


def _move_and_measure(client: CellClient, p: np.ndarray, settle_s: float = 0.0) -> None:
    # test -> router -> arm_driver (vsa) -> world (vsr); measure: test -> features (vsb)
    # -> image_server (vsa): each hop through the router, over two different links.
    # ``settle_s``: after a link's return the services answer health before the arm
    # driver's feed of the world's joints has resumed; until then it refuses moves as
    # stale (by name), which is right: retried for that long.
    deadline = time.monotonic() + settle_s
    while True:
        try:
            reply = client.move_to(p, timeout_s=20.0)
            break
        except CommandRejected as exc:
            if "joint state" not in str(exc) or time.monotonic() > deadline:
                raise
            time.sleep(0.5)
    assert reply.status == "done" and reply.done_ns > 0, reply
    f = client.measure(not_before_ns=reply.done_ns, timeout_s=5.0)
    assert f.capture_ns >= reply.done_ns
    for cam in (0, 1):
        tip = f.get("hand_tip", cam)
        assert tip is not None and tip.found, (cam, tip)


def _cut_link_a(mh: MultiHostCell) -> tuple[dict[str, bool], float | None]:
    """Link a down for ``CUT_S`` on vsa's side (its route goes, as with a pulled cable).

    Returns which services answered during the cut and when (s after the cut) the router
    last saw none of vsa's liveliness tokens, or None if it always saw some.
    """
    t_cut = time.monotonic()
    mh.hosts.set_link(mh.vsa, mh.link_a.b_if, up=False)
    answered: dict[str, bool] = {}
    gone_after = None
    try:
        time.sleep(0.5)
        answered = {s: mh.answers(s) for s in ("arm_driver", "controller")}
        while time.monotonic() - t_cut < CUT_S:
            if gone_after is None and not set(ON_LINK_A) & mh.alive():
                gone_after = time.monotonic() - t_cut
            time.sleep(0.1)
    finally:
        mh.hosts.set_link(mh.vsa, mh.link_a.b_if, up=True)
    return answered, gone_after


def _all_answer_after(mh: MultiHostCell, timeout_s: float) -> float:
    """Seconds until every token is back and every service on vsa answers."""
    t0 = time.monotonic()
    pending = set(ON_LINK_A)
    while time.monotonic() - t0 < timeout_s:
        mh.check_running()
        pending = {s for s in pending if not mh.answers(s, 0.3)}
        if not pending and mh.alive() >= EVERYONE:
            return time.monotonic() - t0
        time.sleep(0.05)
    pytest.fail(
        f"{timeout_s:.0f} s after the link's return: not answering {sorted(pending)},"
        f" alive {sorted(mh.alive())}\n{mh.logs(sorted(pending))}"
    )


def test_cell_across_namespaces_rides_out_a_cut_link() -> None:
    with multihost_cell(None) as mh:
        assert mh.bus is not None
        client = CellClient(mh.bus)
        centre = np.array(WORKING_SPACE.centre_base_m)
        _move_and_measure(client, centre + np.array([0.03, -0.05, 0.02]))

        answered, _ = _cut_link_a(mh)
        # The cut is real: vsa is unreachable, while vsb still answers through the router.
        assert answered == {"arm_driver": False, "controller": True}, answered
        back = _all_answer_after(mh, 10.0)
        print(f"\n{CUT_S:.0f} s cut, default lease: all answer {back:.2f} s after the return")
        assert back <= RECOVERY_S, f"{back:.2f} s to recover after the link's return"
        _move_and_measure(client, centre + np.array([-0.03, 0.05, -0.02]), settle_s=JOINTS_BACK_S)


def test_cut_link_detected_with_a_short_lease() -> None:
    with multihost_cell(SHORT_LEASE) as mh:
        assert mh.bus is not None
        client = CellClient(mh.bus)
        centre = np.array(WORKING_SPACE.centre_base_m)
        _move_and_measure(client, centre + np.array([0.03, -0.05, 0.02]))

        answered, gone_after = _cut_link_a(mh)
        assert not answered["arm_driver"]
        assert gone_after is not None, (
            f"the router still saw tokens of {ON_LINK_A} {CUT_S:.0f} s after the cut with a"
            " 1 s lease: the sessions did not close"
        )
        bound = LINGER_STALL_S + RECOVERY_S
        back = _all_answer_after(mh, bound + 5.0)
        print(
            f"\n{CUT_S:.0f} s cut, 1 s lease: vsa's tokens gone {gone_after:.2f} s after the"
            f" cut; all back and answering {back:.2f} s after the return"
        )
        assert back <= bound, f"{back:.2f} s to recover after the link's return (> {bound} s)"
        _move_and_measure(client, centre + np.array([-0.03, 0.05, -0.02]), settle_s=JOINTS_BACK_S)
