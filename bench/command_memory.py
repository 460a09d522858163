"""What a refused oversized command costs ``crawler_sim`` in memory, measured.

Starts the simulator (wall clock, then lock-step), publishes one Float64MultiArray of
``--mb`` MiB at ``actuation/eps_rate`` from this process, waits until the simulator has
refused it and published its diagnostics again, and prints its resident memory before, at
the peak (VmHWM) and after (VmRSS), from ``/proc/PID/status``. ``--smoke``: 16 MiB, a quick
check that every figure is there. ``python bench/command_memory.py [--mb 400]``.
"""

from __future__ import annotations

import argparse
import array
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "test"))

from ros_helpers import BIN, Client, Domain, ros_env, wait_until  # noqa: E402


def memory_mb(pid: int) -> dict[str, float]:
    """VmRSS and VmHWM of a process, in MiB."""
    out = {}
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0]) / 1024
    return out


def measure(mode: str, mb: int, logs: Path) -> dict[str, float]:
    """Before, peak and after for one simulator in ``mode``; raises if it cannot measure."""
    from diagnostic_msgs.msg import DiagnosticArray
    from std_msgs.msg import Float64MultiArray

    domain = Domain()
    log_path = logs / f"sim_{mode}.out"
    client = None
    with open(log_path, "w") as log:
        proc = subprocess.Popen([str(BIN / "crawler_sim"), "--ros-args", "-p",
                                 f"clock_mode:={mode}", "-p", "rate:=20.0"],
                                stdout=log, stderr=subprocess.STDOUT,
                                env=ros_env(domain.id, logs))
        try:
            client = Client(domain.id, "bench_command_memory")
            client.subscribe(DiagnosticArray, "/diagnostics")
            pub = client.publisher(Float64MultiArray, "actuation/eps_rate", depth=1)
            if not wait_until(lambda: pub.get_subscription_count() > 0
                              and client.count("/diagnostics") >= 2, 60.0):
                raise RuntimeError(f"{mode}: the simulator did not come up ({log_path})")
            before = memory_mb(proc.pid)["VmRSS"]
            msg = Float64MultiArray()
            msg.data = array.array("d", bytes(mb << 20))
            pub.publish(msg)
            del msg
            if not wait_until(lambda: "larger than the limit" in log_path.read_text(), 300.0):
                raise RuntimeError(f"{mode}: the command was not refused ({log_path})")
            seen = client.count("/diagnostics")
            if not wait_until(lambda: client.count("/diagnostics") >= seen + 2, 30.0):
                raise RuntimeError(f"{mode}: no diagnostics after the refusal")
            time.sleep(0.5)  # a measurement, not a test: the heap settles
            after = memory_mb(proc.pid)
            return {"before": before, "peak": after["VmHWM"], "after": after["VmRSS"]}
        finally:
            if client is not None:
                client.close()
            proc.terminate()
            proc.wait(30)
            domain.close()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mb", type=int, default=400, help="the command's size in MiB")
    parser.add_argument("--smoke", action="store_true", help="16 MiB, a quick check")
    args = parser.parse_args()
    mb = 16 if args.smoke else args.mb
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    with tempfile.TemporaryDirectory() as tmp:
        for mode in ("wall", "lockstep"):
            m = measure(mode, mb, Path(tmp))
            if not m["peak"] > m["before"] > 0:
                raise RuntimeError(f"{mode}: implausible figures {m}")
            print(f"crawler_sim {mode:<8} refusing a {mb} MiB command: RSS before "
                  f"{m['before']:.0f} MiB, peak {m['peak']:.0f} MiB, after "
                  f"{m['after']:.0f} MiB (kept {m['after'] - m['before']:+.0f} MiB)",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
