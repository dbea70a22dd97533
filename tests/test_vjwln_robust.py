import numpy as np
import pytest

from redres.errors import InputError
from redres.loop import DivergenceBounds
from redres.metrics import run_metrics
from redres.resolver import available_resolvers, make_resolver
from redres.simulate import simulate
from redres.tasks import FramePositionTask
from redres.testing import check_resolver
from redres.trajectories import QuinticCircle
from redres.vjwln import VirtualJointWLNResolver
from redres.vjwln_robust import RobustVirtualJointWLNResolver
from redres_studies import paper
from redres_studies.robustness import reproducer_case1, reproducer_dual_arm, task_events


def test_registered_conformant_and_validated():
    assert "vjwln-robust" in available_resolvers()
    check_resolver(RobustVirtualJointWLNResolver, {"damping_ratio": 0.02})
    assert make_resolver("vjwln-robust", damping_ratio=0.02).get_params()["damping_ratio"] == 0.02
    for bad in (0.0, -1.0, float("nan"), "0.01", None, True):
        with pytest.raises(InputError, match="damping_ratio must be a positive finite number"):
            make_resolver("vjwln-robust", damping_ratio=bad)


def _run(inst, name, **params):
    return simulate(inst.robot, inst.task, inst.trajectory, make_resolver(name, **params), inst.q0,
                    constraints=inst.constraints, duration=inst.duration)


def test_where_the_paper_scheme_fails_it_keeps_every_limit_with_a_bounded_command():
    inst = reproducer_case1()
    # the paper's scheme: its command blows up (stopped by the divergence bounds, or a SolverError)
    assert _run(inst, "vjwln", step_guard=False).status in ("diverged", "failed")
    log = _run(inst, "vjwln-robust")
    assert log.status == "completed"
    assert np.nanmin(log.margins) >= -1e-6
    assert np.nanmax(np.abs(log.ddq)) < 100.0  # [rad/s²]; the guard alone needs ~2e3 here
    # the tracking gives way, and the log says when, by how much and which rows bind
    events = task_events(log)
    assert events and max(e.max_residual for e in events) > 0.1
    binding = {row for e in events for row in e.binding}
    assert binding and binding <= set(log.constraint_names)
    assert "binding" in log.diagnostics and log.diagnostics["binding"].shape[1] == 7
    assert np.nanmin(log.diagnostics["sigma_min"]) < 1e-6
    assert "σ_min ≥" in str(events[0])
    # the guard's factor per row is in [0, 1] and 1 wherever it did not act
    scale = log.diagnostics["step_scale"][:-1]
    assert np.all((scale >= 0) & (scale <= 1))
    np.testing.assert_array_equal(scale[log.diagnostics["guard_passes"][:-1] == 0], 1.0)


def test_identical_to_vjwln_while_sigma_stays_above_the_scaled_threshold():
    """Table 3's scenario: σ_min ≥ 0.03 > ε = 1e-2 · tr(J Jᵀ)/3, so not one step differs."""
    inst = paper.case_one()
    inst.duration = 3.0
    a, b = _run(inst, "vjwln"), _run(inst, "vjwln-robust")
    assert np.nanmax(b.diagnostics["damping"]) == 0.0
    np.testing.assert_array_equal(a.q, b.q)
    assert np.nanmax(b.diagnostics["task_residual"]) < 1e-9


class _ScaledTask(FramePositionTask):
    """The tool position in millimetres: J, x and the drift × 1000."""

    def evaluate(self):
        x, J, drift = super().evaluate()
        return 1e3 * x, 1e3 * J, 1e3 * drift


def test_the_threshold_follows_the_units_of_the_task():
    """The same motion whether the task is in metres or millimetres (ε ∝ tr(J Jᵀ))."""
    inst = reproducer_case1()
    inst.duration = 4.5  # past the loss of rank at about 3.6 s
    log_m = _run(inst, "vjwln-robust")
    task_mm = _ScaledTask(inst.robot, "tool")
    circle_mm = QuinticCircle.through(task_mm.value(inst.q0), 1e3 * inst.trajectory.radius,
                                      duration=inst.trajectory.duration, turns=inst.trajectory.turns,
                                      axes=(inst.trajectory.u, inst.trajectory.w))
    log_mm = simulate(inst.robot, task_mm, circle_mm, make_resolver("vjwln-robust"), inst.q0,
                      constraints=inst.constraints, duration=inst.duration,
                      bounds=DivergenceBounds(max_task_error=1e3))  # the bound is in task units: mm
    assert np.nanmax(log_m.diagnostics["damping"]) > 0  # the damping did act
    np.testing.assert_allclose(log_mm.q, log_m.q, atol=1e-6)
    # ... while the paper's fixed threshold would not be unit-free
    paper_mm = simulate(inst.robot, task_mm, circle_mm, make_resolver("vjwln", damping=0.05, damping_threshold=1e-3),
                        inst.q0, constraints=inst.constraints, duration=inst.duration,
                        bounds=DivergenceBounds(max_task_error=1e3))
    paper_m = _run(inst, "vjwln", damping=0.05, damping_threshold=1e-3)
    n = min(len(paper_mm.q), len(paper_m.q))
    assert len(paper_mm.q) != len(paper_m.q) or np.nanmax(np.abs(paper_mm.q[:n] - paper_m.q[:n])) > 1e-3


def test_dual_arm_r_above_n_keeps_the_sphere_and_the_boxes():
    inst = reproducer_dual_arm()
    log = _run(inst, "vjwln-robust")
    metrics = run_metrics(log)
    assert log.status == "completed" and metrics["satisfied"], metrics["violated"]
    assert metrics["iae"] < 1e-3


class _Checked(RobustVirtualJointWLNResolver):
    """The gated damping, each solve checked against its plain forms: vjwln's undamped step, or Remark 4's."""

    def reset(self, problem):
        super().reset(problem)
        self.spared = self.damped = 0
        self.on = False  # the hysteresis, replayed here

    def _wln(self, s, tc, k_all, reference, w):
        ddq, nu, diag = super()._wln(s, tc, k_all, reference, w)
        # the plain forms: the paper's step (λ = ε = 1e-6) and the damping (13) whenever σ < ε
        und, _nu, _dv, sigma, lam = tc.solve(s.J, w, k_all, reference, 1e-6, 1e-6)
        rem, _nu, rem_diag = VirtualJointWLNResolver._wln(self, s, tc, k_all, reference, w)
        cap = 0.5 * np.pi * 0.1 / (2 * 1e-3) * (0.5 if self.on else 1.0)  # γ πα/(2 dt), halved while engaged
        rate = np.abs(s.constraints.A @ und + k_all).max()
        if sigma >= self._eps:
            assert rem_diag["damping"] == 0.0
            np.testing.assert_array_equal(ddq, und)
            self.on = False
        elif rate <= cap:
            self.spared += 1
            np.testing.assert_array_equal(ddq, und)
            assert diag["damping"] == lam and self._spared == 1.0
            self.on = False
        else:
            self.damped += 1
            np.testing.assert_array_equal(ddq, rem)
            assert diag["damping"] == rem_diag["damping"] > 0.0 and self._spared == 0.0
            self.on = True
        return ddq, nu, diag


def test_the_damping_is_remark_4s_while_the_undamped_rates_run_away_and_zero_otherwise():
    inst = reproducer_case1()
    inst.duration = 4.5  # past the loss of rank at about 3.6 s: both branches are taken
    checked = _Checked()
    log = simulate(inst.robot, inst.task, inst.trajectory, checked, inst.q0, constraints=inst.constraints,
                   duration=inst.duration)
    assert log.status == "completed" and checked.spared > 10 and checked.damped > 10
    spared = log.diagnostics["damping_spared"][:-1]
    assert set(np.unique(spared)) == {0.0, 1.0}
    assert np.all(log.diagnostics["damping"][:-1][spared == 1.0] <= 1e-12)  # at most the paper's round-off guard
    assert np.nanmax(np.abs(log.ddq)) < 100.0  # [rad/s²]: the cap holds the command (vjwln's reaches ~2e3)


def test_where_vjwln_needs_no_help_the_gated_scheme_is_vjwln():
    """case1-fast seed 6: vjwln keeps every limit with σ_min below ε; the ungated damping cost 1000× its IAE."""
    from redres_studies.campaign.families import get_family

    inst, _ = get_family("case1-fast").build(6)
    inst.duration = 4.0
    robust = make_resolver("vjwln-robust")
    plain, ungated = _run(inst, "vjwln"), _run(inst, "vjwln-robust", gated=False)
    gated = simulate(inst.robot, inst.task, inst.trajectory, robust, inst.q0, constraints=inst.constraints,
                     duration=inst.duration)
    assert np.nanmin(plain.diagnostics["sigma_min"]) < robust._eps  # the ungated damping's zone is entered
    assert run_metrics(plain)["satisfied"] and run_metrics(gated)["satisfied"]
    np.testing.assert_array_equal(gated.q, plain.q)
    assert np.nanmax(gated.diagnostics["damping_spared"]) == 1.0
    assert run_metrics(ungated)["iae"] > 10 * run_metrics(plain)["iae"]


def test_gated_and_rate_cap_are_validated():
    assert make_resolver("vjwln-robust", gated=False).get_params()["gated"] is False
    assert make_resolver("vjwln-robust", rate_cap=10.0).get_params()["rate_cap"] == 10.0
    with pytest.raises(InputError, match="gated must be True or False"):
        make_resolver("vjwln-robust", gated=1)
    for bad in (0.0, -1.0, float("inf"), "1"):
        with pytest.raises(InputError, match="rate_cap must be a positive finite number"):
            make_resolver("vjwln-robust", rate_cap=bad)
