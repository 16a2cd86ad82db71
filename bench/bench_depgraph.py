"""Benchmark: the propagation order from the graph per variable (issue 30) against the
graph per component, in instructions per simulated second (valgrind callgrind).

    python bench/bench_depgraph.py [--ssp ssp/CTAT.ssp] [--variant default] [--steps 200]

The default system at 10 ms from its trimmed start, every output recorded, the
coupling-error estimate on (``ftv simulate``'s defaults), undisturbed and with a
pitch-rate kick (``airframe.q_0 = 0.0349``). Each workload runs in its own process under
callgrind; a simulated second costs the count of the process that flew ``--steps`` steps
less that of the process that only loaded and initialised, over the simulated time. The
graph per component (every feed-through output of a component on every input: the
engine / bleed-penalty loop, iterated) is the reference, measured in the same run; the
loop solves and iterations per step are the run's own summary. Needs valgrind; nothing is
asserted (bench/ convention).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

WORKLOAD = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, sys.argv[5])
    from ftv.master.graph import mode_orders
    from ftv.master.system import CoSimSystem
    ssp, variant, by, steps, kick = sys.argv[1:5] + sys.argv[6:7]
    steps = int(steps)
    pars = {"airframe.q_0": 0.0349} if kick == "1" else {}
    s = CoSimSystem(ssp, variant, parameters=pars)
    s._orders = mode_orders(s.components, by=by)
    s._use("step")
    s.initialize(stop_time=15.0)
    s.exit_initialization()
    loops = {}
    if steps:
        loops = s.simulate(steps * 0.01, 0.01, progress=False, initialized=True)["loops"]
    s.close()
    print(json.dumps(loops))
    """
)


def _count(script: Path, args: list[str]) -> tuple[int, dict]:
    """(instructions of the process, the loop summary it printed)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "cg.out"
        proc = subprocess.run(
            ["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable,
             str(script), *args],
            capture_output=True, text=True, check=True,
        )  # fmt: skip
        text = out.read_text()
    m = re.search(r"^(?:summary|totals):\s*(\d+)", text, re.M)
    return int(m.group(1)), json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ssp", default=str(ROOT / "ssp" / "CTAT.ssp"))
    ap.add_argument("--variant", default="default")
    ap.add_argument("--steps", type=int, default=200)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "workload.py"
        script.write_text(WORKLOAD)
        per_s: dict[tuple[str, str], float] = {}
        for kick in ("0", "1"):
            for by in ("component", "variable"):
                run = [args.ssp, args.variant, by]
                base, _ = _count(script, [*run, "0", str(ROOT), kick])
                total, loops = _count(script, [*run, str(args.steps), str(ROOT), kick])
                per_s[(kick, by)] = (total - base) / (args.steps * 0.01)
                solves = loops.get("solves", 0)
                flight = "kick" if kick == "1" else "trim"
                print(f"{flight} {by:9s}: {per_s[(kick, by)] / 1e6:8.1f} M "
                      f"instructions per simulated second; loop solves {solves} in "
                      f"{args.steps} steps, {loops.get('iterations_mean', 0.0):.2f} "
                      "iterations each")  # fmt: skip
            ratio = per_s[(kick, "variable")] / per_s[(kick, "component")]
            print(f"  variable / component: {ratio:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
