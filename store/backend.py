"""What a process that opens a store at an object-store URL takes from its environment: the endpoint and the
credentials fsspec's backends read (s3fs/botocore: AWS_*, e.g. AWS_ENDPOINT_URL for MinIO or another
S3-compatible server; gcsfs: GOOGLE_*; adlfs: AZURE_STORAGE_*; fsspec itself: FSSPEC_<PROTOCOL>_<OPTION>).
A run that joins a cluster (--address) hands these to its actors as the job's runtime env, so the writer on
another node opens the same bucket as the driver that checked it. Paths among them (credential files) must
exist on every node."""
from __future__ import annotations

import os

PREFIXES = ("AWS_", "FSSPEC_", "GOOGLE_", "GCSFS_", "AZURE_STORAGE_")


def store_env(url: str) -> dict[str, str]:
    """The environment variables that configure access to the store at url ({} for a local path)."""
    if "://" not in url or url.startswith("file://"):
        return {}
    return {k: v for k, v in os.environ.items() if k.startswith(PREFIXES)}
