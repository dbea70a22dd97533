"""Ctrl-C during a campaign, noted by a signal handler and raised where the runner can act on it.

Python's default SIGINT handler raises :class:`KeyboardInterrupt` in whatever
the main thread is running at that instant. While a campaign waits on its
workers that is often a ``__del__`` method or a weakref callback (Dask's
futures release their keys from ``__del__``), and an exception raised there is
printed as "Exception ignored in …" and dropped: the interrupt was lost, and
the campaign went on to the end and exited 0, as if nobody had pressed Ctrl-C.

Inside :class:`DeferredInterrupt` the handler only notes the signal;
:meth:`DeferredInterrupt.check` raises :class:`KeyboardInterrupt` at the
runner's next poll (every few tens of ms), and leaving the block with a
noted signal raises it too, so an interrupt is never lost. A second Ctrl-C
raises at once, as the default handler would (it is still noted, should that
one land in a ``__del__`` as well). Outside the main thread (where Python
allows no signal handler) and when SIGINT is not Python's default handler
(e.g. an embedding application's), the block changes nothing.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType

__all__ = ["DeferredInterrupt"]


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
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)  # type: ignore[arg-type]
            self._installed = False
        if self.pending and exc_type is None:
            raise KeyboardInterrupt
