"""A two-node Ray cluster on this machine (ray.cluster_utils.Cluster): an eval sweep's tasks run on
both nodes and return the metrics of the local backend."""

from __future__ import annotations

import sys

import pytest

from cabletow_env.backends import EpisodeTask, run_ray, run_tasks
from cabletow_env.evaluation import without_compute_times

ray = pytest.importorskip("ray", reason="the Ray backend is optional: pip install 'cabletow[ray]'")


def on_node(task: EpisodeTask) -> dict:
    """The episode's metrics and the id of the node that ran it."""
    from cabletow_env.backends import run_task

    out = run_task(task)
    out["node"] = ray.get_runtime_context().get_node_id()
    return out


@pytest.fixture()
def two_nodes():
    from ray import cloudpickle
    from ray.cluster_utils import Cluster

    if ray.is_initialized():
        ray.shutdown()
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    ray.init(address=cluster.address, log_to_driver=False, configure_logging=False)
    yield cluster
    ray.shutdown()
    cluster.shutdown()


def test_a_sweep_runs_on_both_nodes_with_the_local_results(two_nodes):
    assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    tasks = [EpisodeTask("random", "open_field", s, n_robots=2, env_kwargs={"max_cycles": 200}) for s in range(6)]
    remote = run_ray(tasks, progress=False, task_fn=on_node)
    assert len({r.pop("node") for r in remote}) == 2  # both nodes ran episodes
    local = run_tasks(tasks, progress=False)
    for a, b in zip(local, remote):
        assert without_compute_times(a) == without_compute_times(b)


def test_a_sweep_without_an_address_starts_its_own_ray_beside_another_cluster():
    """Another process's cluster is running (it wrote /tmp/ray/ray_current_cluster, which plain
    ray.init() would join): the sweep starts a Ray of its own, so stopping the other cluster during
    the sweep costs it nothing."""
    import os

    from ray.cluster_utils import Cluster

    from cabletow_env.backends import connect

    if ray.is_initialized():
        ray.shutdown()
    other = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
    stopped = False
    try:
        env_addr = os.environ.pop("RAY_ADDRESS", None)
        try:
            assert connect(None) is True  # this call started the Ray it joined
        finally:
            if env_addr is not None:
                os.environ["RAY_ADDRESS"] = env_addr
        assert ray.get_runtime_context().gcs_address != other.address
        other.shutdown()
        stopped = True
        tasks = [EpisodeTask("random", "open_field", s, n_robots=2, env_kwargs={"max_cycles": 50}) for s in range(2)]
        rows = run_ray(tasks, progress=False)
        assert [r.get("failed", False) for r in rows] == [False, False] and [r["steps"] for r in rows] == [50, 50]
    finally:
        ray.shutdown()
        if not stopped:
            other.shutdown()
