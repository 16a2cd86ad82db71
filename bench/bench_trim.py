"""Benchmark: one cruise trim and one turn trim through the FMUs (system loaded), cold (no
warm start) and in a sweep (each trim warm-started from its neighbour, as in a study), the
same on the monolithic model, and plant evaluations per trim; then the breakdown of a
study's trims (bench_speed's cruise/turn points in cold chunks of 64, engine bleed): plant
evaluations per trim and time per evaluation by what asked for them (the start point,
finite-difference Jacobians, line-search trials, damped steps, the verification from
scratch), and the solver's own time (everything outside the plant).

    python bench/bench_trim.py [ssp/CTAT.ssp]
"""

from __future__ import annotations

import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from bench_speed import study_points  # noqa: E402 - this folder (sys.path[0])

from ftv.core.models.ctat import CTATModel  # noqa: E402
from ftv.master.system import CoSimSystem  # noqa: E402
from ftv.trim import api, phases  # noqa: E402
from ftv.trim import solver as trim_solver  # noqa: E402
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


def _instrument(stats: dict) -> None:
    """Count and time every plant evaluation of TrimSolver by the method that asked."""
    cls = trim_solver.TrimSolver
    kind = ["start"]
    residual = cls._residual

    def timed_residual(self, spec, z, fresh=False):
        t = time.perf_counter()
        try:
            return residual(self, spec, z, fresh)
        finally:
            st = stats["verification" if fresh else kind[0]]
            st[0] += 1
            st[1] += time.perf_counter() - t

    def tagged(fn, label):
        def run(self, *a, **kw):
            old, kind[0] = kind[0], label
            try:
                return fn(self, *a, **kw)
            finally:
                kind[0] = old

        return run

    cls._residual = timed_residual
    for name, label in (("_jacobian", "jacobian"), ("_line_search", "line search"),
                        ("_damped_step", "damped step"), ("_diagnose", "diagnosis")):  # fmt: skip
        setattr(cls, name, tagged(getattr(cls, name), label))


def breakdown(ssp: Path, chunk: int = 64) -> None:
    pts = study_points()
    stats: dict[str, list] = defaultdict(lambda: [0, 0.0])
    with CoSimSystem(ssp, "default") as s:
        api.trim_phase(s, "cruise", V=80.0)
        _instrument(stats)
        stats.clear()
        t0 = time.perf_counter()
        for k in range(0, len(pts), chunk):
            api.clear_warm_start(s)
            for phase, kw in pts[k : k + chunk]:
                api.trim_phase(s, phase, **kw)
        wall = time.perf_counter() - t0
    n = len(pts)
    ev = sum(c for c, _ in stats.values())
    plant_s = sum(t for _, t in stats.values())
    print(f"\nstudy trims (engine bleed, cold chunks of {chunk}): {n} trims, "
          f"{1e3 * wall / n:.1f} ms/trim, {ev / n:.2f} plant evaluations per trim")  # fmt: skip
    for label, (c, t) in sorted(stats.items(), key=lambda kv: -kv[1][1]):
        print(f"  {label:14s} {c / n:6.2f} per trim  {1e3 * t / c:6.2f} ms each  "
              f"{100 * t / wall:5.1f} % of the time")  # fmt: skip
    print(f"  {'solver':14s} {'':15s} {'':14s} {100 * (wall - plant_s) / wall:5.1f} % of the time")


if __name__ == "__main__":
    main()
    breakdown(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "ssp" / "CTAT.ssp")
