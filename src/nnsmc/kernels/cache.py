"""When the compiled core's cached machine code is dropped: after any edit of any of its files.

numba writes a kernel's machine code next to its source (``cache=True``) and decides whether it
is stale from that one file: the index stores the file's modification time and size.  A kernel
compiled with kernels of other files inside it (the loops hold the laws, the laws the dynamics)
would keep its old machine code after an edit of one of those files, and silently compute the
old law.  So this package keeps one digest of all its sources beside numba's files, and when the
digest differs from the one the cache was written under, drops every cached kernel of the package
before any is loaded: a few seconds of compilation after an edit, never stale code.

Processes that start at the same time after an edit may each drop the files (a kernel is then
compiled twice, no more); numba itself treats an index whose data file has gone as a miss.  A
process that is still running the old sources when the new ones land may write old machine code
under a digest that says new; restart it, or delete the ``__pycache__`` folder.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

STAMP = "nnsmc-kernels.sha256"  # the digest the cached files were written under, beside them


def sources_digest(package_dir: Path) -> str:
    """SHA-256 of the names and bytes of every ``*.py`` file of ``package_dir``, in name order."""
    h = hashlib.sha256()
    for f in sorted(package_dir.glob("*.py")):
        h.update(f.name.encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def drop_stale(cache_dir: Path, package_dir: Path) -> bool:
    """Delete the cached kernels of every module of ``package_dir`` in ``cache_dir`` unless they
    were written under the current sources' digest; returns whether it dropped them.

    Must run before the first kernel is called: numba reads an index only when it compiles.
    A folder this process cannot write is left alone (numba then keeps its code in memory).
    """
    digest = sources_digest(package_dir)
    stamp = cache_dir / STAMP
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass
    stems = {f.stem for f in package_dir.glob("*.py")}  # numba's files start with their module's name
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        for f in cache_dir.iterdir():
            if f.suffix in (".nbi", ".nbc") and f.name.split(".", 1)[0] in stems:
                f.unlink(missing_ok=True)
        part = cache_dir / f"{STAMP}.{os.getpid()}"
        part.write_text(digest)
        os.replace(part, stamp)
    except OSError:
        pass
    return True
