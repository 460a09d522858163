"""A command refused for its size does not keep its memory in ``crawler_sim``.

Fast DDS reassembles a large sample into the reader's payload pool, which keeps its grown
size for reuse (docs/simulator.md, "Oversized commands"). Measured from outside: the
simulator's resident memory (``/proc/PID/status``) before a large command and once it has
said what it did, then a valid command still works.
"""

from __future__ import annotations

import array
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from ros_helpers import wait_until  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

MB = 1 << 20
BIG = 64 * MB  # well above every accepted command, and light on a shared machine


def rss_mb(pid: int) -> float:
    """Resident memory of a process, in MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    raise AssertionError(f"no VmRSS for {pid}")


def settled(client, sim, n: int) -> float:
    """The simulator's memory once it has refused ``n`` large commands and gone on (a
    /diagnostics message after the refusal: the callback that held the bytes is over)."""
    assert wait_until(lambda: sim.output.count("larger than the limit") >= n, 120.0), \
        sim.output
    seen = client.count("/diagnostics")
    assert wait_until(lambda: client.count("/diagnostics") >= seen + 2, 30.0)
    return rss_mb(sim.proc.pid)


def big_command(size: int) -> Float64MultiArray:
    msg = Float64MultiArray()
    msg.data = array.array("d", bytes(size))
    return msg


def test_wall_clock_gives_the_memory_back_and_keeps_listening(client, launch) -> None:
    states = client.subscribe(JointState, "state/segments")
    client.subscribe(DiagnosticArray, "/diagnostics")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate", depth=1)
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=wall", "-p", "rate:=20.0",
                 "-p", "command_timeout:=0.0")
    assert wait_until(lambda: pub.get_subscription_count() > 0 and len(states) > 2, 60.0)
    before = rss_mb(sim.proc.pid)
    pub.publish(big_command(BIG))
    after = settled(client, sim, 1)
    # without a new reader the grown pool stays: about BIG more than before
    assert after < before + BIG / MB / 4, (before, after)
    assert "re-subscribed to give back the memory" in sim.output
    want = (0.01, -0.02)
    for _ in range(60):  # bounded: until the new reader is matched and takes it
        pub.publish(Float64MultiArray(data=list(want)))
        if wait_until(lambda: tuple(states[-1].velocity) == want, 1.0):
            break
    assert tuple(states[-1].velocity) == want
    assert sim.alive() and "Traceback" not in sim.output


def test_lockstep_keeps_one_grown_pool_whatever_the_number_of_refusals(client,
                                                                        launch) -> None:
    """The EventsExecutor keeps a destroyed reader: no re-subscription there, and the one
    grown pool is reused, so a second refusal adds nothing."""
    client.subscribe(DiagnosticArray, "/diagnostics")
    pub = client.publisher(Float64MultiArray, "actuation/eps_rate", depth=1)
    sim = launch("crawler_sim", "--ros-args", "-p", "clock_mode:=lockstep", "-p",
                 "rate:=20.0")
    assert wait_until(lambda: pub.get_subscription_count() > 0, 60.0)
    pub.publish(big_command(BIG))
    once = settled(client, sim, 1)
    pub.publish(big_command(BIG))
    twice = settled(client, sim, 2)
    assert twice < once + BIG / MB / 4, (once, twice)
    assert "re-subscribed" not in sim.output
    assert sim.alive() and "Traceback" not in sim.output
