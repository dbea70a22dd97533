"""headline.md: the scope (code, tolerance, families with their ranges), the kept counts and the paired
comparison with its sign test, on rows whose answers are known by construction."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from redres_studies.campaign.headline import family_lines, headline_text, kept_table, paired_iae


def _runs() -> pd.DataFrame:
    """10 seeds of case1: A has the lower IAE on seeds 0–7, B on 8–9; B violates on seed 9, A on none;
    a third method accepts nothing (unsupported)."""
    rows = []
    for seed in range(10):
        iae_a, iae_b = (1e-3, 2e-3) if seed < 8 else (3e-3, 1e-3)
        rows.append({"family": "case1", "robot": "paper-arm", "seed": seed, "method": "A", "status": "completed",
                     "satisfied": True, "iae": iae_a})
        rows.append({"family": "case1", "robot": "paper-arm", "seed": seed, "method": "B", "status": "completed",
                     "satisfied": seed != 9, "iae": iae_b})
        rows.append({"family": "case1", "robot": "paper-arm", "seed": seed, "method": "C", "status": "unsupported",
                     "satisfied": None, "iae": np.nan})
    return pd.DataFrame(rows)


def test_kept_counts_and_refusals():
    table = kept_table(_runs(), ["A", "B", "C"]).set_index("method")
    assert table.loc["`A`", "kept / accepted"] == "10 / 10"
    assert table.loc["`B`", "kept / accepted"] == "9 / 10"
    assert table.loc["`C`", "kept / accepted"] == "0 / 0" and table.loc["`C`", "not accepted"] == "case1 (paper-arm)"


def test_the_paired_comparison_counts_wins_over_the_seeds_both_kept_and_its_sign_test_is_the_binomial():
    (row,) = paired_iae(_runs(), "A", "B").to_dict("records")
    assert row["seeds both succeeded"] == 9  # seed 9: B violated
    assert row["A lower IAE"] == 8 and row["B lower IAE"] == 1
    assert float(row["sign test p"]) == float(f"{binomtest(1, 9, 0.5).pvalue:.2g}")
    assert float(row["A median IAE [m·s]"]) == 1e-3 and float(row["B median IAE [m·s]"]) == 2e-3


def test_the_scope_names_every_family_with_its_ranges():
    families = {"case1": {"description": "the arm", "ranges": {"radius": "U(0.05, 0.3) m", "duration": "U(5, 10) s"}}}
    assert family_lines(_runs(), families) == ["- `case1` — the arm — radius: U(0.05, 0.3) m; duration: U(5, 10) s."]
    assert family_lines(_runs(), {}) == ["- `case1` — ranges not recorded in campaign.json."]
    text = headline_text(_runs(), ["A", "B", "C"], ["abc123"], "1e-09", families)
    assert text.startswith("Computed by code abc123; success tolerance 1e-09; 30 runs on `case1` "
                           "(paper-arm; 10 seeds: 0–9).")
    assert "radius: U(0.05, 0.3) m" in text
