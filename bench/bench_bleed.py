"""Benchmark: the engine bleed penalty from its table against the Newton path (issue 30),
per engine evaluation and in the monolithic right-hand side (engine bleed).

    python bench/bench_bleed.py [--calls 2000] [--no-callgrind]

Figures, each table against Newton path measured in the same run, as a ratio:

- ``EngineBleedPenalty.for_ratio`` per engine evaluation at the cruise point (sea level,
  80 m/s, ms/mp 0.1386, N/Nmax 0.9 + a new 1e-7 each call, so no memoised cycle point is
  reused) and over the operating range (a fixed-seed sample of the feasible envelope:
  h -500..3000 m, V 0..195 m/s, N/Nmax 1/3..1.05, ms/mp 0..0.29; the table's share of
  them, the rest at its edge go to the Newton path as in use);
- ``CTATModel(bleed=...).rhs`` per call (bench_speed's ``rhs`` state and controls, a new
  state each call): the monolithic right-hand side with engine bleed.

Instructions: each workload runs in its own process under callgrind (``valgrind
--tool=callgrind``); the count of a process that made ``calls`` evaluations less the
count of the same process that made none (after the same warm-up, which fills the
table's cells), over ``calls``. Wall: best of 5 ``timeit`` repeats, with /proc/loadavg
beside it. Nothing is asserted (bench/ convention).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import textwrap
import timeit
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

#: the workloads, each as the setup of a process and the call it repeats
WORKLOAD = textwrap.dedent(
    """
    import sys
    sys.path.insert(0, sys.argv[3])
    sys.path.insert(0, sys.argv[3] + "/bench")
    from bench_bleed import make
    fn = make(sys.argv[1])
    for _ in range(int(sys.argv[2])):
        fn()
    """
)
#: (name, what) of each figure, in the order printed
FIGURES = (
    ("bleed penalty per engine, cruise", "cruise"),
    ("bleed penalty per engine, operating range", "range"),
    ("monolithic RHS, engine bleed", "rhs"),
)


def sample_range(pen, count: int = 200, seed: int = 30) -> list[tuple]:
    """``count`` feasible (r, T0, p0, V, N) of the envelope (fixed seed): the Newton path
    answers each (refusals left out: a refusal is the same work on both paths)."""
    import random

    from ftv.core.environment.atmosphere import isa

    rng = random.Random(seed)
    out = []
    while len(out) < count:
        a = isa(rng.uniform(-500.0, 3000.0))
        args = (rng.uniform(0.0, 0.29), a.T_K, a.p_Pa, rng.uniform(0.0, 195.0),
                rng.uniform(1.0 / 3.0, 1.05))  # fmt: skip
        try:
            pen.for_ratio_newton(*args)
        except ValueError:
            continue
        out.append(args)
    return out


def make(what: str):
    """The repeated call of workload ``what`` ("cruise", "range", "rhs", each with the
    suffix "-newton" for the Newton path), warmed up (the table's cells filled)."""
    from ftv.core.environment.atmosphere import isa
    from ftv.core.models.ctat import CTATModel
    from ftv.core.propulsion.bleed import EngineBleedPenalty
    from ftv.core.vehicle import load_vehicle

    base, _, path = what.partition("-")
    pen = EngineBleedPenalty.from_vehicle(load_vehicle(), table=path != "newton")
    it = iter(range(10**9))
    if base == "cruise":
        a = isa(10.0)

        def fn():
            return pen.for_ratio(0.1386, a.T_K, a.p_Pa, 80.0, 0.9 + 1e-7 * (next(it) % 4000))

    elif base == "range":
        pts = sample_range(pen)

        def fn():
            return pen.for_ratio(*pts[next(it) % len(pts)])

    else:
        x = [80.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0037, 0.0, 0.0, 0.0, 10.0]
        c = dict(throttle_L=0.867, throttle_R=0.867, ms_pitch_L=-0.1386, ms_pitch_R=-0.1386,
                 ms_yaw=0.0)  # fmt: skip
        f = CTATModel(bleed=pen).rhs(c)
        ys = [[80.0 + 1e-4 * k, *x[1:], 0.9, 0.9] for k in range(4000)]

        def fn():
            return f(0.0, ys[next(it) % 4000])

    # warm-up: every cell of the table the calls use (the Newton path: the cycle tables'
    # cells, computed on first use)
    warm = 20 if path == "newton" else len(pts) if base == "range" else 4000
    for _ in range(warm):
        fn()
    return fn


def count(what: str, calls: int) -> int:
    """Instructions callgrind counts for one process of workload ``what`` making ``calls``."""
    out = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
         "-c", WORKLOAD, what, str(calls), str(ROOT)],
        capture_output=True, text=True, env={**os.environ, "PYTHONHASHSEED": "0"},
    )  # fmt: skip
    m = re.search(r"Collected : (\d+)", out.stderr)
    if out.returncode != 0 or m is None:
        raise SystemExit(f"{what} {calls}: valgrind failed:\n{out.stderr[-2000:]}")
    return int(m.group(1))


def instructions(calls: int) -> dict[str, float]:
    """Instructions per call of every workload (table and Newton path)."""
    jobs = [(f"{w}{p}", n) for _, w in FIGURES for p in ("", "-newton") for n in (0, calls)]
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        got = dict(zip(jobs, pool.map(lambda j: count(*j), jobs), strict=True))
    return {w: (got[(w, calls)] - got[(w, 0)]) / calls for w, _ in jobs}


def wall_us(what: str, number: int) -> float:
    fn = make(what)
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "(no /proc/loadavg)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000, help="calls counted per workload")
    ap.add_argument("--no-callgrind", action="store_true", help="wall times only")
    a = ap.parse_args()
    counted = None
    if not a.no_callgrind:
        if shutil.which("valgrind") is None:
            print("valgrind is not installed (Debian: apt-get install valgrind); wall only")
        else:
            print(f"counting {4 * len(FIGURES)} processes under callgrind ...", flush=True)
            counted = instructions(a.calls)
    print(f"load average before the wall times: {loadavg()}")
    for name, w in FIGURES:
        t_tab, t_new = wall_us(w, a.calls), wall_us(f"{w}-newton", a.calls // 4 or 1)
        line = f"  {name:42s} wall table {t_tab:7.1f} us  Newton {t_new:7.1f} us  "
        line += f"ratio {t_tab / t_new:5.3f}"
        if counted is not None:
            i_tab, i_new = counted[w], counted[f"{w}-newton"]
            line += (f"   instructions table {i_tab / 1e3:7.1f} k  Newton {i_new / 1e3:7.1f} k  "
                     f"ratio {i_tab / i_new:5.3f}")  # fmt: skip
        print(line)
    print(f"load average after: {loadavg()}")
    from ftv.core.propulsion.bleed import EngineBleedPenalty
    from ftv.core.vehicle import load_vehicle

    pen = EngineBleedPenalty.from_vehicle(load_vehicle(), table=True)
    pts = sample_range(pen)
    share = sum(pen.table.lookup(*p) is not None for p in pts) / len(pts)
    print(f"  operating-range sample: the table answers {100 * share:.1f} % of the feasible "
          "points (the rest are at its edge: Newton path)")  # fmt: skip


if __name__ == "__main__":
    main()
