import numpy as np
import pytest

from redres_studies import paper


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def table3_logs():
    """ln and vjwln on Table 3's scenario (shared: each run takes about a second)."""
    from redres.study import run_study

    result = run_study(paper.STUDIES["table3"], ["ln", "vjwln"])
    return result


@pytest.fixture(scope="session")
def reproduced(tmp_path_factory):
    """``redres reproduce --study all`` once per test session: its output directory.

    The command runs as a user runs it (default --workers); tests that need the
    full set of tables, figures or the report read them from here.
    """
    from redres.cli import main

    out = tmp_path_factory.mktemp("reproduce-all")
    assert main(["reproduce", "--study", "all", "--out", str(out)]) == 0
    return out
