# Ray cluster on AWS for t2r evaluations (Ray cluster launcher: `ray up`, from a machine with AWS
# credentials and this checkout).
#   .venv/bin/ray up infra/clusters/ray-cluster-aws.yaml          # head + autoscaled CPU/GPU workers
#   .venv/bin/ray attach infra/clusters/ray-cluster-aws.yaml -p 10001   # forwards the Ray Client port
#   t2r run "frog" --executor ray --address ray://127.0.0.1:10001 --tracking-uri http://MLFLOW:5000
#   .venv/bin/ray down infra/clusters/ray-cluster-aws.yaml
# The nodes run the same checkout and versions (infra/setup.sh, infra/constraints.txt); results and the
# evaluation archive must live on storage every node sees (workdir on a shared filesystem, e.g. EFS).
# Per-evaluation resources: --set executor.cpus_per_task=4 --set executor.gpus_per_task=1.
cluster_name: t2r
max_workers: 8
idle_timeout_minutes: 10
provider:
  type: aws
  region: eu-central-1
  cache_stopped_nodes: false
auth:
  ssh_user: ubuntu
available_node_types:
  head:
    resources: {}
    node_config:
      InstanceType: m6i.xlarge
      ImageId: ami-0123456789abcdef0     # an Ubuntu 24.04 image of the region (replace)
  cpu_worker:                            # PPO on CPU: one evaluation per 4 cores
    min_workers: 0
    max_workers: 6
    resources: {CPU: 16}
    node_config:
      InstanceType: c6i.4xlarge
      ImageId: ami-0123456789abcdef0
  gpu_worker:                            # evaluations with executor.gpus_per_task > 0
    min_workers: 0
    max_workers: 2
    resources: {CPU: 8, GPU: 1}
    node_config:
      InstanceType: g5.2xlarge
      ImageId: ami-0123456789abcdef0
head_node_type: head
file_mounts:
  /home/ubuntu/t2r: .                    # this checkout (run `ray up` from the repository root)
rsync_exclude: [".venv", "runs", "**/.git"]
setup_commands:
  - sudo apt-get update -qq && sudo apt-get install -y -qq python3-venv libegl1 >/dev/null
  - cd ~/t2r && bash infra/setup.sh .venv
head_start_ray_commands:
  - ~/t2r/.venv/bin/ray stop
  - >-
    cd ~/t2r && MUJOCO_GL=egl PYTHONPATH=$HOME/t2r ~/t2r/.venv/bin/ray start --head --port=6379
    --ray-client-server-port=10001 --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats
worker_start_ray_commands:
  - ~/t2r/.venv/bin/ray stop
  - cd ~/t2r && MUJOCO_GL=egl PYTHONPATH=$HOME/t2r ~/t2r/.venv/bin/ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats
