"""The common ``main()`` of every node: init, spin, clean shutdown on SIGINT / SIGTERM."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from ..model import ModelError


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Create the node, spin it until shutdown, and tear down cleanly.

    The executor is rclpy's SingleThreadedExecutor: the EventsExecutor (faster in
    isolation) holds the GIL while it spins, which starves Python threads and, measured
    here, leaves SIGINT / SIGTERM unanswered.

    A configuration error while constructing the node (ModelError) is reported on one line
    and exits with status 2. SIGINT and SIGTERM end the spin and exit 0.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node = None
    code = 0
    try:
        executor = SingleThreadedExecutor()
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
