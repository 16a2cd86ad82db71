"""Run a list of flights in one SSP engine, in one process, and print the results as JSON.

Run as a subprocess by tests/test_ssp_variants.py (a crash of an engine fails one test,
not pytest; one process per engine for the whole matrix, so its start is paid once)::

    python run_engine_matrix.py ENGINE JOBS.json

ENGINE is ``libcosim``, ``ecos``, ``fmpy.ssp`` or ``cofmupy`` (this script then runs in
the cofmupy venv: no ftv there). JOBS.json is a list of ``{"id", "path", "steps",
"step", "names", "set", "parameter_set"}``: ``path`` an .ssp archive (a cofmupy
configuration for cofmupy), ``names`` the ``instance.variable`` values to return after
the last step, ``set`` ``{"instance.variable": value}`` set the way the engine allows
(libcosim: ``real_initial_value``; Ecos: ``set_real`` before ``init``; fmpy.ssp: in the
parameter set it is given; cofmupy: already in the configuration's ``initialization``),
``parameter_set`` the set name Ecos applies. Prints ``{id: {"time", "values"}}`` (or
``{"error"}`` for a job the engine refused).
"""

import json
import os
import sys
from pathlib import Path


def libcosim(job: dict) -> dict:
    from libcosimpy._internal import get_last_error_message
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    try:
        ex = CosimExecution.from_ssp_file(job["path"], step_size=int(round(job["step"] * 1e9)))
    except AssertionError:
        msg = f"libcosim cannot load {job['path']}: {get_last_error_message()}"
        raise RuntimeError(msg) from None
    index = {i.name.decode(): i.index for i in ex.slave_infos()}
    refs = {
        (inst, v.name.decode()): v.reference
        for inst, i in index.items()
        for v in ex.slave_variables(i)
    }
    for key, value in job["set"].items():
        inst, var = key.split(".", 1)
        ex.real_initial_value(index[inst], refs[inst, var], float(value))
    observer = CosimObserver.create_last_value()
    ex.add_observer(observer)
    if not ex.step(job["steps"]):
        raise RuntimeError(f"libcosim: step failed: {get_last_error_message()}")
    values = {}
    for n in job["names"]:
        inst, var = n.split(".", 1)
        values[n] = observer.last_real_values(index[inst], [refs[inst, var]])[0]
    return {"time": ex.status().current_time * 1e-9, "values": values}


def ecos(job: dict) -> dict:
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("warn")
    with EcosSimulation(ssp_path=job["path"], step_size=job["step"]) as sim:
        for key, value in job["set"].items():
            sim.set_real(key.replace(".", "::", 1), float(value))
        if not sim.init(parameter_set=job["parameter_set"]):
            raise RuntimeError(f"Ecos: init failed: {EcosLib.get_last_error()}")
        t = sim.step(job["steps"])
        values = {n: sim.get_real(n.replace(".", "::", 1)) for n in job["names"]}
        sim.terminate()
    return {"time": t, "values": values}


def fmpy_ssp(job: dict) -> dict:
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import Parameter

    sys.path.insert(0, str(Path(__file__).parent))
    from run_fmpy_ssp import parameter_set

    pset = parameter_set(job["path"])
    given = {p.name: p for p in pset.parameters}
    for key, value in job["set"].items():
        given[key] = Parameter(name=key, type="Real", value=float(value))
    pset.parameters = list(given.values())
    # fmpy steps while time < stop_time, adding the step up: half a step short of STEPS
    stop = (job["steps"] - 0.5) * job["step"]
    res = simulate_ssp(job["path"], stop_time=stop, step_size=job["step"], parameter_set=pset)
    return {"time": len(res) * job["step"], "values": {n: float(res[-1][n]) for n in job["names"]}}


def cofmupy(job: dict) -> dict:
    from cofmupy import Coordinator

    coordinator = Coordinator()
    coordinator.start(job["path"])
    for _ in range(job["steps"]):
        coordinator.do_step(job["step"])
    values = {n: float(coordinator.get_variable(tuple(n.split(".", 1)))[0]) for n in job["names"]}
    return {
        "time": coordinator.master.current_time,
        "values": values,
        "sequence_order": coordinator.graph_engine.sequence_order,
    }


ENGINES = {"libcosim": libcosim, "ecos": ecos, "fmpy.ssp": fmpy_ssp, "cofmupy": cofmupy}


def main() -> None:
    # what an engine or an FMU prints goes to standard error: standard output is the JSON
    sys.stdout.flush()
    json_out = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    run = ENGINES[sys.argv[1]]
    jobs = json.loads(Path(sys.argv[2]).read_text(encoding="utf-8"))
    out = {}
    for job in jobs:
        try:
            out[job["id"]] = run(job)
        except Exception as exc:  # the engine refused this job: said, the others still run
            out[job["id"]] = {"error": f"{type(exc).__name__}: {exc}"}
    json_out.write(json.dumps(out) + "\n")
    json_out.flush()


if __name__ == "__main__":
    main()
