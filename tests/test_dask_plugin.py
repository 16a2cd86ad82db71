"""The study's Dask worker plugin is set up and torn down by distributed itself (a new
user's trial: after the plugin moved to ftv/study/dask_plugin.py its methods took
``worker_``, distributed calls them with ``worker=``: every set-up failed silently and every
teardown logged a TypeError, so the systems a worker keeps were never closed)."""

from __future__ import annotations

import pytest

distributed = pytest.importorskip("distributed")


def test_distributed_sets_up_and_tears_down_the_plugin():
    from ftv.study import worker
    from ftv.study.dask_plugin import StudyWorkerPlugin

    worker._PLUGIN[0] = False
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    )
    try:
        with distributed.Client(cluster) as client:
            client.register_plugin(StudyWorkerPlugin())  # raises what setup raised
            got = client.run(lambda: worker._PLUGIN[0])  # {worker address: the flag}
            assert list(got.values()) == [True]
    finally:
        cluster.close()  # the worker shuts down: teardown
    assert worker._PLUGIN[0] is False
