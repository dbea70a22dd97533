"""A campaign's seeds: ``N``, ``"A:B"`` or an iterable, and the cap on the runs one invocation plans."""

from __future__ import annotations

import numpy as np

from redres.errors import InputError

__all__ = ["MAX_RUNS", "check_plan_size", "parse_seeds"]

#: The most runs (family × robot × seed × method) one invocation plans; more is refused up front.
MAX_RUNS = 1_000_000


def check_plan_size(n_runs: int, what: str) -> None:
    """Raise :class:`InputError` when ``n_runs`` (planned by ``what``) exceeds :data:`MAX_RUNS`."""
    if n_runs > MAX_RUNS:
        raise InputError(f"{what} asks for {n_runs} runs; one invocation plans at most {MAX_RUNS:,} "
                         "(split the seeds into several --seed-range invocations into the same --out)")


def parse_seeds(seeds) -> list[int]:
    """``N`` → seeds 0 … N−1; ``"A:B"`` → A … B−1; an iterable → those seeds (sorted, unique)."""
    if isinstance(seeds, str):
        head, sep, tail = seeds.partition(":")
        try:
            a, b = int(head), int(tail)
        except ValueError:
            raise InputError(f"a seed range must be A:B with integers 0 ≤ A < B, got {seeds!r}") from None
        if not sep or a < 0 or b <= a:
            raise InputError(f"a seed range must be A:B with integers 0 ≤ A < B, got {seeds!r}")
        check_plan_size(b - a, f"--seed-range {seeds}")
        return list(range(a, b))
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise InputError(f"the number of seeds must be ≥ 1, got {seeds}")
        check_plan_size(int(seeds), f"--seeds {seeds}")
        return list(range(int(seeds)))
    if isinstance(seeds, range):
        check_plan_size(len(seeds), f"seeds {seeds}")
    try:
        values = list(seeds)
    except TypeError:
        raise InputError(f"seeds must be a count, 'A:B' or integers, got {seeds!r}") from None
    for s in values:
        if isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0:
            raise InputError(f"every seed must be an integer ≥ 0, got {s!r}")
    if not values:
        raise InputError("at least one seed is needed")
    return sorted({int(s) for s in values})
