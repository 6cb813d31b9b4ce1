"""``ocp.parallel.dask_results`` on an in-process Dask cluster: a finished task's result is
fetched however short the wait between questions to the scheduler, and a task's own error
is raised as it is (a ``TimeoutError`` of the task is not a lost cluster).
"""

from __future__ import annotations

import time

import pytest

from drake_jump.ocp import parallel
from drake_jump.ocp.parallel import ClusterLost, dask_results

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def client():
    with (
        distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster, set_as_default=False) as client,  # as a --scheduler gives
    ):
        yield client


def _big(seconds: float) -> list[float]:
    time.sleep(seconds)
    return [float(i) for i in range(200_000)]  # a result whose fetch takes a while


def _raises(error: type[BaseException]) -> None:
    raise error("the task's own")


def test_results_are_fetched_even_when_each_wait_is_shorter_than_a_fetch(client, monkeypatch):
    # a 1 ms wait ends in the middle of a fetch of 200,000 floats on any machine: the
    # fetch is a separate step, so it is not read as a lost scheduler
    monkeypatch.setattr(parallel, "DASK_POLL_S", 1e-3)
    futures = [client.submit(_big, s, pure=False) for s in (0.05, 0.0, 0.1)]
    results = dask_results(client, futures, timeout_s=30.0)
    assert [len(r) for r in results] == [200_000] * 3
    assert results[0][-1] == 199_999.0


@pytest.mark.parametrize("error", [TimeoutError, ValueError, OSError])
def test_a_tasks_own_error_is_raised_as_it_is(client, error):
    future = client.submit(_raises, error, pure=False)
    with pytest.raises(error, match="the task's own") as raised:
        dask_results(client, [future], timeout_s=30.0)
    assert not isinstance(raised.value, ClusterLost)


def test_a_cancelled_task_is_a_lost_cluster(client):
    future = client.submit(time.sleep, 1, pure=False)
    future.cancel()
    with pytest.raises(ClusterLost, match="lost the connection"):
        dask_results(client, [future], timeout_s=5.0)
