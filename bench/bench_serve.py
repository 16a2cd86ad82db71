"""Benchmark: one trim through the resident worker (``ftv trim cruise --speed "288 km/h"
--json --server PATH``, the whole client process) against JSBSim's whole process loading
c172x and trimming once, measured in the same run (issue 30: target <= 0.5x).

    python bench/bench_serve.py [--repeat 9] [--no-callgrind] [--no-process]

Wall: the client processes, JSBSim's processes and (unless ``--no-process``) the
command-line trim without a server, interleaved (A, B, C, A, B, C, ...), medians, with
``/proc/loadavg`` before and after. Instructions (callgrind, unless ``--no-callgrind``):
the client process counted whole, plus the server's own work per request (a server run
under callgrind, its counters zeroed when it serves and dumped after ``--requests``
requests: ``callgrind_control``), against JSBSim's process counted whole, and the same
trim without a server (the whole ``ftv trim`` process, unless ``--no-process``). The
tree's bytecode should be current (``python build_fmus.py`` writes it; with
``PYTHONDONTWRITEBYTECODE`` set a changed module is compiled in every process, and
counted). Instructions are not seconds (an interpreter and a C++ program differ in
instructions per cycle), but they do not move with the machine's load. Nothing is
asserted (bench/ convention).
"""

from __future__ import annotations

import argparse
import contextlib
import glob
import os
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from bench_speed import JSBSIM_TRIM  # noqa: E402

ENV = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": "0"}
TRIM = ["trim", "cruise", "--speed", "288 km/h", "--json"]
#: the ``ftv`` console script's module (ftv.launch: the --server dispatch happens there)
FTV = [sys.executable, "-m", "ftv.launch"]


def loadavg() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "unknown"


@contextlib.contextmanager
def server(sock: Path, under: list[str] = ()):
    """An ``ftv serve`` process on ``sock`` (``under``: a wrapper, e.g. valgrind), once it
    says it serves; stopped with SIGTERM at the end."""
    p = subprocess.Popen([*under, *FTV, "serve", "--socket", str(sock)], env=ENV,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        for line in p.stderr:
            if "ftv serve: serving" in line:
                break
        else:
            raise SystemExit(f"ftv serve did not start (exit {p.wait()})")
        yield p
    finally:
        p.send_signal(signal.SIGTERM)
        p.communicate(timeout=600)


def wall(argv: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, cwd=cwd, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   check=False)  # fmt: skip
    return time.perf_counter() - t0


def walls(sock: Path, scratch: Path, repeat: int, process: bool) -> None:
    runs = {
        "ftv trim cruise --server (client process)": [*FTV, *TRIM, "--server", str(sock)],
        "JSBSim c172x load + trim (process)": [sys.executable, "-c", JSBSIM_TRIM],
    }
    if process:
        runs["ftv trim cruise, no server (process)"] = [*FTV, *TRIM]
    got: dict[str, list[float]] = {k: [] for k in runs}
    for argv in runs.values():  # once first: file caches
        wall(argv, scratch)
    before = loadavg()
    for _ in range(repeat):
        for name, argv in runs.items():
            got[name].append(wall(argv, scratch))
    after = loadavg()
    ref = statistics.median(got["JSBSim c172x load + trim (process)"])
    print(f"[wall, medians of {repeat}; /proc/loadavg {before} before, {after} after]")
    for name, ts in got.items():
        med = statistics.median(ts)
        print(f"  {name:44s} {1e3 * med:8.1f} ms   {med / ref:5.2f}x JSBSim's process")
    print("  (target: the client call <= 0.50x JSBSim's process)")


def _collected(text: str) -> int:
    m = re.search(r"Collected : (\d+)", text)
    if m is None:
        raise SystemExit(f"callgrind counted nothing:\n{text[-2000:]}")
    return int(m.group(1))


def count_process(argv: list[str], cwd: Path) -> int:
    """Instructions of one whole process under callgrind."""
    out = subprocess.run(["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", *argv],
                         cwd=cwd, env=ENV, capture_output=True, text=True)  # fmt: skip
    return _collected(out.stderr)


def _dumped(prefix: str) -> int:
    """The instructions of the last callgrind dump of a process (``summary:`` line)."""
    files = sorted(glob.glob(prefix + "*"), key=os.path.getmtime)
    for line in Path(files[-1]).read_text().splitlines():
        if line.startswith(("summary:", "totals:")):
            return int(line.split()[1])
    raise SystemExit(f"no summary in {files[-1]}")


def count_server(scratch: Path, requests: int) -> int:
    """Instructions the server spends per request: a server under callgrind, zeroed once
    it serves, dumped after ``requests`` client calls (the calls run natively)."""
    sock = scratch / "cg.sock"
    prefix = str(scratch / "server.cg")
    under = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={prefix}.%p"]
    with server(sock, under) as p:
        subprocess.run(["callgrind_control", "-z", str(p.pid)], capture_output=True, check=True)
        for _ in range(requests):
            subprocess.run([*FTV, *TRIM, "--server", str(sock)], env=ENV, check=True,
                           stdout=subprocess.DEVNULL)  # fmt: skip
        subprocess.run(["callgrind_control", "-d", str(p.pid)], capture_output=True, check=True)
        time.sleep(1.0)
        n = _dumped(prefix)
    return n // requests


def instructions(sock: Path, scratch: Path, requests: int, process: bool) -> None:
    client = count_process([*FTV, *TRIM, "--server", str(sock)], scratch)
    bare = count_process([sys.executable, "-c", "pass"], scratch)
    jsb = count_process([sys.executable, "-c", JSBSIM_TRIM], scratch)
    per = count_server(scratch, requests)
    print(f"[instructions, callgrind; the server's per request over {requests} requests]")
    print(f"  client process                 {client / 1e6:8.1f} M   (the interpreter "
          f"alone, python -c pass: {bare / 1e6:.1f} M)")  # fmt: skip
    print(f"  server, per request            {per / 1e6:8.1f} M")
    print(f"  client + server                {(client + per) / 1e6:8.1f} M   "
          f"{(client + per) / jsb:5.2f}x JSBSim's process")  # fmt: skip
    if process:
        alone = count_process([*FTV, *TRIM], scratch)
        print(f"  ftv trim, no server (process)  {alone / 1e6:8.1f} M   "
              f"{alone / jsb:5.2f}x JSBSim's process")  # fmt: skip
    print(f"  JSBSim c172x load + trim       {jsb / 1e6:8.1f} M")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9, help="wall runs of each process (medians)")
    ap.add_argument("--requests", type=int, default=5, help="server requests counted")
    ap.add_argument("--no-callgrind", action="store_true")
    ap.add_argument("--no-process", action="store_true", help="leave out ftv trim, no server")
    a = ap.parse_args()
    try:
        import jsbsim  # noqa: F401
    except ImportError:
        print("jsbsim is not installed (pip install -e '.[bench]'); nothing measured")
        return
    with tempfile.TemporaryDirectory(prefix="bench_serve_") as tmp:  # JSBout*.csv too
        scratch = Path(tmp)
        os.chmod(scratch, 0o700)
        with server(scratch / "trim.sock"):
            walls(scratch / "trim.sock", scratch, a.repeat, not a.no_process)
            if not a.no_callgrind and shutil.which("valgrind"):
                instructions(scratch / "trim.sock", scratch, a.requests, not a.no_process)
            elif not a.no_callgrind:
                print("valgrind is not installed (Debian: apt-get install valgrind)")


if __name__ == "__main__":
    main()
