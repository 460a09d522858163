"""The offline side of the tests: ``crawler-ros`` run as a user runs it, and the bags and
files the tests hand it. No ROS import.

- ``cli()`` runs ``crawler-ros ARGS`` in a subprocess; ``one_line_error()`` checks that a run
  failed the way every error must (exit 2, one line, no traceback);
- the bag makers write what our code did not write: CDR by rosbags' serializer
  (``string_cdr``, ``joint_cdr``), raw MCAP records (``mcap_file``, ``chunk_of``), a
  decompression bomb (``bomb_bag``); ``string_bag`` and ``crawler_bag`` are small runs
  through our ``BagWriter`` for the tools to read;
- ``digest()`` proves a directory unchanged, ``tmpfs()`` mounts a small disk that fills up.

Independent *readers* of bags are in ``readers.py``; ROS processes in ``ros_helpers.py``.
"""

from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import sys
import zlib
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Schema, Statistics
from readers import TYPESTORE as TS
from ros_helpers import BIN

from crawler_ros import dialect
from crawler_ros.bag import BagWriter, QosProfile, message_definition

ROOT = Path(__file__).resolve().parents[1]
MAGIC = b"\x89MCAP0\r\n"
#: The crawler of the tests' bags, as ``state/model`` carries it.
MODEL = {"stiffness": [1.0, 1.0], "rest_length": [1.0, 1.0], "friction_forward": [1.0],
         "friction_backward": [1.5]}
#: Receive (log) times are wall-clock, far from the simulation's stamps: another time base.
WALL = 1_700_000_000_000_000_000


# -- the command line ----------------------------------------------------------------------

def cli_command() -> tuple[list[str], dict[str, str] | None]:
    """How ``crawler-ros`` runs here, and its environment (None: this one): this venv's
    console script, or ``python -m crawler_ros.cli.main`` where it is not installed."""
    exe = BIN / "crawler-ros"
    if exe.exists():
        return [str(exe)], None
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)
    return [sys.executable, "-m", "crawler_ros.cli.main"], {**os.environ, "PYTHONPATH": path}


def cli(*args: str | Path, cwd: Path | None = None,
        timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``crawler-ros ARGS`` in a subprocess in ``cwd`` (default: the repository), as a user
    runs it."""
    cmd, env = cli_command()
    return subprocess.run([*cmd, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd or ROOT, env=env)


def one_line_error(out: subprocess.CompletedProcess[str]) -> str:
    """The run failed with exit 2 and exactly one line on stderr, no traceback."""
    assert out.returncode == 2, (out.returncode, out.stdout, out.stderr)
    assert "Traceback" not in out.stderr + out.stdout, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    return lines[0]


def digest(directory: Path) -> dict[str, tuple[str, int]]:
    """Every file of a directory: content hash and mtime (to prove nothing changed)."""
    return {p.name: (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
            for p in sorted(directory.iterdir())}


def tmpfs(path: Path, size: str) -> bool:
    """Make ``path`` a tmpfs of ``size`` (e.g. ``"1m"``): a small disk that fills up. False
    (``path`` a plain directory) without root or ``mount``; unmount it in a ``finally``."""
    path.mkdir()
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                          capture_output=True).returncode == 0


# -- messages, serialized by rosbags (an independent serializer) ---------------------------

def string_cdr(text: str) -> bytes:
    """std_msgs/String serialized by rosbags."""
    return bytes(TS.serialize_cdr(TS.types["std_msgs/msg/String"](data=text),
                                  "std_msgs/msg/String"))


def joint_cdr(stamp_ns: int, names: list[str], pos: list[float], vel: list[float],
              eff: list[float]) -> bytes:
    """sensor_msgs/JointState serialized by rosbags."""
    import numpy as np

    t = TS.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9,
                                                 nanosec=stamp_ns % 10**9)
    m = TS.types["sensor_msgs/msg/JointState"](
        header=TS.types["std_msgs/msg/Header"](stamp=t, frame_id="world"), name=names,
        position=np.asarray(pos, float), velocity=np.asarray(vel, float),
        effort=np.asarray(eff, float))
    return bytes(TS.serialize_cdr(m, "sensor_msgs/msg/JointState"))


# -- bags ----------------------------------------------------------------------------------

def string_bag(path: Path, count: int = 100, compression: str = "zstd",
               chunk_size: int = 4096, topic: str = "/tick") -> list[bytes]:
    """A bag of ``count`` String messages on ``topic``, 10 ms apart; returns the payloads."""
    w = BagWriter(path, compression=compression, chunk_size=chunk_size)
    w.add_topic(topic, "std_msgs/msg/String", [QosProfile()])
    sent = [string_cdr(f"m{k}") for k in range(count)]
    for k, data in enumerate(sent):
        w.write(topic, data, 1_000_000_000 + k * 10_000_000)
    w.close()
    return sent


def crawler_bag(path: Path, namespaces: tuple[str, ...] = ("",), ticks: int = 30,
                regime: str | None = None, model: str | None = None,
                legs_width: int | None = None, log_step_ns: int = 100_000_000) -> Path:
    """A recording of 2-segment crawlers (the exact solver's run): ``ticks`` states 10 ms
    apart in simulated time, received ``log_step_ns`` apart in wall time (a slow lock-step
    run); ``regime``, ``model`` and ``legs_width`` forge what they name."""
    from crawler_ros.model import Crawler, CrawlerParams

    w = BagWriter(path)
    topics = ("legs", "segments", "regime", "events", "model")
    for ns in namespaces:
        for t in topics:
            w.add_topic(f"{ns}/state/{t}", "sensor_msgs/msg/JointState" if t in (
                "legs", "segments") else "std_msgs/msg/String", [QosProfile()])
    for ns in namespaces:
        w.write(f"{ns}/state/model", string_cdr(model or dialect.model_text(MODEL)), WALL)
    crawlers = {ns: Crawler(CrawlerParams([1.0, 1.0], [1.0, 1.0], 1.0, 1.5))
                for ns in namespaces}
    for k in range(ticks):
        stamp, log = k * 10_000_000, WALL + (k + 1) * log_step_ns
        rate = (0.0, 0.0) if k == 0 else (0.0, -30.0) if k < 15 else (30.0, 0.0)
        for ns, c in crawlers.items():
            if k:
                c.advance(rate, 0.01)
            legs = list(c.legs)[:legs_width] if legs_width else list(c.legs)
            w.write(f"{ns}/state/legs", joint_cdr(stamp, dialect.leg_names(2), legs,
                                                  [0.0] * len(legs), [0.0] * len(legs)), log)
            w.write(f"{ns}/state/segments", joint_cdr(stamp, dialect.segment_names(2),
                                                      list(c.eps), list(rate),
                                                      list(c.tension)), log + 1000)
            code = c.regime.code if regime is None else regime
            w.write(f"{ns}/state/regime", string_cdr(code), log + 2000)
    w.close()
    return path


# -- raw MCAP ------------------------------------------------------------------------------

def mcap_file(path: Path, records: list[object]) -> Path:
    """Raw MCAP: magic, the given records, magic (no summary unless given)."""
    b = RecordBuilder()
    for r in records:
        r.write(b)  # type: ignore[attr-defined]
    path.write_bytes(MAGIC + b.end() + MAGIC)
    return path


def string_schema() -> Schema:
    """The std_msgs/String schema record, as our writer stores it."""
    return Schema(id=1, name="std_msgs/msg/String", encoding="ros2msg",
                  data=message_definition("std_msgs/msg/String").encode())


def chunk_of(records: list[object], compression: str = "", declared: int | None = None,
             crc: bool = True) -> Chunk:
    """A chunk record of ``records``; ``declared`` lies about its uncompressed size."""
    b = RecordBuilder()
    for r in records:
        r.write(b)  # type: ignore[attr-defined]
    raw = b.end()
    data = raw
    if compression == "zstd":
        import zstandard

        data = zstandard.ZstdCompressor().compress(raw)
    return Chunk(compression=compression, data=data, message_start_time=0, message_end_time=0,
                 uncompressed_crc=zlib.crc32(raw) if crc else 0,
                 uncompressed_size=len(raw) if declared is None else declared)


@functools.lru_cache(maxsize=2)
def _zeros_zstd(size: int) -> bytes:
    import zstandard

    c = zstandard.ZstdCompressor(level=3).compressobj()
    parts = [c.compress(b"\0" * (1 << 22)) for _ in range(size >> 22)]
    parts.append(c.flush())
    return b"".join(parts)


def bomb_bag(tmp_path: Path, declared: int | None, size: int = 1 << 30) -> Path:
    """A complete bag (with a summary: ``info`` reads it) whose one zstd chunk decompresses
    to ``size`` bytes (1 GiB of zeros in ~40 KB) while declaring ``declared``."""
    chunk = Chunk(compression="zstd", data=_zeros_zstd(size), message_start_time=0,
                  message_end_time=0, uncompressed_crc=0,
                  uncompressed_size=size if declared is None else declared)
    schema, channel = string_schema(), Channel(1, "/state/regime", "cdr", {}, 1)
    body = RecordBuilder()
    for r in (Header("ros2", "x"), schema, channel, chunk, DataEnd(0)):
        r.write(body)
    data_section = MAGIC + body.end()
    summary = RecordBuilder()
    for r in (schema, channel, Statistics(message_count=1, schema_count=1, channel_count=1,
                                          attachment_count=0, metadata_count=0, chunk_count=1,
                                          message_start_time=0, message_end_time=0,
                                          channel_message_counts={1: 1})):
        r.write(summary)
    footer = RecordBuilder()
    Footer(summary_start=len(data_section), summary_offset_start=0, summary_crc=0).write(footer)
    bag = tmp_path / "bomb"
    bag.mkdir()
    (bag / "bomb_0.mcap").write_bytes(data_section + summary.end() + footer.end() + MAGIC)
    return bag
