"""Run a study: in-process, on an embedded Dask ``LocalCluster`` (default; one worker per
core) or on an existing Dask scheduler (``tcp://host:port``, workers started with
``dask worker``).

Points are grouped by system (see :class:`~ftv.study.model.Group`) and cut into chunks of
neighbouring points of one group (``[run] chunk_size``, fixed by the spec, so that a
point's row does not depend on the number of workers: the trims of a chunk warm-start
each other, the first one cold); each chunk is one Dask task. A worker keeps the system
of a group loaded (``ftv.study.worker``), so it instantiates the FMUs once per group.
The chunks are submitted group after group (earlier chunks first), and their rows are
written to the journal as each chunk completes.

Faults: a worker that dies takes its chunk with it; Dask gives the chunk to another worker
(up to ``distributed.scheduler.allowed-failures`` times). A chunk that keeps killing
workers is split into single points, and a point that still kills its worker (an FMU that
crashes the process) becomes a row with status ``error`` and that reason. Ctrl-C stops
the study cleanly: every finished point is in the journal, ``--resume`` does the rest. If
no worker is left for ``worker_timeout`` seconds the study stops the same way.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from pathlib import Path

from .errors import StudySpecError
from .load import load_spec
from .model import Point, StudySpec
from .store import Store, read_table


class StudyRunError(RuntimeError):
    """The study could not run (cluster unreachable, workers unfit); message says why."""


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


# --------------------------------------------------------------------------- progress
class Progress:
    """The study's progress on stderr (:class:`ftv.progress.Progress`: tqdm on a terminal,
    a plain line every few seconds otherwise): points done of the total, counted
    separately as ``ok``, ``infeasible`` and ``error`` (as the summary and the results'
    status column say), and the stage (loading the
    system, waiting for a worker)."""

    def __init__(self, total: int, done_before: int, enabled: bool = True, stream=None):
        from ..progress import Progress as _P

        self.total = total
        self.before = done_before
        self.done = 0
        self.failed = 0
        self._p = _P(
            total,
            "study",
            "points",
            initial=done_before,
            enabled=enabled and total > 0,
            stream=stream,
            counts=("ok", "infeasible", "error"),  # the status column's words
        )

    @property
    def note(self) -> str:
        return self._p.stage

    @note.setter
    def note(self, text: str) -> None:
        self._p.stage = text

    def stage(self, text: str) -> None:
        self._p.set_stage(text)

    def update(self, done: int = 0, failed: int = 0, force: bool = False, **counts) -> None:
        self.done += done
        self.failed += failed
        self._p.add(done, **counts)
        if done:
            self._p.stage = ""
        if force:
            self._p.refresh()

    def line(self, now: float | None = None) -> str:
        return self._p.line()

    def close(self) -> None:
        self._p.close()


# --------------------------------------------------------------------------- interrupt
class _Interrupt:
    """First Ctrl-C: stop after the current result (nothing half-written); second: now."""

    def __init__(self):
        self.flag = False
        self.signum = None
        #: no point is being computed (loading the systems): a first signal stops at once
        #: (a Ctrl-C during a slow load waited for the whole load, 17 s in a soak run)
        self.at_once = True
        self._old = {}

    def __enter__(self):
        from .. import interrupts, runctl

        if threading.current_thread() is threading.main_thread():

            def handler(signum, frame):
                if self.flag or self.at_once:  # now, where that is safe (ftv.interrupts)
                    runctl.note(signum)
                    interrupts.deliver(signum, frame, runctl.Interrupted)
                    return
                self.flag = True
                self.signum = signum
                runctl.note(signum)
                name = signal.Signals(signum).name
                again = "Ctrl-C again" if signum == signal.SIGINT else f"{name} again"
                print(
                    f"\nftv study: interrupted ({name}); stopping after the current point "
                    f"({again} to stop at once)",
                    file=sys.stderr,
                )

            for s in runctl.HANDLED:  # SIGINT, SIGTERM, SIGHUP alike
                try:
                    self._old[s] = signal.getsignal(s)
                    signal.signal(s, handler)
                except (OSError, ValueError):  # pragma: no cover
                    pass
        return self

    def __exit__(self, *exc):
        for s, old in self._old.items():
            try:
                signal.signal(s, old)
            except (OSError, ValueError, TypeError):  # pragma: no cover
                pass


# --------------------------------------------------------------------------- chunks
def make_chunks(spec: StudySpec, todo: list[Point]) -> list[tuple[int, list[Point]]]:
    """The spec's chunks that hold a point to compute, whole (their points run in order,
    warm-starting each other, so a chunk is always computed from its first point)."""
    need = {p.chunk for p in todo}
    by_id = {p.id: p for p in spec.points}
    return [(g, [by_id[i] for i in ids]) for c, (g, ids) in enumerate(spec.chunks) if c in need]


def plan_affinity(chunks: list[tuple[int, list]], workers: list[str]) -> list[str | None]:
    """A preferred worker for each chunk, so that a group's chunks go to few workers and
    each worker loads few systems: with at least as many groups as workers, each group
    has one home worker (largest groups first, to the least loaded worker); with fewer,
    the workers are shared out in proportion to the groups' sizes. The preference is
    loose: Dask's work stealing still balances the tail, and a dead worker's chunks go
    elsewhere."""
    if len(workers) <= 1:
        return [None] * len(chunks)
    size: dict[int, int] = {}
    for g, pts in chunks:
        size[g] = size.get(g, 0) + len(pts)
    homes: dict[int, list[str]] = {}
    if len(size) >= len(workers):
        load = {w: 0 for w in workers}
        for g in sorted(size, key=lambda k: (-size[k], k)):
            w = min(workers, key=lambda k: (load[k], workers.index(k)))
            homes[g] = [w]
            load[w] += size[g]
    else:
        n = {g: 1 for g in size}
        for _ in range(len(workers) - len(size)):
            g = max(size, key=lambda k: (size[k] / n[k], -k))
            n[g] += 1
        it = iter(workers)
        for g in sorted(size):
            homes[g] = [next(it) for _ in range(n[g])]
    turn = {g: 0 for g in size}
    out = []
    for g, _ in chunks:
        h = homes[g]
        out.append(h[turn[g] % len(h)])
        turn[g] += 1
    return out


class _Recorder:
    """Writes results to the store and keeps the counts of this run."""

    def __init__(self, store: Store, progress: Progress):
        self.store = store
        self.progress = progress
        self.computed = 0
        self.by_worker: dict[str, int] = {}
        self.status: dict[str, int] = {}
        self.loads: list[float] = []
        self.busy_s = 0.0
        self.cpu_s = 0.0

    def chunk(self, points: list[Point], result: dict, write: set[int] | None = None) -> None:
        """Write the rows of a chunk's points (those in ``write``, default all)."""
        rows = result["rows"]
        failed = 0
        kind = {"ok": 0, "infeasible": 0, "error": 0}
        points = [p for p in points if write is None or p.id in write]
        for p in points:
            out = rows.get(p.id)
            if out is None:
                out = {"status": "lost", "error": "no result came back for this point"}
            self.store.append(p, out)
            st = out.get("status", "error")
            self.status[st] = self.status.get(st, 0) + 1
            failed += st != "ok"
            kind[st if st in ("ok", "infeasible") else "error"] += 1
            w = out.get("worker") or result.get("worker") or "?"
            self.by_worker[w] = self.by_worker.get(w, 0) + 1
            self.busy_s += float(out.get("wall [s]") or 0.0)
            self.cpu_s += float(out.get("cpu [s]") or 0.0)
        self.loads += result.get("loads", ())
        self.computed += len(points)
        self.progress.update(len(points), failed, **kind)

    def failed(self, points: list[Point], status: str, error: str, write=None) -> None:
        rows = {p.id: {"status": status, "error": error} for p in points}
        self.chunk(points, {"rows": rows}, write)


# --------------------------------------------------------------------------- backends
def _group(spec: StudySpec, g: int) -> dict:
    """What a worker needs of a group (its system), with the run's step timeout (not part
    of the points' definition: it changes no row that completes)."""
    d = spec.groups[g].as_dict()
    if getattr(spec, "step_timeout", None) is not None:
        d["step_timeout"] = spec.step_timeout
    return d


def _run_in_process(
    spec: StudySpec, todo: list[Point], rec: _Recorder, intr: _Interrupt, keep: bool
) -> str:
    from . import worker

    rec.progress.stage("loading the system")
    worker.preload(scipy=False)  # (the points run in this, the main, thread)
    want = {p.id for p in todo}
    by_id = {p.id: p for p in spec.points}

    def emit(pid, out):  # point by point into the journal
        if pid in want:
            rec.chunk([by_id[pid]], {"rows": {pid: out}})

    try:
        intr.at_once = False  # from here a first signal stops after the current point
        for g, pts in make_chunks(spec, todo):
            if intr.flag:
                return "interrupted"
            res = worker.run_chunk(
                _group(spec, g),
                [p.task() for p in pts],
                spec.analyses,
                emit=emit,
                should_stop=lambda: intr.flag,
            )
            rec.loads += res["loads"]
            if intr.flag:
                return "interrupted"
    except KeyboardInterrupt:
        return "interrupted"
    finally:
        if not keep:
            worker.close_all()
    return "done"


def _connect(scheduler: str | None, n_workers: int | None, quiet: bool, dashboard=None):
    """(client, cluster or None)."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise StudyRunError(
            "Dask is not installed: pip install 'dask[distributed]', or run with --workers 0 "
            "(in-process)"
        ) from None
    if scheduler:
        try:
            client = Client(scheduler, timeout="15s")
        except OSError as exc:
            raise StudyRunError(
                f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc}); start it "
                "with 'dask scheduler' and workers with 'dask worker ADDRESS --nthreads 1'"
            ) from None
        return client, None
    n = n_workers or default_workers()
    cluster = LocalCluster(
        n_workers=n,
        threads_per_worker=1,
        processes=True,
        dashboard_address=dashboard,  # None: no dashboard unless asked
        # (the scheduler's HTTP routes still need a port: a free local one, so that no
        # "Port 8787 is already in use" warning leaks into the output)
        scheduler_kwargs=None if dashboard else {"dashboard_address": "127.0.0.1:0"},
        silence_logs=logging.ERROR,
    )
    return Client(cluster), cluster


def _preflight(client, spec: StudySpec, timeout: float) -> int:
    from . import worker

    try:
        client.wait_for_workers(1, timeout=timeout)
    except TimeoutError:
        raise StudyRunError(
            f"no Dask worker joined the scheduler in {timeout:g} s; start workers with "
            f"'dask worker {client.scheduler.address} --nthreads 1'"
        ) from None
    paths = sorted({g.ssp for g in spec.groups} | {p for g in spec.groups for _, p in g.swaps})
    try:
        reports = client.run(worker.probe, paths)
    except Exception as exc:  # noqa: BLE001 - e.g. ftv not importable on a worker
        raise StudyRunError(
            f"a Dask worker cannot run the study ({type(exc).__name__}: {exc}); install "
            "ftv-cosim (and its FMU dependencies) in every worker's environment"
        ) from None
    for addr, rep in reports.items():
        if rep["missing"]:
            raise StudyRunError(
                f"worker {addr} cannot read {', '.join(rep['missing'])}; the SSP and FMU "
                "paths of the spec must be readable on every worker (shared file system)"
            )
    if not all(rep.get("plugin") for rep in reports.values()):
        from .dask_plugin import StudyWorkerPlugin

        try:  # (registering it again would tear down the systems the workers keep)
            client.register_plugin(StudyWorkerPlugin())
        except Exception as exc:  # noqa: BLE001 - the plugin only tidies up at shutdown
            print(f"ftv study: warning: the worker plugin was not set up ({exc!r:.200}); "
                  "the systems the workers keep are closed only when they exit",
                  file=sys.stderr)  # fmt: skip
    return len(reports)


class _Tasks:
    """The chunks submitted to Dask and not yet back: submit, take a result in, cancel."""

    def __init__(self, client, spec: StudySpec, want: set[int]):
        import uuid

        from distributed import Event

        self.client = client
        self.spec = spec
        self.want = want  # ids of the points this run computes
        self.pending: dict = {}  # future -> (group, points)
        #: the Dask Event that asks every chunk to stop after its current point (stop())
        self._stop = Event(f"ftv-study-stop-{uuid.uuid4().hex}", client=client)
        self.stopping = False

    def stop(self) -> None:
        """Every chunk stops after its current point and sends back what it computed."""
        self.stopping = True
        self._stop.set()

    def submit(self, g: int, pts: list[Point], prio: int, where: str | None = None):
        from . import worker

        fut = self.client.submit(
            worker.run_chunk,
            _group(self.spec, g),
            [p.task() for p in pts],
            self.spec.analyses,
            pure=False,
            priority=prio,
            workers=None if where is None else [where],
            allow_other_workers=where is not None,
            stop_event=self._stop.name,
        )
        self.pending[fut] = (g, pts)
        return fut

    def done(self, fut, res, rec: _Recorder, ac) -> None:
        """A chunk's result (or the exception that ended it) into the journal; a chunk that
        killed its worker goes back as single points, cold."""
        from distributed.scheduler import KilledWorker

        g, pts = self.pending.pop(fut)
        if not isinstance(res, BaseException):
            # once stopped, a chunk's computed points; the others stay to compute (a
            # resume does), they are not lost
            write = self.want & set(res["rows"]) if self.stopping else self.want
            rec.chunk(pts, res, write)
        elif isinstance(res, KilledWorker) and len(pts) > 1:
            for p in pts:  # isolate the point that kills its worker (cold)
                if p.id in self.want:
                    ac.add(self.submit(g, [p], 1))
        elif isinstance(res, KilledWorker):
            rec.failed(
                pts,
                "error",
                "the worker process died while computing this point, every time "
                f"it was tried (an FMU may crash the process): {type(res).__name__}: {res}",
                self.want,
            )
        else:
            rec.failed(pts, "lost", f"{type(res).__name__}: {res}", self.want)
        fut.release()

    def cancel(self) -> None:
        if self.pending:
            try:
                self.client.cancel(list(self.pending))
            except Exception:  # noqa: BLE001
                pass


class _WorkerWatch:
    """Whether the cluster still has a worker, asked every 2 s; shows the wait."""

    def __init__(self, client, progress: Progress, timeout: float):
        self.client = client
        self.progress = progress
        self.timeout = timeout
        self.since: float | None = None  # no worker since (monotonic s)
        self.last_check = time.monotonic()

    def alive(self) -> bool:
        """False once no worker has been there for ``timeout`` seconds."""
        now = time.monotonic()
        if now - self.last_check <= 2.0:
            return True
        self.last_check = now
        try:
            alive = len(self.client.nthreads())
        except Exception:  # noqa: BLE001 - scheduler gone
            alive = 0
        if alive:
            self.since = None
            self.progress.note = ""
        else:
            self.since = self.since or now
            self.progress.note = "waiting for a worker"
            if now - self.since > self.timeout:
                return False
        self.progress.update()
        return True


def _run_dask(
    spec: StudySpec,
    todo: list[Point],
    rec: _Recorder,
    intr: _Interrupt,
    client,
    n_workers: int,
    worker_timeout: float,
) -> str:
    from distributed import as_completed

    chunks = make_chunks(spec, todo)
    tasks = _Tasks(client, spec, {p.id for p in todo})
    try:
        addrs = sorted(client.nthreads())
    except Exception:  # noqa: BLE001
        addrs = []
    homes = plan_affinity(chunks, addrs)
    futs = [tasks.submit(g, pts, -i, homes[i]) for i, (g, pts) in enumerate(chunks)]
    intr.at_once = False  # the workers compute: a first signal stops after their points
    ac = as_completed(futs, with_results=True, raise_errors=False)
    watch = _WorkerWatch(client, rec.progress, worker_timeout)
    state = "done"
    try:
        while tasks.pending:
            if intr.flag and not tasks.stopping:
                # every worker finishes its current point and sends back what its chunk
                # computed (nothing computed is lost); a second signal stops at once
                state = "interrupted"
                tasks.stop()
            batch = ac.next_batch(block=False) if ac.has_ready() else []
            if not batch:
                time.sleep(0.02)
                if not watch.alive():
                    state = "no-workers"
                    break
                continue
            for fut, res in batch:
                tasks.done(fut, res, rec, ac)
    except KeyboardInterrupt:
        state = "interrupted"
    finally:
        tasks.cancel()
    return state


# --------------------------------------------------------------------------- the study
def run_study(
    spec: StudySpec | str | Path,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    in_process: bool = False,
    resume: bool = False,
    force: bool = False,
    retry_errors: bool = False,
    client=None,
    progress: bool = True,
    worker_timeout: float = 120.0,
    stream=None,
    keep_systems: bool = False,
    step_timeout: float | None = None,
    dashboard: str | None = None,
) -> dict:
    """Run (or resume) a study; returns its summary (also in ``OUT/study.json``).

    ``workers=0`` or ``in_process``: no Dask, points run in this process. ``client``: an
    existing ``distributed.Client`` to run on (the caller owns it). ``keep_systems``:
    in-process, keep the loaded systems for the next study in this process.
    ``step_timeout`` (s): the wall-clock limit of one communication step of every
    system; ``dashboard``: the address of Dask's dashboard (None: none)."""
    if not isinstance(spec, StudySpec):
        spec = load_spec(spec)
    spec.step_timeout = step_timeout
    if workers is not None and workers < 0:
        raise StudySpecError(f"--workers {workers}: give a count >= 0 (0: in-process)")
    in_process = in_process or (workers == 0 and client is None and scheduler is None)
    stream = stream or sys.stderr
    store = Store(out, spec)
    created = not Path(out).exists()
    store.lock()  # one run at a time into one directory
    try:
        store.check(resume=resume, force=force)  # refuse before anything starts
    except BaseException:
        store.unlock()
        if created:
            (Path(out) / ".lock").unlink(missing_ok=True)
            try:
                Path(out).rmdir()
            except OSError:
                pass
        raise
    try:
        return _run_locked(
            spec, store, out, scheduler, workers, in_process, retry_errors, client,
            progress, worker_timeout, stream, keep_systems, dashboard,
        )  # fmt: skip
    finally:
        store.unlock()


def _run_locked(
    spec, store, out, scheduler, workers, in_process, retry_errors, client, progress,
    worker_timeout, stream, keep_systems, dashboard,
) -> dict:  # fmt: skip
    todo = store.todo(retry_errors=retry_errors)
    done_before = len(spec.points) - len(todo)
    t0 = time.perf_counter()
    started = time.strftime("%Y-%m-%dT%H:%M:%S")
    backend, n_workers, state = "in-process", 1, "done"
    cluster = None
    own_client = False
    if todo and not in_process:  # the cluster first: unreachable or unfit, nothing written
        own_client = client is None
        client, cluster, backend, n_workers = _open_cluster(
            spec, client, scheduler, workers, progress, dashboard, worker_timeout, stream
        )
    prog = Progress(len(spec.points), done_before, enabled=progress, stream=stream)
    rec = _Recorder(store, prog)
    try:
        store.begin()
        with _Interrupt() as intr:
            if not todo:
                state = "done"
            elif in_process:
                state = _run_in_process(spec, todo, rec, intr, keep_systems)
            else:
                prog.stage(f"loading the systems on {n_workers} worker(s)")
                state = _run_dask(spec, todo, rec, intr, client, n_workers, worker_timeout)
    except BaseException as exc:
        end = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
        if store._f is not None:
            store.finish(end, _run_record(started, t0, backend, n_workers, rec, end))
        raise
    finally:
        if todo:
            prog.close()
        if own_client:
            _close(client, cluster)
    wall = time.perf_counter() - t0
    run = _run_record(started, t0, backend, n_workers, rec, state)
    final = store.finish(
        {"done": "incomplete", "interrupted": "interrupted"}.get(state, state), run
    )
    uq = None
    if final:  # random inputs: percentile bands and sensitivity indices (issue 11 sec. 7)
        from .uncertainty import write_analysis

        uq = write_analysis(store.dir, spec, read_table(store.dir))
    summary = {
        "study": spec.name,
        "out": str(Path(out)),
        "state": "complete" if final else state,
        "points": len(spec.points),
        "computed": rec.computed,
        "reused": done_before,
        "counts": store.counts(),
        "limiting": store.limiting_counts(),
        "wall_s": wall,
        "rate_pt_s": rec.computed / wall if wall > 0 else 0.0,
        "backend": backend,
        "workers": n_workers,
        **_work_record(rec),
        "results": str(final) if final else None,
        "journal": str(store.dir / "points.csv"),
        "interrupted": state == "interrupted",
        "signal": intr.signum if state == "interrupted" else None,
    }
    if uq:
        summary.update(uq)
    return summary


def _open_cluster(spec, client, scheduler, workers, progress, dashboard, worker_timeout, stream):
    """The Dask client (the caller's, or one of our own on a scheduler or a LocalCluster),
    its cluster, the backend's name and the worker count, workers checked fit to run the
    study; a client of our own is closed again if anything fails."""
    cluster = None
    own_client = client is None
    try:
        if own_client:
            client, cluster = _connect(scheduler, workers, not progress, dashboard)
            if dashboard is not None and cluster is not None:
                print(f"ftv study: Dask dashboard at {cluster.dashboard_link}", file=stream)
        backend = (
            f"dask scheduler {scheduler}"
            if scheduler
            else ("dask LocalCluster" if cluster is not None else "dask client")
        )
        n_workers = _preflight(client, spec, worker_timeout)
    except BaseException:
        if own_client and client is not None:
            _close(client, cluster)
        raise
    return client, cluster, backend, n_workers


def _work_record(rec: _Recorder) -> dict:
    """Where the points ran and what it took."""
    return {
        "by_worker": rec.by_worker,
        "system_loads": len(rec.loads),
        "load_s": sum(rec.loads),
        "busy_s": rec.busy_s,
        "cpu_s": rec.cpu_s,
    }


def _run_record(started, t0, backend, n_workers, rec: _Recorder, state) -> dict:
    return {
        "started": started,
        "wall_s": time.perf_counter() - t0,
        "backend": backend,
        "workers": n_workers,
        "computed": rec.computed,
        "status": rec.status,
        "by_worker": rec.by_worker,
        "system_loads": len(rec.loads),
        "end": state,
    }


def _close(client, cluster) -> None:
    try:
        client.close(timeout=10)
    except Exception:  # noqa: BLE001
        pass
    if cluster is not None:
        try:
            cluster.close(timeout=20)
        except Exception:  # noqa: BLE001
            pass


def format_summary(s: dict, rerun: str = "ftv study run SPEC --out DIR") -> str:
    """The summary as the command line prints it; ``rerun``: the command that ran the
    study (the resume hint of an incomplete run adds ``--resume`` to it)."""
    c = s["counts"]
    lim = ", ".join(f"{k} {v}" for k, v in sorted(s["limiting"].items(), key=lambda kv: -kv[1]))
    lines = [
        f"study {s['study']!r}: {s['points']} points, {s['computed']} computed now"
        + (f", {s['reused']} from earlier runs" if s["reused"] else "")
        + f", in {s['wall_s']:.1f} s ({s['backend']}, {s['workers']} worker"
        + ("s" if s["workers"] != 1 else "")
        + ")",
        f"  ok {c['ok']}, infeasible {c['infeasible']}"
        + (f" (limiting: {lim})" if lim else "")
        + f", error {c['error']}, lost {c['lost']}, missing {c['missing']}",
        f"  rate {s['rate_pt_s']:.1f} points/s over the run; "
        f"{s['system_loads']} system load(s), {s['load_s']:.1f} s; "
        f"{s['busy_s']:.1f} s in points",
    ]
    if s["by_worker"] and len(s["by_worker"]) > 1:
        per = ", ".join(f"{w} {n}" for w, n in sorted(s["by_worker"].items()))
        lines.append(f"  points per worker (host:process id): {per}")
    if s["results"]:
        lines.append(f"  results: {s['results']} (units and columns: study.json)")
    else:
        lines.append(
            f"  INCOMPLETE ({s['state']}): finished points are in {s['journal']}; "
            f"compute the rest with '{rerun} --resume'"
        )
    return "\n".join(lines)
