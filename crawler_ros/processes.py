"""Child processes that end with their parent: the kernel's death signal, and a watchdog.

A process pool's workers or a helper program must not outlive the process that started
them (a killed sweep must not leave its workers at full CPU). On Linux the kernel sends the
child a signal when its parent dies (``prctl(PR_SET_PDEATHSIG)``); elsewhere, and as a
second line, a daemon thread in the child ends it once its parent process is gone.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

PR_SET_PDEATHSIG = 1
#: How often the watchdog looks at its parent (seconds).
WATCH_SECONDS = 0.5


def die_with_parent(sig: int = signal.SIGKILL) -> bool:
    """In the child: be sent ``sig`` when the parent dies (Linux; False elsewhere).

    The signal follows the *thread* that forked the child; fork from a thread that lives as
    long as the children (the main thread).
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        return int(ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0,
                                                           0)) == 0
    except (OSError, AttributeError):
        return False


def _watch(parent: int) -> None:
    stop = threading.Event()
    while not stop.wait(WATCH_SECONDS):
        if os.getppid() != parent:
            os._exit(1)  # orphaned: nobody will read what this process makes


def exit_with_parent(parent: int) -> None:
    """In the child of ``parent``: end now if it is already gone, else when it goes (a
    death signal where the kernel has one, plus a watchdog thread everywhere)."""
    die_with_parent(signal.SIGKILL)
    if os.getppid() != parent:  # died before the death signal was armed
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="exit-with-parent",
                     daemon=True).start()
