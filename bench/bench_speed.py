"""Benchmark: every figure of the speed issue's table (issue 14), each as a ratio against
its reference measured in the same run, and the per-component breakdown behind it.

    python bench/bench_speed.py [--ssp ssp/CTAT.ssp] [--repeat 3] [--only a,b,...]

Sections (``--only``): ``process`` (``ftv trim cruise --speed "288 km/h" --json`` as a whole
process against JSBSim loading ``c172x`` and trimming, wall time and peak memory, medians),
``load`` (the 8-FMU system: total, and each FMU's fmi2Instantiate), ``rhs`` (one call of
the monolithic right-hand side against the plain-float 6-DOF ``rigid_body.derivatives``,
and its components), ``cosim`` (15 s at 10 ms with every output recorded, real-time
factor, against JSBSim flying 15 s at 120 Hz; time per FMU call kind; the FMI calls per
step times the cheapest FMI call, i.e. the RTF a step of calls alone allows), ``trims`` (cruise
and turn points in cold chunks of 64 on one system, trims/s, against JSBSim's full trim).
JSBSim comes from the ``jsbsim`` package (``pip install -e '.[bench]'``); libcosim's figure
is in ``bench/bench_cosim.py``, the study runner's overhead in ``bench/bench_study.py``.

On a shared machine the absolute times move with the load; the ratios are measured side
by side. Nothing is asserted (bench/ convention).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

#: issue 14's targets
TARGETS = {
    "process": "<= 1.5x JSBSim's whole process",
    "load": "<= 0.3 s; every FMU after the first <= 30 ms",
    "rhs": "<= 30 us (the plain-float 6-DOF RHS: 8 us on the issue's machine)",
    "cosim": "RTF >= 40 with every output recorded",
    "trims": ">= 250 trims/s per worker",
}

JSBSIM_TRIM = textwrap.dedent(
    """
    import jsbsim
    fdm = jsbsim.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("c172x")
    fdm.disable_output()
    fdm["ic/h-sl-ft"] = 1000.0
    fdm["ic/vc-kts"] = 100.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    fdm.do_trim(1)
    print(fdm["attitude/theta-deg"])
    """
)


def _jsbsim():
    try:
        import jsbsim
    except ImportError:
        return None
    return jsbsim


@contextlib.contextmanager
def _quiet_fds():
    """JSBSim's own messages (C++ streams on fds 1 and 2) to /dev/null meanwhile."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


def _run_process(argv: list[str], cwd: Path, env: dict) -> tuple[float, float]:
    """Wall time (s) and peak resident memory (MiB) of one child process."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    if p.returncode not in (0, 3):
        raise RuntimeError(f"{argv[:4]} failed ({p.returncode}): {err[-300:]}")
    return wall, ru.ru_maxrss / 1024.0


def bench_process(ssp: Path, repeat: int) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    ftv = [sys.executable, "-m", "ftv.cli", "trim", "cruise", "--speed", "288 km/h", "--json"]
    ftv += ["--ssp", str(ssp)] if ssp != ROOT / "ssp" / "CTAT.ssp" else []
    _run_process(ftv, ROOT, env)  # first run: stages the FMU code, writes bytecode
    runs = [_run_process(ftv, ROOT, env) for _ in range(repeat)]
    wall = statistics.median(r[0] for r in runs)
    mem = statistics.median(r[1] for r in runs)
    print(f"  ftv trim cruise, whole process      {wall:7.3f} s  {mem:6.0f} MiB")
    if _jsbsim() is None:
        print("  JSBSim: not installed (pip install -e '.[bench]'): no reference")
        return
    js = [_run_process([sys.executable, "-c", JSBSIM_TRIM], Path.cwd(), env) for _ in range(repeat)]
    jw = statistics.median(r[0] for r in js)
    jm = statistics.median(r[1] for r in js)
    print(f"  JSBSim c172x load + trim, process   {jw:7.3f} s  {jm:6.0f} MiB")
    print(f"  ratio ftv / JSBSim: time {wall / jw:5.2f}x, memory {mem / jm:5.2f}x   (target 1.5x)")
    no_bc = os.environ.get("PYTHONDONTWRITEBYTECODE")
    if no_bc:
        print(
            "  note: PYTHONDONTWRITEBYTECODE is set here, so no process reuses compiled "
            "bytecode of the FMUs' code (unset it for a user's default)"
        )


def bench_load(ssp: Path, variant: str | None) -> None:
    from ftv.master import adapter as A
    from ftv.master import system as S

    times: list[tuple[str, float]] = []
    orig = A.FMUComponent.instantiate

    def timed(self):
        t = time.perf_counter()
        orig(self)
        times.append((self.name, time.perf_counter() - t))

    A.FMUComponent.instantiate = timed
    try:
        for label in ("first in the process", "again (imports done)"):
            times.clear()
            t0, c0 = time.perf_counter(), time.process_time()
            s = S.CoSimSystem(ssp, variant)
            total, cpu = time.perf_counter() - t0, time.process_time() - c0
            s.close()
            each = ", ".join(f"{n} {1e3 * t:.0f}" for n, t in times)
            print(f"  system load, {label:22s} {total:7.3f} s  (fmi2Instantiate ms: {each})")
            print(f"    CPU time of the process {cpu:7.3f} s (steadier than wall when shared)")
            print(f"    ratio to the 0.3 s target: {total / 0.3:5.2f}x")
    finally:
        A.FMUComponent.instantiate = orig


def _best_us(fn, number: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=5)) / number * 1e6


def bench_rhs() -> None:
    from ftv.core.models.ctat import CTATModel
    from ftv.core.models.rigid_body import derivatives

    x = [80.0, 0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0037, 0.0, 0.0, 0.0, 10.0]
    c = dict(throttle_L=0.867, throttle_R=0.867, ms_pitch_L=-0.1386, ms_pitch_R=-0.1386,
             ms_yaw=0.0)  # fmt: skip
    for bleed in ("external", "engine"):
        m = CTATModel(bleed=bleed)
        f = m.rhs(c)
        # a new state every call (as in an integration): no memoised engine point reused
        ys = [[80.0 + 1e-4 * k, *x[1:], 0.9, 0.9] for k in range(4000)]
        it = iter(ys * 50)
        t_rhs = _best_us(lambda f=f, it=it: f(0.0, next(it)), 2000)
        mass = m.airframe.mass
        ref = _best_us(
            lambda mass=mass: derivatives(x, (100.0, 0.0, -20.0), (0.0, 5.0, 0.0), mass, 9.80665),
            4000,
        )
        print(f"  monolithic RHS, {bleed:8s} bleed   {t_rhs:8.1f} us   plain-float 6-DOF "
              f"{ref:6.1f} us   ratio {t_rhs / ref:5.1f}x (target <= {30 / 8:.2f}x)")  # fmt: skip
        if bleed == "engine":
            for name, us in _rhs_parts(m, x).items():
                print(f"    {name:32s} {us:8.1f} us")


def _rhs_parts(m, x) -> dict[str, float]:
    """us per call of each component of the monolithic RHS (new engine state each call)."""
    from ftv.core.environment.atmosphere import isa
    from ftv.core.models.ctat import bleed_outputs, coflow_outputs
    from ftv.core.models.integrators import rk4_step
    from ftv.core.propulsion.nozzle import twin_nozzle_loads

    atm = isa(10.0)
    cyc = m.jet.cycle
    Ns = iter([0.9 + 1e-7 * k for k in range(200000)])
    parts = {
        "engine cycle point (unbled)": lambda: cyc.point(next(Ns), atm.T_K, atm.p_Pa, 80.0),
        "engine cycle point (bled 5 %)": lambda: cyc.point(next(Ns), atm.T_K, atm.p_Pa, 80.0, 0.05),
        "co-flow map": lambda: coflow_outputs(m.coflow, -0.1386, -0.1386, 0.0),
        "bleed penalty (per engine)": lambda: bleed_outputs(
            m.bleed, 0.1386, 0.38, atm.T_K, atm.p_Pa, 80.0, next(Ns)
        ),
        "nozzles": lambda: twin_nozzle_loads(m.points, 50.0, 50.0, -0.24, -0.24, 0.0),
        "airframe (aero + 6-DOF)": lambda: m.airframe.evaluate(
            x, (100.0, 0.0, -20.0), (0.0, 5.0, 0.0)
        ),
        "aero coefficients": lambda: m.airframe.aero.coefficient_terms(
            0.0037, 0.0, 0.235, 80.0, 0.0, 0.0, 0.0
        ),
        "aero coefficients (plain floats)": lambda: m.airframe.aero.coefficient_terms_floats(
            0.0037, 0.0, 0.235, 80.0, 0.0, 0.0, 0.0
        ),
        "airframe RK4 step (4 evaluations)": lambda: rk4_step(
            lambda y: m.airframe.evaluate(y, (100.0, 0.0, -20.0), (0.0, 5.0, 0.0)).xdot, x, 0.01
        ),
    }
    return {name: _best_us(fn, 2000) for name, fn in parts.items()}


def bench_cosim(ssp: Path, variant: str | None) -> None:
    from ftv.master import adapter as A
    from ftv.master import system as S
    from ftv.trim import api

    T, H = 15.0, 0.01
    with S.CoSimSystem(ssp, variant) as s:
        res = api.trim_phase(s, "cruise", V=80.0)
        walls = []
        for _ in range(2):
            t0 = time.perf_counter()
            api.check_flight(s, res, T, H)
            walls.append(time.perf_counter() - t0)
        wall = min(walls)
        n_out = len(s.output_names())
        # per FMU and call kind (timers around the master's FMI calls, one more run)
        acc: dict[tuple[str, str], float] = {}
        saved = {}
        for meth in ("do_step", "set_inputs", "get_outputs", "get_state_outputs"):
            orig = getattr(A.FMUComponent, meth)
            saved[meth] = orig

            def wrap(self, *a, _o=orig, _m=meth):
                t = time.perf_counter()
                try:
                    return _o(self, *a)
                finally:
                    k = (self.name, _m)
                    acc[k] = acc.get(k, 0.0) + time.perf_counter() - t

            setattr(A.FMUComponent, meth, wrap)
        try:
            t0 = time.perf_counter()
            api.check_flight(s, res, T, H)
            timed = time.perf_counter() - t0
        finally:
            for meth, orig in saved.items():
                setattr(A.FMUComponent, meth, orig)
    print(f"  co-simulation 15 s @ 10 ms, all {n_out} outputs  {wall:7.3f} s   RTF {T / wall:6.1f}"
          f"   (target 40; {T / wall / 40:5.2f} of it)")  # fmt: skip
    steps = T / H
    print(f"    per step {1e6 * timed / steps:.0f} us (timed run), of which:")
    by_comp: dict[str, float] = {}
    for (name, _), v in acc.items():
        by_comp[name] = by_comp.get(name, 0.0) + v
    for name, v in sorted(by_comp.items(), key=lambda kv: -kv[1]):
        kinds = ", ".join(f"{m} {1e6 * acc[(name, m)] / steps:.0f}" for (n, m) in acc if n == name)
        print(f"    {name:14s} {1e6 * v / steps:6.0f} us  ({kinds})")
    master = timed - sum(by_comp.values())
    print(f"    {'master+record':14s} {1e6 * master / steps:6.0f} us")
    _fmi_floor(ssp, variant, res, T, H)
    jsb = _jsbsim()
    if jsb is None:
        return
    fdm = jsb.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("c172x")
    fdm.disable_output()  # no JSBout172B.csv: the c172x's output directive
    fdm.set_dt(1.0 / 120.0)
    fdm["ic/h-sl-ft"] = 1000.0
    fdm["ic/vc-kts"] = 100.0
    fdm.run_ic()
    fdm["propulsion/set-running"] = -1
    t0 = time.perf_counter()
    for _ in range(int(T * 120)):
        fdm.run()
    jw = time.perf_counter() - t0
    print(f"  JSBSim c172x 15 s @ 120 Hz          {jw:7.3f} s   RTF {T / jw:6.0f}   "
          f"ratio ftv / JSBSim wall {wall / jw:6.1f}x")  # fmt: skip


def _fmi_floor(ssp: Path, variant: str | None, res, T: float, H: float) -> None:
    """What the FMI calls alone cost a step: the calls the master makes per step (counted
    at the ctypes functions), times the cost of the cheapest call there is (fmi2GetReal of
    one output the FMU holds: no computing); the RTF a step of nothing but those calls
    would reach, against the issue's 40."""
    import ctypes

    from ftv.master import system as S
    from ftv.trim import api

    with S.CoSimSystem(ssp, variant) as s:
        calls = {"fmi2GetReal": 0, "fmi2SetReal": 0, "fmi2DoStep": 0}
        raw_get = {}
        for comp in s.components:
            raw_get[comp.name] = comp._raw_get
            for attr, fn in (("_raw_get", "fmi2GetReal"), ("_raw_set", "fmi2SetReal"),
                             ("_raw_step", "fmi2DoStep")):  # fmt: skip
                raw = getattr(comp, attr)

                def counted(*a, _raw=raw, _fn=fn):
                    calls[_fn] += 1
                    return _raw(*a)

                setattr(comp, attr, counted)
        res = api.trim_phase(s, "cruise", V=80.0)
        api.check_flight(s, res, 0.1, H)  # once before: the flight's own set-up calls
        before = dict(calls)
        api.check_flight(s, res, 0.1 + T, H)  # the benchmark's flight, every output recorded
        n = T / H
        for k in calls:
            calls[k] -= before[k]
        per_step = sum(calls.values()) / n
        comp = next(c for c in s.components if c.name == "airframe")
        raw = raw_get[comp.name]  # the ctypes function itself
        vr, val = (ctypes.c_uint * 1)(comp._st_vr[0]), (ctypes.c_double * 1)()
        raw(comp._c, vr, 1, val)
        floor_us = _best_us(lambda: raw(comp._c, vr, 1, val), 5000)
    kinds = ", ".join(f"{k} {v / n:.1f}" for k, v in calls.items())
    bound = H / (per_step * floor_us * 1e-6)
    print(f"    FMI calls per step {per_step:.1f} ({kinds}); the cheapest call (fmi2GetReal "
          f"of one held output) {floor_us:.1f} us: a step of nothing but the calls "
          f"{per_step * floor_us:.0f} us, RTF bound {bound:.0f} (target 40)")  # fmt: skip


def study_points() -> list[tuple[str, dict]]:
    """The study the trim benchmarks run (bench_speed, bench_trim, bench_instructions):
    cruise 150-420 km/h every 9 km/h, turns 180-400 km/h x bank 0-45 deg (SI)."""
    pts = [("cruise", dict(V=v / 3.6)) for v in range(150, 421, 9)]
    pts += [("turn", dict(V=v / 3.6, bank=math.radians(b)))
            for v in range(180, 401, 20) for b in range(0, 46, 5)]  # fmt: skip
    return pts


def bench_trims(ssp: Path, variant: str | None, chunk: int = 64) -> None:
    from ftv.master.system import CoSimSystem
    from ftv.trim import api

    pts = study_points()
    with CoSimSystem(ssp, variant) as s:
        api.trim_phase(s, "cruise", V=80.0)
        n = ok = ev = 0
        t0 = time.perf_counter()
        for k in range(0, len(pts), chunk):
            api.clear_warm_start(s)  # each chunk from cold, as the study runner does
            for phase, kw in pts[k : k + chunk]:
                r = api.trim_phase(s, phase, **kw)
                n += 1
                ok += bool(r.feasible)
                ev += r.evaluations
        wall = time.perf_counter() - t0
    rate = n / wall
    print(
        f"  trims, cold chunks of {chunk}: {n} points ({ok} feasible) {rate:7.1f} trims/s"
        f"   {ev / n:.1f} plant evaluations per trim   (target 250/s: {rate / 250:5.2f})"
    )
    jsb = _jsbsim()
    if jsb is None:
        return
    fdm = jsb.FGFDMExec(None)
    fdm.set_debug_level(0)
    fdm.load_model("c172x")
    fdm.disable_output()
    fdm["ic/h-sl-ft"] = 1000.0
    fdm["propulsion/set-running"] = -1
    ts = []
    with _quiet_fds():  # each run_ic after a trim prints "unable to open JSBout172B.csv"
        for kts in range(80, 121, 4):
            fdm["ic/vc-kts"] = float(kts)
            fdm.run_ic()
            t0 = time.perf_counter()
            try:
                fdm.do_trim(1)
            except Exception:  # noqa: BLE001, S112 - a point JSBSim cannot trim: not timed
                continue
            ts.append(time.perf_counter() - t0)
    jr = 1.0 / statistics.median(ts)
    print(f"  JSBSim c172x full trim              {1e3 / jr:7.2f} ms   {jr:7.1f} trims/s   "
          f"ratio ftv / JSBSim rate {rate / jr:5.2f}x")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ssp", default=str(ROOT / "ssp" / "CTAT.ssp"))
    ap.add_argument("--variant", default=None, help="SSP variant (default: the default one)")
    ap.add_argument("--repeat", type=int, default=3, help="whole-process runs (medians)")
    ap.add_argument("--only", default="process,load,rhs,cosim,trims")
    args = ap.parse_args()
    ssp = Path(args.ssp).resolve()
    # JSBSim's c172x opens its output file (JSBout172B.csv) in the working directory when it
    # loads, before disable_output(): run from a scratch folder, not the user's
    scratch = tempfile.TemporaryDirectory(prefix="ftv-bench-")
    os.chdir(scratch.name)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    for sec in only:
        print(f"[{sec}] target {TARGETS[sec]}")
        t0 = time.perf_counter()
        if sec == "process":
            bench_process(ssp, args.repeat)
        elif sec == "load":
            bench_load(ssp, args.variant)
        elif sec == "rhs":
            bench_rhs()
        elif sec == "cosim":
            bench_cosim(ssp, args.variant)
        elif sec == "trims":
            bench_trims(ssp, args.variant)
        print(f"  ({time.perf_counter() - t0:.0f} s)")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
