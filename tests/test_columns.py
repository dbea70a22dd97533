"""One vocabulary: the column registry (redres.columns) against what run logs, study tables and campaigns write."""

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from redres import columns
from redres.errors import InputError
from redres.metrics import TASK_SCALE_KEYS, campaign_metrics, run_metrics
from redres.report import method_layout
from redres.study import MethodSpec, run_method, run_study
from redres_studies import paper
from redres_studies.campaign.families import FAMILIES, get_family
from redres_studies.campaign.methods import catalogue
from redres_studies.campaign.store import RESULT_COLUMNS, SCENARIO_COLUMNS, TIMING_COLUMNS
from redres_studies.campaign.worker import CampaignContext, run_batch

REPORTS = Path(__file__).resolve().parents[1] / "reports"


def _short_study(methods, duration=0.2):
    scenario = dataclasses.replace(paper.CASE_I, build=lambda: dataclasses.replace(paper.case_one(),
                                                                                   duration=duration))
    return dataclasses.replace(paper.STUDIES["table3"], scenario=scenario, methods=tuple(methods))


@pytest.fixture(scope="module")
def short():
    return run_study(_short_study([MethodSpec("ln", "ln"), MethodSpec("vjwln", "vjwln")]))


def test_every_entry_has_a_unit_a_meaning_and_known_places():
    assert {"iae", "sigma_min", "n_violated_rows", "t", "q*", "margin:*"} <= set(columns.COLUMNS)
    seen: set[str] = set()
    for entry in columns.COLUMNS.values():
        assert isinstance(entry.unit, str) and entry.meaning and entry.places <= set(columns.PLACES)
        for name in (entry.name, *entry.aliases):
            assert name not in seen, name  # one name, one quantity
            seen.add(name)


def test_one_name_per_quantity_with_the_old_names_as_aliases():
    assert columns.column("min_sigma") is columns.COLUMNS["sigma_min"]
    assert columns.column("violated_rows") is columns.COLUMNS["n_violated_rows"]
    assert columns.COLUMNS["iae"].unit == "m·s" and columns.COLUMNS["iae_orientation"].unit == "rad·s"
    assert columns.heading("iae") == "IAE [m·s]"
    assert columns.column("q12") is columns.COLUMNS["q*"] and columns.column("ddq3") is columns.COLUMNS["ddq*"]
    assert columns.column("margin:position[joint1]") is columns.COLUMNS["margin:*"]
    assert columns.column("weights4") is columns.COLUMNS["weights"]  # a vector diagnostic's columns
    assert columns.column("nonsense") is None
    assert TASK_SCALE_KEYS == columns.with_role("task_scale") == ("task_scale", "scale", "velocity_scale")


def test_registering_is_checked():
    with pytest.raises(InputError, match="already registered"):
        columns.register_column("sigma_min", "1", "something else", "study")
    with pytest.raises(InputError, match="places"):
        columns.register_column("x_new", "1", "a column", "nowhere")
    try:
        entry = columns.register_column("test_acc_ratio", "1", "largest |q̈| over its limit", "campaign")
        assert columns.column("test_acc_ratio") is entry and "test_acc_ratio" in columns.help_text("campaign")
    finally:
        columns.COLUMNS.pop("test_acc_ratio", None)


def test_run_logs_use_registered_names(short):
    for log in short.logs.values():
        frame = log.to_frame()
        assert columns.unregistered(frame.columns, "log") == [c for c in frame.columns
                                                             if columns.column(c, "diagnostic")]
        assert columns.unregistered(frame.columns) == []
    assert "sigma_min" in short.logs["vjwln"].to_frame().columns


def test_study_tables_use_registered_names(short):
    assert columns.unregistered(short.table.columns, "study") == []
    assert columns.unregistered(short.timing.columns, "study") == []
    assert "sigma_min" in short.table.columns and "min_sigma" not in short.table.columns
    assert method_layout(short.table).index[0] == "IAE [m·s]"
    for path in sorted(REPORTS.glob("*.csv")):  # the committed study tables too
        if path.stem.startswith(("table", "case3")):
            assert columns.unregistered(pd.read_csv(path, nrows=0).columns, "study") == [], path.name


def test_campaign_rows_use_registered_names():
    spec = catalogue()["sns"]
    ctx = CampaignContext(families={"case1": get_family("case1")}, methods={"sns": spec},
                          classes={}, duration=0.05)
    row = run_batch([("case1", "paper-arm", 0, "sns", "exact", "{}")], ctx)["rows"][0]
    assert columns.unregistered(row, "campaign") == []
    assert row["sigma_min"] == row["min_sigma"] or np.isnan(row["sigma_min"]) and np.isnan(row["min_sigma"])
    assert row["n_violated_rows"] == row["violated_rows"]
    assert np.isfinite(row["min_task_scale"])  # SNS's "scale", found through its registered role
    assert columns.unregistered((*RESULT_COLUMNS, *SCENARIO_COLUMNS, *TIMING_COLUMNS), "campaign") == []
    for name, family in FAMILIES.items():  # every family's scenario parameters
        _, params = family.build(0)
        assert columns.unregistered(params, "campaign") == [], name


def test_the_diagnostics_of_every_method_are_registered():
    inst = get_family("case1").build(0)[0]
    for method, spec in catalogue().items():
        log, status, message = run_method(lambda: dataclasses.replace(inst, duration=0.01), spec)
        if log is None:
            continue  # a method not installed here
        assert columns.unregistered(log.diagnostics, "diagnostic") == [], method


def test_campaign_metrics_write_the_registered_name_and_the_alias(short):
    metrics = campaign_metrics(short.logs["vjwln"])
    assert metrics["sigma_min"] == metrics["min_sigma"] == run_metrics(short.logs["vjwln"])["sigma_min"]
    assert metrics["n_violated_rows"] == metrics["violated_rows"] == 0


def test_a_campaign_store_written_before_the_rename_reads_with_both_names(tmp_path):
    from redres_studies.campaign.store import CampaignStore

    old = pd.DataFrame({"family": ["case1"], "robot": ["paper-arm"], "seed": [0], "method": ["ln"],
                        "violated_rows": [2], "min_sigma": [0.25]})
    old.to_parquet(tmp_path / "runs.parquet")
    runs = CampaignStore(tmp_path).load()
    assert runs.loc[0, "sigma_min"] == 0.25 and runs.loc[0, "n_violated_rows"] == 2
    assert runs.loc[0, "min_sigma"] == 0.25 and runs.loc[0, "violated_rows"] == 2
