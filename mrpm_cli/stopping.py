"""SIGTERM: a stop that loses no training.

The command line turns SIGTERM into ``Stopped``, which unwinds like Ctrl-C's
KeyboardInterrupt (a folder a command made is cleaned up again, one line, exit 143). A
training loop defers it to the end of the generation, writes a checkpoint and only then
raises it, so a run stopped by ``kill``, a scheduler or a sweep keeps everything it
trained: ``with deferred_stop() as stop: while ... and not stop.requested: ...``.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Iterator

EXIT_CODE = 128 + signal.SIGTERM


class Stopped(BaseException):
    """SIGTERM arrived. A BaseException, like KeyboardInterrupt, so that no
    ``except Exception`` (a sweep's failed job) swallows it."""


def _raise_stopped(signum, frame):
    raise Stopped("stopped (SIGTERM)")


def stop_on_sigterm() -> None:
    """From now on SIGTERM raises ``Stopped`` in this process (main thread only)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _raise_stopped)


class StopRequest:
    requested = False


@contextmanager
def deferred_stop() -> Iterator[StopRequest]:
    """Within the block SIGTERM only sets ``requested``: the caller finishes its step,
    saves, and raises ``Stopped`` itself. Outside the main thread nothing changes."""
    request = StopRequest()
    if threading.current_thread() is not threading.main_thread():
        yield request
        return

    def note(signum, frame):
        request.requested = True

    before = signal.signal(signal.SIGTERM, note)
    try:
        yield request
    finally:
        signal.signal(signal.SIGTERM, before if before is not None else signal.SIG_DFL)
