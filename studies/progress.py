"""The progress bar of long commands (``redres campaign``, ``redres reproduce``): done, rate, time left.

One tqdm bar on stderr, set up alike everywhere: counted in runs, its rate
smoothed over recent runs (``smoothing=0.1``) so that the estimate of the
time left follows the current pace; messages are printed above it.
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str, *, enabled: bool | None = True, unit: str = "run"):
    """A tqdm bar on stderr of ``total`` units labelled ``desc``.

    ``enabled``: True shows it, False makes it a no-op, None shows it only
    when stderr is a terminal. ``bar.update(k)`` counts finished units;
    ``bar.write(text, file=sys.stderr)`` prints a line above the bar.
    """
    from tqdm import tqdm

    disable = None if enabled is None else not enabled
    return tqdm(total=total, unit=unit, disable=disable, file=sys.stderr, smoothing=0.1, desc=desc)
