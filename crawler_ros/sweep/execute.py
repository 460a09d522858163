"""Run a sweep's missing chunks: in this process, on a local process pool, or on Dask.

Locally the default is a ``ProcessPoolExecutor`` with one process per core: chunks are
coarse, CPU-bound and independent, with a few hundred bytes in and a few kB out, so a plain
pool has nothing to lose against Dask's local scheduler and needs no optional package and
no cluster start-up (a LocalCluster takes seconds to come up). ``--scheduler`` hands the
same chunk function to a Dask distributed cluster. Only the parent process writes files.

The pool's workers end with the sweep: each arms the kernel's death signal and a watchdog
(``crawler_ros.processes``), ignores Ctrl-C (the parent handles it and stops them), and an
interrupted or failed sweep kills the workers still computing rather than wait for them.
"""

from __future__ import annotations

import asyncio
import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, CancelledError, Future, ProcessPoolExecutor, wait
from multiprocessing.context import BaseContext
from typing import TYPE_CHECKING, Any, TypeVar

from ..processes import exit_with_parent
from .compute import compute_chunk
from .spec import SpecError, Sweep
from .store import SweepDir

if TYPE_CHECKING:  # the sweep extra, imported when a scheduler is given
    from distributed import Client
    from distributed import Future as DaskFuture
    from distributed.security import Security

T = TypeVar("T")
#: A chunk in flight: a local pool's future or a Dask one.
F = TypeVar("F")

#: A chunk's columns (``compute_chunk``: numpy arrays by name), and what stores them.
Columns = dict[str, Any]
Done = Callable[[int, Columns], None]
#: Chunks in flight per worker: enough to keep every worker busy, bounded in memory.
IN_FLIGHT_PER_WORKER = 3
#: Memory a local worker may take: an interpreter with numpy and the solver (about 50 MB)
#: plus its largest chunk (65,536 points of N = 8 with per-segment lists peaked at 146 MB,
#: measured); the worker count is capped so that this much per worker is available.
WORKER_BYTES = 200 << 20
#: How long connecting to a Dask scheduler may take by default, in all (seconds): Dask's
#: own connect timeout; a scheduler on the same network answers in well under a second.
CONNECT_SECONDS = 30.0
#: Address schemes ``--scheduler`` takes (a bare HOST:PORT is tcp, as in Dask).
SCHEMES = ("tcp", "tls")


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _available_memory() -> int | None:
    """Bytes of memory available to new processes (Linux's MemAvailable), or None."""
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f.read(1 << 16).splitlines():
                if line.startswith(b"MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def max_workers() -> tuple[int, str]:
    """The most local workers worth starting, and why: the cores this process may run on
    (a chunk is CPU-bound: more processes than cores only share them, each with its own
    memory), fewer if the available memory does not hold ``WORKER_BYTES`` for each."""
    cores = default_workers()
    memory = _available_memory()
    by_memory = cores if memory is None else max(1, memory // WORKER_BYTES)
    if memory is not None and by_memory < cores:
        return by_memory, (f"the available memory, {memory / 2**30:.1f} GiB, holds "
                           f"{by_memory} workers of up to {WORKER_BYTES >> 20} MB")
    return cores, (f"the cores this process may run on; chunks are CPU-bound, so more "
                   f"processes than cores only share them, at up to {WORKER_BYTES >> 20} MB "
                   f"each")


def check_workers(workers: int | None) -> int:
    """The local worker count to use: ``workers``, or by default ``max_workers()``; a count
    below 1 or above the cap is refused in one line that says why."""
    cap, why = max_workers()
    if workers is None:
        return cap
    if workers < 1:
        raise SpecError("--workers", f"must be >= 1, got {workers}")
    if workers > cap:
        raise SpecError("--workers", f"at most {cap} here ({why}), got {workers}")
    return workers


# -- Dask ----------------------------------------------------------------------------------


def _security(address: str) -> Security:
    """Dask's ``Security`` for ``address``: from Dask's configuration, which a tls://
    scheduler needs (its CA, and this client's certificate and key)."""
    from distributed.security import Security

    security = Security()
    # (set from Dask's configuration into Security's __slots__, which its class leaves out)
    if address.startswith("tls://") and not getattr(security, "tls_ca_file", None):
        raise SpecError("--scheduler", "tls:// needs Dask's TLS settings: set "
                        "DASK_DISTRIBUTED__COMM__TLS__CA_FILE, ..._CLIENT__CERT and "
                        "..._CLIENT__KEY (or distributed.comm.tls in a Dask config file; "
                        "docs/atlas.md)")
    return security


def _check_address(address: str) -> str:
    scheme = address.split("://", 1)[0] if "://" in address else "tcp"
    if scheme not in SCHEMES:
        raise SpecError("--scheduler", f"{address[:200]!r}: the schemes taken are "
                                       f"{', '.join(s + '://' for s in SCHEMES)}")
    return address if "://" in address else f"tcp://{address}"


def _refused(e: BaseException | None) -> bool:
    """Whether a connection error was a refusal (nothing listens), down its causes."""
    for _ in range(8):
        if e is None:
            return False
        if isinstance(e, ConnectionRefusedError) or "ConnectionRefusedError" in str(e):
            return True
        e = e.__cause__ or e.__context__
    return False


def _not_dask(address: str, e: BaseException) -> SpecError:
    return SpecError("--scheduler", f"{address[:200]} is not a Dask scheduler (the handshake "
                                    f"failed: {type(e).__name__}: "
                                    f"{' '.join(str(e).split())[:200]})")


def _listening(address: str, seconds: float) -> None:
    """A plain TCP connection first: a refusal is said at once, whatever the load (Dask's
    own connect retries a refused port until its timeout, for a scheduler starting up, and
    at the end may no longer say it was refused)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if not parts.hostname or not parts.port:
        return  # Dask says what is wrong with the address
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=seconds).close()
    except ConnectionRefusedError:
        raise SpecError("--scheduler", f"nothing listens at {address[:200]} "
                                       f"(connection refused)") from None
    except OSError:
        pass  # silent, filtered or slow: the handshake's deadline says so


async def _handshake(address: str, seconds: float, security: Security) -> None:
    """Connect and complete Dask's handshake, which Dask itself does without a timeout (a
    port that accepts and stays silent would hold it forever). A refused connection fails
    after the first second (Dask retries it until its timeout, for a scheduler starting)."""
    from distributed.comm.core import CommClosedError, connect

    args = security.get_connection_args("client")
    loop = asyncio.get_running_loop()
    end = loop.time() + seconds
    await loop.run_in_executor(None, _listening, address, min(5.0, seconds))
    for attempt in (min(1.0, seconds), None):
        left = end - loop.time()
        if left <= 0:
            raise TimeoutError
        try:
            comm = await asyncio.wait_for(connect(address, timeout=attempt or left, **args),
                                          left)
            break
        except TimeoutError:  # the whole time went: silent, or a firewall drops packets
            raise
        except CommClosedError as e:  # connected, then closed: not Dask
            raise _not_dask(address, e) from None
        except OSError as e:  # no connection within the attempt's time
            if _refused(e):
                raise SpecError("--scheduler", f"nothing listens at {address[:200]} "
                                               f"(connection refused)") from None
            if attempt is None:
                raise TimeoutError from None
        except Exception as e:  # noqa: BLE001 - what a peer sent broke Dask's reader (an
            # HTTP answer read as frame lengths gives a MemoryError of exabytes)
            raise _not_dask(address, e) from None
    await comm.close()


def _within(seconds: float, work: Callable[[], T], abandon: Callable[[T], None]) -> T:
    """``work()`` in a daemon thread, given ``seconds``: its result, its exception, or
    TimeoutError (then ``abandon`` gets its result, should it come after all)."""
    results: list[T] = []
    errors: list[BaseException] = []
    gave_up = threading.Event()
    lock = threading.Lock()

    def run() -> None:
        try:
            result = work()
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
            errors.append(e)
            return
        with lock:
            if gave_up.is_set():
                abandon(result)
            else:
                results.append(result)

    thread = threading.Thread(target=run, name="dask-connect", daemon=True)
    thread.start()
    thread.join(seconds)
    with lock:
        if thread.is_alive() or not (results or errors):
            gave_up.set()
            raise TimeoutError
    if errors:
        raise errors[0]
    return results[0]


def connect(address: str, seconds: float = CONNECT_SECONDS) -> Client:
    """A Dask client of the scheduler at ``address`` whose workers run this crawler_ros,
    within ``seconds`` in all (connect, handshake, the workers' check); else SpecError in
    one line."""
    try:
        from distributed import Client
    except ImportError:
        raise SpecError("--scheduler", "needs dask and distributed: pip install "
                                       "'crawler_ros[sweep]'") from None
    address = _check_address(address)
    security = _security(address)
    start = time.monotonic()

    def work() -> Client:
        asyncio.run(_handshake(address, seconds, security))
        left = max(1.0, seconds - (time.monotonic() - start))
        client = Client(address, timeout=left, security=security)
        try:
            _check_workers(client)
        except BaseException:
            client.close()
            raise
        return client

    try:
        return _within(seconds, work, lambda c: c.close())
    except SpecError:
        raise
    except TimeoutError:
        raise SpecError("--scheduler", f"no Dask scheduler answered at {address[:200]} within "
                                       f"{seconds:g} s (--connect-timeout): the port does not "
                                       f"speak Dask, or a firewall drops the connection"
                        ) from None
    except (OSError, ValueError, TypeError) as e:
        raise SpecError("--scheduler", f"cannot reach {address[:200]}: "
                                       f"{' '.join(str(e).split())[:300] or type(e).__name__}"
                        ) from None


def _worker_version() -> str:
    from .. import __version__

    return __version__


def _check_workers(client: Client) -> None:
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


# -- running -------------------------------------------------------------------------------


def run_sweep(out: SweepDir, workers: int | None = None, scheduler: str | Client | None = None,
              on_chunk: Callable[[int], None] | None = None,
              stored: set[int] | None = None) -> int:
    """Compute and store every chunk not yet stored; return how many were computed.

    ``scheduler``: a Dask scheduler address or a connected ``distributed.Client`` (which
    stays open); None runs locally on ``workers`` processes (default and cap:
    ``max_workers()``). ``stored``: ``out.done_chunks()`` if the caller has it already
    (each call reads and checks every stored chunk).
    """
    sweep = out.sweep
    if stored is None:
        stored = out.done_chunks()
    todo = [k for k in range(sweep.chunks) if k not in stored]

    def done(k: int, columns: Columns) -> None:
        out.store_chunk(k, columns)
        if on_chunk is not None:
            on_chunk(len(sweep.chunk_range(k)))

    if not todo:
        return 0
    try:
        if scheduler is not None:
            _on_dask(sweep, todo, scheduler, done)
            return len(todo)
        count = check_workers(workers)
        if count == 1 or len(todo) == 1:
            for k in todo:
                done(k, compute_chunk(sweep, k))
        else:
            _on_pool(sweep, todo, min(count, len(todo)), done)
    except BaseException:  # a stop signal, a failed chunk, a lost cluster: keep what is done
        out.keep_held()
        raise
    return len(todo)


def _windowed(submit: Callable[[int], F], todo: Iterable[int], window: int,
              wait_any: Callable[[set[F]], tuple[set[F], set[F]]],
              result: Callable[[F], Columns], done: Done) -> None:
    """Keep ``window`` chunks in flight; store each as it finishes."""
    pending: dict[F, int] = {}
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


def _pool_worker(parent: int) -> None:
    """A pool worker's start: end with the parent; Ctrl-C is the parent's to handle (the
    terminal sends it to every process of the group); SIGTERM/SIGHUP end the worker."""
    exit_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for s in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


def _pool_context() -> BaseContext:
    """Workers forked from this process (Linux: fast, and their parent is this process, which
    the death signal needs); spawned elsewhere."""
    return multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")


def _kill_workers(pool: ProcessPoolExecutor) -> None:
    """Kill the pool's processes now (an interrupted sweep does not wait for its chunks)."""
    kill = getattr(pool, "kill_workers", None)  # Python 3.14
    if kill is not None:
        kill()
        return
    for p in list(getattr(pool, "_processes", {}).values()):  # before 3.14: no public way
        if p.is_alive():
            p.kill()


def _on_pool(sweep: Sweep, todo: list[int], workers: int, done: Done) -> None:
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_pool_context(),
                               initializer=_pool_worker, initargs=(os.getpid(),))
    finished = False
    try:
        _windowed(lambda k: pool.submit(compute_chunk, sweep, k), todo,
                  IN_FLIGHT_PER_WORKER * workers,
                  lambda fs: wait(fs, return_when=FIRST_COMPLETED),
                  Future.result, done)
        finished = True
    finally:
        if not finished:  # interrupted, or a chunk failed: the chunks in flight are lost
            _kill_workers(pool)
        pool.shutdown(wait=True, cancel_futures=True)


def _on_dask(sweep: Sweep, todo: list[int], scheduler: str | Client, done: Done) -> None:
    from distributed import wait as dask_wait

    client = connect(scheduler) if isinstance(scheduler, str) else scheduler
    try:
        workers = max(1, len(client.scheduler_info().get("workers", {})))
        shared = client.scatter(sweep, broadcast=True)  # sent once, not with every task
        prefix = f"crawler-sweep-{sweep.digest[:12]}"

        def submit(k: int) -> DaskFuture[Columns]:
            return client.submit(compute_chunk, shared, k, key=f"{prefix}-{k}", retries=2)

        def lost(e: BaseException) -> SpecError:
            return SpecError("--scheduler", f"lost the Dask cluster ({type(e).__name__}: "
                                            f"{' '.join(str(e).split())[:200]}); the chunks "
                                            f"stored are kept: run the same command again "
                                            f"to resume")

        def wait_any(fs: set[DaskFuture[Columns]]
                     ) -> tuple[set[DaskFuture[Columns]], set[DaskFuture[Columns]]]:
            try:
                r = dask_wait(list(fs), return_when="FIRST_COMPLETED")
            except (CancelledError, asyncio.CancelledError, OSError, TimeoutError) as e:
                raise lost(e) from None
            return set(r.done), set(r.not_done)

        def result(f: DaskFuture[Columns]) -> Columns:
            try:
                out: Columns = f.result()
            except (CancelledError, asyncio.CancelledError, OSError, TimeoutError) as e:
                raise lost(e) from None
            f.release()
            return out

        _windowed(submit, todo, IN_FLIGHT_PER_WORKER * workers, wait_any, result, done)
    finally:
        if client is not scheduler:
            client.close()


def connect_seconds(value: float) -> float:
    """A ``--connect-timeout`` value, checked."""
    if not (math.isfinite(value) and 0 < value <= 3600):
        raise SpecError("--connect-timeout", f"must be > 0 and at most 3600 s, got {value!r}")
    return value
