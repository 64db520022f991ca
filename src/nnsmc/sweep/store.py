"""A sweep's output directory: manifest, part files, ``results.parquet``.

::

    DIR/manifest.json      the resolved spec, its SHA-256, versions; written first
    DIR/spec.toml          the resolved spec as TOML (replays use it)
    DIR/parts/<controller>.<chunk>.parquet   one finished chunk, written atomically
    DIR/results.parquet    every finished run, sorted by (controller, index)

Every file is written to a temporary name and renamed, so a sweep killed at any
moment leaves only complete files; the temporaries a killed sweep leaves (any
``.NAME.*`` beside the files) are removed when the directory is opened again.
Started again with the same arguments (the same digest) it runs only the chunks
that have no *verified* part file; with other arguments it is refused.

A part says what it holds, in its Parquet metadata (``nnsmc.part``): the
controller, chunk, index range, row count, the spec's digest and seed, and a
SHA-256 of its contents (:func:`content_digest`).  Resuming reads every part and
checks all of it against the spec and against its rows; a part that fails (another
sweep's or another controller's, truncated, edited, unreadable) is deleted, named
on stderr with the reason, and its chunk runs again.

``results.parquet`` is built from the parts (sorted by the spec's controller order,
then index) once, when the sweep ends (also after an interruption), so a finished
sweep's table does not depend on the order in which chunks finished, on the number
of workers, or on interruptions, and a long sweep never re-reads its parts as it runs.
"""

from __future__ import annotations

import hashlib
import json
import sys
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
PART_KEY = b"nnsmc.part"  # a part's Parquet metadata: what it holds (ResultStore.check_part)


def content_digest(table: Any) -> str:
    """SHA-256 of a table's values, column by column (names, then each value's bytes, nulls marked).

    Independent of Parquet's encoding and of the Arrow version that wrote the file.
    """
    import numpy as np
    import pyarrow as pa

    h = hashlib.sha256()
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        h.update(name.encode() + b"\x00")
        h.update(np.asarray(col.is_null()).tobytes())
        if pa.types.is_string(col.type):
            h.update("\x1f".join("" if v is None else v for v in col.to_pylist()).encode())
        else:
            zero = pa.scalar(False if pa.types.is_boolean(col.type) else 0, type=col.type)
            h.update(np.ascontiguousarray(col.fill_null(zero).to_numpy(zero_copy_only=False)).tobytes())
    return h.hexdigest()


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
        for stale in list(self.parts.glob(".*")) + list(out.glob(".*.part")) + list(out.glob(".*.tmp")):
            if stale.is_file():
                stale.unlink(missing_ok=True)  # a temporary left by a killed sweep; never a finished file

    # --- parts ---------------------------------------------------------------------
    def part_path(self, controller: str, chunk: int) -> Path:
        return self.parts / f"{controller}.{chunk:06d}.parquet"

    def finished(self) -> set[tuple[str, int]]:
        """The ``(controller, chunk)`` pairs whose part file is verified (:meth:`check_part`).

        A part that fails its check is deleted and named on stderr; its chunk runs again.
        """
        done = set()
        for c in self.spec.controllers:
            for k in range(self.spec.n_chunks()):
                path = self.part_path(c, k)
                if not path.is_file():
                    continue
                problem = self.check_part(path, c, k)
                if problem is None:
                    done.add((c, k))
                    continue
                path.unlink(missing_ok=True)
                print(f"sweep: dropped {path.relative_to(self.out)} ({problem}); its chunk runs again", file=sys.stderr)
        return done

    def _claim(self, controller: str, chunk: int, n_rows: int) -> dict[str, Any]:
        idx = self.spec.chunk_indices(chunk)
        return {"format": FORMAT, "controller": controller, "chunk": chunk, "first": int(idx[0]) if len(idx) else None,
                "last": int(idx[-1]) if len(idx) else None, "rows": n_rows, "digest": self.spec.digest(),
                "seed": int(self.spec.seed)}

    def check_part(self, path: Path, controller: str, chunk: int) -> str | None:
        """``None`` when the part at ``path`` is chunk ``chunk`` of ``controller`` of this sweep, whole and
        unchanged; else what is wrong with it."""
        import numpy as np
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(path)
        except Exception as exc:  # truncated, not Parquet, unreadable
            return f"unreadable: {type(exc).__name__}"
        meta = table.schema.metadata or {}
        try:
            claim = json.loads(meta[PART_KEY])
        except (KeyError, ValueError):
            return "it says nothing of what it holds"
        want = self._claim(controller, chunk, len(self.spec.chunk_indices(chunk)))
        for key in ("format", "controller", "chunk", "first", "last", "rows", "seed", "digest"):
            if claim.get(key) != want[key]:  # the most telling difference first (a seed is in the digest too)
                got, own = (str(claim.get(key))[:12], want[key][:12]) if key == "digest" else (claim.get(key), want[key])
                return f"its {key} is {got!r}, this sweep's is {own!r}"
        if table.num_rows != want["rows"]:
            return f"it holds {table.num_rows} rows, its chunk {want['rows']}"
        if table.schema.remove_metadata() != self.schema:
            return "its columns are not this sweep's"
        if not np.array_equal(table.column("index").to_numpy(), np.asarray(self.spec.chunk_indices(chunk))) or \
                set(table.column("controller").to_pylist()) != {controller}:
            return "its rows are not its chunk's (controller, index)"
        if claim.get("sha256") != content_digest(table):
            return "its contents do not match their checksum"
        return None

    def write_part(self, controller: str, chunk: int, columns: dict[str, list]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({name: pa.array(columns[name], type=self.schema.field(name).type) for name in self.schema.names},
                         schema=self.schema)
        claim = {**self._claim(controller, chunk, table.num_rows), "sha256": content_digest(table)}
        table = table.replace_schema_metadata({PART_KEY: json.dumps(claim, sort_keys=True)})
        _atomic(self.part_path(controller, chunk), lambda tmp: pq.write_table(table, tmp))

    # --- results -------------------------------------------------------------------
    def rebuild(self) -> Path:
        """Write ``results.parquet`` from the parts (once, at the end of a sweep)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        tables = [pq.read_table(self.part_path(c, k)).replace_schema_metadata(None).cast(self.schema)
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

    manifest = outputs.read_json(out / MANIFEST)
    kinds = {"spec": dict, "digest": str, "versions": dict}
    bad = [k for k, t in kinds.items() if not isinstance(manifest, dict) or not isinstance(manifest.get(k), t)]
    if bad:
        raise InputError(f"{out / MANIFEST} is not an nnsmc sweep manifest (missing or malformed: {', '.join(bad)})")
    try:
        df = pd.read_parquet(path)
    except Exception as exc:
        raise RunFailed(f"cannot read {path}: {exc}") from None
    return df, manifest


def deterministic_columns(columns: list[str]) -> list[str]:
    """Every column but the timing ones (what bit-for-bit comparisons use)."""
    return [c for c in columns if c not in TIMING_COLUMNS]


__all__ = ["ResultStore", "read_results", "deterministic_columns", "MANIFEST", "RESULTS", "PARTS", "SPEC_FILE"]
