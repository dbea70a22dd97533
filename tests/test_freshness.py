"""Report freshness: a stamp lists the computing sources; a change to one makes the report stale (on a copy)."""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from redres.errors import InputError
from redres_studies.freshness import check_freshness, loaded_sources, rows_current, write_stamp

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ["redres/metrics.py", "studies/campaign/stats.py"]


@pytest.fixture
def copy(tmp_path):
    """A copy of the checkout's sources (a git repository of its own) with one report."""
    root = tmp_path / "repo"
    for folder in ("redres", "baselines", "studies"):
        shutil.copytree(ROOT / folder, root / folder, ignore=shutil.ignore_patterns("__pycache__"))
    (root / "reports").mkdir()
    (root / "reports" / "table.md").write_text("# a report\n")
    git = ["git", "-C", str(root), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "-A"], check=True)
    subprocess.run([*git, "commit", "-qm", "copy"], check=True)
    commit = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    return root, commit


def _touch(path: Path) -> None:
    path.write_text(path.read_text() + "\n# changed\n")


def test_a_change_to_a_computing_module_makes_its_report_stale(copy):
    root, commit = copy
    reports = root / "reports"
    write_stamp(reports, "demo", ["table.md"], sources=SOURCES, root=root, rows_code=[commit])
    (results,), unstamped = check_freshness(reports, root)
    assert results.fresh and results.files == ["table.md"] and unstamped == []
    _touch(root / "redres" / "figures.py")  # not a computing source of this report
    (results,), _ = check_freshness(reports, root)
    assert results.changed == [] and results.rows  # ... but its rows' commit no longer matches the sources
    subprocess.run(["git", "-C", str(root), "checkout", "-q", "--", "redres/figures.py"], check=True)
    _touch(root / "redres" / "metrics.py")
    (results,), _ = check_freshness(reports, root)
    assert not results.fresh and results.changed == ["redres/metrics.py"]
    (root / "reports" / "other.csv").write_text("a\n1\n")
    _, unstamped = check_freshness(reports, root)
    assert unstamped == ["other.csv"]


def test_the_command_lists_the_stale_report(copy):
    root, _ = copy
    reports = root / "reports"
    write_stamp(reports, "demo", ["table.md"], sources=SOURCES, root=root)
    cmd = [sys.executable, "-m", "redres", "freshness", "--reports", str(reports), "--root", str(root), "--check"]
    fresh = subprocess.run(cmd, capture_output=True, text=True)
    assert fresh.returncode == 0 and fresh.stdout.startswith("fresh  demo.stamp.json"), fresh.stderr
    _touch(root / "studies" / "campaign" / "stats.py")
    stale = subprocess.run(cmd, capture_output=True, text=True)
    assert stale.returncode == 1
    assert "STALE  demo.stamp.json" in stale.stdout and "source changed: studies/campaign/stats.py" in stale.stdout


def test_stamps_default_to_the_loaded_sources_and_refuse_unknown_ones(tmp_path):
    import redres.metrics  # noqa: F401

    assert "redres/metrics.py" in loaded_sources()
    path = write_stamp(tmp_path, "here", [])
    assert "redres/metrics.py" in json.loads(path.read_text())["sources"]
    with pytest.raises(InputError, match="no source file 'redres/nothing.py'"):
        write_stamp(tmp_path, "bad", [], sources=["redres/nothing.py"])
    with pytest.raises(InputError, match="not a directory"):
        check_freshness(tmp_path / "missing")


def test_only_the_reports_that_measure_speed_list_the_benchmark_in_their_stamps(tmp_path):
    import redres.metrics  # noqa: F401
    import redres_studies.bench.paired  # noqa: F401  (the CLI imports it in every process)
    from redres_studies.freshness import MEASURES_SPEED, OUTSIDE_ROWS

    assert "studies/bench/paired.py" in loaded_sources()
    listed = {kind: json.loads(write_stamp(tmp_path, kind, []).read_text())["sources"]
              for kind in ("campaign", "agreement", *MEASURES_SPEED)}
    assert MEASURES_SPEED == {"bench", "robustness"}
    for kind, sources in listed.items():
        has_bench = any(s.startswith(OUTSIDE_ROWS) for s in sources)
        assert has_bench == (kind in MEASURES_SPEED), kind
        assert "redres/metrics.py" in sources


def test_a_change_to_a_render_only_source_leaves_the_rows_fresh(copy):
    from redres_studies.freshness import RENDER_ONLY

    root, commit = copy
    reports = root / "reports"
    write_stamp(reports, "demo", ["table.md"], sources=["studies/campaign/page.py"], root=root, rows_code=[commit])
    _touch(root / "studies" / "campaign" / "page.py")
    (results,), _ = check_freshness(reports, root)
    assert "studies/campaign/page.py" in RENDER_ONLY
    assert results.rows == [] and results.changed == ["studies/campaign/page.py"]  # re-render, no re-run
    _touch(root / "studies" / "campaign" / "worker.py")
    (results,), _ = check_freshness(reports, root)
    assert results.rows and "studies/campaign/worker.py" in results.rows[0]



def test_rows_of_another_commit_are_current_when_only_render_only_sources_changed(copy):
    root, commit = copy
    assert rows_current(commit, root)
    _touch(root / "studies" / "campaign" / "report_sections.py")  # renders reports only
    assert rows_current(commit, root)
    _touch(root / "redres" / "loop.py")  # computes rows
    assert not rows_current(commit, root)
    assert not rows_current("0" * 40, root) and not rows_current("", root)  # unknown, unrecorded


def test_the_code_section_tells_rows_of_the_same_computation_from_stale_ones(monkeypatch):
    import pandas as pd

    from redres_studies.campaign import report_sections

    runs = pd.DataFrame({"code_hash": ["c1"] * 3 + ["c2"] * 2 + ["now"]})
    monkeypatch.setattr(report_sections, "rows_current", lambda code: code == "c1")
    text = "\n".join(report_sections.code_lines(runs, [], "now"))
    assert "3 of 6 rows come from `c1`, whose sources that compute rows are this code's" in text
    assert "2 of 6 rows come from other (or unrecorded) code" in text
    monkeypatch.setattr(report_sections, "rows_current", lambda code: True)
    text = "\n".join(report_sections.code_lines(runs, [], "now"))
    assert "5 of 6 rows come from `c1`, `c2`" in text and "--recompute-stale" not in text
    text = "\n".join(report_sections.code_lines(runs[runs.code_hash == "now"], [], "now"))
    assert "every row comes from it." in text

TRACE_BATCH = r"""
import json, sys
from pathlib import Path
from redres.resolver import get_resolver_class
from redres_studies.campaign.families import get_family
from redres_studies.campaign.methods import catalogue
from redres_studies.campaign.worker import CampaignContext, run_batch
from redres_studies.provenance import source_files

families = [get_family(name) for name in sys.argv[1].split()]
specs = catalogue()
ctx = CampaignContext(families={f.name: f for f in families}, methods=specs,
                      classes={s.resolver: get_resolver_class(s.resolver) for s in specs.values()},
                      duration=0.05, fragile_seeds=1)
keys = [(f.name, f.robots[0], 0, m, "exact", "{}") for f in families for m in specs]
by_file = {str(path.resolve()): key for key, path in source_files().items()}
ran = set()

def profile(frame, event, arg):
    if event == "call":
        name = by_file.get(frame.f_code.co_filename)
        if name:
            ran.add(name)

sys.setprofile(profile)
rows = run_batch(keys, ctx)["rows"]
sys.setprofile(None)
print(json.dumps({"rows": len(rows), "statuses": sorted({r["status"] for r in rows}), "ran": sorted(ran)}))
"""


def test_no_render_only_source_runs_while_a_worker_computes_rows():
    """Every family of the committed campaigns and every method: the functions that ran, traced."""
    from redres_studies.campaign.methods import catalogue
    from redres_studies.freshness import OUTSIDE_ROWS, RENDER_ONLY

    families = "case1 case1-fast case1-vel dual-arm urdf urdf-deploy"
    done = subprocess.run([sys.executable, "-c", TRACE_BATCH, families], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["rows"] == 6 * len(catalogue()) and report["statuses"] != ["error"], report
    assert "redres/simulate.py" in report["ran"] or "redres/loop.py" in report["ran"], report["ran"]
    assert set(report["ran"]) & RENDER_ONLY == set()
    assert [f for f in report["ran"] if f.startswith(OUTSIDE_ROWS)] == []


def test_a_stamp_lists_its_files_relative_to_itself_however_the_writer_names_them(tmp_path, monkeypatch):
    reports = tmp_path / "reports"
    (reports / "figures").mkdir(parents=True)
    for name in ("table.md", "figures/plot.png", "other.csv"):
        (reports / name).write_text("x\n")
    monkeypatch.chdir(tmp_path)
    stamp = write_stamp(Path("reports"), "demo", [Path("reports") / "table.md", reports / "figures" / "plot.png",
                                                  "other.csv"], sources=SOURCES, root=ROOT)
    assert json.loads(stamp.read_text())["files"] == ["figures/plot.png", "other.csv", "table.md"]
    (result,), unstamped = check_freshness(Path("reports"), ROOT)
    assert unstamped == [] and result.files == ["figures/plot.png", "other.csv", "table.md"]


def test_a_tunes_store_is_not_a_report_but_a_lone_table_is(tmp_path):
    reports = tmp_path / "reports"
    (reports / "tune" / "runs").mkdir(parents=True)
    for name in ("tune.json", "params.json", "trials.parquet"):
        (reports / "tune" / name).write_text("x")
    (reports / "other").mkdir()
    (reports / "other" / "tune.json").write_text("x")  # no trial runs beside it: not a tune's store
    (reports / "other" / "trials.parquet").write_text("x")
    _, unstamped = check_freshness(reports)
    assert unstamped == ["other/trials.parquet"]
