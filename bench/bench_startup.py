"""Benchmark: what the whole process ``ftv trim cruise --speed "288 km/h" --json`` is made
of (issue 14), against JSBSim loading ``c172x`` and trimming, measured in the same run.

    python bench/bench_startup.py [--repeat 5] [--tree DIR ...]

Part 1, whole processes, interleaved (A, B, C, ... again), medians of wall time, CPU time
(user + system: less moved by the other processes of a shared machine than the wall time)
and peak resident memory: the interpreter alone, with numpy, the host side of ``ftv`` (the
command line, trim, master and fmpy imported; no FMU), the full trim, JSBSim. ``--tree``
runs the full trim of other checkouts too (e.g. the base of a change), in the same rounds.

Part 2, one trim process cut into its stages (CPU and wall of each, in the process): the
imports before the parser, the parser, the trim command's imports, the system load, the
trim (with the FMUs' initialization), closing the system, and the exit (atexit handlers,
finalization); and the CPU spent compiling Python source (the host package, the FMUs'
staged copies of their code), which bytecode shipped at build time removes.

Nothing is asserted (bench/ convention).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from bench_speed import JSBSIM_TRIM  # noqa: E402

TRIM = ["-m", "ftv.cli", "trim", "cruise", "--speed", "288 km/h", "--json"]
HOST = "from ftv import cli; cli.build_parser(); import ftv.trim.api, ftv.master.system"

#: the child of part 2: the ftv process (cli.entry) with a mark at each stage
STAGES = r"""
import importlib._bootstrap_external as be, os, sys, time
marks = []
def mark(name):
    marks.append((name, time.perf_counter(), time.process_time()))
mark("interpreter start (CPU only)")
comp = {}
src = be.SourceLoader.source_to_code
def to_code(self, data, path, *, _optimize=-1):
    t = time.process_time()
    try:
        return src(self, data, path, _optimize=_optimize)
    finally:
        k = "FMUs' staged code" if os.sep + "ftv-fmu-" in path else (
            "host ftv" if "ftv" in path else "other")
        n, c = comp.get(k, (0, 0.0))
        comp[k] = (n + 1, c + time.process_time() - t)
be.SourceLoader.source_to_code = to_code
import ftv.cli as cli
mark("import ftv.cli")
def wrap(obj, name, label, before=None):
    fn = getattr(obj, name)
    def w(*a, **k):
        if before:
            mark(before)
        r = fn(*a, **k)
        mark(label)
        return r
    setattr(obj, name, w)
wrap(cli, "build_parser", "the parser (every subcommand)")
def hooks():
    import ftv.master.system as S, ftv.trim.api as A
    mark("the trim command's imports")
    wrap(S.CoSimSystem, "__init__", "system load (the FMUs)")
    wrap(A, "trim_phase", "trim (FMU initialization, solve)")
    wrap(S.CoSimSystem, "close", "closing the system")
    wrap(A, "report", "report")
cmd = cli.cmd_trim
def cmd_trim(args):
    hooks()
    return cmd(args)
cli.cmd_trim = cmd_trim
bp = cli.build_parser
def build():
    p = bp()
    for a in p._actions:
        if hasattr(a, "choices") and isinstance(a.choices, dict) and "trim" in a.choices:
            a.choices["trim"].set_defaults(handler=cmd_trim)
    return p
cli.build_parser = build
import atexit
def done():  # registered first: runs after every other exit handler
    mark("exit handlers (atexit)")
    print(f"STAGE {marks[0][0]}|nan|{marks[0][2]}", file=sys.stderr)
    for (_, w0, c0), (name, w, c) in zip(marks, marks[1:]):
        print(f"STAGE {name}|{w - w0}|{c - c0}", file=sys.stderr)
    for k, (n, c) in comp.items():
        print(f"COMPILE {k}|{n}|{c}", file=sys.stderr)
    print(f"END {time.time()} {time.process_time()}", file=sys.stderr)
atexit.register(done)
sys.stdout = open(os.devnull, "w")
sys.argv = ["ftv", "trim", "cruise", "--speed", "288 km/h", "--json"]
cli.entry()
"""


#: GNU time reports the peak memory of its own child, which it forks from a small process:
#: a child forked from this one would count this process's pages in its peak
GNU_TIME = "/usr/bin/time" if os.path.exists("/usr/bin/time") else None


def _run(argv: list[str], cwd: Path) -> tuple[float, float, float, str]:
    """Wall (s), CPU (s), peak RSS (MiB) and stderr of one child process."""
    env = dict(os.environ, PYTHONPATH=str(cwd))
    with tempfile.NamedTemporaryFile("r", suffix=".rss") as rss:
        pre = [GNU_TIME, "-f", "%M", "-o", rss.name] if GNU_TIME else []
        t0 = time.perf_counter()
        p = subprocess.Popen([*pre, *argv], cwd=cwd, env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE)  # fmt: skip
        err = p.stderr.read().decode(errors="replace")
        _, status, ru = os.wait4(p.pid, 0)
        wall = time.perf_counter() - t0
        mem = float(rss.read().split()[-1]) if GNU_TIME else ru.ru_maxrss
    if os.waitstatus_to_exitcode(status) not in (0, 3):
        raise RuntimeError(f"{argv[:4]} in {cwd} failed: {err[-400:]}")
    return wall, ru.ru_utime + ru.ru_stime, mem / 1024.0, err


def processes(trees: list[Path], repeat: int) -> None:
    py = sys.executable
    cases = {
        "python -c pass": [py, "-c", "pass"],
        "python -c 'import numpy'": [py, "-c", "import numpy"],
        "ftv host side (no FMU)": [py, "-c", HOST],
    }
    runs = {name: (argv, ROOT) for name, argv in cases.items()}
    for tree in trees:
        runs[f"ftv trim cruise ({tree.name})" if tree != ROOT else "ftv trim cruise"] = (
            [py, *TRIM],
            tree,
        )
    if importlib.util.find_spec("jsbsim") is not None:  # not imported here: a child's peak
        # memory would count this process's pages (fork)
        runs["JSBSim c172x load + trim"] = ([py, "-c", JSBSIM_TRIM], ROOT)
    got: dict[str, list] = {name: [] for name in runs}
    with tempfile.TemporaryDirectory(prefix="bench_jsbsim_") as scratch:  # JSBout*.csv
        if "JSBSim c172x load + trim" in runs:
            runs["JSBSim c172x load + trim"] = ([py, "-c", JSBSIM_TRIM], Path(scratch))
        for argv, cwd in runs.values():
            _run(argv, cwd)  # once first: file caches
        for _ in range(repeat):
            for name, (argv, cwd) in runs.items():
                got[name].append(_run(argv, cwd)[:3])
    med = {n: [statistics.median(r[i] for r in rs) for i in range(3)] for n, rs in got.items()}
    ref = med.get("JSBSim c172x load + trim")
    print(f"  {'process':40s} {'wall s':>7s} {'CPU s':>7s} {'MiB':>6s}   ratio to JSBSim")
    for name, (w, c, m) in med.items():
        rat = (
            f"wall {w / ref[0]:5.2f}x  CPU {c / ref[1]:5.2f}x  memory {m / ref[2]:4.2f}x"
            if ref
            else ""
        )
        print(f"  {name:40s} {w:7.3f} {c:7.3f} {m:6.0f}   {rat}")  # fmt: skip
    print("  (target: the trim within 1.5x of JSBSim's process)")


def stages(repeat: int) -> None:
    rows: dict[str, list[tuple[float, float]]] = {}
    comp: dict[str, list[tuple[int, float]]] = {}
    for _ in range(repeat):
        wall, cpu, _, err = _run([sys.executable, "-c", STAGES], ROOT)
        t_end = time.time()
        for line in err.splitlines():
            kind, _, rest = line.partition(" ")
            if kind == "STAGE":
                name, w, c = rest.split("|")
                rows.setdefault(name, []).append((float(w), float(c)))
            elif kind == "COMPILE":
                name, n, c = rest.split("|")
                comp.setdefault(name, []).append((int(n), float(c)))
            elif kind == "END":
                t, c = map(float, rest.split())
                rows.setdefault("finalization (after atexit)", []).append((t_end - t, cpu - c))
    print(f"  {'stage of one trim process':40s} {'wall ms':>8s} {'CPU ms':>8s}  (medians)")
    for name, rs in rows.items():
        w = statistics.median(r[0] for r in rs)
        c = statistics.median(r[1] for r in rs)
        print(f"  {name:40s} {1e3 * w:8.0f} {1e3 * c:8.0f}")
    for name, rs in comp.items():
        n = statistics.median(r[0] for r in rs)
        c = statistics.median(r[1] for r in rs)
        print(f"  compiling source: {name:22s} {n:4.0f} files {1e3 * c:6.0f} ms CPU (in the above)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of each process (medians)")
    ap.add_argument("--tree", action="append", default=[], help="another checkout to compare")
    ap.add_argument("--only", default="processes,stages")
    args = ap.parse_args()
    trees = [ROOT, *(Path(t).resolve() for t in args.tree)]
    if "processes" in args.only:
        print("[whole processes, interleaved]")
        processes(trees, args.repeat)
    if "stages" in args.only:
        print("[one trim process, by stage]")
        stages(args.repeat)


if __name__ == "__main__":
    main()
