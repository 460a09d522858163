"""What every node shares: ``main()`` (init, spin, clean shutdown on SIGINT / SIGTERM),
teardown, and reading its declared parameters."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Iterable, Sequence

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ..model import ModelError


def run_node(factory: Callable[[], Node], args: Sequence[str] | None = None,
             events: bool | Callable[[Node], bool] = False) -> int:
    """Create the node, spin it until SIGINT / SIGTERM, and tear down cleanly (exit 0).

    Default executor: rclpy's SingleThreadedExecutor. ``events`` (True, or a predicate on
    the constructed node) selects the EventsExecutor, measured here to keep up with 10k
    msg/s where the other loses above ~3k. It holds the GIL while it spins and does not wake
    up for rclpy's signal handling, so it is driven by ``spin_once`` with a timeout and our
    own signal handlers (whenever ``events`` is not False, whichever executor is picked);
    only for nodes without Python threads of their own while it spins. A configuration
    error while constructing the node (ModelError) is reported on one line and exits with
    status 2.
    """
    own_signals = events is not False
    options = SignalHandlerOptions.NO if own_signals else SignalHandlerOptions.ALL
    rclpy.init(args=list(args) if args is not None else None,
               signal_handler_options=options)
    stop: list[int] = []
    if own_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda number, _frame: stop.append(number))
    node = None
    code = 0
    try:
        node = factory()
        use_events = events(node) if callable(events) else events
        executor = _events_executor() if use_events else SingleThreadedExecutor()
        executor.add_node(node)
        if own_signals:
            while not stop and rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
        else:
            executor.spin()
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
            destroy(node)
        rclpy.try_shutdown()
    return code


def destroy(node: Node) -> None:
    """Stop what the node runs itself (its ``close()``, if any), then destroy it."""
    close = getattr(node, "close", None)
    if close is not None:
        close()
    node.destroy_node()


def parameter_values(node: Node, names: Iterable[str],
                     changes: Sequence[Parameter] = ()) -> dict[str, object]:
    """The values of the parameters ``names``, with ``changes`` (a pending set) applied."""
    values = {name: node.get_parameter(name).value for name in names}
    for p in changes:
        values[p.name] = p.value
    return values


def _events_executor() -> Executor:
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()
