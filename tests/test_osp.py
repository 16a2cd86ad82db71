"""The packed .ssp runs in an SSP engine that is not ours - libcosim, the Open Simulation
Platform's engine (libcosimpy) - with the same results as our master."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ftv.master.system import CoSimSystem
from ftv.ssp.archive import pack_ssp

RUNNER = Path(__file__).parent / "ssp_fixtures" / "run_libcosim.py"
NAMES = ["airframe.u", "airframe.w", "airframe.q", "airframe.theta", "airframe.h",
         "engine.thrust_L", "engine.spool_L", "nozzle.M_y"]  # fmt: skip
STATES = NAMES[:5] + ["engine.spool_L"]


@pytest.fixture(scope="module")
def archive(ssp_default, tmp_path_factory):
    # untrimmed controls: the flight is dynamic (the engines spool, the airframe pitches)
    return pack_ssp(ssp_default, tmp_path_factory.mktemp("osp") / "CTAT.ssp")


def _libcosim(path: Path, steps: int) -> dict:
    p = subprocess.run([sys.executable, str(RUNNER), str(path), str(steps)],
                       capture_output=True, text=True, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_libcosim_and_our_master_agree(archive):
    steps = 200  # 2 s at the archive's 10 ms
    osp = _libcosim(archive, steps)
    assert osp["time"] == pytest.approx(2.0)
    ref = {n: osp["slaves"][n.split(".")[0]][n.split(".")[1]] for n in NAMES}
    with CoSimSystem(archive, algorithm="jacobi") as s:
        jac = s.simulate(2.0, 0.01, record=NAMES, progress=False)["final"]
    with CoSimSystem(archive) as s:
        gs = s.simulate(2.0, 0.01, record=NAMES, progress=False)["final"]
    # the flight is not steady: the check compares something that moves
    assert abs(ref["airframe.theta"]) > 1e-3 and abs(ref["engine.spool_L"] - 0.8) > 1e-4
    for n in NAMES:
        # libcosim's fixed-step algorithm is a Jacobi coupling: ours in that mode gives the
        # same states; a feed-through output (thrust, moment) is observed by libcosim
        # before its inputs are updated and by us after, so it agrees to O(h) only
        tol = 1e-9 if n in STATES else 2e-3
        assert jac[n] == pytest.approx(ref[n], rel=tol, abs=tol), n
        # our default (feed-through chains resolved at each point) differs by O(h) only
        assert gs[n] == pytest.approx(ref[n], rel=2e-2, abs=2e-3), n
