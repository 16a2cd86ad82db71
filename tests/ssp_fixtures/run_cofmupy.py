"""Run a cofmupy configuration (written by ftv.master.cofmupy) and print the last values.

Run as a subprocess by tests/test_ssp_engines.py, with the Python of the separate cofmupy
venv (``cofmupy_env.py``: cofmupy 1.0.0, FMPy 0.3.20, no ftv)::

    python run_cofmupy.py CONFIG.json STEPS STEP_SIZE_S INSTANCE.VAR [INSTANCE.VAR ...]

``Coordinator.start(CONFIG)`` (no fixed-point initialisation), then STEPS calls of
``do_step(STEP_SIZE_S)``. Prints ``{"time": t, "values": {"instance.var": value},
"sequence_order": [[fmu, ...], ...], "versions": {...}}``: the values after the last step.
"""

import json
import os
import sys
from importlib.metadata import version


def main() -> None:
    # cofmupy prints to standard output: that goes to standard error, so that standard
    # output carries the JSON alone
    sys.stdout.flush()
    json_out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    config, steps, step = sys.argv[1], int(sys.argv[2]), float(sys.argv[3])
    names = sys.argv[4:]
    from cofmupy import Coordinator

    coordinator = Coordinator()
    coordinator.start(config)
    for _ in range(steps):
        coordinator.do_step(step)
    values = {n: float(coordinator.get_variable(tuple(n.split(".", 1)))[0]) for n in names}
    out = {
        "time": coordinator.master.current_time,
        "values": values,
        "sequence_order": coordinator.graph_engine.sequence_order,
        "versions": {p: version(p) for p in ("cofmupy", "fmpy", "numpy", "scipy")},
    }
    sys.stdout.flush()
    json_out.write(json.dumps(out) + "\n")
    json_out.flush()


if __name__ == "__main__":
    main()
