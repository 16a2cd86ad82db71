"""Benchmark: the airframe's plain-float pass (``FastAirframe``) against the reference
``Airframe.evaluate``, per RK4 step and per output read, measured in the same run.

    python bench/bench_airframe.py [--calls 400] [--no-callgrind]

Instructions (valgrind callgrind; the count of a process doing ``--calls`` calls less the
count of the same process doing none, divided by the calls) and wall time (best of 5,
``/proc/loadavg`` beside it) of:

* ``rk4 step``: one 10 ms RK4 step of the airframe at the trimmed cruise (4 evaluations);
* ``output read``: one evaluation with every output (what the FMU's ``outputs`` runs);
* ``fmu step``: the airframe FMU's co-simulation step as a Gauss-Seidel master drives it
  (fmi2DoStep, read the state outputs, set the six loads, read every output; in-process,
  no FMI crossing), on the fast pass only (its reference is the old tree's figure).

Each figure is printed with the ratio fast / reference. Needs valgrind for the counts
(Debian package ``valgrind``); nothing is asserted (bench/ convention).
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: one measured workload: "<what> <n>" (n = 0: the same process without the work)
WORKLOAD = textwrap.dedent(
    """
    import sys
    sys.path[:0] = [sys.argv[3], sys.argv[3] + "/components"]
    from airframe_fmu import Airframe
    from ftv.core.models.airframe_fast import FastAirframe
    from ftv.core.models.integrators import rk4_step
    what, n = sys.argv[1], int(sys.argv[2])
    s = Airframe(instance_name="bench", resources=None)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    ref, x = s.core, list(s.x)
    fast = FastAirframe(ref)
    f, m = s._forces()
    loads = [Airframe._ftv_by_name[k].vr for k in ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")]
    every = [v.vr for v in Airframe._ftv_table if v.causality == "output"]
    state = sorted(Airframe._ftv_state_only["step mode"])

    def fmu_step(k):
        s.do_step(0.01 * k, 0.01)
        s.get_real(state)
        s.set_real(loads, [*f, *m])
        s.get_real(every)

    work = {
        "rk4-ref": lambda k: rk4_step(lambda y: ref.evaluate(y, f, m).xdot, x, 0.01),
        "rk4-fast": lambda k: rk4_step(lambda y: fast.xdot(y, f, m), x, 0.01),
        "out-ref": lambda k: ref.evaluate(x, f, m),
        "out-fast": lambda k: fast.evaluate(x, f, m),
        "fmu-fast": fmu_step,
    }[what]
    if n < 0:  # wall time, best of 5, per call
        import timeit
        n = -n
        t = min(timeit.repeat(lambda: [work(k) for k in range(n)], number=1, repeat=5))
        print(t / n)
    for k in range(n):
        work(k)
    """
)
PAIRS = (("rk4 step", "rk4"), ("output read", "out"))


def _count(script: Path, what: str, n: int) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
             str(script), what, str(n), str(ROOT)],
            check=True, capture_output=True,
        )  # fmt: skip
        text = out.read_text()
    return int(re.search(r"^(?:summary|totals): (\d+)", text, re.M).group(1))


def _wall(script: Path, what: str, n: int) -> float:
    run = subprocess.run(
        [sys.executable, str(script), what, str(-n), str(ROOT)], check=True, capture_output=True
    )
    return float(run.stdout.split()[0])


def loadavg() -> str:
    return " ".join(Path("/proc/loadavg").read_text().split()[:3])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=400, help="calls per counted process")
    ap.add_argument("--no-callgrind", action="store_true", help="wall time only")
    args = ap.parse_args(argv)
    counting = not args.no_callgrind and shutil.which("valgrind") is not None
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "workload.py"
        script.write_text(WORKLOAD)
        if counting:
            base = {w: _count(script, w, 0) for w in ("rk4-ref", "fmu-fast")}
        print(f"loadavg before {loadavg()}")
        for label, key in (*PAIRS, ("fmu step", "fmu")):
            row = {}
            for kind in ("ref", "fast"):
                what = f"{key}-{kind}"
                if kind == "ref" and key == "fmu":
                    continue
                wall = _wall(script, what, args.calls)
                ins = None
                if counting:
                    b = base["fmu-fast" if key == "fmu" else "rk4-ref"]
                    ins = (_count(script, what, args.calls) - b) / args.calls
                row[kind] = (ins, wall)
            text = "  ".join(
                f"{kind} {'' if i is None else f'{i / 1e3:7.1f} k instr'} {w * 1e6:7.1f} us"
                for kind, (i, w) in row.items()
            )
            if "ref" in row:
                (ri, rw), (fi, fw) = row["ref"], row["fast"]
                ratio = f"fast/ref {fi / ri:.3f} instr" if ri else ""
                text += f"  {ratio}  {fw / rw:.3f} wall"
            print(f"{label:12s} {text}")
        print(f"loadavg after {loadavg()}")
        if not counting:
            print("(valgrind not found or --no-callgrind: wall times only)")


if __name__ == "__main__":
    main()
