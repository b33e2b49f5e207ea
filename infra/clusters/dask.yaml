# Dask configuration for t2r clusters (DASK_CONFIG=infra/clusters/dask.yaml, as infra/dask-cluster.sh
# sets, or copy to ~/.config/dask/). Keys follow distributed's own distributed.yaml.
distributed:
  worker:
    daemon: false              # an evaluation runs in a killable child process of its own
    memory:
      target: 0.80             # PPO rollouts are large but short-lived: spill late, pause later
      spill: 0.90
      pause: 0.95
      terminate: 0.98
    lifetime:
      duration: null
  scheduler:
    work-stealing: true
    allowed-failures: 2         # a worker lost twice under the same evaluation fails that task
                                # (Prefect then retries it, tasks/evaluation.py)
  comm:
    timeouts:
      connect: 60s
      tcp: 120s
  admin:
    tick:
      limit: 30s                # evaluations hold the GIL in C code: do not flag that as a hang
