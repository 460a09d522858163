"""The output directory of a sweep: SPEC copy, manifest, chunk files, digests, merged results.

Layout of DIR::

    spec.yaml             the SPEC, byte for byte
    sweep.json            the manifest: SPEC digest, points, chunk size, columns
    digests.sha256        the SHA-256 of every file this sweep wrote (``sha256sum -c`` reads it)
    chunks/part-NNNNN.parquet   one per finished chunk (temp file + rename: whole or absent)
    results.parquet       every point once, in point order (written at the end, same way)
    atlas.png             the motility maps

A chunk file exists only whole, so a killed sweep loses at most the chunks in flight, and
a resumed one computes exactly the chunks whose file is missing: nothing twice.

Nothing in DIR is trusted because of its name: a chunk is used only if its bytes have the
digest recorded when this sweep wrote it (the line is written before the file gets its
name, so a kill never leaves a chunk without one), and its points and varied columns are
the SPEC's own (checked against ``Sweep.value_columns``, column by column of the schema).
Chunks and their lines are not synced (a killed process loses nothing written; a chunk or a
line that an OS crash kept from the disk is named on resume). A finished chunk stays in memory
for the sweep's first ``checkpoint`` seconds (``CHECKPOINT_SECONDS``); the chunks held are
stored when the next chunk is done after that, and every later one as it is done: a sweep
that ends within that time writes no chunk file at all, and a kill loses at most that much
work and a chunk (a stop signal, or a failure, stores the chunks held first). The results
are synced whenever chunk files are removed after them; the results of a sweep that wrote no
chunk file are not (an OS crash loses at most the checkpoint's seconds of work, and the
results' digest names the file it damaged on the next run).
``results.parquet`` counts as complete only once its bytes are read and match its digest.
A file that fails is named in one line with what to do (delete it to recompute). The merge
streams the chunks into one Parquet file, a row group at a time: its memory does not grow
with the sweep (docs/atlas.md has the figures).
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import math
import os
import re
import stat
import time
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from .. import __version__, documents
from ..documents import DocumentError, Policy
from ..model.periodic import is_null
from .compute import RESULT_COLUMNS
from .spec import Coded, SpecError, Sweep

SPEC_NAME = "spec.yaml"
MANIFEST = "sweep.json"
RESULTS = "results.parquet"
CHUNKS = "chunks"
LEDGER = "digests.sha256"
LOCK = ".lock"
PART = re.compile(r"part-(\d{5,})\.parquet")
#: A line of the digests: ``sha256sum``'s format, one file of DIR (a chunk or the results).
LEDGER_LINE = re.compile(r"([0-9a-f]{64})  (chunks/part-\d{5,}\.parquet|results\.parquet)")
LEDGER_LINE_BYTES = 100
FORMAT = 2
#: The manifest is small: a few hundred bytes.
MANIFEST_DOCUMENT = Policy(MANIFEST, 1 << 16, 10_000, 8)
#: A chunk is read whole to be checked; no chunk of a valid SPEC comes near this.
MAX_CHUNK_BYTES = 1 << 30
#: The merge writes row groups of at least this many rows (its memory: about this many rows
#: plus one chunk, whatever the sweep's size).
ROW_GROUP_ROWS = 1 << 18
_READ = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0)
_NEW = os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0)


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


def _arrays(sweep: Sweep, fields: Sequence[Any], columns: Mapping[str, Any]) -> list[Any]:
    """``columns`` as Arrow arrays of the schema's ``fields``: a result column's "none"
    (``RESULT_COLUMNS``) as null, unless the column is masked already."""
    import pyarrow as pa

    kinds = sweep.column_types()
    arrays = []
    for f in fields:
        col = columns[f.name]
        listed = kinds.get(f.name) == "list"
        if isinstance(col, Coded):  # the few values, taken by each point's code
            values = [_listed(v) for v in col.values] if listed else list(col.values)
            arrays.append(pa.array(values, type=f.type).take(col.codes))
            continue
        if listed:
            col = [_listed(v) for v in col]
        c = RESULT_COLUMNS.get(f.name)
        mask = None
        if c is not None and c.null is not None and not isinstance(col, np.ma.MaskedArray):
            mask = is_null(np.asarray(col), c)
        arrays.append(pa.array(col, type=f.type, mask=mask))
    return arrays


def _listed(value: Any) -> list[Any]:
    """A per-segment value as its list (a scalar means every segment/leg: one element)."""
    return list(value) if isinstance(value, tuple) else [value]


def to_table(sweep: Sweep, columns: Mapping[str, Sequence[Any]],
             table_schema: Any = None) -> Any:
    """A chunk's columns as an Arrow table of the sweep's schema (``schema(sweep)``, if
    the caller has it)."""
    import pyarrow as pa

    s = schema(sweep) if table_schema is None else table_schema
    return pa.Table.from_arrays(_arrays(sweep, list(s), columns), schema=s)


class _Hashing(io.RawIOBase):
    """A write-only stream into ``sink`` that keeps the SHA-256 of what went through."""

    def __init__(self, sink: BinaryIO) -> None:
        self.sink = sink
        self.sha256 = hashlib.sha256()
        self.size = 0
        self.abandoned = False

    def writable(self) -> bool:
        return True

    def abandon(self) -> None:
        """Write nothing more: the file is being removed. A Parquet writer an interrupt left
        open closes itself late (at its ``__del__``) and would write into the closed file."""
        self.abandoned = True

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        if self.abandoned:
            return len(view)
        self.sha256.update(view)
        self.size += len(view)
        self.sink.write(view)
        return len(view)

    def tell(self) -> int:
        return self.size

    def flush(self) -> None:
        self.sink.flush()


class _NewFile:
    """A new file (never an existing one) written through a hashing sink, for a caller that
    renames it into place; ``discard()`` removes it after any failure. Also after a stop
    signal that raised just as ``os.open`` returned: Python runs a handler right after a
    call, before its result is stored, so the creation sits inside the caller's ``try``."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.sink: _Hashing | None = None
        self.taken = False  # the name was another process's (os.open found it): left alone

    def open(self) -> tuple[BinaryIO, _Hashing]:
        """The file, created, and the sink to write it through."""
        try:
            fd = os.open(self.tmp, _NEW, 0o644)
        except FileExistsError:
            self.taken = True
            raise
        f = os.fdopen(fd, "wb")
        self.sink = _Hashing(f)
        return f, self.sink

    def discard(self) -> None:
        """The file removed, and nothing written into it any more."""
        if self.sink is not None:
            self.sink.abandon()
        if not self.taken:
            self.tmp.unlink(missing_ok=True)


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split())[:300] or type(e).__name__


#: A sweep of at most this many points keeps the tables of the chunks this process wrote in
#: memory for the merge (they need no re-check); a larger one reads them back, checked. Also
#: the most points held in memory before the checkpoint.
KEEP_POINTS = 2_000_000
#: How long a sweep's finished chunks may stay in memory only, from the directory's opening
#: (seconds): after it, the chunks held are stored when the next chunk is done (the work a
#: kill may lose: this and a chunk, about a second by the cost model). A sweep that ends
#: within it writes no chunk file, whose creation, rename and removal were most of a small
#: sweep's fixed cost.
CHECKPOINT_SECONDS = 1.0


def _dictionary_columns(table_schema: Any) -> list[str]:
    """The columns of the results worth dictionary-encoding: text, booleans, lists and the
    counts (periods, events: a few values each). Floats rarely repeat, and the dictionary
    attempt costs more than the rest of their write; the point index is POINT_ENCODING."""
    import pyarrow as pa

    return [f.name for f in table_schema if pa.types.is_string(f.type)
            or pa.types.is_boolean(f.type) or pa.types.is_list(f.type)
            or (pa.types.is_integer(f.type) and f.name != "point")]


#: The point index, consecutive in a chunk and in the results: stored as deltas (plain, it
#: was a quarter of the results' bytes).
POINT_ENCODING = {"point": "DELTA_BINARY_PACKED"}


class SweepDir:
    """An output directory, locked for one sweep process at a time."""

    def __init__(self, path: str | Path, sweep: Sweep, spec_text: str,
                 checkpoint: float = CHECKPOINT_SECONDS) -> None:
        self.path = Path(path)
        self.sweep = sweep
        self._lock_fd: int | None = None
        self._ledger_fd: int | None = None
        self._digests: dict[str, str] = {}
        self._written: dict[int, Any] = {}  # chunk -> its table, written by this process
        self._held: dict[int, Any] = {}  # chunk -> its table, not yet stored (store_chunk)
        self._held_points = 0
        self._hold_until = time.monotonic() + checkpoint_seconds(checkpoint)
        self.schema = schema(sweep)  # the results' Arrow schema
        try:
            self._open(spec_text)
        except BaseException:
            self.close()
            raise

    # -- set-up ------------------------------------------------------------------------------

    def _manifest(self) -> dict[str, object]:
        s = self.sweep
        return {"format": FORMAT, "spec_sha256": s.digest, "points": s.total,
                "chunk_points": s.chunk_points, "chunks": s.chunks,
                "columns": self.schema.names, "crawler_ros": __version__}

    def _open(self, spec_text: str) -> None:
        p = self.path
        if p.is_symlink() or (p.exists() and not p.is_dir()):
            raise SpecError("--out", f"{p} exists and is not a directory")
        p.mkdir(parents=True, exist_ok=True)
        self._lock()
        manifest = p / MANIFEST
        resumed = manifest.exists() or manifest.is_symlink()
        if resumed:
            try:
                old = documents.parse_json(documents.read_text(
                    manifest, MANIFEST_DOCUMENT, follow_symlinks=False), MANIFEST_DOCUMENT)
            except (OSError, DocumentError):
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
            self._write_new(p / SPEC_NAME, spec_text.encode("utf-8"))
            self._write_new(p / LEDGER, b"")
            tmp = p / f".{MANIFEST}.tmp-{os.getpid()}"
            self._write_new(tmp, (json_text(self._manifest())).encode("utf-8"))
            os.replace(tmp, manifest)  # last: a directory with a manifest is set up
        chunks = p / CHUNKS
        if not chunks.exists():
            chunks.mkdir()
        if chunks.is_symlink() or not chunks.is_dir():
            raise SpecError("--out", f"{chunks} is not a directory (a symbolic link?); not "
                                     f"followed")
        for stale in (*chunks.glob(".part-*.tmp-*"), *p.glob(f".{RESULTS}.tmp-*"),
                      *p.glob(f".{LEDGER}.tmp-*"), *p.glob(f".{MANIFEST}.tmp-*")):
            stale.unlink()  # a killed writer's partial file (unlink never follows a link)
        self._digests = self._read_ledger()
        if resumed:
            self._rewrite_ledger()  # one line a file: what a resume appended twice goes
        else:  # the empty ledger just written, synced: nothing to rewrite
            self._open_ledger()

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
        for name in ("_ledger_fd", "_lock_fd"):
            fd = getattr(self, name)
            if fd is not None:
                os.close(fd)
                setattr(self, name, None)

    # -- files and digests -------------------------------------------------------------------

    @staticmethod
    def _write_new(path: Path, data: bytes) -> None:
        """A new file (never an existing one, never through a symlink), synced."""
        fd = os.open(path, _NEW, 0o644)
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())

    def _read_ledger(self) -> dict[str, str]:
        """The recorded digests, by file name relative to DIR (the last line of a name wins)."""
        ledger = self.path / LEDGER
        bound = (2 * self.sweep.chunks + 16) * LEDGER_LINE_BYTES
        try:
            text = documents.read_text(ledger, Policy(LEDGER, bound, 0, 0),
                                       follow_symlinks=False)
        except FileNotFoundError:
            raise SpecError("--out", f"{ledger} is missing: the sweep cannot check its "
                                     f"files; move {self.path} away and run again") from None
        except (OSError, DocumentError) as e:
            raise SpecError("--out", f"{ledger} is unreadable ({_one_line(e)}); move "
                                     f"{self.path} away and run again") from None
        digests = {}
        lines = text.split("\n")
        for i, line in enumerate(lines):
            m = LEDGER_LINE.fullmatch(line)
            if m:
                digests[m.group(2)] = m.group(1)
            elif line and i < len(lines) - 1:  # the last, unended, line: a torn append
                raise SpecError("--out", f"{ledger} line {i + 1} is not 'SHA256  FILE'; the "
                                         f"sweep cannot check its files; move {self.path} "
                                         f"away and run again")
        return digests

    def _rewrite_ledger(self) -> None:
        """The ledger as one line a file (temp file + rename), reopened for appending."""
        tmp = self.path / f".{LEDGER}.tmp-{os.getpid()}"
        self._write_new(tmp, "".join(f"{d}  {n}\n" for n, d in sorted(
            self._digests.items())).encode())
        os.replace(tmp, self.path / LEDGER)
        self._open_ledger()

    def _open_ledger(self) -> None:
        """The ledger (re)opened for appending."""
        if self._ledger_fd is not None:
            os.close(self._ledger_fd)
            self._ledger_fd = None
        self._ledger_fd = os.open(self.path / LEDGER, os.O_WRONLY | os.O_APPEND | os.O_NOFOLLOW
                                  | getattr(os, "O_CLOEXEC", 0))

    def _record(self, name: str, digest: str, durable: bool = False) -> None:
        """Append ``name``'s digest before the file gets that name (a killed process never
        leaves a file without its line); ``durable`` also syncs it (for the results)."""
        assert self._ledger_fd is not None, "the directory is closed"
        os.write(self._ledger_fd, f"{digest}  {name}\n".encode())
        if durable:
            os.fsync(self._ledger_fd)
        self._digests[name] = digest

    def _name(self, path: Path) -> str:
        return path.relative_to(self.path).as_posix()

    def _open_checked(self, path: Path, what: str, max_bytes: int) -> int:
        """An fd of ``path`` if it is a regular file (no symlink followed) of bounded size."""
        try:
            fd = os.open(path, _READ)
        except OSError as e:
            if path.is_symlink():
                raise SpecError("--out", f"{path} is a symbolic link, not {what} this sweep "
                                         f"wrote (not followed)") from None
            raise SpecError("--out", f"{path}: cannot read: {e.strerror or e}") from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_size > max_bytes:
            os.close(fd)
            why = "too large" if stat.S_ISREG(st.st_mode) else "not a regular file"
            raise SpecError("--out", f"{path} is not {what} this sweep wrote ({why})")
        return fd

    def _check_digest(self, path: Path, what: str, digest: str) -> None:
        want = self._digests.get(self._name(path))
        if want is None:
            raise SpecError("--out", f"{path} is not {what} this sweep wrote (no digest of it "
                                     f"in {LEDGER})")
        if digest != want:
            raise SpecError("--out", f"{path} differs from {what} this sweep wrote (SHA-256 "
                                     f"mismatch: changed, copied from another sweep, or cut "
                                     f"short by a crash of the system)")

    def _verified_bytes(self, path: Path, what: str) -> bytes:
        """The whole file, read once, checked against its recorded digest."""
        fd = self._open_checked(path, what, MAX_CHUNK_BYTES)
        with os.fdopen(fd, "rb") as f:
            data = f.read(MAX_CHUNK_BYTES + 1)
        self._check_digest(path, what, hashlib.sha256(data).hexdigest())
        return data

    def _verify_streamed(self, path: Path, what: str) -> None:
        """Check ``path`` against its digest, reading it in blocks (any size)."""
        fd = self._open_checked(path, what, 1 << 62)
        with os.fdopen(fd, "rb") as f:
            self._check_digest(path, what, hashlib.file_digest(f, "sha256").hexdigest())

    # -- chunks ------------------------------------------------------------------------------

    def part_path(self, chunk: int) -> Path:
        """Where chunk ``chunk`` is stored."""
        return self.path / CHUNKS / f"part-{chunk:05d}.parquet"

    def _fix(self, path: Path, chunk: int, reason: SpecError, others: int) -> SpecError:
        more = f" (and {others} more bad chunk file{'s' * (others > 1)})" if others else ""
        todo = "delete it" if path.exists() or path.is_symlink() else "run again"
        return SpecError("--out", f"{reason.reason}{more}; {todo} to recompute chunk {chunk}")

    def _chunk_files(self) -> Iterator[tuple[int, Path]]:
        for f in sorted((self.path / CHUNKS).iterdir()):
            m = PART.fullmatch(f.name)
            if not m:
                continue
            k = int(m.group(1))
            if k >= self.sweep.chunks or f != self.part_path(k):
                raise SpecError("--out", f"{f} is not a chunk of this sweep; delete it")
            yield k, f

    def done_chunks(self) -> set[int]:
        """Chunks whose file is there, each checked against the digest this sweep recorded
        for it (a file that fails is named, with what to do, in one SpecError line)."""
        done, bad = set(), []
        for k, f in self._chunk_files():
            try:
                self._verify_streamed(f, "the chunk")
            except SpecError as e:
                bad.append((k, f, e))
                continue
            done.add(k)
        if bad:
            first, path, why = bad[0]
            raise self._fix(path, first, why, len(bad) - 1)
        return done

    def store_chunk(self, chunk: int, columns: Mapping[str, Sequence[Any]]) -> None:
        """Take a finished chunk: held in memory within the checkpoint (module docstring),
        else stored at once with every chunk held."""
        if chunk in self._held or chunk in self._written:
            raise SpecError("--out", f"chunk {chunk} computed twice")
        table = to_table(self.sweep, columns, self.schema)
        rows = table.num_rows
        if self._held_points + rows <= KEEP_POINTS and time.monotonic() < self._hold_until:
            self._held[chunk] = table
            self._held_points += rows
            return
        self.flush()
        self._write_table(chunk, table)

    @property
    def held_points(self) -> int:
        """Points of the chunks held in memory, not stored."""
        return self._held_points

    def flush(self) -> None:
        """Store every chunk held in memory, in chunk order (each whole or not at all)."""
        for chunk in sorted(self._held):
            table = self._held.pop(chunk)
            self._held_points -= table.num_rows
            try:
                self._write_table(chunk, table)
            except BaseException:
                if not self.part_path(chunk).exists():  # named only once whole: not stored
                    self._held[chunk] = table
                    self._held_points += table.num_rows
                raise

    def keep_held(self) -> None:
        """After a failure: store the chunks held, as far as it goes (the failure is what is
        reported; a stop signal still stops this)."""
        try:
            self.flush()
        except Exception:  # noqa: BLE001 - e.g. the disk that failed the sweep is full
            pass

    def write_chunk(self, chunk: int, columns: Mapping[str, Sequence[Any]]) -> None:
        """Store a finished chunk now (whole or not at all); never over an existing one."""
        self._write_table(chunk, to_table(self.sweep, columns, self.schema))

    def _write_table(self, chunk: int, table: Any) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = self.part_path(chunk)
        if path.exists() or path.is_symlink():
            raise SpecError("--out", f"{path} exists: chunk {chunk} computed twice")
        # encoded in memory (a chunk is bounded: MAX_CHUNK_POINTS rows), hashed and written
        # in one piece; read once, whole, by the merge: snappy, no dictionaries and no
        # statistics, which cost more than the rest of the encoding and serve no reader
        buffer = pa.BufferOutputStream()
        pq.write_table(table, buffer, compression="snappy", use_dictionary=False,
                       write_statistics=False, column_encoding=POINT_ENCODING)
        data = buffer.getvalue()
        new = _NewFile(path.with_name(f".{path.name}.tmp-{os.getpid()}"))
        try:
            f, _sink = new.open()
            with f:
                f.write(memoryview(data))
            # not synced: a kill loses nothing written; after an OS crash, a chunk or its
            # line that did not reach the disk is named on resume (an fsync per chunk was
            # most of a small sweep's time)
            self._record(self._name(path), hashlib.sha256(data).hexdigest())
            os.replace(new.tmp, path)
        except BaseException:
            new.discard()
            raise
        if self.sweep.total <= KEEP_POINTS:
            self._written[chunk] = table

    def read_chunk(self, chunk: int) -> Any:
        """Chunk ``chunk`` as an Arrow table, checked: its digest, its schema, its points and
        its varied columns (the SPEC's own values, recomputed here)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        path = self.part_path(chunk)
        try:
            data = self._verified_bytes(path, "the chunk")
            try:
                table = pq.read_table(pa.BufferReader(data))
            except Exception as e:  # noqa: BLE001 - any unreadable file is reported the same way
                raise SpecError("--out", f"{path} is not a readable chunk ({_one_line(e)})"
                                ) from None
            s = self.schema
            if not table.schema.equals(s, check_metadata=False):
                raise SpecError("--out", f"{path} has other columns than this sweep's")
            indices = self.sweep.chunk_range(chunk)
            if table.num_rows != len(indices):
                raise SpecError("--out", f"{path} has {table.num_rows} rows, expected "
                                         f"{len(indices)}")
            want = {"point": np.arange(indices.start, indices.stop, dtype=np.int64),
                    **self.sweep.value_columns(indices)}
            fields = [f for f in s if f.name in want]
            for f, expected in zip(fields, _arrays(self.sweep, fields, want)):
                if not table.column(f.name).combine_chunks().equals(expected):
                    raise SpecError("--out", f"{path} holds other points than this SPEC's "
                                             f"(column {f.name} differs)")
        except SpecError as e:
            raise self._fix(path, chunk, e, 0) from None
        return table

    # -- results -----------------------------------------------------------------------------

    @property
    def results(self) -> Path:
        """The merged results file."""
        return self.path / RESULTS

    def complete(self) -> bool:
        """Whether ``results.parquet`` is there: read and checked against its digest (a file
        that fails raises SpecError naming it). Chunks a killed merge left are removed."""
        r = self.results
        if not (r.exists() or r.is_symlink()):
            return False
        try:
            self._verify_streamed(r, "the results file")
        except SpecError as e:
            raise SpecError("--out", f"{e.reason}; delete it and run again") from None
        self._finish_merge()
        return True

    def merge(self) -> Path:
        """Stream every chunk, in order and checked, into results.parquet; drop the chunks
        after. Memory: a row group of about ROW_GROUP_ROWS rows and one chunk."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        missing = [k for k in range(self.sweep.chunks) if k not in self._held
                   and k not in self._written and not self.part_path(k).exists()]
        if missing:  # each chunk is checked as it is read (read once: no swap in between)
            raise SpecError("--out", f"cannot merge: {len(missing)} chunks missing")
        # synced if chunk files go after it; else a crash loses only the held chunks' work
        durable = len(self._held) < self.sweep.chunks
        new = _NewFile(self.path / f".{RESULTS}.tmp-{os.getpid()}")
        try:
            f, sink = new.open()
            with f:
                s = self.schema
                # snappy, Parquet's usual codec, with the counts as dictionaries and the
                # point index as deltas: the size of zstd's file (1.08x) in half its time
                # (zstd was the largest cost of the merge; docs/atlas.md, "Speed")
                writer = pq.ParquetWriter(sink, s, compression="snappy",
                                          use_dictionary=_dictionary_columns(s),
                                          column_encoding=POINT_ENCODING)
                try:  # closed before its file is, also on an error (the file is removed)
                    pending: list[Any] = []
                    rows = 0
                    for k in range(self.sweep.chunks):
                        # held (kept until the results are in place: a stop stores them),
                        # or written by this process: no re-check; else read back, checked
                        table = self._held.get(k)
                        if table is None:
                            table = self._written.pop(k, None)
                        pending.append(table if table is not None else self.read_chunk(k))
                        rows += pending[-1].num_rows
                        if rows >= ROW_GROUP_ROWS or k == self.sweep.chunks - 1:
                            writer.write_table(pa.concat_tables(pending), row_group_size=rows)
                            pending, rows = [], 0
                finally:
                    writer.close()
                f.flush()
                if durable:
                    os.fsync(f.fileno())
            self._record(RESULTS, sink.sha256.hexdigest(), durable=durable)
            os.replace(new.tmp, self.results)
            if durable:
                _sync_directory(self.path)  # the rename itself, before the chunks go
        except BaseException:
            new.discard()
            raise
        self._held.clear()
        self._held_points = 0
        self._finish_merge()
        return self.results

    def _finish_merge(self) -> None:
        """Drop the merged chunks and their digests (once results.parquet is in place)."""
        chunked = [n for n in self._digests if n.startswith(f"{CHUNKS}/")]
        if not chunked:
            return
        for name in chunked:
            (self.path / name).unlink(missing_ok=True)
            del self._digests[name]
        self._rewrite_ledger()


def _sync_directory(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def checkpoint_seconds(value: float) -> float:
    """A ``--checkpoint`` value, checked: 0 (store every chunk as it is done) to an hour."""
    if not (math.isfinite(value) and 0 <= value <= 3600):
        raise SpecError("--checkpoint", f"must be >= 0 and at most 3600 s, got {value!r}")
    return float(value)


def json_text(data: object) -> str:
    """The manifest's text."""
    import json

    return json.dumps(data, indent=1) + "\n"
