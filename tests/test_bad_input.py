"""Bad input to the newer parts ends in a clear redres error, and no computed row is lost.

One test (or a few) per class of bad input: campaign directories that are not
what they seem, a store that stops taking writes mid-run, very large
requests, ``--out ''``, replays of files that are not run logs, reports of
nothing, verdicts that are missing, degenerate robots, mismatched stacks,
parameters that construct but cannot run, positional resolver parameters,
an unreachable scheduler, and the kernels' compile at a stated moment.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import redres
from redres.cli import main
from redres.errors import InputError, RedresError, StoreError
from redres.replay import replay_csv, write_record
from redres_studies.campaign import run_campaign
from redres_studies.campaign.runner import MAX_RUNS, parse_seeds
from redres_studies.campaign.store import CampaignStore

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
Q0 = np.array([-0.08, -1.00, -1.19, 1.94, 0.67, 1.03, -0.50])
TINY = {"families": ["case1"], "methods": ["ln"], "duration": 0.05, "report": False}


@pytest.fixture(scope="module")
def client():
    """A one-thread in-process Dask cluster (starts in about a second)."""
    from distributed import Client

    with Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address="127.0.0.1:0") as c:
        yield c


@pytest.fixture(scope="module")
def store(client, tmp_path_factory):
    """A finished tiny campaign directory (2 runs), copied by the tests that tamper with it."""
    out = tmp_path_factory.mktemp("store") / "c"
    result = run_campaign(out, seeds=2, client=client, **TINY)
    assert result.computed == 2
    return out


def _copy(store: Path, tmp_path: Path) -> Path:
    out = tmp_path / "c"
    shutil.copytree(store, out)
    return out


# -- a campaign directory that is not what it seems ---------------------------------------------------


@pytest.mark.parametrize("text, needle", [
    ("[1, 2]", "a JSON list, expected an object"),
    ('{"methods": 3}', "'methods' is 3"),
    ('{"methods": {"ln": "x"}}', "method 'ln'"),
    ('{"duration": "long", "methods": {}}', "'duration'"),
    ("{}", "no 'methods'"),
])
def test_campaign_json_of_another_shape_is_refused_with_the_fresh_hint(store, tmp_path, text, needle):
    out = _copy(store, tmp_path)
    (out / "campaign.json").write_text(text)
    with pytest.raises(InputError, match="--fresh") as err:
        run_campaign(out, seeds=2, **TINY)
    assert needle in str(err.value) and "campaign.json" in str(err.value)


def test_runs_parquet_that_is_not_parquet_is_refused(store, tmp_path):
    out = _copy(store, tmp_path)
    (out / "runs.parquet").write_text("not a parquet file")
    with pytest.raises(InputError, match="not a Parquet table of runs.*--fresh"):
        run_campaign(out, seeds=2, **TINY)
    with pytest.raises(InputError, match="not a Parquet table"):
        CampaignStore(out).load()
    pd.DataFrame({"x": [1]}).to_parquet(out / "runs.parquet")  # Parquet, but not runs
    with pytest.raises(InputError, match="without the campaign columns"):
        CampaignStore(out).load()


def test_a_resume_whose_settings_cannot_be_verified_is_refused(store, tmp_path, capsys):
    out = _copy(store, tmp_path)
    (out / "campaign.json").unlink()
    for duration in (0.05, 0.1):  # the same settings cannot be verified either
        with pytest.raises(InputError, match="no campaign.json.*--fresh"):
            run_campaign(out, seeds=2, **{**TINY, "duration": duration})
    assert main(["campaign", "--out", str(out), "--method", "ln", "--seeds", "2", "--duration", "0.1",
                 "--no-progress"]) == 2
    assert "cannot be verified" in capsys.readouterr().err
    assert len(pd.read_parquet(out / "runs.parquet")) == 2  # nothing touched


def test_fresh_starts_over_a_broken_directory(store, client, tmp_path):
    out = _copy(store, tmp_path)
    (out / "campaign.json").write_text("[]")
    (out / "runs.parquet").write_text("junk")
    result = run_campaign(out, seeds=1, client=client, fresh=True, **TINY)
    assert result.computed == 1 and len(result.runs) == 1


# -- a store that cannot be written mid-run -----------------------------------------------------------


def test_a_store_that_stops_taking_writes_keeps_every_computed_row(client, tmp_path, monkeypatch, capsys):
    out = tmp_path / "c"
    real = CampaignStore.write_part
    calls = []

    def flaky(self, rows):
        calls.append(len(rows))
        if len(calls) > 1:
            raise PermissionError(13, "Permission denied", str(self.parts))
        return real(self, rows)

    monkeypatch.setattr(CampaignStore, "write_part", flaky)
    with pytest.raises(StoreError) as err:
        run_campaign(out, seeds=3, client=client, batch_size=1, **TINY)
    saved = re.search(r"saved to '([^']+)'", str(err.value))
    assert saved, str(err.value)
    kept = pd.read_parquet(saved.group(1))
    stored = CampaignStore(out).load()
    assert len(kept) == 1 and len(stored) == 1 and set(kept["seed"]).isdisjoint(stored["seed"])
    assert not list((out / "parts").glob(".*.tmp")) and not (out / ".campaign.lock").exists()
    os.unlink(saved.group(1))
    monkeypatch.setattr(CampaignStore, "write_part", real)
    again = run_campaign(out, seeds=3, client=client, **TINY)  # the same call completes it
    assert len(again.runs) == 3


def test_a_store_write_failure_on_a_local_cluster_is_a_clean_stop(tmp_path, monkeypatch, capfd):
    """Status 2, the message naming the saved rows, no traceback on stderr (the workers' too: they
    write to the same file descriptor)."""
    real = CampaignStore.write_part
    calls = []

    def flaky(self, rows):
        calls.append(len(rows))
        if len(calls) > 1:
            raise OSError(30, "Read-only file system", str(self.parts))
        return real(self, rows)

    monkeypatch.setattr(CampaignStore, "write_part", flaky)
    out = tmp_path / "c"
    assert main(["campaign", "--out", str(out), "--method", "ln", "--seeds", "3", "--duration", "0.05",
                 "--workers", "1", "--batch-size", "1", "--no-progress"]) == 2
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Read-only file system" in err, err[-3000:]
    saved = re.search(r"saved to '([^']+)'", err)
    assert saved and len(pd.read_parquet(saved.group(1))) == 1
    os.unlink(saved.group(1))
    assert len(CampaignStore(out).load()) == 1


def test_the_store_is_checked_writable_before_computing(tmp_path):
    out = tmp_path / "c"
    out.mkdir()
    (out / "parts").write_text("a file where the parts directory goes")
    with pytest.raises(InputError, match="cannot create the campaign directory"):
        run_campaign(out, seeds=1, **TINY)


# -- very large requests, --out '' ---------------------------------------------------------------------


def test_very_large_requests_are_refused_up_front_naming_the_limit(capsys):
    start = time.monotonic()
    for seeds in ("0:1000000000", 10**9, range(10**9)):
        with pytest.raises(InputError, match="at most 1,000,000"):
            parse_seeds(seeds)
    with pytest.raises(InputError, match="at most 1,000,000"):  # the product of the plan
        run_campaign("never", seeds=MAX_RUNS // 2 + 1, families=["case1"], methods=["ln", "vjwln"])
    assert main(["campaign", "--seed-range", "0:1000000000", "--out", "never"]) == 2
    assert "1,000,000" in capsys.readouterr().err and not Path("never").exists()
    assert time.monotonic() - start < 5


def test_empty_out_is_refused_by_every_command(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for argv in (["campaign", "--out", "", "--seeds", "1"], ["reproduce", "--study", "table3", "--out", ""],
                 ["bench", "--out", ""]):
        assert main(argv) == 2, argv
        assert "--out" in capsys.readouterr().err
    with pytest.raises(InputError, match="non-empty path"):
        run_campaign("", seeds=1, **TINY)
    assert list(tmp_path.iterdir()) == []


# -- replays of files that are not run logs ------------------------------------------------------------


@pytest.fixture(scope="module")
def run_log(tmp_path_factory):
    robot = redres.paper_arm()
    task = redres.FramePositionTask(robot, "tool")
    circle = redres.QuinticCircle.through(task.value(Q0), 0.1, duration=1.0)
    log = redres.simulate(robot, task, circle, redres.make_resolver("ln"), Q0, duration=0.02)
    out = tmp_path_factory.mktemp("log")
    log.write_csv(out / "run.csv")
    write_record(out / "run.json", log.run)
    return out / "run.csv"


@pytest.mark.parametrize("change, needle", [
    (lambda r: r.pop("robot"), "'robot'"),
    (lambda r: r["robot"].pop("source"), "'robot'"),
    (lambda r: r.update(obstacles="a ball"), "'obstacles'"),
    (lambda r: r.update(limits={"lower": 3, "upper": []}), "limits.lower"),
])
def test_a_sidecar_without_its_fields_is_refused(run_log, tmp_path, change, needle, capsys):
    csv = tmp_path / "run.csv"
    shutil.copy(run_log, csv)
    record = json.loads(run_log.with_suffix(".json").read_text())
    change(record)
    csv.with_suffix(".json").write_text(json.dumps(record))
    with pytest.raises(InputError, match=re.escape(needle)):
        replay_csv(csv, tmp_path / "r.html")
    assert main(["replay", str(csv)]) == 2 and needle in capsys.readouterr().err
    assert not (tmp_path / "r.html").exists()


def test_a_study_table_is_not_a_run_log(tmp_path, capsys):
    table = tmp_path / "table3.csv"
    shutil.copy(ROOT / "reports" / "table3.csv", table)
    with pytest.raises(InputError, match="is not a run log") as err:
        replay_csv(table)
    assert ".json" not in str(err.value)  # no file the user never gave
    assert main(["replay", str(table)]) == 2 and "not a run log" in capsys.readouterr().err
    assert main(["replay", str(table), "--out", ""]) == 2


# -- reports of nothing, unknown verdicts --------------------------------------------------------------


def test_a_report_of_no_runs_writes_nothing(store, tmp_path):
    from redres_studies.campaign.report import write_report

    runs = CampaignStore(store).load()
    for bad, needle in ((runs.iloc[:0], "empty"), (runs.drop(columns=["status"]), "'status'"), ([], "DataFrame")):
        out = tmp_path / "report"
        with pytest.raises(InputError, match=needle):
            write_report(out, bad, {})
        assert not out.exists() or list(out.iterdir()) == []


def test_a_study_of_no_methods_is_refused():
    from redres.study import run_studies, run_study
    from redres_studies.paper import STUDIES

    with pytest.raises(InputError, match="no methods to run"):
        run_study(STUDIES["table3"], [])
    with pytest.raises(InputError, match="no methods to run"):
        run_studies([(STUDIES["table3"], None), (STUDIES["table4"], [])])


def test_a_missing_verdict_is_never_a_success():
    from redres_studies.campaign.stats import outcome, summarize

    runs = pd.DataFrame({
        "family": "f", "robot": "r", "seed": [0, 1, 2, 3], "method": "m",
        "status": ["completed", "completed", "completed", "invalid"],
        "satisfied": pd.Series([True, np.nan, None, False], dtype=object),
        "iae": 1.0, "max_violation": 0.0, "us_per_step_median": 1.0})
    assert list(outcome(runs)) == ["success", "unknown", "unknown", "invalid"]
    row = summarize(runs).iloc[0]
    assert row["n_success"] == 1 and row["success_rate"] == 1.0 and row["n_not_judged"] == 3
    assert row["failure_rate"] == 0.0


# -- degenerate robots, mismatched stacks --------------------------------------------------------------

_URDF = """<robot name="z"><link name="base"/><link name="l1"/><link name="l2"/>
 <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="{axis}"/>
  <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
 <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.5"/>
  <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint></robot>"""


def test_a_urdf_joint_with_a_zero_axis_is_refused(tmp_path):
    path = tmp_path / "z.urdf"
    path.write_text(_URDF.format(axis="0 0 0"))
    with pytest.raises(InputError, match="joint 'j1' has the axis"):
        redres.load_urdf(path)
    path.write_text(_URDF.format(axis="0 0 2"))  # not unit: Pinocchio normalizes it
    assert redres.load_urdf(path).n == 2


def test_a_task_on_a_frame_no_joint_moves_is_refused():
    robot = redres.paper_arm()
    for make in (lambda: redres.FramePositionTask(robot, "universe"),
                 lambda: redres.FrameOrientationTask(robot, "universe"),
                 lambda: redres.FramePoseTask(robot, "universe"),
                 lambda: redres.RelativePositionTask(robot, "tool", "tool")):
        with pytest.raises(InputError, match="no joint moves"):
            make()
    dual = redres.paper_dual_arm()
    redres.RelativePositionTask(dual, dual.frame_names[-2], dual.frame_names[-1])  # two tools: fine


def _pose_stack():
    robot = redres.paper_arm()
    pose = redres.FramePoseTask(robot, "tool")
    x0 = pose.value(Q0)
    ref = redres.pose_trajectory(redres.QuinticCircle.through(x0[:3], 0.1, duration=1.0),
                                 redres.HeldOrientation(x0[3:], duration=1.0))
    return robot, pose, ref, redres.HeldTrajectory(Q0, duration=1.0)


def test_a_stacked_trajectory_out_of_line_with_the_stack_is_refused():
    robot, pose, ref, held = _pose_stack()
    stack = redres.TaskStack([pose, redres.PostureTask(robot)])
    ok = redres.simulate(robot, stack, redres.StackedTrajectory([ref, held]), redres.make_resolver("ln"), Q0,
                         duration=0.01)
    assert ok.status == "completed"
    swapped = redres.StackedTrajectory([held, ref])  # 7 + 6 rows for 6 + 7: the same dimension
    with pytest.raises(InputError, match="do not line up with the stack's tasks"):
        redres.simulate(robot, stack, swapped, redres.make_resolver("ln"), Q0, duration=0.01)
    flipped = redres.StackedTrajectory([ref.parts[1], ref.parts[0]])  # orientation fed to position rows
    with pytest.raises(InputError, match="orientation.*feeds the task rows 0…2"):
        redres.simulate(robot, pose, flipped, redres.make_resolver("ln"), Q0, duration=0.01)


# -- parameters that construct but cannot run ----------------------------------------------------------

BAD_ADD = 'x=vjwln:{"kp": [1, 2]}'


def test_parameters_that_cannot_run_are_refused_before_any_row(tmp_path):
    out = tmp_path / "c"
    with pytest.raises(InputError, match="method 'x'.*cannot start.*kp must have shape"):
        run_campaign(out, seeds=3, add=[BAD_ADD], **TINY)  # no client: refused before Dask would start
    assert not out.exists()


def test_a_set_up_error_is_never_a_failure_of_the_method():
    from redres.study import MethodSpec, run_method
    from redres_studies.campaign.families import get_family

    fam = get_family("case1")
    log, status, message = run_method(lambda: fam.build(0, fam.robots[0])[0],
                                      MethodSpec("x", "vjwln", {"kp": [1, 2]}))
    assert log is None and status == "invalid" and "kp must have shape" in message


def test_a_crashing_step_is_not_run_by_the_set_up_check(monkeypatch):
    """The check builds and resets each method but takes no step (a crashing plugin stays in its worker)."""
    from redres import resolver as registry
    from redres.study import MethodSpec
    from redres_studies.campaign.families import get_family
    from redres_studies.campaign.setup import setup_error

    class Crasher(redres.RedundancyResolver):
        name = "test-setup-crasher"
        order = 2
        description = "its step must not run in the client"

        def step(self, s):
            raise AssertionError("a step was taken")

    monkeypatch.setattr(registry, "_registered", dict(registry._registered))  # registered for this test only
    redres.register(Crasher)
    fam = get_family("case1")
    inst, _ = fam.build(0, fam.robots[0])
    assert setup_error(MethodSpec("c", "test-setup-crasher"), inst) is None
    assert "kp" in setup_error(MethodSpec("x", "vjwln", {"kp": [1, 2]}), inst)


def test_positional_resolver_parameters_are_refused_naming_the_keywords(monkeypatch):
    from redres import resolver as registry

    with pytest.raises(InputError, match="parameters are keywords.*kp="):
        redres.make_resolver("vjwln", 0.1)

    class Picky(redres.RedundancyResolver):
        name = "test-picky"
        order = 2
        description = "its constructor raises a built-in exception"

        def __init__(self, gain: float = 1.0):
            self.gain = 1.0 / gain  # ZeroDivisionError for 0

        def step(self, s):  # pragma: no cover - never run
            raise AssertionError

    monkeypatch.setattr(registry, "_registered", dict(registry._registered))  # registered for this test only
    redres.register(Picky)
    with pytest.raises(InputError, match="refused the parameters.*ZeroDivisionError"):
        redres.make_resolver("test-picky", gain=0)


# -- an unreachable scheduler --------------------------------------------------------------------------


def test_an_unreachable_scheduler_fails_fast_and_writes_nothing(tmp_path):
    out = tmp_path / "c"
    start = time.monotonic()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        run_campaign(out, seeds=1, scheduler="tcp://127.0.0.1:1", **TINY)
    assert time.monotonic() - start < 15 and not out.exists()


# -- the CLI: status 2, one line, no traceback ---------------------------------------------------------


def test_cli_refusals_exit_2_without_a_traceback(tmp_path):
    for argv in (["campaign", "--add", BAD_ADD, "--method", "ln", "--seeds", "1", "--out", str(tmp_path / "a")],
                 ["campaign", "--scheduler", "tcp://127.0.0.1:1", "--seeds", "1", "--out", str(tmp_path / "b")]):
        done = subprocess.run([str(BIN / "redres"), *argv], capture_output=True, text=True, timeout=120,
                              cwd=tmp_path)
        assert done.returncode == 2, done.stderr[-2000:]
        assert "Traceback" not in done.stderr and "redres campaign: error:" in done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == []


# -- the kernels' compile ------------------------------------------------------------------------------


def test_after_the_warm_up_the_readme_api_example_compiles_nothing(capsys):
    from redres.warmup import compiled_signatures, kernel_dispatchers, warm_up

    assert main(["warm-up"]) == 0
    assert "kernels compiled or loaded" in capsys.readouterr().err
    done = warm_up()
    assert done["kernels"] == len(kernel_dispatchers()) >= 20 and done["compiled"] >= 15
    before = compiled_signatures()
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    example = readme.split("## Using the Python API", 1)[1].split("```python\n", 1)[1].split("```", 1)[0]
    exec(compile(example, "README example", "exec"), {})
    capsys.readouterr()
    assert compiled_signatures() == before  # no kernel compiled, or loaded, by the first API call
    quick = readme.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    assert "redres warm-up" in quick and "prints its time" in quick  # the README types no duration


def test_no_nan_or_inf_crosses_the_campaign_arguments():
    for bad in (math.nan, math.inf, -1.0, 0.0, "1", True):
        with pytest.raises(RedresError):
            run_campaign("never", seeds=1, duration=bad, **{k: v for k, v in TINY.items() if k != "duration"})
    assert not Path("never").exists()


def test_an_empty_replay_out_is_refused(run_log, capsys):
    before = sorted(run_log.parent.iterdir())
    assert main(["replay", str(run_log), "--out", ""]) == 2
    assert "--out ''" in capsys.readouterr().err
    assert sorted(run_log.parent.iterdir()) == before  # no RUN.html written beside the log
