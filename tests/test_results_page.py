"""The results pages' files (index.html): self-contained, every method and run in them, small enough.

Opened in a real browser in tests/test_browser.py; here the file itself.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
#: What would make a browser fetch from the network: src/href to a host, fetch/import of a URL, CSS url().
FETCHING = re.compile(r"""(?:src|href)\s*=\s*["']?\s*(?:https?:)?//|fetch\(\s*["'`]\s*(?:https?:)?//|"""
                      r"""url\(\s*["']?\s*(?:https?:)?//""", re.I)


def synthetic_runs(n_seeds: int = 20) -> pd.DataFrame:
    """1000 rows: 5 (family, robot) pairs × 10 methods × 20 seeds, every outcome and a few fragile runs."""
    rng = np.random.default_rng(0)
    rows = []
    for family, robot in [("case1", "paper-arm"), ("case1-vel", "paper-arm"), ("dual-arm", "paper-dual-arm"),
                          ("urdf", "panda"), ("urdf", "ur5")]:
        for m in range(10):
            for seed in range(n_seeds):
                status = rng.choice(["completed"] * 8 + ["failed", "diverged"])
                violation = float(rng.choice([0.0, 10 ** rng.uniform(-12, 0)]))
                rows.append({"family": family, "robot": robot, "seed": seed, "method": f"method-{m}",
                             "status": status, "satisfied": bool(status == "completed" and violation <= 1e-9),
                             "iae": 10 ** rng.uniform(-6, -2), "max_violation": violation,
                             "max_error": 10 ** rng.uniform(-6, -3), "n_steps": 1000, "us_per_step_median": 20.0,
                             "radius": 0.1, "duration": 5.0})
                fragile = bool(rng.random() < 0.02)
                rows[-1].update(fragile=fragile, fragile_verdicts="success violation" if fragile else "",
                                fragile_reasons="sigma_min" if fragile else "")
    return pd.DataFrame(rows)


def _outside_plotly(text: str) -> str:
    """The page without Plotly's bundle (whose code holds outbound links it never loads: the browser test
    checks that no request leaves the page)."""
    start = text.index("/**\n* plotly.js v")
    return text[:start] + text[text.index("</script>", start):]


def _table(text: str) -> dict:
    match = re.search(r'<script type="application/json" id="table-1-data">(.*?)</script>', text, re.S)
    assert match, "the page's table of runs is missing"
    return json.loads(match.group(1))


def test_a_1000_run_page_is_self_contained_and_under_10_mb(tmp_path):
    from redres_studies.campaign.report import write_report

    runs = synthetic_runs()
    _, paths = write_report(tmp_path, runs, {"method_order": [f"method-{m}" for m in range(10)]})
    page = paths["index.html"]
    size = page.stat().st_size
    assert page == tmp_path / "index.html" and size < 10e6, f"{size / 1e6:.1f} MB"
    text = page.read_text(encoding="utf-8")
    assert not FETCHING.search(_outside_plotly(text)), FETCHING.search(_outside_plotly(text)).group(0)
    assert text.count("/**\n* plotly.js v") == 1  # Plotly's bundle, once
    assert text.count("Plotly.newPlot(") == 5 * 5  # five figures per (family, robot)
    table = _table(text)
    assert len(table["rows"]) == 1000 and table["columns"][:4] == ["family", "robot", "method", "seed"]
    for m in range(10):
        assert f'"method-{m}"' in text
    outcomes = {r[4] for r in table["rows"]}
    assert {"success", "violation", "failed", "diverged"} <= outcomes and any("(fragile)" in o for o in outcomes)
    assert all(link is None for link in table["links"])  # no replay written: nothing to link


def test_lost_runs_link_to_their_replays_where_written(tmp_path):
    from redres_studies.campaign.report import write_report

    runs = synthetic_runs(2)
    lost = runs[~runs["satisfied"]].iloc[0]
    kept = runs[runs["satisfied"]].iloc[0]
    for rec in (lost, kept):
        replay = tmp_path / "replays" / rec["method"] / f"{rec['family']}_{rec['robot']}_{rec['seed']}.html"
        replay.parent.mkdir(parents=True, exist_ok=True)
        replay.write_text("<html></html>")
    table = _table(write_report(tmp_path, runs, {})[1]["index.html"].read_text(encoding="utf-8"))
    linked = [(row[0], row[1], row[2], row[3]) for row, link in zip(table["rows"], table["links"], strict=True)
              if link]
    assert linked == [(lost["family"], lost["robot"], lost["method"], lost["seed"])]  # a success links nothing


def test_the_paper_studies_page_holds_every_row_and_links_the_replays(tmp_path):
    from redres_studies.paper.page import write_paper_page

    for name in ("table3", "case3-dual"):
        shutil.copy(ROOT / "reports" / f"{name}.csv", tmp_path)
    (tmp_path / "figures").mkdir()
    (tmp_path / "figures" / "table3_vjwln.html").write_text("<html></html>")
    text = write_paper_page(tmp_path).read_text(encoding="utf-8")
    assert not FETCHING.search(_outside_plotly(text))
    table = _table(text)
    expected = pd.concat([pd.read_csv(tmp_path / f"{n}.csv") for n in ("table3", "case3-dual")])
    assert [(r[0], r[1]) for r in table["rows"]] == list(zip(expected["study"], expected["method"], strict=True))
    links = {(r[0], r[1]): link for r, link in zip(table["rows"], table["links"], strict=True) if link}
    assert links == {("table3", "vjwln"): "figures/table3_vjwln.html"}
    assert text.count("Plotly.newPlot(") == 2 * 2
