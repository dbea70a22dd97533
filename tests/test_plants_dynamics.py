"""The model-error, dynamic and mujoco plants: against exact, against Pinocchio's own algorithms, against MuJoCo."""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from redres.errors import InputError
from redres.inertial import BAXTER_EFFORT, BAXTER_LINKS
from redres.kinematics import Robot
from redres.plants import DynamicPlant, ModelErrorPlant, available_plants, make_plant, parse_plant
from redres.plants.dynamic import aba_substep, torque_limits
from redres.resolver import make_resolver
from redres.robots import PAPER_DH, build_dh_chain, build_dh_robot, paper_arm
from redres.simulate import simulate
from redres_studies import paper
from redres_studies.campaign.families import get_family

ARRAYS = ("t", "q", "dq", "ddq", "x", "x_d", "e", "margins", "c", "tau")


def _table3(plant, method="vjwln", duration=None):
    """Table 3's run (Case I, constraint (48), the paper's 10 s) against ``plant``."""
    inst = paper.CASE_I.build()
    return simulate(inst.robot, inst.task, inst.trajectory, make_resolver(method), inst.q0,
                    constraints=inst.constraints, dt=inst.dt, duration=duration, plant=plant)


def _panda(duration=0.3, seed=0, method="vjwln", plant=None, limits=None):
    inst, _ = get_family("urdf").build(seed, "panda")
    if limits is not None:
        inst.robot.limits = limits(inst.robot.limits)
    return simulate(inst.robot, inst.task, inst.trajectory, make_resolver(method), inst.q0,
                    constraints=inst.constraints, dq0=inst.dq0, dt=inst.dt, duration=duration, plant=plant)


def test_the_new_plants_are_entry_points():
    assert {"model-error", "dynamic", "mujoco"} <= set(available_plants())
    assert isinstance(parse_plant("model-error"), ModelErrorPlant)
    assert isinstance(parse_plant('dynamic:{"substeps": 4}'), DynamicPlant)


@pytest.mark.parametrize("spec, named", [
    ('model-error:{"scale": -1e-3}', "scale"),
    ('model-error:{"angle": [1e-3, 1e-3]}', "angle"),
    ('model-error:{"seed": 1.5}', "seed"),
    ('dynamic:{"substeps": 0}', "substeps"),
    ('dynamic:{"kp": -1}', "kp"),
    ('dynamic:{"friction": "some"}', "friction"),
    ('dynamic:{"saturate": 1}', "saturate"),
    ('dynamic:{"gains": 1}', "gains"),
])
def test_bad_parameters_are_refused_naming_them(spec, named):
    with pytest.raises(InputError, match=named):
        parse_plant(spec)


# --- model-error ---------------------------------------------------------------------------------

def test_model_error_of_zero_size_is_exact_bit_for_bit():
    exact, zero = _table3("exact", duration=1.0), _table3(make_plant("model-error", scale=0.0, angle=0.0),
                                                          duration=1.0)
    for name in ARRAYS:
        assert np.array_equal(getattr(exact, name), getattr(zero, name), equal_nan=True), name


def test_model_error_is_seeded_recorded_and_judged_on_the_true_robot():
    log = _table3(make_plant("model-error", seed=3), duration=1.0)
    again = _table3(make_plant("model-error", seed=3), duration=1.0)
    other = _table3(make_plant("model-error", seed=4), duration=1.0)
    drawn = log.settings["plant_params"]["drawn"]
    assert log.settings["plant_params"]["seed"] == 3 and drawn == again.settings["plant_params"]["drawn"]
    assert drawn != other.settings["plant_params"]["drawn"]
    assert 1e-4 < drawn["max_translation"] < 5e-3 and 1e-4 < drawn["max_angle"] < 5e-3
    assert set(drawn["placements"]) == {f"joint{i}" for i in range(1, 8)} | {"tool"}
    # rebuild the true robot independently from what was drawn: the logged x is its tool position
    nominal = paper_arm()
    true = nominal.model.copy()
    for name, d in drawn["placements"].items():
        error = pin.SE3(pin.exp3(np.array(d[3:])), np.array(d[:3]))
        if true.existJointName(name):
            j = true.getJointId(name)
            true.jointPlacements[j] = true.jointPlacements[j] * error
        else:
            f = true.getFrameId(name)
            true.frames[f].placement = true.frames[f].placement * error
    true_robot = Robot(true)
    for k in (0, 500, len(log.t) - 1):
        np.testing.assert_allclose(log.x[k], true_robot.forward_position(log.q[k], "tool"), atol=1e-12)
    nominal_x = np.array([nominal.forward_position(q, "tool") for q in log.q[::50]])
    # the controller tracks its nominal model: its own error stays small, the true robot's is the calibration's
    assert np.abs(nominal_x - log.x_d[::50]).max() < 1e-3 < np.abs(log.e).max()
    assert np.array_equal(nominal.model.jointPlacements[2], paper_arm().model.jointPlacements[2])


def test_the_robot_keeps_its_nominal_model_after_a_model_error_run():
    inst = paper.CASE_I.build()
    before = [inst.robot.model.jointPlacements[j].copy() for j in range(1, 8)]
    simulate(inst.robot, inst.task, inst.trajectory, make_resolver("ln"), inst.q0, constraints=inst.constraints,
             dt=inst.dt, duration=0.05, plant="model-error")
    assert all(before[j - 1] == inst.robot.model.jointPlacements[j] for j in range(1, 8))


# --- dynamic ---------------------------------------------------------------------------------------

def test_perfect_computed_torque_is_exact_over_table3():
    perfect = make_plant("dynamic", saturate=False, friction=0.0, torque_hold=False, substeps=10)
    dynamic, exact = _table3(perfect), _table3("exact")
    assert dynamic.status == exact.status == "completed" and dynamic.q.shape == exact.q.shape
    assert np.abs(dynamic.q - exact.q).max() < 1e-6


def test_a_held_torque_with_friction_is_not_exact():  # the defaults are a real plant
    dynamic, exact = _table3("dynamic", duration=2.0), _table3("exact", duration=2.0)
    assert np.abs(dynamic.q - exact.q).max() > 1e-5


def test_saturation_keeps_the_logged_torque_within_the_limits():
    def weak(profile):
        return replace(profile, torque=np.array([8.0, 8.0, 8.0, 8.0, 1.0, 1.0, 1.0]))

    log = _panda(plant="dynamic", limits=weak)
    tau = log.plant_outputs["tau_applied"]
    limit = np.array([8.0, 8.0, 8.0, 8.0, 1.0, 1.0, 1.0])
    finite = np.isfinite(tau).all(axis=1)
    assert finite.sum() >= len(log.t) - 1
    assert (np.abs(tau[finite]) <= limit).all()
    assert np.isclose(np.abs(tau[finite]), limit).any()  # the limits were reached: saturation acted
    free = _panda(plant='dynamic:{"saturate": false}', limits=weak).plant_outputs["tau_applied"]
    assert (np.abs(free[np.isfinite(free).all(axis=1)]) > limit).any()
    assert "tau_applied1" in log.to_frame().columns


@pytest.mark.parametrize("build", [paper_arm, lambda: get_family("urdf").build(0, "panda")[0].robot])
def test_aba_and_rnea_agree_at_random_states(build):
    robot = build()
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = pin.randomConfiguration(model, -np.ones(model.nq) * 3, np.ones(model.nq) * 3)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv) * 10
        a = pin.aba(model, data, q, v, tau)
        np.testing.assert_allclose(pin.rnea(model, data, q, v, a), tau, atol=1e-9)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M @ a + pin.nonLinearEffects(model, data, q, v), tau, atol=1e-9)


def test_rk4_sub_steps_converge_at_fourth_order():
    robot = paper_arm()
    q0, zero = np.array(paper.Q0_CASE_I), np.zeros(7)

    def swing(h):
        step, q, v = aba_substep(robot, h, zero), q0, zero
        for i in range(round(0.2 / h)):
            q, v = step(q, v, i * h, lambda q, v, s: zero)
        return q

    fine = swing(1e-4)
    e1, e2 = np.abs(swing(4e-3) - fine).max(), np.abs(swing(2e-3) - fine).max()
    assert 10 < e1 / e2 < 25  # 2⁴ = 16


def test_the_paper_arm_has_baxter_inertias_and_efforts():
    robot = paper_arm()
    masses = [robot.model.inertias[j].mass for j in range(1, 8)]
    assert masses == [link[0] for link in BAXTER_LINKS]
    np.testing.assert_array_equal(torque_limits(robot), BAXTER_EFFORT)
    assert robot.limits is None


def test_robots_without_inertias_or_torque_limits_are_refused_naming_them():
    model = pin.Model()
    model.name = "massless"
    build_dh_chain(model, PAPER_DH, inertias=[pin.Inertia.Zero()] * 7)
    with pytest.raises(InputError, match="'massless' has no inertias"):
        make_plant("dynamic").check_robot(Robot(model))
    placeholder = build_dh_robot(PAPER_DH, name="no_efforts")
    with pytest.raises(InputError, match="'no_efforts' has no torque limit for joint 'joint1'"):
        make_plant("dynamic").check_robot(placeholder)
    make_plant("dynamic", saturate=False).check_robot(placeholder)  # without saturation it needs none
    inst = paper.CASE_I.build()
    with pytest.raises(InputError, match="no torque limit"):  # simulate refuses it before the run
        simulate(placeholder, inst.task, inst.trajectory, make_resolver("ln"), inst.q0, plant="dynamic")


# --- mujoco ----------------------------------------------------------------------------------------

def test_mujoco_missing_says_how_to_install(monkeypatch):
    import builtins

    real = builtins.__import__

    def no_mujoco(name, *args, **kwargs):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    with pytest.raises(InputError, match=r'pip install "redres\[mujoco\]"'):
        parse_plant("mujoco")


def test_mujoco_matches_dynamic_on_a_free_swing_of_the_panda():
    pytest.importorskip("mujoco", reason='MuJoCo is the optional extra: pip install "redres[mujoco]"')
    from redres.plants.mujoco import mujoco_substep

    robot = get_family("urdf").build(0, "panda")[0].robot
    q0, zero, h = np.array([0.3, -0.6, 0.2, -2.0, 0.4, 1.8, 0.6]), np.zeros(7), 1e-3
    pinocchio_step, mujoco_step = aba_substep(robot, h, zero), mujoco_substep(robot, q0, zero, h, zero)
    (qa, va), (qb, vb), worst = (q0, zero), (q0, zero), 0.0
    for i in range(1000):  # 1 s of zero torque: the arm falls and swings freely
        qa, va = pinocchio_step(qa, va, i * h, lambda q, v, s: zero)
        qb, vb = mujoco_step(qb, vb, i * h, lambda q, v, s: zero)
        worst = max(worst, np.abs(qa - qb).max())
    assert np.abs(qa - q0).max() > 1.0  # it did swing
    assert worst < 1e-8  # the same rigid-body dynamics, the same RK4


def test_mujoco_plant_runs_the_panda_close_to_dynamic():
    pytest.importorskip("mujoco", reason='MuJoCo is the optional extra: pip install "redres[mujoco]"')
    mj, dyn = _panda(plant="mujoco", duration=0.5), _panda(plant="dynamic", duration=0.5)
    assert mj.status == dyn.status == "completed"
    np.testing.assert_allclose(mj.q, dyn.q, atol=1e-9)
    np.testing.assert_allclose(mj.plant_outputs["tau_applied"], dyn.plant_outputs["tau_applied"], atol=1e-6,
                               equal_nan=True)


def test_mujoco_refuses_a_robot_without_a_urdf():
    pytest.importorskip("mujoco", reason='MuJoCo is the optional extra: pip install "redres[mujoco]"')
    with pytest.raises(InputError, match="not built from a URDF"):
        make_plant("mujoco").check_robot(paper_arm())


def test_a_campaign_refuses_a_robot_without_inertias_for_dynamic_before_any_run(tmp_path, monkeypatch, capsys):
    import redres.family
    from redres import Family, FramePositionTask, JointPositionLimits, QuinticCircle
    from redres.cli import main
    from redres.study import ScenarioInstance

    def draw(rng, robot):
        model = pin.Model()
        model.name = "massless_arm"
        build_dh_chain(model, PAPER_DH, inertias=[pin.Inertia.Zero()] * 7)
        arm = Robot(model)
        q0 = np.array(paper.Q0_CASE_I)
        task = FramePositionTask(arm, "tool")
        circle = QuinticCircle.through(task.value(q0), 0.01, duration=0.1)
        return ScenarioInstance(arm, task, circle, [JointPositionLimits(-3.0, 3.0)], q0)

    family = Family("massless", draw, "a DH arm without inertias", ("massless-arm",))
    monkeypatch.setitem(redres.family._registered, "massless", family)
    out = tmp_path / "c"
    args = ["campaign", "--family", "massless", "--seeds", "1", "--method", "ln", "--workers", "1",
            "--no-progress", "--out", str(out)]
    assert main([*args, "--plant", "dynamic"]) == 2
    assert "'massless_arm' has no inertias" in capsys.readouterr().err
    assert not (out / "runs.parquet").exists()


def test_the_readme_states_the_plants_campaign_command():
    import shlex
    from pathlib import Path

    from redres_studies.campaign.plants import plants_campaign_args

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    assert shlex.join(["redres", "campaign", *plants_campaign_args()]) in readme
