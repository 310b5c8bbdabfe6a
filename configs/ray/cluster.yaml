# A Ray cluster of machines you already have (Ray's "local" node provider: no cloud account),
# for `ray up configs/ray/cluster.yaml` from the repository root. Replace the IPs, the user
# and the key; every machine needs python3 and SSH access. The repository is copied to each
# node and installed with the rl and ray extras. See docs/DISTRIBUTED.md.
cluster_name: uav-dispatch

provider:
  type: local
  head_ip: 192.0.2.10
  worker_ips: [192.0.2.11, 192.0.2.12]

auth:
  ssh_user: ubuntu
  ssh_private_key: ~/.ssh/id_ed25519

min_workers: 2
max_workers: 2

file_mounts:
  ~/uav-dispatch: .

setup_commands:
  - python3 -m venv ~/uav-venv
  - ~/uav-venv/bin/pip install -q torch==2.13.0
  - ~/uav-venv/bin/pip install -q -e "~/uav-dispatch[rl,ray]"

head_start_ray_commands:
  - ~/uav-venv/bin/ray stop
  - ~/uav-venv/bin/ray start --head --port=6379 --dashboard-host=0.0.0.0 --autoscaling-config=~/ray_bootstrap_config.yaml

worker_start_ray_commands:
  - ~/uav-venv/bin/ray stop
  - ~/uav-venv/bin/ray start --address=$RAY_HEAD_IP:6379
