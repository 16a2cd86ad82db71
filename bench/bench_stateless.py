"""Benchmark: what skipping the declared-stateless FMUs in the error estimate's re-take
(``ftv.master.stepping.Run.skip_stateless``) saves, in instructions counted by valgrind's
callgrind, per simulated second of ``ftv simulate`` with the CSV written.

    python bench/bench_stateless.py [--ssp ssp/CTAT.ssp]

Each process is ``ftv simulate SSP --step 0.01 --out F.csv`` under callgrind with
``Run.skip_stateless`` set (True: the skip; False: the old path, the reference); the cost
of a simulated second is the count of a 120-step process less that of a 20-step one
(load and start cancel). Rows: without the estimate (``--no-error-estimate``: no re-take,
the skip changes nothing), with it on the old path and with the skip, from the trim and
kicked in pitch rate (``--set airframe.q_0=0.0349``); ratios against the rows of this run.
/proc/loadavg is printed beside them (it does not move the counts); nothing is asserted
(bench/ convention). Needs valgrind.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: the command line with ``Run.skip_stateless`` from argv[1] ("1" or "0")
WRAPPER = (
    "import sys\nfrom ftv.master import stepping\n"
    "stepping.Run.skip_stateless = sys.argv[1] == '1'\n"
    "from ftv.cli import main\nsys.exit(main(sys.argv[2:]))\n"
)
KICK = ["--set", "airframe.q_0=0.0349"]
ROWS = {  # name: (skip, extra arguments)
    "no estimate": ("1", ["--no-error-estimate"]),
    "estimate, old path": ("0", []),
    "estimate, skip": ("1", []),
    "kicked, estimate, old path": ("0", KICK),
    "kicked, estimate, skip": ("1", KICK),
}


def count(tmp: Path, ssp: str, skip: str, extra: list[str], steps: int) -> int:
    """The callgrind instruction count of one ``ftv simulate`` process of ``steps`` steps."""
    tag = f"{skip}_{abs(hash(tuple(extra)))}_{steps}"
    out = tmp / f"{tag}.cg"
    cmd = ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
           str(tmp / "run.py"), skip, "simulate", ssp, "--stop-time", f"{steps / 100:g}",
           "--step", "0.01", "--out", str(tmp / f"{tag}.csv"), *extra]  # fmt: skip
    subprocess.run(cmd, cwd=ROOT, check=True, capture_output=True)
    text = out.read_text(errors="replace")
    return int(re.search(r"^(?:summary|totals): (\d+)", text, re.M).group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ssp", default="ssp/CTAT.ssp")
    args = ap.parse_args()
    print(f"loadavg before: {Path('/proc/loadavg').read_text().strip()}")
    with tempfile.TemporaryDirectory(prefix="bench_stateless_") as d:
        tmp = Path(d)
        (tmp / "run.py").write_text(WRAPPER)
        jobs = [(name, n) for name in ROWS for n in (20, 120)]
        with ThreadPoolExecutor(2) as pool:
            counts = dict(zip(jobs, pool.map(
                lambda j: count(tmp, args.ssp, *ROWS[j[0]], j[1]), jobs)))  # fmt: skip
    per_s = {name: (counts[name, 120] - counts[name, 20]) / 1e6 for name in ROWS}
    base = per_s["no estimate"]
    for name, m in per_s.items():
        old = per_s.get(name.replace("skip", "old path"), m)
        print(f"{name:28s} {m:8.1f} M instructions per simulated second, x{m / base:.2f} "
              f"of no estimate, x{m / old:.3f} of the old path")  # fmt: skip
    print(f"loadavg after: {Path('/proc/loadavg').read_text().strip()}")


if __name__ == "__main__":
    main()
