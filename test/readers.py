"""Independent readers of what our code writes (not our code): what the tests compare our
output with.

- bags: ``rosbags`` (``read_with_rosbags``), ``mcap``'s own stream reader
  (``mcap_stream_count``), ``mcap_ros2``'s decoder (``read_with_mcap_ros2``), ``pymcap-cli
  doctor`` (``doctor``), and the counts ``metadata.yaml`` declares (``metadata_counts``);
- the live view: ``FoxgloveClient``, a Foxglove WebSocket client on ``websockets``, written
  from the protocol specification (github.com/foxglove/ws-protocol docs/spec.md).
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def read_with_rosbags(path: Path) -> dict[str, int]:
    """Every message of every topic, deserialized by rosbags; counts per topic."""
    counts: dict[str, int] = {}
    with AnyReader([path], default_typestore=TYPESTORE) as reader:
        for conn, _t, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
    return counts


def read_with_mcap_ros2(path: Path) -> dict[str, int]:
    """Every message of every .mcap file of a bag directory, decoded by mcap_ros2 from the
    file's own schemas; counts per topic."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    counts: dict[str, int] = {}
    for f in sorted(path.glob("*.mcap")):
        with open(f, "rb") as stream:
            reader = make_reader(stream, decoder_factories=[DecoderFactory()])
            for _schema, channel, _message, _decoded in reader.iter_decoded_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def metadata_counts(bag: Path) -> dict[str, int]:
    """Messages per topic as the bag's metadata.yaml declares them."""
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    return {t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"]}


def mcap_stream_count(path: Path) -> int:
    """Messages the mcap package's own stream reader yields before a file's tail breaks."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    n = 0
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f).records:
                n += isinstance(rec, Message)
        except Exception:  # noqa: BLE001 - the truncated tail
            pass
    return n


def doctor(mcap: Path) -> subprocess.CompletedProcess[str]:
    """``pymcap-cli doctor FILE``: the mcap CLI's own checks of one file."""
    return subprocess.run([str(Path(sys.executable).with_name("pymcap-cli")), "doctor",
                           str(mcap)], capture_output=True, text=True, timeout=120)


# -- the live view -----------------------------------------------------------------------------

SUBPROTOCOL = "foxglove.sdk.v1"
#: The older name, all that Lichtblick before PR #819, PlotJuggler and roslibjs-foxglove offer.
LEGACY = "foxglove.websocket.v1"


class FoxgloveClient:
    """One connection; ``json``, ``data``, ``times``, ``responses`` and ``states`` fill as
    messages come, ``events`` holds every message's kind in arrival order."""

    def __init__(self, url: str, timeout: float = 30.0,
                 subprotocols: tuple[str, ...] = (SUBPROTOCOL,)) -> None:
        from websockets.sync.client import connect  # the live extra: imported when used

        deadline = time.monotonic() + timeout
        while True:  # the server may still be starting: bounded retries
            try:
                # the context-manager form: what every websockets version supports
                self._connection = connect(url, subprotocols=list(subprotocols),
                                           open_timeout=5, max_size=1 << 24)
                self.ws = self._connection.__enter__()
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
        self.subprotocol = self.ws.subprotocol
        self.lock = threading.Lock()
        self.json: list[dict[str, Any]] = []
        self.data: dict[int, list[tuple[int, bytes]]] = {}
        self.times: list[int] = []
        self.responses: dict[int, tuple[int, str, bytes]] = {}
        self.states: list[dict[str, Any]] = []
        self.events: list[tuple[str, Any]] = []
        self.closed = False
        self._stop = False
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        from websockets.exceptions import ConnectionClosed

        while not self._stop:
            try:
                msg = self.ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            except ConnectionClosed:
                self.closed = True
                return
            with self.lock:
                if isinstance(msg, str):
                    self.json.append(json.loads(msg))
                    self.events.append((self.json[-1].get("op"), self.json[-1]))
                    continue
                op = msg[0]
                if op == 1:
                    sub, log_time = struct.unpack_from("<IQ", msg, 1)
                    self.data.setdefault(sub, []).append((log_time, bytes(msg[13:])))
                    self.events.append(("data", (sub, log_time)))
                elif op == 2:
                    self.times.append(struct.unpack_from("<Q", msg, 1)[0])
                    self.events.append(("time", self.times[-1]))
                elif op == 3:
                    service, call, n = struct.unpack_from("<III", msg, 1)
                    encoding = msg[13:13 + n].decode()
                    self.responses[call] = (service, encoding, bytes(msg[13 + n:]))
                elif op == 5:  # playback state (foxglove-sdk's layout)
                    status, now, speed, did_seek, n = struct.unpack_from("<BQfBI", msg, 1)
                    self.states.append({"status": status, "time": now, "speed": speed,
                                        "did_seek": bool(did_seek),
                                        "id": bytes(msg[19:19 + n]).decode()})
                    self.events.append(("state", self.states[-1]))

    def wait(self, predicate: Callable[[], Any], timeout: float = 20.0) -> Any:
        """The first truthy value of ``predicate`` within ``timeout`` s (None if none)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self.lock:
                value = predicate()
            if value:
                return value
            time.sleep(0.01)
        with self.lock:
            return predicate()

    def ops(self, op: str) -> list[dict[str, Any]]:
        """Every JSON message of type ``op`` so far (call under ``wait`` or ``lock``)."""
        return [m for m in self.json if m.get("op") == op]

    def send(self, message: dict[str, Any]) -> None:
        """A JSON control message."""
        self.ws.send(json.dumps(message))

    def call(self, service_id: int, call_id: int, payload: bytes,
             encoding: str = "json") -> None:
        """A service call request (binary opcode 2)."""
        enc = encoding.encode()
        self.ws.send(struct.pack("<BIII", 2, service_id, call_id, len(enc)) + enc + payload)

    def playback(self, play: bool, speed: float, seek_ns: int | None, request_id: str) -> None:
        """A playback control request (binary opcode 3, foxglove-sdk's layout)."""
        rid = request_id.encode()
        self.ws.send(struct.pack("<BBfBQI", 3, 0 if play else 1, speed, seek_ns is not None,
                                 seek_ns or 0, len(rid)) + rid)

    def close(self) -> None:
        """Close the connection and stop reading."""
        self._stop = True
        self._connection.__exit__(None, None, None)
        self._thread.join(timeout=5)


