"""Smoke test of ``redres bench`` (quick mode on a subset of scenarios)."""

import numpy as np
import pandas as pd
import pytest

from redres.errors import InputError
from redres_studies.bench import COLUMNS, SCENARIOS, run_bench


def test_quick_bench_writes_files_and_columns(tmp_path):
    run_bench(tmp_path, quick=True, scenarios=["table3", "table5", "dof-7", "dof-14", "cons-28"],
                       profile=True, progress=lambda msg: None)
    csv = tmp_path / "bench.csv"
    md = tmp_path / "bench.md"
    assert csv.is_file() and md.is_file() and (tmp_path / "bench-summary.md").is_file()
    assert (tmp_path / "figures" / "bench_dof.png").stat().st_size > 0
    assert (tmp_path / "figures" / "bench_constraints.png").stat().st_size > 0
    df = pd.read_csv(csv)
    required = ["method", "scenario", "n_dof", "n_constraints", "us_per_step_median", "us_per_step_p95",
                "us_per_step_min", "status"]
    assert set(required) <= set(df.columns) and list(df.columns) == COLUMNS
    # every method on every scenario is a row, whatever happened to it
    assert len(df) == df["method"].nunique() * 5
    assert {"ln", "vjwln", "pink"} <= set(df["method"])
    ok = df[df["status"] == "completed"]
    assert (ok["us_per_step_min"] <= ok["us_per_step_median"]).all()
    assert (ok["us_per_step_median"] <= ok["us_per_step_p95"]).all()
    # the controller's per-call latency, beside the loop's
    assert (ok["call_us_median"] > 0).all() and (ok["call_us_median"] <= ok["call_us_p99"]).all()
    assert (ok["call_us_p99"] <= ok["call_us_max"]).all() and (ok["call_best_us_median"] <= ok["call_us_max"]).all()
    # SNS cannot express the sphere: recorded, not dropped; Pink expresses it as its own limit
    sns5 = df[(df["method"] == "sns") & (df["scenario"] == "table5")].iloc[0]
    assert sns5["status"] == "unsupported" and "sphere" in sns5["message"]
    assert df[(df["method"] == "pink") & (df["scenario"] == "table5")].iloc[0]["status"] == "completed"
    assert df[(df["method"] == "pink") & (df["scenario"] == "table3")].iloc[0]["status"] == "completed"
    text = md.read_text()
    assert "CPU:" in text and "Pinocchio" in text and "step / Pink" in text and "call p99 µs" in text
    assert "Profile of the vjwln step" in text and "bench_dof.png" in text
    assert set(df["n_dof"]) == {7, 14}


def test_unknown_scenario_is_named(tmp_path):
    with pytest.raises(InputError, match="no-such"):
        run_bench(tmp_path, quick=True, scenarios=["no-such"])


def test_scenarios_are_feasible_starts():
    for name in ("dof-28", "cons-56"):
        inst = SCENARIOS[name].build()
        from redres.constraints import ConstraintSet

        cs = ConstraintSet(inst.constraints).bind(inst.robot)
        cs.check_start(inst.q0, inst.q0 * 0.0, 0.0)


def test_speed_targets_are_ratios_against_pink_in_the_same_run():
    """The second rung: vjwln's Table 4 step at most 0.30× Pink's, its loop at most 0.45× Pink's loop."""
    import pandas as pd

    from redres_studies.bench.targets import targets

    for vjwln_step, verdict in ((30.0, "met"), (31.0, "NOT met")):
        rows = pd.DataFrame([
            {"method": "pink", "scenario": "table4", "status": "completed", "us_per_step_median": 100.0,
             "loop_us_median": 200.0},
            {"method": "vjwln", "scenario": "table4", "status": "completed", "us_per_step_median": vjwln_step,
             "loop_us_median": 91.0},
        ])
        table = targets(rows, None).set_index("target")
        assert table.loc["vjwln step on Table 4 / Pink's", ""] == verdict
        assert table.loc["vjwln closed loop on Table 4 / Pink's loop", ""] == "NOT met"  # 0.455
        assert table.loc["ln step on Table 4 / Pink's", ""] == "—"  # not measured


def test_throughput_targets_read_the_measured_table():
    """The campaign targets come from the throughput table: a speed-up is a lower bound."""
    import pandas as pd

    from redres_studies.bench.targets import targets

    rows = pd.DataFrame([{"method": "vjwln", "scenario": "table4", "status": "completed",
                          "us_per_step_median": 40.0}])
    for speedup, ratio, verdict in ((1.8, 1.1, "met"), (1.2, 1.4, "NOT met")):
        tp = pd.DataFrame([{"workers": 1, "speedup": 1.0, "overhead": 0.01, "wall_per_loop": ratio},
                           {"workers": 2, "speedup": speedup, "overhead": 0.02, "wall_per_loop": ratio}])
        table = targets(rows, None, tp).set_index("target")
        assert table.loc["campaign: 2 workers' speed-up over 1 worker", ""] == verdict
        assert table.loc["campaign: 2 workers' speed-up over 1 worker (third rung)", ""] == verdict
        assert table.loc["campaign on 1 worker: wall time / its closed loops' time (third rung)", ""] == verdict
        assert table.loc["campaign: scheduling overhead / compute, worst worker count", ""] == "met"


def test_the_distance_row_target_reads_the_twenty_pair_row_and_the_report_shows_every_count(tmp_path):
    import pandas as pd

    from redres_studies.bench.costs import distance_cost
    from redres_studies.bench.report import _distance_section
    from redres_studies.bench.targets import targets

    rows = pd.DataFrame(columns=["method", "scenario", "status"])
    measured = pd.DataFrame({"pairs": [5, 20], "distance_row_us": [50.0, 120.0], "vjwln_table4_us": [40.0, 40.0],
                             "ratio": [1.25, 3.0]})
    table = targets(rows, None, distance=measured).set_index("target")
    row = table.loc["one distance row over 20 candidate pairs / the vjwln step on Table 4"]
    assert row["measured"] == "3" and row[""] == "NOT met"
    assert "one distance row" not in " ".join(targets(rows, None).set_index("target").index)  # not measured
    real = distance_cost(pairs=(2,))  # the real measurement, tiny (its own test: test_collision.py)
    assert list(real.columns) == ["pairs", "distance_row_us", "vjwln_table4_us", "ratio"] and real["ratio"].iloc[0] > 0
    shown = "\n".join(_distance_section(measured)).splitlines()
    table_lines = [line.split("|")[1:-1] for line in shown if line.startswith("|")]
    assert [cell.strip() for cell in table_lines[0]] == ["pairs", "distance_row_us", "vjwln_table4_us", "ratio"]
    assert [[cell.strip() for cell in line] for line in table_lines[2:]] == [["5", "50", "40", "1.25"],
                                                                             ["20", "120", "40", "3"]]


def test_side_by_side_alternates_the_sides_and_runs_the_methods_the_baseline_completed(monkeypatch):
    """``reproduce_versus`` without the long runs: the commands it issues and the speed-ups it reports."""
    import sys

    from redres_studies.bench import versus
    from redres_studies.bench.targets import targets

    issued = []

    def fake_run(command):
        side = "current" if command[0] == sys.executable else "baseline"
        issued.append((side, command))
        studies = command[command.index("--study") + 1:command.index("--study") + 4]
        if side == "baseline":  # write the baseline's table: Pink refused on table5
            table = studies[0]
            out = command[command.index("--out") + 1]
            refused = table == "table5"
            status = ["completed", "unsupported" if refused else "completed"]
            pd.DataFrame({"method": ["ln", "pink"], "status": status}).to_csv(_mkdir(out) / f"{table}.csv",
                                                                              index=False)
            return 30.0
        return 45.0 if studies == list(versus.TABLES) else 20.0  # the one command: 90 s of work / 45 s

    monkeypatch.setattr(versus, "_run", fake_run)
    monkeypatch.setattr(versus, "baseline_commit", lambda python: "abc1234")
    df = versus.reproduce_versus("/old/python", rounds=2)
    sides = [side for side, _ in issued]
    assert sides == ["baseline", "current"] * 3 + ["current"] + ["current", "baseline"] * 3 + ["current"]
    current5 = [c for side, c in issued if side == "current" and c[c.index("--study") + 1] == "table5"]
    assert all(c[c.index("--method") + 1:c.index("--jobs")] == ["ln"] for c in current5)
    assert all("--no-replays" in c for side, c in issued if side == "current")
    assert all(c[c.index("--jobs") + 1] == "1" for side, c in issued if "--jobs" in c)
    one = [c for side, c in issued if side == "current" and "table4" in c and "table5" in c]
    assert len(one) == 2 and all("--jobs" not in c and c[c.index("--method") + 1:c.index("--no-replays")]
                                 == ["ln", "pink"] for c in one)  # every method the baseline completed somewhere
    assert list(df["methods"]) == ["ln pink", "ln pink", "ln", "ln pink"] * 2
    assert list(df.loc[df["table"] == versus.ONE_COMMAND, "baseline_s"]) == [90.0, 90.0]
    table = targets(pd.DataFrame(columns=["method", "scenario", "status"]), None, versus=df,
                    baseline="abc1234").set_index("target")
    per_table = table.loc["`redres reproduce` of each of Tables 3–5 in one process (--jobs 1, replays off), "
                          "speed-up over abc1234 side by side"]
    assert per_table["measured"] == "1.5" and per_table[""] == "met"
    whole = table.loc["`redres reproduce --study table3 table4 table5` (replays off, default --jobs), speed-up "
                      "over abc1234's three commands, side by side"]
    assert whole["measured"] == "2" and whole[""] == "met"


def _mkdir(path):
    from pathlib import Path

    Path(path).mkdir(parents=True, exist_ok=True)
    return Path(path)


def test_side_by_side_refuses_an_interpreter_without_redres(tmp_path):
    from redres_studies.bench.versus import baseline_commit

    with pytest.raises(InputError, match="cannot run"):
        baseline_commit(tmp_path / "no-python")


def test_pinks_side_by_side_probe_runs_in_an_installation_and_feeds_its_target(monkeypatch):
    import sys

    from redres_studies.bench import versus
    from redres_studies.bench.targets import targets

    real = versus._pink_times(sys.executable)  # the probe the baseline runs too, here in this installation
    assert 0 < real["step_min"] <= real["step"] and real["loop"] > real["step"] * 0.5
    calls = []

    def fake(python):
        calls.append(python == sys.executable)
        return {"step": 100.0 if python == sys.executable else 98.0, "loop": 200.0,
                "step_min": 90.0 if python == sys.executable else 80.0}

    monkeypatch.setattr(versus, "_pink_times", fake)
    df = versus.pink_versus("/old/python", rounds=3)
    assert calls == [False, True, True, False, False, True]  # alternating which side goes first
    table = targets(pd.DataFrame(columns=["method", "scenario", "status"]), None, pink=df,
                    baseline="abc").set_index("target")
    assert table.loc["Pink's step on Table 4 / at abc, side by side (median of rounds)", ""] == "met"  # 1.02
    fastest = table.loc["Pink's step on Table 4 / at abc, side by side (fastest block of all rounds)"]
    assert fastest["measured"] == "1.12" and fastest[""] == "NOT met"


def test_third_rung_targets_read_the_loops_against_pinks_step_and_case3_against_table4():
    """Loops against Pink's *step*; hqp constraints-first's spread; Table 5's and Case III's loops against Table 4's."""
    from redres_studies.bench.targets import targets

    def row(method, scenario, step, loop, p95=None):
        return {"method": method, "scenario": scenario, "status": "completed", "us_per_step_median": step,
                "us_per_step_p95": step if p95 is None else p95, "loop_us_median": loop}

    rows = pd.DataFrame([
        row("pink", "table4", 100.0, 300.0),
        row("vjwln", "table4", 15.0, 19.0), row("ln", "table4", 5.0, 13.0),
        row("hqp-constraints-first", "table4", 39.0, 100.0, p95=79.0),
        row("sns", "table4", 21.0, 50.0), row("gpm", "table4", 19.0, 50.0),
        row("vjwln", "case3", 20.0, 28.0), row("ln", "case3", 6.0, 20.0), row("ln", "table5", 6.0, 19.0),
    ])
    table = targets(rows, None).set_index("target")[""]
    assert table["vjwln closed loop on Table 4 / Pink's step"] == "met"  # 0.19 (its loop / Pink's loop: 0.063)
    assert table["ln closed loop on Table 4 / Pink's step"] == "NOT met"  # 0.13
    assert table["vjwln step on Table 4 / Pink's (third rung)"] == "met"
    assert table["hqp constraints-first step on Table 4 / Pink's (third rung)"] == "met"
    assert table["hqp constraints-first step on Table 4: p95 / median"] == "NOT met"  # 2.03
    assert table["sns step on Table 4 / Pink's"] == "NOT met" and table["gpm step on Table 4 / Pink's"] == "met"
    assert table["vjwln closed loop on Case III (a distance row) / on Table 4"] == "met"  # 1.47
    assert table["ln closed loop on Case III (a distance row) / on Table 4"] == "NOT met"  # 1.54
    assert table["ln closed loop on Table 5 (dual arm) / on Table 4"] == "met"  # 1.46
    assert table["vjwln closed loop on Table 5 / on Table 4"] == "—"  # not measured


def test_case3_is_a_bench_scenario_with_its_distance_row():
    from redres.constraints import ConstraintSet, DistanceConstraint

    inst = SCENARIOS["case3"].build()
    assert any(isinstance(c, DistanceConstraint) for c in inst.constraints)
    assert ConstraintSet(inst.constraints).bind(inst.robot).size == 8  # the box (48) and one distance row


def test_the_summary_is_rendered_from_the_tables_and_again_from_the_stored_files(tmp_path):
    """bench-summary.md: the ratios of the run's rows; written with its extras, rendered again from them alone."""
    from redres_studies.bench.summary import render_summary, write_summary

    rows = pd.DataFrame([
        {"method": "pink", "scenario": "table4", "status": "completed", "us_per_step_median": 200.0,
         "us_per_step_p95": 210.0, "loop_us_median": 250.0},
        {"method": "vjwln", "scenario": "table4", "status": "completed", "us_per_step_median": 22.0,
         "us_per_step_p95": 23.0, "loop_us_median": 50.0},
        {"method": "vjwln", "scenario": "case3", "status": "completed", "us_per_step_median": 30.0,
         "us_per_step_p95": 31.0, "loop_us_median": 65.0},
    ])
    rows.to_csv(tmp_path / "bench.csv", index=False)
    throughput = pd.DataFrame([{"workers": 1, "speedup": 1.0, "overhead": 0.01, "wall_per_loop": 1.1},
                               {"workers": 2, "speedup": 1.8, "overhead": 0.02, "wall_per_loop": 1.2}])
    paths = write_summary(tmp_path, rows, {"throughput": throughput, "distance": None})
    assert [p.name for p in paths] == ["bench-summary.md", "bench-throughput.csv"]
    text = paths[0].read_text(encoding="utf-8")
    assert "`vjwln`: step 0.11×, closed loop 0.25× (0.20× Pink's loop)" in text
    assert "Case III's distance row 1.30× (`vjwln`), not measured (`ln`)" in text
    assert "two Dask workers: 1.80× faster than on one; on one, its wall time is 1.10× the time of its closed loops" \
        in text and "`ln`: step not measured" in text
    assert "met" in text.splitlines()[-1]
    paths[0].unlink()
    assert render_summary(tmp_path).read_text(encoding="utf-8") == text
    write_summary(tmp_path, rows, {})  # a run that did not measure the throughput drops the stale table
    assert not (tmp_path / "bench-throughput.csv").exists()


def test_paired_ratios_time_both_sides_back_to_back_in_alternating_order(monkeypatch):
    """Each round times both sides, numerator first on even rounds; the ratio is the median of the rounds'."""
    from redres_studies.bench import paired
    from redres_studies.bench.timing import BenchSettings

    calls = []
    speeds = iter([1.0, 1.0, 3.0, 3.0, 1.0, 1.0])  # the machine slows down in the second round

    class FakeTimer:
        def __init__(self, side, settings):
            if side.scenario == "nowhere":
                raise RuntimeError("cannot build")
            self.side = side

        def median_us(self):
            calls.append(self.side.scenario)
            return next(speeds) * (30.0 if self.side.scenario == "table5" else 20.0)

    monkeypatch.setattr(paired, "_Timer", FakeTimer)
    settings = BenchSettings.for_mode(True)
    loop5, loop4 = paired.Side("ln", "table5", "loop"), paired.Side("ln", "table4", "loop")
    table = paired.paired_ratios(settings, rounds=3, comparisons=((loop5, loop4),))
    assert calls == ["table5", "table4", "table4", "table5", "table5", "table4"]
    row = table.iloc[0]
    assert row["ratio"] == row["ratio_min"] == row["ratio_max"] == 1.5  # the drift cancels in every round
    assert row["numerator_us"] == 30.0 and row["denominator_us"] == 20.0 and row["message"] == ""
    broken = paired.paired_ratios(settings, rounds=2,
                                  comparisons=((paired.Side("ln", "nowhere", "loop"), loop4),))
    assert np.isnan(broken["ratio"].iloc[0]) and "cannot build" in broken["message"].iloc[0]


def test_a_target_between_two_rows_reads_the_paired_ratio_and_else_the_rows():
    from redres_studies.bench.paired import Side, ratio_between
    from redres_studies.bench.targets import targets

    rows = pd.DataFrame([{"method": m, "scenario": sc, "status": "completed", "us_per_step_median": step,
                          "loop_us_median": loop} for m, sc, step, loop in (
        ("ln", "table4", 5.0, 10.0), ("ln", "table5", 6.0, 20.0), ("vjwln", "table4", 10.0, 20.0),
        ("vjwln-robust", "table4", 14.0, 25.0))])
    loop5, loop4 = Side("ln", "table5", "loop"), Side("ln", "table4", "loop")
    assert ratio_between(rows, None, loop5, loop4) == 2.0  # the rows, timed at different moments
    paired = pd.DataFrame([{"numerator": loop5.label, "denominator": loop4.label, "ratio": 1.4},
                           {"numerator": "vjwln-robust step on table4", "denominator": "vjwln step on table4",
                            "ratio": np.nan}])
    assert ratio_between(rows, paired, loop5, loop4) == 1.4
    table = targets(rows, None, paired=paired).set_index("target")
    assert table.loc["ln closed loop on Table 5 (dual arm) / on Table 4", ""] == "met"  # 1.4, paired
    assert table.loc["ln closed loop on Table 5 (dual arm) / on Table 4", "measured"] == "1.4"
    assert table.loc["vjwln-robust step on Table 4 / vjwln's", "measured"] == "1.4"  # NaN paired: the rows' 14/10
    assert targets(rows, None).set_index("target").loc["ln closed loop on Table 5 (dual arm) / on Table 4",
                                                        ""] == "NOT met"


def test_the_summary_reads_the_ratios_against_pink_from_the_paired_rounds():
    from redres_studies.bench.summary import summary_markdown

    rows = pd.DataFrame([{"method": m, "scenario": "table4", "status": "completed", "us_per_step_median": step,
                          "us_per_step_p95": step, "loop_us_median": loop}
                         for m, step, loop in (("pink", 100.0, 130.0), ("vjwln", 20.0, 30.0))])
    assert "`vjwln`: step 0.20×, closed loop 0.30×" in summary_markdown(rows, {})  # the rows, timed apart
    paired = pd.DataFrame([{"numerator": "vjwln step on table4", "denominator": "pink step on table4", "ratio": 0.1},
                           {"numerator": "vjwln loop on table4", "denominator": "pink step on table4", "ratio": 0.15}])
    text = summary_markdown(rows, {"paired": paired})
    assert "`vjwln`: step 0.10×, closed loop 0.15×" in text and "timed side by side in rounds" in text
