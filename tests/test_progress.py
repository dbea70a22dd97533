"""``redres reproduce`` shows its progress the way ``redres campaign`` does: one shared bar (studies/progress.py)."""

from __future__ import annotations

import re
import sys

from redres.cli import main
from redres_studies.progress import progress_bar


def test_the_bar_counts_runs_and_estimates_the_time_left(capsys):
    bar = progress_bar(4, "campaign")
    bar.update(1)
    bar.write("a line above the bar", file=sys.stderr)
    bar.update(3)
    bar.close()
    err = capsys.readouterr().err
    assert "a line above the bar" in err
    assert re.search(r"campaign: 100%.*4/4 \[[0-9:]+<[0-9:]+", err)  # done/total [elapsed<left]
    silent = progress_bar(2, "x", enabled=False)
    silent.update(2)
    silent.close()
    assert capsys.readouterr().err == ""


def test_reproduce_shows_a_bar_of_its_runs_on_a_terminal(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    assert main(["reproduce", "--study", "table3", "--method", "ln", "--no-replays", "--workers", "1",
                 "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "table3: ln" in err and re.search(r"reproduce: 100%.*1/1 \[", err)
    assert (tmp_path / "index.html").is_file()


def test_reproduce_prints_only_its_lines_into_a_pipe(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert main(["reproduce", "--study", "table3", "--method", "ln", "--no-replays", "--workers", "1",
                 "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "table3: ln" in err and "reproduce:" not in err
