"""Shared fixtures: a real cell (router, world, five services) on a random loopback port."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from protocol.bus import Bus, BusConfig
from protocol.keys import CellKeys
from protocol.messages import Features, TruthState
from sim_robot.scene.realism import default_realism, realism_elements
from vservo.lab.true_image import true_image_px
from vservo.lab.truth import TruthHistory
from vservo.launch.launcher import CellLauncher
from vservo.runtime.client import CellClient
from vservo.runtime.env import ENV_REALISM


class CellHandle:
    def __init__(self, launcher: CellLauncher) -> None:
        self.launcher = launcher
        self.realism = realism_elements(
            launcher.extra_env.get(ENV_REALISM) or default_realism())
        """The realism elements the cell's simulated processes run with."""
        self.bus = Bus(BusConfig(connect=(launcher.endpoint,)), CellKeys(launcher.cell), "test")
        self.client = CellClient(self.bus)
        self.truth = TruthHistory(self.bus)
        self.truth.latest(15.0)

    @property
    def keys(self) -> CellKeys:
        return self.bus.keys

    def close(self) -> None:
        self.bus.close()
        self.launcher.stop()


ARM_EXACT_MM = 0.5
"""The true hand tip this close to where it was sent, with an exact arm (the kinematic
error element off) ..."""
ARM_KINEMATIC_MM = (0.5, 2.0)
"""... and within this band with the arm's kinematic error on (issue 9: a real arm without
kinematic calibration; seed 0 measures 0.97-1.15 mm over the working space)."""


def assert_arm_error(h: CellHandle, err_mm: float) -> None:
    """The true tip ``err_mm`` from where the arm was sent: as the cell's arm allows."""
    if "kinematic" in h.realism:
        lo, hi = ARM_KINEMATIC_MM
        assert lo <= err_mm <= hi, f"true tip {err_mm:.3f} mm from the goal: kinematic error"
    else:
        assert err_mm < ARM_EXACT_MM, f"true tip {err_mm:.3f} mm from the goal: exact arm"


TIP_PX_TOLERANCE = 1.0
"""A hand tip found this close to the true one projected (px): issue 9's target for the
detector over the working space (max <= 1 px; README: max 0.58 px point-sampled)."""


def true_px(truth: TruthState, cam: int, p_base_m: object) -> np.ndarray:
    """Where the point ``p_base_m`` (3,) appears in camera ``cam``'s image, (2,) px: the
    true camera's projection with its lens distortion (OpenCV's model). Evaluation only."""
    return true_image_px(truth.cameras[cam], p_base_m)[0]


def assert_tip_found(
    f: Features, truth: TruthState, tol_px: float = TIP_PX_TOLERANCE
) -> list[float]:
    """The hand tip found in both images, each within ``tol_px`` of the true tip projected
    (``truth``: the state at the frame's capture, the hand at rest); the two errors (px)."""
    errs = []
    for cam in (0, 1):
        p = f.get("hand_tip", cam)
        assert p is not None and p.found, (cam, p)
        err = float(np.linalg.norm([p.x_px, p.y_px] - true_px(truth, cam, truth.p_tip_base_m)))
        assert err < tol_px, f"camera {cam}: hand tip found {err:.2f} px from the true one"
        errs.append(err)
    print(f"hand tip found {errs[0]:.3f} / {errs[1]:.3f} px from the true one (left / right)")
    return errs


def start_cell(tag: str, **kw: object) -> CellHandle:
    """A cell of its own for one test or module; the shared cell stops first (one cell at
    a time: two on 2 cores starve each other's timing, and the idle one costs ~1.3 cores)."""
    SHARED.stop()
    return _start(tag, **kw)


def _start(tag: str, **kw: object) -> CellHandle:
    run_dir = tempfile.mkdtemp(prefix=f"vservo-{tag}-")
    launcher = CellLauncher(run_dir, cell=f"t{os.getpid()}{tag}", **kw)  # type: ignore[arg-type]
    try:
        launcher.start(timeout_s=90.0)
    except Exception:
        launcher.stop()
        logs = []
        for name in os.listdir(run_dir):
            if name.endswith(".log"):
                with open(os.path.join(run_dir, name)) as fh:
                    logs.append(f"--- {name}\n{fh.read()[-3000:]}")
        raise RuntimeError("cell did not start:\n" + "\n".join(logs)) from None
    return CellHandle(launcher)


class SharedCell:
    """The cell that tests which do not break it share. It runs only while such tests run:
    any other test (a unit test, a test with a cell of its own) stops it, and the next test
    that uses it starts it again. Attributes are those of the running :class:`CellHandle`
    (read them at use: a restarted cell has a new endpoint)."""

    def __init__(self) -> None:
        self._h: CellHandle | None = None
        self.starts = 0

    def handle(self) -> CellHandle:
        if self._h is None:
            # Frames on request only: every test here measures on request, and a realistic
            # stereo pair costs ~0.3 s of render on 2 cores (streaming would starve the rest).
            self._h = _start("shared", fps=0.0, record=False)
            self.starts += 1
        return self._h

    def stop(self) -> None:
        if self._h is not None:
            h, self._h = self._h, None
            h.close()

    def __getattr__(self, name: str) -> object:
        return getattr(self.handle(), name)


SHARED = SharedCell()


@pytest.fixture(scope="session")
def cell() -> Iterator[CellHandle]:
    """One cell shared by the integration tests that do not break it (see :class:`SharedCell`)."""
    yield SHARED  # type: ignore[misc]
    SHARED.stop()


@pytest.fixture(autouse=True)
def _one_cell_at_a_time(request: pytest.FixtureRequest) -> None:
    if "cell" not in request.fixturenames:
        SHARED.stop()


@pytest.fixture(scope="session")
def calibrated(cell: CellHandle, tmp_path_factory: pytest.TempPathFactory) -> tuple[str, dict]:
    """The shared cell calibrated once with the 8 corners (the cheapest set), with axes and
    the field of sharp view, and its announcement checked; reused by every test on the
    shared cell that needs a calibration (a restarted shared cell is the same cell)."""
    from protocol.messages import Calibrated
    from vservo.runtime.feed import Latest

    d = tmp_path_factory.mktemp("cal")
    path = str(d / "cal8.json")
    seen: Latest[Calibrated] = Latest("calibrated")
    cell.bus.subscribe(cell.keys.calibration, Calibrated, seen.put)
    reply = cell.client.job(
        "calibrate", {"samples": 8, "output": path, "sharp_steps": 9}, run_dir=str(d)
    )
    assert reply.ok, reply.message
    announced = seen.wait_for(lambda m: True, 5.0)
    assert announced.path == os.path.abspath(path) and len(announced.samples_base_m) == 8
    return path, dict(reply.summary)
