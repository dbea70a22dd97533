"""Fragile verdicts: a run decided by round-off is flagged; a clearly safe and a clearly violating run are not.

The robot is a planar 3R arm (links of 0.3 m about parallel z axes) asked to
bring its tool 0.3 m toward its base. Stretched out (q = 0) it is singular in
the direction of motion: from q = 0 exactly, DLS commands nothing (the task's
Jacobian has no row along the motion), the arm stays straight and keeps its
limits; from a start 1e-9 rad away the elbow folds, to the side the sign of
the perturbation picks, and one side crosses a lower limit of q2 at −0.05 rad.
"""

import functools

import numpy as np
import pytest

from redres.constraints import JointPositionLimits
from redres.fragility import FRAGILE_SEEDS, PERTURBATION, check_fragile, fragility_reasons, perturbed_build, verdict
from redres.robots import DHJoint, build_dh_robot
from redres.study import MethodSpec, ScenarioInstance, run_method
from redres.tasks import FramePositionTask
from redres.tolerance import TolerancePolicy
from redres.trajectories import CallableTrajectory, quintic

DLS = MethodSpec("dls", "dls")
DURATION = 2.0


def planar(q0, lower, upper, shift=0.3) -> ScenarioInstance:
    """The tool moved ``shift`` [m] toward the base along a quintic, from the start's tool position."""
    robot = build_dh_robot([DHJoint(0.0, 0.3, 0.0)] * 3, name="planar3r")
    angles = np.cumsum(q0)
    x0 = np.array([0.3 * np.cos(angles).sum(), 0.3 * np.sin(angles).sum(), 0.0])
    u = -x0 / np.linalg.norm(x0)

    def reference(t):
        s, ds, dds = quintic(min(t, DURATION), DURATION)
        return x0 + shift * s * u, shift * ds * u, shift * dds * u

    return ScenarioInstance(robot, FramePositionTask(robot, "tool"), CallableTrajectory(reference, 3, DURATION),
                            [JointPositionLimits(lower, upper)], np.array(q0, dtype=float), duration=DURATION)


SINGULAR = functools.partial(planar, (0.0, 0.0, 0.0), [-3, -0.05, -3], [3, 3, 3])
SAFE = functools.partial(planar, (0.4, -0.8, 0.4), [-3, -3, -3], [3, 3, 3])
VIOLATING = functools.partial(planar, (0.4, -0.8, 0.4), [-3, -0.85, -3], [3, 3, 3])


def _check(build, **kwargs):
    log, status, _ = run_method(build, DLS)
    return log, status, check_fragile(build, DLS, log, status, **kwargs)


def test_a_verdict_decided_by_round_off_is_fragile():
    log, status, check = _check(SINGULAR)
    assert status == "completed" and check.verdict == "success"
    assert np.array_equal(log.q[-1], np.zeros(3))  # exactly straight: nothing moved it
    assert "sigma_min" in check.reasons  # why it was re-run
    assert check.fragile and "violation" in check.verdicts and len(check.verdicts) == FRAGILE_SEEDS


@pytest.mark.parametrize("build,expected", [(SAFE, "success"), (VIOLATING, "violation")])
def test_clear_verdicts_are_not_fragile(build, expected):
    _, _, check = _check(build, force=True)  # re-run even if not suspect: the verdicts agree
    assert check.verdict == expected and not check.fragile
    assert check.verdicts == (expected,) * FRAGILE_SEEDS


def test_a_run_that_is_not_suspect_is_not_rerun(monkeypatch):
    import redres.fragility as fragility

    def boom(*args):
        raise AssertionError("re-ran a run with a clear verdict")

    log, status, _ = run_method(SAFE, DLS)
    log.diagnostics.pop("sigma_min")  # the planar arm's 3D task is always rank 2: hide that reason
    assert fragility_reasons(log, status) == []
    monkeypatch.setattr(fragility, "run_method", boom)
    assert check_fragile(SAFE, DLS, log, status) == fragility.FragilityCheck(False, "success", (), ())


def test_reasons_margin_and_divergence():
    log, status, _ = run_method(SAFE, DLS)
    log.diagnostics.pop("sigma_min")
    log.margins[3, 0] = -1e-9  # a margin just at the threshold
    assert fragility_reasons(log, status) == ["margin"]
    assert fragility_reasons(log, status, TolerancePolicy(1e-12)) == []  # 1e-9 is 1000 tolerances away
    assert fragility_reasons(None, "diverged") == ["diverged"]
    assert verdict(None, "diverged") == "diverged" and verdict(log, "completed") == "success"


def test_perturbed_starts_are_tiny_seeded_and_different():
    starts = [perturbed_build(SINGULAR, seed)().q0 for seed in range(3)]
    assert all(0 < np.abs(q).max() <= PERTURBATION for q in starts)
    assert np.array_equal(starts[0], perturbed_build(SINGULAR, 0)().q0)
    assert not np.array_equal(starts[0], starts[1])
