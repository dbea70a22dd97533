"""``redres campaign --report-only``: a campaign's report re-rendered from its stored rows."""

from __future__ import annotations

from pathlib import Path

from redres.errors import InputError

from .store import CampaignStore

__all__ = ["rewrite_report"]


def rewrite_report(out: str | Path) -> dict:
    """Re-render the report of the campaign in ``out`` from its stored rows and settings, with
    the current report code (no run is computed, no session recorded); return the paths.

    Raises
    ------
    InputError
        ``out`` holds no campaign (no ``campaign.json``), or another campaign is writing into it.
    """
    from .report import write_report

    store = CampaignStore(out)
    if not store.settings_path.exists():
        raise InputError(f"{str(out)!r} holds no campaign (no campaign.json)")
    store._lock()
    try:
        store.settings = store._read_settings()
        runs = store.consolidate()
        _, paths = write_report(store.out, runs, store.settings)
        return paths
    finally:
        store.close()
