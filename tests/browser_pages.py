"""Opening redres's HTML pages in a real browser: the system's Chromium driven by Playwright.

Shared by tests/test_browser.py and tests/screenshots.py (the README's
screenshots). No browser is downloaded: Playwright drives the Chromium that
``.ci/run`` installs from the distribution's packages (``apt-get install
chromium``), found at :data:`CHROMIUM_PATHS` or on ``PATH``.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

CHROMIUM_PATHS = ("/usr/bin/chromium", "/usr/bin/chromium-browser")
#: Page loads and first renders under a loaded CI machine (two cores shared) [ms].
TIMEOUT_MS = 240_000
VIEW = {"width": 1200, "height": 800}


def chromium() -> str | None:
    """The system's Chromium executable, or None."""
    for path in CHROMIUM_PATHS:
        if os.access(path, os.X_OK):
            return path
    return shutil.which("chromium") or shutil.which("chromium-browser")


@dataclass
class Opened:
    """A page opened in the browser and what it reported: console messages, uncaught errors, requests."""

    page: object
    console: list[tuple[str, str]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    network: list[str] = field(default_factory=list)

    def problems(self) -> list[str]:
        """Uncaught exceptions, console errors, binding warnings and requests beyond file: and data: URLs."""
        out = [f"uncaught: {e}" for e in self.errors]
        out += [f"console {kind}: {text}" for kind, text in self.console
                if kind == "error" or "PropertyBinding" in text]
        return out + [f"network request: {url}" for url in self.network]

    def check(self) -> None:
        """Fail (AssertionError) on any of :meth:`problems`."""
        problems = self.problems()
        assert not problems, "the page did not load cleanly:\n" + "\n".join(problems)

    def screenshot(self, path: Path | None = None) -> np.ndarray:
        """The view as an (H, W, 3) uint8 array (also written to ``path`` as PNG when given)."""
        from PIL import Image

        png = self.page.screenshot(path=str(path) if path else None)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


@contextlib.contextmanager
def browser() -> Iterator[object]:
    """A headless Chromium (Playwright's sync API) on the system's executable."""
    from playwright.sync_api import sync_playwright

    path = chromium()
    assert path is not None, "no Chromium found (apt-get install chromium)"
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=["--enable-unsafe-swiftshader"])
        try:
            yield b
        finally:
            b.close()


def open_page(b, path: Path, *, fragment: str = "", ready: str | None = None, view=VIEW) -> Opened:
    """Open ``path`` (a local file, ``#fragment`` appended) and wait for it to load (and for the JS
    condition ``ready`` when given); every console message, error and outside request is recorded."""
    page = b.new_page(viewport=view)
    opened = Opened(page)
    page.on("console", lambda m: opened.console.append((m.type, m.text)))
    page.on("pageerror", lambda e: opened.errors.append(str(e)))
    page.on("request", lambda r: None if r.url.startswith(("file:", "data:", "blob:", "about:"))
            else opened.network.append(r.url))
    page.goto(Path(path).resolve().as_uri() + (f"#{fragment}" if fragment else ""), timeout=TIMEOUT_MS)
    if ready:
        page.wait_for_function(ready, timeout=TIMEOUT_MS)
    page.wait_for_timeout(300)  # a frame rendered after the last change
    return opened


#: True once a replay has run every scene command and framed its camera.
REPLAY_READY = "document.body.dataset.redresReady === '1'"


def robot_span(opened: Opened) -> float:
    """Share of the view's height the replayed robot's pixels span: the view with the robot against the
    same view with the robot hidden, pixels that differ by more than 40 (of 255) in a channel."""
    shown = opened.screenshot().astype(int)
    opened.page.evaluate("""() => { viewer.scene_tree.find(["meshcat", "robot"]).object.visible = false;
                                    viewer.set_dirty(); }""")
    opened.page.wait_for_timeout(300)
    hidden = opened.screenshot().astype(int)
    opened.page.evaluate("""() => { viewer.scene_tree.find(["meshcat", "robot"]).object.visible = true;
                                    viewer.set_dirty(); }""")
    opened.page.wait_for_timeout(300)
    rows = np.flatnonzero((np.abs(shown - hidden).max(axis=2) > 40).any(axis=1))
    return 0.0 if rows.size == 0 else (rows[-1] - rows[0] + 1) / shown.shape[0]
