"""Joblib tasks on a Dask cluster: connect to its scheduler, check its workers, run there.

Dask is an optional extra (`pip install -e '.[cluster]'`), imported only when a
scheduler is named. Both the evaluation sweeps (`analysis`) and simulated studies
(`protocols`) run their tasks through joblib, so one `dask_backend` block moves either
from local processes to a cluster without changing a task.
"""

import os
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import metadata

from rig.errors import RigError

ENV = "RIG_DASK_SCHEDULER"  # the scheduler's address when none is given
INSTALL_HINT = "pip install -e '.[cluster]'"
CONNECT_TIMEOUT_S = 10
WORKER_WAIT_S = 30
# what must match between here and every worker for a task to compute the same numbers
SAME_VERSIONS = ("rig-suite", "numpy", "scikit-learn", "joblib", "torch")


class ClusterError(RigError):
    """The Dask cluster cannot be used: Dask missing, no scheduler, no workers, other versions."""


def scheduler_address(given: str | None = None) -> str | None:
    """`given`, else the `RIG_DASK_SCHEDULER` environment variable, else None (run locally)."""
    address = given or os.environ.get(ENV, "").strip()
    return address or None


def require_dask():
    """`dask.distributed.Client`, or a one-line error naming the extra that installs it."""
    try:
        from dask.distributed import Client
    except ImportError as e:
        raise ClusterError(
            f"running on a Dask cluster needs Dask, which is not installed: {INSTALL_HINT}"
        ) from e
    return Client


@contextmanager
def dask_backend(address: str, scatter: list | tuple = ()) -> Iterator[int]:
    """Make joblib run on the cluster at `address` for the block; yield its worker threads.

    `scatter`: objects that many tasks take, sent to every worker once instead of with
    each task. Refuses a scheduler that does not answer, one with no workers, and
    workers whose suite or numeric libraries differ from this machine's.
    """
    from joblib import parallel_config

    client = connect(address)
    try:
        check_workers(client, address)
        cores = sum(client.ncores().values())
        with parallel_config(backend="dask", client=client, scatter=list(scatter)):
            yield cores
    finally:
        client.close()


def connect(address: str):
    """A `dask.distributed.Client` of the scheduler at `address`, with at least one worker."""
    Client = require_dask()
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise ClusterError(
            f"no Dask scheduler answers at {address} ({e}); start one there with "
            "`dask scheduler`, then workers with `dask worker ADDRESS`"
        ) from None
    try:
        client.wait_for_workers(1, timeout=WORKER_WAIT_S)
    except (OSError, TimeoutError) as e:
        client.close()
        raise ClusterError(
            f"the Dask scheduler at {address} has no worker after {WORKER_WAIT_S} s ({e}); "
            f"start one on each machine with `dask worker {address}`"
        ) from None
    return client


def local_versions() -> dict[str, str | None]:
    out: dict[str, str | None] = {}
    for name in SAME_VERSIONS:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def check_workers(client, address: str) -> None:
    """Refuse workers without the suite or with other versions of what computes the numbers."""
    ours = local_versions()
    theirs = client.run(local_versions, on_error="return")
    for worker, versions in sorted(theirs.items()):
        if isinstance(versions, BaseException):
            raise ClusterError(
                f"Dask worker {worker} of {address} cannot run the suite's tasks ({versions!r}): "
                "install rig-suite in the worker's Python environment (the same version as here)"
            )
        differ = [
            f"{k} {versions.get(k)} there, {v} here"
            for k, v in ours.items()
            if v is not None and versions.get(k) != v
        ]
        if differ:
            raise ClusterError(
                f"Dask worker {worker} of {address} has other versions: {'; '.join(differ)}. "
                "Install the same versions on every worker, so that it computes the same numbers"
            )
