"""Benchmark: one cruise trim and one turn trim through the FMUs (system loaded), cold (no
warm start) and in a sweep (each trim warm-started from its neighbour, as in a study), the
same on the monolithic model, and plant evaluations per trim.

    python bench/bench_trim.py [ssp/CTAT.ssp]
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ftv.core.models.ctat import CTATModel  # noqa: E402
from ftv.master.system import CoSimSystem  # noqa: E402
from ftv.trim import api, phases  # noqa: E402
from ftv.trim.reference import CTATPlant  # noqa: E402
from ftv.trim.solver import TrimSolver  # noqa: E402

CASES = {
    "cruise 288 km/h": ("cruise", dict(V=80.0)),
    "turn 216 km/h, 30 deg": ("turn", dict(V=60.0, bank=0.5235987755982988)),
    "pull-up 432 km/h": ("pullup", dict(V=120.0)),
    "transition 30 m/s, 20 deg": ("transition", dict(V=30.0, gamma=0.3490658503988659)),
}


def _time(fn, n=15):
    out, ts = None, []
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


def main() -> None:
    ssp = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "ssp" / "CTAT.ssp"
    mono = CTATPlant(CTATModel(bleed="external"))
    with CoSimSystem(ssp, "external-air") as s:
        print(
            f"{'trim':28s} {'FMU system':>12s} {'evals':>6s} {'per eval':>9s} {'monolithic':>11s}"
        )
        for label, (phase, kw) in CASES.items():

            def cold(phase=phase, kw=kw):
                api.clear_warm_start(s)
                return api.trim_phase(s, phase, **kw)

            t_fmu, r = _time(cold)
            spec = {
                "cruise": lambda: phases.cruise(80.0),
                "turn": lambda: phases.turn(60.0, 0.5235987755982988),
                "pullup": lambda thr=r.controls["throttle_L"]: phases.pullup(
                    120.0, thr, 0.03490658503988659
                ),
                "transition": lambda: phases.transition(30.0, 0.3490658503988659),
            }[phase]
            t_mono, _ = _time(lambda spec=spec: TrimSolver(mono).solve(spec()))
            print(
                f"{label:28s} {1e3 * t_fmu:9.2f} ms {r.evaluations:6d} "
                f"{1e3 * t_fmu / r.evaluations:6.2f} ms {1e3 * t_mono:8.2f} ms   (cold)"
            )
        # a sweep, as a study runs it: each point warm-started from the one before
        sweeps = (
            ("cruise sweep 144-432 km/h", "cruise", [dict(V=v / 3.6) for v in range(144, 433, 6)]),
            ("turn sweep 216 km/h, 0-40 deg", "turn",
             [dict(V=60.0, bank=b * 0.017453292519943295) for b in range(0, 41)]),
        )  # fmt: skip
        for label, phase, pts in sweeps:
            api.trim_phase(s, phase, **pts[0])
            t = time.perf_counter()
            ev = 0
            for kw in pts:
                ev += api.trim_phase(s, phase, **kw).evaluations
            dt = (time.perf_counter() - t) / len(pts)
            print(f"{label:28s} {1e3 * dt:9.2f} ms {ev / len(pts):6.1f}   per trim (warm)")


if __name__ == "__main__":
    main()
