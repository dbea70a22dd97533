"""Campaigns: seeded Monte-Carlo comparisons of methods over random scenarios, on Dask.

The Python API of ``redres campaign``::

    from redres_studies.campaign import run_campaign
    result = run_campaign("out", families=["case1", "case1-vel"], seeds=100,
                          methods=["ln", "vjwln", "sns"], workers=2)
    result.summary          # one row per (family, robot, method)

Modules (one job each): :mod:`.families` (shared helpers and the URDF
families; the family type and registry are :mod:`redres.family`), :mod:`.methods`
(method ids and specs), :mod:`.worker` (a batch of runs → rows),
:mod:`.store` (the resumable results directory), :mod:`.client` (the Dask
client, local or remote), :mod:`.runner` (planning and streaming),
:mod:`.stats` (summaries, Wilson intervals, paired comparisons),
:mod:`.report` (tables, figures, CAMPAIGN.md), :mod:`.throughput` (1 vs 2
workers), :mod:`.cli` (the ``redres campaign`` command).
"""

from .client import dask_client
from .families import FAMILIES, Family, get_family, random_plane, register_family, urdf_family
from .methods import DEFAULT_METHOD_IDS, default_methods, parse_method, resolve_methods
from .runner import CampaignResult, parse_seeds, run_campaign
from .stats import paired_comparison, summarize, unsolved_scenarios, wilson_interval
from .store import KEY, TIMING_COLUMNS
from .throughput import measure_throughput

__all__ = [
    "dask_client",
    "FAMILIES", "Family", "get_family", "random_plane", "register_family", "urdf_family",
    "DEFAULT_METHOD_IDS", "default_methods", "parse_method", "resolve_methods", "CampaignResult",
    "parse_seeds", "run_campaign", "paired_comparison", "summarize", "unsolved_scenarios",
    "wilson_interval", "KEY", "TIMING_COLUMNS", "measure_throughput",
]
