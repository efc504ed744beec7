"""Linux network namespaces joined by veth links, to run a cell as if on several hosts.

Everything here is made for one test run and undone by :meth:`Hosts.cleanup`: the
namespaces' names carry the pid, the addresses are a private /24 that only these veths
carry, and the processes started in a namespace get SIGTERM if the test process dies
(``PR_SET_PDEATHSIG``: ``ip netns exec`` execs the command, so it applies to it).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass, field

from vservo.launch.launcher import die_with_parent

SUBNET = "10.231.7"
"""A private /24 used only on the veth links made here, split into /30 point-to-point links."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10.0, check=check)


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here (a skip message), or None when they can."""
    if not sys.platform.startswith("linux"):
        return f"network namespaces need Linux, this is {sys.platform}"
    if os.geteuid() != 0:
        return "network namespaces need root (CAP_NET_ADMIN); run the test as root"
    if shutil.which("ip") is None:
        return "iproute2's `ip` command is not installed"
    probe = f"vsprobe{os.getpid()}"
    try:
        r = _ip("netns", "add", probe, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"`ip netns add` failed: {exc}"
    if r.returncode != 0:
        return f"`ip netns add` failed: {r.stderr.strip() or r.stdout.strip()}"
    r = _ip("netns", "exec", probe, "ip", "link", "set", "lo", "up", check=False)
    _ip("netns", "del", probe, check=False)
    if r.returncode != 0:
        return f"`ip netns exec` failed: {r.stderr.strip()}"
    return None


_OURS_NS = re.compile(r"^vs[rab](\d+)$")
_OURS_VETH = re.compile(r"^v(\d+)[ab]\d+(@\S+)?$")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def reap_stale() -> list[str]:
    """Delete namespaces and root veths that a killed run of this test left behind.

    Only names of the form this module makes (``vsr<pid>``, ``v<pid>b<n>``) whose pid is
    gone; their processes died with that run (``PR_SET_PDEATHSIG``).
    """
    gone = []
    for line in _ip("netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        m = _OURS_NS.match(name)
        if m and not _pid_alive(int(m.group(1))):
            _ip("netns", "del", name, check=False)
            gone.append(name)
    for line in _ip("-o", "link", "show", check=False).stdout.splitlines():
        parts = line.split(":")
        if len(parts) < 2:
            continue
        ifname = parts[1].strip()
        m = _OURS_VETH.match(ifname)
        if m and not _pid_alive(int(m.group(1))):
            _ip("link", "del", ifname.split("@")[0], check=False)
            gone.append(ifname)
    return gone


@dataclass
class Link:
    """One veth pair: ``a_if`` in namespace ``a`` (None: the root namespace) and ``b_if``."""

    a: str | None
    a_if: str
    a_addr: str
    b: str | None
    b_if: str
    b_addr: str


@dataclass
class Hosts:
    """Namespaces, links and processes of one test run; ``cleanup`` undoes all of it."""

    tag: str = field(default_factory=lambda: str(os.getpid()))
    namespaces: list[str] = field(default_factory=list)
    links: list[Link] = field(default_factory=list)
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    _next_net: int = 0

    def namespace(self, short: str) -> str:
        name = f"vs{short}{self.tag}"
        # A namespace left by a crashed run with the same pid: replace it.
        _ip("netns", "del", name, check=False)
        self.namespaces.append(name)
        _ip("netns", "add", name)
        self.run_in(name, "ip", "link", "set", "lo", "up")
        return name

    def run_in(self, ns: str | None, *argv: str) -> None:
        cmd = list(argv) if ns is None else ["ip", "netns", "exec", ns, *argv]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=10.0)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed: {r.stderr.strip()}")

    def link(self, a: str | None, b: str | None, net: int | None = None) -> Link:
        """A veth pair between ``a`` and ``b`` on the /30 number ``net`` of the subnet."""
        n = self._next_net if net is None else net
        self._next_net = max(self._next_net, n + 1)
        base = 4 * n
        if not 0 <= base <= 248:
            raise ValueError(f"/30 number {n} is outside {SUBNET}.0/24")
        # Interface names <= 15 characters, unique on the machine while both ends sit in
        # the root namespace for a moment.
        idx = len(self.links)
        lk = Link(
            a,
            f"v{self.tag}a{idx}",
            f"{SUBNET}.{base + 1}",
            b,
            f"v{self.tag}b{idx}",
            f"{SUBNET}.{base + 2}",
        )
        self.links.append(lk)
        _ip("link", "add", lk.a_if, "type", "veth", "peer", "name", lk.b_if)
        for ns, ifname, addr in ((a, lk.a_if, lk.a_addr), (b, lk.b_if, lk.b_addr)):
            if ns is not None:
                _ip("link", "set", ifname, "netns", ns)
            self.run_in(ns, "ip", "addr", "add", f"{addr}/30", "dev", ifname)
            self.run_in(ns, "ip", "link", "set", ifname, "up")
        return lk

    def set_link(self, ns: str | None, ifname: str, up: bool) -> None:
        self.run_in(ns, "ip", "link", "set", ifname, "up" if up else "down")

    def spawn(
        self, ns: str, name: str, argv: list[str], log_dir: str, env: dict[str, str]
    ) -> subprocess.Popen[bytes]:
        logf = open(os.path.join(log_dir, f"{name}.log"), "ab")
        try:
            p = subprocess.Popen(
                ["ip", "netns", "exec", ns, *argv],
                stdout=logf,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
                env={**os.environ, **env},
                preexec_fn=die_with_parent,
            )
        finally:
            logf.close()
        self.procs[name] = p
        return p

    def netns_of(self, pid: int) -> str:
        """The network namespace (``net:[inode]``) a process runs in."""
        return os.readlink(f"/proc/{pid}/ns/net")

    def cleanup(self) -> list[str]:
        """Stop the processes, delete the links and namespaces; returns what went wrong."""
        problems: list[str] = []
        for p in self.procs.values():
            if p.poll() is None:
                with contextlib.suppress(OSError):
                    p.send_signal(signal.SIGTERM)
        for name, p in self.procs.items():
            try:
                p.wait(timeout=8.0)
            except subprocess.TimeoutExpired:
                p.kill()
                try:
                    p.wait(timeout=3.0)
                except subprocess.TimeoutExpired:
                    problems.append(f"{name} (pid {p.pid}) did not die")
        # A root-namespace veth end goes with its peer's namespace; delete it anyway in
        # case the namespace could not be deleted.
        for lk in self.links:
            for ns, ifname in ((lk.a, lk.a_if), (lk.b, lk.b_if)):
                if ns is None:
                    _ip("link", "del", ifname, check=False)
        for ns in self.namespaces:
            r = _ip("netns", "del", ns, check=False)
            if r.returncode != 0 and "No such file" not in r.stderr:
                problems.append(f"netns del {ns}: {r.stderr.strip()}")
        left = _ip("netns", "list", check=False).stdout
        problems += [f"namespace {ns} still listed" for ns in self.namespaces if ns in left]
        return problems
