# Ray cluster on machines you already have (on-premise provider: SSH to fixed hosts, no autoscaling).
#   .venv/bin/ray up infra/clusters/ray-cluster-local.yaml
#   t2r run "frog" --executor ray --address ray://HEAD_IP:10001
# Every host needs this checkout at ~/t2r set up with `bash infra/setup.sh` and passwordless SSH.
# For a single machine without SSH, infra/ray-head.sh is enough.
cluster_name: t2r-local
provider:
  type: local
  head_ip: 192.168.1.10                 # replace with your head host
  worker_ips: [192.168.1.11, 192.168.1.12]
auth:
  ssh_user: t2r
  ssh_private_key: ~/.ssh/id_ed25519
min_workers: 2
max_workers: 2
upscaling_speed: 1.0
idle_timeout_minutes: 5
file_mounts: {}
setup_commands:
  - cd ~/t2r && bash infra/setup.sh .venv
head_start_ray_commands:
  - ~/t2r/.venv/bin/ray stop
  - >-
    cd ~/t2r && PYTHONPATH=$HOME/t2r ~/t2r/.venv/bin/ray start --head --port=6379
    --ray-client-server-port=10001 --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats
worker_start_ray_commands:
  - ~/t2r/.venv/bin/ray stop
  - cd ~/t2r && PYTHONPATH=$HOME/t2r ~/t2r/.venv/bin/ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats
