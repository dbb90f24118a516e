# Runtime environment for `ray job submit --runtime-env deploy/runtime_env.yaml --working-dir . -- ...` on a
# cluster whose nodes already have the pinned dependencies (deploy/cluster.yaml installs them).
# The working directory carries the code and configs/; .gitignore'd paths (.venv, out/) are not uploaded.
env_vars:
  OMP_NUM_THREADS: "1"
