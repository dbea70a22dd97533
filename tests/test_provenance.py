"""Provenance of campaign rows and reports: sessions appended, code versions said, stale rows recomputed,
success against the tolerance and fragile runs in the report, column agreement."""

import json
import re

import numpy as np
import pandas as pd
import pytest

from redres.errors import InputError
from redres_studies import provenance
from redres_studies.campaign.report import write_report
from redres_studies.campaign.rewrite import rewrite_report
from redres_studies.campaign.stats import (
    code_versions,
    column_agreement,
    fragile_runs,
    outcome,
    success_at,
    success_by_tolerance,
    summarize,
)
from redres_studies.campaign.store import CampaignStore

SETTINGS = {"duration": None, "methods": {"a": {"resolver": "ln", "params": {}},
                                          "b": {"resolver": "pink", "params": {}}}, "families": {},
            "method_order": ["a", "b"]}


def _runs(code_b="c1"):
    """Two methods on four seeds: b violates by 3e-8 (seed 0) and 2e-5 (seed 1); a's seed 2 is fragile."""
    rows = []
    for seed in range(4):
        for method, violation in (("a", 0.0), ("b", [3e-8, 2e-5, 0.0, 0.0][seed])):
            rows.append({"family": "f", "robot": "r", "seed": seed, "method": method, "status": "completed",
                         "satisfied": violation <= 1e-9, "iae": 1e-3, "max_violation": violation,
                         "us_per_step_median": 10.0, "n_steps": 100, "radius": 0.1, "duration": 5.0,
                         "success_tolerance": "1e-09", "code_hash": "c1" if method == "a" else code_b,
                         "fragile": method == "a" and seed == 2,
                         "fragile_reasons": "sigma_min" if method == "a" and seed == 2 else "",
                         "fragile_verdicts": "violation success success" if method == "a" and seed == 2 else ""})
    return pd.DataFrame(rows)


def test_success_at_a_tolerance_matches_the_stored_verdicts():
    runs = _runs()
    assert (success_at(runs, 1e-9) == outcome(runs).eq("success")).all()
    table = success_by_tolerance(runs, (1e-9, 1e-7, 1e-4), ["a", "b"]).set_index("method")
    assert table.loc["a"].tolist() == [4, 1.0, 1.0, 1.0]
    assert table.loc["b"].tolist() == [4, 0.5, 0.75, 1.0]  # the ranking depends on the tolerance


def test_fragile_runs_are_counted_apart():
    summary = summarize(_runs(), ["a", "b"]).set_index("method")
    assert summary.loc["a", "n_fragile"] == 1 and summary.loc["a", "n_success_fragile"] == 1
    assert summary.loc["b", "n_fragile"] == 0
    listed = fragile_runs(_runs())
    assert listed[["seed", "method", "outcome"]].values.tolist() == [[2, "a", "success"]]
    old = summarize(_runs().drop(columns=["fragile"]), ["a", "b"])
    assert old["n_fragile"].isna().all()  # rows computed before the check: not checked, not 0


def test_a_report_says_its_tolerance_code_versions_and_fragile_runs(tmp_path):
    write_report(tmp_path, _runs(code_b="c2"), {**SETTINGS, "sessions": [
        {"computed": 4, "code_hash": "c1", "command": "redres campaign x"},
        {"computed": 4, "code_hash": "c2", "command": "redres campaign x"}]})
    text = (tmp_path / "CAMPAIGN.md").read_text()
    assert "Success tolerance: 1e-09 in every unit" in text
    assert "The rows come from 2 code versions" in text and "- `c1`: 4" in text and "- `c2`: 4" in text
    assert "8 rows come from other (or unrecorded) code" in text  # neither is this checkout's code
    assert "## Success rate against the tolerance" in text and "| b        | 4   | 0.50    | 0.50    | 0.75" in text
    assert re.search(r"\| f\s+\| r\s+\|\s+2 \| a\s+\| success\s+\| violation success success \| sigma_min", text)
    assert "| 0.01" in text.split("## Summary")[1].split("## Success")[0]  # Pink's declared tolerance, beside
    assert (tmp_path / "tolerance.csv").exists() and (tmp_path / "fragile.csv").exists()
    assert "Success tolerance" in (tmp_path / "summary.md").read_text()
    assert "success tolerance" in (tmp_path / "summary.tex").read_text()
    stamp = json.loads((tmp_path / "campaign.stamp.json").read_text())
    assert "CAMPAIGN.md" in stamp["files"] and "studies/campaign/report.py" in stamp["sources"]
    assert stamp["rows_code"] == ["c1", "c2"]


def test_one_code_version_and_rows_before_code_hash(tmp_path):
    current = provenance.code_hash()
    runs = _runs().assign(code_hash=current)
    write_report(tmp_path / "one", runs, SETTINGS)
    text = (tmp_path / "one" / "CAMPAIGN.md").read_text()
    assert f"All 8 rows come from one code version, `{current}`" in text and "every row comes from it" in text
    old = _runs().drop(columns=["code_hash", "fragile", "fragile_reasons", "fragile_verdicts"])
    write_report(tmp_path / "old", old, {**SETTINGS, "sessions": [{"computed": 8, "code": "abc1234"}]})
    text = (tmp_path / "old" / "CAMPAIGN.md").read_text()
    assert "do not record their code" in text and "`abc1234`" in text and "not checked" in text
    assert code_versions(old).to_dict() == {"not recorded": 8}


def test_sessions_are_appended_and_stale_rows_dropped(tmp_path):
    store = CampaignStore(tmp_path / "d")
    store.open({"duration": None, "methods": {}, "families": {}})
    first = store.record_session({"code_hash": "old", "status": "running"})
    store.update_session(first, {"status": "interrupted"})
    store.close()
    store = CampaignStore(tmp_path / "d")
    store.open({"duration": None, "methods": {}, "families": {}})
    store.record_session({"code_hash": "new", "status": "running"})
    sessions = json.loads((tmp_path / "d" / "campaign.json").read_text())["sessions"]
    assert [(s["code_hash"], s["status"]) for s in sessions] == [("old", "interrupted"), ("new", "running")]
    row = {"family": "f", "robot": "r", "method": "a", "plant": "exact", "plant_params": "{}", "status": "completed"}
    store.write_part([{**row, "seed": 0, "code_hash": "old"}, {**row, "seed": 1, "code_hash": "new"},
                      {**row, "seed": 2, "code_hash": "old"}])
    planned = {("f", "r", 0, "a", "exact", "{}"), ("f", "r", 1, "a", "exact", "{}")}
    assert store.drop_stale("new", planned) == 1  # seed 2: not planned
    assert store.done_keys() == {("f", "r", 1, "a", "exact", "{}"), ("f", "r", 2, "a", "exact", "{}")}
    store.close()


def test_a_directory_keeps_one_tolerance(tmp_path):
    store = CampaignStore(tmp_path / "d")
    store.open({"duration": None, "methods": {}, "families": {}})  # recorded none: the defaults
    store.close()
    CampaignStore(tmp_path / "d").open({"duration": None, "tolerance": {"default": 1e-9, "by_family": {}}})
    CampaignStore(tmp_path / "d").close()
    with pytest.raises(InputError, match="success tolerance 1e-09, not 1e-06"):
        CampaignStore(tmp_path / "d").open({"duration": None, "tolerance": {"default": 1e-6, "by_family": {}}})


def test_report_only_rerenders_from_the_stored_rows(tmp_path):
    out = tmp_path / "d"
    store = CampaignStore(out)
    store.open(SETTINGS)
    store.write_part(_runs().to_dict("records"))
    store.consolidate()
    store.close()
    before = pd.read_parquet(out / "runs.parquet")
    paths = rewrite_report(out)
    assert paths["CAMPAIGN.md"].exists() and "Success tolerance" in paths["CAMPAIGN.md"].read_text()
    pd.testing.assert_frame_equal(pd.read_parquet(out / "runs.parquet"), before)  # no run recomputed
    with pytest.raises(InputError, match="holds no campaign"):
        rewrite_report(tmp_path / "nothing")


def test_column_agreement():
    a = _runs()
    b = a.copy()
    b.loc[0, "iae"] *= 1 + 1e-3
    table = column_agreement(a, b).set_index("column")
    assert table.loc["iae", "identical"] == 7 and table.loc["iae", "max_rel_diff"] == pytest.approx(1e-3 / (1 + 1e-3))
    assert table.loc["status", "identical"] == 8 and np.isnan(table.loc["status", "max_rel_diff"])


def test_session_record_has_code_machine_blas_and_command():
    record = provenance.session_record()
    for key in ("code", "code_hash", "sources_hash", "versions", "cpu", "blas", "argv"):
        assert record[key], key
    assert record["versions"]["numpy"] == np.__version__
    assert any(lib["user_api"] == "blas" for lib in record["blas"])
    assert re.fullmatch(r"[0-9a-f]{40}(\+dirty:[0-9a-f]{16})?|sources:[0-9a-f]{16}", record["code_hash"])


def test_agreement_report_of_a_tiny_plan(tmp_path):
    from redres_studies.campaign.agreement import VARIANTS, measure_agreement

    paths = measure_agreement(tmp_path, families=["case1"], seeds="0:2", methods=["ln"], duration=0.2)
    table = paths["table"]
    assert set(table["variant"]) == set(VARIANTS)
    again = table[table["variant"] == "again"].set_index("column")
    assert (again["identical"] == again["rows"]).all()  # ln in one process: bit-identical
    perturbed = table[table["variant"] == list(VARIANTS)[-1]].set_index("column")
    assert perturbed.loc["iae", "identical"] < perturbed.loc["iae", "rows"]  # a moved start moves the IAE
    text = paths["md"].read_text()
    assert "| iae" in text and "Runs not bit-identical, per method:" in text
    assert (tmp_path / "agreement.stamp.json").exists()


def test_the_stamp_names_the_code_of_the_stored_rows_not_of_replaced_ones(tmp_path):
    """A session whose rows a later --recompute-stale replaced no longer counts in the stamp's rows_code."""
    write_report(tmp_path, _runs(code_b="c2").assign(code_hash="c2"), {**SETTINGS, "sessions": [
        {"computed": 8, "code_hash": "c0", "command": "redres campaign x"},
        {"computed": 8, "code_hash": "c2", "command": "redres campaign x --recompute-stale"}]})
    stamp = json.loads((tmp_path / "campaign.stamp.json").read_text())
    assert stamp["rows_code"] == ["c2"]
