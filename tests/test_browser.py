"""The results page and the replays opened in headless Chromium (Playwright on the system's browser).

Skipped with the reason when no Chromium or no Playwright is installed,
except in CI (``CI=true``), where ``.ci/run`` installs Chromium and a skip
would hide a page that does not load: there it is a failure.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from browser_pages import REPLAY_READY, browser, chromium, open_page, robot_span

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
METHODS = ["ln", "vjwln"]

_why = ("no Chromium (apt-get install chromium; .ci/run does)" if chromium() is None else
        None)
try:
    import playwright.sync_api  # noqa: F401
except ImportError:
    _why = _why or "Playwright is not installed (pip install -e '.[test]')"
if _why and os.environ.get("CI") == "true":
    pytest.fail(f"CI=true but the browser tests cannot run: {_why}", pytrace=False)
pytestmark = pytest.mark.skipif(_why is not None, reason=_why or "")


@pytest.fixture(scope="module")
def chrome():
    with browser() as b:
        yield b


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """A small campaign written by the command line, its worst run per method replayed."""
    out = tmp_path_factory.mktemp("campaign")
    subprocess.run([str(BIN / "redres"), "campaign", "--family", "case1", "--seeds", "3", "--method", *METHODS,
                    "--duration", "0.3", "--workers", "1", "--replay-worst", "1", "--no-progress", "--out", str(out)],
                   check=True, capture_output=True, text=True)
    return out


@pytest.fixture(scope="module")
def replay(tmp_path_factory):
    """The committed paper replay (reports/figures/table3_vjwln.html) rebuilt from a fresh run, as
    `redres reproduce` writes it."""
    from redres.study import run_study
    from redres_studies.commands import _write_replays
    from redres_studies.paper import STUDIES

    (path,) = _write_replays(run_study(STUDIES["table3"], ["vjwln"]), tmp_path_factory.mktemp("replay"))
    return path


def test_the_campaign_writes_a_results_page_that_loads_cleanly(campaign, chrome):
    page = campaign / "index.html"
    assert page.is_file()
    opened = open_page(chrome, page)
    opened.check()
    p = opened.page
    assert p.evaluate("typeof Plotly") == "object"
    assert p.locator(".js-plotly-plot").count() == 5  # one family / robot: rates, tolerance, IAE, violation, pairs
    assert p.locator(".js-plotly-plot .main-svg").count() >= 5  # drawn, not only declared
    rows = p.locator("table.runs tbody tr")
    assert rows.count() == 3 * len(METHODS)
    text = p.inner_text("body")
    for method in METHODS:
        assert method in text
    assert p.inner_text("table.runs thead").split("\t")[:4] == ["family", "robot", "method", "seed"]
    shot = opened.screenshot()
    assert shot.std() > 10  # not blank


def test_the_table_filters_sorts_and_links_the_replays(campaign, chrome):
    opened = open_page(chrome, campaign / "index.html")
    p = opened.page
    p.select_option("select[data-column='2']", "vjwln")  # the method column
    cells = p.locator("table.runs tbody tr td:nth-child(3)").all_inner_texts()
    assert cells == ["vjwln"] * 3
    p.select_option("select[data-column='2']", "")
    p.click("table.runs thead th:nth-child(4)")  # seed, ascending
    seeds = [int(s) for s in p.locator("table.runs tbody tr td:nth-child(4)").all_inner_texts()]
    assert seeds == sorted(seeds)
    p.click("table.runs thead th:nth-child(4)")
    seeds = [int(s) for s in p.locator("table.runs tbody tr td:nth-child(4)").all_inner_texts()]
    assert seeds == sorted(seeds, reverse=True)
    links = p.locator("table.runs tbody a").evaluate_all("as => as.map(a => a.getAttribute('href'))")
    written = sorted(path.relative_to(campaign).as_posix() for path in (campaign / "replays").rglob("*.html"))
    assert set(links) <= set(written)  # every link leads to a replay written by --replay-worst
    opened.check()


def test_a_broken_page_fails_the_check(campaign, chrome, tmp_path):
    broken = tmp_path / "index.html"
    text = (campaign / "index.html").read_text(encoding="utf-8")
    broken.write_text(text.replace("</body>", "<script>undefinedFunction();</script></body>", 1), encoding="utf-8")
    opened = open_page(chrome, broken)
    with pytest.raises(AssertionError, match="undefinedFunction"):
        opened.check()


def test_a_replay_written_by_the_campaign_loads_cleanly(campaign, chrome):
    (path, *_) = sorted((campaign / "replays").rglob("*.html"))
    opened = open_page(chrome, path, ready=REPLAY_READY)
    opened.check()
    title = opened.page.title()
    assert title.startswith("case1/") and " · seed " in title


@pytest.mark.parametrize("which", ["committed", "fresh"])
def test_the_replay_frames_the_robot_without_binding_warnings(which, replay, chrome):
    """reports/figures/table3_vjwln.html#noui as committed, and as this code writes it."""
    path = ROOT / "reports" / "figures" / "table3_vjwln.html" if which == "committed" else replay
    opened = open_page(chrome, path, fragment="noui", ready=REPLAY_READY)
    opened.check()
    assert not [text for _, text in opened.console if "PropertyBinding" in text]
    assert opened.page.title() == "table3 · vjwln · the paper's scenario"
    for overlay in ("#redres-legend", "#redres-timeline"):
        assert not opened.page.is_visible(overlay)  # #noui hides every overlay
    assert robot_span(opened) >= 0.5


def test_the_timeline_is_visible_and_the_slider_moves_the_robot(replay, chrome):
    opened = open_page(chrome, replay, ready=REPLAY_READY)
    p = opened.page
    for element in ("#redres-play", "#redres-slider", "#redres-worst", ".redres-verdict"):
        assert p.is_visible(element), element  # without opening any menu
    assert p.inner_text(".redres-verdict") == "success"
    before = opened.screenshot()
    box = p.locator("#redres-slider").bounding_box()
    p.mouse.click(box["x"] + 0.6 * box["width"], box["y"] + box["height"] / 2)
    p.wait_for_timeout(300)
    after = opened.screenshot()
    assert float(p.input_value("#redres-slider")) > 0
    moved = (np.abs(before.astype(int) - after.astype(int)).max(axis=2) > 40).mean()
    assert moved > 0.005, f"the picture barely changed ({moved:.4f} of the pixels)"
    p.click("#redres-play")
    p.wait_for_timeout(500)
    assert p.inner_text("#redres-play") in ("pause", "play")
    opened.check()


def test_the_committed_replay_draws_the_distance_rows_witness_points(chrome):
    """reports/figures/case3-dual_vjwln.html: the segment between the two arms' nearest points is drawn."""
    opened = open_page(chrome, ROOT / "reports" / "figures" / "case3-dual_vjwln.html", fragment="noui",
                       ready=REPLAY_READY)
    opened.check()
    assert "nearest points" in opened.page.inner_html("#redres-legend")
    shown = opened.screenshot().astype(int)
    opened.page.evaluate("""() => { viewer.scene_tree.find(["meshcat", "witness"]).object.visible = false;
                                    viewer.set_dirty(); }""")
    opened.page.wait_for_timeout(300)
    hidden = opened.screenshot().astype(int)
    assert (np.abs(shown - hidden).max(axis=2) > 40).sum() > 50, "no witness points to be seen"
