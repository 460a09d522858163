"""The common ``main()`` of every node: init, spin, clean shutdown on SIGINT / SIGTERM."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from ..model import ModelError


def make_executor(events: bool) -> object:
    """rclpy's EventsExecutor if ``events`` (and available), else SingleThreadedExecutor.

    The EventsExecutor holds the GIL while it spins, so nodes that run Python threads of
    their own (the simulator's solver thread) must use the SingleThreadedExecutor.
    """
    if events:
        try:
            from rclpy.experimental import EventsExecutor

            return EventsExecutor()
        except ImportError:  # pragma: no cover - older rclpy
            pass
    return SingleThreadedExecutor()


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             events_executor: bool = False) -> int:
    """Create the node, spin it until shutdown, and tear down cleanly.

    A configuration error while constructing the node (ModelError) is reported on one line
    and exits with status 2. SIGINT and SIGTERM end the spin and exit 0.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node = None
    code = 0
    try:
        executor = make_executor(events_executor)
        node = factory()
        executor.add_node(node)  # type: ignore[attr-defined]
        executor.spin()  # type: ignore[attr-defined]
    except ModelError as e:
        print(f"[FATAL] invalid parameters: {e}", file=sys.stderr)
        code = 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # a signal shut the context down while the node was being set up: a normal end
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if close is not None:
                close()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
