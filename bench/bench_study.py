"""Benchmark: trims per second of a study (a cruise/turn grid, 2,000 points by default)
in-process, on a LocalCluster of one worker and of two workers; scaling efficiency from
one to two workers.

    python bench/bench_study.py [--points 2000] [--ssp ssp/CTAT.ssp] [--json out.json]
                                [--backends in-process,1,2] [--stub-trim MS]

Each backend is warmed up first (its workers load the system), so the rates are those of
a running study: trims, result transfer, journal and final table; the load time of the
system (once per worker) is reported apart. ``point`` is the mean wall time of a point
on its worker, ``cpu`` its CPU time (on a shared machine the two differ by what other
processes take), ``overhead`` what the study machinery adds to the wall time of the points,
``per trim`` what everything but the trims themselves (the time inside
``ftv.trim.api.trim_phase``, summed on every worker) adds to the trims: the study runner's
per-point overhead as a fraction of the trim (issue 14: under 5 %). Timings only, no
assertions (bench/ convention).

``--stub-trim MS`` replaces each trim by MS milliseconds of CPU work (after one real trim
per phase, whose result it returns): the rate and the scaling of the study machinery at
the trim speed the trim is being optimised to (a few ms), independent of today's trim.
"""

from __future__ import annotations

import argparse
import copy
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
chunk_size = {chunk}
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


def write_spec(d: Path, ssp: Path, points: int, name: str, chunk: int = 64) -> Path:
    n_cruise = max(2, points // 10)
    n_turn = max(4, points - n_cruise)
    n_bank = min(40, max(2, int(math.sqrt(n_turn / 1.1))))
    n_speed = max(2, round(n_turn / n_bank))
    p = d / f"{name}.toml"
    text = SPEC.format(
        ssp=ssp.as_posix(), n_cruise=n_cruise, n_speed=n_speed, n_bank=n_bank, chunk=chunk
    )
    p.write_text(text)
    return p


def install_stub(ms: float) -> None:
    """In this process: trims cost ``ms`` ms of CPU and return a cached real result."""
    from ftv.trim import api

    real = getattr(api, "_bench_real_trim", None) or api.trim_phase
    api._bench_real_trim = real
    cache: dict = {}

    def stub(system, phase, **kw):
        if phase not in cache:
            cache[phase] = real(system, phase, **kw)
        end = time.thread_time() + ms / 1e3
        while time.thread_time() < end:
            pass
        return copy.copy(cache[phase])

    api.trim_phase = stub


def install_timer() -> None:
    """In this process: sum the wall time spent inside ``api.trim_phase`` (the trims; kept
    on the module, so that a function sent to a Dask worker finds it there)."""
    from ftv.trim import api

    if getattr(api, "_bench_trim_s", None) is not None:
        return
    inner = api.trim_phase
    acc = api._bench_trim_s = [0.0]

    def timed(*a, **kw):
        t = time.perf_counter()
        try:
            return inner(*a, **kw)
        finally:
            acc[0] += time.perf_counter() - t

    api.trim_phase = timed


def trim_seconds(reset: bool = False) -> float:
    from ftv.trim import api

    acc = api._bench_trim_s
    t = acc[0]
    if reset:
        acc[0] = 0.0
    return t


def measure(label, spec, out, warm_spec, workers, client=None, **kw) -> dict:
    if client is not None:
        kw["client"] = client
    run_study(warm_spec, out / f"{label}-warm", progress=False, **kw)
    if client is None:
        trim_seconds(reset=True)
    else:
        client.run(trim_seconds, True)
    t0 = time.perf_counter()
    s = run_study(spec, out / label, progress=False, **kw)
    wall = time.perf_counter() - t0
    if client is None:
        trim_s = trim_seconds()
    else:
        trim_s = sum(client.run(trim_seconds).values())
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
        "point_cpu_ms": 1e3 * s["cpu_s"] / n,
        "overhead_pct": 100.0 * (wall * workers / s["busy_s"] - 1.0),
        "trim_ms": 1e3 * trim_s / n,
        "overhead_per_trim_pct": 100.0 * (wall * workers / trim_s - 1.0),
        "counts": s["counts"],
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--points", type=int, default=2000)
    ap.add_argument("--ssp", default=str(ROOT / "ssp" / "CTAT.ssp"))
    ap.add_argument("--json", default=None)
    ap.add_argument("--backends", default="in-process,1,2", help="in-process and/or worker counts")
    ap.add_argument("--stub-trim", type=float, default=None, metavar="MS")
    ap.add_argument("--chunk-size", type=int, default=64, help="points per task")
    args = ap.parse_args()
    backends = [b.strip() for b in args.backends.split(",") if b.strip()]
    from distributed import Client, LocalCluster

    from ftv.study import worker

    tmp = Path(tempfile.mkdtemp(prefix="ftv_bench_study_"))
    spec = load_spec(
        write_spec(tmp, Path(args.ssp).resolve(), args.points, "grid", chunk=args.chunk_size)
    )
    warm = load_spec(write_spec(tmp, Path(args.ssp).resolve(), 8, "warm", chunk=1))
    print(spec.summary())
    results = []
    t0 = time.perf_counter()
    if args.stub_trim is not None:
        print(f"trims replaced by {args.stub_trim:g} ms of CPU work (--stub-trim)")
    if "in-process" in backends:
        if args.stub_trim is not None:
            install_stub(args.stub_trim)
        install_timer()
        kw = dict(in_process=True, keep_systems=True)
        results.append(measure("in-process", spec, tmp, warm, 1, **kw))
        worker.close_all()
    for n in [int(b) for b in backends if b != "in-process"]:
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
            if args.stub_trim is not None:
                client.run(install_stub, args.stub_trim)
            client.run(install_timer)
            results.append(measure(f"dask {n} worker(s)", spec, tmp, warm, n, client=client))
    print(
        f"\n{'backend':20s} {'points':>6s} {'wall':>8s} {'trims/s':>8s} {'per worker':>10s} "
        f"{'point':>9s} {'cpu':>9s} {'overhead':>8s} {'trim':>9s} {'per trim':>8s}"
    )
    for r in results:
        print(
            f"{r['backend']:20s} {r['points']:6d} {r['wall_s']:7.1f}s {r['trims_per_s']:8.1f} "
            f"{r['trims_per_s_per_worker']:10.1f} {r['point_ms']:7.2f}ms "
            f"{r['point_cpu_ms']:7.2f}ms {r['overhead_pct']:7.1f}% {r['trim_ms']:7.2f}ms "
            f"{r['overhead_per_trim_pct']:7.1f}%"
        )
    by = {r["workers"]: r for r in results if r["backend"] != "in-process"}
    eff = None
    if 1 in by and 2 in by:
        eff = by[2]["trims_per_s"] / (2 * by[1]["trims_per_s"])
        cpu = by[1]["point_cpu_ms"] / by[2]["point_cpu_ms"]
        print(f"\nscaling efficiency 1 -> 2 workers: {100 * eff:.1f} % (wall clock)")
        print(f"CPU per point, 1 worker / 2 workers: {100 * cpu:.1f} %")
    print(f"counts: {results[0]['counts']}; total bench time {time.perf_counter() - t0:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps({"results": results, "efficiency": eff}, indent=1))


if __name__ == "__main__":
    main()
