"""Run a sweep's missing chunks: in this process, on a local process pool, or on Dask.

Locally the default is a ``ProcessPoolExecutor`` with one process per core: chunks are
coarse, CPU-bound and independent, with a few hundred bytes in and a few kB out, so a plain
pool has nothing to lose against Dask's local scheduler and needs no optional package and
no cluster start-up (a LocalCluster takes seconds to come up). ``--scheduler`` hands the
same chunk function to a Dask distributed cluster. Only the parent process writes files.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from .compute import compute_chunk
from .spec import SpecError, Sweep
from .store import SweepDir

Done = Callable[[int, dict[str, list[Any]]], None]
#: Chunks in flight per worker: enough to keep every worker busy, bounded in memory.
IN_FLIGHT_PER_WORKER = 3


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def connect(address: str) -> Any:
    """A Dask client of the scheduler at ``address`` (SpecError in one line if unreachable)."""
    try:
        from distributed import Client
    except ImportError:
        raise SpecError("--scheduler", "needs dask and distributed: pip install "
                                       "'crawler_ros[sweep]'") from None
    try:
        return Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as e:
        raise SpecError("--scheduler", f"cannot reach {address}: "
                                       f"{' '.join(str(e).split()) or type(e).__name__}"
                        ) from None


def run_sweep(out: SweepDir, workers: int | None = None, scheduler: str | Any = None,
              on_chunk: Callable[[int], None] | None = None) -> int:
    """Compute and store every chunk not yet stored; return how many were computed.

    ``scheduler``: a Dask scheduler address or a connected ``distributed.Client`` (which
    stays open); None runs locally on ``workers`` processes (default: every core).
    """
    sweep = out.sweep
    todo = [k for k in range(sweep.chunks) if k not in out.done_chunks()]

    def done(k: int, columns: dict[str, list[Any]]) -> None:
        out.write_chunk(k, columns)
        if on_chunk is not None:
            on_chunk(len(sweep.chunk_range(k)))

    if not todo:
        return 0
    if scheduler is not None:
        _on_dask(sweep, todo, scheduler, done)
    elif (workers or default_workers()) == 1 or len(todo) == 1:
        for k in todo:
            done(k, compute_chunk(sweep, k))
    else:
        _on_pool(sweep, todo, workers or default_workers(), done)
    return len(todo)


def _windowed(submit: Callable[[int], Any], todo: Iterable[int], window: int,
              wait_any: Callable[[set[Any]], tuple[set[Any], set[Any]]],
              result: Callable[[Any], dict[str, list[Any]]], done: Done) -> None:
    """Keep ``window`` chunks in flight; store each as it finishes."""
    pending: dict[Any, int] = {}
    it: Iterator[int] = iter(todo)
    for k in it:
        pending[submit(k)] = k
        if len(pending) >= window:
            break
    while pending:
        finished, _ = wait_any(set(pending))
        for f in finished:
            done(pending.pop(f), result(f))
            nxt = next(it, None)
            if nxt is not None:
                pending[submit(nxt)] = nxt


def _on_pool(sweep: Sweep, todo: list[int], workers: int, done: Done) -> None:
    pool = ProcessPoolExecutor(max_workers=workers)
    try:
        _windowed(lambda k: pool.submit(compute_chunk, sweep, k), todo,
                  IN_FLIGHT_PER_WORKER * workers,
                  lambda fs: wait(fs, return_when=FIRST_COMPLETED),  # type: ignore[arg-type,return-value]
                  Future.result, done)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _worker_version() -> str:
    from .. import __version__

    return __version__


def _check_workers(client: Any) -> None:
    """Every worker runs this crawler_ros version (else results could differ silently)."""
    try:
        versions = client.run(_worker_version)
    except Exception as e:  # noqa: BLE001 - e.g. crawler_ros not installed on a worker
        raise SpecError("--scheduler", f"the workers cannot run crawler_ros: "
                                       f"{type(e).__name__}: {' '.join(str(e).split())}"
                        ) from None
    if not versions:  # dask-jobqueue workers may join later: say why nothing happens
        print("sweep: the scheduler has no workers yet; waiting for some", file=sys.stderr)
    mine = _worker_version()
    other = sorted({v for v in versions.values() if v != mine})
    if other:
        raise SpecError("--scheduler", f"workers run crawler_ros {', '.join(other)}, "
                                       f"this is {mine}")


def _on_dask(sweep: Sweep, todo: list[int], scheduler: str | Any, done: Done) -> None:
    from distributed import wait as dask_wait

    client = connect(scheduler) if isinstance(scheduler, str) else scheduler
    try:
        _check_workers(client)
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        shared = client.scatter(sweep, broadcast=True)  # sent once, not with every task
        prefix = f"crawler-sweep-{sweep.digest[:12]}"

        def submit(k: int) -> Any:
            return client.submit(compute_chunk, shared, k, key=f"{prefix}-{k}", retries=2)

        def wait_any(fs: set[Any]) -> tuple[set[Any], set[Any]]:
            r = dask_wait(list(fs), return_when="FIRST_COMPLETED")
            return set(r.done), set(r.not_done)

        def result(f: Any) -> dict[str, list[Any]]:
            out = f.result()
            f.release()
            return out

        _windowed(submit, todo, IN_FLIGHT_PER_WORKER * workers, wait_any, result, done)
    finally:
        if client is not scheduler:
            client.close()
