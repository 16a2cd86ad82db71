"""Per-FMU cost of instantiation and of one co-simulation step, through fmpy.

    python bench/bench_fmu_step.py [FMU ...] [--steps N] [--repeat R]

For each FMU (default: fmus/*.fmu) prints

* instantiate: fmi2Instantiate + setupExperiment + enter/exit initialization mode, in ms
  (the first instance in the process also imports the vendored core: shown separately);
* step: µs per fmi2DoStep alone;
* set+step+get: µs per communication step as a master does it: fmi2SetReal of every
  Real input (at its start value), fmi2DoStep, fmi2GetReal of every Real output.

Times are the best of ``--repeat`` runs of ``--steps`` steps, timed in chunks of 100
steps that each start from the initial state (fmi2SetFMUstate, not timed), so that an
open-loop component stays near its start point. Nothing is asserted.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parent.parent
CHUNK = 100  # steps timed from the initial state before it is restored


def _instance(md, unzipdir: str, name: str) -> tuple[FMU2Slave, float]:
    t0 = time.perf_counter()
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, time.perf_counter() - t0


def bench(path: Path, steps: int, repeat: int) -> dict[str, float]:
    md = read_model_description(path)
    unzipdir = extract(path)
    try:
        inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        outputs = [
            v.valueReference
            for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"
        ]
        in_vr = [v.valueReference for v in inputs]
        in_val = [float(v.start) for v in inputs]
        dt = float(md.defaultExperiment.stepSize) if md.defaultExperiment else 1e-2
        dt = dt or 1e-2

        fmu, first = _instance(md, unzipdir, "bench0")
        fmu.terminate()
        fmu.freeInstance()
        inst = []
        for i in range(max(3, repeat)):
            fmu, t = _instance(md, unzipdir, f"bench{i + 1}")
            inst.append(t)
            fmu.terminate()
            fmu.freeInstance()

        fmu, _ = _instance(md, unzipdir, "bench-steps")
        # time in chunks that each start from the initial state (restoring it is not
        # timed), so that an open-loop component stays near its start point
        can_restore = bool(md.coSimulation.canGetAndSetFMUstate)
        state0 = fmu.getFMUstate() if can_restore else None
        chunk = min(steps, CHUNK)

        def timed(cycle: bool) -> float:
            total, done, t_sim = 0.0, 0, 0.0
            while done < steps:
                n = min(chunk, steps - done)
                if can_restore:
                    fmu.setFMUstate(state0)
                    t_sim = 0.0
                t0 = time.perf_counter()
                for _ in range(n):
                    if cycle and in_vr:
                        fmu.setReal(in_vr, in_val)
                    fmu.doStep(t_sim, dt)
                    t_sim += dt
                    if cycle and outputs:
                        fmu.getReal(outputs)
                total += time.perf_counter() - t0
                done += n
            return total / steps

        best_step = min(timed(False) for _ in range(repeat))
        best_cycle = min(timed(True) for _ in range(repeat))
        if can_restore:
            fmu.freeFMUstate(state0)
        fmu.terminate()
        fmu.freeInstance()
        return {
            "first_ms": first * 1e3,
            "inst_ms": min(inst) * 1e3,
            "step_us": best_step * 1e6,
            "cycle_us": best_cycle * 1e6,
            "n_in": len(in_vr),
            "n_out": len(outputs),
        }
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("fmus", nargs="*", type=Path, help="FMU files (default: fmus/*.fmu)")
    p.add_argument("--steps", type=int, default=2000, help="steps per timed run")
    p.add_argument("--repeat", type=int, default=3, help="timed runs (best is reported)")
    args = p.parse_args(argv)
    paths = args.fmus or sorted((ROOT / "fmus").glob("*.fmu"))
    if not paths:
        print("no FMUs given and none in fmus/ (run build_fmus.py first)", file=sys.stderr)
        return 1
    # a private staging cache, so that the first-instance time includes the copy
    cache = tempfile.mkdtemp(prefix="ftv_bench_cache_")
    os.environ.setdefault("FTV_FMU_CACHE", cache)
    header = (
        f"{'FMU':28s} {'in':>3s} {'out':>3s} {'1st inst':>9s} {'instantiate':>11s} "
        f"{'doStep':>9s} {'set+step+get':>12s}"
    )
    print(header)
    print(f"{'':28s} {'':>3s} {'':>3s} {'ms':>9s} {'ms':>11s} {'µs':>9s} {'µs':>12s}")
    try:
        for path in paths:
            if not path.is_file():
                print(f"{path}: no such FMU", file=sys.stderr)
                return 1
            try:
                r = bench(path, args.steps, args.repeat)
            except Exception as exc:  # report, go on with the next FMU
                print(f"{path.stem:28s} failed: {type(exc).__name__}: {exc}")
                continue
            print(
                f"{path.stem:28s} {r['n_in']:3d} {r['n_out']:3d} {r['first_ms']:9.1f} "
                f"{r['inst_ms']:11.2f} {r['step_us']:9.1f} {r['cycle_us']:12.1f}"
            )
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
