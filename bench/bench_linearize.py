"""Time one linearization (A, B by central differences with the Richardson check) at the
288 km/h cruise through the composed FMU system and through the monolithic CTAT plant,
and print the modes found. Run from the repository root after ``python build_fmus.py``:

    python bench/bench_linearize.py [--ssp ssp] [--variant external-air] [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from ftv.core.models.ctat import CTATModel  # noqa: E402
from ftv.master.system import CoSimSystem  # noqa: E402
from ftv.trim import api, phases  # noqa: E402
from ftv.trim.linearize import format_modes, linearize  # noqa: E402
from ftv.trim.reference import CTATPlant  # noqa: E402
from ftv.trim.solver import TrimSolver  # noqa: E402


def _time(fn, repeat: int) -> tuple[float, float, object]:
    walls, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        walls.append(time.perf_counter() - t0)
    return statistics.median(walls), min(walls), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ssp", default=str(ROOT / "ssp"), help="SSP directory or archive")
    ap.add_argument("--variant", default="external-air", help="SSP variant (default external-air)")
    ap.add_argument("--V", type=float, default=80.0, help="cruise airspeed, m/s (default 80)")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    bleed = "external" if "external" in args.variant else "engine"
    coflow = "tabulated" if "tabulated" in args.variant else "quadratic"

    t0 = time.perf_counter()
    system = CoSimSystem(args.ssp, args.variant)
    plant = api.plant_for(system)
    print(f"FMU system load + initialization: {time.perf_counter() - t0:.2f} s")
    try:
        res = api.trim_phase(system, "cruise", V=args.V)
        if not res.converged:
            print(f"cruise trim failed: {res.message}")
            return 1
        mono = CTATPlant(CTATModel(coflow=coflow, bleed=bleed))
        res_m = TrimSolver(mono).solve(phases.cruise(args.V))
        rows = []
        for label, p, r in (("FMU system", plant, res), ("monolithic", mono, res_m)):
            for rich in (True, False):
                med, best, lm = _time(lambda p=p, r=r, rich=rich: linearize(p, r, richardson=rich),
                                      args.repeat)  # fmt: skip
                rows.append((label, rich, med, best, lm.evaluations))
        print(f"\nlinearization at cruise V = {args.V:.1f} m/s ({3.6 * args.V:.0f} km/h), "
              f"variant {args.variant!r}, {args.repeat} runs")  # fmt: skip
        print(f"{'plant':12s} {'Richardson':>10s} {'median ms':>10s} {'best ms':>8s} "
              f"{'evals':>6s} {'ms/eval':>8s}")  # fmt: skip
        for label, rich, med, best, nev in rows:
            print(f"{label:12s} {str(rich):>10s} {1e3 * med:10.1f} {1e3 * best:8.1f} {nev:6d} "
                  f"{1e3 * med / nev:8.3f}")  # fmt: skip
        lm = linearize(plant, res)
        print(f"\nmodes at cruise ({args.variant}):")
        print(format_modes(lm))
        rt = api.trim_phase(system, "turn", V=0.75 * args.V, bank=math.radians(30.0))
        if rt.converged:
            print(f"\nmodes in the level turn at {0.75 * args.V:.0f} m/s, 30 deg bank:")
            print(format_modes(linearize(plant, rt)))
    finally:
        system.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
