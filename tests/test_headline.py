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


def _plant_runs() -> pd.DataFrame:
    """10 seeds of case1 under `exact` and `sensed`: A keeps every run under both; B keeps every run under
    exact and loses seeds 0–1 under sensed. IAE: A lower on every seed under exact (p = 0.002), but under
    sensed A is lower only on seeds 2–5 and B on 6–9 (no significant difference)."""
    rows = []
    for plant in ("exact", "sensed"):
        for seed in range(10):
            a_lower = plant == "exact" or seed < 6
            rows.append({"family": "case1", "robot": "paper-arm", "seed": seed, "method": "vjwln-robust",
                         "plant_label": plant, "status": "completed", "satisfied": True,
                         "iae": 1e-3 if a_lower else 3e-3, "max_violation": -1.0})
            rows.append({"family": "case1", "robot": "paper-arm", "seed": seed, "method": "sns",
                         "plant_label": plant, "status": "completed", "satisfied": plant == "exact" or seed > 1,
                         "iae": 2e-3, "max_violation": 1e-5 * (seed + 1) if plant == "sensed" and seed <= 1 else -1.0})
    return pd.DataFrame(rows)


def test_the_conclusions_of_the_reference_plant_are_checked_under_the_others():
    from redres_studies.campaign.plant_headline import kept_by_plant, surviving_claims

    runs, plants, order = _plant_runs(), ["exact", "sensed"], ["vjwln-robust", "sns"]
    kept = kept_by_plant(runs, plants, order).set_index("method")
    assert kept.loc["`sns`", "kept / accepted, exact"] == "10 / 10"
    assert kept.loc["`sns`", "kept / accepted, sensed"] == "8 / 10"
    assert kept.loc["`sns`", "violated by (median), sensed"] == "1.5e-05"  # seeds 0 and 1: 1e-5, 2e-5
    assert kept.loc["`sns`", "violated by (median), exact"] == "—"
    claims = surviving_claims(runs, plants, order, (("vjwln-robust", "sns"),)).set_index("conclusion under exact")
    assert claims.loc["`vjwln-robust` keeps every run it accepts", "sensed"] == "holds (10 / 10)"
    assert claims.loc["`sns` keeps every run it accepts", "sensed"] == "does not hold: 2 of 10 lost"
    iae = claims.loc["`vjwln-robust` has a lower IAE than `sns` on most seeds, case1 / paper-arm"]
    p_exact, p_sensed = binomtest(0, 10, 0.5).pvalue, binomtest(4, 8, 0.5).pvalue  # sensed: seeds 2–9 paired
    assert iae["exact"] == f"holds (10–0 seeds, p {p_exact:.2g})"
    assert iae["sensed"] == f"does not hold (4–4 seeds, p {p_sensed:.2g})"
    text = headline_text(runs, order, ["abc"], "1e-09", None, plants)
    assert "kept / accepted, sensed" in text and "does not hold: 2 of 10 lost" in text


def _tuned_runs(b_tuned_iae: float) -> pd.DataFrame:
    """10 seeds of one family: A keeps 10, B 8 with its defaults; tuned, both keep 10, B@tuned with IAE
    ``b_tuned_iae`` against A@tuned's 2e-3 (below it, B@tuned ranks first)."""
    rows = []
    for seed in range(10):
        for method, kept, iae in (("A", True, 1e-3), ("B", seed < 8, 1e-3), ("A@tuned", True, 2e-3),
                                  ("B@tuned", True, b_tuned_iae)):
            rows.append({"family": "case1", "robot": "paper-arm", "seed": seed, "method": method,
                         "status": "completed", "satisfied": kept, "iae": iae})
    return pd.DataFrame(rows)


def test_a_tuned_campaign_says_whether_the_ranking_of_the_defaults_survives():
    from scipy.stats import kendalltau

    from redres_studies.campaign.tuned_headline import ranking_by_side, ranking_lines

    order = ["A", "B", "A@tuned", "B@tuned"]
    table, tau = ranking_by_side(_tuned_runs(1e-3), order)
    assert table["default"].tolist() == ["A 10/10", "B 8/10"] and table["tuned"].tolist() == ["B 10/10", "A 10/10"]
    assert tau == kendalltau([0, 1], [1, 0]).statistic == -1.0
    text = "\n".join(ranking_lines(_tuned_runs(1e-3), order))
    assert "does not survive tuning unchanged" in text and "the first method changes" in text
    assert "`A` 1 → 2, `B` 2 → 1" in text
    text = "\n".join(ranking_lines(_tuned_runs(3e-3), order))
    assert "The ranking of the defaults survives tuning" in text and "`case1` 1" in text
    assert "survives tuning" in headline_text(_tuned_runs(3e-3), order, ["abc"], "1e-09")


def test_the_headline_names_the_code_of_the_stored_rows_not_of_every_session():
    """Rows computed again by a later session (--recompute-stale) no longer count the first session's code."""
    from redres_studies.campaign.report_sections import row_codes

    full = {"old": "1" * 40, "new": "2" * 40}
    sessions = [{"code": "1111111", "code_hash": full["old"], "computed": 30},
                {"code": "2222222", "code_hash": full["new"], "computed": 30},
                {"code": "3333333", "code_hash": "3" * 40, "computed": 0}]  # a session that computed nothing
    runs = _runs()
    assert row_codes(runs.assign(code_hash=full["new"]), sessions) == ["2222222"]
    mixed = runs.assign(code_hash=[full["old"]] * 10 + [full["new"]] * 20)
    assert row_codes(mixed, sessions) == ["1111111", "2222222"]
    assert row_codes(runs.assign(code_hash="4" * 40), sessions) == ["4444444"]  # a session not recorded: its prefix
    assert row_codes(runs.assign(code_hash=[""] * 10 + [full["new"]] * 20), sessions) == ["2222222",
                                                                                         "unrecorded code"]
    assert row_codes(runs.drop(columns="code_hash", errors="ignore"), sessions) == ["1111111", "2222222"]
    assert row_codes(runs.drop(columns="code_hash", errors="ignore"), [{"computed": 30}]) == []
