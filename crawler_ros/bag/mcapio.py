"""The one place MCAP files are read: bounded, streamed, checked. No ROS import.

Every size an input declares (record lengths, a chunk's uncompressed size, string and
message lengths) is checked against ``Limits`` *before* anything is allocated, chunks are
decompressed with the output bounded by the declared size, and chunk and data-section CRCs
are verified when the file has them. Records are parsed with the ``mcap`` package's record
classes, but only from byte strings already bounded here, so no read can run past a record.
A file is read as a stream, one chunk in memory at a time.

Errors are ``BagError`` (one line); ``IncompleteBagError`` is a file that ends before its
footer, as a killed recorder leaves it.
"""

from __future__ import annotations

import io
import os
import struct
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Message,
    Metadata,
    Schema,
    Statistics,
)

from ..oneline import line

MAGIC = b"\x89MCAP0\r\n"
MiB = 1 << 20


@dataclass(frozen=True)
class Limits:
    """What a reader accepts from one file (every figure is in bytes).

    ``chunk``: a chunk's compressed or uncompressed size; ``message``: one message's data;
    ``record``: any other record (schema, channel, metadata, index records);
    ``summary``: the whole summary section.
    """

    chunk: int = 256 * MiB
    message: int = 64 * MiB
    record: int = 16 * MiB
    summary: int = 64 * MiB


DEFAULT_LIMITS = Limits()

#: Errors of the parsing library and of struct/unicode on bounded input: all mean "corrupt".
_CORRUPT = (McapError, struct.error, UnicodeDecodeError, ValueError, KeyError, IndexError,
            OverflowError)


class BagError(ValueError):
    """A bag or MCAP file that cannot be read as it is (one line, naming the file).

    The line is cut to a bounded length (``oneline``), whatever names from the bag it quotes.
    """

    def __init__(self, message: str = "") -> None:
        super().__init__(line(message))


class IncompleteBagError(BagError):
    """A file that ends before its footer (a recording that was killed)."""


@dataclass
class Summary:
    """What a complete file's summary section says."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    statistics: Statistics | None = None
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)


class _Body:
    """A record's bytes as mcap's ReadDataStream wants them (reads cannot pass the end)."""

    def __init__(self, data: bytes) -> None:
        self.stream = ReadDataStream(io.BytesIO(data))
        self.size = len(data)


#: How each record kind this reader uses is parsed (a message also needs its body's length).
#: mcap's ``read`` methods have no return annotation: the type is said here.
_READERS: dict[int, Callable[[ReadDataStream], McapRecord]] = {
    Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read, Opcode.CHUNK: Chunk.read,
    Opcode.HEADER: Header.read, Opcode.FOOTER: Footer.read, Opcode.DATA_END: DataEnd.read,
    Opcode.METADATA: Metadata.read, Opcode.STATISTICS: Statistics.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read}


def _parse(opcode: int, body: bytes, where: str) -> McapRecord | None:
    """One record from its body, or None for record kinds that readers here skip."""
    read = _READERS.get(opcode)
    if read is None and opcode != Opcode.MESSAGE:
        return None
    s = _Body(body).stream
    try:
        if read is None:
            message: Message = Message.read(s, len(body))
            return message
        return read(s)
    except _CORRUPT as e:
        raise BagError(f"{where}: a corrupt {_name(opcode)} record ({_why(e)})") from None


def _name(opcode: int) -> str:
    try:
        return Opcode(opcode).name.lower()
    except ValueError:
        return f"unknown (opcode {opcode})"


def _why(e: BaseException) -> str:
    text = str(e).splitlines()[0] if str(e) else type(e).__name__
    return text[:120]


def _limit(opcode: int, limits: Limits) -> int:
    if opcode == Opcode.CHUNK:
        return limits.chunk + 1024  # header fields + compression name
    if opcode == Opcode.MESSAGE:
        return limits.message + 22
    return limits.record


def _decompress(chunk: Chunk, limits: Limits, where: str) -> bytes:
    """A chunk's records, decompressed to at most its declared (and allowed) size."""
    size = chunk.uncompressed_size
    if size > limits.chunk:
        raise BagError(f"{where}: a chunk declares {size} bytes uncompressed, more than the "
                       f"limit of {limits.chunk} bytes")
    if chunk.compression == "":
        data = chunk.data
    elif chunk.compression == "zstd":
        import zstandard

        try:
            # a stream reader returns at most what is asked for, whatever the frame claims
            with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(chunk.data)) as r:
                data = r.read(size + 1)
        except zstandard.ZstdError as e:
            raise BagError(f"{where}: a zstd chunk cannot be decompressed ({_why(e)})") from None
    elif chunk.compression == "lz4":
        import lz4.frame

        try:
            d = lz4.frame.LZ4FrameDecompressor()
            data = d.decompress(chunk.data, max_length=size + 1)
        except RuntimeError as e:
            raise BagError(f"{where}: an lz4 chunk cannot be decompressed ({_why(e)})") from None
    else:
        raise BagError(f"{where}: unknown chunk compression {chunk.compression[:40]!r}")
    if len(data) != size:
        got = "more" if len(data) > size else str(len(data))
        raise BagError(f"{where}: a chunk decompresses to {got} bytes, it declares {size}")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise BagError(f"{where}: a chunk fails its CRC check (the file was modified or is "
                       "damaged)")
    return data


def _records(stream: BinaryIO, end: int | None, limits: Limits, where: str,
             crc: list[int] | None = None) -> Iterator[tuple[int, bytes]]:
    """(opcode, body) of each record from the stream's position (to ``end``, if given).

    The length of each record is checked before its body is read; a stream that ends inside
    a record raises IncompleteBagError. ``crc`` (a one-item list) accumulates the CRC of the
    bytes read, for the data section check.
    """
    while end is None or stream.tell() < end:
        head = stream.read(9)
        if not head:
            raise IncompleteBagError(f"{where}: ends before its footer")
        if len(head) < 9:
            raise IncompleteBagError(f"{where}: ends inside a record")
        opcode, length = struct.unpack("<BQ", head)
        if length > _limit(opcode, limits):
            raise BagError(f"{where}: a {_name(opcode)} record declares {length} bytes, more "
                           f"than the limit of {_limit(opcode, limits)} bytes")
        if end is not None and stream.tell() + length > end:
            raise BagError(f"{where}: a {_name(opcode)} record runs past its section")
        body = stream.read(length)
        if len(body) < length:
            raise IncompleteBagError(f"{where}: ends inside a {_name(opcode)} record")
        yield opcode, body
        # after the yield: while the caller looks at a record, ``crc`` covers what came
        # before it (the data section CRC ends where the DataEnd record starts)
        if crc is not None:
            crc[0] = zlib.crc32(body, zlib.crc32(head, crc[0]))


def _open(path: Path) -> BinaryIO:
    try:
        f = open(path, "rb")  # noqa: SIM115 - closed by the callers
    except IsADirectoryError:
        raise BagError(f"{path}: is a directory, not an .mcap file") from None
    magic = f.read(8)
    if magic != MAGIC:
        f.close()
        if not magic:
            raise BagError(f"{path}: an empty file, not an MCAP bag")
        raise BagError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    return f


def iter_records(path: str | Path, limits: Limits = DEFAULT_LIMITS) -> Iterator[McapRecord]:
    """Schema, Channel, Message, Metadata and Header records of a file, in file order.

    Chunks are opened one at a time (bounded and CRC-checked) and their messages sorted by
    log time. A file that ends early raises IncompleteBagError after its last complete
    record (what ``repair`` salvages); anything unreadable raises BagError.
    """
    path = Path(path)
    where = str(path)
    with _open(path) as f:
        crc = [zlib.crc32(MAGIC)]
        for opcode, body in _records(f, None, limits, where, crc):
            rec = _parse(opcode, body, where)
            if isinstance(rec, Chunk):
                yield from _chunk_records(rec, limits, f"{where} (chunk at byte "
                                          f"{f.tell() - len(body) - 9})")
            elif isinstance(rec, DataEnd):
                if rec.data_section_crc and rec.data_section_crc != crc[0]:
                    raise BagError(f"{where}: the data section fails its CRC check (the "
                                   "file was modified or is damaged)")
                return
            elif isinstance(rec, Footer):
                return
            elif isinstance(rec, (Schema, Channel, Message, Metadata, Header)):
                if isinstance(rec, Message) and len(rec.data) > limits.message:
                    raise BagError(f"{where}: a message of {len(rec.data)} bytes, more "
                                   f"than the limit of {limits.message}")
                yield rec


def _chunk_records(chunk: Chunk, limits: Limits, where: str) -> Iterator[McapRecord]:
    data = _decompress(chunk, limits, where)
    stream = io.BytesIO(data)
    messages: list[Message] = []
    for opcode, body in _records(stream, len(data), limits, where):
        rec = _parse(opcode, body, where)
        if isinstance(rec, Message):
            messages.append(rec)
        elif isinstance(rec, (Schema, Channel)):
            # schemas and channels come before the messages that use them: keep the order
            yield from sorted(messages, key=lambda m: m.log_time)
            messages.clear()
            yield rec
    yield from sorted(messages, key=lambda m: m.log_time)


def read_summary(path: str | Path, limits: Limits = DEFAULT_LIMITS) -> Summary:
    """The summary section of a complete file.

    IncompleteBagError if the file has no footer (a killed recording) or a footer without a
    summary; BagError if the summary is corrupt or larger than the limit.
    """
    path = Path(path)
    where = str(path)
    with _open(path) as f:
        size = os.fstat(f.fileno()).st_size
        footer_len = 9 + 20
        if size < 8 + footer_len + 8:
            raise IncompleteBagError(f"{where}: ends before its footer")
        f.seek(size - 8)
        if f.read(8) != MAGIC:
            raise IncompleteBagError(f"{where}: ends before its footer")
        f.seek(size - 8 - footer_len)
        head = f.read(footer_len)
        opcode, length = struct.unpack("<BQ", head[:9])
        if opcode != Opcode.FOOTER or length != 20:
            raise IncompleteBagError(f"{where}: ends before its footer")
        footer = _parse(opcode, head[9:], where)
        assert isinstance(footer, Footer)
        start, end = footer.summary_start, size - 8 - footer_len
        if start == 0:
            raise IncompleteBagError(f"{where}: has no summary section")
        if not 8 <= start <= end:
            raise BagError(f"{where}: the footer points outside the file")
        if end - start > limits.summary:
            raise BagError(f"{where}: a summary of {end - start} bytes, more than the limit "
                           f"of {limits.summary}")
        f.seek(start)
        section = f.read(end - start)
    if footer.summary_crc:
        want = zlib.crc32(head[:9 + 16], zlib.crc32(section))
        if want != footer.summary_crc:
            raise BagError(f"{where}: the summary fails its CRC check (the file was modified "
                           "or is damaged)")
    summary = Summary()
    for opcode, body in _records(io.BytesIO(section), len(section), limits, where):
        rec = _parse(opcode, body, where)
        if isinstance(rec, Schema):
            summary.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            summary.channels[rec.id] = rec
        elif isinstance(rec, Statistics):
            summary.statistics = rec
        elif isinstance(rec, ChunkIndex):
            summary.chunk_indexes.append(rec)
    return summary


def is_complete(path: str | Path, limits: Limits = DEFAULT_LIMITS) -> bool:
    """True if the file has a readable summary (False for a killed recording's file)."""
    try:
        read_summary(path, limits)
    except BagError:
        return False
    return True
