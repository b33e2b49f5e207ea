"""``flows.runners``: the task runner and resource hints each ``executor`` config gives (no cluster started)."""

from __future__ import annotations

import pytest
from prefect.task_runners import ProcessPoolTaskRunner
from prefect_dask import DaskTaskRunner
from prefect_ray import RayTaskRunner

from flows.runners import cores, describe, local_dask_cluster, make_task_runner, resource_hints, worker_count
from t2r.config import ExecutorConfig, load_config
from t2r.errors import InputError


def test_local_is_the_default_process_pool_sized_to_the_cores():
    cfg = ExecutorConfig()
    assert cfg.kind == "local" and cfg.address is None
    runner = make_task_runner(cfg)
    assert isinstance(runner, ProcessPoolTaskRunner)
    assert runner._max_workers == cores() == worker_count(cfg)
    assert make_task_runner(ExecutorConfig(max_workers=3))._max_workers == 3
    # an evaluation asking for more CPUs than one gets fewer slots (never fewer than one)
    assert worker_count(ExecutorConfig(cpus_per_task=64)) == 1


def test_dask_starts_a_local_cluster_or_attaches_to_an_address():
    runner = make_task_runner(ExecutorConfig(kind="dask", max_workers=2, cpus_per_task=2, gpus_per_task=1))
    assert isinstance(runner, DaskTaskRunner) and runner.address is None
    assert runner.cluster_class is local_dask_cluster  # non-daemonic workers: evaluations start processes
    kw = runner.cluster_kwargs
    assert kw["n_workers"] == 2 and kw["threads_per_worker"] == 1 and kw["processes"] is True
    assert kw["resources"] == {"CPU": 2.0, "GPU": 1.0}  # the local workers can hold the annotated tasks
    attached = make_task_runner(ExecutorConfig(kind="dask", address="tcp://10.1.2.3:8786"))
    assert attached.address == "tcp://10.1.2.3:8786" and not attached.cluster_kwargs


def test_ray_starts_a_local_instance_or_attaches_to_an_address():
    runner = make_task_runner(ExecutorConfig(kind="ray", max_workers=3))
    assert isinstance(runner, RayTaskRunner) and runner.address is None
    assert runner.init_kwargs["num_cpus"] == 3
    for addr in ("ray://head:10001", "auto", "head:6379"):
        assert make_task_runner(ExecutorConfig(kind="ray", address=addr)).address == addr


def test_resource_hints_reach_ray_remote_options_and_dask_annotations():
    import dask
    from prefect_ray.context import RemoteOptionsContext

    ray_cfg = ExecutorConfig(kind="ray", cpus_per_task=2, gpus_per_task=0.5)
    with resource_hints(ray_cfg) as applied:
        assert applied == {"num_cpus": 2.0, "num_gpus": 0.5}
        assert RemoteOptionsContext.get().current_remote_options == applied
    assert RemoteOptionsContext.get().current_remote_options == {}

    with resource_hints(ExecutorConfig(kind="dask", gpus_per_task=1)) as applied:
        assert applied == {"resources": {"GPU": 1.0}}
        assert dask.get_annotations()["resources"] == {"GPU": 1.0}
    assert "resources" not in dask.get_annotations()
    with resource_hints(ExecutorConfig(kind="dask")) as applied:  # the default (1 CPU): no annotation to satisfy
        assert applied == {} and "resources" not in dask.get_annotations()
    with resource_hints(ExecutorConfig()) as applied:
        assert applied == {}


@pytest.mark.parametrize("kwargs, message", [
    ({"kind": "local", "address": "tcp://h:8786"}, "needs executor.kind dask or ray"),
    ({"kind": "ray", "address": "tcp://h:8786"}, "a Ray address is ray://"),
    ({"kind": "dask", "address": "ray://h:10001"}, "a Dask scheduler address is tcp://"),
    ({"kind": "dask", "address": "not an address"}, "a Dask scheduler address is tcp://"),
])
def test_bad_address_is_one_clear_line(kwargs, message):
    with pytest.raises(InputError, match=message) as err:
        make_task_runner(ExecutorConfig(**kwargs))
    assert "\n" not in str(err.value)


def test_bad_kind_is_a_clear_config_error():
    with pytest.raises(InputError, match="executor.kind"):
        load_config(overrides=["executor.kind=spark"])
    cfg = ExecutorConfig().model_construct(kind="spark")  # bypassing validation still fails clearly
    with pytest.raises(InputError, match="choose one of local, dask, ray"):
        make_task_runner(cfg)


def test_legacy_runner_key_still_loads():
    assert load_config(overrides=["executor.runner=ray"]).executor.kind == "ray"
    assert load_config(overrides=["executor.runner=process"]).executor.kind == "local"
    assert ExecutorConfig(runner="thread", max_workers=2).kind == "local"
    with pytest.raises(InputError, match="executor"):
        load_config(overrides=["executor.runner=spark"])


def test_describe_names_where_evaluations_run():
    assert describe(ExecutorConfig(kind="ray", address="ray://h:10001"))["address"] == "ray://h:10001"
    d = describe(ExecutorConfig(kind="dask", max_workers=2))
    assert d == {"kind": "dask", "address": "local cluster", "workers": 2, "cpus_per_task": 1.0, "gpus_per_task": 0.0}
