"""Ctrl-C while waiting on worker processes, noted by a signal handler and raised where the caller can act on it.

Python's default SIGINT handler raises :class:`KeyboardInterrupt` in whatever
the main thread is running at that instant. While a campaign or ``redres
reproduce --jobs K`` waits on its workers that is often a ``__del__`` method or a weakref callback (Dask's
futures release their keys from ``__del__``), and an exception raised there is
printed as "Exception ignored in …" and dropped: the interrupt was lost, and
the campaign went on to the end and exited 0, as if nobody had pressed Ctrl-C.

Inside :class:`DeferredInterrupt` the handler only notes the signal;
:meth:`DeferredInterrupt.check` raises :class:`KeyboardInterrupt` at the
caller's next poll (every few tens of ms; :func:`wait_result` polls a future
so), and leaving the block with a
noted signal raises it too, so an interrupt is never lost. A second Ctrl-C
raises at once, as the default handler would (it is still noted, should that
one land in a ``__del__`` as well). Outside the main thread (where Python
allows no signal handler) and when SIGINT is not Python's default handler
(e.g. an embedding application's), the block changes nothing.
"""

from __future__ import annotations

import signal
import threading
import time
from types import FrameType, TracebackType
from typing import Any

__all__ = ["DeferredInterrupt", "check_interrupt", "wait_result"]

#: The blocks entered and not yet left (innermost last).
_ACTIVE: list[DeferredInterrupt] = []
#: Seconds between two looks at a future in :func:`wait_result`.
POLL_S = 0.02


class DeferredInterrupt:
    """A context in which SIGINT is noted, then raised as KeyboardInterrupt by :meth:`check` or on exit."""

    def __init__(self) -> None:
        self.pending = False
        self._previous: object = None
        self._installed = False

    def __enter__(self) -> DeferredInterrupt:
        if threading.current_thread() is threading.main_thread() \
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._previous = signal.signal(signal.SIGINT, self._note)
            self._installed = True
        _ACTIVE.append(self)
        return self

    def _note(self, signum: int, frame: FrameType | None) -> None:
        if self.pending:  # the second Ctrl-C: at once
            raise KeyboardInterrupt
        self.pending = True

    def check(self) -> None:
        """Raise KeyboardInterrupt if SIGINT came since the block began."""
        if self.pending:
            raise KeyboardInterrupt

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)  # type: ignore[arg-type]
            self._installed = False
        if self.pending and exc_type is None:
            raise KeyboardInterrupt


def check_interrupt() -> None:
    """Raise KeyboardInterrupt if a SIGINT was noted by any :class:`DeferredInterrupt` block now open."""
    for block in _ACTIVE:
        block.check()


def wait_result(future: Any) -> Any:
    """``future.result()`` (a ``concurrent.futures`` or Dask future), raising a Ctrl-C noted meanwhile.

    Inside a :class:`DeferredInterrupt` block the wait polls ``future.done()``
    every :data:`POLL_S` seconds and calls :func:`check_interrupt`; outside one
    it is ``future.result()`` (the default handler interrupts the wait itself).
    """
    if _ACTIVE:
        while not future.done():
            check_interrupt()
            time.sleep(POLL_S)
        check_interrupt()
    return future.result()
