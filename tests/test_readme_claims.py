"""The README's numbers come from generated files: every quoted block equals its file, and the list of
stale reports is what ``redres freshness`` finds."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
QUOTE = re.compile(r"<!-- begin (\S+) -->\n(.*?)<!-- end \1 -->", flags=re.S)


def _quotes() -> list[tuple[str, str]]:
    return [(name, body) for name, body in QUOTE.findall(README.read_text(encoding="utf-8"))
            if name.startswith("reports/")]


def test_the_readme_quotes_generated_files():
    assert {"reports/campaign/headline.md", "reports/campaign-robust/headline.md",
            "reports/campaign-deploy/deployability.md", "reports/bench-summary.md"} <= {name for name, _ in _quotes()}


@pytest.mark.parametrize("name, body", _quotes(), ids=[name for name, _ in _quotes()])
def test_every_quoted_block_equals_its_file(name, body):
    assert body == (ROOT / name).read_text(encoding="utf-8"), f"README's quote of {name} differs from the file"


def _shallow() -> bool:
    """True in a shallow clone (CI may check out one commit only)."""
    import subprocess

    done = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--is-shallow-repository"], capture_output=True,
                          text=True)
    return done.stdout.strip() == "true"


def test_the_stale_list_is_what_freshness_finds():
    from redres_studies.freshness import check_freshness, stale_stamps

    text = README.read_text(encoding="utf-8")
    block = re.search(r"<!-- begin stale reports -->\n(.*?)<!-- end stale reports -->", text, flags=re.S)
    assert block, "the README has no list of stale reports"
    listed = sorted(re.findall(r"`([^`]+\.stamp\.json)`", block.group(1)))
    found = sorted(stale_stamps(ROOT / "reports", ROOT))
    found = [Path(p).relative_to(ROOT).as_posix() if Path(p).is_absolute() else p for p in found]
    if _shallow():  # rows from a commit this clone lacks cannot be judged here: those stamps count as listed
        results, _ = check_freshness(ROOT / "reports", ROOT)
        undecidable = {(ROOT / "reports" / r.stamp.relative_to(ROOT / "reports")).relative_to(ROOT).as_posix()
                       for r in results if not r.changed and r.rows
                       and all(why.endswith("(unknown to this checkout)") for why in r.rows)}
        found = sorted(set(found) - undecidable | (set(listed) & undecidable))
    assert listed == sorted(found), "README's list of stale reports differs from `redres freshness --list-stale`"
    listed_unstamped = sorted(re.findall(r"`reports/([^`]+)` \(no stamp covers it\)", block.group(1)))
    assert listed_unstamped == sorted(check_freshness(ROOT / "reports", ROOT)[1]), \
        "README's list of unstamped reports differs from `redres freshness --list-stale`"
