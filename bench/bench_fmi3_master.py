"""Benchmark: the master's FMI 3.0 path (ftv/master/adapter3.py) and what adding it cost
the FMI 2.0 one, in instructions counted by valgrind's callgrind, per simulated second of
``ftv simulate`` with the CSV written.

    python bench/bench_fmi3_master.py [--before main] [--ssp ssp/CTAT.ssp]
                                      [--ssp3 ssp/CTAT-fmi3.ssp]

Each process is ``ftv simulate SSP --step 0.01 --out F.csv`` under callgrind, kicked in
pitch rate (``--set airframe.q_0=0.0349``, the estimate on); the cost of a simulated
second is the count of a 120-step process less that of a 20-step one (load and start
cancel). Rows: the FMI 2.0 system with the master of git ref ``--before`` (this tree's
``ftv/`` with ``ftv/master/`` of that ref, in a temporary folder first on PYTHONPATH: the
reference; only the master differs), the same with this tree's master, and the FMI 3.0
system (``--ssp3``, if it is there) with this tree's master; ratios against the reference
measured in this run. /proc/loadavg is printed
beside them (it does not move the counts); nothing is asserted (bench/ convention).
Needs valgrind and git.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tarfile
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
KICK = ["--set", "airframe.q_0=0.0349"]
#: the command line, run by the interpreter (the package has no __main__)
CLI = "import sys; from ftv.cli import main; sys.exit(main(sys.argv[1:]))"


def count(tmp: Path, tag: str, ssp: str, steps: int, pythonpath: str | None) -> int:
    """The callgrind instruction count of one ``ftv simulate`` process of ``steps`` steps."""
    out = tmp / f"{tag}_{steps}.cg"
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
           "-c", CLI, "simulate", ssp, "--stop-time", f"{steps / 100:g}", "--step", "0.01",
           "--out", str(tmp / f"{tag}_{steps}.csv"), *KICK]  # fmt: skip
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True, env=env)
    text = out.read_text(errors="replace")
    return int(re.search(r"^(?:summary|totals): (\d+)", text, re.M).group(1))


def extract(ref: str, dest: Path) -> Path:
    """This tree's ``ftv/`` with ``ftv/master/`` of git ref ``ref``, in ``dest`` (only the
    master differs from this tree's)."""
    shutil.copytree(ROOT / "ftv", dest / "ftv", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.rmtree(dest / "ftv" / "master")
    archive = dest / "master.tar"
    with open(archive, "wb") as fh:
        subprocess.run(["git", "archive", ref, "ftv/master"], cwd=ROOT, check=True, stdout=fh)
    with tarfile.open(archive) as tf:
        tf.extractall(dest, filter="data")
    return dest


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--before", default="main", help="git ref of the reference master")
    ap.add_argument("--ssp", default="ssp/CTAT.ssp")
    ap.add_argument("--ssp3", default="ssp/CTAT-fmi3.ssp")
    args = ap.parse_args()
    print(f"loadavg before: {Path('/proc/loadavg').read_text().strip()}")
    with tempfile.TemporaryDirectory(prefix="bench_fmi3_") as d:
        tmp = Path(d)
        old = extract(args.before, tmp / "before")
        rows = {f"FMI 2.0, master of {args.before}": (args.ssp, str(old)),
                "FMI 2.0, this master": (args.ssp, None)}  # fmt: skip
        if (ROOT / args.ssp3).is_file():
            rows["FMI 3.0, this master"] = (args.ssp3, None)
        jobs = [(name, n) for name in rows for n in (20, 120)]
        with ThreadPoolExecutor(2) as pool:
            counts = dict(zip(jobs, pool.map(
                lambda j: count(tmp, f"r{list(rows).index(j[0])}", rows[j[0]][0], j[1],
                                rows[j[0]][1]), jobs)))  # fmt: skip
    per_s = {name: (counts[name, 120] - counts[name, 20]) / 1e6 for name in rows}
    loads = {name: counts[name, 20] / 1e6 for name in rows}
    base = next(iter(per_s.values()))
    for name, m in per_s.items():
        print(f"{name:30s} {m:8.1f} M instructions per simulated second (x{m / base:.4f}), "
              f"20-step process {loads[name]:8.1f} M")  # fmt: skip
    print(f"loadavg after: {Path('/proc/loadavg').read_text().strip()}")


if __name__ == "__main__":
    main()
