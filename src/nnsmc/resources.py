"""What the machine can give a run: where its trajectory is kept (memory or disk), decided before any work."""

from __future__ import annotations

import errno
import os
import resource
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .errors import InputError

SPOOL_BYTES = 256 * 2**20  # chosen: a trajectory larger than this is spooled to disk (about 2.6 M rows x 13 columns)


def _meminfo_available() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _address_space_left() -> int | None:
    """Room under ``ulimit -v`` (RLIMIT_AS), if one is set."""
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        used = int(Path("/proc/self/statm").read_text().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        used = 0
    return max(soft - used, 0)


def _cgroup_left() -> int | None:
    """Room under a cgroup v2 memory limit (containers, batch schedulers), if one is set."""
    base = Path("/sys/fs/cgroup")
    try:
        limit = (base / "memory.max").read_text().strip()
        if limit == "max":
            return None
        return max(int(limit) - int((base / "memory.current").read_text()), 0)
    except (OSError, ValueError):
        return None


def available_memory() -> int | None:
    """Bytes this process can still allocate: the least of what the kernel, ``ulimit -v`` and a cgroup allow."""
    known = [v for v in (_meminfo_available(), _address_space_left(), _cgroup_left()) if v is not None]
    return min(known) if known else None


def _spool_dir(spool_dir: str | Path | None) -> Path:
    """Where a spooled trajectory goes: ``spool_dir`` (its nearest existing ancestor) or the system's temporary directory."""
    d = Path(spool_dir) if spool_dir is not None else Path(tempfile.gettempdir())
    while not d.exists() and d != d.parent:
        d = d.parent
    return d


def _disk_free(directory: Path) -> int | None:
    try:
        return shutil.disk_usage(directory).free
    except OSError:
        return None


def trajectory_place(n_rows: int, width: int, spool_dir: str | Path | None = None,
                     what: str = "the run") -> Path | None:
    """Where a trajectory of ``n_rows`` x ``width`` floats is kept: ``None`` in memory, else the directory
    it is spooled to; refuses (``InputError``) one that fits neither, before any work.

    A trajectory of at most :data:`SPOOL_BYTES` that takes at most half the memory available stays in
    memory.  A larger one goes to an unnamed file on disk, mapped into memory: the kernel writes its
    pages back and drops them, so the run's memory does not grow with its duration.  The map still
    takes address space, so a ``ulimit -v`` must leave room for it.
    """
    need = 8 * n_rows * width
    room = available_memory()
    if need <= SPOOL_BYTES and (room is None or 2 * need <= room):
        return None
    where = _spool_dir(spool_dir)
    free = _disk_free(where)
    space = _address_space_left()
    if (free is None or need <= free) and (space is None or need <= space):
        return where
    if room is None or 2 * need <= room:
        return None
    disk = f"{free / 2**20:,.0f} MiB free on disk at {where}" if free is not None else f"no disk at {where}"
    limit = f", {space / 2**20:,.0f} MiB of address space (ulimit -v)" if space is not None else ""
    raise InputError(f"{what} needs about {need / 2**20:,.0f} MiB for its trajectory ({n_rows:,} rows x {width} "
                     f"columns): {room / 2**20:,.0f} MiB of memory are available, {disk}{limit}: "
                     f"shorten duration or raise dt")


def trajectory_buffer(n_rows: int, width: int, spool_dir: str | Path | None = None,
                      what: str = "the run") -> np.ndarray:
    """An uninitialised ``(n_rows, width)`` float array, in memory or spooled to disk (:func:`trajectory_place`).

    A spooled one is a :class:`numpy.memmap` of a file without a name (``O_TMPFILE``): it
    disappears with the array, even after ``kill -9``.
    """
    where = trajectory_place(n_rows, width, spool_dir, what)
    if where is None:
        return np.empty((n_rows, width))
    fh = tempfile.TemporaryFile(dir=where, prefix=".nnsmc-trajectory-")
    size = 8 * n_rows * width
    try:
        if not reserve(fh.fileno(), size):
            raise InputError(f"{what} needs about {size / 2**20:,.0f} MiB on disk at {where} for its trajectory "
                             f"({n_rows:,} rows x {width} columns), and they are not free")
        return np.memmap(fh, dtype=float, mode="r+", shape=(n_rows, width))
    finally:
        fh.close()  # the map holds the file


def reserve(fd: int, size: int) -> bool:
    """Give the file ``fd`` ``size`` bytes with its blocks reserved now; ``False`` when they are not
    free.  A mapped file's blocks must exist before it is written through the map: a full disk
    (or tmpfs) is then a refusal here, not a SIGBUS on a mapped page later.  On a file system
    without fallocate the file is made sparse instead, filled as it is written."""
    try:
        os.posix_fallocate(fd, 0, size)
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            return False
        os.ftruncate(fd, size)
    return True


def row_chunks(n_rows: int, size: int = 1 << 16):
    """``(first, end)`` of consecutive chunks of ``size`` rows covering ``0 .. n_rows - 1``:
    a pass over a long trajectory with bounded temporaries."""
    for first in range(0, n_rows, size):
        yield first, min(first + size, n_rows)


def check_trajectory_fits(n_rows: int, width: int, what: str = "the run",
                          spool_dir: str | Path | None = None) -> None:
    """Refuse a trajectory of ``n_rows`` x ``width`` floats that can be kept neither in memory nor on disk,
    before any work (:func:`trajectory_place`)."""
    trajectory_place(n_rows, width, spool_dir, what)
