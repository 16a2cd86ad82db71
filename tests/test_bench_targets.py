"""bench/bench_targets.py prints what it measured, and its ratios are the quotients of the
figures it prints beside them (its cheapest section, a tiny workload, no valgrind); the
study specs it runs are the sweeps it says, as the study's own spec loader counts them.

No time is asserted (benchmarks assert nothing; tests never assert on time): only that
each printed ratio is the printed figure over the printed reference.
"""

from __future__ import annotations

import importlib.util
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "bench" / "bench_targets.py"
#: a row: "<what> FIGURE UNIT ref REFERENCE UNIT (what) ratio R x target ..."
ROW = re.compile(
    r"^  (?P<what>.+?)\s+(?P<fig>\S+) (?P<unit>\S+)\s+ref\s+(?P<ref>\S+) (?P=unit)\s+"
    r"\((?P<ref_what>[^)]*)\)\s+ratio\s+(?P<ratio>\S+)x\s+target (?P<target>.*)$"
)
#: each printed number has 4 significant digits (%.4g): a relative rounding of at most
#: 5e-4 each, so the quotient of the printed figures is the printed ratio to 1.5e-3
PRINTED_RTOL = 1.5e-3


def _bench_module():
    spec = importlib.util.spec_from_file_location("bench_targets", BENCH)
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCH.parent))
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.path.remove(str(BENCH.parent))
    return mod


def test_rhs_ratio_is_the_quotient_of_the_printed_figures():
    p = subprocess.run(
        [sys.executable, str(BENCH), "--only", "rhs", "--no-count", "--repeat", "1",
         "--rhs-calls", "50"],
        capture_output=True, text=True, timeout=300, cwd=ROOT,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    rows = [m for line in p.stdout.splitlines() if (m := ROW.match(line))]
    assert len(rows) == 1, p.stdout  # one tree, times only: one row, no instruction row
    r = rows[0]
    fig, ref, ratio = float(r["fig"]), float(r["ref"]), float(r["ratio"])
    assert r["unit"] == "us" and "plain-float 6-DOF" in r["ref_what"]
    assert "<= 30 us" in r["target"] and "load " in r["target"]  # the load average beside it
    assert math.isfinite(fig) and fig > 0 and math.isfinite(ref) and ref > 0
    assert ratio == pytest.approx(fig / ref, rel=PRINTED_RTOL)
    assert "instructions" not in p.stdout


@pytest.mark.parametrize(("which", "points"), [("cruise", 400), ("turn", 400)])
def test_the_study_specs_are_the_sweeps_the_bench_names(tmp_path, which, points):
    # counted by the study's own loader (not by the bench), the copy flying a given tree's
    # archive and the 1-point baseline of the "inside the points" figure
    from ftv.study import load_spec

    bt = _bench_module()
    assert len(load_spec(bt.STUDY_SPECS[which]).points) == points

    class Scratch:
        def fresh(self, name):
            d = tmp_path / name
            d.mkdir(exist_ok=True)
            return d

    tree = bt.Tree(ROOT, "here", ssp=bt.own_ssp())
    copy = bt.study_spec(Scratch(), tree, which)
    spec = load_spec(copy)
    assert len(spec.points) == points
    assert f'ssp = "{tree.ssp.as_posix()}"' in copy.read_text() and tree.ssp.is_file()
    if which == "cruise":
        one = load_spec(bt.study_spec(Scratch(), tree, which, one_point=True))
        assert len(one.points) == 1
