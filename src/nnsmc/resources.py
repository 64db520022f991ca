"""What the machine can give a run: the memory a trajectory may take, read before any work."""

from __future__ import annotations

import os
import resource
from pathlib import Path

from .errors import InputError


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


def check_trajectory_fits(n_rows: int, width: int, what: str = "the run") -> None:
    """Refuse a trajectory of ``n_rows`` x ``width`` floats that cannot be held, before any work.

    A run keeps its rows as float64 (8 bytes each) and joins its stretches once at the end,
    so it needs up to twice that; ``trajectory.csv`` is then written in chunks.
    """
    need = 2 * 8 * n_rows * width
    room = available_memory()
    if room is not None and need > room:
        raise InputError(f"{what} needs about {need / 2**20:,.0f} MiB for its trajectory ({n_rows:,} rows x {width} "
                         f"columns) and {room / 2**20:,.0f} MiB are available: shorten duration or raise dt")
