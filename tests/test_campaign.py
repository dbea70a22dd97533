"""Campaigns on Dask: same numbers on 1 and 2 workers and on a hand-started cluster,
resume after SIGINT and SIGKILL, a crashing plugin, --save-runs, the README example.

Every campaign here is tiny (runs of 0.2 s of simulated time); the costly part
is starting Dask, so one 2-worker local cluster serves several tests.
"""

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import redres
from redres.errors import ClusterError
from redres.metrics import iae
from redres.resolver import RedundancyResolver
from redres.run_files import read_run_log, stored_as
from redres.study import run_method
from redres_studies.campaign import TIMING_COLUMNS, dask_client, run_campaign, runner
from redres_studies.campaign.families import get_family
from redres_studies.campaign.methods import catalogue
from redres_studies.campaign.store import KEY, CampaignStore

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
METHODS = ["ln", "vjwln", "sns"]
SEEDS = 8
DURATION = 0.2  # [s] of each scenario simulated


def values(frame: pd.DataFrame) -> pd.DataFrame:
    """Every non-timing column but ``code_hash`` (provenance: it moves with any edit of the sources)."""
    return frame.drop(columns=[c for c in (*TIMING_COLUMNS, "code_hash") if c in frame.columns])


@pytest.fixture(scope="module")
def client2():
    with dask_client(workers=2) as client:
        yield client


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The campaign on a one-worker local cluster, with the run logs saved."""
    out = tmp_path_factory.mktemp("one-worker")
    result = run_campaign(out, families=["case1"], seeds=SEEDS, methods=METHODS, duration=DURATION,
                          workers=1, save_runs=True)
    return result


def test_reference_campaign_is_complete(reference):
    runs = reference.runs
    assert reference.computed == SEEDS * len(METHODS) and reference.skipped == 0
    assert len(runs) == SEEDS * len(METHODS) and not runs.duplicated(list(KEY)).any()
    assert set(runs["status"]) == {"completed"}
    assert runs["n_steps"].eq(200).all() and runs["sim_duration"].eq(DURATION).all()
    for column in ("family", "robot", "seed", "method", "resolver", "params", "status", "iae", "max_error",
                   "satisfied", "max_violation", "time_violated", "n_violated_rows", "violated_rows",
                   "sigma_min", "min_sigma",
                   "min_task_scale", "us_per_step_median", "error", "radius", "duration", "q0"):
        assert column in runs.columns, column
    assert runs.loc[runs["method"] == "sns", "min_task_scale"].notna().all()
    out = reference.out
    for name in ("summary.csv", "summary.md", "summary.tex", "paired.csv", "unsolved.csv", "CAMPAIGN.md",
                 "figures/success_rate.png", "figures/iae.png", "figures/max_violation.png"):
        assert (out / name).stat().st_size > 0, name
    summary = pd.read_csv(out / "summary.csv")
    assert summary["n"].tolist() == [SEEDS] * len(METHODS)
    text = (out / "CAMPAIGN.md").read_text()
    assert "0–7" in text and "U(0.05, 0.3) m" in text and "CPU" in text
    assert re.search(r"completed: local cluster \(1 workers\): 24 runs computed, 0 already there, [0-9.]+ s, "
                     r"code `([0-9a-f]{40}(\+dirty:[0-9a-f]{16})?|sources:[0-9a-f]{16})`", text)
    assert "Success tolerance: 1e-09 in every unit" in text and "All 24 rows come from one code version" in text
    assert runs["success_tolerance"].eq("1e-09").all() and runs["code_hash"].nunique() == 1
    assert runs["fragile"].dtype == bool and not runs["fragile"].any()


def test_two_workers_give_the_same_values(reference, client2, tmp_path):
    result = run_campaign(tmp_path, families=["case1"], seeds=SEEDS, methods=METHODS, duration=DURATION,
                          client=client2, batch_size=2, report=False)
    pd.testing.assert_frame_equal(values(result.runs), values(reference.runs))


def test_plant_exact_gives_the_rows_of_a_campaign_without_plant(reference, client2, tmp_path):
    result = run_campaign(tmp_path, families=["case1"], seeds=SEEDS, methods=METHODS, duration=DURATION,
                          client=client2, plants=["exact"], report=False)
    pd.testing.assert_frame_equal(values(result.runs), values(reference.runs))
    for column in ("iae", "max_violation", "min_sigma", "max_error"):
        assert np.array_equal(result.runs[column], reference.runs[column], equal_nan=True)
    assert set(result.runs["plant"]) == {"exact"} and set(result.runs["plant_params"]) == {"{}"}


def test_two_plants_are_compared_seed_by_seed(reference, client2, tmp_path):
    sensed = 'sensed:{"noise_q": 0.002, "noise_dq": 0.02, "delay": 5}'
    result = run_campaign(tmp_path, families=["case1"], seeds=4, methods=["ln", "vjwln"], duration=DURATION,
                          client=client2, plants=["exact", sensed])
    runs = result.runs
    assert len(runs) == 16 and sorted(set(runs["plant"])) == ["exact", "sensed"]
    exact = runs[runs["plant"] == "exact"].reset_index(drop=True)
    same = reference.runs[reference.runs["seed"].lt(4) & reference.runs["method"].isin(["ln", "vjwln"])]
    pd.testing.assert_frame_equal(values(exact), values(same).reset_index(drop=True))
    noisy = runs[runs["plant"] == "sensed"]
    assert set(noisy["plant_params"]) == {'{"delay": 5, "noise_dq": 0.02, "noise_q": 0.002}'}
    assert not np.array_equal(noisy["iae"].to_numpy(), exact["iae"].to_numpy())
    plants = pd.read_csv(tmp_path / "plants.csv")
    assert plants["method"].tolist() == ["ln", "vjwln"] and plants["n_pairs"].eq(4).all()
    assert (plants[["kept_a_lost_b", "kept_b_lost_a", "both", "neither"]].sum(axis=1) == 4).all()
    text = (tmp_path / "CAMPAIGN.md").read_text(encoding="utf-8")
    label = "sensed(delay=5, noise_dq=0.02, noise_q=0.002)"
    assert "## Plants" in text and "### Ranking under each plant" in text and f"vjwln @ {label}" in text
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert summary["method"].tolist() == ["ln @ exact", "vjwln @ exact", f"ln @ {label}", f"vjwln @ {label}"]


def test_saved_run_logs_match_an_in_process_run(reference):
    key = ("case1", "paper-arm", 3, "vjwln", "exact", "{}")
    path = reference.out / "runs" / "case1" / "paper-arm" / "3" / "vjwln.parquet"
    saved = read_run_log(path).frame
    inst, _ = get_family("case1").build(3)
    inst.duration = DURATION
    log, status, _ = run_method(lambda: inst, catalogue()["vjwln"])
    here = log.to_frame(timing=False)
    assert list(saved.columns) == list(here.columns)
    np.testing.assert_array_equal(saved[["t", "q1", "dq7"]], here[["t", "q1", "dq7"]])  # the state: exact
    np.testing.assert_array_equal(saved.to_numpy(), stored_as(here).to_numpy())  # the rest: float32
    row = reference.runs.set_index(list(KEY)).loc[key]
    assert row["iae"] == iae(log)  # the worker's number is this process' number


def test_a_hand_started_scheduler_gives_the_same_values(reference, tmp_path):
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    sched_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", "0",
                               "--no-dashboard", "--scheduler-file", str(sched_file)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = re.search(r'"address": "([^"]+)"', sched_file.read_text()).group(1)
        procs.append(subprocess.Popen([str(BIN / "dask"), "worker", address, "--nthreads", "1",
                                       "--nworkers", "1", "--no-dashboard"],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        from distributed import Client

        with Client(address, timeout=60) as c:
            c.wait_for_workers(1, timeout=60)
        result = run_campaign(tmp_path / "out", families=["case1"], seeds=SEEDS, methods=METHODS,
                              duration=DURATION, scheduler=address, report=False)
    finally:
        for proc in reversed(procs):
            proc.terminate()
        for proc in procs:
            proc.wait(timeout=30)
    pd.testing.assert_frame_equal(values(result.runs), values(reference.runs))


#: Seconds simulated per run of the interrupted campaign: long enough that its
#: 24 runs do not all end around the 3rd row's poll (with 1 s runs and the
#: faster steps, the campaign sometimes ended before the interrupt reached it).
RESUME_DURATION = 4.0


def _cli(out: Path) -> list[str]:
    return [str(BIN / "redres"), "campaign", "--family", "case1", "--seeds", str(SEEDS), "--method", *METHODS,
            "--duration", str(RESUME_DURATION), "--workers", "2", "--batch-size", "1", "--no-progress",
            "--out", str(out)]


def _rows_on_disk(out: Path) -> int:
    """Rows the running campaign has stored (a read from another process, safe while it consolidates)."""
    return len(CampaignStore(out).load())


def _kill_after_rows(out: Path, sig: int, rows: int) -> int:
    """Start the CLI campaign, send ``sig`` once ``rows`` more runs are on disk; its exit code.

    SIGINT goes to the whole process group, as Ctrl-C in a terminal does (the
    workers too); SIGKILL to the client process only, as an out-of-memory kill.
    """
    parts = out / "parts"
    before = len(CampaignStore(out).load()) if (out / "campaign.json").exists() else 0
    proc = subprocess.Popen(_cli(out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and proc.poll() is None:
            if parts.exists() and _rows_on_disk(out) >= before + rows:
                break
            time.sleep(0.25)
        assert proc.poll() is None, "the campaign ended before it could be interrupted"
        if sig == signal.SIGINT:
            os.killpg(proc.pid, sig)
        else:
            proc.send_signal(sig)
        proc.wait(timeout=60)
        if sig == signal.SIGINT:  # a clean stop: no traceback, the workers' logs included
            err = proc.stderr.read().decode(errors="replace") if proc.stderr else ""
            assert "Traceback" not in err, err[-3000:]
        return proc.returncode
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        try:  # a SIGKILLed client leaves its worker processes to notice alone: end them now
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _no_half_files(out: Path) -> None:
    assert not [p for p in out.rglob("*.tmp")], "a temporary file was left behind"


def test_resume_after_sigint_and_sigkill(client2, tmp_path):
    out = tmp_path / "killed"
    total = SEEDS * len(METHODS)
    assert _kill_after_rows(out, signal.SIGINT, 3) == 130
    first = CampaignStore(out).load()
    assert 3 <= len(first) < total and not first.duplicated(list(KEY)).any()
    assert (out / "runs.parquet").exists()  # consolidated on the interrupt
    assert _kill_after_rows(out, signal.SIGKILL, 3) == -signal.SIGKILL
    second = CampaignStore(out).load()
    assert len(second) >= len(first) + 3 and not second.duplicated(list(KEY)).any()
    # the rows of the first session are untouched, timings included (not recomputed)
    pd.testing.assert_frame_equal(second.merge(first[list(KEY)]).reset_index(drop=True),
                                  first.reset_index(drop=True), check_like=True)
    result = run_campaign(out, families=["case1"], seeds=SEEDS, methods=METHODS, duration=RESUME_DURATION,
                          client=client2, report=False)
    assert result.computed == total - len(second) and result.skipped == len(second)
    final = result.runs
    assert len(final) == total and not final.duplicated(list(KEY)).any()
    assert set(final["status"]) == {"completed"}  # no run was recorded as a crash of the interrupt
    pd.testing.assert_frame_equal(final.merge(second[list(KEY)]).reset_index(drop=True),
                                  second.reset_index(drop=True), check_like=True)
    assert not list((out / "parts").glob("*")) and not (out / ".campaign.lock").exists()
    _no_half_files(out)
    again = run_campaign(out, families=["case1"], seeds=SEEDS, methods=METHODS, duration=RESUME_DURATION,
                         client=client2, report=False)
    assert again.computed == 0
    # every session is kept, in order, each with its code: interrupted, killed (left "running"), completed
    sessions = json.loads((out / "campaign.json").read_text())["sessions"]
    assert [x["status"] for x in sessions] == ["interrupted", "running", "completed", "completed"]
    assert all(x["code_hash"] and x["versions"]["numpy"] and x["blas"] for x in sessions)
    assert sessions[0]["computed"] == len(first) and sessions[0]["argv"][1] == "campaign"
    assert sessions[2]["computed"] == total - len(second) and sessions[3]["computed"] == 0


def test_a_cluster_left_without_workers_is_an_error_not_a_hang(tmp_path, monkeypatch):
    """Workers retired for good (no nanny brings them back): ClusterError after the grace time."""
    monkeypatch.setattr(runner, "NO_WORKER_GRACE", 1.0)
    with dask_client(workers=1) as client:
        client.retire_workers(close_workers=True, remove=True)
        deadline = time.monotonic() + 30
        while client.nthreads() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not client.nthreads()
        start = time.monotonic()
        with pytest.raises(ClusterError, match="run the same command again"):
            run_campaign(tmp_path, families=["case1"], seeds=1, methods=["ln"], duration=DURATION,
                         client=client, report=False)
        assert time.monotonic() - start < 20


class CrashingResolver(RedundancyResolver):
    """A plugin whose step kills its process (as a segfault in an extension would)."""

    name = "test-crasher"
    order = 2
    description = "kills its worker process"

    def step(self, s):  # pragma: no cover - runs in a worker that dies
        os._exit(13)


class RaisingResolver(RedundancyResolver):
    name = "test-raiser"
    order = 2
    description = "a plugin bug"

    def step(self, s):
        raise KeyError("missing")


def test_a_crashing_plugin_is_an_error_row_and_the_campaign_goes_on(client2, tmp_path, monkeypatch):
    from redres import resolver as registry

    # registered for this test only: later tests list the registered methods (capabilities, help)
    monkeypatch.setattr(registry, "_registered", dict(registry._registered))
    redres.register(CrashingResolver)
    redres.register(RaisingResolver)
    result = run_campaign(tmp_path, families=["case1"], seeds=2, methods=["ln", "test-crasher", "test-raiser"],
                          duration=DURATION, client=client2, batch_size=6, report=True)
    runs = result.runs.set_index(["seed", "method"])
    for seed in (0, 1):
        assert runs.loc[(seed, "ln"), "status"] == "completed"
        crash = runs.loc[(seed, "test-crasher")]
        assert crash["status"] == "error" and "worker process died" in crash["error"]
        raised = runs.loc[(seed, "test-raiser")]
        assert raised["status"] == "error" and "KeyError" in raised["error"] and "missing" in raised["error"]
    summary = result.summary.set_index("method")
    assert summary.loc["test-crasher", "failure_rate"] == 1.0


def test_unsupported_is_a_row_with_its_message(client2, tmp_path):
    result = run_campaign(tmp_path, families=["dual-arm"], seeds=1, methods=["sns", "ln"], duration=0.05,
                          client=client2, report=False)
    sns = result.runs.set_index("method").loc["sns"]
    assert sns["status"] == "unsupported" and "sphere" in sns["error"].lower()


def test_cli_rejects_bad_input_before_starting_dask(tmp_path, capsys, monkeypatch):
    from redres.cli import main

    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("x")
    for argv, needle in ((["--family", "nope"], "scenario family"), (["--seeds", "0"], "seeds"),
                         (["--out", str(tmp_path / "file")], "is a file"),
                         (["--duration", "-1"], "duration"), (["--scheduler", "nowhere"], "tcp://"),
                         (["--method", "ln", "--add", "ln"], "twice")):
        assert main(["campaign", *argv]) == 2
        assert needle in capsys.readouterr().err
    assert not (tmp_path / "campaign").exists()


def test_readme_campaign_example_runs(tmp_path):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Campaigns", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```py\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1
    script = tmp_path / "example.py"
    script.write_text(blocks[0], encoding="utf-8")
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True,
                          timeout=180, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert "small-circles" in done.stdout
    runs = pd.read_parquet(tmp_path / "my-campaign" / "runs.parquet")
    assert len(runs) == 8 and set(runs["note"]) == {"small"}


def test_throughput_measurement_runs():
    """The benchmark's hook (the 1 vs 2 worker speed-up is measured there, not timed here)."""
    from redres_studies.campaign.throughput import measure_throughput

    frame = measure_throughput(workers=(1,), seeds=2, methods=("ln",), duration=0.05)
    row = frame.iloc[0]
    assert (row["workers"], row["runs"], row["speedup"]) == (1, 2, 1.0)
    assert row["wall_s"] > 0 and 0 < row["compute_s"] and 0 <= row["overhead"] < 1
    assert 0 < row["loop_s"] < row["compute_s"] and row["wall_per_loop"] == row["wall_s"] / row["loop_s"]
