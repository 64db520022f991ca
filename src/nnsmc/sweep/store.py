"""A sweep's output directory: manifest, part files, ``results.parquet``.

::

    DIR/manifest.json      the resolved spec, its SHA-256, versions; written first
    DIR/spec.toml          the resolved spec as TOML (replays use it)
    DIR/parts/<controller>.<chunk>.parquet   one finished chunk, written atomically
    DIR/results.parquet    every finished run, sorted by (controller, index)

Every file is written to a temporary name and renamed, so a sweep killed at any
moment leaves only complete files.  Started again with the same arguments (the
same digest) it runs only the chunks that have no part file; with other
arguments it is refused.  ``results.parquet`` is rebuilt from the parts (sorted
by the spec's controller order, then index) during the sweep and at its end,
so a finished sweep's table does not depend on the order in which chunks
finished, on the number of workers, or on interruptions.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from .. import outputs
from ..errors import InputError, RunFailed
from ..versions import versions
from .engine import TIMING_COLUMNS, result_columns
from .spec import SweepSpec

MANIFEST = "manifest.json"
SPEC_FILE = "spec.toml"
PARTS = "parts"
RESULTS = "results.parquet"
FORMAT = 1


def schema(spec: SweepSpec):
    """The Arrow schema of the results (explicit, so that all-null columns keep their type)."""
    import pyarrow as pa

    types: dict[str, Any] = {"controller": pa.string(), "plant": pa.string(), "index": pa.int64(),
                             "seed": pa.uint64(), "chunk": pa.int64(), "reason": pa.string(),
                             "success": pa.bool_(), "failure": pa.string(), "chunk_wall_s": pa.float64(),
                             "worker": pa.string(), "diverged": pa.bool_()}
    for name in result_columns(spec):
        types.setdefault(name, pa.float64())
    return pa.schema([(name, types[name]) for name in result_columns(spec)])


def _atomic(path: Path, write) -> None:
    outputs.write_with(path, write)


class ResultStore:
    """The output directory of one sweep (see the module docstring)."""

    def __init__(self, out: str | Path, spec: SweepSpec) -> None:
        self.out = Path(out)
        self.spec = spec
        self.parts = self.out / PARTS
        self.schema = schema(spec)
        self._last_rebuild = 0.0

    # --- manifest ------------------------------------------------------------------
    def open(self) -> None:
        """Create the directory or check that it holds this very sweep."""
        out, spec = self.out, self.spec
        if out.exists() and not out.is_dir():
            raise InputError(f"output path {out} exists and is not a directory")
        manifest = out / MANIFEST
        if manifest.is_file():
            old = outputs.read_json(manifest)
            if old.get("digest") != spec.digest():
                raise InputError(f"{out} holds another sweep (different {_differences(old.get('spec', {}), spec.canonical())}); "
                                 f"restart with the same arguments, or use another --out")
        elif out.is_dir() and any(p for p in out.iterdir() if not p.name.startswith(".")):
            raise InputError(f"output directory {out} is not empty and holds no sweep manifest")
        try:
            self.parts.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create output directory {out}: {exc.strerror}") from None
        if not manifest.is_file():
            outputs.write_atomic(out / SPEC_FILE, spec.to_toml())
            outputs.write_json(manifest, {"format": FORMAT, "digest": spec.digest(), "spec": spec.canonical(),
                                          "timing_columns": list(TIMING_COLUMNS), "versions": versions(),
                                          "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        for stale in list(self.parts.glob(".*.tmp")) + list(out.glob(".*.tmp")):
            stale.unlink(missing_ok=True)  # left by a killed sweep; never a finished file

    # --- parts ---------------------------------------------------------------------
    def part_path(self, controller: str, chunk: int) -> Path:
        return self.parts / f"{controller}.{chunk:06d}.parquet"

    def finished(self) -> set[tuple[str, int]]:
        """The ``(controller, chunk)`` pairs that have a complete part file."""
        import pyarrow.parquet as pq

        done = set()
        for c in self.spec.controllers:
            for k in range(self.spec.n_chunks()):
                path = self.part_path(c, k)
                if not path.is_file():
                    continue
                try:
                    rows = pq.read_metadata(path).num_rows
                except Exception:
                    path.unlink(missing_ok=True)  # unreadable: run the chunk again
                    continue
                if rows == len(self.spec.chunk_indices(k)):
                    done.add((c, k))
        return done

    def write_part(self, controller: str, chunk: int, columns: dict[str, list]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({name: pa.array(columns[name], type=self.schema.field(name).type) for name in self.schema.names},
                         schema=self.schema)
        _atomic(self.part_path(controller, chunk), lambda tmp: pq.write_table(table, tmp))

    # --- results -------------------------------------------------------------------
    def rebuild(self, every: float = 0.0) -> Path | None:
        """Write ``results.parquet`` from the parts (at most every ``every`` seconds)."""
        now = time.monotonic()
        if every and now - self._last_rebuild < every:
            return None
        self._last_rebuild = now
        import pyarrow as pa
        import pyarrow.parquet as pq

        tables = [pq.read_table(self.part_path(c, k), schema=self.schema)
                  for c in self.spec.controllers for k in range(self.spec.n_chunks())
                  if self.part_path(c, k).is_file()]
        table = pa.concat_tables(tables) if tables else self.schema.empty_table()
        order = {c: i for i, c in enumerate(self.spec.controllers)}
        if table.num_rows:
            import numpy as np

            rank = np.array([order[c] for c in table.column("controller").to_pylist()], dtype=np.int64)
            idx = table.column("index").to_numpy()
            table = table.take(pa.array(np.lexsort((idx, rank))))
        path = self.out / RESULTS
        _atomic(path, lambda tmp: pq.write_table(table, tmp))
        return path


def _differences(old: dict[str, Any], new: dict[str, Any]) -> str:
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return ", ".join(keys[:6]) or "format"


def read_results(out: str | Path):
    """``results.parquet`` of a sweep directory as a pandas DataFrame, and its manifest."""
    out = Path(out)
    path = out / RESULTS
    if not (out / MANIFEST).is_file():
        raise InputError(f"{out} is not a sweep directory (no {MANIFEST})")
    if not path.is_file():
        raise InputError(f"{out} has no {RESULTS} yet (is the sweep still running?)")
    import pandas as pd

    try:
        df = pd.read_parquet(path)
    except Exception as exc:
        raise RunFailed(f"cannot read {path}: {exc}") from None
    return df, outputs.read_json(out / MANIFEST)


def deterministic_columns(columns: list[str]) -> list[str]:
    """Every column but the timing ones (what bit-for-bit comparisons use)."""
    return [c for c in columns if c not in TIMING_COLUMNS]


__all__ = ["ResultStore", "read_results", "deterministic_columns", "MANIFEST", "RESULTS", "PARTS", "SPEC_FILE"]
