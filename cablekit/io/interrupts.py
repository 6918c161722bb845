"""Ctrl-C held back for the few steps that must not be cut in two.

Creating a temporary folder and registering its removal, or swapping a
finished result onto an old one, are short steps that an interrupt must not
split: cut between them, Python's ``KeyboardInterrupt`` would leave a
temporary behind or, mid-swap, no result at all. :func:`interrupts_deferred`
records a SIGINT that arrives meanwhile and delivers it once the block is done.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
    """Hold SIGINT back for the body, then deliver it to the handler that was there.

    Only the main thread can install signal handlers; elsewhere (signals are
    delivered to the main thread anyway) the body simply runs. A SIGINT that
    arrives during the body is raised again with :func:`signal.raise_signal`
    after the old handler is back, so by default ``KeyboardInterrupt`` comes
    from the end of the ``with`` block, where the caller's cleanup is in force.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        if received:
            signal.raise_signal(signal.SIGINT)
