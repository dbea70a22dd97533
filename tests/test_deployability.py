"""Limit profiles and the deployable verdict: ratios on hand-built logs with known answers, torques
against Pinocchio's CRBA + nonLinearEffects, jerk against the derivative of a smooth q̈, the verdict
at 1 % past a limit and inside every limit."""

import numpy as np
import pandas as pd
import pinocchio as pin
import pytest

from redres.deployability import RATIOS, deployability_metrics, jerk, joint_torques, ratio_columns, ratios
from redres.errors import InputError
from redres.kinematics import Robot
from redres.limits import PANDA_DATASHEET, LimitProfile, urdf_profile, with_datasheet
from redres.robots import example_robot, lock_joints, paper_arm

FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]


@pytest.fixture(scope="module")
def panda():
    return lock_joints(example_robot("panda"), FINGERS)


def turntable(mass=2.0, lever=0.5, izz=0.1) -> Robot:
    """One vertical revolute joint carrying a body whose centre of mass is ``lever`` from the axis:
    τ = (izz + mass lever²) q̈ exactly (gravity along the axis, no torque from q̇)."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "spin")
    inertia = pin.Inertia(mass, np.array([lever, 0.0, 0.0]), np.diag([0.01, 0.01, izz]))
    model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
    return Robot(model)


def test_panda_profile_is_the_datasheet_on_the_arm_joints(panda):
    limits = panda.limits
    assert limits.joints == tuple(panda.joint_names) == PANDA_DATASHEET.joints
    np.testing.assert_array_equal(limits.acceleration, [15, 7.5, 10, 12.5, 15, 20, 20])
    np.testing.assert_array_equal(limits.jerk, [7500, 3750, 5000, 6250, 7500, 10000, 10000])
    np.testing.assert_array_equal(limits.torque, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(limits.torque_rate, [1000] * 7)
    assert "Franka" in limits.sources["jerk"] and "Franka" in PANDA_DATASHEET.sources["torque"]
    # the URDF gives the same effort and velocity limits as the datasheet
    raw = urdf_profile(panda)
    np.testing.assert_allclose(raw.torque, limits.torque)
    np.testing.assert_allclose(raw.velocity, limits.velocity)
    assert np.isnan(raw.acceleration).all() and raw.sources["torque"] == "URDF (effort)"


def test_profiles_reject_bad_limits_and_lock_joints_keeps_the_rest():
    with pytest.raises(InputError, match="acceleration limit of joint 'b' must be > 0"):
        LimitProfile(("a", "b"), acceleration=[1.0, -2.0])
    with pytest.raises(InputError, match="one entry per joint"):
        LimitProfile(("a", "b"), jerk=[1.0])
    with pytest.raises(InputError, match="no joint 'c'"):
        LimitProfile(("a", "b")).restrict(["c"])
    full = example_robot("panda")
    assert full.limits.joints[-2:] == tuple(FINGERS)
    locked = lock_joints(full, FINGERS)
    assert locked.limits.joints == PANDA_DATASHEET.joints
    assert paper_arm().limits is None  # the paper's arm has no datasheet
    user = with_datasheet(None, LimitProfile(("spin",), acceleration=[3.0], sources={"acceleration": "user"}))
    assert user.describe() == {"acceleration": "user"}


def test_ratios_on_a_hand_built_log_with_known_answers(panda):
    dt = 0.01
    t = np.arange(5) * dt
    ddq = np.zeros((5, 7))
    ddq[:, 1] = [0.0, 3.75, 7.5, 0.0, 0.0]  # joint 2: a_max 7.5, j_max 3750
    ddq[:, 5] = [10.0, 10.0, 10.0, 10.0, 10.0]  # joint 6: constant (no jerk; no jump from rest at t = 0)
    ddq[4] = np.nan  # the last sample has no command
    q = np.tile([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0], (5, 1))
    sheet = LimitProfile(PANDA_DATASHEET.joints, acceleration=PANDA_DATASHEET.acceleration,
                         jerk=PANDA_DATASHEET.jerk)
    got = ratios(panda, t, q, np.zeros((5, 7)), ddq, sheet)
    np.testing.assert_allclose(got["acc_ratio"], [0, 1.0, 0, 0, 0, 0.5, 0])
    np.testing.assert_allclose(got["jerk_ratio"], [0, 7.5 / dt / 3750, 0, 0, 0, 0, 0])
    assert np.isnan(got["torque_ratio"]).all() and np.isnan(got["tau_rate_ratio"]).all()
    columns = deployability_metrics(panda, t, q, np.zeros((5, 7)), ddq, True, sheet)
    assert list(columns) == ratio_columns(7)
    assert columns["acc_ratio"] == 1.0 and columns["acc_ratio_j6"] == 0.5
    assert columns["jerk_ratio"] == pytest.approx(0.2) and np.isnan(columns["torque_ratio"])
    assert columns["deployable"] is True  # exactly at the acceleration limit, no torque limit known


def test_torque_and_torque_rate_on_a_turntable_with_known_answers():
    robot = turntable(mass=2.0, lever=0.5, izz=0.1)
    inertia = 0.1 + 2.0 * 0.5**2  # [kg m²]
    dt = 0.002
    t = np.arange(4) * dt
    ddq = np.array([[1.0], [2.0], [-4.0], [np.nan]])
    q, dq = np.array([[0.3], [0.3], [0.3], [0.3]]), np.array([[0.0], [5.0], [-3.0], [0.0]])
    profile = LimitProfile(("spin",), torque=[2.4], torque_rate=[600.0])
    np.testing.assert_allclose(joint_torques(robot, q[:3], dq[:3], ddq[:3]), inertia * ddq[:3], rtol=1e-12)
    got = ratios(robot, t, q, dq, ddq, profile)
    assert got["torque_ratio"][0] == pytest.approx(inertia * 4.0 / 2.4, rel=1e-12)
    assert got["tau_rate_ratio"][0] == pytest.approx(inertia * 6.0 / dt / 600.0, rel=1e-12)


def test_torques_agree_with_crba_and_nonlinear_effects_at_random_states(panda, rng):
    model = panda.model
    data = model.createData()
    lower, upper = panda.position_limits()
    q = rng.uniform(lower, upper, (20, 7))
    dq = rng.uniform(-2.0, 2.0, (20, 7))
    ddq = rng.uniform(-10.0, 10.0, (20, 7))
    tau = joint_torques(panda, q, dq, ddq)
    for k in range(20):
        mass = pin.crba(model, data, q[k])
        mass = np.triu(mass) + np.triu(mass, 1).T  # CRBA fills the upper triangle
        h = pin.nonLinearEffects(model, data, q[k], dq[k])
        np.testing.assert_allclose(tau[k], mass @ ddq[k] + h, rtol=1e-10, atol=1e-10)


def test_jerk_is_the_derivative_of_a_smooth_acceleration():
    dt, omega = 1e-3, 3.0
    t = np.arange(0.0, 1.0, dt)
    ddq = np.column_stack([np.sin(omega * t), 2.0 * np.cos(omega * t)])
    mid = t[:-1] + dt / 2
    exact = np.column_stack([omega * np.cos(omega * mid), -2.0 * omega * np.sin(omega * mid)])
    np.testing.assert_allclose(jerk(t, ddq), exact, atol=omega**3 * dt**2)


def _smooth_run(panda, scale_acc=1.0):
    """A 0.5 s motion of every joint about a mid configuration (q, q̇, q̈ consistent)."""
    dt = 1e-3
    t = np.arange(0.0, 0.5, dt)
    lower, upper = panda.position_limits()
    mid = (lower + upper) / 2
    amp, w = 0.05 * scale_acc, 2 * np.pi * 2.0
    q = mid + amp * np.sin(w * t)[:, None] * np.ones(7)
    dq = amp * w * np.cos(w * t)[:, None] * np.ones(7)
    ddq = -amp * w**2 * np.sin(w * t)[:, None] * np.ones(7)
    return t, q, dq, ddq


@pytest.mark.parametrize("kind", ["acceleration", "jerk", "torque"])
def test_one_percent_past_one_limit_is_not_deployable_inside_every_limit_is(panda, kind):
    t, q, dq, ddq = _smooth_run(panda)
    measured = ratios(panda, t, q, dq, ddq, PANDA_DATASHEET)
    ratio = {v: k for k, v in RATIOS.items()}[kind]
    worst = measured[ratio] * PANDA_DATASHEET.limit(kind)  # the largest |value| per joint
    j = int(np.argmax(measured[ratio]))
    inside = {k: PANDA_DATASHEET.limit(k).copy() for k in ("acceleration", "jerk", "torque", "torque_rate")}
    for other in ("acceleration", "jerk", "torque"):
        inside[other] = np.maximum(inside[other], 2.0 * measured[{v: k for k, v in RATIOS.items()}[other]]
                                   * PANDA_DATASHEET.limit(other))
    limits = dict(inside)
    limits[kind] = limits[kind].copy()
    limits[kind][j] = worst[j] / 1.01  # exceeded by 1 %
    past = LimitProfile(PANDA_DATASHEET.joints, **limits)
    ok = LimitProfile(PANDA_DATASHEET.joints, **inside)
    bad = deployability_metrics(panda, t, q, dq, ddq, True, past)
    good = deployability_metrics(panda, t, q, dq, ddq, True, ok)
    assert bad[ratio] == pytest.approx(1.01, rel=1e-9) and bad["deployable"] is False
    assert good[ratio] < 1 and good["deployable"] is True
    assert deployability_metrics(panda, t, q, dq, ddq, False, ok)["deployable"] is False  # a kept constraint first
    assert deployability_metrics(paper_arm(), t, q, dq, ddq, True)["deployable"] is None  # no profile, no verdict


def test_bad_log_shapes_are_input_errors(panda):
    with pytest.raises(InputError, match="same N"):
        ratios(panda, np.zeros(3), np.zeros((3, 7)), np.zeros((2, 7)), np.zeros((3, 7)))


def test_campaign_columns_agree_with_the_saved_run_logs(tmp_path):
    """``--save-runs`` on urdf-deploy: the ratio columns of runs.parquet, recomputed from each saved
    log here (Pinocchio's RNEA and numpy differences, not redres.deployability), agree to 1 %
    (the saved log keeps q̈ in single precision)."""
    from redres.cli import main
    from redres.columns import unregistered
    from redres.run_files import read_run_log

    out = tmp_path / "deploy"
    assert main(["campaign", "--family", "urdf-deploy", "--seeds", "2", "--method", "vjwln-robust", "sns", "gpm",
                 "--duration", "0.4", "--workers", "1", "--save-runs", "--out", str(out)]) == 0
    runs = pd.read_parquet(out / "runs.parquet")
    assert len(runs) == 6 and runs["status"].eq("completed").all()
    for name in (*RATIOS, "acc_ratio_j1", "torque_ratio_j7", "deployable"):
        assert name in runs.columns, name
    assert unregistered(runs.columns, "campaign") == []
    robot = lock_joints(example_robot("panda"), FINGERS)
    model, data = robot.model, robot.model.createData()
    sheet = PANDA_DATASHEET
    for rec in runs.to_dict("records"):
        log = read_run_log(out / "runs" / "urdf-deploy" / "panda" / str(rec["seed"]) / f"{rec['method']}.parquet",
                           record=False).frame
        log = log[np.isfinite(log[[f"ddq{j}" for j in range(1, 8)]]).all(axis=1)]
        t = log["t"].to_numpy()
        q, dq, ddq = (log[[f"{v}{j}" for j in range(1, 8)]].to_numpy() for v in ("q", "dq", "ddq"))
        tau = np.array([pin.rnea(model, data, q[k], dq[k], ddq[k]) for k in range(len(t))])
        dt = np.diff(t)[:, None]
        mine = {"acc_ratio": np.abs(ddq).max(axis=0) / sheet.acceleration,
                "jerk_ratio": np.abs(np.diff(ddq, axis=0) / dt).max(axis=0) / sheet.jerk,
                "torque_ratio": np.abs(tau).max(axis=0) / sheet.torque,
                "tau_rate_ratio": np.abs(np.diff(tau, axis=0) / dt).max(axis=0) / sheet.torque_rate}
        for name, per_joint in mine.items():
            assert rec[name] == pytest.approx(per_joint.max(), rel=0.01), (rec["method"], name)
            np.testing.assert_allclose([rec[f"{name}_j{j}"] for j in range(1, 8)], per_joint, rtol=0.01)
        verdict = bool(rec["satisfied"]) and mine["acc_ratio"].max() <= 1 + 1e-6 \
            and mine["jerk_ratio"].max() <= 1 + 1e-6 and mine["torque_ratio"].max() <= 1 + 1e-3
        assert bool(rec["deployable"]) is bool(verdict), rec["method"]
    summary = pd.read_csv(out / "summary.csv")
    assert summary["deployable_rate"].notna().all()
    text = (out / "CAMPAIGN.md").read_text()
    assert "## Deployability" in text and (out / "figures" / "jerk_ratio.png").stat().st_size > 0


def test_a_study_on_a_robot_with_a_profile_gets_the_columns_the_paper_arm_none(table3_logs):
    from redres.study import MethodSpec, Scenario, Study, run_study
    from redres_studies.campaign.families import get_family

    def build():
        inst, _ = get_family("urdf-deploy").build(4)
        inst.duration = 0.1
        return inst

    study = Study("deploy-study", "a Panda run", Scenario("panda", "urdf-deploy seed 4", build),
                  (MethodSpec("vjwln-robust", "vjwln-robust"),))
    table = run_study(study).table
    assert {"acc_ratio", "jerk_ratio_j2", "torque_ratio", "deployable"} <= set(table.columns)
    assert table["deployable"].iloc[0] in (True, False) and np.isfinite(table["torque_ratio"].iloc[0])
    assert "acc_ratio" not in table3_logs.table.columns  # the paper's arm has no profile: Table 3 unchanged


def test_summaries_give_the_deployable_rate_and_the_paired_counts_only_where_there_is_a_verdict():
    from redres_studies.campaign.report import display_table
    from redres_studies.campaign.stats import paired_comparison, summarize, wilson_interval

    rows = []
    # method a: 3 successes, 2 of them deployable; b: 2 successes, 1 deployable, 1 run without a log
    for seed, (a, b) in enumerate([(True, False), (True, True), (False, None), (None, False)]):
        rows.append({"family": "f", "robot": "panda", "seed": seed, "method": "a", "status": "completed",
                     "satisfied": a is not None, "deployable": a, "iae": 1.0, "max_violation": 0.0})
        rows.append({"family": "f", "robot": "panda", "seed": seed, "method": "b",
                     "status": "error" if b is None else "completed", "satisfied": b is not None,
                     "deployable": b, "iae": 1.0, "max_violation": 0.0})
    runs = pd.DataFrame(rows)
    summary = summarize(runs, ["a", "b"]).set_index("method")
    assert summary.loc["a", "n_deployable"] == 2 and summary.loc["b", "n_deployable"] == 1
    assert summary.loc["a", "deployable_rate"] == 0.5
    assert (summary.loc["a", "deployable_ci_low"], summary.loc["a", "deployable_ci_high"]) == wilson_interval(2, 4)
    pair = paired_comparison(runs, ["a", "b"]).iloc[0]
    assert (pair["deploy_a_only"], pair["deploy_b_only"], pair["deploy_both"], pair["deploy_neither"]) == (1, 0, 1, 2)
    assert "deployable [95 % CI]" in display_table(summary.reset_index())
    plain = summarize(runs.drop(columns="deployable"), ["a", "b"])  # no profile: no verdict, no column shown
    assert plain["deployable_rate"].isna().all() and "deployable [95 % CI]" not in display_table(plain)
    assert paired_comparison(runs.drop(columns="deployable"))["deploy_a_only"].isna().all()
