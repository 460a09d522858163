"""Benchmark the bridge's front (``crawler_ros.live.gate``): what one more hop costs.

A foxglove-sdk server with one channel; a ``websockets`` client subscribes to it directly,
then through the gate, in the same run. The server logs ``--count`` messages of each size
at each rate (a sleep-paced loop); the client counts what arrives and when the last one
came. Printed: received / sent and the wall time to the last message, direct and through
the gate, and their ratio. The SDK drops messages for a client that does not keep up (its
lossy per-client queue); the gate, reading as fast as it can, is such a client.

Run: ``python -m bench.gate`` or ``python bench/gate.py`` (``--count 5000``).
"""

from __future__ import annotations

import argparse
import json
import struct
import threading
import time

import foxglove
from websockets.sync.client import connect

from crawler_ros.live.gate import Gate

RATES = (1_000, 5_000, 20_000)  # messages per second offered
SIZES = (200, 20_000)  # bytes per message


def run(url: str, channel: foxglove.Channel, count: int, rate: int, size: int) -> tuple[int,
                                                                                        float]:
    """(messages received, seconds from the first sent to the last received)."""
    got = [0]
    last = [0.0]
    with connect(url, subprotocols=["foxglove.sdk.v1"], max_size=1 << 24) as ws:
        channel_id = None
        while channel_id is None:
            m = json.loads(ws.recv(timeout=10))
            if m.get("op") == "advertise":
                channel_id = m["channels"][0]["id"]
        ws.send(json.dumps({"op": "subscribe",
                            "subscriptions": [{"id": 1, "channelId": channel_id}]}))
        time.sleep(0.5)  # the subscription reaches the server (a bench, not a test)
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
                    got[0] += 1
                    last[0] = time.monotonic()

        reader = threading.Thread(target=read, daemon=True)
        reader.start()
        payload = b"x" * size
        t0 = time.monotonic()
        for k in range(count):
            channel.log(payload, log_time=k)
            due = t0 + (k + 1) / rate
            pause = due - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        deadline = time.monotonic() + 5.0
        while got[0] < count and time.monotonic() < deadline:
            time.sleep(0.01)
        done.set()
        reader.join(2)
    return got[0], (last[0] - t0) if got[0] else float("nan")


def main() -> None:
    """Direct against gated, each rate and size, one run."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=5000)
    a = ap.parse_args()
    ctx = foxglove.Context()
    server = foxglove.start_server(name="bench", host="127.0.0.1", port=0, context=ctx)
    channel = foxglove.Channel("/bench", message_encoding="json", context=ctx)
    gate = Gate("127.0.0.1", 0, lambda: server.port)
    try:
        print(f"{'size':>7} {'rate':>7} {'direct':>16} {'gate':>16} {'gate/direct':>12}")
        for size in SIZES:
            for rate in RATES:
                d_n, d_s = run(f"ws://127.0.0.1:{server.port}", channel, a.count, rate, size)
                g_n, g_s = run(f"ws://127.0.0.1:{gate.port}", channel, a.count, rate, size)
                if not d_n or not g_n:
                    raise SystemExit(f"nothing arrived (direct {d_n}, gate {g_n}): no result")
                print(f"{size:>7} {rate:>7} {d_n:>6}/{a.count} {d_s:6.2f}s "
                      f"{g_n:>6}/{a.count} {g_s:6.2f}s {g_n / d_n:>11.3f}x")
    finally:
        gate.close()
        server.stop()


if __name__ == "__main__":
    main()
