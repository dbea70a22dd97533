"""The README's quoted reports: blocks ``<!-- begin PATH -->`` … ``<!-- end PATH -->`` holding PATH unedited.

PATH is relative to the README's directory (e.g. ``reports/bench-summary.md``,
written by ``redres bench``). :func:`refresh` copies each file into its block
after the reports are regenerated: ``python -m redres_studies.quotes README.md``.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from redres.atomic import write_text
from redres.errors import InputError

__all__ = ["QUOTE", "quoted_blocks", "refresh"]

#: One quoted block: the path, then the quoted text (the end marker names the same path).
QUOTE = re.compile(r"<!-- begin (?P<path>\S+) -->\n(?P<body>.*?)<!-- end (?P=path) -->", flags=re.S)


def quoted_blocks(text: str) -> dict[str, str]:
    """Every quoted block of ``text``: path → the text between its markers."""
    return {m["path"]: m["body"] for m in QUOTE.finditer(text)}


def refresh(readme: str | Path) -> list[str]:
    """Copy each quoted file into its block of ``readme``; returns the paths whose block changed.

    Raises
    ------
    InputError
        A quoted path that is not a file beside the README.
    """
    readme = Path(readme)
    text = readme.read_text(encoding="utf-8")
    changed = []

    def fill(m: re.Match) -> str:
        source = readme.parent / m["path"]
        if not source.is_file():
            raise InputError(f"{readme} quotes {m['path']!r}, which is not a file under {readme.parent}")
        body = source.read_text(encoding="utf-8")
        body += "" if body.endswith("\n") else "\n"
        if body != m["body"]:
            changed.append(m["path"])
        return f"<!-- begin {m['path']} -->\n{body}<!-- end {m['path']} -->"

    new = QUOTE.sub(fill, text)
    if new != text:
        write_text(readme, new)
    return changed


if __name__ == "__main__":  # pragma: no cover - a maintenance command
    print("refreshed:", ", ".join(refresh(sys.argv[1] if len(sys.argv) > 1 else "README.md")) or "nothing")
