# A dask-jobqueue-style batch cluster (SLURM) for t2r evaluations: each job is one Dask worker with
# 8 cores and one evaluation slot of CPU=8 (matching --set executor.cpus_per_task=8).
# Use (pip install dask-jobqueue on the login node; not a project dependency):
#   DASK_CONFIG=infra/clusters/dask-jobqueue.yaml .venv/bin/python -c "
#     from dask_jobqueue import SLURMCluster; import time
#     c = SLURMCluster(); c.adapt(minimum=1, maximum=16); print(c.scheduler_address); time.sleep(10**9)"
#   t2r run "frog" --executor dask --address tcp://LOGIN_NODE:PORT --set executor.cpus_per_task=8
jobqueue:
  slurm:
    name: t2r-worker
    queue: compute              # partition (replace)
    account: null
    cores: 8
    processes: 1
    memory: 32GB
    walltime: "08:00:00"
    interface: null             # e.g. ib0 on an InfiniBand cluster
    local-directory: $TMPDIR
    job-script-prologue:
      - cd $HOME/t2r
      - export MUJOCO_GL=egl PYTHONPATH=$HOME/t2r DASK_DISTRIBUTED__WORKER__DAEMON=False
    worker-extra-args: ["--resources", "CPU=8", "--nthreads", "1"]
    python: $HOME/t2r/.venv/bin/python
distributed:
  worker:
    daemon: false
