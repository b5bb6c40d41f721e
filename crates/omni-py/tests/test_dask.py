"""simulate_batch on a Dask distributed LocalCluster gives the local run's results."""

from __future__ import annotations

import numpy as np
import pytest

import omnidrive as od

distributed = pytest.importorskip("distributed")


def test_simulate_batch_on_a_dask_local_cluster_equals_the_local_run() -> None:
    base = od.default_scenario(demo=False)
    base["sim"]["duration"] = 0.2
    base["command"]["segment"] = [{"duration": 0.2, "vx": 1.0, "vy": 0.3, "omega": 0.5, "frame": "body"}]
    grid = {"robot.mass": [2.0, 3.0], "controller.translation_tau": [0.02, 0.05], "floor.mu": [0.3, 0.8]}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster, timeout=60) as client:
            remote = od.simulate_batch(base, grid=grid, executor=client, chunk_size=3)
    local = od.simulate_batch(base, grid=grid)
    assert len(remote) == len(local) == 8
    assert remote == local
    assert [r.scenario["robot"]["mass"] for r in remote] == [2.0] * 4 + [3.0] * 4
    np.testing.assert_array_equal(remote[5].log["vx"], local[5].log["vx"])
