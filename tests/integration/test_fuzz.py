"""Property-based fuzzing of every key the services listen to.

Payloads are derived from valid messages: truncated, random bytes, and one field replaced
by a value of the wrong kind (NaN, infinities, huge integers, strings for numbers, huge or
wrong-length arrays, maps for lists). Each must be refused (an error reply where a reply is
due), counted, and leave the service alive with its memory flat.
"""

from __future__ import annotations

import math
import time
from typing import Any

import msgpack
import psutil
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import protocol.messages as m
from protocol import encode
from protocol.keys import SERVICES
from tests.conftest import CellHandle
from tests.unit.test_protocol import examples

pytestmark = pytest.mark.integration

BAD_VALUES = [math.nan, math.inf, -math.inf, 2**64 - 1, -(2**63), "x" * 5000, None,
              [0.0] * 100_000, {"a": 1}, [1.0], b"\x00" * 10_000]
BIG_VALUES = ["x" * 5000, [0.0] * 100_000, b"\x00" * 10_000]


def targets(cell: CellHandle) -> list[tuple[str, type, bool]]:
    k = cell.keys
    return [
        (k.arm_command, m.ArmCommand, True), (k.head_command, m.HeadCommand, True),
        (k.stereo_capture, m.CaptureRequest, True), (k.overhead_capture, m.CaptureRequest, True),
        (k.features_measure, m.MeasureRequest, True), (k.controller_job, m.JobRequest, True),
        (k.features_acquire_templates, m.AcquireTemplatesRequest, True),
        (k.features_spot_reference, m.SpotReferenceRequest, True),
        (k.features_overhead, m.OverheadRequest, True),
        (k.health("arm_driver"), m.Ping, True),
        (k.arm_stop, m.ArmCommand, False), (k.arm_keepalive, m.Keepalive, False),
        (k.head_state, m.HeadStateMsg, False), (k.stereo_frames, m.StereoFrame, False),
        (k.sim_joints, m.SimJoints, False), (k.sim_actuate, m.SimActuate, False),
        (k.sim_control, m.SimControl, False), (k.sim_scene, m.SimScene, False),
        (k.sim_keepalive, m.Keepalive, False),
    ]


def _paths(d: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(d, dict):
        for key, v in d.items():
            out += _paths(v, (*prefix, key))
    elif isinstance(d, list) and d and len(d) < 20:
        for i, v in enumerate(d):
            out += _paths(v, (*prefix, i))
    return out


def _mutate(data: bytes, path_index: int, value: Any) -> bytes:
    d = msgpack.unpackb(data, raw=False)
    paths = _paths(d)
    path = paths[path_index % len(paths)]
    cur = d
    for p in path[:-1]:
        cur = cur[p]
    cur[path[-1]] = value
    return msgpack.packb(d)


def payloads(example: bytes) -> st.SearchStrategy[bytes]:
    return st.one_of(
        st.integers(0, len(example) - 1).map(lambda n: example[:n]),
        st.binary(max_size=2048),
        st.tuples(st.integers(0, 10_000), st.sampled_from(BAD_VALUES)).map(
            lambda t: _mutate(example, *t)),
    )


def rss_mb(cell: CellHandle) -> dict[str, float]:
    return {n: psutil.Process(p.pid).memory_info().rss / 2**20
            for n, p in cell.launcher.procs.items() if p.poll() is None}


def health(cell: CellHandle) -> dict[str, m.Health]:
    b = cell.bus
    return {h.service: h for h in b.request_all(b.keys.health_all, m.Ping(header=b.header()),
                                                m.Health, timeout_s=3.0)}


def _drained(cell: CellHandle, quiet_s: float = 1.0, timeout_s: float = 30.0) -> None:
    """Wait until the arm driver has worked off what the fuzzing queued: a fuzzed request
    the caller gave up on (timed out) may still wait for a worker, and a valid fuzzed stop
    handled late would halt the next motion. Done when its counters rest for ``quiet_s``."""
    def total() -> int:
        c = health(cell)["arm_driver"].counters
        return sum(v for k, v in c.items() if k.endswith(cell.keys.arm_command))

    deadline = time.monotonic() + timeout_s
    last, since = total(), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.25)
        now = total()
        if now != last:
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s and not cell.client.arm_state().moving:
            return
    raise AssertionError(f"the arm driver was still busy {timeout_s:.0f} s after the fuzzing")


def test_fuzz_every_key(cell: CellHandle) -> None:
    ex = examples()
    tgts = targets(cell)
    ex[m.ArmCommand] = m.ArmCommand(header=cell.bus.header(), command_id=1, wait=False,
                                    action=m.MoveRelative(dp_base_m=(0.0, 0.0, 0.0)))
    ex[m.Keepalive] = m.Keepalive(header=cell.bus.header(), command_id=1)
    encoded = {cls: encode(ex[cls]) for _, cls, _ in tgts}
    # Warm up, then take the memory baseline: first replies allocate caches, and the
    # router's buffers grow to their working size with the first big payloads (a router
    # started just before: 44 -> 110 MB, then steady; README: 138.6 MB over a soak).
    for key, cls, query in tgts:
        for junk in (b"\x00", *(_mutate(encoded[cls], 0, v) for v in BIG_VALUES)):
            if query:
                list(cell.bus.session.get(key, payload=junk, timeout=3.0))
            else:
                cell.bus.session.put(key, junk)
    time.sleep(1.5)
    before = rss_mb(cell)
    h0 = health(cell)
    sent = {"query": 0, "put": 0}

    @settings(max_examples=160, derandomize=True, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(st.integers(0, len(tgts) - 1).flatmap(
        lambda i: st.tuples(st.just(i), payloads(encoded[tgts[i][1]]))))
    def one(arg: tuple[int, bytes]) -> None:
        i, payload = arg
        key, _cls, query = tgts[i]
        if query:
            replies = list(cell.bus.session.get(key, payload=payload, timeout=5.0))
            assert replies, f"{key} did not answer a fuzzed request"
            sent["query"] += 1
        else:
            cell.bus.session.put(key, payload)
            sent["put"] += 1
            time.sleep(0.01)

    one()
    assert sent["query"] + sent["put"] >= 150, sent
    time.sleep(1.5)
    after = rss_mb(cell)
    h1 = health(cell)
    assert set(h1) == set(SERVICES), "a service died or stopped answering"
    refused = sum(v for s in h1.values() for k, v in s.counters.items()
                  if k.startswith(("rx_bad", "rq_bad"))) - sum(
        v for s in h0.values() for k, v in s.counters.items() if k.startswith(("rx_bad", "rq_bad")))
    assert refused >= 0.5 * sent["query"], (refused, sent)
    for name, mb in after.items():
        assert mb - before.get(name, mb) < 40.0, f"{name} grew {mb - before[name]:.0f} MB"
    assert cell.launcher.events == []
    # Still serving. A fuzzed command may be a valid one that started a slow motion of its
    # own (seen: a MoveRelative with a tiny speed scale); a stop ends it, and then the cell
    # must take the next command at once.
    _drained(cell)
    assert cell.client.stop().status == "done"
    r = cell.client.move_by((0.0, 0.0, 0.0))
    assert r.status == "done"
