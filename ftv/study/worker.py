"""What runs on a worker: points of one group on one loaded system, reused.

A worker process keeps the systems it loaded (one per group: SSP, variant, parameter
overrides, swaps) in a small LRU cache, so the FMUs are instantiated once per worker and
group, not per point. A system is checked out by one thread at a time (Dask workers may
run several threads). After a point where a component refused an evaluation (an FMU in
its error state) the system is reset, so every point starts from the same state and
identical inputs give identical rows wherever and in whatever order they run.

Testing aid: ``FTV_STUDY_POINT_DELAY_S`` (seconds) slows every point down, so that a
test can interrupt a study or kill a worker in the middle of it.
"""

from __future__ import annotations

import io
import math
import os
import threading
import time
from collections import OrderedDict

from .capture import capture, error_text, log_text, worker_name
from .columns import LIN_CONTROLS, LIN_STATES, MIN_AIR_COLUMNS, report_outputs

_LOCK = threading.Lock()
_IDLE: OrderedDict[str, list] = OrderedDict()  # group key -> idle systems (LRU order)
_LOADED: list = []  # every open system (closed at teardown)
_PLUGIN = [False]  # the worker plugin is set up in this process
MAX_IDLE = int(os.environ.get("FTV_STUDY_MAX_SYSTEMS", "4"))


def _open(group: dict):
    from ..master.system import CoSimSystem

    system = CoSimSystem(
        group["ssp"],
        group["variant"],
        parameters=group["parameters"],
        swaps=group["swaps"],
        step_timeout=group.get("step_timeout"),
    )
    with _LOCK:
        _LOADED.append(system)
    return system


def _checkout(key: str, group: dict):
    """A system of ``group`` and the seconds its load took (None: taken from the cache)."""
    with _LOCK:
        idle = _IDLE.get(key)
        if idle:
            _IDLE.move_to_end(key)
            return idle.pop(), None
    t0 = time.perf_counter()
    system = _open(group)
    return system, time.perf_counter() - t0


def _checkin(key: str, system) -> None:
    evict = []
    with _LOCK:
        _IDLE.setdefault(key, []).append(system)
        _IDLE.move_to_end(key)
        while sum(len(v) for v in _IDLE.values()) > MAX_IDLE:
            old_key, lst = next(iter(_IDLE.items()))
            evict.append(lst.pop(0))
            if not lst:
                del _IDLE[old_key]
    for s in evict:
        _discard(s)


def _discard(system) -> None:
    with _LOCK:
        if system in _LOADED:
            _LOADED.remove(system)
    try:
        system.close()
    except Exception:  # noqa: BLE001 - best effort
        pass


def close_all() -> None:
    """Close every cached system (worker teardown, end of an in-process run)."""
    with _LOCK:
        systems = list(_LOADED)
        _LOADED.clear()
        _IDLE.clear()
    for s in systems:
        try:
            s.close()
        except Exception:  # noqa: BLE001
            pass


def cached_groups() -> list[str]:
    with _LOCK:
        return list(_IDLE)


class SystemInitError(RuntimeError):
    """The system of a group cannot be initialized (every point of the group fails)."""


_BROKEN: dict[tuple, dict] = {}  # (group, file times) -> the row of its points


def _thrust_margin(plant, res, rep) -> dict:
    lim = plant.limits()
    hi = lim.get("throttle_L", (0.0, 1.0))[1]
    c = dict(res.controls)
    c["throttle_L"] = c["throttle_R"] = hi
    out = plant.evaluate(res.state, c).outputs
    avail = [out.get("thrust_L_N", math.nan), out.get("thrust_R_N", math.nan)]
    need = rep["thrust_N"]
    margins = [a - n for a, n in zip(avail, need, strict=True)]
    i = min(range(2), key=lambda k: margins[k])
    return {
        "thrust_available [N]": avail[i],
        "thrust_margin [N]": margins[i],
        "thrust_margin_pct [%]": 100.0 * margins[i] / avail[i] if avail[i] else math.nan,
    }


def _linearise(plant, res, matrices: bool) -> dict:
    """A, B of the rigid-body states (u v w p q r phi theta) and the five controls at the
    trim, by central differences on the plant (engines at their steady state)."""
    import numpy as np

    from ..trim.plant import CONTROL_NAMES

    n = len(LIN_STATES)
    x0 = list(res.state)
    u0 = {k: res.controls[k] for k in CONTROL_NAMES}
    lim = plant.limits()

    def f(x, u):
        return np.array(plant.evaluate(x, u).xdot[:n])

    A = np.empty((n, n))
    for j in range(n):
        h = 1e-6 * max(1.0, abs(x0[j]))
        xp, xm = list(x0), list(x0)
        xp[j] += h
        xm[j] -= h
        A[:, j] = (f(xp, u0) - f(xm, u0)) / (2 * h)
    B = np.empty((n, len(LIN_CONTROLS)))
    for j, name in enumerate(LIN_CONTROLS):
        lo, hi = lim.get(name, (-math.inf, math.inf))
        h = 1e-6
        up, um = dict(u0), dict(u0)
        up[name] = min(u0[name] + h, hi)
        um[name] = max(u0[name] - h, lo)
        B[:, j] = (f(x0, up) - f(x0, um)) / (up[name] - um[name])
    eig = np.linalg.eigvals(A)
    eig = sorted((complex(e) for e in eig), key=lambda e: (e.real, e.imag))
    out: dict[str, object] = {}
    for k, e in enumerate(eig, start=1):
        out[f"eig{k}_re [1/s]"] = e.real
        out[f"eig{k}_im [rad/s]"] = e.imag
    mx = max(e.real for e in eig)
    out["max_eig_re [1/s]"] = mx
    out["stable"] = bool(mx < 0.0)
    if matrices:
        for i, si in enumerate(LIN_STATES):
            for j, sj in enumerate(LIN_STATES):
                out[f"A.d{si}.{sj} [SI]"] = float(A[i, j])
            for j, cj in enumerate(LIN_CONTROLS):
                out[f"B.d{si}.{cj} [SI]"] = float(B[i, j])
    return out


def _check_flight(session, res, cfg: dict) -> dict:
    from ..trim import api
    from .columns import CONTROL_COLUMNS, DISPLAY_UNIT

    run = {k: cfg[k] for k in ("tolerance", "loops") if k in cfg}
    sim = api.check_flight(
        session, res, cfg["duration"], cfg["step"], record=cfg["record"], progress=False, **run
    )
    rows, names = sim["rows"], sim["names"]
    out = {}
    for k, name in enumerate(names):
        unit = cfg["units"][name]
        shown, factor = DISPLAY_UNIT.get(unit, (unit, 1.0))
        series = [r[k + 1] for r in rows]
        out[f"check.{name}.final [{shown}]"] = series[-1] * factor
        out[f"check.{name}.maxdev [{shown}]"] = max(abs(v - series[0]) for v in series) * factor
    if "tolerance" in cfg:  # the step-size control's figures (CONTROL_COLUMNS)
        for col in CONTROL_COLUMNS:
            out[col.header] = sim[col.name.split(".", 1)[1]]
    return out


#: why a study's trim reports no secondary-jet figure (``TrimResult.jet_data``)
_NO_JET = "a study records no secondary-jet figure (its tables have no column for it)"


def run_point(system, point: dict, analyses: dict) -> tuple[dict, bool]:
    """Trim one point (and what else the study asks) on ``system``.

    Returns (outputs keyed by column header, whether the system must be reset)."""
    from ..trim import api
    from ..trim.session import session_for

    t0, c0 = time.perf_counter(), time.thread_time()
    out: dict[str, object] = {"status": "error", "error": ""}
    dirty = False
    errors0 = None  # the session's count of refused plant evaluations before the point
    session = session_for(system)
    log = io.StringIO()  # fmpy prints the FMUs' log messages: keep them with the row
    init_error = None
    try:
        try:
            with capture(log):
                plant = session.plant
        except Exception as exc:  # noqa: BLE001 - the system does not initialize
            raise SystemInitError(f"the system does not initialize: {error_text(exc)}") from None
        errors0 = session.plant_errors
        kw = {"V": point["speed"], "h": point.get("altitude", 0.0)}
        for name, arg in (("gamma", "gamma"), ("bank", "bank"), ("pitch_rate", "pitch_rate")):
            if point.get(name) is not None:
                kw[arg] = point[name]
        if point.get("throttle") is not None:
            kw["throttle"] = point["throttle"]
        with capture(log):
            if analyses.get("minimize"):
                m = api.trim_min_air(session, point["phase"], kw.pop("V"), analyses["minimize"],
                                     **kw)  # fmt: skip
                res, rep = m.result, api.report_min_air(m)
            else:
                res = session.trim_phase(point["phase"], **kw)
                # the tables have no secondary-jet column: its figure (~1/3 of a plant
                # evaluation a point, the engine cycle again) is not worked out
                res.jet_data = _NO_JET
                rep = api.report(res)
        out.update(report_outputs(rep))
        for key, col in MIN_AIR_COLUMNS if analyses.get("minimize") else ():
            v = rep[key]
            out[col.header] = "; ".join(v) if isinstance(v, list) else v
        out["status"] = "ok" if rep["feasible"] else "infeasible"
        if rep["feasible"]:
            with capture(log):
                if analyses.get("thrust_margin", True):
                    out.update(_thrust_margin(plant, res, rep))
                if analyses.get("linearise") is not None:
                    out.update(_linearise(plant, res, analyses["linearise"]["matrices"]))
                if analyses.get("check_flight") is not None:
                    dirty = True  # the system stepped; the next trim resets it anyway
                    out.update(_check_flight(session, res, analyses["check_flight"]))
    except SystemInitError as exc:
        out["status"] = "error"
        out["error"] = init_error = str(exc)
        dirty = True
    except Exception as exc:  # noqa: BLE001 - a failed point is a row with its reason
        out["status"] = "error"
        out["error"] = error_text(exc)
        dirty = True
    out["fmu_log"] = log_text(log.getvalue())
    if init_error is not None:  # the same row for every point of the group
        out = {"status": "error", "error": init_error, "fmu_log": out["fmu_log"]}
        out["init_error"] = True
    if errors0 is not None:
        errors = session.plant_errors - errors0
        out["plant_errors [1]"] = errors
        dirty = dirty or errors > 0
    delay = float(os.environ.get("FTV_STUDY_POINT_DELAY_S", "0") or 0)
    if delay > 0:
        time.sleep(delay)
    out["wall [s]"] = time.perf_counter() - t0
    out["cpu [s]"] = time.thread_time() - c0
    return out, dirty


def _forget_warm_start(system) -> None:
    """The next trim starts cold (the system's ``TrimSession`` keeps the last feasible trim
    of each form as a warm start): a chunk's results then depend on the chunk alone, not on
    what the worker ran before it."""
    from ..trim.session import session_for

    session_for(system).clear_warm_starts()


def _reset(system) -> None:
    """fmi2Reset the system and start its trims again (new plant, no warm starts)."""
    from ..trim.session import session_for

    session_for(system).reset()


def stop_event_check(name: str, every_s: float = 0.25):
    """``should_stop()`` of a chunk on a Dask worker: whether the Dask Event ``name`` (the
    runner's "stop after the current point") is set, asked of the scheduler at most every
    ``every_s`` seconds (a point costs tens of ms; a round trip ~1 ms)."""
    from distributed import Event

    event = Event(name)
    last, seen = -math.inf, False

    def should_stop() -> bool:
        nonlocal last, seen
        now = time.monotonic()
        if not seen and now - last >= every_s:
            last = now
            try:
                seen = event.is_set()
            except Exception:  # noqa: BLE001 - scheduler unreachable: the points go on
                seen = False
        return seen

    return should_stop


def run_chunk(
    group: dict, points: list[dict], analyses: dict, emit=None, should_stop=None, stop_event=None
) -> dict:
    """Run the points of one chunk, in order, on this worker's system of their group
    (loaded if needed); the first trim cold, each next one warm-started by the trim.

    ``emit(point id, outputs)``: called as each point finishes (in-process streaming);
    ``should_stop()``: stop before the next point; ``stop_event``: the name of a Dask
    Event that does the same on a worker. Returns {"rows": {point id: outputs}, "worker",
    "loads", "t0", "t1"}: ``loads``, the seconds of each system load the chunk made (none
    when it took a loaded system from this worker's cache)."""
    import json

    if stop_event is not None and should_stop is None:
        should_stop = stop_event_check(stop_event)
    if points and points[0].get("phase") == "mission":  # a mission sweep: ftv/study/mission.py
        from .mission import run_chunk as run_mission_chunk

        return run_mission_chunk(group, points, analyses, emit, should_stop)

    key = json.dumps(group, sort_keys=True)
    name = worker_name()
    t0 = time.time()
    rows: dict[int, dict] = {}
    loads: list[float] = []
    system = None
    load_error = None
    try:
        stamp = tuple(os.path.getmtime(f) for f in (group["ssp"], *group["swaps"].values()))
    except OSError:
        stamp = ()
    broken_key = (key, stamp)
    try:
        for p in points:
            if should_stop is not None and should_stop():
                break
            if system is None and load_error is None and broken_key not in _BROKEN:
                try:
                    system, dt = _checkout(key, group)
                    if dt is not None:
                        loads.append(dt)
                    _forget_warm_start(system)
                except Exception as exc:  # noqa: BLE001 - every point of the group says so
                    load_error = (
                        f"loading the system (variant {group['variant']!r}) failed: "
                        f"{error_text(exc)}"
                    )
            if broken_key in _BROKEN:
                out = {**_BROKEN[broken_key], "wall [s]": 0.0, "cpu [s]": 0.0}
            elif load_error is not None:
                out = {"status": "error", "error": load_error, "wall [s]": 0.0, "cpu [s]": 0.0}
            else:
                out, dirty = run_point(system, p, analyses)
                if out.pop("init_error", False):  # a property of the group: not again
                    _BROKEN[broken_key] = {k: out[k] for k in ("status", "error", "fmu_log")}
                if dirty and system.mode != "stepping":
                    try:
                        _reset(system)
                    except Exception:  # noqa: BLE001 - cannot reset: load it afresh
                        _discard(system)
                        system = None
            out["worker"] = name
            rows[p["id"]] = out
            if emit is not None:
                emit(p["id"], out)
    except BaseException:
        if system is not None:
            _discard(system)  # interrupted mid-point: its state is unknown
        raise
    if system is not None:
        _checkin(key, system)
    return {"rows": rows, "worker": name, "loads": loads, "t0": t0, "t1": time.time()}


#: the compiled scipy modules :func:`preload` imports in the main thread
_SCIPY_MODULES = (
    "scipy.linalg",
    "scipy.interpolate",
    "scipy.optimize",
    "scipy.special",
    "scipy.sparse",
    "scipy.spatial",
)


def preload(scipy: bool = True) -> None:
    """Import numpy and the compiled scipy modules the FMUs use, in the calling (main)
    thread, and pin the BLAS threads (:func:`pin_blas_threads`).

    Workaround: when scipy's bundled libgfortran is first loaded in a worker thread (a
    Dask executor thread) and an FMU system is created there, the process aborts at exit
    (glibc: "free(): corrupted unsorted chunks" in libgfortran's close_units). Loading it
    from the main thread first avoids that. ``scipy=False``: numpy only, for a study whose
    points run in the main thread (in-process): the scipy modules cost ~0.2 s of imports
    that nothing of the default system uses."""
    import importlib

    for mod in ("numpy", *(_SCIPY_MODULES if scipy else ())):
        try:
            importlib.import_module(mod)
        except ImportError:  # pragma: no cover
            pass
    pin_blas_threads()


def pin_blas_threads(n: int = 2) -> list[tuple[str, int]]:
    """Give every loaded OpenBLAS at least ``n`` threads (its pool, not more work: the
    trim's matrices are far below OpenBLAS's threading sizes).

    Why: with one OpenBLAS thread (what Dask's nanny sets, OPENBLAS_NUM_THREADS=1) the
    same plant evaluation gives a different last bit of the airframe's pitch acceleration
    depending on where the FMU instance sits in memory, so a system loaded second in a
    process can trim 1e-14 away from the first; with the threaded path the results are
    the same in every process. Returns [(library, threads before)]."""
    import ctypes

    done = []
    try:
        with open("/proc/self/maps") as f:
            paths = sorted({ln.split()[-1] for ln in f if "openblas" in ln and ".so" in ln})
    except OSError:  # not Linux: leave BLAS alone
        return done
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for base in ("scipy_openblas", "openblas"):
            for suffix in ("64_", ""):
                get = getattr(lib, f"{base}_get_num_threads{suffix}", None)
                put = getattr(lib, f"{base}_set_num_threads{suffix}", None)
                if get is None or put is None:
                    continue
                before = int(get())
                if before < n:
                    put(n)
                done.append((os.path.basename(path), before))
                break
            else:
                continue
            break
    return done


def probe(paths: list[str]) -> dict:
    """What a Dask worker reports before the study starts (ftv importable, files there);
    runs on the worker's event loop (main) thread, so it preloads scipy there."""
    from .. import __version__

    preload()

    return {
        "ftv": __version__,
        "worker": worker_name(),
        "missing": [p for p in paths if not os.path.exists(p)],
        "plugin": _PLUGIN[0],
    }
