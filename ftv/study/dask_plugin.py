"""The Dask worker plugin of a study: it closes the systems a worker keeps when the worker
shuts down. A module of its own, imported only when a study runs on Dask: ``distributed``
takes ~0.3 s to import, which an in-process study (``--workers 0``) never needs. (A class
of an importable module: Dask sends the plugin to the workers by reference.)"""

from __future__ import annotations

from distributed.diagnostics.plugin import WorkerPlugin

from . import worker as study_worker


class StudyWorkerPlugin(WorkerPlugin):
    name = "ftv-study"

    # (distributed calls setup(worker=...) and teardown(worker=...): the keyword is its)
    def setup(self, worker):
        study_worker.preload()
        study_worker._PLUGIN[0] = True

    def teardown(self, worker):
        study_worker._PLUGIN[0] = False
        study_worker.close_all()
