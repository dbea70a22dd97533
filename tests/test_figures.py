"""The reproduction figures are generic: limits come from each study's own constraint boxes."""

import dataclasses

import numpy as np

import redres
from redres.figures import joint_limits
from redres.study import MethodSpec, Scenario, ScenarioInstance, Study, run_study
from redres_studies.paper.figures import write_figures


def _panda() -> ScenarioInstance:
    robot = redres.example_robot("panda")
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8, 0.02, 0.02])
    task = redres.FramePositionTask(robot, "panda_hand_tcp")
    lower, upper = robot.position_limits()
    limits = [redres.JointPositionLimits(lower, upper),
              redres.JointVelocityLimits([-1.0, -1.0], [1.0, 1.0], joints=[1, 3])]
    circle = redres.QuinticCircle.through(task.value(q0), 0.05, duration=0.2)
    return ScenarioInstance(robot, task, circle, limits, q0)


def test_joint_limits_cover_every_joint_of_a_9_dof_robot():
    inst = _panda()
    limits = joint_limits(inst.constraints, inst.robot)
    lower, upper = inst.robot.position_limits()
    np.testing.assert_array_equal(limits["q"][0], lower)
    np.testing.assert_array_equal(limits["q"][1], upper)
    dq_lo, dq_hi = limits["dq"]
    assert dq_lo.shape == (9,) and dq_lo[1] == -1.0 and dq_hi[3] == 1.0
    assert np.isinf(dq_lo[0]) and np.isinf(dq_hi[8])  # joints without a velocity box


def test_the_reproduction_figures_draw_a_9_dof_panda_study(tmp_path):
    study = Study("panda", "Panda, 5 cm circle", Scenario("panda-circle", "Panda circle", _panda),
                  (MethodSpec("ln", "ln", label="LN"),
                   MethodSpec("vjwln", "vjwln", {"damping": 0.05, "damping_threshold": 1e-3}, label="Proposed")))
    result = run_study(study)
    assert set(result.table["status"]) == {"completed"}
    paths = write_figures(result, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["panda_error.png", "panda_ln.png", "panda_vjwln.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_a_sphere_study_gets_path_figures(tmp_path):
    from redres_studies import paper

    short = dataclasses.replace(paper.CASE_II, build=lambda: dataclasses.replace(paper.case_two(), duration=0.05))
    study = dataclasses.replace(paper.STUDIES["table5"], name="sphere", scenario=short,
                                methods=(MethodSpec("vjwln", "vjwln", label="Proposed"),))
    names = sorted(p.name for p in write_figures(run_study(study), tmp_path))
    assert names == ["sphere_error.png", "sphere_vjwln.png", "sphere_vjwln_paths.png"]
