# KubeRay RayJob: runs one data-generation config on an ephemeral Ray cluster and tears it down.
# Build the image from this repository (pip install -e . in rayproject/ray:2.61.0-py311), push it, set it below.
apiVersion: ray.io/v1
kind: RayJob
metadata:
  name: lowthrust-europa-training
spec:
  # The image holds the repository at /app (installed with pip install -e .).
  entrypoint: cd /app && python -m cluster.job --config configs/runs/europa_training.yaml --store s3://my-bucket/lowthrust/europa.zarr
  shutdownAfterJobFinishes: true
  ttlSecondsAfterFinished: 600
  rayClusterSpec:
    rayVersion: "2.61.0"
    headGroupSpec:
      rayStartParams:
        dashboard-host: "127.0.0.1"
        num-cpus: "0"               # the driver and the StoreWriter only
      template:
        spec:
          containers:
            - name: ray-head
              image: ghcr.io/example/lowthrust:latest
              env:
                - name: RAY_AUTH_MODE
                  value: token
                - name: RAY_AUTH_TOKEN
                  valueFrom: {secretKeyRef: {name: lowthrust-ray-token, key: auth_token}}
              resources:
                limits: {cpu: "2", memory: 8Gi}
    workerGroupSpecs:
      - groupName: cpu
        replicas: 4
        minReplicas: 0
        maxReplicas: 32
        rayStartParams: {}
        template:
          spec:
            containers:
              - name: ray-worker
                image: ghcr.io/example/lowthrust:latest
                env:
                  - name: RAY_AUTH_MODE
                    value: token
                  - name: RAY_AUTH_TOKEN
                    valueFrom: {secretKeyRef: {name: lowthrust-ray-token, key: auth_token}}
                resources:
                  limits: {cpu: "16", memory: 32Gi}
