"""Benchmark the bridge's front (``crawler_ros.live.gate``): what one more hop costs.

A foxglove-sdk server with one channel; a ``websockets`` client subscribes to it directly,
then through the gate, in the same run. The server logs ``--count`` messages of each size
at each rate (a sleep-paced loop); the client counts what arrives and when the last one
came. Printed: received / sent and the wall time to the last message, direct and through
the gate, and their ratio. The SDK drops messages for a client that does not keep up (its
lossy per-client queue); the gate, reading as fast as it can, is such a client.

Run: ``python -m bench.gate`` from the repository root (``--count 5000``; ``--smoke``: 200
messages at 1k msg/s, both sizes).
"""

from __future__ import annotations

import argparse
import json
import struct
import threading
import time
from collections.abc import Callable

import foxglove
from websockets.sync.client import connect

from crawler_ros.live.gate import Gate

from .measure import NoMeasurement, measured

RATES = (1_000, 5_000, 20_000)  # messages per second offered
SIZES = (200, 20_000)  # bytes per message
PROBE = b"p"  # sent until one comes back: the subscription is in place (not counted)


def run(url: str, channel: foxglove.Channel, count: int, rate: int, size: int) -> tuple[int,
                                                                                        float]:
    """(messages received, seconds from the first sent to the last received)."""
    got = [0]
    probes = [0]
    last = [0.0]
    with connect(url, subprotocols=["foxglove.sdk.v1"], max_size=1 << 24) as ws:
        channel_id = None
        for _ in range(100):  # bounded: the advertisement comes first
            m = json.loads(ws.recv(timeout=10))
            if m.get("op") == "advertise":
                channel_id = m["channels"][0]["id"]
                break
        if channel_id is None:
            raise NoMeasurement("the gate", "the server advertised no channel")
        ws.send(json.dumps({"op": "subscribe",
                            "subscriptions": [{"id": 1, "channelId": channel_id}]}))
        done = threading.Event()

        def read() -> None:
            while not done.is_set():
                try:
                    msg = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                except Exception:  # noqa: BLE001 - closed
                    return
                if isinstance(msg, bytes) and msg[0] == 1 and struct.unpack_from("<I", msg,
                                                                                  1)[0] == 1:
                    if len(msg) - 13 == len(PROBE):
                        probes[0] += 1
                        continue
                    got[0] += 1
                    last[0] = time.monotonic()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        # the subscription has reached the server once a probe comes back (bounded)
        for _ in range(100):
            channel.log(PROBE, log_time=0)
            if wait_for(lambda: probes[0] > 0, 0.1):
                break
        if not probes[0]:
            done.set()
            raise NoMeasurement("the gate", f"the subscription through {url} never took")
        payload = b"x" * size
        t0 = time.monotonic()
        for k in range(count):
            channel.log(payload, log_time=k)
            due = t0 + (k + 1) / rate
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        wait_for(lambda: got[0] >= count, 5.0)
        done.set()
        reader.join(2)
    return got[0], (last[0] - t0) if got[0] else float("nan")


def wait_for(predicate: Callable[[], bool], timeout: float) -> bool:
    """Poll ``predicate`` until it holds or ``timeout`` s pass."""
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        time.sleep(0.005)
    return predicate()


def main() -> None:
    """Direct against gated, each rate and size, one run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=5000)
    ap.add_argument("--smoke", action="store_true", help="200 messages at 1k msg/s")
    a = ap.parse_args()
    count, rates = (200, RATES[:1]) if a.smoke else (a.count, RATES)
    ctx = foxglove.Context()
    server = foxglove.start_server(name="bench", host="127.0.0.1", port=0, context=ctx)
    channel = foxglove.Channel("/bench", message_encoding="json", context=ctx)
    gate = Gate("127.0.0.1", 0, lambda: server.port)
    try:
        print(f"{'size':>7} {'rate':>7} {'direct':>16} {'gate':>16} {'gate/direct':>12}")
        for size in SIZES:
            for rate in rates:
                d_n, d_s = run(f"ws://127.0.0.1:{server.port}", channel, count, rate, size)
                g_n, g_s = run(f"ws://127.0.0.1:{gate.port}", channel, count, rate, size)
                what = f"{size}-byte messages at {rate} msg/s"
                measured(d_n, f"{what}, direct", "nothing arrived")
                measured(g_n, f"{what}, through the gate", "nothing arrived")
                print(f"{size:>7} {rate:>7} {d_n:>6}/{count} {measured(d_s, what):6.2f}s "
                      f"{g_n:>6}/{count} {measured(g_s, what):6.2f}s {g_n / d_n:>11.3f}x",
                      flush=True)
    finally:
        gate.close()
        server.stop()


if __name__ == "__main__":
    main()
