"""The README's screenshots, taken by the browser the tests drive (tests/browser_pages.py).

    .venv/bin/python tests/screenshots.py [REPORTS]

writes ``REPORTS/figures/results_page.png`` (the top of the committed
campaign's results page, ``REPORTS/campaign/index.html``) and
``REPORTS/figures/replay.png`` (``REPORTS/figures/table3_vjwln.html`` at
load, overlays shown), both 1200×800. REPORTS defaults to the checkout's
``reports/``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from browser_pages import REPLAY_READY, browser, open_page

ROOT = Path(__file__).resolve().parents[1]
SHOTS = {"results_page.png": ("campaign/index.html", None), "replay.png": ("figures/table3_vjwln.html", REPLAY_READY)}


def take(reports: Path) -> list[Path]:
    """Open each page, check that it loaded cleanly, and write its screenshot; return the PNGs."""
    written = []
    with browser() as b:
        for name, (page, ready) in SHOTS.items():
            opened = open_page(b, reports / page, ready=ready)
            opened.check()
            path = reports / "figures" / name
            opened.screenshot(path)
            written.append(path)
    return written


if __name__ == "__main__":
    for path in take(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "reports"):
        print(f"wrote {path}")
