import dataclasses

import numpy as np
import pandas as pd
import pytest

from redres.cli import main
from redres.errors import InputError, SolverError
from redres.report import write_study
from redres.resolver import Command, RedundancyResolver, register
from redres.run_files import read_run_log
from redres.study import MethodSpec, run_study
from redres_studies import paper


class _FailsLater(RedundancyResolver):
    name, order, description = "test-fails-later", 2, "test: fails at t = 0.1 s"

    def __init__(self):
        pass

    def step(self, s):
        if s.t >= 0.1:
            raise SolverError("no solution", problem={"t": s.t})
        return Command(np.zeros(s.q.size), {})


def _short_study(methods):
    scenario = dataclasses.replace(
        paper.CASE_I, build=lambda: dataclasses.replace(paper.case_one(), duration=0.3)
    )
    return dataclasses.replace(paper.STUDIES["table3"], scenario=scenario, methods=tuple(methods))


def test_a_failing_or_missing_method_is_a_row_and_the_study_goes_on():
    register(_FailsLater)
    study = _short_study([
        MethodSpec("boom", "test-fails-later"),
        MethodSpec("ghost", "not-installed-resolver"),
        MethodSpec("ln", "ln", label="LN"),
    ])
    result = run_study(study)
    table = result.table.set_index("method")
    assert table.loc["boom", "status"] == "failed"
    assert "no solution" in table.loc["boom", "error"] and table.loc["boom", "failed_step"] == 100
    assert table.loc["ghost", "status"] == "unavailable"
    assert table.loc["ln", "status"] == "completed" and table.loc["ln", "n_steps"] == 300
    assert not table.loc["boom", "satisfied"]


def test_two_runs_write_identical_csv_files(tmp_path):
    study = _short_study([MethodSpec("ln", "ln"), MethodSpec("vjwln", "vjwln")])
    for name in ("a", "b"):
        result = run_study(study)
        write_study(result, tmp_path / name)
        write_study(result, tmp_path / name / "csv", run_format="csv")
    for rel in ("table3.csv", "runs/table3/ln.parquet", "runs/table3/vjwln.parquet", "csv/runs/table3/ln.csv",
                "csv/runs/table3/vjwln.csv"):
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes()


def test_a_run_log_csv_reads_back_to_the_same_doubles(tmp_path):
    log = run_study(_short_study([MethodSpec("vjwln", "vjwln")])).logs["vjwln"]
    log.write_csv(tmp_path / "vjwln.csv")
    back = pd.read_csv(tmp_path / "vjwln.csv", comment="#", engine="python")  # Python floats: exact
    frame = log.to_frame(timing=False)
    assert list(back.columns) == list(frame.columns)
    assert frame["ddq1"].isna().iloc[-1]  # the last sample has no command: NaN survives too
    np.testing.assert_array_equal(back.to_numpy(dtype=float), frame.to_numpy())  # bitwise, NaN where NaN


def test_a_parquet_run_log_keeps_the_state_exact_and_the_rest_in_single_precision(tmp_path):
    log = run_study(_short_study([MethodSpec("vjwln", "vjwln")])).logs["vjwln"]
    path = log.write(tmp_path / "vjwln.parquet")
    back, frame = read_run_log(path), log.to_frame(timing=False)
    assert back.format == "parquet" and list(back.frame.columns) == list(frame.columns)
    state = [c for c in frame.columns if c == "t" or c.startswith(("q", "dq"))]
    assert len(state) == 15
    np.testing.assert_array_equal(back.frame[state].to_numpy(), frame[state].to_numpy())  # bitwise
    rest = frame.drop(columns=state)
    np.testing.assert_array_equal(back.frame[rest.columns].to_numpy(), rest.to_numpy(np.float32).astype(float))
    assert frame["ddq1"].isna().iloc[-1] and back.frame["ddq1"].isna().iloc[-1]
    with pytest.raises(InputError, match="suffix"):
        log.write(tmp_path / "vjwln.txt")
    with pytest.raises(InputError, match="needs the suffix .csv"):
        log.write(tmp_path / "vjwln.parquet", format="csv")
    with pytest.raises(InputError, match="does not exist"):
        read_run_log(tmp_path / "missing.parquet")
    (tmp_path / "bad.parquet").write_text("not parquet")
    with pytest.raises(InputError, match="cannot be read as parquet"):
        read_run_log(tmp_path / "bad.parquet")
    csv = read_run_log(log.write(tmp_path / "vjwln.csv"))
    assert csv.format == "csv" and csv.record == back.record == {}  # log.write writes no sidecar


def test_reproduce_command_writes_the_documented_files(tmp_path, capsys):
    assert main(["reproduce", "--study", "table3", "--method", "ln", "vjwln", "--out", str(tmp_path)]) == 0
    table = pd.read_csv(tmp_path / "table3.csv")
    for col in ("method", "resolver", "label", "iae", "satisfied", "max_violation", "paper_iae", "paper_satisfied"):
        assert col in table.columns
    assert list(table["method"]) == ["ln", "vjwln"]
    run = read_run_log(tmp_path / "runs" / "table3" / "vjwln.parquet").frame
    expected = ["t", *[f"q{i}" for i in range(1, 8)], *[f"dq{i}" for i in range(1, 8)], "xd1", "xd2", "xd3"]
    assert list(run.columns[: len(expected)]) == expected
    assert len(run) == 10001
    md = (tmp_path / "table3.md").read_text()
    assert "Proposed" in md and "0.0022" in md
    assert "\\toprule" in (tmp_path / "table3.tex").read_text()


def test_reproduce_runs_several_named_studies_without_the_report(tmp_path, capsys):
    assert main(["reproduce", "--study", "table3", "table5", "--method", "ln", "--no-replays", "--workers", "1",
                 "--out", str(tmp_path)]) == 0
    for name in ("table3", "table5"):
        assert list(pd.read_csv(tmp_path / f"{name}.csv")["method"]) == ["ln"]
    assert not (tmp_path / "table4.csv").exists()
    assert not (tmp_path / "REPRODUCTION.md").exists()  # the report needs every study
    assert main(["reproduce", "--study", "table3", "table9"]) == 2
    assert "'table9' is not a known study" in capsys.readouterr().err


def test_reproduce_reports_unknown_names(capsys):
    assert main(["reproduce", "--study", "table9"]) == 2
    assert "'table9' is not a known study" in capsys.readouterr().err
    assert main(["reproduce", "--study", "table3", "--method", "nope"]) == 2
    assert "'nope'" in capsys.readouterr().err


def test_list_shows_order_and_description(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "vjwln" in out and "q̈ (2nd order)" in out and "does not enforce constraints" in out


def test_reproduce_adds_a_plugin_beside_the_paper_methods(tmp_path):
    register(_FailsLater)
    args = ["reproduce", "--study", "table3", "--method", "ln", "--add", "test-fails-later",
            "--add", 'soft=vjwln:{"alpha": 0.2}', "--out", str(tmp_path)]
    assert main(args) == 0
    table = pd.read_csv(tmp_path / "table3.csv").set_index("method")
    assert list(table.index) == ["ln", "test-fails-later", "soft"]
    assert table.loc["test-fails-later", "status"] == "failed"
    assert table.loc["soft", "resolver"] == "vjwln" and '"alpha": 0.2' in table.loc["soft", "params"]
    assert table.loc["soft", "satisfied"]


def test_reproduce_add_reports_bad_specs(capsys):
    assert main(["reproduce", "--study", "table3", "--add", "nosuch"]) == 2
    assert "'nosuch' is not a known resolver" in capsys.readouterr().err
    assert main(["reproduce", "--study", "table3", "--add", "x=vjwln:{alpha"]) == 2
    assert "JSON object" in capsys.readouterr().err


def test_reproduce_add_needs_a_fresh_id(capsys):
    assert main(["reproduce", "--study", "table3", "--add", 'vjwln:{"alpha": 0.2}']) == 2
    assert "already in table3" in capsys.readouterr().err


def test_parallel_workers_write_the_same_files(tmp_path):
    for workers in ("1", "2"):
        args = ["reproduce", "--method", "ln", "--workers", workers, "--out", str(tmp_path / workers)]
        assert main(args) == 0
    for name in ("table3.csv", "table4.csv", "table5.csv", "runs/table5/ln.parquet"):
        assert (tmp_path / "1" / name).read_bytes() == (tmp_path / "2" / name).read_bytes()


def test_reference_values_become_columns_after_the_verdict():
    study = _short_study([
        MethodSpec("ln", "ln", reference={"book_iae": 0.5, "book_ok": False}),
        MethodSpec("vjwln", "vjwln", reference={"book_ok": True}),
        MethodSpec("plain", "ln"),
    ])
    table = run_study(study).table
    assert list(table.columns[:10]) == ["study", "method", "resolver", "label", "status", "iae", "satisfied",
                                        "max_violation", "book_iae", "book_ok"]
    assert table["book_iae"].iloc[0] == 0.5 and np.isnan(table["book_iae"].iloc[1])
    assert list(table["book_ok"].iloc[:2]) == [False, True] and pd.isna(table["book_ok"].iloc[2])
    assert "paper_iae" not in table.columns  # the core knows no paper


def test_the_paper_studies_carry_the_paper_values_as_reference():
    spec = paper.STUDIES["table4"].method("hqp-constraints-first")
    assert spec.reference == {"paper_iae": 7.46, "paper_satisfied": True}
    assert paper.STUDIES["table3"].method("sns").reference == {"paper_iae": None, "paper_satisfied": None}


def test_the_generic_layout_and_the_papers(tmp_path):
    from redres.report import method_layout

    result = run_study(_short_study([MethodSpec("ln", "ln", label="LN")]))
    assert list(method_layout(result.table).index) == ["IAE [m·s]", "Constraints", "Max. violation"]
    paths = write_study(result, tmp_path)  # the default layout: no paper rows
    assert "paper" not in paths["md"].read_text()
    shown = paper.paper_layout(run_study(_short_study([paper.STUDIES["table3"].method("ln")])).table)
    assert list(shown.index) == ["IAE [m·s], ours", "IAE [m·s], paper", "Constraints, ours", "Constraints, paper",
                                 "Max. violation, ours"]
    assert shown.loc["IAE [m·s], paper", "LN"] == "0.0017"


def test_run_study_on_an_executor_gives_the_same_rows():
    """Methods submitted to an executor give the rows of the in-process run, in order."""
    import concurrent.futures

    from redres.study import run_study

    study = paper.STUDIES["table3"]
    local = run_study(study, ["ln", "gpm"])
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        remote = run_study(study, ["ln", "gpm"], executor=pool)
    pd.testing.assert_frame_equal(local.table, remote.table)
    assert list(remote.logs) == ["ln", "gpm"]


class _RecordingExecutor:
    """Runs each submitted call when its result is first asked for, and records the order of events."""

    def __init__(self):
        self.events = []

    def submit(self, fn, *args):
        executor, index = self, len([e for e in self.events if e[0] == "submit"])
        self.events.append(("submit", args[1].method))

        class Future:
            def result(self):
                executor.events.append(("result", index))
                return fn(*args)

        return Future()


def test_run_studies_submits_every_run_before_awaiting_one_and_keeps_each_studys_rows():
    from redres.errors import UnknownMethodError
    from redres.study import run_studies

    first = _short_study([MethodSpec("ln", "ln"), MethodSpec("dls", "dls")])
    second = dataclasses.replace(first, name="other")
    pool = _RecordingExecutor()
    results = run_studies([(first, None), (second, ["dls"])], executor=pool)
    assert [e[0] for e in pool.events] == ["submit"] * 3  # all submitted by the call itself
    one, two = list(results)
    assert [e[0] for e in pool.events][3:] == ["result"] * 3
    pd.testing.assert_frame_equal(one.table, run_study(first).table)
    assert list(two.table["method"]) == ["dls"] and list(two.table["study"]) == ["other"]
    pool = _RecordingExecutor()
    with pytest.raises(UnknownMethodError, match="nope"):  # checked before anything is submitted
        run_studies([(first, None), (second, ["nope"])], executor=pool)
    assert pool.events == []
