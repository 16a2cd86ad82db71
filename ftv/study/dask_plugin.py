"""The Dask worker plugin of a study: it closes the systems a worker keeps when the worker
shuts down. A module of its own, imported only when a study runs on Dask: ``distributed``
takes ~0.3 s to import, which an in-process study (``--workers 0``) never needs. (A class
of an importable module: Dask sends the plugin to the workers by reference.)"""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from . import worker


class StudyWorkerPlugin(WorkerPlugin):
    name = "ftv-study"

    def setup(self, worker_):
        worker.preload()
        worker._PLUGIN[0] = True

    def teardown(self, worker_):
        worker._PLUGIN[0] = False
        worker.close_all()
