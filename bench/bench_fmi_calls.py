"""Benchmark: instructions per FMI call of the FMU base class (issue 30), tracked writes
against the reference path that checks every value at every check point
(``FTV_FMU_CHECK_ALL=1``), counted by valgrind's callgrind in the same run.

    python bench/bench_fmi_calls.py [--calls 2000]

The airframe component, instantiated in Python (no fmpy, no C wrapper: the base class's
own cost), in processes that differ only in the number of calls: the count of a process
that made N calls less that of one that made none, over N. Workloads: fmi2GetReal of the
12 derivatives and 3 load factors (outputs up to date), fmi2SetReal of the 6 loads (step
mode), and in initialization mode the pair a trim evaluation makes of every component:
fmi2SetReal of the 12 initial states, then fmi2GetReal (re-initialization and the
outputs); fmi2GetFMUstate + fmi2SetFMUstate, against ``copy.deepcopy`` of the same
attributes (what the state was before). Needs valgrind; asserts nothing (bench/).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import textwrap
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

WORKLOAD = textwrap.dedent(
    """
    import copy, sys
    what, n = sys.argv[1], int(sys.argv[2])
    sys.path[:0] = [sys.argv[3], sys.argv[3] + "/components"]
    from airframe_fmu import Airframe
    from ftv.core.models.rigid_body import STATE_NAMES
    a = Airframe(instance_name="bench", resources=None)
    vr = {s.name: s.vr for s in Airframe._ftv_table}
    outs = [vr[f"der_{x}"] for x in STATE_NAMES] + [vr[f"n_{x}"] for x in "xyz"]
    loads = [vr[x] for x in ("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")]
    x0 = [vr[f"{x}_0"] for x in STATE_NAMES]
    a.setup_experiment(0.0)
    a.enter_initialization_mode()
    xv, lv = a.get_real(x0), a.get_real(loads)
    if what == "init-pair":
        for _ in range(n):
            a.set_real(x0, xv)
            a.get_real(outs)
    a.exit_initialization_mode()
    a.do_step(0.0, 0.01)
    a.get_real(outs)
    if what == "get":
        for _ in range(n):
            a.get_real(outs)
    elif what == "set":
        for _ in range(n):
            a.set_real(loads, lv)
    elif what == "state":
        for _ in range(n):
            a._set_fmu_state(a._get_fmu_state())
    elif what == "state-deepcopy":
        for _ in range(n):
            snap = {k: v for k, v in a.__dict__.items() if k not in a._ftv_infra}
            a.__dict__.update(copy.deepcopy(copy.deepcopy(snap, {id(a): a}), {id(a): a}))
    """
)
CASES = [
    ("fmi2GetReal, 15 outputs", "get"),
    ("fmi2SetReal, 6 loads", "set"),
    ("init mode: set 12 states + get 15", "init-pair"),
]


def _count(script: Path, what: str, n: int, check_all: bool) -> int:
    """Instructions of the workload process ``what`` making ``n`` calls."""
    env = dict(os.environ, FTV_FMU_CHECK_ALL="1" if check_all else "0")
    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "cg.out"
        run = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
             str(script), what, str(n), str(ROOT)],
            capture_output=True, text=True, env=env, cwd=ROOT, check=False,
        )  # fmt: skip
        m = re.search(r"Collected : (\d+)", run.stderr)
        if run.returncode or m is None:
            sys.exit(f"{what}: the counted process failed:\n{run.stderr[-2000:]}")
        return int(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=2000)
    args = ap.parse_args()
    if shutil.which("valgrind") is None:
        sys.exit("valgrind is not installed (Debian package valgrind)")
    with open("/proc/loadavg") as f:
        print(f"load average {f.read().split()[0]} (instruction counts do not depend on it)")
    with tempfile.TemporaryDirectory() as d:
        script = Path(d) / "workload.py"
        script.write_text(WORKLOAD)
        # once uncounted: whatever a first process writes (bytecode caches) is written
        subprocess.run([sys.executable, str(script), "none", "0", str(ROOT)], cwd=ROOT, check=True)
        n, m = args.calls, args.calls // 4
        jobs = {(c, None, 0): ("none", 0, c) for c in (False, True)}
        jobs.update({(c, w, n): (w, n, c) for _, w in CASES for c in (False, True)})
        jobs[(False, "state", m)] = ("state", m, False)
        jobs[(False, "state-deepcopy", m)] = ("state-deepcopy", m, False)
        with ThreadPoolExecutor(max_workers=4) as pool:
            futures = {k: pool.submit(_count, script, *job) for k, job in jobs.items()}
            got = {k: f.result() for k, f in futures.items()}

    def per_call(check_all: bool, what: str, calls: int) -> float:
        return (got[(check_all, what, calls)] - got[(check_all, None, 0)]) / calls

    print(f"{'per call (instructions)':36s} {'tracked':>10s} {'check all':>10s} {'ratio':>6s}")
    for label, what in CASES:
        ours, ref = per_call(False, what, n), per_call(True, what, n)
        print(f"{label:36s} {ours:10.0f} {ref:10.0f} {ours / ref:6.2f}")
    ours, ref = per_call(False, "state", m), per_call(False, "state-deepcopy", m)
    print(f"{'get + set FMU state':36s} {ours:10.0f} {ref:10.0f} {ours / ref:6.2f}"
          "   (reference: deepcopy of the same attributes)")  # fmt: skip


if __name__ == "__main__":
    main()
