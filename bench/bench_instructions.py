"""Benchmark: instructions per trim and per simulated second, counted by valgrind's
callgrind, against JSBSim's counted the same way in the same run.

    python bench/bench_instructions.py [--ssp ssp/CTAT.ssp] [--trims 12] [--steps 200]

Wall and CPU times on a shared machine move by 30 % from one run to the next; the count
of instructions a process executes does not (callgrind counts them, whatever else the
machine does: the same count twice to ~0.2 %). Each workload runs in its own process
under callgrind; what one trim (or one simulated second) costs is the count of the
process that did the work less the count of the same process that only loaded, divided by
the work; the command-line trim (the issue's first row) is the whole process of
``ftv trim cruise --speed "288 km/h" --json`` (the default system) against JSBSim loading
c172x and trimming once. The trims are bench_speed's study points (engine bleed, one cold
chunk), the co-simulation the default system at 10 ms with every output recorded; JSBSim trims
``c172x`` (``do_trim(1)``) and flies it at 120 Hz. Instructions are not seconds (an
interpreter and a compiled C++ program differ in instructions per cycle), but a change
of ours moves the first ratio exactly. Needs valgrind (Debian package ``valgrind``) and
the ``bench`` extra's jsbsim; nothing is asserted (bench/ convention).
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
#: JSBSim flies this many times longer than ftv (a second of it costs ~1/50 of its load:
#: counted over 2 s the load's own spread, ~0.5 %, would swamp it)
JSB_LONGER = 20

#: the workload of one counted process: "<what> <n>" (n = 0: load only)
WORKLOAD = textwrap.dedent(
    """
    import sys
    what, n, ssp = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    if what.startswith("ftv"):
        sys.path.insert(0, sys.argv[4])
        from ftv.master.system import CoSimSystem
        from ftv.trim import api
        s = CoSimSystem(ssp)
        if what == "ftv-trims":
            sys.path.insert(0, sys.argv[4] + "/bench")
            from bench_speed import study_points
            pts = study_points()
            api.trim_phase(s, "cruise", V=80.0)
            api.clear_warm_start(s)
            for phase, kw in pts[:n]:
                api.trim_phase(s, phase, **kw)
        elif n:
            s.simulate(n * 0.01, 0.01, progress=False)
        s.close()
    else:
        import jsbsim
        fdm = jsbsim.FGFDMExec(None)
        fdm.set_debug_level(0)
        fdm.load_model("c172x")
        fdm.disable_output()
        fdm.set_dt(1.0 / 120.0)
        fdm["ic/h-sl-ft"] = 1000.0
        fdm["propulsion/set-running"] = -1
        fdm["ic/vc-kts"] = 100.0
        fdm.run_ic()
        if what == "jsb-trims":
            for k in range(n):
                fdm["ic/vc-kts"] = 80.0 + 4.0 * (k % 11)
                fdm.run_ic()
                fdm.do_trim(1)
        else:
            for _ in range(n):
                fdm.run()
    """
)


#: the issue's first row: the whole command-line trim (the default system), as a user runs it
TRIM_COMMAND = ("-m", "ftv.cli", "trim", "cruise", "--speed", "288 km/h", "--json")


def count(what: str, n: int, ssp: Path) -> int:
    """Instructions callgrind counts for one process running ``what`` ``n`` times
    (``what`` = "ftv-command": the process of :data:`TRIM_COMMAND`)."""
    args = (
        TRIM_COMMAND
        if what == "ftv-command"
        else ("-c", WORKLOAD, what, str(n), str(ssp), str(ROOT))
    )
    with tempfile.TemporaryDirectory(prefix="ftv-bench-") as scratch:  # JSBSim's c172x
        out = subprocess.run(  # writes JSBout172B.csv where it runs: not the user's folder
            ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", sys.executable,
             *args],
            # PYTHONPATH: ``-m ftv.cli`` runs this tree's ftv, not whichever is installed
            capture_output=True, text=True, cwd=scratch,
            env={**os.environ, "PYTHONHASHSEED": "0", "PYTHONPATH": str(ROOT)},
        )  # fmt: skip
    m = re.search(r"Collected : (\d+)", out.stderr)
    if out.returncode != 0 or m is None:
        raise SystemExit(f"{what} {n}: valgrind failed:\n{out.stderr[-2000:]}")
    return int(m.group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ssp", type=Path, default=ROOT / "ssp" / "CTAT.ssp")
    ap.add_argument("--trims", type=int, default=12)
    ap.add_argument("--steps", type=int, default=200,
                    help="10 ms steps of ftv (JSBSim flies 20 times longer at 120 Hz)")  # fmt: skip
    a = ap.parse_args()
    if shutil.which("valgrind") is None:
        print("valgrind is not installed (Debian: apt-get install valgrind); nothing counted")
        return
    try:
        import jsbsim  # noqa: F401
    except ImportError:
        print("jsbsim is not installed (pip install -e '.[bench]'); nothing counted")
        return
    sim_s = a.steps * 0.01
    jobs = {
        "ftv load": ("ftv-trims", 0), "ftv trims": ("ftv-trims", a.trims),
        "ftv steps": ("ftv-steps", a.steps), "ftv steps 0": ("ftv-steps", 0),
        "jsb load": ("jsb-trims", 0), "jsb trims": ("jsb-trims", a.trims),
        "jsb steps": ("jsb-steps", round(sim_s * 120 * JSB_LONGER)),
        "ftv command": ("ftv-command", 0), "jsb command": ("jsb-trims", 1),
    }  # fmt: skip
    print(f"counting {len(jobs)} processes under callgrind (a few minutes) ...", flush=True)
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
        futures = {k: pool.submit(count, w, n, a.ssp.resolve()) for k, (w, n) in jobs.items()}
        c = {k: f.result() for k, f in futures.items()}
    # the first cruise trim of the ftv-trims process (the warm-up) is in "ftv load" too
    ftv_trim = (c["ftv trims"] - c["ftv load"]) / a.trims
    jsb_trim = (c["jsb trims"] - c["jsb load"]) / a.trims
    ftv_sec = (c["ftv steps"] - c["ftv steps 0"]) / sim_s
    jsb_sec = (c["jsb steps"] - c["jsb load"]) / (sim_s * JSB_LONGER)
    print(
        f"  `ftv {' '.join(TRIM_COMMAND[2:])}` process   ftv {c['ftv command'] / 1e9:7.3f} G   "
        f"JSBSim load + one trim {c['jsb command'] / 1e9:7.3f} G   "
        f"ratio {c['ftv command'] / c['jsb command']:6.1f}x (target 1.5x, in seconds)"
    )
    print(
        f"  load (process, no work)   ftv {c['ftv steps 0'] / 1e9:7.3f} G   "
        f"JSBSim {c['jsb load'] / 1e9:7.3f} G   ratio {c['ftv steps 0'] / c['jsb load']:6.1f}x"
    )
    print(
        f"  one trim                  ftv {ftv_trim / 1e6:7.2f} M   "
        f"JSBSim {jsb_trim / 1e6:7.2f} M   ratio {ftv_trim / jsb_trim:6.1f}x"
    )
    print(f"  one simulated second      ftv {ftv_sec / 1e6:7.1f} M   "
          f"JSBSim {jsb_sec / 1e6:7.1f} M   ratio {ftv_sec / jsb_sec:6.1f}x   "
          f"(ftv at 10 ms, every output recorded; JSBSim at 120 Hz)")  # fmt: skip


if __name__ == "__main__":
    main()
