"""The success tolerance policy: one table, parsed and refused clearly, used by every verdict."""

import numpy as np
import pytest

from redres.errors import InputError
from redres.metrics import SATISFIED_TOL, campaign_metrics, run_metrics, violated_rows
from redres.simulate import SimulationLog
from redres.tolerance import DEFAULT_TOLERANCE, SUCCESS_TOLERANCE, TOLERANCE_SWEEP, TolerancePolicy, parse_tolerance


def _log(margins, families, names=None) -> SimulationLog:
    margins = np.asarray(margins, dtype=float)
    k, r = margins.shape
    q = np.zeros((k, 2))
    return SimulationLog(t=np.arange(k) * 1e-3, q=q, dq=q.copy(), ddq=q.copy(), x=np.zeros((k, 3)),
                         x_d=np.zeros((k, 3)), margins=margins, c=np.zeros_like(margins),
                         tau=np.zeros_like(margins), step_time=np.full(k, 2e-5),
                         constraint_names=names or [f"row{i}" for i in range(r)], constraint_families=families,
                         settings={"dt": 1e-3}, status="completed")


def test_defaults_keep_the_committed_meaning():
    assert DEFAULT_TOLERANCE == SATISFIED_TOL == 1e-9
    assert SUCCESS_TOLERANCE.of("position") == SUCCESS_TOLERANCE.of("a-plugin-family") == 1e-9
    assert SUCCESS_TOLERANCE.label() == "1e-09" and "every unit" in SUCCESS_TOLERANCE.describe()
    assert TOLERANCE_SWEEP[0] == 1e-9 and TOLERANCE_SWEEP[-1] == 1e-2


@pytest.mark.parametrize("text,expected", [
    (None, TolerancePolicy()),
    ("1e-6", TolerancePolicy(1e-6)),
    (1e-4, TolerancePolicy(1e-4)),
    ("position=1e-6,task-space=1e-4", TolerancePolicy(1e-9, {"position": 1e-6, "task-space": 1e-4})),
    ("default=0,velocity=2e-3", TolerancePolicy(0.0, {"velocity": 2e-3})),
])
def test_parse(text, expected):
    policy = parse_tolerance(text)
    assert policy == expected
    assert parse_tolerance(policy.label()) == policy  # the row column reads back
    assert TolerancePolicy.from_json(policy.to_json()) == policy


@pytest.mark.parametrize("text,match", [
    ("abc", "a number or FAMILY=VALUE"), ("-1", "≥ 0"), ("nan", "finite"), ("position=", "FAMILY=VALUE"),
    ("position=-1e-6", "position=-1e-6"), ("=1e-6", "FAMILY=VALUE"), (True, "finite number"),
])
def test_bad_tolerances_are_refused(text, match):
    with pytest.raises(InputError, match=match):
        parse_tolerance(text)


def test_verdicts_follow_the_policy_per_family():
    # a joint 1e-7 rad past its limit, a sphere 1e-5 m past its radius
    log = _log([[0.1, 0.1], [-1e-7, -1e-5]], ["position", "task-space"], ["q1", "sphere"])
    assert violated_rows(log) == ["q1", "sphere"]
    assert not run_metrics(log)["satisfied"]
    loose_joints = TolerancePolicy(1e-9, {"position": 1e-6})
    assert violated_rows(log, loose_joints) == ["sphere"]
    both = parse_tolerance("position=1e-6,task-space=1e-4")
    assert violated_rows(log, both) == [] and run_metrics(log, both)["satisfied"]
    extra = campaign_metrics(log, both)
    assert extra["success_tolerance"] == both.label() and extra["time_violated"] == 0.0
    assert campaign_metrics(log)["time_violated"] == pytest.approx(1e-3)
    # a NaN margin is never kept, whatever the tolerance
    nan = _log([[0.1], [np.nan]], ["position"])
    assert violated_rows(nan, TolerancePolicy(1.0)) == ["row0"]


def test_no_other_success_threshold_in_the_verdict_code():
    """The verdict modules read the policy; none defines a threshold of its own."""
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    for path in ("redres/metrics.py", "redres/fragility.py", "studies/robustness/analysis.py",
                 "studies/robustness/runs.py", "studies/campaign/stats.py", "studies/campaign/report.py",
                 "studies/robustness/report.py"):
        text = (root / path).read_text()
        assert "VIOLATION_TOL" not in text and "1e-6 counts" not in text, path
