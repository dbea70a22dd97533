"""Which code computed a result: the git commit of an installation's sources.

Campaign sessions record it (a store filled over several sessions says which
code computed which runs); ``redres bench --versus`` names the baseline by it.
"""

from __future__ import annotations

import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["git_commit", "source_commit"]


def git_commit(root: str | Path) -> str | None:
    """The short commit of the checkout at ``root``, with ``+changes`` when its sources differ; None if not one."""
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", "redres", "baselines",
                                "studies"], capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return rev.stdout.strip() + ("+changes" if dirty else "")


def source_commit() -> str:
    """:func:`git_commit` of the redres this process runs, or ``redres <version>`` outside a checkout."""
    import redres

    return git_commit(Path(redres.__file__).resolve().parents[1]) or f"redres {metadata.version('redres')}"
