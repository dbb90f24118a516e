# Ray cluster launcher (`ray up deploy/cluster.yaml`): a head node plus autoscaling CPU workers.
# Every node installs this repository with its pinned dependencies; the store lives in object storage
# (point `--store` or the run config's `store:` at it, e.g. s3://my-bucket/lowthrust/europa.zarr; add s3fs or
# gcsfs to setup_commands for the scheme you use).
cluster_name: lowthrust
max_workers: 32
upscaling_speed: 1.0
idle_timeout_minutes: 10

provider:
  type: aws
  region: us-west-2
  cache_stopped_nodes: false

auth:
  ssh_user: ubuntu

available_node_types:
  head:
    resources: {}
    node_config:
      InstanceType: m6i.2xlarge
      ImageId: ami-0aff18ec83b712f05        # Ubuntu 22.04; any image with Python 3.11 works
  cpu_worker:
    min_workers: 0
    max_workers: 32
    resources: {}
    node_config:
      InstanceType: c6i.8xlarge
      ImageId: ami-0aff18ec83b712f05

head_node_type: head

file_mounts:
  /home/ubuntu/lowthrust: .

setup_commands:
  - sudo apt-get update -y && sudo apt-get install -y python3.11 python3.11-venv
  - cd ~/lowthrust && python3.11 -m venv .venv && .venv/bin/pip install -q -e '.[test]' s3fs
  - echo 'export PATH=$HOME/lowthrust/.venv/bin:$PATH' >> ~/.bashrc

# Token auth (Ray 2.61 default): the head writes ~/.ray/auth_token; copy it to where you submit from.
head_start_ray_commands:
  - ray stop
  - ulimit -n 65536; ~/lowthrust/.venv/bin/ray start --head --port=6379 --dashboard-host=127.0.0.1
    --autoscaling-config=~/ray_bootstrap_config.yaml --disable-usage-stats

worker_start_ray_commands:
  - ray stop
  - ulimit -n 65536; ~/lowthrust/.venv/bin/ray start --address=$RAY_HEAD_IP:6379 --disable-usage-stats
