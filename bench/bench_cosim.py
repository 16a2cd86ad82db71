"""Benchmark: a 15 s cruise at a 10 ms communication step with the full FMU system,
against the monolithic integration of the same physics (fixed-step RK4 at the same
step, and scipy's DOP853), and against libcosim (the OSP engine) on the same archive.

    python bench/bench_cosim.py [ssp/CTAT.ssp]

Prints wall times and real-time factors; asserts nothing.
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from scipy.integrate import solve_ivp  # noqa: E402

from ftv.core.models.ctat import CTATModel  # noqa: E402
from ftv.core.models.integrators import rk4_step  # noqa: E402
from ftv.master.system import CoSimSystem  # noqa: E402
from ftv.trim import api  # noqa: E402

T, H = 15.0, 0.01


def main() -> None:
    ssp = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "ssp" / "CTAT.ssp"
    t0 = time.perf_counter()
    with CoSimSystem(ssp, "external-air") as s:
        t_load = time.perf_counter() - t0
        res = api.trim_phase(s, "cruise", V=80.0)
        walls = []
        for _ in range(3):
            t1 = time.perf_counter()
            api.check_flight(s, res, T, H, record=["airframe.u", "airframe.h"])
            walls.append(time.perf_counter() - t1)
        t_all = []
        for _ in range(2):
            t1 = time.perf_counter()
            api.check_flight(s, res, T, H)  # every output recorded
            t_all.append(time.perf_counter() - t1)
    cosim = min(walls)
    print(f"system load (8 FMUs, 6 instances)       {t_load:8.3f} s")
    print(
        f"co-simulation 15 s @ 10 ms, 2 outputs   {cosim:8.3f} s   RTF {T / cosim:6.1f}"
        f"   ({1e6 * cosim / (T / H):.0f} us per step)"
    )
    print(
        f"co-simulation 15 s @ 10 ms, all outputs {min(t_all):8.3f} s   RTF {T / min(t_all):6.1f}"
    )

    model = CTATModel(bleed="external")
    jet = model.jet
    c = res.controls
    y0 = [*res.state, jet.N_cmd(c["throttle_L"]), jet.N_cmd(c["throttle_R"])]
    f = model.rhs(c)
    t1 = time.perf_counter()
    y = list(y0)
    for k in range(int(T / H)):
        y = rk4_step(lambda z, k=k: f(k * H, z), y, H)
    t_rk4 = time.perf_counter() - t1
    t1 = time.perf_counter()
    solve_ivp(f, (0, T), y0, method="DOP853", rtol=1e-8, atol=1e-8)
    t_dop = time.perf_counter() - t1
    print(
        f"monolithic RK4 15 s @ 10 ms             {t_rk4:8.3f} s   RTF {T / t_rk4:6.1f}"
        f"   (co-simulation / RK4 = {cosim / t_rk4:.2f})"
    )
    print(f"monolithic DOP853 (rtol 1e-8)           {t_dop:8.3f} s   RTF {T / t_dop:6.1f}")

    runner = ROOT / "tests" / "ssp_fixtures" / "run_libcosim.py"
    t1 = time.perf_counter()
    p = subprocess.run([sys.executable, str(runner), str(ssp), str(int(T / H))],
                       capture_output=True, text=True)  # fmt: skip
    t_osp = time.perf_counter() - t1
    ok = p.returncode == 0 and "slaves" in json.loads(p.stdout or "{}")
    print(
        f"libcosim (OSP) same archive, load+run   {t_osp:8.3f} s   "
        f"{'ok' if ok else 'FAILED: ' + p.stderr[-200:]}"
    )


if __name__ == "__main__":
    main()
