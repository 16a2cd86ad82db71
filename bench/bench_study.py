"""Benchmark: trims per second of a study (a cruise/turn grid, 2,000 points by default)
in-process, on a LocalCluster of one worker and of two workers; scaling efficiency from
one to two workers.

    python bench/bench_study.py [--points 2000] [--ssp ssp/CTAT.ssp] [--json out.json]

Each backend is warmed up first (its workers load the system), so the rates are those of
a running study: trims, result transfer, journal and final table; the load time of the
system (once per worker) is reported apart. ``point`` is the mean wall time of a point
on its worker, ``overhead`` what the study machinery adds to it. Timings only, no
assertions (bench/ convention).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from ftv.study import load_spec, run_study  # noqa: E402

SPEC = """
[study]
name = "bench"
[system]
ssp = "{ssp}"
variant = "default"
[run]
thrust_margin = false
[inputs]
altitude = "0 m"
[[case]]
name = "cruise"
phase = "cruise"
[case.inputs]
speed = {{ from = "150 km/h", to = "420 km/h", num = {n_cruise} }}
[[case]]
name = "turn"
phase = "turn"
[case.inputs]
speed = {{ from = "180 km/h", to = "400 km/h", num = {n_speed} }}
bank = {{ from = "0 deg", to = "45 deg", num = {n_bank} }}
"""


def write_spec(d: Path, ssp: Path, points: int, name: str) -> Path:
    n_cruise = max(2, points // 10)
    n_turn = max(4, points - n_cruise)
    n_bank = min(40, max(2, int(math.sqrt(n_turn / 1.1))))
    n_speed = max(2, round(n_turn / n_bank))
    p = d / f"{name}.toml"
    p.write_text(SPEC.format(ssp=ssp.as_posix(), n_cruise=n_cruise, n_speed=n_speed, n_bank=n_bank))
    return p


def measure(label, spec, out, warm_spec, workers, **kw) -> dict:
    run_study(warm_spec, out / f"{label}-warm", progress=False, chunk_size=1, **kw)
    t0 = time.perf_counter()
    s = run_study(spec, out / label, progress=False, **kw)
    wall = time.perf_counter() - t0
    n = s["computed"]
    point_s = s["busy_s"] / n
    rate = n / wall
    return {
        "backend": label,
        "workers": workers,
        "points": n,
        "wall_s": wall,
        "trims_per_s": rate,
        "trims_per_s_per_worker": rate / workers,
        "point_ms": 1e3 * point_s,
        "overhead_pct": 100.0 * (wall * workers / s["busy_s"] - 1.0),
        "counts": s["counts"],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=2000)
    ap.add_argument("--ssp", default=str(ROOT / "ssp" / "CTAT.ssp"))
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    from distributed import Client, LocalCluster

    from ftv.study import worker

    tmp = Path(tempfile.mkdtemp(prefix="ftv_bench_study_"))
    spec = load_spec(write_spec(tmp, Path(args.ssp).resolve(), args.points, "grid"))
    warm = load_spec(write_spec(tmp, Path(args.ssp).resolve(), 8, "warm"))
    print(spec.summary())
    results = []
    t0 = time.perf_counter()
    results.append(measure("in-process", spec, tmp, warm, 1, in_process=True, keep_systems=True))
    worker.close_all()
    for n in (1, 2):
        with (
            LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=logging.ERROR,
            ) as cluster,
            Client(cluster) as client,
        ):
            results.append(measure(f"dask {n} worker(s)", spec, tmp, warm, n, client=client))
    print(
        f"\n{'backend':20s} {'points':>6s} {'wall':>8s} {'trims/s':>8s} {'per worker':>10s} "
        f"{'point':>9s} {'overhead':>8s}"
    )
    for r in results:
        print(
            f"{r['backend']:20s} {r['points']:6d} {r['wall_s']:7.1f}s {r['trims_per_s']:8.1f} "
            f"{r['trims_per_s_per_worker']:10.1f} {r['point_ms']:7.2f}ms {r['overhead_pct']:7.1f}%"
        )
    one, two = results[1]["trims_per_s"], results[2]["trims_per_s"]
    eff = two / (2 * one)
    print(f"\nscaling efficiency 1 -> 2 workers: {100 * eff:.1f} %")
    print(
        f"ok/infeasible: {results[0]['counts']}; total bench time {time.perf_counter() - t0:.0f} s"
    )
    if args.json:
        Path(args.json).write_text(json.dumps({"results": results, "efficiency": eff}, indent=1))


if __name__ == "__main__":
    main()
