"""The command line: plugin commands, arguments and output checked before any work,
exit statuses (0, 2, 130), and the full reproduction against the committed tables."""

import signal
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from redres import cli
from redres.cli import main

REPORTS = Path(__file__).resolve().parents[1] / "reports"


def _run(*args, **kwargs):
    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300, **kwargs)


@pytest.mark.parametrize("module", ["redres", "redres.cli"])
def test_python_dash_m_runs_the_command_line(module):
    out = _run("-m", module, "list")
    assert out.returncode == 0, out.stderr
    lines = {line.split()[0]: line for line in out.stdout.splitlines()}
    assert {"vjwln", "ln", "hqp"} <= set(lines)
    for name in ("ln", "dls", "gpm"):  # the methods with no guarantee say so
        assert "no guarantee" in lines[name]
    assert "enforces constraints" in lines["vjwln"]


def test_the_plugin_commands_are_in_the_help():
    out = _run("-m", "redres", "--help")
    assert out.returncode == 0 and "reproduce" in out.stdout and "bench" in out.stdout
    out = _run("-m", "redres", "reproduce", "--help")
    # from the study registry (argparse wraps the help: compare without the line breaks)
    assert "table3, table4, table5, case3, case3-dual, or all" in " ".join(out.stdout.split())


def _with_entry_points(monkeypatch, *extra):
    real = metadata.entry_points

    def entry_points(**kwargs):
        found = list(real(**kwargs))
        if kwargs.get("group") == cli.COMMAND_GROUP:
            found += list(extra)
        return found

    monkeypatch.setattr(cli.metadata, "entry_points", entry_points)


def test_a_broken_command_plugin_is_reported_and_the_others_work(monkeypatch, capsys, tmp_path):
    (tmp_path / "boom_plugin.py").write_text("def register(sub):\n    raise RuntimeError('bug in plugin')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    missing = metadata.EntryPoint("ghost", "no_such_module_xyz:register", cli.COMMAND_GROUP)
    raising = metadata.EntryPoint("boom", "boom_plugin:register", cli.COMMAND_GROUP)
    _with_entry_points(monkeypatch, missing, raising)
    assert main(["list"]) == 0
    err = capsys.readouterr().err
    assert "command plugin 'ghost'" in err and "ModuleNotFoundError" in err
    assert "command plugin 'boom'" in err and "RuntimeError: bug in plugin" in err and "Traceback" not in err
    parser, broken = cli.build_parser()
    assert len(broken) == 2 and "unavailable commands" in parser.format_help()


def test_a_command_plugin_adds_its_command(monkeypatch, capsys, tmp_path):
    plugin = tmp_path / "my_cli_plugin.py"
    plugin.write_text(
        "def register(sub):\n"
        "    p = sub.add_parser('hello')\n"
        "    p.add_argument('--n', type=int, default=1)\n"
        "    p.set_defaults(func=lambda args: print('hi' * args.n) or 0)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    _with_entry_points(monkeypatch, metadata.EntryPoint("hello", "my_cli_plugin:register", cli.COMMAND_GROUP))
    assert main(["hello", "--n", "2"]) == 0
    assert capsys.readouterr().out.strip() == "hihi"


def _refused(args, capsys, match):
    start = time.perf_counter()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert match in err, err
    assert "Traceback" not in err and "table3:" not in err  # refused before the first run
    return time.perf_counter() - start


def test_an_output_path_that_is_a_file_is_refused_before_computing(tmp_path, capsys):
    target = tmp_path / "a-file"
    target.write_text("keep me")
    _refused(["reproduce", "--study", "table3", "--method", "ln", "--out", str(target)], capsys,
             "is not a directory")
    _refused(["reproduce", "--study", "table3", "--out", str(target / "below")], capsys,
             "is not a writable directory")
    _refused(["bench", "--quick", "--out", str(target)], capsys, "is not a directory")
    assert target.read_text() == "keep me"


def test_an_output_directory_is_created(tmp_path):
    assert cli.output_directory(tmp_path / "a" / "b") == tmp_path / "a" / "b"
    assert (tmp_path / "a" / "b").is_dir()


@pytest.mark.parametrize("add, match", [
    (["nosuchmethod"], "'nosuchmethod' is not a known resolver"),
    (["x=vjwln:{bad json"], "must be a JSON object"),
    (["x=vjwln:[1, 2]"], "must be a JSON object"),
    (["x=vjwln:{\"alpha\": -0.5}"], "alpha"),
    (["x=vjwln:{\"nope\": 1}"], "no parameter(s) ['nope']"),
    (["x=vjwln:{\"alpha\": \"fast\"}"], "--add"),
    (["x=ln", "x=vjwln"], "method id 'x' given twice"),
    (["ln"], "method id 'ln' is already in table3"),
    (["=ln"], "expected [ID=]RESOLVER[:JSON]"),
])
def test_a_bad_add_is_refused_up_front(add, match, tmp_path, capsys):
    args = ["reproduce", "--study", "table3", "--out", str(tmp_path / "out")]
    for spec in add:
        args += ["--add", spec]
    _refused(args, capsys, match)
    assert not (tmp_path / "out").exists()  # not even the output directory was made


@pytest.mark.parametrize("args, match", [
    (["--study", "table9"], "'table9' is not a known study"),
    (["--method", "nosuch"], "'nosuch' is not a known method"),
    (["--workers", "0"], "--workers must be at least 1"),
    (["--jobs", "0"], "--workers must be at least 1"),
    (["--jobs", "1", "--workers", "2"], "--jobs is an alias of --workers"),
])
def test_bad_arguments_are_refused_up_front(args, match, tmp_path, capsys):
    _refused(["reproduce", *args, "--out", str(tmp_path)], capsys, match)


def test_jobs_is_an_alias_of_workers_that_says_so(tmp_path, capsys):
    assert main(["reproduce", "--study", "table3", "--method", "ln", "--no-replays", "--jobs", "1",
                 "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "--jobs is an alias of --workers" in err and "table3: ln" in err
    assert (tmp_path / "runs" / "table3" / "ln.parquet").is_file()


def _interrupt(args, tmp_path, wait_for):
    """Start ``python -m redres ARGS``, SIGINT it once ``wait_for`` shows on stderr."""
    # a shell's background job inherits SIGINT ignored; give the child the default, as a terminal would
    proc = subprocess.Popen([sys.executable, "-m", "redres", *args, "--out", str(tmp_path)],
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if wait_for in line:
            break
    else:
        pytest.fail(f"the command ended before {wait_for!r}: {''.join(seen)}")
    proc.send_signal(signal.SIGINT)
    start = time.perf_counter()
    rest = proc.stderr.read()
    code = proc.wait(timeout=60)
    return code, rest, time.perf_counter() - start


def test_sigint_ends_with_130_and_one_line(tmp_path):
    code, rest, _ = _interrupt(["reproduce", "--study", "table3", "--method", "ln", "vjwln", "hqp-task-first",
                                "--workers", "1"], tmp_path, "table3: ln")
    assert code == 130
    assert rest.strip().splitlines() == ["redres: interrupted"]
    assert not (tmp_path / "table3.csv").exists()
    assert not list(tmp_path.rglob("*.tmp"))


def test_sigint_stops_the_worker_processes_too(tmp_path):
    code, rest, waited = _interrupt(["reproduce", "--study", "all", "--method", "ln", "vjwln", "--workers", "2"],
                                    tmp_path, ": ln")
    assert code == 130 and "Traceback" not in rest and rest.strip().endswith("redres: interrupted")
    assert waited < 20  # the pool is terminated, not waited for


# ------------------------------------------------ the full reproduction, once per session
@pytest.mark.parametrize("table", ["table3", "table4", "table5"])
def test_the_reproduction_matches_the_committed_tables(reproduced, table):
    ours = pd.read_csv(reproduced / f"{table}.csv").set_index("method")
    committed = pd.read_csv(REPORTS / f"{table}.csv").set_index("method")
    assert list(ours.index) == list(committed.index)
    assert list(ours.columns) == list(committed.columns)  # paper_iae, paper_satisfied included
    for method in committed.index:
        assert ours.loc[method, "status"] == committed.loc[method, "status"], method
        assert ours.loc[method, "satisfied"] == committed.loc[method, "satisfied"], method
        want, got = committed.loc[method, "iae"], ours.loc[method, "iae"]
        if np.isnan(want):
            assert np.isnan(got), method
        else:
            assert got == pytest.approx(want, rel=0.01), method
    pd.testing.assert_series_equal(ours["paper_iae"], committed["paper_iae"])
    pd.testing.assert_series_equal(ours["paper_satisfied"], committed["paper_satisfied"])


def test_the_reproduction_writes_every_documented_file(reproduced):
    for table in ("table3", "table4", "table5"):
        for suffix in (".csv", ".md", ".tex", ".json", ".timing.csv", "_error.png"):
            path = reproduced / (f"figures/{table}{suffix}" if suffix.endswith("png") else f"{table}{suffix}")
            assert path.stat().st_size > 0, path
    assert (reproduced / "figures" / "table5_vjwln_paths.png").exists()
    for study in ("case3", "case3-dual"):  # ours, with the nearest distance
        assert "min_distance" in pd.read_csv(reproduced / f"{study}.csv").columns
        assert (reproduced / "figures" / f"{study}_distance.png").stat().st_size > 0
    assert not list(reproduced.rglob("*.tmp"))
    report = (reproduced / "REPRODUCTION.md").read_text(encoding="utf-8")
    assert "NOTES.md" not in report
    for section in ("## Choices where the paper is silent", "## The paper's notation, corrected",
                    "### How each method meets the constraints", "## Case III (ours, not in the paper)"):
        assert section in report
    assert "`pink-quadprog` (`pink` with solver = 'quadprog')" in report  # generated from the study
    assert "It refuses the constraints of table4" in report  # gwln's velocity limits, from the results
