"""The output directory of a sweep: SPEC copy, manifest, chunk files, merged results.

Layout of DIR::

    spec.yaml             the SPEC, byte for byte
    sweep.json            the manifest: SPEC digest, points, chunk size, columns
    chunks/part-NNNNN.parquet   one per finished chunk (temp file + rename: whole or absent)
    results.parquet       every point once, in point order (written at the end, same way)
    atlas.png             the motility maps

A chunk file exists only whole, so a killed sweep loses at most the chunks in flight, and
a resumed one computes exactly the chunks whose file is missing: nothing twice.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from .compute import RESULT_COLUMNS
from .spec import SpecError, Sweep

SPEC_NAME = "spec.yaml"
MANIFEST = "sweep.json"
RESULTS = "results.parquet"
CHUNKS = "chunks"
LOCK = ".lock"
PART = re.compile(r"part-(\d{5,})\.parquet")
FORMAT = 1


def schema(sweep: Sweep) -> Any:
    """The Arrow schema of the results: point, the varied parameters, the result columns."""
    import pyarrow as pa

    types = {"float": pa.float64(), "int": pa.int64(), "bool": pa.bool_(), "str": pa.string(),
             "list": pa.list_(pa.float64())}
    fields = [pa.field("point", pa.int64(), nullable=False)]
    fields += [pa.field(n, types[t], nullable=False) for n, t in sweep.column_types().items()]
    fields += [pa.field(n, types[c.kind], nullable=c.null is not None)
               for n, c in RESULT_COLUMNS.items()]
    return pa.schema(fields)


def to_table(sweep: Sweep, columns: Mapping[str, Sequence[Any]]) -> Any:
    """A chunk's columns as an Arrow table of the sweep's schema."""
    import pyarrow as pa

    s = schema(sweep)
    kinds = sweep.column_types()
    arrays = []
    for f in s:
        col = columns[f.name]
        if kinds.get(f.name) == "list":  # scalars mean "every segment/leg": one-element list
            col = [list(v) if isinstance(v, tuple) else [v] for v in col]
        arrays.append(pa.array(col, type=f.type))
    return pa.Table.from_arrays(arrays, schema=s)


#: A sweep of at most this many points keeps its chunks' tables in memory for the merge (a
#: merge holds every row anyway); a larger one reads them back from the chunk files.
KEEP_POINTS = 2_000_000


def _write_atomic(table: Any, path: Path, durable: bool) -> None:
    """``table`` to ``path`` through a temporary file and a rename: whole or absent, even if
    the process is killed. ``durable`` also survives an OS crash (fsync of the file before
    the rename, of the directory after): the results. The chunks are not synced (an fsync
    each was most of a small sweep's time); after an OS crash a resume checks them and names
    an unreadable one.

    Only text, boolean and list columns are dictionary-encoded (numbers rarely repeat, the
    point index never, and the dictionary attempt costs more than the rest of the write);
    chunks, read once by the merge, with the faster snappy."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    dictionary = [f.name for f in table.schema if pa.types.is_string(f.type)
                  or pa.types.is_boolean(f.type) or pa.types.is_list(f.type)]
    pq.write_table(table, tmp, compression="zstd" if durable else "snappy",
                   use_dictionary=dictionary)
    if durable:
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
    os.replace(tmp, path)
    if durable:
        fd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(fd)  # the rename itself
        finally:
            os.close(fd)


class SweepDir:
    """An output directory, locked for one sweep process at a time."""

    def __init__(self, path: str | Path, sweep: Sweep, spec_text: str) -> None:
        self.path = Path(path)
        self.sweep = sweep
        self._lock_fd: int | None = None
        self._written: dict[int, Any] = {}  # chunk -> its table, written by this process
        self._open(spec_text)

    # -- set-up ------------------------------------------------------------------------------

    def _manifest(self) -> dict[str, object]:
        s = self.sweep
        return {"format": FORMAT, "spec_sha256": s.digest, "points": s.total,
                "chunk_points": s.chunk_points, "chunks": s.chunks,
                "columns": schema(s).names, "crawler_ros": __version__}

    def _open(self, spec_text: str) -> None:
        p = self.path
        if p.is_symlink() or (p.exists() and not p.is_dir()):
            raise SpecError("--out", f"{p} exists and is not a directory")
        p.mkdir(parents=True, exist_ok=True)
        self._lock()
        manifest = p / MANIFEST
        if manifest.exists():
            try:
                old = json.loads(manifest.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                raise SpecError("--out", f"{manifest} is unreadable; not a sweep directory"
                                ) from None
            if not isinstance(old, dict) or old.get("spec_sha256") != self.sweep.digest:
                raise SpecError("--out", f"{p} holds a sweep of a different SPEC "
                                         f"(see {p / SPEC_NAME}); choose another --out")
            if old != self._manifest():
                raise SpecError("--out", f"{p} was written by another version of the sweep "
                                         f"(manifest differs); choose another --out")
        else:
            if any(c.name != LOCK for c in p.iterdir()):
                raise SpecError("--out", f"{p} is not empty and not a sweep directory")
            (p / CHUNKS).mkdir()
            (p / SPEC_NAME).write_text(spec_text, encoding="utf-8")
            tmp = p / f".{MANIFEST}.tmp"
            tmp.write_text(json.dumps(self._manifest(), indent=1) + "\n", encoding="utf-8")
            os.replace(tmp, manifest)  # last: a directory with a manifest is set up
        (p / CHUNKS).mkdir(exist_ok=True)
        for stale in (p / CHUNKS).glob(".part-*.tmp-*"):  # a killed writer's partial file
            stale.unlink()

    def _lock(self) -> None:
        flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        try:
            fd = os.open(self.path / LOCK, flags, 0o600)
        except OSError as e:
            raise SpecError("--out", f"cannot lock {self.path}: {e.strerror or e}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise SpecError("--out", f"another sweep is running in {self.path}") from None
        self._lock_fd = fd

    def close(self) -> None:
        """Release the lock."""
        if self._lock_fd is not None:
            os.close(self._lock_fd)
            self._lock_fd = None

    # -- chunks ------------------------------------------------------------------------------

    def part_path(self, chunk: int) -> Path:
        """Where chunk ``chunk`` is stored."""
        return self.path / CHUNKS / f"part-{chunk:05d}.parquet"

    def done_chunks(self) -> set[int]:
        """Chunks whose file is there (checked: right row count)."""
        import pyarrow.parquet as pq

        done = set()
        for f in (self.path / CHUNKS).iterdir():
            m = PART.fullmatch(f.name)
            if not m:
                continue
            k = int(m.group(1))
            if k >= self.sweep.chunks:
                raise SpecError("--out", f"{f} is not a chunk of this sweep")
            try:
                rows = pq.read_metadata(f).num_rows
            except Exception:  # noqa: BLE001 - any unreadable file is reported the same way
                raise SpecError("--out", f"{f} is unreadable; remove it to recompute") from None
            if rows != len(self.sweep.chunk_range(k)):
                raise SpecError("--out", f"{f} has {rows} rows, expected "
                                         f"{len(self.sweep.chunk_range(k))}")
            done.add(k)
        return done

    def write_chunk(self, chunk: int, columns: Mapping[str, Sequence[Any]]) -> None:
        """Store a finished chunk (whole or not at all); never over an existing one."""
        path = self.part_path(chunk)
        if path.exists():
            raise SpecError("--out", f"{path} exists: chunk {chunk} computed twice")
        table = to_table(self.sweep, columns)
        _write_atomic(table, path, durable=False)
        if self.sweep.total <= KEEP_POINTS:
            self._written[chunk] = table

    @property
    def results(self) -> Path:
        """The merged results file."""
        return self.path / RESULTS

    def merge(self) -> Any:
        """Concatenate every chunk, in order, into results.parquet; drop the chunks after."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        everything = set(range(self.sweep.chunks))
        if set(self._written) != everything:  # chunks of an earlier run: check their files
            missing = sorted(everything - self.done_chunks() - set(self._written))
            if missing:
                raise SpecError("--out", f"cannot merge: {len(missing)} chunks missing")
        tables = [self._written[k] if k in self._written else
                  pq.read_table(self.part_path(k), schema=schema(self.sweep))
                  for k in range(self.sweep.chunks)]
        table = pa.concat_tables(tables).combine_chunks()
        points = table.column("point").to_numpy()
        if len(points) != self.sweep.total or not (points == np.arange(len(points))).all():
            raise SpecError("--out", "the chunks do not hold every point exactly once")
        _write_atomic(table, self.results, durable=True)
        for k in range(self.sweep.chunks):
            self.part_path(k).unlink()
        self._written.clear()
        return table
