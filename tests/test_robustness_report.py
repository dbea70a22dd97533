"""The generated robustness report: its tables on constructed campaigns, the command's checks."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from redres.cli import main
from redres.errors import InputError
from redres_studies import robustness as rb
from redres_studies.robustness import runs as rr
from redres_studies.robustness.figures import plot_reproducer
from redres_studies.robustness.report import write_robustness_report
from redres_studies.robustness.tables import MIN_SEEDS, load_campaign, outcome_counts, target_table


def _rows(family, method, seeds, *, status="completed", satisfied=True, iae=1e-3, robot="r"):
    return [{"family": family, "robot": robot, "seed": s, "method": method, "resolver": method, "params": "{}",
             "status": status, "satisfied": satisfied and status == "completed", "iae": iae,
             "max_violation": 0.0 if satisfied else 0.1, "us_per_step_median": 100.0 if method != "sns" else 80.0}
            for s in seeds]


def _campaign() -> pd.DataFrame:
    """vjwln-robust: case1 199/200 kept (met), case1-vel 190/200 (NOT met), urdf 10/10 on 10 seeds
    (rate met, size NOT met), dual-arm 199/200 with one divergence; sns better IAE on case1-vel only."""
    rows = []
    seeds = range(MIN_SEEDS)
    rows += _rows("case1", "vjwln-robust", seeds[:-1]) + _rows("case1", "vjwln-robust", seeds[-1:], satisfied=False)
    rows += _rows("case1", "sns", seeds, iae=2e-3)
    rows += _rows("case1-vel", "vjwln-robust", seeds[:190], iae=5e-3)
    rows += _rows("case1-vel", "vjwln-robust", seeds[190:], status="failed")
    rows += _rows("case1-vel", "sns", seeds, iae=1e-3)
    rows += _rows("urdf", "vjwln-robust", range(10)) + _rows("urdf", "sns", range(10), iae=1e-3)
    rows += _rows("dual-arm", "vjwln-robust", seeds[:-1]) + _rows("dual-arm", "vjwln-robust", seeds[-1:],
                                                                   status="diverged")
    rows += _rows("dual-arm", "sns", seeds, status="unsupported")
    rows += _rows("case1", "vjwln", range(3)) + _rows("case1", "vjwln", range(3, 5), status="failed")
    return pd.DataFrame(rows)


def _verdict(table, target, family):
    got = table[(table["target"] == target) & (table["family"] == family)]
    assert len(got) == 1, (target, family)
    return got["verdict"].iloc[0]


def test_target_table_computes_met_and_not_met():
    table = target_table({"c": _campaign()})
    kept = "kept every constraint"
    assert _verdict(table, kept, "case1") == "met"  # 199/200 = 99.5 % ≥ 99 %
    assert _verdict(table, kept, "case1-vel") == "NOT met"  # 95 % < 97 %
    assert _verdict(table, kept, "urdf") == "met"
    assert _verdict(table, kept, "dual-arm") == "met"  # 99.5 % ≥ 97 %
    assert _verdict(table, "seeds per family", "case1") == "met"
    assert _verdict(table, "seeds per family", "urdf") == "NOT met"  # 10 < 200
    assert _verdict(table, "never diverges", "all") == "NOT met"
    iae = "median IAE ≤ sns's (both succeed)"
    assert _verdict(table, iae, "case1") == "met"
    assert _verdict(table, iae, "case1-vel") == "NOT met"
    assert _verdict(table, iae, "dual-arm") == "no data"  # sns unsupported there
    dual = table[(table["target"] == iae) & (table["family"] == "dual-arm")]
    assert dual["measured"].iloc[0] == "sns unsupported here"
    assert "199/200" in table.loc[(table["target"] == kept) & (table["family"] == "case1"), "measured"].iloc[0]


def test_target_table_without_divergence_or_robust_rows():
    runs = _campaign()
    runs = runs[runs["status"] != "diverged"]
    assert _verdict(target_table({"c": runs}), "never diverges", "all") == "met"
    assert target_table({"c": runs[runs["method"] != "vjwln-robust"]}).empty


def test_outcome_counts_add_up():
    counts = outcome_counts(_campaign(), "c")
    assert set(counts["method"]) == {"vjwln", "vjwln-robust", "sns"}
    cols = ["kept", "failed", "diverged", "error", "violating", "unsupported"]
    assert (counts[cols].sum(axis=1) == counts["runs"]).all()
    row = counts[(counts["family"] == "case1") & (counts["method"] == "vjwln")].iloc[0]
    assert (row["kept"], row["failed"], row["seeds"]) == (3, 2, "0–4")
    assert row["success_rate"] == pytest.approx(0.6)
    assert row["ci_low"] < 0.6 < row["ci_high"]
    dual = counts[(counts["family"] == "dual-arm") & (counts["method"] == "sns")].iloc[0]
    assert dual["unsupported"] == MIN_SEEDS and np.isnan(dual["success_rate"])


def _fake_dir(tmp_path, runs: pd.DataFrame):
    tmp_path.mkdir(parents=True, exist_ok=True)
    runs.to_parquet(tmp_path / "runs.parquet", index=False)
    return tmp_path


def test_report_written_from_fake_campaigns(tmp_path):
    runs = _campaign()
    main_dir = _fake_dir(tmp_path / "main", runs[runs["family"] == "case1"].assign(robot="paper-arm"))
    other = _fake_dir(tmp_path / "robust", runs)
    path = write_robustness_report([main_dir, other], tmp_path / "out", reruns=1, reproducers=False,
                                   tracking_seeds=0)
    text = path.read_text(encoding="utf-8")
    assert path == tmp_path / "out" / "ROBUSTNESS.md"
    for heading in ("## 1.", "## 2.", "## 5."):
        assert heading in text
    assert "NOT met" in text and "| met" in text
    assert "first 1 of" in text  # one scenario rerun, bounded
    assert "nan" not in text.lower().replace("nanmedian", "")
    header = None
    for line in text.splitlines():  # every table row has as many cells as its header
        if not line.startswith("|"):
            header = None
        elif header is None:
            header = line
        else:
            assert line.count("|") == header.count("|"), line


def test_load_campaign_and_report_refuse_bad_input(tmp_path):
    with pytest.raises(InputError, match="not a directory"):
        load_campaign(tmp_path / "missing")
    with pytest.raises(InputError, match="no runs.parquet"):
        load_campaign(tmp_path)
    _fake_dir(tmp_path / "bad", pd.DataFrame({"family": ["case1"], "seed": [0]}))
    with pytest.raises(InputError, match="lacks the columns"):
        load_campaign(tmp_path / "bad")
    good = _fake_dir(tmp_path / "good", _campaign())
    with pytest.raises(InputError, match="reruns"):
        write_robustness_report([good], tmp_path / "out", reruns=-1)
    with pytest.raises(InputError, match="at least one"):
        write_robustness_report([], tmp_path / "out")


def test_command_validates_before_any_work(tmp_path, capsys):
    good = _fake_dir(tmp_path / "good", _campaign())
    out = tmp_path / "out"
    assert main(["robustness", "--campaign", str(good), str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert "missing" in capsys.readouterr().err
    assert not out.exists()  # nothing created before the arguments were checked
    assert main(["robustness", "--campaign", str(good), "--out", str(out), "--reruns", "-1"]) == 2
    assert not out.exists()
    assert main(["robustness", "--campaign", str(good), "--out", str(out), "--tracking-seeds", "-1"]) == 2
    assert "tracking-seeds" in capsys.readouterr().err and not out.exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["robustness", "--campaign", str(good), "--out", str(blocker)]) == 2
    assert "not a directory" in capsys.readouterr().err


def test_reproducer_figure_from_short_runs(tmp_path):
    runs = {}
    for method in rr.METHODS:
        inst = rb.reproducer_discretization()
        inst.duration = 0.05
        runs[method] = rr.run(inst, method)
        assert runs[method].status == "completed" and runs[method].threshold > 0
    path = plot_reproducer(runs, tmp_path / "figures" / "robustness_x.png", "short")
    assert path.stat().st_size > 1000


def _tracked(family, robot, method, iaes, kept=True, status="completed"):
    return [{"family": family, "robot": robot, "seed": s, "method": method, "status": status, "kept": kept,
             "iae": v, "damped": 0.1 if method != "vjwln" else 0.0, "spared": 0.2 if method == "vjwln-robust" else 0,
             "guarded": 0.0, "max_ddq": 5.0} for s, v in enumerate(iaes)]


def test_tracking_table_ratios_over_the_seeds_vjwln_kept_and_the_verdicts():
    from redres_studies.robustness import tracking as rt

    floor = rt.IAE_FLOOR
    base = [1e-5] * 10
    rows = _tracked("case1", "paper-arm", "vjwln", base[:9]) + \
        [{**_tracked("case1", "paper-arm", "vjwln", [1.0])[0], "seed": 9, "kept": False}]
    # robust: 1× on 8 seeds, 2× (in ratio) on one, 100× on the seed vjwln lost (left out of the ratios)
    robust = [1e-5] * 8 + [2 * (1e-5 + floor) - floor, 100.0]
    rows += _tracked("case1", "paper-arm", "vjwln-robust", robust)
    rows += _tracked("case1", "paper-arm", "vjwln-robust, ungated", [50 * (1e-5 + floor) - floor] * 10)
    table = rt.tracking_table(pd.DataFrame(rows))
    row = table.iloc[0]
    assert (row["seeds"], row["vjwln kept"]) == (10, 9)
    assert row["vjwln-robust: ratio median"] == pytest.approx(1.0)
    assert row["vjwln-robust: worst ratio"] == pytest.approx(2.0)
    assert row["vjwln-robust: ratio p90"] == pytest.approx(np.quantile([1] * 8 + [2], 0.9))
    assert row["verdict"] == "met"
    assert row["vjwln-robust, ungated: ratio median"] == pytest.approx(50.0)
    assert row["vjwln-robust: seeds the gating spared"] == 9
    worse = pd.DataFrame(rows).assign(iae=lambda f: np.where(f["method"] == "vjwln-robust", 1e-2, f["iae"]))
    assert rt.tracking_table(worse).iloc[0]["verdict"] == "NOT met"


def test_keeping_table_counts_every_run():
    from redres_studies.robustness import tracking as rt

    rows = _tracked("dual-arm", "paper-dual-arm", "vjwln-robust", [1e-3] * 3) + \
        _tracked("dual-arm", "paper-dual-arm", "vjwln-robust", [1e-3], kept=False, status="diverged")
    table = rt.keeping_table(pd.DataFrame(rows))
    row = table.iloc[0]
    assert (row["runs"], row["kept"], row["diverged"], row["required"]) == (4, 3, 1, "≥ 97%")
    assert row["rate [95 % CI]"].startswith("75.0%")
