"""Running a sweep's chunks: in this process, on local processes, or on a Dask cluster.

A task is one chunk of one controller (:func:`nnsmc.sweep.engine.run_chunk`):
it receives the spec as plain data and returns its table columns, which this
process writes as a part file.  A chunk's result does not depend on where it
ran, so the table is the same with 1 worker, with many, or on a cluster (on
machines with the same software; docs/sweeps.md).

* ``workers = 1``: the chunks run here, one after another;
* ``workers > 1`` (default: every core): a :class:`concurrent.futures.ProcessPoolExecutor`
  with the ``spawn`` start method (no server to start);
* ``scheduler = "tcp://HOST:PORT"``: a :class:`distributed.Client` connected to an
  existing Dask scheduler; every worker of the cluster needs nnsmc installed.

Progress (:mod:`.progress`): a chunk run here reports to the display directly; a
local worker process puts ``(controller, chunk, done)`` on one queue that this
process drains every :data:`POLL_S`; a Dask chunk reports when it is done.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator, TextIO

from ..errors import InputError
from .engine import run_chunk
from .progress import SweepProgress
from .spec import SweepSpec
from .store import ResultStore

CONNECT_TIMEOUT = 10.0  # s for the Dask handshake once the port answers (a refused port fails at once)
POLL_S = 0.1  # s between two looks at the workers' progress queue (chosen: well under the display's 0.2 s)
ChunkReport = Callable[[str, int, float], None]
_PROGRESS_QUEUE: Any = None  # a local worker's queue to the sweep's process (set by _init_worker)


def connect(address: str, timeout: float = CONNECT_TIMEOUT):
    """A :class:`distributed.Client` on ``address``; an unreachable one is bad input (status 2)."""
    if "://" not in address:
        raise InputError(f"--scheduler {address!r} is not allowed: write tcp://HOST:PORT")
    try:
        from distributed import Client
    except ImportError:  # pragma: no cover - a declared dependency
        raise InputError("--scheduler needs dask.distributed: pip install 'dask[distributed]'") from None
    _probe(address, timeout)
    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s ({type(exc).__name__})") from None
    except ValueError as exc:
        raise InputError(f"--scheduler {address!r} is not allowed: {exc}") from None


def _probe(address: str, timeout: float) -> None:
    """A refused or unresolvable tcp:// address fails now (distributed would retry until its timeout)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme not in ("tcp", "tls") or not parts.hostname or not parts.port:
        if parts.scheme in ("tcp", "tls"):
            raise InputError(f"--scheduler {address!r} is not allowed: write tcp://HOST:PORT")
        return  # another transport (inproc://, ucx://): let distributed judge it
    try:
        socket.create_connection((parts.hostname, parts.port), timeout=min(timeout, 2.0)).close()
    except OSError as exc:
        raise InputError(f"cannot reach the Dask scheduler at {address}: {exc.strerror or type(exc).__name__}") from None


def _init_worker(progress_queue: Any = None) -> None:
    global _PROGRESS_QUEUE
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # the batches are elementwise; no BLAS threads
    if progress_queue is not None:
        progress_queue.cancel_join_thread()  # at exit, never wait to flush a progress message
    _PROGRESS_QUEUE = progress_queue
    _exit_with_parent(os.getppid())


def _pool_chunk(canonical: dict[str, Any], controller: str, chunk: int, nthread: int,
                plugins: tuple[str, ...]) -> dict[str, list]:
    """:func:`run_chunk` in a local worker process, reporting on the sweep's progress queue."""
    q = _PROGRESS_QUEUE
    report = None if q is None else (lambda done: q.put((controller, chunk, done)))
    return run_chunk(canonical, controller, chunk, nthread, plugins, report=report)


def _exit_with_parent(parent: int, period: float = 0.5) -> None:
    """End this worker process when ``parent`` is gone (a ``kill -9`` of the sweep leaves its
    workers blocked on a pipe that nobody reads; their exit also ends multiprocessing's
    resource tracker, which lives as long as a process holds its pipe)."""
    import threading

    def watch() -> None:
        while True:
            time.sleep(period)
            if os.getppid() != parent:  # re-parented: the sweep died
                os._exit(1)

    threading.Thread(target=watch, name="nnsmc-parent-watch", daemon=True).start()


@dataclass
class SweepSummary:
    """What :func:`run_sweep` did."""

    out: Path
    runs: int
    ran: int
    skipped: int
    elapsed_s: float
    trial_steps: int

    @property
    def steps_per_s(self) -> float:
        return self.trial_steps / self.elapsed_s if self.elapsed_s > 0 else 0.0


def default_workers() -> int:
    return max(1, os.cpu_count() or 1)


def run_sweep(spec: SweepSpec, out: str | Path, *, workers: int | None = None, client: Any = None,
              progress: bool = True, nthread: int | None = None, progress_stream: TextIO | None = None,
              bar: bool | None = None) -> SweepSummary:
    """Run every missing chunk of ``spec`` into ``out`` and rebuild ``results.parquet``.

    Parameters
    ----------
    workers : int, optional
        Local processes (default every core); ignored with ``client``.
    client : distributed.Client, optional
        Run the chunks on this Dask cluster (see :func:`connect`).
    nthread : int, optional
        Threads of each MuJoCo batch (default: cores / workers; 1 on a cluster).
    progress : bool
        Show the sweep's progress (:class:`~nnsmc.sweep.progress.SweepProgress`) on
        ``progress_stream`` (default stderr): a bar on a terminal (``bar`` forces
        either form), else one-line updates.
    """
    import sys

    from .batch_controllers import compiled_law_of

    spec.check_start()  # before anything is written
    for c in spec.controllers:
        if not compiled_law_of(c):
            print(f"sweep: {c} has no compiled law, so its trials take the slow path: each runs alone through "
                  f"nnsmc run's Python loop in the worker processes (nnsmc.laws.compiled_law makes a law batched)",
                  file=sys.stderr)
    store = ResultStore(out, spec)
    store.open()
    done = store.finished()
    todo = [(c, k) for k in range(spec.n_chunks()) for c in spec.controllers if (c, k) not in done]
    size = {k: len(spec.chunk_indices(k)) for k in range(spec.n_chunks())}
    total = spec.n * len(spec.controllers)
    skipped = sum(size[k] for _, k in done)
    workers = default_workers() if workers is None else workers
    if nthread is None:
        nthread = 1 if client is not None else max(1, (os.cpu_count() or 1) // max(1, min(workers, len(todo) or 1)))
    steps = spec.n_steps
    t0 = time.perf_counter()
    # the first chunk's first step compiles (or loads) the kernels: seconds of silence, announced first
    shown = SweepProgress(total, skipped, steps, stream=progress_stream, bar=bar, announce=True) \
        if progress and todo else None
    ran = 0
    try:
        for (c, k), cols in _results(spec, todo, workers, client, nthread, shown.chunk if shown else None):
            store.write_part(c, k, cols)
            ran += size[k]
            if shown is not None:
                shown.chunk_done(c, k, size[k])
    finally:
        if shown is not None:
            shown.close()
        store.rebuild()
    return SweepSummary(Path(out), total, ran, skipped, time.perf_counter() - t0, ran * steps)


def _results(spec: SweepSpec, todo: list[tuple[str, int]], workers: int, client: Any, nthread: int,
             report: ChunkReport | None = None) -> Iterator[tuple[tuple[str, int], dict[str, list]]]:
    from ..plugins import configured

    canonical = spec.canonical()
    plugins = tuple(configured())  # a worker (a Dask one too) imports them before it looks a controller up
    if not todo:
        return
    if client is not None:
        from distributed import as_completed

        prefix = spec.digest()[:12]
        futures = {client.submit(run_chunk, canonical, c, k, nthread, plugins, pure=False, key=f"nnsmc-sweep-{prefix}-{c}-{k}"): (c, k)
                   for c, k in todo}
        try:
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
        finally:
            for fut in futures:
                fut.cancel()
        return
    if workers <= 1 or len(todo) == 1:
        for c, k in todo:
            here = None if report is None else (lambda done, c=c, k=k: report(c, k, done))
            yield (c, k), run_chunk(spec, c, k, nthread, plugins, report=here)
        return
    import multiprocessing as mp
    import queue as queue_mod

    ctx = mp.get_context("spawn")
    progress_queue = ctx.Queue() if report is not None else None
    pool = ProcessPoolExecutor(max_workers=min(workers, len(todo)), mp_context=ctx,
                               initializer=_init_worker, initargs=(progress_queue,))

    def drain() -> None:
        while progress_queue is not None:
            try:
                c, k, done = progress_queue.get_nowait()
            except queue_mod.Empty:
                return
            report(c, k, done)  # type: ignore[misc]

    try:
        # at most 2 chunks queued per worker: a killed sweep has few half-done chunks
        pending: dict[Any, tuple[str, int]] = {}
        queue = list(todo)
        limit = 2 * min(workers, len(todo))
        while queue or pending:
            while queue and len(pending) < limit:
                c, k = queue.pop(0)
                pending[pool.submit(_pool_chunk, canonical, c, k, nthread, plugins)] = (c, k)
            finished, _ = wait(pending, timeout=POLL_S if progress_queue is not None else None,
                               return_when=FIRST_COMPLETED)
            drain()
            for fut in finished:
                key = pending.pop(fut)
                yield key, fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        if progress_queue is not None:
            progress_queue.close()
            progress_queue.cancel_join_thread()
