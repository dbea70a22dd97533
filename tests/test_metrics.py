"""redres.metrics: violations (NaN included), campaign metrics, on hand-made and real logs."""

import numpy as np
import pytest

from redres.metrics import (
    SATISFIED_TOL,
    campaign_metrics,
    max_violation_by_family,
    run_metrics,
    timing_metrics,
    violated_rows,
)
from redres.simulate import SimulationLog


def make_log(margins, *, status="completed", dt=0.01, diagnostics=None, names=None, families=None,
             recorded=None):
    """A log of len(margins) samples with the given margins (N, r); q is NaN where not recorded."""
    margins = np.asarray(margins, dtype=float)
    n_samples, r = margins.shape
    q = np.zeros((n_samples, 2))
    if recorded is not None:
        q[~np.asarray(recorded)] = np.nan
    ddq = np.zeros((n_samples, 2))
    ddq[-1] = np.nan
    names = names or [f"row{j}" for j in range(r)]
    return SimulationLog(
        t=np.arange(n_samples) * dt, q=q, dq=np.zeros_like(q), ddq=ddq,
        x=np.zeros((n_samples, 3)), x_d=np.full((n_samples, 3), 0.001), margins=margins,
        c=np.zeros_like(margins), tau=np.zeros_like(margins), step_time=np.full(n_samples, 2e-5),
        diagnostics=diagnostics or {}, constraint_names=names,
        constraint_families=families or ["position"] * r, status=status, settings={"dt": dt})


def test_clean_run_is_satisfied_and_its_metrics_are_zero():
    log = make_log([[0.1, 0.2], [0.05, 0.3], [0.2, 0.1]])
    m = run_metrics(log)
    assert m["satisfied"] and m["max_violation"] == 0.0 and m["violated"] == ""
    c = campaign_metrics(log)
    assert c["time_violated"] == 0.0 and c["violated_rows"] == 0
    assert np.isnan(c["min_sigma"]) and np.isnan(c["min_task_scale"])


def test_violation_size_rows_and_time():
    log = make_log([[0.1, 0.0], [-0.3, 0.0], [-0.1, -2e-9], [0.2, -1e-10]], names=["a", "b"],
                   families=["position", "velocity"])
    m = run_metrics(log)
    assert not m["satisfied"]
    assert m["max_violation"] == pytest.approx(0.3)
    assert m["max_violation_position"] == pytest.approx(0.3)
    assert m["max_violation_velocity"] == pytest.approx(2e-9)
    assert violated_rows(log) == ["a", "b"]
    c = campaign_metrics(log)
    # samples 1 and 2 have a margin below −1e-9; sample 3's −1e-10 is within the tolerance
    assert c["time_violated"] == pytest.approx(2 * 0.01)
    assert c["violated_rows"] == 2


def test_a_nan_margin_is_a_violation_never_satisfied():
    log = make_log([[0.1, 0.1], [np.nan, 0.1], [0.1, 0.1]], names=["a", "b"])
    m = run_metrics(log)
    assert not m["satisfied"]
    assert m["violated"] == "a"
    assert m["max_violation"] == np.inf  # a violation of unknown size
    c = campaign_metrics(log)
    assert c["violated_rows"] == 1 and c["time_violated"] == pytest.approx(0.01)


def test_samples_a_failed_run_never_recorded_do_not_count():
    # the run failed at sample 2 before recording it: its margins stayed NaN
    log = make_log([[0.1], [0.2], [np.nan]], status="failed", recorded=[True, True, False])
    m = run_metrics(log)
    assert m["violated"] == "" and m["max_violation"] == 0.0
    assert not m["satisfied"]  # not completed
    assert campaign_metrics(log)["time_violated"] == 0.0


def test_tolerance_boundary():
    assert run_metrics(make_log([[-SATISFIED_TOL]]))["satisfied"]
    assert not run_metrics(make_log([[-1.01 * SATISFIED_TOL]]))["satisfied"]


def test_min_sigma_and_task_scale_diagnostics():
    diag = {"sigma_min": np.array([0.3, 0.01, np.nan]), "scale": np.array([1.0, 0.4, np.nan])}
    c = campaign_metrics(make_log([[1.0]] * 3, diagnostics=diag))
    assert c["min_sigma"] == pytest.approx(0.01)
    assert c["min_task_scale"] == pytest.approx(0.4)  # SNS's task scale
    both = {"task_scale": np.array([0.9, 0.8, np.nan]), "scale": np.array([0.1, 0.1, np.nan])}
    assert campaign_metrics(make_log([[1.0]] * 3, diagnostics=both))["min_task_scale"] == pytest.approx(0.8)
    assert run_metrics(make_log([[1.0]] * 3, diagnostics=diag))["sigma_min"] == pytest.approx(0.01)


def test_no_constraints():
    log = make_log(np.zeros((3, 0)))
    assert run_metrics(log)["satisfied"] and max_violation_by_family(log) == {}
    assert campaign_metrics(log)["time_violated"] == 0.0


def test_timing_metrics():
    log = make_log([[1.0]] * 3)
    assert timing_metrics(log)["us_per_step_median"] == pytest.approx(20.0)


def test_real_runs_agree_with_the_table(table3_logs):
    """LN leaves q4, q5, q6 in Table 3: three rows, for a time the log shows; vjwln keeps them."""
    ln, vj = table3_logs.logs["ln"], table3_logs.logs["vjwln"]
    c = campaign_metrics(ln)
    assert c["violated_rows"] == 3
    below = (ln.margins < -SATISFIED_TOL).any(axis=1)
    assert c["time_violated"] == pytest.approx(below.sum() * 1e-3)
    assert 0 < c["time_violated"] < ln.t[-1]
    assert c["min_sigma"] == pytest.approx(run_metrics(ln)["sigma_min"])
    assert campaign_metrics(vj)["violated_rows"] == 0 and campaign_metrics(vj)["time_violated"] == 0.0
